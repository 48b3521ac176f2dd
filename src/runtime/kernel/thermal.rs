//! Kernels for coefficients with temperature terms (format /2), one per method:
//!
//! | method | per sample |
//! |---|---|
//! | `direct` | `K(T)`, `b(T)` by Horner (12 polynomials), then `K(T) N + b(T)`; no inverse. Once per run of equal readings (then the constant loop), else per sample: the same bits |
//! | `inverse-per-sample` | `S(T)`, `c(T)` by Horner, `S(T)⁻¹` by its adjugate, `S(T)⁻¹ (N − c(T))`: the traditional model, exact |
//! | `inverse-cached` | `S(T)⁻¹` and `S(T)⁻¹ c(T)` (f64, then rounded) recomputed only when `T` is more than the quantum away from the temperature they were computed at; between recomputations the constant loop |
//!
//! The first two vectorise across samples (each of the twelve coefficients is a
//! polynomial in `ΔT`, one lane per sample). A triad whose model has no terms keeps its
//! constant loop. A batch without temperatures (`temp_c` empty, or shorter than the
//! batch for the samples past its end) is compensated at each model's reference
//! temperature, with the constant loops; the status bit
//! [`super::status::TEMPERATURE_UNKNOWN`] says so. A sample whose temperature is NaN or
//! infinite gives non-finite outputs in every method and leaves its neighbours and the
//! cache alone.

use super::g_sensitivity::{g_wire_lanes, h_lanes};
use super::soa::{
    affine_triad, copy_triad, gyro_after_h, inverse_per_sample_triad, poly_affine_at,
    poly_affine_g_at, run_batch, split_out, temperature_changes, thermal_affine_block,
    thermal_affine_triad, thermal_direct_g, thermal_inverse_triad, Lane, MulAdd, Poly, TriadStep,
    BLOCK,
};
use super::{affine_lanes, Affine, Method, Prepared, TriadsIn, TriadsOut, WIRE_SCALE};
use crate::coeffs::Coefficients;
use crate::model::{DirectModel, ModelError, TraditionalModel};
use crate::thermal::{TemperatureTerms, TriadThermal, MAX_DEGREE};
use nalgebra::{Matrix3, Vector3};
use std::cell::Cell;

/// Default quantum of `inverse-cached`, °C: the inverse is recomputed when the
/// temperature moves more than this from where it was computed. 0.01 °C is about the
/// resolution of a MEMS unit's temperature sensor; for 200 ppm/°C of scale factor it
/// costs at most 2 ppm of the reading (`mimu bench` measures the error at 0.01, 0.1 and
/// 1 °C).
pub const DEFAULT_TEMP_QUANTUM_C: f64 = 0.01;

/// What one triad's thermal kernel computes.
// Two per kernel, built once: the size difference between variants costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum ThermalTriad<T: Copy> {
    /// The method's model of this triad has no temperature terms: its constant loop.
    Constant,
    /// `K(T) N + b(T)`, evaluated per sample.
    Direct(Poly<T>),
    /// `S(T)⁻¹ (N − c(T))`, inverted per sample (`S` pre-divided by the wire scale).
    InversePerSample(Poly<T>),
    /// The traditional model with a cached inverse.
    InverseCached(CachedInverse<T>),
}

/// The traditional model of one triad with its inverse cached per temperature.
#[derive(Debug, Clone)]
pub struct CachedInverse<T: Copy> {
    terms: TemperatureTerms,
    at_ref: TraditionalModel,
    /// Calibration-domain → wire-units factor.
    scale: f64,
    quantum_c: f64,
    cache: Cell<Option<Cached<T>>>,
    recomputations: Cell<u64>,
}

/// An inverse and the temperature it was computed at.
#[derive(Debug, Clone, Copy)]
struct Cached<T> {
    temp_c: f64,
    affine: Affine<T>,
}

impl<T: Lane> CachedInverse<T> {
    /// `x = S(T)⁻¹ N − S(T)⁻¹ c(T)` in wire units, computed in f64 and rounded once;
    /// NaN where `S(T)` is singular (only possible far outside the calibrated range:
    /// the coefficient file is refused if it happens inside).
    fn at(&self, temp_c: f64) -> Affine<T> {
        let s = self.terms.matrix_at(&self.at_ref.s, temp_c);
        let c = self.terms.vector_at(&self.at_ref.c, temp_c);
        let k = s.try_inverse().unwrap_or_else(|| Matrix3::repeat(f64::NAN));
        affine_lanes(&k, &(-(k * c)), self.scale)
    }

    /// The inverse for a sample at `temp_c` (finite): the cached one if it is within the
    /// quantum, else a new one, cached.
    fn for_temperature(&self, temp_c: f64) -> Cached<T> {
        match self.cache.get() {
            Some(c) if (temp_c - c.temp_c).abs() <= self.quantum_c => c,
            _ => {
                let c = Cached {
                    temp_c,
                    affine: self.at(temp_c),
                };
                self.cache.set(Some(c));
                self.recomputations.set(self.recomputations.get() + 1);
                c
            }
        }
    }

    pub(super) fn set_quantum_c(&mut self, quantum_c: f64) {
        self.quantum_c = quantum_c;
        self.cache.set(None);
    }

    /// How many times the inverse was computed so far.
    pub fn recomputations(&self) -> u64 {
        self.recomputations.get()
    }
}

/// The thermal kernels of both triads.
#[derive(Debug, Clone)]
pub struct Thermal<T: Copy> {
    /// Gyro: raw → rad/s.
    pub gyro: ThermalTriad<T>,
    /// Accel: raw → m/s².
    pub accel: ThermalTriad<T>,
    /// The gyro's g-sensitivity, when the coefficients have one.
    pub g: Option<ThermalG<T>>,
}

/// How the thermal kernels apply the gyro's g-sensitivity (constant over temperature).
#[derive(Debug, Clone)]
pub enum ThermalG<T: Copy> {
    /// `direct`: `G` in wire units (rad/s per m/s²), folded with `K_a(T)`, `b_a(T)`
    /// once per run of equal temperatures, else per sample; both triads are
    /// [`ThermalTriad::Direct`] with polynomials of one degree.
    Direct([[T; 3]; 3]),
    /// The traditional methods: the accelerometer first, then the gyro's own kernel
    /// on `N_g − H f`.
    Traditional {
        /// `H` in raw gyro units per m/s².
        h: [[T; 3]; 3],
        /// The method's constant maps without `H`, for a triad without terms.
        at_ref: Prepared<T>,
    },
}

impl<T: Copy> Thermal<T> {
    pub(super) fn triads_mut(&mut self) -> [&mut ThermalTriad<T>; 2] {
        [&mut self.gyro, &mut self.accel]
    }

    pub(super) fn triads(&self) -> [&ThermalTriad<T>; 2] {
        [&self.gyro, &self.accel]
    }
}

/// Twelve polynomials from a matrix and a vector per power: `(m, v)` at the reference
/// temperature, then each term, scaled into the lane type.
fn poly<T: Lane>(
    terms: &TemperatureTerms,
    at_ref: (&Matrix3<f64>, &Vector3<f64>),
    m_scale: f64,
    v_scale: f64,
) -> Poly<T> {
    let mut coef = [[T::default(); 12]; MAX_DEGREE + 1];
    let powers = std::iter::once(at_ref).chain(terms.matrix.iter().zip(&terms.vector));
    for (dst, (m, v)) in coef.iter_mut().zip(powers) {
        for r in 0..3 {
            for c in 0..3 {
                dst[3 * r + c] = T::from_f64(m[(r, c)] * m_scale);
            }
            dst[9 + r] = T::from_f64(v[r] * v_scale);
        }
    }
    Poly {
        t_ref_c: T::from_f64(terms.t_ref_c),
        degree: terms.degree().clamp(1, MAX_DEGREE),
        coef,
    }
}

fn triad<T: Lane>(
    method: Method,
    th: &TriadThermal,
    direct: &DirectModel,
    traditional: &TraditionalModel,
    scale: f64,
    quantum_c: f64,
) -> ThermalTriad<T> {
    let (d, t) = (th.direct.as_ref(), th.traditional.as_ref());
    match (method, d, t) {
        (Method::Direct, Some(d), _) => {
            ThermalTriad::Direct(poly(d, (&direct.k, &direct.bias), scale, scale))
        }
        (Method::InversePerSample, _, Some(t)) => ThermalTriad::InversePerSample(poly(
            t,
            (&traditional.s, &traditional.c),
            1.0 / scale,
            1.0,
        )),
        (Method::InverseCached, _, Some(t)) => ThermalTriad::InverseCached(CachedInverse {
            terms: t.clone(),
            at_ref: *traditional,
            scale,
            quantum_c,
            cache: Cell::new(None),
            recomputations: Cell::new(0),
        }),
        _ => ThermalTriad::Constant,
    }
}

/// The thermal kernels of `method`, or `None` when its models have no temperature
/// terms (the constant kernel is all there is).
pub(super) fn prepare<T: Lane>(
    method: Method,
    coeffs: &Coefficients,
    quantum_c: f64,
) -> Option<Thermal<T>> {
    let (gs, as_) = WIRE_SCALE;
    let th = &coeffs.thermal;
    let gyro = triad(
        method,
        &th.gyro,
        &coeffs.direct.gyro,
        &coeffs.traditional.gyro,
        gs,
        quantum_c,
    );
    let accel = triad(
        method,
        &th.accel,
        &coeffs.direct.accel,
        &coeffs.traditional.accel,
        as_,
        quantum_c,
    );
    if let (ThermalTriad::Constant, ThermalTriad::Constant) = (&gyro, &accel) {
        return None;
    }
    let g = match (method, &coeffs.g_sensitivity) {
        (_, None) | (Method::Relay, _) => None,
        (Method::Direct, Some(g)) => {
            return Some(direct_with_g(coeffs, g_wire_lanes(&g.direct)));
        }
        (_, Some(g)) => {
            let mut plain = coeffs.clone();
            plain.g_sensitivity = None;
            Some(ThermalG::Traditional {
                h: h_lanes(&g.traditional),
                // The constant maps of coefficients the kernel was built from already.
                at_ref: super::prepare(method, &plain).ok()?,
            })
        }
    };
    Some(Thermal { gyro, accel, g })
}

/// `direct` with g-sensitivity: both triads as polynomials of the same degree (a triad
/// without terms gets zero terms), so that one per-sample loop evaluates both.
fn direct_with_g<T: Lane>(coeffs: &Coefficients, g_wire: [[T; 3]; 3]) -> Thermal<T> {
    let (gs, as_) = WIRE_SCALE;
    let th = &coeffs.thermal;
    let degree = [&th.gyro.direct, &th.accel.direct]
        .into_iter()
        .flatten()
        .map(|t| t.degree())
        .max()
        .unwrap_or(1)
        .clamp(1, MAX_DEGREE);
    let t_ref_c = [&th.gyro.direct, &th.accel.direct]
        .into_iter()
        .flatten()
        .map(|t| t.t_ref_c)
        .next()
        .unwrap_or(0.0);
    let padded = |terms: &Option<TemperatureTerms>, m: &DirectModel, scale: f64| {
        let zero = TemperatureTerms {
            t_ref_c,
            matrix: vec![Matrix3::zeros()],
            vector: vec![Vector3::zeros()],
            sigma: None,
            t_range_c: None,
        };
        let mut p: Poly<T> = poly(
            terms.as_ref().unwrap_or(&zero),
            (&m.k, &m.bias),
            scale,
            scale,
        );
        // Terms beyond a polynomial's own degree are zero: the same values.
        p.degree = degree;
        ThermalTriad::Direct(p)
    };
    Thermal {
        gyro: padded(&th.gyro.direct, &coeffs.direct.gyro, gs),
        accel: padded(&th.accel.direct, &coeffs.direct.accel, as_),
        g: Some(ThermalG::Direct(g_wire)),
    }
}

/// One triad's constant loop from the prepared coefficients (`accel` picks the triad).
#[inline(always)]
fn constant_triad<T: Lane, F: MulAdd>(
    p: &Prepared<T>,
    accel: bool,
    input: [&[T]; 3],
    output: [&mut [T]; 3],
) {
    match p {
        Prepared::Affine { gyro, accel: a } => {
            affine_triad::<T, F>(if accel { a } else { gyro }, input, output)
        }
        Prepared::Forward { gyro, accel: a } => {
            inverse_per_sample_triad::<T, F>(if accel { a } else { gyro }, input, output)
        }
        Prepared::Copy => copy_triad(input, output),
        // With g-sensitivity the thermal kernels pass the maps without it
        // (`ThermalG::Traditional::at_ref`), and `direct` has no constant triad; the
        // accelerometer's map is the same either way.
        Prepared::AffineG { accel: a, .. } if accel => affine_triad::<T, F>(a, input, output),
        Prepared::ForwardG { gyro, accel: a, .. } => {
            inverse_per_sample_triad::<T, F>(if accel { a } else { gyro }, input, output)
        }
        Prepared::AffineG { .. } => {
            let nan = T::from_f64(f64::NAN);
            output.into_iter().for_each(|o| o.fill(nan));
        }
    }
}

/// The gyro's thermal kernel on samples `[from, from + len)` of a batch whose raw gyro
/// has had `H f` taken out (see [`gyro_after_h`]).
struct ThermalStep<'a, T: Copy> {
    th: &'a ThermalTriad<T>,
    at_ref: &'a Prepared<T>,
    temp_c: &'a [T],
}

impl<T: Lane> TriadStep<T> for ThermalStep<'_, T> {
    #[inline(always)]
    fn step<F: MulAdd>(&self, input: [&[T]; 3], from: usize, output: [&mut [T]; 3]) {
        let temp_c = &self.temp_c[from..from + input[0].len()];
        thermal_triad::<T, F>(self.th, self.at_ref, false, input, temp_c, output);
    }
}

/// Shortest run of equal temperatures that `direct` evaluates once (shorter runs are
/// evaluated per sample).
const MIN_EQUAL_RUN: usize = BLOCK;

/// Shortest average run of equal temperatures for which `direct` of one triad looks
/// for runs at all. Measured (`cargo bench --bench kernels -- kernel_thermal`,
/// AVX-512) for an earlier per-run path: with runs of ~60 samples it cost 2.9 µs per
/// 1024 samples against 1.8 µs per sample. (Both triads `direct`, the usual case, go
/// through [`direct_pair`], which needs no such threshold.)
const MIN_AVERAGE_RUN: usize = 256;

/// The end of the run of samples from `start` on whose temperature equals
/// `temp_c[start]` (vectorised in blocks of 32; NaN ends a run at once).
#[inline(always)]
fn equal_run_end<T: Lane>(temp_c: &[T], start: usize) -> usize {
    let t0 = temp_c[start];
    let mut i = start + 1;
    while let Some(block) = temp_c.get(i..i + 32) {
        if !block.iter().fold(true, |all, &t| all & (t == t0)) {
            break;
        }
        i += 32;
    }
    i + temp_c[i..].iter().take_while(|&&t| t == t0).count()
}

/// One triad's share of `direct`: its polynomials, input and output columns.
struct DirectJob<'a, T> {
    p: &'a Poly<T>,
    input: [&'a [T]; 3],
    output: [&'a mut [T]; 3],
}

impl<T: Lane> DirectJob<'_, T> {
    /// `K(T)`, `b(T)` per sample over `[from, to)`.
    #[inline(always)]
    fn per_sample<F: MulAdd>(&mut self, temp_c: &[T], from: usize, to: usize) {
        let [o0, o1, o2] = &mut self.output;
        thermal_affine_triad::<T, F>(
            self.p,
            self.input.map(|s| &s[from..to]),
            &temp_c[from..to],
            [&mut o0[from..to], &mut o1[from..to], &mut o2[from..to]],
        );
    }

    /// `K(T)`, `b(T)` once at `temp_c`, then the constant loop over `[from, to)`.
    #[inline(always)]
    fn per_run<F: MulAdd>(&mut self, temp_c: T, from: usize, to: usize) {
        let affine = poly_affine_at::<T, F>(self.p, temp_c);
        let [o0, o1, o2] = &mut self.output;
        affine_triad::<T, F>(
            &affine,
            self.input.map(|s| &s[from..to]),
            [&mut o0[from..to], &mut o1[from..to], &mut o2[from..to]],
        );
    }
}

/// `direct` over the triads with temperature terms (one or both), the temperature
/// column scanned once for both. A sensor's temperature reading is quantised and read
/// more slowly than the rates, so a batch is mostly runs of equal readings: a run of
/// at least [`MIN_EQUAL_RUN`] samples gets `K(T)`, `b(T)` once (Horner, per triad) and
/// the constant loop over the run's slice — the same bits as evaluating per sample
/// ([`poly_affine_at`] does the per-sample loop's operations, and the constant loop's
/// vector and scalar iterations round alike), so this is exact: the runs are of equal
/// readings, not of readings within a quantum. Samples in shorter runs are evaluated
/// per sample, and a batch whose runs are shorter than [`MIN_AVERAGE_RUN`] on average
/// is evaluated per sample without looking for runs.
#[inline(always)]
fn direct_triads<T: Lane, F: MulAdd>(jobs: &mut [DirectJob<'_, T>], temp_c: &[T]) {
    let n = temp_c.len();
    if n < MIN_EQUAL_RUN || (temperature_changes(temp_c) + 1) * MIN_AVERAGE_RUN > n {
        for job in jobs.iter_mut() {
            job.per_sample::<F>(temp_c, 0, n);
        }
        return;
    }
    // Samples [pending, i) are in short runs, not compensated yet.
    let (mut pending, mut i) = (0, 0);
    while i < n {
        let end = equal_run_end(temp_c, i);
        if end - i >= MIN_EQUAL_RUN {
            for job in jobs.iter_mut() {
                if pending < i {
                    job.per_sample::<F>(temp_c, pending, i);
                }
                job.per_run::<F>(temp_c[i], i, end);
            }
            pending = end;
        }
        i = end;
    }
    if pending < n {
        for job in jobs.iter_mut() {
            job.per_sample::<F>(temp_c, pending, n);
        }
    }
}

/// The constant loops of both triads, compiled on their own for the caller's
/// instruction set (see `super::dispatch`): a run of equal temperatures in a batch
/// where both triads are `direct` goes through exactly the loop of constant
/// coefficients. Inlined into the thermal function the same loop measured 2–3× slower.
pub type ConstantLoop<T> = fn(&Prepared<T>, &TriadsIn<'_, T>, &mut TriadsOut<'_, T>);

/// The samples `[from, to)` of a batch (`to` ≤ every column's length).
#[inline(always)]
fn sub_batch<'b, T>(
    input: &TriadsIn<'b, T>,
    gout: &'b mut [&mut [T]; 3],
    aout: &'b mut [&mut [T]; 3],
    from: usize,
    to: usize,
) -> (TriadsIn<'b, T>, TriadsOut<'b, T>) {
    let [g0, g1, g2] = gout;
    let [a0, a1, a2] = aout;
    (
        TriadsIn {
            gyro: input.gyro.map(|s| &s[from..to]),
            accel: input.accel.map(|s| &s[from..to]),
            temp_c: &input.temp_c[from..to],
        },
        TriadsOut {
            gyro: [&mut g0[from..to], &mut g1[from..to], &mut g2[from..to]],
            accel: [&mut a0[from..to], &mut a1[from..to], &mut a2[from..to]],
        },
    )
}

/// Whether each of the `N` temperatures from `at` on equals `t0` (false for NaN, and
/// past the end): vector compares, one branch.
#[inline(always)]
fn uniform<T: Lane, const N: usize>(temp_c: &[T], at: usize, t0: T) -> bool {
    temp_c
        .get(at..)
        .and_then(|s| s.first_chunk::<N>())
        .is_some_and(|b| b.iter().fold(true, |all, &t| all & (t == t0)))
}

/// `K(T)`, `b(T)` per sample over `[from, to)` of both triads (of [`direct_pair`]): in
/// whole blocks for a short stretch, else the per-sample loop. A function, not a
/// closure: written as a closure in [`direct_pair`] it measured 200× slower on the
/// `fast` input (its multiply-adds apparently not compiled as FMA instructions).
#[inline(always)]
fn direct_pair_per_sample<T: Lane, F: MulAdd>(
    (pg, pa): (&Poly<T>, &Poly<T>),
    input: &TriadsIn<'_, T>,
    gout: &mut [&mut [T]; 3],
    aout: &mut [&mut [T]; 3],
    from: usize,
    to: usize,
) {
    let temp_c = input.temp_c;
    let n = temp_c.len();
    if n < BLOCK || to - from >= 4 * BLOCK {
        let (sub_in, sub_out) = sub_batch(input, gout, aout, from, to);
        let TriadsOut { gyro, accel } = sub_out;
        thermal_affine_triad::<T, F>(pg, sub_in.gyro, sub_in.temp_c, gyro);
        thermal_affine_triad::<T, F>(pa, sub_in.accel, sub_in.temp_c, accel);
        return;
    }
    let mut at = from;
    while at < to {
        let start = at.min(n - BLOCK);
        let [g0, g1, g2] = &mut *gout;
        thermal_affine_block::<T, F>(pg, input.gyro, temp_c, [g0, g1, g2], start);
        let [a0, a1, a2] = &mut *aout;
        thermal_affine_block::<T, F>(pa, input.accel, temp_c, [a0, a1, a2], start);
        at = start + BLOCK;
    }
}

/// `direct` over both triads, the temperature column scanned once, a block of
/// [`BLOCK`] samples at a time: a block of equal readings starts a run, which is
/// extended back and forth to its ends; each run gets `K(T)`, `b(T)` of both triads
/// once and the `constant` loop over its samples. The samples between runs are
/// evaluated per sample, in whole blocks (a block may reach into a neighbouring run
/// and give its samples the same bits again). The same bits as per sample (see
/// [`direct_triads`]). A batch in which every sample is a new temperature costs one
/// compare per block on top of the per-sample loop. `input`'s columns all have
/// `temp_c`'s length.
#[inline(always)]
fn direct_pair<T: Lane, F: MulAdd>(
    (pg, pa): (&Poly<T>, &Poly<T>),
    g_wire: Option<&[[T; 3]; 3]>,
    input: &TriadsIn<'_, T>,
    mut gout: [&mut [T]; 3],
    mut aout: [&mut [T]; 3],
    constant: ConstantLoop<T>,
) {
    let temp_c = input.temp_c;
    let n = temp_c.len();
    // Samples [pending, b) are not compensated yet.
    let (mut pending, mut b) = (0, 0);
    while b + BLOCK <= n {
        let t0 = temp_c[b];
        if !uniform::<T, BLOCK>(temp_c, b, t0) {
            b += BLOCK;
            continue;
        }
        let mut start = b;
        while start > pending && temp_c[start - 1] == t0 {
            start -= 1;
        }
        let mut end = b + BLOCK;
        while uniform::<T, { 4 * BLOCK }>(temp_c, end, t0) {
            end += 4 * BLOCK;
        }
        while uniform::<T, BLOCK>(temp_c, end, t0) {
            end += BLOCK;
        }
        end += temp_c[end..].iter().take_while(|&&t| t == t0).count();
        if pending < start {
            pair_per_sample::<T, F>(
                (pg, pa),
                g_wire,
                input,
                &mut gout,
                &mut aout,
                pending,
                start,
            );
        }
        let at = match g_wire {
            None => Prepared::Affine {
                gyro: poly_affine_at::<T, F>(pg, t0),
                accel: poly_affine_at::<T, F>(pa, t0),
            },
            Some(g) => poly_affine_g_at::<T, F>((pg, pa), g, t0),
        };
        let (sub_in, mut sub_out) = sub_batch(input, &mut gout, &mut aout, start, end);
        constant(&at, &sub_in, &mut sub_out);
        (pending, b) = (end, end);
    }
    if pending < n {
        pair_per_sample::<T, F>((pg, pa), g_wire, input, &mut gout, &mut aout, pending, n);
    }
}

/// [`direct_pair_per_sample`], or with g-sensitivity [`thermal_direct_g`] (per sample
/// over the stretch, no blocks).
#[inline(always)]
fn pair_per_sample<T: Lane, F: MulAdd>(
    polys: (&Poly<T>, &Poly<T>),
    g_wire: Option<&[[T; 3]; 3]>,
    input: &TriadsIn<'_, T>,
    gout: &mut [&mut [T]; 3],
    aout: &mut [&mut [T]; 3],
    from: usize,
    to: usize,
) {
    match g_wire {
        None => direct_pair_per_sample::<T, F>(polys, input, gout, aout, from, to),
        Some(g) => {
            let (sub_in, sub_out) = sub_batch(input, gout, aout, from, to);
            let TriadsOut { gyro, accel } = sub_out;
            thermal_direct_g::<T, F>(polys, g, &sub_in, gyro, accel);
        }
    }
}

/// The end of the run of samples from `start` on within `quantum_c` of `center_c`
/// (vectorised in blocks of 32; a NaN ends the run).
#[inline(always)]
fn within_run_end<T: Lane>(temp_c: &[T], start: usize, center_c: f64, quantum_c: f64) -> usize {
    let within = |t: T| (t.to_f64() - center_c).abs() <= quantum_c;
    let mut i = start;
    while let Some(block) = temp_c.get(i..i + 32) {
        if !block.iter().fold(true, |all, &t| all & within(t)) {
            break;
        }
        i += 32;
    }
    i + temp_c[i..].iter().take_while(|&&t| within(t)).count()
}

/// `inverse-cached` over one triad: runs of samples within the quantum of the cached
/// temperature go through the constant loop; the sample that leaves the run gets a new
/// inverse at its own temperature.
#[inline(always)]
fn cached_triad<T: Lane, F: MulAdd>(
    c: &CachedInverse<T>,
    input: [&[T]; 3],
    temp_c: &[T],
    output: [&mut [T]; 3],
) {
    let n = temp_c.len();
    let [o0, o1, o2] = output;
    let nan = T::from_f64(f64::NAN);
    let mut i = 0;
    while i < n {
        let t = temp_c[i].to_f64();
        if !t.is_finite() {
            (o0[i], o1[i], o2[i]) = (nan, nan, nan);
            i += 1;
            continue;
        }
        let cached = c.for_temperature(t);
        let end = within_run_end(temp_c, i + 1, cached.temp_c, c.quantum_c);
        affine_triad::<T, F>(
            &cached.affine,
            input.map(|s| &s[i..end]),
            [&mut o0[i..end], &mut o1[i..end], &mut o2[i..end]],
        );
        i = end;
    }
}

#[inline(always)]
fn thermal_triad<T: Lane, F: MulAdd>(
    th: &ThermalTriad<T>,
    at_ref: &Prepared<T>,
    accel: bool,
    input: [&[T]; 3],
    temp_c: &[T],
    output: [&mut [T]; 3],
) {
    match th {
        ThermalTriad::Constant => constant_triad::<T, F>(at_ref, accel, input, output),
        ThermalTriad::Direct(p) => {
            direct_triads::<T, F>(&mut [DirectJob { p, input, output }], temp_c)
        }
        ThermalTriad::InversePerSample(p) => {
            thermal_inverse_triad::<T, F>(p, input, temp_c, output)
        }
        ThermalTriad::InverseCached(c) => cached_triad::<T, F>(c, input, temp_c, output),
    }
}

/// Split each of three output columns at `at` (all cut to `n` first).
fn split3<T>(cols: [&mut [T]; 3], n: usize, at: usize) -> ([&mut [T]; 3], [&mut [T]; 3]) {
    let [a, b, c] = cols.map(|s| s[..n].split_at_mut(at));
    ([a.0, b.0, c.0], [a.1, b.1, c.1])
}

/// Both triads of a batch with temperature terms: the samples that have a temperature
/// through the thermal kernels, any after the end of `temp_c` at the reference
/// temperatures.
#[inline(always)]
pub fn run_batch_thermal<T: Lane, F: MulAdd>(
    at_ref: &Prepared<T>,
    th: &Thermal<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
    constant: ConstantLoop<T>,
) {
    let n = input.len().min(output.len());
    let nt = n.min(input.temp_c.len());
    let temp_c = &input.temp_c[..nt];
    let (gout, aout) = split_out(output);
    let (g_head, g_tail) = split3(gout, n, nt);
    let (a_head, a_tail) = split3(aout, n, nt);
    let head = TriadsIn {
        gyro: input.gyro.map(|s| &s[..nt]),
        accel: input.accel.map(|s| &s[..nt]),
        temp_c,
    };
    thermal_head::<T, F>(at_ref, th, &head, g_head, a_head, constant);
    if nt < n {
        let rest = TriadsIn {
            gyro: input.gyro.map(|s| &s[nt..n]),
            accel: input.accel.map(|s| &s[nt..n]),
            temp_c: &[],
        };
        let mut out = TriadsOut {
            gyro: g_tail,
            accel: a_tail,
        };
        run_batch::<T, F>(at_ref, &rest, &mut out);
    }
}

/// The samples of a batch that have a temperature (`head`), through the thermal
/// kernels: both `direct` triads in one scan of the temperatures; with a traditional
/// `H`, the accelerometer first and the gyro on `N_g − H f`; else each triad alone.
#[inline(always)]
fn thermal_head<T: Lane, F: MulAdd>(
    at_ref: &Prepared<T>,
    th: &Thermal<T>,
    head: &TriadsIn<'_, T>,
    g_head: [&mut [T]; 3],
    a_head: [&mut [T]; 3],
    constant: ConstantLoop<T>,
) {
    let (gin, ain, temp_c) = (head.gyro, head.accel, head.temp_c);
    match (&th.gyro, &th.accel, &th.g) {
        // Both triads `direct`: one scan of the temperatures for both.
        (ThermalTriad::Direct(pg), ThermalTriad::Direct(pa), g) => {
            let g_wire = match g {
                Some(ThermalG::Direct(g)) => Some(g),
                _ => None,
            };
            direct_pair::<T, F>((pg, pa), g_wire, head, g_head, a_head, constant);
        }
        // The accelerometer first, then the gyro on `N_g − H f`.
        (_, _, Some(ThermalG::Traditional { h, at_ref: plain })) => {
            let [a0, a1, a2] = a_head;
            thermal_triad::<T, F>(
                &th.accel,
                plain,
                true,
                ain,
                temp_c,
                [&mut *a0, &mut *a1, &mut *a2],
            );
            let step = ThermalStep {
                th: &th.gyro,
                at_ref: plain,
                temp_c,
            };
            gyro_after_h::<T, F>(h, gin, [&*a0, &*a1, &*a2], g_head, &step);
        }
        _ => {
            thermal_triad::<T, F>(&th.gyro, at_ref, false, gin, temp_c, g_head);
            thermal_triad::<T, F>(&th.accel, at_ref, true, ain, temp_c, a_head);
        }
    }
}

use super::textbook::Triad;

/// The textbook implementation of the traditional model over temperature, as a
/// reference row for the benchmarks (not a kernel of the product): for each sample,
/// scalar, in f64, `S(T)` and `c(T)` by Horner ([`TemperatureTerms::matrix_at`]),
/// `S(T)⁻¹` by nalgebra's `Matrix3::try_inverse`, then `x = S(T)⁻¹ (N − c(T))` and the
/// unit conversion to rad/s, m/s². Inputs are widened from, and outputs rounded to,
/// the lane type. Samples past the end of `temp_c` (or all, when it is empty) use the
/// models at their reference temperature, as the kernels do.
#[derive(Debug, Clone)]
pub struct TextbookInverse {
    gyro: Triad,
    accel: Triad,
}

impl TextbookInverse {
    /// The traditional models of `coeffs` and their temperature terms; refused, as by
    /// [`super::Kernel::new`], when `S` is singular at the reference temperature.
    pub fn new(coeffs: &Coefficients) -> Result<Self, ModelError> {
        coeffs.traditional.to_direct()?;
        let (gs, as_) = WIRE_SCALE;
        let th = &coeffs.thermal;
        Ok(Self {
            gyro: Triad {
                at_ref: coeffs.traditional.gyro,
                terms: th.gyro.traditional.clone(),
                scale: gs,
            },
            accel: Triad {
                at_ref: coeffs.traditional.accel,
                terms: th.accel.traditional.clone(),
                scale: as_,
            },
        })
    }

    /// Compensate `min(input.len(), output.len())` triads, one sample at a time.
    pub fn run<T: Lane>(&self, input: &TriadsIn<'_, T>, output: &mut TriadsOut<'_, T>) {
        let n = input.len().min(output.len());
        let col = |s: &[T; 3]| Vector3::new(s[0].to_f64(), s[1].to_f64(), s[2].to_f64());
        for i in 0..n {
            let temp_c = input.temp_c.get(i).map(|t| t.to_f64());
            let g = self.gyro.solve(col(&input.gyro.map(|s| s[i])), temp_c) * self.gyro.scale;
            let a = self.accel.solve(col(&input.accel.map(|s| s[i])), temp_c) * self.accel.scale;
            for k in 0..3 {
                output.gyro[k][i] = T::from_f64(g[k]);
                output.accel[k][i] = T::from_f64(a[k]);
            }
        }
    }
}
