//! `inverse-textbook`: the traditional model as it is usually written, as a run-time
//! method. For every sample, scalar, in f64: `S(T)` and `c(T)` of both triads by
//! Horner's rule ([`crate::thermal::TemperatureTerms::matrix_at`]), a general 3×3
//! inverse by nalgebra's `Matrix3::try_inverse`, then `f = S_a(T)⁻¹ (N_a − c_a(T))`
//! and `ω = S_g(T)⁻¹ (N_g − c_g(T) − H f)` (the gyro's g-sensitivity `H`, when the
//! coefficients have it) and the unit conversion to rad/s and m/s².
//!
//! Nothing is prepared beyond converting the file's coefficients once: no vectors, no
//! cached inverse, no structure of the matrices exploited. It is the yardstick the
//! other methods are compared with in `mimu run` (the kernel bench's
//! `TextbookInverse` row, g-sensitivity included here so that the monitor's f64
//! check applies unchanged). Inputs are widened from, and outputs rounded to, the
//! lane type; a sample whose `S(T)` is singular or whose temperature is not finite
//! comes out NaN (the status path flags it).

use super::{Lane, TriadsIn, TriadsOut, WIRE_SCALE};
use crate::coeffs::Coefficients;
use crate::model::{ModelError, TraditionalModel};
use crate::thermal::TemperatureTerms;
use nalgebra::{Matrix3, Vector3};

/// One triad's traditional model with its temperature terms (also the triad of the
/// benchmarks' [`super::thermal::TextbookInverse`]).
#[derive(Debug, Clone)]
pub(crate) struct Triad {
    pub(crate) at_ref: TraditionalModel,
    pub(crate) terms: Option<TemperatureTerms>,
    /// Calibration-domain → wire-units factor (°/s → rad/s, g → m/s²).
    pub(crate) scale: f64,
}

impl Triad {
    /// `S(T)⁻¹ (N − c(T))` in calibration units; `temp_c` `None` is the reference
    /// temperature.
    #[inline]
    pub(crate) fn solve(&self, raw: Vector3<f64>, temp_c: Option<f64>) -> Vector3<f64> {
        let (s, c) = match (&self.terms, temp_c) {
            (Some(t), Some(temp_c)) => (
                t.matrix_at(&self.at_ref.s, temp_c),
                t.vector_at(&self.at_ref.c, temp_c),
            ),
            _ => (self.at_ref.s, self.at_ref.c),
        };
        match s.try_inverse() {
            Some(inv) => inv * (raw - c),
            None => Vector3::repeat(f64::NAN),
        }
    }
}

/// The prepared coefficients of `inverse-textbook`.
#[derive(Debug, Clone)]
pub struct Textbook {
    gyro: Triad,
    accel: Triad,
    /// `H`: raw gyro units per g, when the coefficients have g-sensitivity.
    h: Option<Matrix3<f64>>,
}

impl Textbook {
    /// The traditional models of `coeffs`; refused, as for the other traditional
    /// methods, when `S` is singular at the reference temperature.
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
            h: coeffs.g_sensitivity.as_ref().map(|g| g.traditional),
        })
    }

    /// Whether the output depends on each sample's temperature.
    pub fn uses_temperature(&self) -> bool {
        self.gyro.terms.is_some() || self.accel.terms.is_some()
    }

    /// Compensate `min(input.len(), output.len())` triads, one sample at a time.
    /// Samples past the end of `temp_c` (all of them when it is empty) use the models
    /// at their reference temperature, as the other kernels do; a finite temperature
    /// is clamped to `valid_c` (`[lowest, highest]` °C, the kernel's valid range) and a
    /// non-finite one gives non-finite outputs.
    pub fn run<T: Lane>(
        &self,
        input: &TriadsIn<'_, T>,
        output: &mut TriadsOut<'_, T>,
        [lo, hi]: [f64; 2],
    ) {
        let n = input.len().min(output.len());
        let col = |s: [&[T]; 3], i: usize| {
            Vector3::new(s[0][i].to_f64(), s[1][i].to_f64(), s[2][i].to_f64())
        };
        for i in 0..n {
            let temp_c = input.temp_c.get(i).map(|t| {
                let t = t.to_f64();
                if t.is_finite() {
                    t.max(lo).min(hi)
                } else {
                    f64::NAN
                }
            });
            let force_g = self.accel.solve(col(input.accel, i), temp_c);
            let gyro_raw = match &self.h {
                Some(h) => col(input.gyro, i) - h * force_g,
                None => col(input.gyro, i),
            };
            let rate = self.gyro.solve(gyro_raw, temp_c) * self.gyro.scale;
            let force = force_g * self.accel.scale;
            for k in 0..3 {
                output.gyro[k][i] = T::from_f64(rate[k]);
                output.accel[k][i] = T::from_f64(force[k]);
            }
        }
    }
}
