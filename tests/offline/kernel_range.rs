//! Valid range on every input of the kernels (issue 22): a finite temperature outside
//! the coefficients' valid range is compensated at the range's nearest edge and
//! flagged `TEMPERATURE_OUT_OF_RANGE`; any output that is not finite is flagged
//! non-finite whatever caused it (a raw value that overflows f32 once scaled); and a
//! sample whose status is 0 has finite outputs — in every method and build.
//!
//! Before: a temperature of 1e30 °C gave NaN (or, at 1e6 °C, 6.3e8 rad/s) with status
//! 0, and a raw 3e38 gave ±inf flagged "saturated" only.

// Sample `i` is read from seven columns at once: an index is clearer than zips.
#![allow(clippy::needless_range_loop)]

use mimu::coeffs::{Coefficients, GSensitivity};
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::status::{
    RawLimits, NON_FINITE_ACCEL, NON_FINITE_GYRO, SATURATED_ACCEL, SATURATED_GYRO,
    TEMPERATURE_OUT_OF_RANGE, TEMPERATURE_UNKNOWN,
};
use mimu::kernel::{valid_temperature_range_c, Isa, Kernel, Method, TriadsIn, TriadsOut};
use mimu::simulate::{thermal_example, ImuTruth};
use mimu::thermal::RANGE_MARGIN_C;
use nalgebra::Matrix3;
use proptest::prelude::*;

const ISAS: [Isa; 3] = [Isa::Portable, Isa::Avx2Fma, Isa::Avx512];
const METHODS: [Method; 4] = [
    Method::Direct,
    Method::InversePerSample,
    Method::InverseCached,
    Method::Relay,
];

/// Six raw columns (sensor units) and a temperature column (°C).
struct Batch {
    raw: [Vec<f32>; 6],
    temp_c: Vec<f32>,
}

impl Batch {
    /// `n` samples of a unit turning and at rest, in range, at `temp_c(i)`.
    fn new(n: usize, temp_c: impl Fn(usize) -> f32) -> Self {
        let col = |k: usize| -> Vec<f32> {
            (0..n)
                .map(|i| {
                    let s = (0.37 * i as f32 + k as f32).sin();
                    [200.0, -150.0, 2000.0, 0.8, -0.6, 1.0][k] * s
                })
                .collect()
        };
        Self {
            raw: std::array::from_fn(col),
            temp_c: (0..n).map(temp_c).collect(),
        }
    }

    fn input(&self) -> TriadsIn<'_, f32> {
        let r = &self.raw;
        TriadsIn {
            gyro: [&r[0], &r[1], &r[2]],
            accel: [&r[3], &r[4], &r[5]],
            temp_c: &self.temp_c,
        }
    }

    fn len(&self) -> usize {
        self.raw[0].len()
    }

    /// The kernel's outputs and status bits, as the compensator computes them.
    fn run(&self, k: &Kernel<f32>, limits: &RawLimits) -> ([Vec<f32>; 6], Vec<u8>) {
        let n = self.len();
        let mut out: [Vec<f32>; 6] = std::array::from_fn(|_| vec![0.0; n]);
        let mut status = vec![0xffu8; n];
        let [o0, o1, o2, o3, o4, o5] = &mut out;
        let mut output = TriadsOut {
            gyro: [o0, o1, o2],
            accel: [o3, o4, o5],
        };
        let input = self.input();
        k.run(&input, &mut output);
        let flagged = k.flag(limits, &input, &output, &mut status);
        assert_eq!(flagged, status.iter().filter(|&&s| s != 0).count());
        (out, status)
    }

    /// The f64 reference of sample `i` at `temp_c` (raw values as the lanes hold them).
    fn reference(&self, method: Method, c: &Coefficients, i: usize, temp_c: f64) -> [f64; 6] {
        let g = [0, 1, 2].map(|k| self.raw[k][i] as f64);
        let a = [3, 4, 5].map(|k| self.raw[k][i] as f64);
        let (rg, ra) = compensate_f64(method, c, g, a, Some(temp_c));
        [rg[0], rg[1], rg[2], ra[0], ra[1], ra[2]]
    }
}

/// The thermal example (calibrated 0 … 70 °C) with a small gyro g-sensitivity: `G` in
/// °/s per g, `H = −S_g G` its traditional counterpart.
fn thermal_with_g() -> Coefficients {
    let mut c = thermal_example().unwrap();
    let g = Matrix3::new(0.02, -0.01, 0.005, 0.0, 0.03, -0.02, 0.01, 0.0, 0.04);
    c.g_sensitivity = Some(GSensitivity {
        direct: g,
        traditional: -(c.traditional.gyro.s * g),
        direct_sigma: None,
        traditional_sigma: None,
    });
    c
}

/// Largest |a − b| / (1 + |b|).
fn relative(a: f32, b: f64) -> f64 {
    (a as f64 - b).abs() / (1.0 + b.abs())
}

/// inverse-cached may reuse an inverse computed up to its quantum (0.01 °C) away.
fn tolerance(method: Method) -> f64 {
    if method == Method::InverseCached {
        1e-5
    } else {
        3e-6
    }
}

/// Hostile temperatures (finite, far outside), their expected edge, and samples just
/// inside the valid range that stay unflagged.
const HOSTILE_C: [f32; 10] = [
    1e30,
    -1e30,
    3.4e38,
    f32::MAX,
    -f32::MAX,
    1e6,
    -1e6,
    80.0,
    -20.0,
    75.5,
];

#[test]
fn the_valid_range_is_the_calibrated_span_widened_by_the_margin() {
    let c = thermal_example().unwrap();
    let want = [0.0 - RANGE_MARGIN_C, 70.0 + RANGE_MARGIN_C];
    for m in Method::ALL_COMPENSATING {
        assert_eq!(valid_temperature_range_c(m, &c), Some(want), "{m}");
        assert_eq!(
            Kernel::<f32>::new(m, &c)
                .unwrap()
                .valid_temperature_range_c(),
            Some(want)
        );
    }
    assert_eq!(valid_temperature_range_c(Method::Relay, &c), None);
    let constant = ImuTruth::default_unit().exact_coefficients().unwrap();
    assert_eq!(valid_temperature_range_c(Method::Direct, &constant), None);
    // Terms without a stated range: the industrial range the reader checked them over.
    let mut open = c.clone();
    for t in [&mut open.thermal.gyro, &mut open.thermal.accel] {
        for terms in [&mut t.direct, &mut t.traditional].into_iter().flatten() {
            terms.t_range_c = None;
        }
    }
    assert_eq!(
        valid_temperature_range_c(Method::Direct, &open),
        Some([-40.0, 85.0])
    );
}

/// Defect: 1e30 °C gave NaN with status 0, 1e6 °C 6.3e8 rad/s with status 0.
#[test]
fn a_temperature_outside_the_range_is_compensated_at_its_edge_and_flagged() {
    let limits = RawLimits::default_unit();
    // Longer than the clamped path's chunk, hostile samples on both sides of a chunk
    // boundary, and in-range samples at the edges themselves.
    let n = 2500;
    let hostile: Vec<usize> = (0..HOSTILE_C.len()).map(|j| 3 + 251 * j).collect();
    let temp = |i: usize| match hostile.iter().position(|&h| h == i) {
        Some(j) => HOSTILE_C[j],
        None if i.is_multiple_of(97) => [-5.0, 75.0][i % 2],
        None => 20.0 + 30.0 * (i as f32 / n as f32),
    };
    let batch = Batch::new(n, temp);
    for coeffs in [thermal_example().unwrap(), thermal_with_g()] {
        let [lo, hi] = valid_temperature_range_c(Method::Direct, &coeffs).unwrap();
        for method in Method::ALL_COMPENSATING {
            for isa in ISAS {
                let k = Kernel::<f32>::with_isa(method, &coeffs, isa).unwrap();
                let (out, status) = batch.run(&k, &limits);
                for i in 0..n {
                    let t = batch.temp_c[i] as f64;
                    let outside = hostile.contains(&i);
                    let want = if outside { TEMPERATURE_OUT_OF_RANGE } else { 0 };
                    assert_eq!(status[i], want, "{method} {isa:?} sample {i} at {t} °C");
                    let edge = t.max(lo).min(hi);
                    let r = batch.reference(method, &coeffs, i, edge);
                    for c in 0..6 {
                        let e = relative(out[c][i], r[c]);
                        assert!(
                            e < tolerance(method),
                            "{method} {isa:?} sample {i} at {t} °C, output {c}: {} \
                             against {} at {edge} °C ({e:e})",
                            out[c][i],
                            r[c]
                        );
                    }
                }
            }
        }
    }
}

/// The clamped path keeps the batch's other rules: samples past the end of `temp_c`
/// at the reference temperature and unknown, a NaN temperature non-finite and unknown.
#[test]
fn clamping_keeps_missing_and_non_finite_temperatures_as_they_were() {
    let limits = RawLimits::default_unit();
    let coeffs = thermal_example().unwrap();
    let mut batch = Batch::new(1500, |i| if i == 10 { 1e30 } else { 30.0 });
    batch.temp_c[11] = f32::NAN;
    batch.temp_c[12] = f32::INFINITY;
    batch.temp_c[13] = f32::NEG_INFINITY;
    batch.temp_c.truncate(1200);
    let mut at_ref = coeffs.clone();
    at_ref.thermal = Default::default();
    for method in Method::ALL_COMPENSATING {
        let k = Kernel::<f32>::new(method, &coeffs).unwrap();
        let (out, status) = batch.run(&k, &limits);
        assert_eq!(status[10], TEMPERATURE_OUT_OF_RANGE, "{method}");
        for i in 11..14 {
            assert_eq!(
                status[i],
                TEMPERATURE_UNKNOWN | NON_FINITE_GYRO | NON_FINITE_ACCEL,
                "{method} sample {i}"
            );
            assert!(out.iter().all(|c| !c[i].is_finite()), "{method} {i}");
        }
        assert!(status[14..1200].iter().all(|&s| s == 0), "{method}");
        assert!(status[1200..].iter().all(|&s| s == TEMPERATURE_UNKNOWN));
        let constant = Kernel::<f32>::new(method, &at_ref).unwrap();
        let mut without = Batch::new(1500, |_| 0.0);
        without.temp_c.clear();
        let (plain, _) = without.run(&constant, &limits);
        for c in 0..6 {
            assert_eq!(out[c][1200..], plain[c][1200..], "{method} output {c}");
        }
    }
}

/// The non-finite bits of sample `i` of finite raw values: exactly those of the
/// triads whose outputs are not finite.
fn output_bits(out: &[Vec<f32>; 6], i: usize) -> u8 {
    let bad = |c: std::ops::Range<usize>| c.into_iter().any(|c| !out[c][i].is_finite());
    ((bad(0..3) as u8) * NON_FINITE_GYRO) | ((bad(3..6) as u8) * NON_FINITE_ACCEL)
}

/// Defect: ax = 3e38 with constant coefficients gave ±inf flagged "saturated" only.
#[test]
fn a_raw_value_that_overflows_once_scaled_is_flagged_non_finite_too() {
    let limits = RawLimits::default_unit();
    let plain = ImuTruth::default_unit().exact_coefficients().unwrap();
    let mut with_g = plain.clone();
    with_g.g_sensitivity = thermal_with_g().g_sensitivity;
    let mut batch = Batch::new(64, |_| 25.0);
    batch.temp_c.clear();
    // 3e38 g is 2.9e39 m/s²: beyond f32. −f32::MAX °/s is −5.9e36 rad/s: finite. 1e37 g
    // is 9.8e37 m/s²: finite.
    batch.raw[3][5] = 3e38;
    batch.raw[0][9] = -f32::MAX;
    batch.raw[5][20] = 1e37;
    for (coeffs, g) in [(&plain, false), (&with_g, true)] {
        for method in METHODS {
            for isa in ISAS {
                let k = Kernel::<f32>::with_isa(method, coeffs, isa).unwrap();
                let (out, status) = batch.run(&k, &limits);
                let ctx = format!("{method} {isa:?} g-sensitivity {g}");
                if method != Method::Relay {
                    assert!(out[3..].iter().any(|c| !c[5].is_finite()), "{ctx}");
                    assert!(status[5] & NON_FINITE_ACCEL != 0, "{ctx}");
                }
                // The relay passes the raw values on: finite, saturated only.
                assert_eq!(status[5], SATURATED_ACCEL | output_bits(&out, 5), "{ctx}");
                assert_eq!(status[9], SATURATED_GYRO | output_bits(&out, 9), "{ctx}");
                assert_eq!(status[20], SATURATED_ACCEL, "{ctx}");
                assert!(out.iter().all(|c| c[20].is_finite()), "{ctx}");
                for i in (0..64).filter(|i| ![5, 9, 20].contains(i)) {
                    assert_eq!(status[i], 0, "{ctx} sample {i}");
                }
            }
        }
    }
}

fn hostile_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -400.0f32..400.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-3e38f32),
        1 => -1e38f32..1e38,
        1 => Just(1e30f32),
    ]
}

fn hostile_temperature() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -10.0f32..80.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1e30f32),
        1 => Just(f32::MAX),
        1 => -1e7f32..1e7,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Status 0 means six finite outputs; a non-finite output always has its triad's
    /// bit; the out-of-range bit exactly for finite temperatures outside the range.
    #[test]
    fn a_good_status_means_finite_outputs(
        rows in prop::collection::vec(
            (prop::array::uniform6(hostile_value()), hostile_temperature()),
            1..80,
        ),
        thermal in any::<bool>(),
    ) {
        let coeffs = if thermal {
            thermal_with_g()
        } else {
            ImuTruth::default_unit().exact_coefficients().unwrap()
        };
        let batch = Batch {
            raw: std::array::from_fn(|k| rows.iter().map(|r| r.0[k]).collect()),
            temp_c: rows.iter().map(|r| r.1).collect(),
        };
        let limits = RawLimits::default_unit();
        for method in METHODS {
            let k = Kernel::<f32>::new(method, &coeffs).unwrap();
            let (out, status) = batch.run(&k, &limits);
            let range = k.valid_temperature_range_c();
            for i in 0..batch.len() {
                let bits = output_bits(&out, i);
                prop_assert_eq!(status[i] & bits, bits, "{} sample {}", method, i);
                let t = batch.temp_c[i];
                let outside = range.is_some_and(|[lo, hi]| {
                    t.is_finite() && !((lo as f32..=hi as f32).contains(&t))
                });
                prop_assert_eq!(status[i] & TEMPERATURE_OUT_OF_RANGE != 0, outside);
            }
        }
    }
}
