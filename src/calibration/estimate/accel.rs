//! Accelerometer triad from the multiposition points.
//!
//! Direct (the paper's equation (2)): `fᵀ = [Nᵀ 1] Θ`, `Θ = [Kᵀ; bᵀ]` (4×3), one row per
//! position. Traditional: `Nᵀ = [fᵀ 1] [Sᵀ; cᵀ]`.

use super::fits::{self, axis_name, Equations};
use super::lsq;
use super::{EstimateError, EstimateOptions, PointMean, TriadEstimate};
use crate::procedure::PointKind;
use nalgebra::{DMatrix, Vector3};

const EQUATIONS: Equations = Equations {
    sensor: "accel",
    what: "positions",
    reference: "reference forces",
};

/// Whether a point saturates the accelerometers.
pub fn saturated(p: &PointMean, options: &EstimateOptions) -> bool {
    (0..3).any(|i| p.accel_peak_abs[i] >= options.full_scale.accel[i])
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
        return Err(EQUATIONS.too_few(m, 5, saturated_labels.len()));
    }
    let d = position_design(&used);
    check_excited(&d.a_f, m)?;
    let (a_n, a_f, y_f, y_n, var_sum) = (d.a_n, d.a_f, d.y_f, d.y_n, d.var_sum);
    // Column 3 is the bias: conditions of the centred designs (offset-free).
    let direct_fit =
        lsq::solve_with_bias(&a_n, &y_f, 3).map_err(|e| EQUATIONS.refused(e, m, true))?;
    let trad_fit =
        lsq::solve_with_bias(&a_f, &y_n, 3).map_err(|e| EQUATIONS.refused(e, m, false))?;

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
    EQUATIONS.estimate(
        [&direct_fit, &trad_fit],
        // The constant column (unknown 3) gives the biases.
        [
            fits::model_vector(&direct_fit, 3),
            fits::model_vector(&trad_fit, 3),
        ],
        &labels,
        "g",
        eiv,
        saturated_labels,
    )
}

/// The positions' design: one row per position.
struct PositionDesign {
    /// `[Nᵀ 1]` (raw units).
    a_n: DMatrix<f64>,
    /// `[fᵀ 1]` (g).
    a_f: DMatrix<f64>,
    /// `fᵀ` (g).
    y_f: DMatrix<f64>,
    /// `Nᵀ` (raw units).
    y_n: DMatrix<f64>,
    /// Sum of the positions' variances of the mean (raw units²).
    var_sum: Vector3<f64>,
}

/// Stack the positions into [`PositionDesign`].
fn position_design(used: &[&PointMean]) -> PositionDesign {
    let m = used.len();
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
    PositionDesign {
        a_n,
        a_f,
        y_f,
        y_n,
        var_sum,
    }
}

/// Refuse positions whose forces (`a_f`, `m` rows) do not span the three axes and
/// the bias, naming the missing direction.
fn check_excited(a_f: &DMatrix<f64>, m: usize) -> Result<(), EstimateError> {
    let (rank, _, direction) =
        lsq::rank_and_condition(a_f).map_err(|e| EQUATIONS.refused(e, m, false))?;
    if rank < 4 {
        let axis = axis_name(&direction);
        let hint = if axis == "bias" {
            "every position has the same force component along the weakest direction, so that axis and the bias cannot be separated".to_string()
        } else {
            format!("all positions lie in one plane: add positions with a {axis} component")
        };
        return Err(EstimateError::NotExcited {
            sensor: EQUATIONS.sensor,
            what: EQUATIONS.what,
            axis,
            hint,
            direction,
        });
    }
    Ok(())
}
