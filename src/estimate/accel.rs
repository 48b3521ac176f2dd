//! Accelerometer triad from the multiposition points.
//!
//! Direct (the paper's equation (2)): `fᵀ = [Nᵀ 1] Θ`, `Θ = [Kᵀ; bᵀ]` (4×3), one row per
//! position. Traditional: `Nᵀ = [fᵀ 1] [Sᵀ; cᵀ]`.

use super::lsq::{self, LsqError};
use super::{
    dominant, fit_report as report_of, EstimateError, EstimateOptions, PointMean, TriadEstimate,
    AXIS_NAMES,
};
use crate::coeffs::TriadSigma;
use crate::model::{DirectModel, TraditionalModel};
use crate::procedure::PointKind;
use nalgebra::{DMatrix, Matrix3, Vector3};

/// Whether a point saturates the accelerometers.
pub fn saturated(p: &PointMean, options: &EstimateOptions) -> bool {
    (0..3).any(|i| p.accel_peak_abs[i] >= options.accel_full_scale[i])
}

fn axis_name(direction: &[f64]) -> &'static str {
    let d = dominant(direction, 4);
    if d == 3 {
        "bias"
    } else {
        AXIS_NAMES[d]
    }
}

fn lsq_error(e: LsqError, have: usize, output: bool) -> EstimateError {
    match e {
        LsqError::TooFewRows { need, .. } => EstimateError::TooFewEquations {
            sensor: "accel",
            what: "positions",
            have,
            need,
            saturated: 0,
        },
        LsqError::RankDeficient { direction, .. } if output => EstimateError::OutputNotExcited {
            sensor: "accel",
            axis: axis_name(&direction),
            direction,
        },
        LsqError::RankDeficient { direction, .. } => EstimateError::NotExcited {
            sensor: "accel",
            what: "positions",
            axis: axis_name(&direction),
            hint: "rank-deficient reference forces".into(),
            direction,
        },
        LsqError::NonFinite => EstimateError::NonFinite {
            what: "accel design".into(),
        },
    }
}

/// Estimate the accelerometer triad (both models) from the given points' positions.
pub fn estimate(
    points: &[&PointMean],
    options: &EstimateOptions,
) -> Result<TriadEstimate, EstimateError> {
    let mut used = Vec::new();
    let mut saturated_labels = Vec::new();
    for &p in points.iter().filter(|p| p.kind == PointKind::Position) {
        if saturated(p, options) {
            saturated_labels.push(p.label.clone());
        } else {
            used.push(p);
        }
    }
    let m = used.len();
    if m < 5 {
        return Err(EstimateError::TooFewEquations {
            sensor: "accel",
            what: "positions",
            have: m,
            need: 5,
            saturated: saturated_labels.len(),
        });
    }
    let mut a_n = DMatrix::zeros(m, 4);
    let mut a_f = DMatrix::zeros(m, 4);
    let mut y_f = DMatrix::zeros(m, 3);
    let mut y_n = DMatrix::zeros(m, 3);
    let mut var_sum = Vector3::zeros();
    for (r, p) in used.iter().enumerate() {
        for i in 0..3 {
            a_n[(r, i)] = p.accel_mean[i];
            a_f[(r, i)] = p.ref_force_g[i];
            y_f[(r, i)] = p.ref_force_g[i];
            y_n[(r, i)] = p.accel_mean[i];
        }
        a_n[(r, 3)] = 1.0;
        a_f[(r, 3)] = 1.0;
        var_sum += p.accel_var_of_mean;
    }
    let (rank, _, direction) = lsq::rank_and_condition(&a_f).map_err(|e| lsq_error(e, m, false))?;
    if rank < 4 {
        let axis = axis_name(&direction);
        let hint = if axis == "bias" {
            "every position has the same force component along the weakest direction, so that axis and the bias cannot be separated".to_string()
        } else {
            format!("all positions lie in one plane: add positions with a {axis} component")
        };
        return Err(EstimateError::NotExcited {
            sensor: "accel",
            what: "positions",
            axis,
            hint,
            direction,
        });
    }
    let direct_fit = lsq::solve(&a_n, &y_f).map_err(|e| lsq_error(e, m, true))?;
    let trad_fit = lsq::solve(&a_f, &y_n).map_err(|e| lsq_error(e, m, false))?;

    let mut k = Matrix3::zeros();
    let mut k_sigma = Matrix3::zeros();
    let mut s = Matrix3::zeros();
    let mut s_sigma = Matrix3::zeros();
    let mut bias = Vector3::zeros();
    let mut bias_sigma = Vector3::zeros();
    let mut c = Vector3::zeros();
    let mut c_sigma = Vector3::zeros();
    for j in 0..3 {
        for i in 0..3 {
            k[(j, i)] = direct_fit.x[(i, j)];
            k_sigma[(j, i)] = direct_fit.sigma(i, j);
            s[(j, i)] = trad_fit.x[(i, j)];
            s_sigma[(j, i)] = trad_fit.sigma(i, j);
        }
        bias[j] = direct_fit.x[(3, j)];
        bias_sigma[j] = direct_fit.sigma(3, j);
        c[j] = trad_fit.x[(3, j)];
        c_sigma[j] = trad_fit.sigma(3, j);
    }
    let labels: Vec<String> = used.iter().map(|p| p.label.clone()).collect();
    // Errors-in-variables: noise variance of each raw regressor against its spread
    // about the mean (the constant column takes the mean).
    let eiv = (0..3)
        .map(|i| {
            let col = a_n.column(i);
            let mean = col.mean();
            let spread: f64 = col.iter().map(|v| (v - mean).powi(2)).sum();
            var_sum[i] / spread.max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max);
    let traditional = TraditionalModel { s, c };
    // A coefficient file with a singular `s` is refused on reading: never write one.
    traditional
        .to_direct()
        .map_err(|source| EstimateError::Model {
            sensor: "accel",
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
        direct_fit: report_of(&direct_fit, &labels, "g", Some(eiv)),
        traditional_fit: report_of(&trad_fit, &labels, "raw", None),
        points_used: m,
        static_scatter_rms: None,
        earth_rate_sigma: None,
        saturated: saturated_labels,
        unpaired: Vec::new(),
    })
}
