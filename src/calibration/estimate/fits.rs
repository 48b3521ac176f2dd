//! What the gyro and accelerometer estimates share: a refused fit turned into an
//! [`EstimateError`] that names the sensor and its equations, the models read out of
//! the fits (transposed: a fit solves one output axis per column), the check that the
//! traditional model is invertible, and the [`TriadEstimate`] they make.

use super::lsq::{Fit, LsqError};
use super::{dominant, fit_report, EstimateError, TriadEstimate, AXIS_NAMES};
use crate::coeffs::TriadSigma;
use crate::model::{DirectModel, TraditionalModel};
use nalgebra::{Matrix3, Vector3};

/// The equations of one triad's fits, as the error messages name them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Equations {
    /// `gyro` or `accel`.
    pub sensor: &'static str,
    /// `rate pairs` or `positions`.
    pub what: &'static str,
    /// The regressors of the traditional fit (`reference rates`, `reference forces`).
    pub reference: &'static str,
}

/// Body axis (`x`, `y`, `z`) of the largest component of `direction`, or `bias` for a
/// fourth (constant) component.
pub(crate) fn axis_name(direction: &[f64]) -> &'static str {
    AXIS_NAMES.get(dominant(direction, 4)).unwrap_or(&"bias")
}

impl Equations {
    /// Fewer equations than `need` (`saturated` of them left out at full scale).
    pub fn too_few(&self, have: usize, need: usize, saturated: usize) -> EstimateError {
        EstimateError::TooFewEquations {
            sensor: self.sensor,
            what: self.what,
            have,
            need,
            saturated,
        }
    }

    /// The error of a refused fit of `have` equations; `output` says whether the
    /// design's columns are raw outputs (a null direction is then a dead output axis).
    pub fn refused(&self, e: LsqError, have: usize, output: bool) -> EstimateError {
        match e {
            LsqError::TooFewRows { need, .. } => self.too_few(have, need, 0),
            LsqError::RankDeficient { direction, .. } if output => {
                EstimateError::OutputNotExcited {
                    sensor: self.sensor,
                    axis: axis_name(&direction),
                    direction,
                }
            }
            LsqError::RankDeficient { direction, .. } => EstimateError::NotExcited {
                sensor: self.sensor,
                what: self.what,
                axis: axis_name(&direction),
                hint: format!("rank-deficient {}", self.reference),
                direction,
            },
            LsqError::NonFinite => EstimateError::NonFinite {
                what: format!("{} design", self.sensor),
            },
        }
    }

    /// The triad estimate from its direct and traditional fits (`fits`, whose first
    /// three unknowns are `Kᵀ` and `Sᵀ`) and the biases `[b, c]` as (value, 1σ).
    /// `labels` names the equations, `unit` is that of the direct residuals, `eiv` the
    /// direct fit's errors-in-variables attenuation, `saturated` the points left out.
    /// One point per equation is counted as used; the gyro's own diagnostics (static
    /// scatter, Earth rate, unpaired points) are left empty for the caller to fill.
    ///
    /// Refused if `S` is singular: a coefficient file with a singular `s` is refused on
    /// reading, so none is ever written.
    pub fn estimate(
        &self,
        fits: [&Fit; 2],
        biases: [(Vector3<f64>, Vector3<f64>); 2],
        labels: &[String],
        unit: &'static str,
        eiv: f64,
        saturated: Vec<String>,
    ) -> Result<TriadEstimate, EstimateError> {
        let [direct_fit, trad_fit] = fits;
        let [(bias, bias_sigma), (c, c_sigma)] = biases;
        let (k, k_sigma) = model_matrix(direct_fit);
        let (s, s_sigma) = model_matrix(trad_fit);
        let traditional = TraditionalModel { s, c };
        traditional
            .to_direct()
            .map_err(|source| EstimateError::Model {
                sensor: self.sensor,
                source,
            })?;
        Ok(TriadEstimate {
            direct: DirectModel { k, bias },
            traditional,
            sigma: TriadSigma {
                k: k_sigma,
                bias: bias_sigma,
                s: s_sigma,
                c: c_sigma,
            },
            direct_fit: fit_report(direct_fit, labels, unit, Some(eiv)),
            traditional_fit: fit_report(trad_fit, labels, "raw", None),
            points_used: labels.len(),
            static_scatter_rms: None,
            earth_rate_sigma: None,
            saturated,
            unpaired: Vec::new(),
            g_sensitivity: None,
        })
    }
}

/// The first three unknowns of a fit of `Y = A Mᵀ` as the matrix `M` and its 1σ: the
/// fit solves one output axis per column, the model has one per row.
pub(crate) fn model_matrix(fit: &Fit) -> (Matrix3<f64>, Matrix3<f64>) {
    let m = Matrix3::from_fn(|j, i| fit.x[(i, j)]);
    let sigma = Matrix3::from_fn(|j, i| fit.sigma(i, j));
    (m, sigma)
}

/// Unknown `row` of a fit (one value per output axis) and its 1σ: the constant term
/// `b` or `c` of a fit with a constant column.
pub(crate) fn model_vector(fit: &Fit, row: usize) -> (Vector3<f64>, Vector3<f64>) {
    let v = Vector3::from_fn(|j, _| fit.x[(row, j)]);
    let sigma = Vector3::from_fn(|j, _| fit.sigma(row, j));
    (v, sigma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::lsq;
    use nalgebra::DMatrix;

    #[test]
    fn the_model_is_the_transposed_solution() {
        // Y = A Mᵀ + 1 bᵀ with a known M and b, exact: the fit gives them back.
        let m = Matrix3::new(1.0, 0.1, -0.2, 0.05, 2.0, 0.3, -0.1, 0.2, 3.0);
        let b = Vector3::new(0.5, -1.0, 2.0);
        let inputs = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 0.0],
            [0.0, -1.0, 2.0],
            [3.0, 0.5, -1.0],
        ];
        let a = DMatrix::from_fn(
            inputs.len(),
            4,
            |r, c| {
                if c == 3 {
                    1.0
                } else {
                    inputs[r][c]
                }
            },
        );
        let y = DMatrix::from_fn(inputs.len(), 3, |r, j| {
            (m * Vector3::from(inputs[r]) + b)[j]
        });
        let fit = lsq::solve(&a, &y).unwrap();
        let (mm, ms) = model_matrix(&fit);
        let (bb, bs) = model_vector(&fit, 3);
        assert!((mm - m).abs().max() < 1e-12, "{mm}");
        assert!((bb - b).abs().max() < 1e-12, "{bb}");
        assert!(ms.max() < 1e-9 && bs.max() < 1e-9);
    }

    #[test]
    fn a_null_direction_names_its_axis_or_the_bias() {
        assert_eq!(axis_name(&[0.1, -0.9, 0.2]), "y");
        assert_eq!(axis_name(&[0.1, 0.1, 0.2, -0.95]), "bias");
        let eq = Equations {
            sensor: "accel",
            what: "positions",
            reference: "reference forces",
        };
        let e = eq.refused(
            LsqError::RankDeficient {
                rank: 3,
                direction: vec![0.0, 0.0, 1.0, 0.0],
            },
            9,
            false,
        );
        assert!(
            matches!(&e, EstimateError::NotExcited { sensor: "accel", axis: "z", hint, .. } if hint == "rank-deficient reference forces"),
            "{e:?}"
        );
    }
}
