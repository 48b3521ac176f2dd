//! Linear least squares `Y ≈ A X` by SVD, with the diagnostics a calibration needs:
//! rank, condition number, per-column residual variance and the unscaled covariance
//! `(AᵀA)⁻¹ = V Σ⁻² Vᵀ` (never formed from the normal matrix).

use nalgebra::{DMatrix, DVector, SVD};

/// Singular values below `RANK_TOL × σ_max` count as zero. The designs here are
/// well scaled (rates in °/s, forces in g, outputs near identity), so a true loss of
/// excitation shows up as a singular value many orders below this.
pub const RANK_TOL: f64 = 1e-9;

/// Result of a least-squares fit of `q` right-hand sides sharing one `m×p` design.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The estimate, `p×q` (column j solves right-hand side j).
    pub x: DMatrix<f64>,
    /// `(AᵀA)⁻¹`, `p×p`: the covariance of column j is `sigma2[j] × cov_unscaled`.
    pub cov_unscaled: DMatrix<f64>,
    /// Residuals `Y − A X`, `m×q`.
    pub residuals: DMatrix<f64>,
    /// Residual variance per column, `|r_j|² / (m − p)`.
    pub sigma2: DVector<f64>,
    /// Numerical rank of A (= p, or the fit is refused).
    pub rank: usize,
    /// Condition number σ_max / σ_min of A.
    pub condition: f64,
}

impl Fit {
    /// 1σ of element (i, j) of the estimate.
    pub fn sigma(&self, i: usize, j: usize) -> f64 {
        (self.sigma2[j] * self.cov_unscaled[(i, i)]).max(0.0).sqrt()
    }
}

/// Why a fit was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum LsqError {
    /// Fewer rows than unknowns + 1 (no degree of freedom for the residual variance).
    TooFewRows {
        /// Rows given.
        rows: usize,
        /// Rows needed.
        need: usize,
    },
    /// A has a (numerical) null space: `direction` is a unit vector in it.
    RankDeficient {
        /// Numerical rank.
        rank: usize,
        /// Right singular vector of the smallest singular value.
        direction: Vec<f64>,
    },
    /// A non-finite number in A or Y, or the SVD did not converge.
    NonFinite,
}

/// Iteration cap of the SVD: it converges in a few dozen sweeps on finite data; the cap
/// turns pathological input (overflowing products) into an error instead of a hang.
const SVD_MAX_ITERATIONS: usize = 10_000;

fn svd(a: &DMatrix<f64>, u: bool) -> Result<SVD<f64, nalgebra::Dyn, nalgebra::Dyn>, LsqError> {
    if a.iter().any(|v| !v.is_finite()) {
        return Err(LsqError::NonFinite);
    }
    let svd = SVD::try_new(a.clone(), u, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(LsqError::NonFinite)?;
    if svd.singular_values.iter().any(|s| !s.is_finite()) {
        return Err(LsqError::NonFinite);
    }
    Ok(svd)
}

/// Rank, condition number and the weakest direction of `a`.
pub fn rank_and_condition(a: &DMatrix<f64>) -> Result<(usize, f64, Vec<f64>), LsqError> {
    let svd = svd(a, false)?;
    let sv = &svd.singular_values;
    let max = sv.max();
    let (imin, min) =
        sv.iter().enumerate().fold(
            (0, f64::INFINITY),
            |acc, (i, &s)| if s < acc.1 { (i, s) } else { acc },
        );
    let rank = sv.iter().filter(|&&s| s > RANK_TOL * max).count();
    let direction = svd
        .v_t
        .as_ref()
        .map(|vt| vt.row(imin).iter().copied().collect())
        .unwrap_or_default();
    let condition = if min > 0.0 { max / min } else { f64::INFINITY };
    Ok((rank, condition, direction))
}

/// Solve `Y ≈ A X` in the least-squares sense.
pub fn solve(a: &DMatrix<f64>, y: &DMatrix<f64>) -> Result<Fit, LsqError> {
    let (m, p) = a.shape();
    if m < p + 1 {
        return Err(LsqError::TooFewRows {
            rows: m,
            need: p + 1,
        });
    }
    if a.iter().chain(y.iter()).any(|v| !v.is_finite()) {
        return Err(LsqError::NonFinite);
    }
    let svd = svd(a, true)?;
    let (Some(u), Some(vt)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return Err(LsqError::NonFinite);
    };
    let sv = &svd.singular_values;
    let max = sv.max();
    let rank = sv.iter().filter(|&&s| s > RANK_TOL * max).count();
    if rank < p {
        let (imin, _) =
            sv.iter().enumerate().fold(
                (0, f64::INFINITY),
                |acc, (i, &s)| if s < acc.1 { (i, s) } else { acc },
            );
        return Err(LsqError::RankDeficient {
            rank,
            direction: vt.row(imin).iter().copied().collect(),
        });
    }
    let min = sv.min();
    // X = V Σ⁻¹ Uᵀ Y ; (AᵀA)⁻¹ = V Σ⁻² Vᵀ
    let inv = DMatrix::from_diagonal(&sv.map(|s| 1.0 / s));
    let v = vt.transpose();
    let x = &v * &inv * (u.transpose() * y);
    let cov_unscaled = &v * (&inv * &inv) * &vt.clone_owned();
    let residuals = y - a * &x;
    let dof = (m - p) as f64;
    let sigma2 = DVector::from_iterator(
        y.ncols(),
        residuals.column_iter().map(|c| c.norm_squared() / dof),
    );
    Ok(Fit {
        x,
        cov_unscaled,
        residuals,
        sigma2,
        rank,
        condition: max / min,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_line_fit_has_zero_residual() {
        // y = 2 t + 1
        let a = DMatrix::from_row_slice(4, 2, &[0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0, 1.0]);
        let y = DMatrix::from_row_slice(4, 1, &[1.0, 3.0, 5.0, 7.0]);
        let f = solve(&a, &y).unwrap();
        assert!((f.x[(0, 0)] - 2.0).abs() < 1e-12);
        assert!((f.x[(1, 0)] - 1.0).abs() < 1e-12);
        assert!(f.sigma2[0] < 1e-24);
        assert_eq!(f.rank, 2);
        // (AᵀA)⁻¹ for t = 0..3: [[0.2, -0.3], [-0.3, 0.7]]
        assert!((f.cov_unscaled[(0, 0)] - 0.2).abs() < 1e-12);
        assert!((f.cov_unscaled[(0, 1)] + 0.3).abs() < 1e-12);
        assert!((f.cov_unscaled[(1, 1)] - 0.7).abs() < 1e-12);
    }

    #[test]
    fn zero_column_is_rank_deficient_along_that_column() {
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 4.0, 0.0]);
        let y = DMatrix::from_row_slice(4, 1, &[1.0, 2.0, 3.0, 4.0]);
        match solve(&a, &y) {
            Err(LsqError::RankDeficient { rank, direction }) => {
                assert_eq!(rank, 1);
                assert!(direction[1].abs() > 0.999);
            }
            other => panic!("expected rank deficiency, got {other:?}"),
        }
    }
}
