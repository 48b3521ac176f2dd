//! Gyro g-sensitivity: the 3×3 `G` (°/s per g) of `ω = K N + G f + b` and its
//! traditional counterpart `H` (raw units per g) of `N = S ω + H f + c`, what the
//! estimate found, and the weighted least squares both gyro fits that use it share.
//!
//! Significance: a Wald test of `G = 0`, `χ² = Σ_j G_jᵀ Cov(G_j)⁻¹ G_j` over the three
//! rows (9 degrees of freedom), `Cov` including every term the bias has (noise, the
//! unknown Earth rate, the `K` it was computed with). `G` is significant when the
//! p-value is below [`SIGNIFICANCE_P`].

use super::lsq::{self, LsqError};
use nalgebra::{DMatrix, DVector, Matrix3};

/// p-value below which `G = 0` is rejected.
pub const SIGNIFICANCE_P: f64 = 1e-3;

/// Whether the gyro estimate fits g-sensitivity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GSensitivityMode {
    /// Estimate `G` when the rest points excite it (their forces span 3 dimensions) and
    /// apply it (write it to the coefficients) only when significant; otherwise the
    /// calibration is the one without `G`, and the estimate is reported as not
    /// significant.
    #[default]
    Auto,
    /// Estimate and apply `G` whenever it is excited, significant or not.
    Always,
    /// Do not estimate `G` (the paper's model).
    Off,
}

/// What the gyro estimate found about g-sensitivity.
#[derive(Debug, Clone, PartialEq)]
pub struct GSensitivityEstimate {
    /// Direct `G`, °/s per g, row = gyro axis, column = force axis.
    pub direct: Matrix3<f64>,
    /// 1σ of each element of `G`.
    pub direct_sigma: Matrix3<f64>,
    /// Traditional `H`, raw gyro units per g.
    pub traditional: Matrix3<f64>,
    /// 1σ of each element of `H`.
    pub traditional_sigma: Matrix3<f64>,
    /// Wald statistic of `G = 0` (9 degrees of freedom).
    pub chi2: f64,
    /// Its p-value.
    pub p_value: f64,
    /// `p_value < SIGNIFICANCE_P`.
    pub significant: bool,
    /// Whether the calibration (its `K`, `b`, `S`, `c` and the coefficient file) uses
    /// `G`: significant, or [`GSensitivityMode::Always`].
    pub applied: bool,
    /// Rest points (static, zero-rate and position points) the estimate used.
    pub rest_points: usize,
}

/// A weighted least-squares fit of one right-hand side.
#[derive(Debug, Clone)]
pub(crate) struct Weighted {
    /// The estimate.
    pub x: DVector<f64>,
    /// Its covariance: `s² (AᵀWA)⁻¹` with `s² = max(1, χ²/dof)` (the a priori
    /// variances, inflated when the residuals say they are too small).
    pub cov: DMatrix<f64>,
    /// `(AᵀWA)⁻¹`.
    pub cov_unscaled: DMatrix<f64>,
    /// Unweighted residuals `y − A x`.
    pub residuals: DVector<f64>,
    /// Condition number of the weighted design.
    pub condition: f64,
    /// The weights used, `1/var` (with the floor of a noise-free equation).
    pub weights: Vec<f64>,
}

/// Solve `y ≈ A x` with a priori variances `var` of the equations.
pub(crate) fn solve_weighted(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    var: &[f64],
) -> Result<Weighted, LsqError> {
    let (m, p) = a.shape();
    // A noise-free equation (a simulation without noise, no unknown Earth rate along
    // that axis) keeps a variance of 1e-8 of the largest, so that the weighted design
    // stays well conditioned (weights within 1e4 in amplitude).
    let ymax = y.amax().max(1.0);
    let vmax = var.iter().copied().fold(0.0, f64::max);
    let floor = (1e-12 * ymax).powi(2).max(1e-8 * vmax);
    let weights: Vec<f64> = var.iter().map(|v| 1.0 / v.max(floor)).collect();
    let w: Vec<f64> = weights.iter().map(|w| w.sqrt()).collect();
    let aw = DMatrix::from_fn(m, p, |r, c| a[(r, c)] * w[r]);
    let yw = DMatrix::from_fn(m, 1, |r, _| y[r] * w[r]);
    // Every caller's last column is the bias column (constant, or a turn's duration):
    // the condition is of the centred design, whatever the raw outputs' offset.
    let fit = lsq::solve_with_bias(&aw, &yw, p - 1)?;
    let x = fit.x.column(0).into_owned();
    let residuals = y - a * &x;
    let chi2 = fit.residuals.column(0).norm_squared();
    let dof = (m - p).max(1) as f64;
    let s2 = (chi2 / dof).max(1.0);
    Ok(Weighted {
        cov: &fit.cov_unscaled * s2,
        cov_unscaled: fit.cov_unscaled,
        x,
        residuals,
        condition: fit.condition,
        weights,
    })
}

/// The covariance a fit `x = P y` gets from an error that is the same in every repeat
/// of a test point (the unknown Earth rate: one set-up, one heading), beyond what
/// independent errors of 1σ `sigma` give: `Σ_{r≠s, same base} σ_r σ_s p_r p_sᵀ`.
pub(crate) fn repeat_correlated(p: &DMatrix<f64>, bases: &[&str], sigma: &[f64]) -> DMatrix<f64> {
    let q = p.nrows();
    let mut out = DMatrix::zeros(q, q);
    let mut done = vec![false; bases.len()];
    for r in 0..bases.len() {
        if done[r] {
            continue;
        }
        let mut v = DVector::zeros(q);
        let mut diag = DMatrix::zeros(q, q);
        for s in r..bases.len() {
            if bases[s] == bases[r] {
                done[s] = true;
                let col = p.column(s) * sigma[s];
                diag += &col * col.transpose();
                v += col;
            }
        }
        out += &v * v.transpose() - diag;
    }
    out
}

/// Wald χ² of `G = 0` from the rows' estimates `g[j]` (3-vectors) and their 3×3
/// covariances; `None` when a covariance cannot be inverted.
pub(crate) fn wald(g: &[DVector<f64>; 3], cov: &[DMatrix<f64>; 3]) -> Option<f64> {
    let mut chi2 = 0.0;
    for j in 0..3 {
        let inv = cov[j].clone().try_inverse()?;
        chi2 += g[j].dot(&(&inv * &g[j]));
    }
    chi2.is_finite().then_some(chi2)
}
