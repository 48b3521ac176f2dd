//! Structure-of-arrays batch loops, written so that LLVM vectorises them: every loop
//! runs over equal-length slices re-sliced to the batch length (no bounds checks), one
//! triad's three outputs at a time, no branches.
//!
//! The loops are generic over the lane type ([`Lane`]: f32, f64) and over how a
//! multiply-add is computed ([`MulAdd`]): [`Fused`] (one FMA instruction; only used
//! inside functions compiled with the `fma` target feature) or [`Separate`] (a multiply
//! then an add, for CPUs without FMA; Rust never fuses these by itself).

use super::g_sensitivity::fold_lanes;
use super::{Affine, Affine6, Forward, TriadsIn, TriadsOut};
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

/// What a kernel does to one triad. A trait rather than a closure: closures are not
/// reliably inlined into the `#[target_feature]` function, and a `mul_add` outside it
/// is a library call.
trait TriadMap<T> {
    fn map(&self, x: T, y: T, z: T) -> [T; 3];
}

struct AffineMap<'a, T, F>(&'a Affine<T>, std::marker::PhantomData<F>);

impl<T: Lane, F: MulAdd> TriadMap<T> for AffineMap<'_, T, F> {
    #[inline(always)]
    fn map(&self, x: T, y: T, z: T) -> [T; 3] {
        let Affine { m, b } = self.0;
        // Written out, not `[0, 1, 2].map(..)`: see the trait's note on closures.
        [
            row::<T, F>(m, 0, x, y, z, b[0]),
            row::<T, F>(m, 1, x, y, z, b[1]),
            row::<T, F>(m, 2, x, y, z, b[2]),
        ]
    }
}

struct InverseMap<'a, T, F>(&'a Forward<T>, std::marker::PhantomData<F>);

impl<T: Lane, F: MulAdd> TriadMap<T> for InverseMap<'_, T, F> {
    #[inline(always)]
    fn map(&self, x: T, y: T, z: T) -> [T; 3] {
        let Forward { s, c } = self.0;
        let inv = invert3::<T, F>(std::hint::black_box(s));
        times::<T, F>(&inv, x - c[0], y - c[1], z - c[2])
    }
}

/// `inv · (dx, dy, dz)`: the traditional model's solve once its inverse is known.
#[inline(always)]
fn times<T: Lane, F: MulAdd>(inv: &[[T; 3]; 3], dx: T, dy: T, dz: T) -> [T; 3] {
    let zero = T::default();
    [
        row::<T, F>(inv, 0, dx, dy, dz, zero),
        row::<T, F>(inv, 1, dx, dy, dz, zero),
        row::<T, F>(inv, 2, dx, dy, dz, zero),
    ]
}

/// Apply `f` to every triad of three input columns, writing three output columns.
///
/// The six slices are separate parameters on purpose: LLVM keeps their no-alias
/// guarantee through inlining only for function arguments; without it the vectoriser
/// adds runtime overlap checks. Everything is cut to the shortest length first, so the
/// loop has no bounds checks.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn map_triads<T: Lane>(
    x: &[T],
    y: &[T],
    z: &[T],
    o0: &mut [T],
    o1: &mut [T],
    o2: &mut [T],
    f: &impl TriadMap<T>,
) {
    let n = x
        .len()
        .min(y.len())
        .min(z.len())
        .min(o0.len())
        .min(o1.len())
        .min(o2.len());
    let (x, y, z) = (&x[..n], &y[..n], &z[..n]);
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    for i in 0..n {
        let [a, b, c] = f.map(x[i], y[i], z[i]);
        o0[i] = a;
        o1[i] = b;
        o2[i] = c;
    }
}

/// Row `r` of `m · (x, y, z) + offset` with three multiply-adds.
#[inline(always)]
fn row<T: Lane, F: MulAdd>(m: &[[T; 3]; 3], r: usize, x: T, y: T, z: T, offset: T) -> T {
    F::madd(m[r][2], z, F::madd(m[r][1], y, F::madd(m[r][0], x, offset)))
}

/// [`map_triads`] over one triad's three input and three output axes.
#[inline(always)]
fn map_triad<T: Lane>(input: [&[T]; 3], output: [&mut [T]; 3], f: &impl TriadMap<T>) {
    let [x, y, z] = input;
    let [o0, o1, o2] = output;
    map_triads(x, y, z, o0, o1, o2, f);
}

/// `out = m · in + b` over one triad's three axes.
#[inline(always)]
pub fn affine_triad<T: Lane, F: MulAdd>(a: &Affine<T>, input: [&[T]; 3], output: [&mut [T]; 3]) {
    map_triad(
        input,
        output,
        &AffineMap::<T, F>(a, std::marker::PhantomData),
    );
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
    map_triad(
        input,
        output,
        &InverseMap::<T, F>(f, std::marker::PhantomData),
    );
}

/// Copy one triad's three axes (the relay baseline).
#[inline(always)]
pub fn copy_triad<T: Lane>(input: [&[T]; 3], output: [&mut [T]; 3]) {
    for (src, dst) in input.iter().zip(output) {
        let n = src.len().min(dst.len());
        dst[..n].copy_from_slice(&src[..n]);
    }
}

/// What a kernel does to one sample's six raw inputs (gyro x, y, z, accel x, y, z)
/// for one output triad.
trait SixMap<T> {
    fn map(&self, n: [T; 6]) -> [T; 3];
}

/// [`map_triads`] with six input columns (separate arguments for the same no-alias
/// reason).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn map_six<T: Lane>(
    x: &[T],
    y: &[T],
    z: &[T],
    u: &[T],
    v: &[T],
    w: &[T],
    o0: &mut [T],
    o1: &mut [T],
    o2: &mut [T],
    f: &impl SixMap<T>,
) {
    let n = x
        .len()
        .min(y.len())
        .min(z.len())
        .min(u.len())
        .min(v.len())
        .min(w.len())
        .min(o0.len())
        .min(o1.len())
        .min(o2.len());
    let (x, y, z) = (&x[..n], &y[..n], &z[..n]);
    let (u, v, w) = (&u[..n], &v[..n], &w[..n]);
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    for i in 0..n {
        let [a, b, c] = f.map([x[i], y[i], z[i], u[i], v[i], w[i]]);
        o0[i] = a;
        o1[i] = b;
        o2[i] = c;
    }
}

#[inline(always)]
fn map_six_triads<T: Lane>(
    first: [&[T]; 3],
    second: [&[T]; 3],
    output: [&mut [T]; 3],
    f: &impl SixMap<T>,
) {
    let ([x, y, z], [u, v, w]) = (first, second);
    let [o0, o1, o2] = output;
    map_six(x, y, z, u, v, w, o0, o1, o2, f);
}

/// Row `r` of `m · n + offset` with six multiply-adds (gyro columns first).
#[inline(always)]
fn row6<T: Lane, F: MulAdd>(m: &[[T; 6]; 3], r: usize, n: &[T; 6], offset: T) -> T {
    let m = &m[r];
    let acc = F::madd(m[2], n[2], F::madd(m[1], n[1], F::madd(m[0], n[0], offset)));
    F::madd(m[5], n[5], F::madd(m[4], n[4], F::madd(m[3], n[3], acc)))
}

/// `m · n + b` of an [`Affine6`] for one sample.
#[inline(always)]
fn apply6<T: Lane, F: MulAdd>(a: &Affine6<T>, n: &[T; 6]) -> [T; 3] {
    [
        row6::<T, F>(&a.m, 0, n, a.b[0]),
        row6::<T, F>(&a.m, 1, n, a.b[1]),
        row6::<T, F>(&a.m, 2, n, a.b[2]),
    ]
}

struct Affine6Map<'a, T, F>(&'a Affine6<T>, std::marker::PhantomData<F>);

impl<T: Lane, F: MulAdd> SixMap<T> for Affine6Map<'_, T, F> {
    #[inline(always)]
    fn map(&self, n: [T; 6]) -> [T; 3] {
        apply6::<T, F>(self.0, &n)
    }
}

/// `out = m · (gyro in, accel in) + b` over the six raw columns: the gyro with its
/// g-sensitivity folded in.
#[inline(always)]
pub fn affine6_triad<T: Lane, F: MulAdd>(
    a: &Affine6<T>,
    gyro: [&[T]; 3],
    accel: [&[T]; 3],
    output: [&mut [T]; 3],
) {
    map_six_triads(
        gyro,
        accel,
        output,
        &Affine6Map::<T, F>(a, std::marker::PhantomData),
    );
}

/// `N_g − H f`: the raw gyro with the g-sensitivity taken out (`f` in m/s², `H` in
/// raw units per m/s²).
struct MinusH<'a, T, F>(&'a [[T; 3]; 3], std::marker::PhantomData<F>);

impl<T: Lane, F: MulAdd> SixMap<T> for MinusH<'_, T, F> {
    #[inline(always)]
    fn map(&self, n: [T; 6]) -> [T; 3] {
        let zero = T::default();
        let h = self.0;
        [
            n[0] - row::<T, F>(h, 0, n[3], n[4], n[5], zero),
            n[1] - row::<T, F>(h, 1, n[3], n[4], n[5], zero),
            n[2] - row::<T, F>(h, 2, n[3], n[4], n[5], zero),
        ]
    }
}

/// One triad's loop over samples `[from, from + input.len())` of a batch, on inputs
/// prepared by the caller (see [`gyro_after_h`]).
pub trait TriadStep<T> {
    /// Compensate `input` into `output` (equal lengths); `from` is where they start
    /// in the batch (for per-sample columns such as the temperature).
    fn step<F: MulAdd>(&self, input: [&[T]; 3], from: usize, output: [&mut [T]; 3]);
}

/// The constant traditional gyro, inverted per sample.
pub struct ForwardStep<'a, T>(pub &'a Forward<T>);

impl<T: Lane> TriadStep<T> for ForwardStep<'_, T> {
    #[inline(always)]
    fn step<F: MulAdd>(&self, input: [&[T]; 3], _from: usize, output: [&mut [T]; 3]) {
        inverse_per_sample_triad::<T, F>(self.0, input, output);
    }
}

/// Samples per chunk of [`gyro_after_h`]'s scratch (on the stack: 768 bytes of f32).
const H_CHUNK: usize = 64;

/// The traditional gyro with g-sensitivity, after the accelerometer: `N_g − H f` into
/// a scratch chunk, then `step` (the gyro's own loop) from it into `gout`. `force`:
/// the accelerometer's output of the same samples, m/s².
#[inline(always)]
pub fn gyro_after_h<T: Lane, F: MulAdd>(
    h: &[[T; 3]; 3],
    gyro: [&[T]; 3],
    force: [&[T]; 3],
    gout: [&mut [T]; 3],
    step: &impl TriadStep<T>,
) {
    let n = shortest3(&gyro)
        .min(shortest3(&force))
        .min(gout.iter().map(|s| s.len()).min().unwrap_or(0));
    let [o0, o1, o2] = gout;
    let mut scratch = [[T::default(); H_CHUNK]; 3];
    let mut from = 0;
    while from < n {
        let to = (from + H_CHUNK).min(n);
        let [s0, s1, s2] = &mut scratch;
        let (s0, s1, s2) = (
            &mut s0[..to - from],
            &mut s1[..to - from],
            &mut s2[..to - from],
        );
        map_six_triads(
            gyro.map(|c| &c[from..to]),
            force.map(|c| &c[from..to]),
            [&mut *s0, &mut *s1, &mut *s2],
            &MinusH::<T, F>(h, std::marker::PhantomData),
        );
        step.step::<F>(
            [&*s0, &*s1, &*s2],
            from,
            [&mut o0[from..to], &mut o1[from..to], &mut o2[from..to]],
        );
        from = to;
    }
}

fn shortest3<T>(cols: &[&[T]; 3]) -> usize {
    cols.iter().map(|s| s.len()).min().unwrap_or(0)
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
        super::Prepared::AffineG { gyro, accel } => {
            affine6_triad::<T, F>(gyro, gin, ain, gout);
            affine_triad::<T, F>(accel, ain, aout);
        }
        super::Prepared::ForwardG { gyro, accel, h } => {
            let [a0, a1, a2] = aout;
            inverse_per_sample_triad::<T, F>(accel, ain, [&mut *a0, &mut *a1, &mut *a2]);
            gyro_after_h::<T, F>(h, gin, [&*a0, &*a1, &*a2], gout, &ForwardStep(gyro));
        }
    }
}

/// Coefficients that are polynomials in the temperature offset, in the lane type and
/// wire units: `p(T) = Σ_{j=0..=degree} coef[j] ΔT^j` with `ΔT = T − t_ref_c`, for the
/// twelve numbers of one triad's model — a row-major 3×3 matrix (indices 0..9) and a
/// 3-vector (9..12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly<T> {
    /// Reference temperature, °C.
    pub t_ref_c: T,
    /// Highest power of `ΔT` (1 to [`crate::thermal::MAX_DEGREE`]).
    pub degree: usize,
    /// `coef[0]`: the values at `t_ref_c`; `coef[j]`: the terms per °C^j (zero beyond
    /// `degree`).
    pub coef: [[T; 12]; crate::thermal::MAX_DEGREE + 1],
}

/// Horner's rule for all twelve polynomials at once: `D` is the degree, a constant so
/// that the loop over powers unrolls and each of the twelve stays in a vector register
/// (one lane per sample).
#[inline(always)]
fn horner12<T: Lane, F: MulAdd, const D: usize>(p: &Poly<T>, dt: T) -> [T; 12] {
    let mut acc = p.coef[D];
    for j in (0..D).rev() {
        for (a, &c) in acc.iter_mut().zip(&p.coef[j]) {
            *a = F::madd(*a, dt, c);
        }
    }
    acc
}

/// The matrix (first nine) of twelve polynomial values, row-major.
#[inline(always)]
fn matrix_of<T: Copy>(v: &[T; 12]) -> [[T; 3]; 3] {
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

/// What a thermal kernel does to one triad at one temperature.
trait TriadMapT<T> {
    fn map(&self, x: T, y: T, z: T, temp_c: T) -> [T; 3];
}

/// `K(T) N + b(T)` with `K(T)`, `b(T)` evaluated for this sample: the direct model over
/// temperature, no inverse.
struct ThermalAffineMap<'a, T, F, const D: usize>(&'a Poly<T>, std::marker::PhantomData<F>);

impl<T: Lane, F: MulAdd, const D: usize> TriadMapT<T> for ThermalAffineMap<'_, T, F, D> {
    #[inline(always)]
    fn map(&self, x: T, y: T, z: T, temp_c: T) -> [T; 3] {
        let v = horner12::<T, F, D>(self.0, temp_c - self.0.t_ref_c);
        let m = matrix_of(&v);
        [
            row::<T, F>(&m, 0, x, y, z, v[9]),
            row::<T, F>(&m, 1, x, y, z, v[10]),
            row::<T, F>(&m, 2, x, y, z, v[11]),
        ]
    }
}

/// `S(T)⁻¹ (N − c(T))` with `S(T)`, `c(T)` evaluated and `S(T)` inverted for this
/// sample: the traditional model over temperature, exact. No `black_box` is needed
/// (unlike [`inverse_per_sample_triad`]): `S(T)` differs from sample to sample, so
/// nothing can be hoisted, and the inverse vectorises across samples like the rest.
struct ThermalInverseMap<'a, T, F, const D: usize>(&'a Poly<T>, std::marker::PhantomData<F>);

impl<T: Lane, F: MulAdd, const D: usize> TriadMapT<T> for ThermalInverseMap<'_, T, F, D> {
    #[inline(always)]
    fn map(&self, x: T, y: T, z: T, temp_c: T) -> [T; 3] {
        let v = horner12::<T, F, D>(self.0, temp_c - self.0.t_ref_c);
        let inv = invert3::<T, F>(&matrix_of(&v));
        times::<T, F>(&inv, x - v[9], y - v[10], z - v[11])
    }
}

/// [`map_triads`] with a fourth input column, the temperature (separate arguments for
/// the same no-alias reason).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn map_triads_t<T: Lane>(
    x: &[T],
    y: &[T],
    z: &[T],
    t: &[T],
    o0: &mut [T],
    o1: &mut [T],
    o2: &mut [T],
    f: &impl TriadMapT<T>,
) {
    let n = x
        .len()
        .min(y.len())
        .min(z.len())
        .min(t.len())
        .min(o0.len())
        .min(o1.len())
        .min(o2.len());
    let (x, y, z, t) = (&x[..n], &y[..n], &z[..n], &t[..n]);
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    for i in 0..n {
        let [a, b, c] = f.map(x[i], y[i], z[i], t[i]);
        o0[i] = a;
        o1[i] = b;
        o2[i] = c;
    }
}

#[inline(always)]
fn map_triad_t<T: Lane>(
    input: [&[T]; 3],
    temp_c: &[T],
    output: [&mut [T]; 3],
    f: &impl TriadMapT<T>,
) {
    let [x, y, z] = input;
    let [o0, o1, o2] = output;
    map_triads_t(x, y, z, temp_c, o0, o1, o2, f);
}

/// `out = K(T) in + b(T)` over one triad, `T` per sample (°C).
#[inline(always)]
pub fn thermal_affine_triad<T: Lane, F: MulAdd>(
    p: &Poly<T>,
    input: [&[T]; 3],
    temp_c: &[T],
    output: [&mut [T]; 3],
) {
    use std::marker::PhantomData as P;
    match p.degree {
        1 => map_triad_t(input, temp_c, output, &ThermalAffineMap::<T, F, 1>(p, P)),
        2 => map_triad_t(input, temp_c, output, &ThermalAffineMap::<T, F, 2>(p, P)),
        _ => map_triad_t(input, temp_c, output, &ThermalAffineMap::<T, F, 3>(p, P)),
    }
}

/// `out = S(T)⁻¹ (in − c(T))` over one triad, `S(T)` inverted for every sample.
#[inline(always)]
pub fn thermal_inverse_triad<T: Lane, F: MulAdd>(
    p: &Poly<T>,
    input: [&[T]; 3],
    temp_c: &[T],
    output: [&mut [T]; 3],
) {
    use std::marker::PhantomData as P;
    match p.degree {
        1 => map_triad_t(input, temp_c, output, &ThermalInverseMap::<T, F, 1>(p, P)),
        2 => map_triad_t(input, temp_c, output, &ThermalInverseMap::<T, F, 2>(p, P)),
        _ => map_triad_t(input, temp_c, output, &ThermalInverseMap::<T, F, 3>(p, P)),
    }
}

/// `K(T)`, `b(T)` of one triad at one temperature, with exactly the operations (and so
/// the roundings) of [`thermal_affine_triad`]'s per-sample evaluation: a run of samples
/// at this temperature gives the same bits either way.
#[inline(always)]
pub fn poly_affine_at<T: Lane, F: MulAdd>(p: &Poly<T>, temp_c: T) -> Affine<T> {
    let dt = temp_c - p.t_ref_c;
    let v = match p.degree {
        1 => horner12::<T, F, 1>(p, dt),
        2 => horner12::<T, F, 2>(p, dt),
        _ => horner12::<T, F, 3>(p, dt),
    };
    Affine {
        m: matrix_of(&v),
        b: [v[9], v[10], v[11]],
    }
}

/// How many samples differ in temperature from the one before (`==`, so NaN always
/// differs): vectorised, to decide between per-run and per-sample evaluation.
#[inline(always)]
pub fn temperature_changes<T: Lane>(temp_c: &[T]) -> usize {
    let (a, b) = (
        &temp_c[..temp_c.len().saturating_sub(1)],
        temp_c.get(1..).unwrap_or(&[]),
    );
    // Counted in u32 lanes (twice the lanes of usize per vector), per chunk so that
    // no count can overflow.
    a.chunks(1 << 16)
        .zip(b.chunks(1 << 16))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x != y) as u32).sum::<u32>() as usize)
        .sum()
}

/// Samples of a fixed block: 16 f32 lanes fill one AVX-512 register (two AVX2 ones).
pub const BLOCK: usize = 16;

/// The block of `BLOCK` samples at `at` of a column (`None` past the end).
#[inline(always)]
fn block_of<T>(s: &[T], at: usize) -> Option<&[T; BLOCK]> {
    s.get(at..)?.first_chunk::<BLOCK>()
}

#[inline(always)]
fn block_of_mut<T>(s: &mut [T], at: usize) -> Option<&mut [T; BLOCK]> {
    s.get_mut(at..)?.first_chunk_mut::<BLOCK>()
}

/// [`map_triads_t`] over exactly one block.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn map_block_t<T: Lane>(
    x: &[T; BLOCK],
    y: &[T; BLOCK],
    z: &[T; BLOCK],
    t: &[T; BLOCK],
    o0: &mut [T; BLOCK],
    o1: &mut [T; BLOCK],
    o2: &mut [T; BLOCK],
    f: &impl TriadMapT<T>,
) {
    for i in 0..BLOCK {
        let [a, b, c] = f.map(x[i], y[i], z[i], t[i]);
        o0[i] = a;
        o1[i] = b;
        o2[i] = c;
    }
}

/// `out = K(T) in + b(T)` over the block at `at` of one triad, `T` per sample.
#[inline(always)]
pub fn thermal_affine_block<T: Lane, F: MulAdd>(
    p: &Poly<T>,
    input: [&[T]; 3],
    temp_c: &[T],
    output: [&mut [T]; 3],
    at: usize,
) {
    let [x, y, z] = input;
    let [o0, o1, o2] = output;
    if let (Some(x), Some(y), Some(z), Some(t), Some(o0), Some(o1), Some(o2)) = (
        block_of(x, at),
        block_of(y, at),
        block_of(z, at),
        block_of(temp_c, at),
        block_of_mut(o0, at),
        block_of_mut(o1, at),
        block_of_mut(o2, at),
    ) {
        use std::marker::PhantomData as P;
        match p.degree {
            1 => map_block_t(x, y, z, t, o0, o1, o2, &ThermalAffineMap::<T, F, 1>(p, P)),
            2 => map_block_t(x, y, z, t, o0, o1, o2, &ThermalAffineMap::<T, F, 2>(p, P)),
            _ => map_block_t(x, y, z, t, o0, o1, o2, &ThermalAffineMap::<T, F, 3>(p, P)),
        }
    }
}

/// What a thermal kernel does to both triads of one sample at one temperature.
trait PairMapT<T> {
    fn map(&self, n: [T; 6], temp_c: T) -> [T; 6];
}

/// `direct` with g-sensitivity over temperature, per sample: `K(T)`, `b(T)` of both
/// triads by Horner, folded with `G` ([`fold_lanes`]), then the 3×6 gyro map and the
/// accelerometer's map — the operations of a run of equal temperatures (fold once,
/// then [`affine6_triad`]), so per run and per sample give the same bits. Both
/// polynomials have degree `D`.
struct ThermalDirectGMap<'a, T, F, const D: usize> {
    gyro: &'a Poly<T>,
    accel: &'a Poly<T>,
    g_wire: &'a [[T; 3]; 3],
    _f: std::marker::PhantomData<F>,
}

impl<T: Lane, F: MulAdd, const D: usize> PairMapT<T> for ThermalDirectGMap<'_, T, F, D> {
    #[inline(always)]
    fn map(&self, n: [T; 6], temp_c: T) -> [T; 6] {
        let ag = affine_of(&horner12::<T, F, D>(self.gyro, temp_c - self.gyro.t_ref_c));
        let aa = affine_of(&horner12::<T, F, D>(
            self.accel,
            temp_c - self.accel.t_ref_c,
        ));
        let folded = fold_lanes::<T, F>(&ag, &aa, self.g_wire);
        let [w0, w1, w2] = apply6::<T, F>(&folded, &n);
        let m = &aa.m;
        [
            w0,
            w1,
            w2,
            row::<T, F>(m, 0, n[3], n[4], n[5], aa.b[0]),
            row::<T, F>(m, 1, n[3], n[4], n[5], aa.b[1]),
            row::<T, F>(m, 2, n[3], n[4], n[5], aa.b[2]),
        ]
    }
}

/// Twelve polynomial values as an affine map.
#[inline(always)]
fn affine_of<T: Copy>(v: &[T; 12]) -> Affine<T> {
    Affine {
        m: matrix_of(v),
        b: [v[9], v[10], v[11]],
    }
}

/// Both triads of a batch with a temperature column: six raw inputs, six outputs
/// (separate arguments for the no-alias reason of [`map_triads`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn map_pair_t<T: Lane>(
    i: [&[T]; 6],
    t: &[T],
    o0: &mut [T],
    o1: &mut [T],
    o2: &mut [T],
    o3: &mut [T],
    o4: &mut [T],
    o5: &mut [T],
    f: &impl PairMapT<T>,
) {
    let n = i
        .iter()
        .map(|s| s.len())
        .chain([
            t.len(),
            o0.len(),
            o1.len(),
            o2.len(),
            o3.len(),
            o4.len(),
            o5.len(),
        ])
        .min()
        .unwrap_or(0);
    let [x, y, z, u, v, w] = i.map(|s| &s[..n]);
    let t = &t[..n];
    let (o0, o1, o2) = (&mut o0[..n], &mut o1[..n], &mut o2[..n]);
    let (o3, o4, o5) = (&mut o3[..n], &mut o4[..n], &mut o5[..n]);
    for k in 0..n {
        let [a, b, c, d, e, g] = f.map([x[k], y[k], z[k], u[k], v[k], w[k]], t[k]);
        o0[k] = a;
        o1[k] = b;
        o2[k] = c;
        o3[k] = d;
        o4[k] = e;
        o5[k] = g;
    }
}

/// `direct` with g-sensitivity over one stretch of samples, per sample (`gyro` and
/// `accel` of equal degree; see [`ThermalDirectGMap`]).
#[inline(always)]
pub fn thermal_direct_g<T: Lane, F: MulAdd>(
    (gyro, accel): (&Poly<T>, &Poly<T>),
    g_wire: &[[T; 3]; 3],
    input: &TriadsIn<'_, T>,
    gout: [&mut [T]; 3],
    aout: [&mut [T]; 3],
) {
    let [g0, g1, g2] = input.gyro;
    let [a0, a1, a2] = input.accel;
    let cols = [g0, g1, g2, a0, a1, a2];
    let [o0, o1, o2] = gout;
    let [o3, o4, o5] = aout;
    let t = input.temp_c;
    macro_rules! run {
        ($d:literal) => {
            map_pair_t(
                cols,
                t,
                o0,
                o1,
                o2,
                o3,
                o4,
                o5,
                &ThermalDirectGMap::<T, F, $d> {
                    gyro,
                    accel,
                    g_wire,
                    _f: std::marker::PhantomData,
                },
            )
        };
    }
    match gyro.degree {
        1 => run!(1),
        2 => run!(2),
        _ => run!(3),
    }
}

/// The wire-unit maps of both triads at `temp_c` folded with `G`: what a run of equal
/// temperatures of [`thermal_direct_g`] runs through the constant loop.
#[inline(always)]
pub fn poly_affine_g_at<T: Lane, F: MulAdd>(
    (gyro, accel): (&Poly<T>, &Poly<T>),
    g_wire: &[[T; 3]; 3],
    temp_c: T,
) -> super::Prepared<T> {
    let ag = poly_affine_at::<T, F>(gyro, temp_c);
    let aa = poly_affine_at::<T, F>(accel, temp_c);
    super::Prepared::AffineG {
        gyro: fold_lanes::<T, F>(&ag, &aa, g_wire),
        accel: aa,
    }
}
