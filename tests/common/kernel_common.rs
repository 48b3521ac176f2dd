//! What the kernel tests share: the instruction sets every kernel is built for, the
//! tolerances of the f32 and f64 lanes against the f64 reference, and a batch of raw
//! columns (sensor units) with its temperature column (°C) that a kernel runs on.

#![allow(dead_code)]
// Sample `i` is read from seven columns at once: an index is clearer than zips.
#![allow(clippy::needless_range_loop)]

use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::{Isa, Kernel, Lane, Method, TriadsIn, TriadsOut};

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
