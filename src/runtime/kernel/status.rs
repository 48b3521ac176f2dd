//! Per-sample status bits of the corrected stream: a raw value that is saturated or not
//! finite, a temperature that is unknown or outside the coefficients' valid range, and
//! an output that is not finite (whatever caused it) are flagged, never passed on as
//! silent garbage. A sample whose status is 0 has finite outputs computed from finite
//! raw values inside the full scale, at a temperature the coefficients cover.

use super::{TriadsIn, TriadsOut};
use crate::sensor::FullScale;

/// A gyro axis read at or beyond its full-scale range (a finite value).
pub const SATURATED_GYRO: u8 = 1 << 0;
/// An accelerometer axis read at or beyond its full-scale range (a finite value).
pub const SATURATED_ACCEL: u8 = 1 << 1;
/// A raw gyro axis was NaN or infinite, or an output angular rate axis is (a finite raw
/// value far beyond f32's reach after scaling, say 3e38, overflows to ±inf; with
/// g-sensitivity a non-finite force makes the rate non-finite too).
pub const NON_FINITE_GYRO: u8 = 1 << 2;
/// A raw accelerometer axis was NaN or infinite, or an output specific force axis is.
pub const NON_FINITE_ACCEL: u8 = 1 << 3;
/// The coefficients depend on temperature and this sample's temperature is unknown:
/// missing (the batch carries none: the sample was compensated at the coefficients'
/// reference temperature, `t_ref_c`) or NaN/infinite (its outputs are not finite, and
/// [`NON_FINITE_GYRO`] and [`NON_FINITE_ACCEL`] are set too).
pub const TEMPERATURE_UNKNOWN: u8 = 1 << 4;
/// The coefficients depend on temperature and this sample's (finite) temperature is
/// outside their valid range (`Coefficients::valid_range_c`: the calibrated plateaus'
/// span `t_range_c` widened by `thermal::RANGE_MARGIN_C` = 5 °C, or −40 … 85 °C for
/// terms without a `t_range_c`): the sample was compensated at the nearest edge of
/// that range, not at its own temperature.
pub const TEMPERATURE_OUT_OF_RANGE: u8 = 1 << 5;
/// Every bit of this version; a reader treats any other set bit as "not good" too.
pub const ALL: u8 = SATURATED_GYRO
    | SATURATED_ACCEL
    | NON_FINITE_GYRO
    | NON_FINITE_ACCEL
    | TEMPERATURE_UNKNOWN
    | TEMPERATURE_OUT_OF_RANGE;

/// Full-scale ranges in raw units: `|N| >= limit` is saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawLimits {
    /// Gyro x, y, z.
    pub gyro: [f32; 3],
    /// Accel x, y, z.
    pub accel: [f32; 3],
}

impl RawLimits {
    /// The limits of a unit with full scale `fs` (rounded to f32, the lane type of the
    /// stream; a range beyond f32 becomes infinite, which flags nothing).
    pub fn from_full_scale(fs: &FullScale) -> Self {
        Self {
            gyro: [0, 1, 2].map(|i| fs.gyro[i] as f32),
            accel: [0, 1, 2].map(|i| fs.accel[i] as f32),
        }
    }

    /// The paper's unit in nominal raw units: gyros ±300, ±300, ±3600 (°/s), accels ±50 (g).
    pub fn default_unit() -> Self {
        Self::from_full_scale(&FullScale::paper_unit())
    }
}

/// Bits of an f32 without its sign: ordered like the magnitudes (IEEE 754), and
/// `>= INF_BITS` exactly for ±inf and NaN.
const ABS_MASK: u32 = 0x7fff_ffff;
const INF_BITS: u32 = 0x7f80_0000;

/// A full-scale limit as magnitude bits: a sample saturates when its magnitude bits
/// reach it. A limit ≤ 0 flags every finite value; a NaN or infinite limit none.
fn limit_bits(limit: f32) -> u32 {
    if limit <= 0.0 {
        0
    } else {
        limit.to_bits() & ABS_MASK
    }
}

/// `saturated` if a finite axis is at or beyond its limit, `non_finite` if an axis is
/// NaN or ±inf (both can be set), in a 32-bit lane. Integer compares on the bits, and
/// one narrowing to a byte per sample at the end, so that the loop vectorises (float
/// compares with NaN do not, and narrowing every condition costs more than the test).
#[inline(always)]
fn triad_bits(v: [f32; 3], limit: &[u32; 3], saturated: u8, non_finite: u8) -> u32 {
    let mut sat = 0u32;
    let mut bad = 0u32;
    for k in 0..3 {
        // Sign cleared, so the bits are non-negative as i32 too: signed compares,
        // which x86 vectors have (unsigned ones take three instructions each).
        let abs = (v[k].to_bits() & ABS_MASK) as i32;
        sat |= ((abs >= limit[k] as i32) & (abs < INF_BITS as i32)) as u32;
        bad |= (abs >= INF_BITS as i32) as u32;
    }
    (sat * saturated as u32) | (bad * non_finite as u32)
}

/// Batches from this size on are first checked for being clean as a whole.
const CLEAN_CHECK_MIN: usize = 16;

/// The largest `|v|` of an axis as magnitude bits (NaN sorts above ±inf).
#[inline(always)]
fn largest_magnitude_bits(axis: &[f32]) -> u32 {
    let mut m = 0u32;
    for &v in axis {
        m = m.max(v.to_bits() & ABS_MASK);
    }
    m
}

/// Write the status bits of every sample of the batch into `status`
/// (`min(input.len(), status.len())` samples); returns how many samples have a bit set.
pub fn flag_batch(limits: &RawLimits, input: &TriadsIn<'_, f32>, status: &mut [u8]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { flag_batch_avx2(limits, input, status) };
    }
    flag_batch_portable(limits, input, status)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn flag_batch_avx2(limits: &RawLimits, input: &TriadsIn<'_, f32>, status: &mut [u8]) -> usize {
    flag_batch_portable(limits, input, status)
}

#[inline(always)]
fn flag_batch_portable(limits: &RawLimits, input: &TriadsIn<'_, f32>, status: &mut [u8]) -> usize {
    let n = input.len().min(status.len());
    let gl = limits.gyro.map(limit_bits);
    let al = limits.accel.map(limit_bits);
    let [g0, g1, g2] = [
        &input.gyro[0][..n],
        &input.gyro[1][..n],
        &input.gyro[2][..n],
    ];
    let [a0, a1, a2] = [
        &input.accel[0][..n],
        &input.accel[1][..n],
        &input.accel[2][..n],
    ];
    let status = &mut status[..n];
    // Almost every batch is clean: if no axis reaches its limit anywhere (the largest
    // magnitude, an unsigned max over the bits, stays below it — and so is finite),
    // every status is 0 and the per-sample tests are skipped.
    // (A few samples are tested faster one by one.)
    let clean = n >= CLEAN_CHECK_MIN
        && [g0, g1, g2]
            .iter()
            .zip(&gl)
            .chain([a0, a1, a2].iter().zip(&al))
            .all(|(axis, &limit)| largest_magnitude_bits(axis) < limit);
    if clean {
        status.fill(0);
        return 0;
    }
    let mut flagged = 0;
    for i in 0..n {
        let bits = triad_bits([g0[i], g1[i], g2[i]], &gl, SATURATED_GYRO, NON_FINITE_GYRO)
            | triad_bits(
                [a0[i], a1[i], a2[i]],
                &al,
                SATURATED_ACCEL,
                NON_FINITE_ACCEL,
            );
        status[i] = bits as u8;
        flagged += (bits != 0) as usize;
    }
    flagged
}

/// Add the temperature bits of a batch compensated by a kernel that uses temperature
/// to `status` (`min(input.len(), status.len())` samples, after [`flag_batch`]): every
/// sample past the end of `input.temp_c` (all of them when it is empty) gets
/// [`TEMPERATURE_UNKNOWN`], a sample whose temperature is NaN or infinite gets it and
/// both non-finite bits, one whose finite temperature is outside `valid_c`
/// (`[lowest, highest]`, °C, the kernel's clamp range) [`TEMPERATURE_OUT_OF_RANGE`].
/// Returns how many samples had no bit set before and have one now.
pub fn flag_temperature(input: &TriadsIn<'_, f32>, valid_c: [f32; 2], status: &mut [u8]) -> usize {
    let n = input.len().min(status.len());
    let nt = n.min(input.temp_c.len());
    let (with, without) = status[..n].split_at_mut(nt);
    let [lo, hi] = valid_c;
    let mut newly = 0;
    for (s, &t) in with.iter_mut().zip(input.temp_c) {
        // The magnitude bits, as in `triad_bits`: ≥ INF_BITS exactly for NaN and ±inf.
        let bad = (t.to_bits() & ABS_MASK) >= INF_BITS;
        // Compares with NaN are false: a NaN temperature is unknown, not outside.
        let outside = (t < lo) | (t > hi);
        let unknown = (bad as u8) * (TEMPERATURE_UNKNOWN | NON_FINITE_GYRO | NON_FINITE_ACCEL);
        let bits = unknown | (((outside & !bad) as u8) * TEMPERATURE_OUT_OF_RANGE);
        newly += (bits != 0 && *s == 0) as usize;
        *s |= bits;
    }
    for s in without {
        newly += (*s == 0) as usize;
        *s |= TEMPERATURE_UNKNOWN;
    }
    newly
}

/// Whether an axis of a triad is NaN or ±inf (its magnitude bits reach `INF_BITS`).
#[inline(always)]
fn any_non_finite(v: [f32; 3]) -> bool {
    v.iter()
        .fold(false, |bad, x| bad | ((x.to_bits() & ABS_MASK) >= INF_BITS))
}

/// Add [`NON_FINITE_GYRO`] / [`NON_FINITE_ACCEL`] to every sample whose output angular
/// rate / specific force has an axis that is NaN or ±inf, whatever made it so (an input
/// far beyond f32 after scaling, a temperature, coefficients): `min(output.len(),
/// status.len())` samples, after the input's bits. Returns how many samples had no bit
/// set before and have one now. One vectorised pass finds the usual all-finite batch
/// (the largest magnitude of each output axis is below infinity) and stops there.
pub fn flag_output(output: &TriadsOut<'_, f32>, status: &mut [u8]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { flag_output_avx2(output, status) };
    }
    flag_output_portable(output, status)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn flag_output_avx2(output: &TriadsOut<'_, f32>, status: &mut [u8]) -> usize {
    flag_output_portable(output, status)
}

#[inline(always)]
fn flag_output_portable(output: &TriadsOut<'_, f32>, status: &mut [u8]) -> usize {
    let n = output.len().min(status.len());
    let g: [&[f32]; 3] = std::array::from_fn(|k| &output.gyro[k][..n]);
    let a: [&[f32]; 3] = std::array::from_fn(|k| &output.accel[k][..n]);
    let status = &mut status[..n];
    let finite = g
        .iter()
        .chain(&a)
        .all(|axis| largest_magnitude_bits(axis) < INF_BITS);
    if finite {
        return 0;
    }
    let mut newly = 0;
    for i in 0..n {
        let gyro = (any_non_finite([g[0][i], g[1][i], g[2][i]]) as u8) * NON_FINITE_GYRO;
        let bits = gyro | ((any_non_finite([a[0][i], a[1][i], a[2][i]]) as u8) * NON_FINITE_ACCEL);
        newly += (bits != 0 && status[i] == 0) as usize;
        status[i] |= bits;
    }
    newly
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The definition, in float compares: saturated when a finite axis has
    /// `|v| >= limit`, non-finite when an axis is NaN or ±inf.
    fn reference_bits(v: [f32; 3], limit: [f32; 3], saturated: u8, non_finite: u8) -> u8 {
        let sat = (0..3).any(|k| v[k].is_finite() && v[k].abs() >= limit[k]);
        let bad = v.iter().any(|x| !x.is_finite());
        ((sat as u8) * saturated) | ((bad as u8) * non_finite)
    }

    fn special() -> impl Strategy<Value = f32> {
        prop_oneof![
            -4000.0f32..4000.0,
            Just(f32::NAN),
            Just(-f32::NAN),
            Just(f32::INFINITY),
            Just(f32::NEG_INFINITY),
            Just(300.0),
            Just(-300.0),
            Just(3600.0),
            Just(50.0),
            Just(-0.0),
            Just(f32::MIN_POSITIVE / 4.0),
            Just(f32::MAX),
        ]
    }

    #[test]
    fn a_clean_batch_is_all_zero_and_one_bad_sample_is_found_in_a_long_one() {
        let limits = RawLimits::default_unit();
        let mut gx: Vec<f32> = (0..100).map(|i| (i as f32 - 50.0) * 5.9).collect();
        let zeros = vec![0.0f32; 100];
        let mut st = vec![0xffu8; 100];
        let run = |gx: &[f32], st: &mut [u8]| {
            let input = TriadsIn {
                gyro: [gx, &zeros, &zeros],
                accel: [&zeros, &zeros, &zeros],
                temp_c: &[],
            };
            flag_batch(&limits, &input, st)
        };
        assert_eq!(run(&gx, &mut st), 0);
        assert!(st.iter().all(|&s| s == 0));
        gx[99] = f32::NAN;
        gx[37] = -300.0;
        assert_eq!(run(&gx, &mut st), 2);
        assert_eq!(st[99], NON_FINITE_GYRO);
        assert_eq!(st[37], SATURATED_GYRO);
        assert_eq!(st.iter().filter(|&&s| s != 0).count(), 2);
    }

    proptest! {
        #[test]
        fn the_bit_tests_match_the_float_definition(
            v in prop::collection::vec(prop::array::uniform6(special()), 1..70)
        ) {
            let limits = RawLimits::default_unit();
            let col = |k: usize| v.iter().map(|s| s[k]).collect::<Vec<f32>>();
            let cols: Vec<Vec<f32>> = (0..6).map(col).collect();
            let input = TriadsIn {
                gyro: [&cols[0], &cols[1], &cols[2]],
                accel: [&cols[3], &cols[4], &cols[5]],
                temp_c: &[],
            };
            let mut st = vec![0xffu8; v.len()];
            let flagged = flag_batch(&limits, &input, &mut st);
            prop_assert_eq!(flagged, st.iter().filter(|&&s| s != 0).count());
            for (i, s) in v.iter().enumerate() {
                let want = reference_bits([s[0], s[1], s[2]], limits.gyro, SATURATED_GYRO, NON_FINITE_GYRO)
                    | reference_bits([s[3], s[4], s[5]], limits.accel, SATURATED_ACCEL, NON_FINITE_ACCEL);
                prop_assert_eq!(st[i], want, "sample {} = {:?}", i, s);
            }
        }
    }

    #[test]
    fn the_limits_are_the_given_units_full_scale() {
        let fs = FullScale {
            gyro: nalgebra::Vector3::new(125.0, 250.0, 2000.0),
            accel: nalgebra::Vector3::new(8.0, 16.0, f64::INFINITY),
        };
        let limits = RawLimits::from_full_scale(&fs);
        assert_eq!(limits.gyro, [125.0, 250.0, 2000.0]);
        assert_eq!(limits.accel, [8.0, 16.0, f32::INFINITY]);
        // 200 °/s on x saturates this unit, not the paper's (±300); an infinite range
        // flags nothing.
        let gx = [200.0f32, 124.0];
        let az = [1e30f32, 0.0];
        let zeros = [0.0f32; 2];
        let input = TriadsIn {
            gyro: [&gx, &zeros, &zeros],
            accel: [&zeros, &zeros, &az],
            temp_c: &[],
        };
        let mut st = [0xffu8; 2];
        assert_eq!(flag_batch(&limits, &input, &mut st), 1);
        assert_eq!(st, [SATURATED_GYRO, 0]);
        // The paper's unit: 200 °/s is inside x's ±300, 1e30 g far beyond ±50.
        assert_eq!(flag_batch(&RawLimits::default_unit(), &input, &mut st), 1);
        assert_eq!(st, [SATURATED_ACCEL, 0]);
        assert_eq!(
            RawLimits::default_unit(),
            RawLimits::from_full_scale(&FullScale::paper_unit())
        );
    }

    #[test]
    fn flags_saturation_and_non_finite_per_triad() {
        let limits = RawLimits::default_unit();
        let gx = [0.0, 300.0, f32::NAN, 10.0, -3600.0];
        let gy = [0.0; 5];
        let gz = [0.0, 0.0, 0.0, 0.0, 0.0];
        let ax = [0.0, 0.0, 0.0, f32::INFINITY, -50.0];
        let zeros = [0.0f32; 5];
        let input = TriadsIn {
            gyro: [&gx, &gy, &gz],
            accel: [&ax, &zeros, &zeros],
            temp_c: &[],
        };
        let mut st = [0xffu8; 5];
        flag_batch(&limits, &input, &mut st);
        assert_eq!(
            st,
            [
                0,
                SATURATED_GYRO,
                NON_FINITE_GYRO,
                NON_FINITE_ACCEL,
                // −3600 on x is far beyond x's ±300 range; −50 g is accel full scale.
                SATURATED_GYRO | SATURATED_ACCEL
            ]
        );
        // 3600 is within z's range only up to full scale: at it, saturated.
        let gz2 = [0.0, 0.0, 0.0, 0.0, 3600.0];
        let input = TriadsIn {
            gyro: [&zeros, &zeros, &gz2],
            accel: [&zeros, &zeros, &zeros],
            temp_c: &[],
        };
        flag_batch(&limits, &input, &mut st);
        assert_eq!(st[4], SATURATED_GYRO);
        assert_eq!(st[..4], [0, 0, 0, 0]);
    }
}
