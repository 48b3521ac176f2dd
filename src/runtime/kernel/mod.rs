//! Compensation kernels: the run-time half of the calibration.
//!
//! A [`Kernel`] turns a batch of raw triads (structure of arrays, sensor units) into
//! corrected angular rate (rad/s) and specific force (m/s²), the wire units of ROS
//! REP 145. The coefficients are converted once, at construction, from the file's
//! calibration units (°/s, g) so the per-sample work is only the model itself.
//!
//! | [`Method`] | per triad |
//! |---|---|
//! | `Direct` | `K N + b`: 9 multiply-adds, 3 adds |
//! | `InverseCached` | the traditional model with `S⁻¹`, `S⁻¹c` computed once: same loop as direct |
//! | `InversePerSample` | the traditional model re-inverting `S` for every triad, as a system whose `S` changes at run time must |
//! | `Relay` | copies the input: the memory/IPC baseline, no compensation |
//! | `InverseTextbook` | the traditional model as usually written: `S(T)`, `c(T)` and a general 3×3 inverse per sample, scalar f64 |
//!
//! With the gyro's g-sensitivity (`Coefficients::g_sensitivity`) every method applies
//! it: `direct` folds `G` at construction into one constant map of the six raw inputs,
//! `ω = K_g N_g + (G K_a) N_a + (G b_a + b_g)` ([`Prepared::AffineG`]: 18 multiply-adds
//! for the gyro, no inverse, no dependency on the accelerometer's output);
//! `inverse-cached` folds its direct form (`G = −S_g⁻¹ H`) the same way;
//! `inverse-per-sample` computes the accelerometer first, then `S_g⁻¹ (N_g − c_g − H f)`
//! ([`Prepared::ForwardG`]). Coefficients without it run exactly the loops above.
//!
//! Coefficients with temperature terms (format /2) run the kernels of [`thermal`]
//! (`K(T)`, `b(T)` per sample for `direct`; `S(T)⁻¹` per sample, or cached within a
//! temperature quantum, for the traditional methods) on batches that carry each
//! sample's temperature, and the constant loops at the reference temperature on
//! batches that do not. Constant coefficients run exactly the loops they always did.
//!
//! The batch loops are generic over the lane type (f32 on the wire, f64 for
//! comparison) and over fused or separate multiply-add. [`Kernel::new`] picks, once, an
//! AVX2+FMA build of the loops when the CPU has them (runtime detection: the binary
//! does not need `-C target-cpu=native`), or the portable SSE2 build. Without the FMA
//! feature `mul_add` would be a library call, so the portable build never uses it.

mod aligned;
mod dispatch;
mod g_sensitivity;
mod method;
pub mod reference;
pub mod status;
pub mod thermal;

// The batch loops and the scalar textbook inverse: the kernel's insides.
pub(crate) mod soa;
pub(crate) mod textbook;

pub use aligned::AlignedVec;
pub use dispatch::{enable_flush_to_zero, Isa};
pub use g_sensitivity::fold_g;
pub use method::{Method, ParseMethodError};
pub use soa::Lane;
pub use thermal::DEFAULT_TEMP_QUANTUM_C;

use crate::coeffs::Coefficients;
use crate::model::{ModelError, TraditionalModel};
use crate::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// Input batch: raw outputs per axis, sensor units. All six slices have the batch's
/// length.
#[derive(Debug, Clone, Copy)]
pub struct TriadsIn<'a, T = f32> {
    /// Raw gyro outputs x, y, z.
    pub gyro: [&'a [T]; 3],
    /// Raw accelerometer outputs x, y, z.
    pub accel: [&'a [T]; 3],
    /// The sensor's temperature at each sample, °C, for coefficients with temperature
    /// terms; empty when the source has no temperature (thermal coefficients are then
    /// applied at their reference temperature). Ignored by constant coefficients.
    pub temp_c: &'a [T],
}

/// Output batch: corrected angular rate (rad/s) and specific force (m/s²) per body
/// axis.
#[derive(Debug)]
pub struct TriadsOut<'a, T = f32> {
    /// Angular rate x, y, z, rad/s.
    pub gyro: [&'a mut [T]; 3],
    /// Specific force x, y, z, m/s².
    pub accel: [&'a mut [T]; 3],
}

fn shortest(lengths: impl Iterator<Item = usize>) -> usize {
    lengths.min().unwrap_or(0)
}

impl<T> TriadsIn<'_, T> {
    /// Number of triads: the shortest of the six slices.
    pub fn len(&self) -> usize {
        shortest(self.gyro.iter().chain(&self.accel).map(|s| s.len()))
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl<T> TriadsOut<'_, T> {
    /// Number of triads the output holds: the shortest of the six slices.
    pub fn len(&self) -> usize {
        shortest(self.gyro.iter().chain(&self.accel).map(|s| s.len()))
    }

    /// Whether the output is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// `x = m N + b` for one triad, in the lane type and wire units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine<T> {
    /// Row-major 3×3.
    pub m: [[T; 3]; 3],
    /// Offset.
    pub b: [T; 3],
}

/// `x = m (N_g, N_a) + b`: one output triad from the six raw inputs of a sample (the
/// gyro's three, then the accelerometer's three), in the lane type and wire units. The
/// gyro model with g-sensitivity folded in (see [`Prepared::AffineG`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine6<T> {
    /// Row-major 3×6: columns 0..3 multiply the raw gyro, 3..6 the raw accelerometer.
    pub m: [[T; 6]; 3],
    /// Offset.
    pub b: [T; 3],
}

/// `N = s x + c` for one triad, with `s` pre-divided by the unit conversion so that
/// `s⁻¹ (N − c)` is already in wire units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forward<T> {
    /// Row-major 3×3.
    pub s: [[T; 3]; 3],
    /// Raw-unit bias.
    pub c: [T; 3],
}

/// The prepared coefficients of one method for both triads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prepared<T> {
    /// An affine map per triad (direct, inverse-cached).
    Affine {
        /// Gyro: raw → rad/s.
        gyro: Affine<T>,
        /// Accel: raw → m/s².
        accel: Affine<T>,
    },
    /// The forward model per triad, inverted per sample.
    Forward {
        /// Gyro: rad/s → raw.
        gyro: Forward<T>,
        /// Accel: m/s² → raw.
        accel: Forward<T>,
    },
    /// No coefficients: copy.
    Copy,
    /// Affine maps with the gyro's g-sensitivity folded in at construction (direct,
    /// inverse-cached): `ω = K_g N_g + (G K_a) N_a + (G b_a + b_g)`, one
    /// constant-coefficient loop over the six raw columns, no dependency on the
    /// accelerometer's output.
    AffineG {
        /// Gyro: raw gyro and accel → rad/s.
        gyro: Affine6<T>,
        /// Accel: raw → m/s².
        accel: Affine<T>,
    },
    /// The forward models inverted per sample, with the gyro's g-sensitivity `H`: the
    /// accelerometer first, `f = S_a⁻¹ (N_a − c_a)`, then `ω = S_g⁻¹ (N_g − c_g − H f)`.
    ForwardG {
        /// Gyro: rad/s → raw.
        gyro: Forward<T>,
        /// Accel: m/s² → raw.
        accel: Forward<T>,
        /// `H` in raw gyro units per m/s² (the file's per g, divided by g).
        h: [[T; 3]; 3],
    },
}

/// A compensation kernel for one method, with its coefficients in wire units and the
/// instruction set chosen for this CPU.
///
/// With temperature terms, `inverse-cached` keeps its last inverse between batches (in
/// a `Cell`: a kernel belongs to one thread; clone it for another).
#[derive(Debug, Clone)]
pub struct Kernel<T: Lane = f32> {
    method: Method,
    isa: Isa,
    /// The coefficients at the reference temperature (all of them when constant).
    prepared: Prepared<T>,
    /// The temperature-dependent kernels, when the method's models have terms.
    thermal: Option<thermal::Thermal<T>>,
    /// The temperatures the thermal kernels are evaluated at, `[lowest, highest]` °C in
    /// the lane type ([`valid_temperature_range_c`]); others are clamped to it.
    valid_c: [T; 2],
    temp_quantum_c: f64,
    /// `inverse-textbook`'s coefficients (the method runs nothing else).
    textbook: Option<std::sync::Arc<textbook::Textbook>>,
}

/// The temperatures `method`'s models are evaluated at with `coeffs`, `[lowest,
/// highest]` °C ([`Coefficients::valid_range_c`] of the direct models for `direct`, of
/// the traditional ones for the inverse methods); `None` when the method's models have
/// no temperature terms. A sample's temperature outside it is compensated at the
/// nearest edge and flagged [`status::TEMPERATURE_OUT_OF_RANGE`].
pub fn valid_temperature_range_c(method: Method, coeffs: &Coefficients) -> Option<[f64; 2]> {
    match method {
        Method::Direct => coeffs.valid_range_c(false),
        Method::InversePerSample | Method::InverseCached | Method::InverseTextbook => {
            coeffs.valid_range_c(true)
        }
        Method::Relay => None,
    }
}

/// `temp_c` clamped to `[lo, hi]`, NaN for NaN and ±inf (an infinite reading is not a
/// temperature: its outputs stay non-finite and it is flagged unknown, not clamped).
#[inline]
fn clamp_temperature<T: Lane>(temp_c: T, [lo, hi]: [T; 2]) -> T {
    let t = temp_c.to_f64();
    if t.is_finite() {
        T::from_f64(t.max(lo.to_f64()).min(hi.to_f64()))
    } else {
        T::from_f64(f64::NAN)
    }
}

/// Samples per chunk of a batch whose temperatures need clamping (the clamped copy is
/// on the stack).
const CLAMP_CHUNK: usize = 1024;

/// A temperature quantum that is negative or not finite.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
#[error(
    "temperature quantum {0} °C: it must be finite and at least 0 (0 recomputes the \
     inverse whenever the temperature changes; the default is {DEFAULT_TEMP_QUANTUM_C} °C)"
)]
pub struct BadTempQuantum(pub f64);

/// Calibration-domain → wire-units factor of each triad: (°/s → rad/s, g → m/s²).
pub const WIRE_SCALE: (f64, f64) = (RAD_PER_DEG, STANDARD_GRAVITY_M_S2);

impl<T: Lane> Kernel<T> {
    /// Prepare `method` with `coeffs` (file units) on the best instruction set here.
    pub fn new(method: Method, coeffs: &Coefficients) -> Result<Self, ModelError> {
        Self::with_isa(method, coeffs, Isa::detect())
    }

    /// Prepare `method` on a given instruction set (for tests and benchmarks). An ISA
    /// this CPU lacks falls back to the portable build.
    pub fn with_isa(method: Method, coeffs: &Coefficients, isa: Isa) -> Result<Self, ModelError> {
        let isa = if isa.is_available() {
            isa
        } else {
            Isa::Portable
        };
        let thermal = thermal::prepare(method, coeffs, DEFAULT_TEMP_QUANTUM_C);
        let textbook = match method {
            Method::InverseTextbook => Some(std::sync::Arc::new(textbook::Textbook::new(coeffs)?)),
            _ => None,
        };
        let has_terms =
            thermal.is_some() || textbook.as_ref().is_some_and(|t| t.uses_temperature());
        // Without terms nothing is clamped; a range the reader let through is ordered.
        let [lo, hi] = valid_temperature_range_c(method, coeffs)
            .filter(|_| has_terms)
            .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
        Ok(Self {
            method,
            isa,
            prepared: prepare(method, coeffs)?,
            thermal,
            valid_c: [T::from_f64(lo), T::from_f64(hi.max(lo))],
            temp_quantum_c: DEFAULT_TEMP_QUANTUM_C,
            textbook,
        })
    }

    /// The same kernel with `inverse-cached` recomputing its inverse when the
    /// temperature moves more than `quantum_c` (°C, default
    /// [`DEFAULT_TEMP_QUANTUM_C`]) from the temperature it was computed at; the
    /// output's error against the exact model grows with it (`mimu bench` measures
    /// it). The cache starts empty. No effect on other methods or constant
    /// coefficients.
    pub fn with_temp_quantum_c(mut self, quantum_c: f64) -> Result<Self, BadTempQuantum> {
        if !(quantum_c.is_finite() && quantum_c >= 0.0) {
            return Err(BadTempQuantum(quantum_c));
        }
        self.temp_quantum_c = quantum_c;
        for t in self.thermal.iter_mut().flat_map(|th| th.triads_mut()) {
            if let thermal::ThermalTriad::InverseCached(c) = t {
                c.set_quantum_c(quantum_c);
            }
        }
        Ok(self)
    }

    /// The temperature quantum of `inverse-cached`, °C.
    pub fn temp_quantum_c(&self) -> f64 {
        self.temp_quantum_c
    }

    /// Whether the output depends on each sample's temperature (the method's models
    /// have temperature terms): then a batch without `temp_c` is compensated at the
    /// reference temperature and its samples are flagged
    /// [`status::TEMPERATURE_UNKNOWN`].
    pub fn uses_temperature(&self) -> bool {
        self.thermal.is_some() || self.textbook.as_ref().is_some_and(|t| t.uses_temperature())
    }

    /// How many times `inverse-cached` computed an inverse for a new temperature so
    /// far (both triads; 0 for other methods and constant coefficients).
    pub fn inverse_recomputations(&self) -> u64 {
        self.thermal
            .iter()
            .flat_map(|th| th.triads())
            .map(|t| match t {
                thermal::ThermalTriad::InverseCached(c) => c.recomputations(),
                _ => 0,
            })
            .sum()
    }

    /// The method this kernel computes.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The instruction set in use (`"avx2+fma"` or `"portable"`).
    pub fn isa(&self) -> &'static str {
        self.isa.as_str()
    }

    /// The prepared coefficients.
    pub fn prepared(&self) -> &Prepared<T> {
        &self.prepared
    }

    /// The temperatures the kernel evaluates its temperature terms at, `[lowest,
    /// highest]` °C (see [`valid_temperature_range_c`]); `None` when it does not use
    /// temperature.
    pub fn valid_temperature_range_c(&self) -> Option<[f64; 2]> {
        self.uses_temperature()
            .then(|| self.valid_c.map(|t| t.to_f64()))
    }

    /// Compensate the batch: `min(input.len(), output.len())` triads.
    /// Temperature terms are applied at `input.temp_c` (see [`thermal`]), each clamped
    /// to [`Self::valid_temperature_range_c`] (a NaN or infinite one gives non-finite
    /// outputs for its sample).
    pub fn run(&self, input: &TriadsIn<'_, T>, output: &mut TriadsOut<'_, T>) {
        if let Some(tb) = &self.textbook {
            return tb.run(input, output, self.valid_c.map(|t| t.to_f64()));
        }
        match &self.thermal {
            Some(th) if !input.temp_c.is_empty() => {
                if self.all_within_range(input.temp_c) {
                    dispatch::run_thermal(self.isa, &self.prepared, th, input, output)
                } else {
                    self.run_clamped(th, input, output)
                }
            }
            _ => dispatch::run(self.isa, &self.prepared, input, output),
        }
    }

    /// Whether every temperature lies in the valid range (false for NaN): one
    /// vectorised pass, after which the usual batch runs on its own temperatures.
    fn all_within_range(&self, temp_c: &[T]) -> bool {
        let [lo, hi] = self.valid_c;
        temp_c
            .iter()
            .fold(true, |all, &t| all & (t >= lo) & (t <= hi))
    }

    /// [`Self::run`] on a batch with a temperature outside the valid range: chunk by
    /// chunk, the thermal kernels on a clamped copy of the temperatures.
    fn run_clamped(
        &self,
        th: &thermal::Thermal<T>,
        input: &TriadsIn<'_, T>,
        output: &mut TriadsOut<'_, T>,
    ) {
        let n = input.len().min(output.len());
        let nt = n.min(input.temp_c.len());
        let mut clamped = [T::default(); CLAMP_CHUNK];
        let (gout, aout) = soa::split_out(output);
        let [g0, g1, g2] = gout;
        let [a0, a1, a2] = aout;
        for from in (0..n).step_by(CLAMP_CHUNK) {
            let to = (from + CLAMP_CHUNK).min(n);
            let temps = &input.temp_c[from.min(nt)..to.min(nt)];
            for (c, &t) in clamped.iter_mut().zip(temps) {
                *c = clamp_temperature(t, self.valid_c);
            }
            let chunk_in = TriadsIn {
                gyro: input.gyro.map(|s| &s[from..to]),
                accel: input.accel.map(|s| &s[from..to]),
                temp_c: &clamped[..temps.len()],
            };
            let mut chunk_out = TriadsOut {
                gyro: [&mut g0[from..to], &mut g1[from..to], &mut g2[from..to]],
                accel: [&mut a0[from..to], &mut a1[from..to], &mut a2[from..to]],
            };
            dispatch::run_thermal(self.isa, &self.prepared, th, &chunk_in, &mut chunk_out);
        }
    }
}

impl Kernel<f32> {
    /// The status bits of every sample of a batch this kernel compensated from `input`
    /// into `output` ([`status::flag_batch`] on the raw values, then
    /// [`status::flag_temperature`] when the kernel uses temperature, then
    /// [`status::flag_output`]: any non-finite output, whatever its cause); returns how
    /// many samples have a bit set.
    pub fn flag(
        &self,
        limits: &status::RawLimits,
        input: &TriadsIn<'_, f32>,
        output: &TriadsOut<'_, f32>,
        status: &mut [u8],
    ) -> usize {
        // Only the samples the kernel wrote.
        let n = input.len().min(output.len()).min(status.len());
        let status = &mut status[..n];
        let mut flagged = status::flag_batch(limits, input, status);
        if self.uses_temperature() {
            flagged += status::flag_temperature(input, self.valid_c, status);
        }
        flagged + status::flag_output(output, status)
    }
}

fn affine_lanes<T: Lane>(m: &Matrix3<f64>, b: &Vector3<f64>, scale: f64) -> Affine<T> {
    Affine {
        m: std::array::from_fn(|r| std::array::from_fn(|c| T::from_f64(scale * m[(r, c)]))),
        b: std::array::from_fn(|r| T::from_f64(scale * b[r])),
    }
}

fn forward_lanes<T: Lane>(t: &TraditionalModel, scale: f64) -> Forward<T> {
    Forward {
        s: std::array::from_fn(|r| std::array::from_fn(|c| T::from_f64(t.s[(r, c)] / scale))),
        c: std::array::from_fn(|r| T::from_f64(t.c[r])),
    }
}

fn prepare<T: Lane>(method: Method, coeffs: &Coefficients) -> Result<Prepared<T>, ModelError> {
    let (gs, as_) = WIRE_SCALE;
    let g = coeffs.g_sensitivity.as_ref();
    Ok(match (method, g) {
        (Method::Direct, None) => Prepared::Affine {
            gyro: affine_lanes(&coeffs.direct.gyro.k, &coeffs.direct.gyro.bias, gs),
            accel: affine_lanes(&coeffs.direct.accel.k, &coeffs.direct.accel.bias, as_),
        },
        (Method::Direct, Some(g)) => Prepared::AffineG {
            gyro: fold_g(&coeffs.direct, &g.direct),
            accel: affine_lanes(&coeffs.direct.accel.k, &coeffs.direct.accel.bias, as_),
        },
        (Method::InverseCached, None) => {
            let inv = coeffs.traditional.to_direct()?;
            Prepared::Affine {
                gyro: affine_lanes(&inv.gyro.k, &inv.gyro.bias, gs),
                accel: affine_lanes(&inv.accel.k, &inv.accel.bias, as_),
            }
        }
        (Method::InverseCached, Some(g)) => {
            // ω = S_g⁻¹ (N_g − c_g − H f) is the direct form with G = −S_g⁻¹ H.
            let inv = coeffs.traditional.to_direct()?;
            Prepared::AffineG {
                gyro: fold_g(&inv, &g_sensitivity::direct_of_h(&inv.gyro, &g.traditional)),
                accel: affine_lanes(&inv.accel.k, &inv.accel.bias, as_),
            }
        }
        (Method::InversePerSample, g) => {
            // Checked once so that a singular `s` is an error here, not NaN at run time.
            coeffs.traditional.to_direct()?;
            let gyro = forward_lanes(&coeffs.traditional.gyro, gs);
            let accel = forward_lanes(&coeffs.traditional.accel, as_);
            match g {
                None => Prepared::Forward { gyro, accel },
                Some(g) => Prepared::ForwardG {
                    gyro,
                    accel,
                    h: g_sensitivity::h_lanes(&g.traditional),
                },
            }
        }
        (Method::Relay, _) => Prepared::Copy,
        // Runs `textbook` alone; checked here so a singular `s` is refused at once.
        (Method::InverseTextbook, _) => {
            coeffs.traditional.to_direct()?;
            Prepared::Copy
        }
    })
}
