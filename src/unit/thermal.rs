//! Temperature terms of the two models (coefficient file `mimu-coefficients/2`,
//! docs/formats.md §2): each model's matrix and vector are polynomials in the
//! temperature offset `ΔT = T − t_ref_c` (°C),
//!
//! * direct: `K(T) = K + Σ_j K_j ΔT^j`, `b(T) = b + Σ_j b_j ΔT^j`, so that
//!   `x = K(T) N + b(T)` stays a multiply-add at any temperature;
//! * traditional: `S(T) = S + Σ_j S_j ΔT^j`, `c(T) = c + Σ_j c_j ΔT^j`, whose
//!   compensation `x = S(T)⁻¹ (N − c(T))` needs a new inverse whenever `T` moves.
//!
//! The values at `t_ref_c` (`K`, `b`, `S`, `c`) are the models of `crate::model`; this
//! module holds only the terms `j = 1 ..= degree` and evaluates them (Horner).

use crate::model::{DirectModel, TraditionalModel};
use nalgebra::{Matrix3, Vector3};

/// Highest polynomial degree a coefficient file may carry.
pub const MAX_DEGREE: usize = 3;

/// How far beyond its calibrated range (`t_range_c`, the plateaus' span) a set of
/// terms is used, °C: a reading up to this much outside is compensated at its own
/// temperature (a short extrapolation, checked when the file is read), one further out
/// at the edge of the widened range and flagged
/// (`kernel::status::TEMPERATURE_OUT_OF_RANGE`).
pub const RANGE_MARGIN_C: f64 = 5.0;

/// The valid range of terms whose file states no `t_range_c`, °C: the industrial range
/// (−40 … 85 °C), the one the reader checks such terms over. No margin is added.
pub const DEFAULT_VALID_RANGE_C: [f64; 2] = [-40.0, 85.0];

/// 1σ of every temperature term, in the units of the term it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct TermsSigma {
    /// σ of each element of each matrix term, per °C^j.
    pub matrix: Vec<Matrix3<f64>>,
    /// σ of each element of each vector term, per °C^j.
    pub vector: Vec<Vector3<f64>>,
}

/// The temperature terms of one model of one triad.
#[derive(Debug, Clone, PartialEq)]
pub struct TemperatureTerms {
    /// Reference temperature, °C: the model's own matrix and vector are its values here.
    pub t_ref_c: f64,
    /// Matrix terms `M_j`, `j = 1 ..= degree` (index 0 is `j = 1`), units of the matrix
    /// per °C^j.
    pub matrix: Vec<Matrix3<f64>>,
    /// Vector terms `v_j`, same length as `matrix`, units of the vector per °C^j.
    pub vector: Vec<Vector3<f64>>,
    /// Uncertainties of the terms, when the calibration estimated them.
    pub sigma: Option<TermsSigma>,
    /// Temperature range the terms were calibrated over, °C (`[lowest, highest]`
    /// plateau); outside it the polynomial is an extrapolation.
    pub t_range_c: Option<[f64; 2]>,
}

impl TemperatureTerms {
    /// The polynomial degree (number of terms).
    pub fn degree(&self) -> usize {
        self.matrix.len()
    }

    /// `ΔT = temp_c − t_ref_c`, °C.
    pub fn delta_c(&self, temp_c: f64) -> f64 {
        temp_c - self.t_ref_c
    }

    /// `at_ref + Σ_j M_j ΔT^j`, by Horner's rule.
    pub fn matrix_at(&self, at_ref: &Matrix3<f64>, temp_c: f64) -> Matrix3<f64> {
        let dt = self.delta_c(temp_c);
        at_ref + horner(&self.matrix, dt, Matrix3::zeros())
    }

    /// `at_ref + Σ_j v_j ΔT^j`, by Horner's rule.
    pub fn vector_at(&self, at_ref: &Vector3<f64>, temp_c: f64) -> Vector3<f64> {
        let dt = self.delta_c(temp_c);
        at_ref + horner(&self.vector, dt, Vector3::zeros())
    }

    /// The temperatures these terms are used at, °C: `t_range_c` widened by
    /// [`RANGE_MARGIN_C`] on both sides, or [`DEFAULT_VALID_RANGE_C`] without a
    /// `t_range_c`. The coefficient reader checks the model over this range; the
    /// kernels compensate a temperature outside it at its nearest edge.
    pub fn valid_range_c(&self) -> [f64; 2] {
        self.t_range_c.map_or(DEFAULT_VALID_RANGE_C, |[lo, hi]| {
            [lo - RANGE_MARGIN_C, hi + RANGE_MARGIN_C]
        })
    }

    /// Whether `temp_c` lies in the calibrated range (always true without one).
    pub fn covers(&self, temp_c: f64) -> bool {
        self.t_range_c
            .is_none_or(|[lo, hi]| (lo..=hi).contains(&temp_c))
    }
}

/// `Σ_{j≥1} terms[j−1] ΔT^j` = `ΔT (t1 + ΔT (t2 + ΔT t3))`.
fn horner<V>(terms: &[V], dt: f64, zero: V) -> V
where
    V: Copy + std::ops::Add<Output = V> + std::ops::Mul<f64, Output = V>,
{
    terms.iter().rev().fold(zero, |acc, t| (acc + *t) * dt)
}

/// The temperature terms of one triad's two models; `None` where a model does not
/// depend on temperature.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriadThermal {
    /// Terms of the direct `k` and `bias` (`[gyro.thermal]`, `[accel.thermal]`).
    pub direct: Option<TemperatureTerms>,
    /// Terms of the traditional `s` and `c` (`[traditional.gyro.thermal]`, …).
    pub traditional: Option<TemperatureTerms>,
}

impl TriadThermal {
    /// Whether either model has temperature terms.
    pub fn is_thermal(&self) -> bool {
        self.direct.is_some() || self.traditional.is_some()
    }

    /// The direct model at `temp_c` (°C), from its value at the reference temperature.
    pub fn direct_at(&self, at_ref: &DirectModel, temp_c: f64) -> DirectModel {
        match &self.direct {
            None => *at_ref,
            Some(t) => DirectModel {
                k: t.matrix_at(&at_ref.k, temp_c),
                bias: t.vector_at(&at_ref.bias, temp_c),
            },
        }
    }

    /// The traditional model at `temp_c` (°C), from its value at the reference
    /// temperature.
    pub fn traditional_at(&self, at_ref: &TraditionalModel, temp_c: f64) -> TraditionalModel {
        match &self.traditional {
            None => *at_ref,
            Some(t) => TraditionalModel {
                s: t.matrix_at(&at_ref.s, temp_c),
                c: t.vector_at(&at_ref.c, temp_c),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terms() -> TemperatureTerms {
        TemperatureTerms {
            t_ref_c: 25.0,
            matrix: vec![
                Matrix3::from_element(1e-4),
                Matrix3::from_element(-2e-6),
                Matrix3::from_element(3e-8),
            ],
            vector: vec![
                Vector3::new(0.01, -0.02, 0.03),
                Vector3::repeat(1e-4),
                Vector3::repeat(-1e-6),
            ],
            sigma: None,
            t_range_c: Some([-40.0, 85.0]),
        }
    }

    #[test]
    fn horner_equals_the_power_sum() {
        let t = terms();
        let base = Matrix3::identity();
        for temp in [-40.0, 0.0, 25.0, 31.7, 85.0] {
            let dt: f64 = temp - 25.0;
            let sum = base + t.matrix[0] * dt + t.matrix[1] * dt.powi(2) + t.matrix[2] * dt.powi(3);
            assert!((t.matrix_at(&base, temp) - sum).abs().max() < 1e-12);
            let v = t.vector[0] * dt + t.vector[1] * dt.powi(2) + t.vector[2] * dt.powi(3);
            assert!((t.vector_at(&Vector3::zeros(), temp) - v).abs().max() < 1e-12);
        }
        assert_eq!(t.matrix_at(&base, 25.0), base);
    }

    #[test]
    fn a_triad_without_terms_is_constant() {
        let th = TriadThermal::default();
        let m = DirectModel::identity();
        assert_eq!(th.direct_at(&m, 80.0), m);
        assert!(!th.is_thermal());
        let th = TriadThermal {
            direct: Some(terms()),
            traditional: None,
        };
        assert!(th.is_thermal());
        assert_ne!(th.direct_at(&m, 80.0), m);
        assert!(th.direct.as_ref().unwrap().covers(85.0));
        assert!(!th.direct.as_ref().unwrap().covers(85.1));
    }

    #[test]
    fn the_valid_range_is_the_calibrated_one_widened_or_the_industrial_one() {
        let mut t = terms();
        t.t_range_c = Some([-20.0, 55.0]);
        assert_eq!(
            t.valid_range_c(),
            [-20.0 - RANGE_MARGIN_C, 55.0 + RANGE_MARGIN_C]
        );
        t.t_range_c = None;
        assert_eq!(t.valid_range_c(), DEFAULT_VALID_RANGE_C);
    }
}
