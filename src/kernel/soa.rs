//! Structure-of-arrays batch loops, written so that LLVM vectorises them: every loop
//! runs over equal-length slices re-sliced to the batch length (no bounds checks), one
//! triad's three outputs at a time, no branches.
//!
//! The loops are generic over the lane type ([`Lane`]: f32, f64) and over how a
//! multiply-add is computed ([`MulAdd`]): [`Fused`] (one FMA instruction; only used
//! inside functions compiled with the `fma` target feature) or [`Separate`] (a multiply
//! then an add, for CPUs without FMA; Rust never fuses these by itself).

use super::{Affine, Forward, TriadsIn, TriadsOut};
use std::ops::{Add, Div, Mul, Sub};

/// A floating-point lane type of the kernels.
pub trait Lane:
    Copy
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Send
    + Sync
    + std::fmt::Debug
    + 'static
{
    /// One.
    const ONE: Self;
    /// Round an f64 to this type.
    fn from_f64(x: f64) -> Self;
    /// Widen to f64.
    fn to_f64(self) -> f64;
    /// `a * b + c` rounded once.
    fn fused_mul_add(a: Self, b: Self, c: Self) -> Self;
}

impl Lane for f32 {
    const ONE: Self = 1.0;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn fused_mul_add(a: Self, b: Self, c: Self) -> Self {
        a.mul_add(b, c)
    }
}

impl Lane for f64 {
    const ONE: Self = 1.0;
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn fused_mul_add(a: Self, b: Self, c: Self) -> Self {
        a.mul_add(b, c)
    }
}

/// How `a * b + c` is computed inside a loop.
pub trait MulAdd {
    /// `a * b + c`.
    fn madd<T: Lane>(a: T, b: T, c: T) -> T;
}

/// One fused multiply-add instruction (requires the `fma` target feature to be fast).
pub struct Fused;
/// A multiply and an add (any CPU).
pub struct Separate;

impl MulAdd for Fused {
    #[inline(always)]
    fn madd<T: Lane>(a: T, b: T, c: T) -> T {
        T::fused_mul_add(a, b, c)
    }
}

impl MulAdd for Separate {
    #[inline(always)]
    fn madd<T: Lane>(a: T, b: T, c: T) -> T {
        a * b + c
    }
}

/// `out = m · in + b` over one triad's three axes.
#[inline(always)]
pub fn affine_triad<T: Lane, F: MulAdd>(a: &Affine<T>, input: [&[T]; 3], output: [&mut [T]; 3]) {
    let n = input
        .iter()
        .map(|s| s.len())
        .chain(output.iter().map(|s| s.len()))
        .min()
        .unwrap_or(0);
    let (x, y, z) = (&input[0][..n], &input[1][..n], &input[2][..n]);
    let [o0, o1, o2] = output;
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    let m = a.m;
    let b = a.b;
    for i in 0..n {
        let (nx, ny, nz) = (x[i], y[i], z[i]);
        o0[i] = F::madd(
            m[0][2],
            nz,
            F::madd(m[0][1], ny, F::madd(m[0][0], nx, b[0])),
        );
        o1[i] = F::madd(
            m[1][2],
            nz,
            F::madd(m[1][1], ny, F::madd(m[1][0], nx, b[1])),
        );
        o2[i] = F::madd(
            m[2][2],
            nz,
            F::madd(m[2][1], ny, F::madd(m[2][0], nx, b[2])),
        );
    }
}

/// The inverse of a 3×3 matrix by its adjugate, `adj(s) / det(s)`: what a system pays
/// for each triad when `s` can change between triads. No singularity check here: the
/// kernel refuses a singular `s` at construction.
#[inline(always)]
pub fn invert3<T: Lane, F: MulAdd>(s: &[[T; 3]; 3]) -> [[T; 3]; 3] {
    let c00 = s[1][1] * s[2][2] - s[1][2] * s[2][1];
    let c01 = s[1][2] * s[2][0] - s[1][0] * s[2][2];
    let c02 = s[1][0] * s[2][1] - s[1][1] * s[2][0];
    let det = F::madd(s[0][2], c02, F::madd(s[0][1], c01, s[0][0] * c00));
    let r = T::ONE / det;
    [
        [
            c00 * r,
            (s[0][2] * s[2][1] - s[0][1] * s[2][2]) * r,
            (s[0][1] * s[1][2] - s[0][2] * s[1][1]) * r,
        ],
        [
            c01 * r,
            (s[0][0] * s[2][2] - s[0][2] * s[2][0]) * r,
            (s[0][2] * s[1][0] - s[0][0] * s[1][2]) * r,
        ],
        [
            c02 * r,
            (s[0][1] * s[2][0] - s[0][0] * s[2][1]) * r,
            (s[0][0] * s[1][1] - s[0][1] * s[1][0]) * r,
        ],
    ]
}

/// `out = s⁻¹ (in − c)` with `s` inverted again for every triad.
///
/// `std::hint::black_box` hands the optimiser a fresh, opaque reference to `s` in each
/// iteration, exactly as if `s` came from a per-sample model `S(T)`; without it LLVM
/// would hoist the inverse out of the loop, which is the inverse-cached method.
#[inline(always)]
pub fn inverse_per_sample_triad<T: Lane, F: MulAdd>(
    f: &Forward<T>,
    input: [&[T]; 3],
    output: [&mut [T]; 3],
) {
    let n = input
        .iter()
        .map(|s| s.len())
        .chain(output.iter().map(|s| s.len()))
        .min()
        .unwrap_or(0);
    let (x, y, z) = (&input[0][..n], &input[1][..n], &input[2][..n]);
    let [o0, o1, o2] = output;
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    let c = f.c;
    for i in 0..n {
        let s = std::hint::black_box(&f.s);
        let inv = invert3::<T, F>(s);
        let (dx, dy, dz) = (x[i] - c[0], y[i] - c[1], z[i] - c[2]);
        for (r, o) in [&mut o0[i], &mut o1[i], &mut o2[i]].into_iter().enumerate() {
            *o = F::madd(inv[r][2], dz, F::madd(inv[r][1], dy, inv[r][0] * dx));
        }
    }
}

/// Copy one triad's three axes (the relay baseline).
#[inline(always)]
pub fn copy_triad<T: Lane>(input: [&[T]; 3], output: [&mut [T]; 3]) {
    for (src, dst) in input.iter().zip(output) {
        let n = src.len().min(dst.len());
        dst[..n].copy_from_slice(&src[..n]);
    }
}

/// Split an output batch into its two triads' axis slices (reborrowed).
#[inline(always)]
pub fn split_out<'b, T>(out: &'b mut TriadsOut<'_, T>) -> ([&'b mut [T]; 3], [&'b mut [T]; 3]) {
    let [g0, g1, g2] = &mut out.gyro;
    let [a0, a1, a2] = &mut out.accel;
    (
        [&mut **g0, &mut **g1, &mut **g2],
        [&mut **a0, &mut **a1, &mut **a2],
    )
}

/// Both triads of a batch with the given prepared coefficients.
#[inline(always)]
pub fn run_batch<T: Lane, F: MulAdd>(
    prepared: &super::Prepared<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
) {
    let n = input.len().min(output.len());
    let gin = input.gyro.map(|s| &s[..n]);
    let ain = input.accel.map(|s| &s[..n]);
    let (gout, aout) = split_out(output);
    match prepared {
        super::Prepared::Affine { gyro, accel } => {
            affine_triad::<T, F>(gyro, gin, gout);
            affine_triad::<T, F>(accel, ain, aout);
        }
        super::Prepared::Forward { gyro, accel } => {
            inverse_per_sample_triad::<T, F>(gyro, gin, gout);
            inverse_per_sample_triad::<T, F>(accel, ain, aout);
        }
        super::Prepared::Copy => {
            copy_triad(gin, gout);
            copy_triad(ain, aout);
        }
    }
}
