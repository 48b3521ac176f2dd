//! What the kernel tests share: the instruction sets every kernel is built for, the
//! tolerances of the f32 and f64 lanes against the f64 reference, and a batch of raw
//! columns (sensor units) with its temperature column (°C) that a kernel runs on.

#![allow(dead_code)]
// Sample `i` is read from seven columns at once: an index is clearer than zips.
#![allow(clippy::needless_range_loop)]

use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::{Isa, Kernel, Lane, Method, TriadsIn, TriadsOut};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Every build of a kernel (the portable one and the two vector ones).
pub const ISAS: [Isa; 3] = [Isa::Portable, Isa::Avx2Fma, Isa::Avx512];
/// f32 lanes: the coefficients, `ΔT` and a few multiply-adds rounded to 2⁻²⁴ each,
/// relative to (1 + |output|).
pub const F32_TOLERANCE: f64 = 3e-6;
/// f64 lanes: the same roundings at 2⁻⁵³.
pub const F64_TOLERANCE: f64 = 1e-12;

/// Six raw columns (gyro x, y, z, accel x, y, z; sensor units) and a temperature
/// column (°C; empty: no temperature).
pub struct Batch<T> {
    pub raw: [Vec<T>; 6],
    pub temp_c: Vec<T>,
}

impl<T: Lane> Batch<T> {
    /// The columns of `samples` and `temps` in the lane type.
    pub fn new(samples: &[[f64; 6]], temps: &[f64]) -> Self {
        Self {
            raw: std::array::from_fn(|k| samples.iter().map(|s| T::from_f64(s[k])).collect()),
            temp_c: temps.iter().map(|&t| T::from_f64(t)).collect(),
        }
    }

    /// The batch as a kernel's input.
    pub fn input(&self) -> TriadsIn<'_, T> {
        let r = &self.raw;
        TriadsIn {
            gyro: [&r[0], &r[1], &r[2]],
            accel: [&r[3], &r[4], &r[5]],
            temp_c: &self.temp_c,
        }
    }

    /// Samples in the batch.
    pub fn len(&self) -> usize {
        self.raw[0].len()
    }

    /// The kernel's output columns.
    pub fn run(&self, kernel: &Kernel<T>) -> [Vec<T>; 6] {
        run_with(&self.input(), |i, o| kernel.run(i, o))
    }

    /// The f64 reference of sample `i` at its temperature (as the lanes hold it).
    pub fn reference(&self, method: Method, coeffs: &Coefficients, i: usize) -> [f64; 6] {
        let g = [0, 1, 2].map(|k| self.raw[k][i].to_f64());
        let a = [3, 4, 5].map(|k| self.raw[k][i].to_f64());
        let t = self.temp_c.get(i).map(|t| t.to_f64());
        let (rg, ra) = compensate_f64(method, coeffs, g, a, t);
        [rg[0], rg[1], rg[2], ra[0], ra[1], ra[2]]
    }
}

/// The output columns of `f` run on `input`.
pub fn run_with<T: Lane>(
    input: &TriadsIn<'_, T>,
    f: impl FnOnce(&TriadsIn<'_, T>, &mut TriadsOut<'_, T>),
) -> [Vec<T>; 6] {
    let n = input.len();
    let mut out: [Vec<T>; 6] = std::array::from_fn(|_| vec![T::default(); n]);
    let [o0, o1, o2, o3, o4, o5] = &mut out;
    let mut output = TriadsOut {
        gyro: [o0, o1, o2],
        accel: [o3, o4, o5],
    };
    f(input, &mut output);
    out
}

/// Largest |kernel − reference| / (1 + |reference|) over the batch; NaN counts as
/// infinite (the worst error).
pub fn worst_error<T: Lane>(
    method: Method,
    coeffs: &Coefficients,
    batch: &Batch<T>,
    out: &[Vec<T>; 6],
) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..batch.len() {
        let r = batch.reference(method, coeffs, i);
        for k in 0..6 {
            let e = (out[k][i].to_f64() - r[k]).abs() / (1.0 + r[k].abs());
            worst = if e.is_nan() {
                f64::INFINITY
            } else {
                worst.max(e)
            };
        }
    }
    worst
}

/// Coefficients of a unit whose two triads are `gyro` and `accel` (traditional
/// model), the direct model their exact inverse; no temperature or g terms.
pub fn coefficients_from(
    gyro: mimu::model::TraditionalModel,
    accel: mimu::model::TraditionalModel,
) -> Coefficients {
    let traditional = mimu::model::Imu { gyro, accel };
    Coefficients {
        direct: traditional.to_direct().unwrap(),
        traditional,
        sigma: None,
        full_scale: None,
        thermal: Default::default(),
        g_sensitivity: None,
        extra: Default::default(),
    }
}

/// `coeffs` with the g-sensitivity `g` (°/s per g) as the direct `G` and its
/// traditional counterpart for the gyro `S_g`: `H = −S_g G`, so both models describe
/// the same sensor at `t_ref_c`.
pub fn with_g(mut coeffs: Coefficients, g: nalgebra::Matrix3<f64>) -> Coefficients {
    coeffs.g_sensitivity = Some(mimu::coeffs::GSensitivity {
        direct: g,
        traditional: -(coeffs.traditional.gyro.s * g),
        direct_sigma: None,
        traditional_sigma: None,
    });
    coeffs
}

/// A triad's traditional model: identity plus scale errors up to `scale_err`,
/// misalignments up to `mis` and a bias up to `bias` (raw units).
pub fn arb_triad(
    scale_err: f64,
    mis: f64,
    bias: f64,
) -> impl Strategy<Value = mimu::model::TraditionalModel> {
    (
        prop::array::uniform9(-1.0f64..1.0),
        prop::array::uniform3(-1.0f64..1.0),
    )
        .prop_map(move |(e, c)| {
            let mut s = nalgebra::Matrix3::identity();
            for r in 0..3 {
                for col in 0..3 {
                    s[(r, col)] += e[3 * r + col] * if r == col { scale_err } else { mis };
                }
            }
            mimu::model::TraditionalModel {
                s,
                c: nalgebra::Vector3::from(c) * bias,
            }
        })
}

/// One raw sample within the unit's ranges: gyro x, y ±300, z ±3600 (°/s), accel
/// ±50 (g) per axis.
pub fn arb_sample() -> impl Strategy<Value = [f64; 6]> {
    (
        -300.0f64..300.0,
        -300.0f64..300.0,
        -3600.0f64..3600.0,
        prop::array::uniform3(-50.0f64..50.0),
    )
        .prop_map(|(gx, gy, gz, a)| [gx, gy, gz, a[0], a[1], a[2]])
}

/// Temperatures in the calibrated range (0–70 °C) in runs of equal readings of 1 to 40
/// samples, so that both the per-sample and the per-run evaluation are exercised
/// (over 64 samples, the traditional methods' scratch chunk, in most batches).
pub fn arb_temps() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec((0.0f64..70.0, 1usize..40), 0..12).prop_map(|runs| {
        runs.into_iter()
            .flat_map(|(t, n)| std::iter::repeat_n(t, n))
            .collect()
    })
}

/// Samples ([`arb_sample`]) with their temperatures ([`arb_temps`]).
pub fn arb_batch() -> impl Strategy<Value = (Vec<[f64; 6]>, Vec<f64>)> {
    arb_temps().prop_flat_map(|temps| {
        let n = temps.len();
        (prop::collection::vec(arb_sample(), n), Just(temps))
    })
}

/// Whether `kernel` on the whole of `batch` gives, bit for bit, what it gives on each
/// sample alone (runs of equal temperature evaluated once must change nothing).
pub fn per_run_matches_per_sample(
    kernel: &Kernel<f32>,
    batch: &Batch<f32>,
) -> Result<(), TestCaseError> {
    let whole = batch.run(kernel);
    for i in 0..batch.len() {
        let one = Batch::<f32> {
            raw: std::array::from_fn(|c| vec![batch.raw[c][i]]),
            temp_c: vec![batch.temp_c[i]],
        };
        let single = one.run(kernel);
        for c in 0..6 {
            prop_assert_eq!(
                whole[c][i].to_bits(),
                single[c][0].to_bits(),
                "sample {} output {}",
                i,
                c
            );
        }
    }
    Ok(())
}
