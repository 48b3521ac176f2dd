//! Linear least squares `Y ≈ A X` by SVD, with the diagnostics a calibration needs:
//! rank, condition number, per-column residual variance and the unscaled covariance
//! `(AᵀA)⁻¹ = V Σ⁻² Vᵀ` (never formed from the normal matrix).
//!
//! The SVD is of the column-scaled design `A D⁻¹` (D: the column norms, so every
//! column has unit norm), and `X = D⁻¹ X̃`. Rank and condition number are those of the
//! scaled design: they do not depend on the units of the columns, so raw outputs in
//! counts (4096 LSB per g) next to a constant column of ones give the same figures as
//! the same data in g.
//!
//! A design with a bias column (a constant, or a turn's duration next to its
//! integrated outputs) reports the condition number of the *centred* design instead
//! ([`solve_with_bias`], [`offset_free_condition`]): every other column made
//! orthogonal to the bias column, then all scaled to unit norm. A constant raw offset
//! `o` adds `o ×` the bias column to the raw-output columns and so changes neither that
//! number nor the fit's `K` (only `b`, by `−K o`); the plain scaled design's number
//! grows with `|o|`.

use nalgebra::{DMatrix, DVector, SVD};

/// Singular values of the column-scaled design below `RANK_TOL × σ_max` count as
/// zero. With unit-norm columns a true loss of excitation (a column that is a
/// combination of the others) shows up many orders below this, whatever the units.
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
    /// Condition number σ_max / σ_min of the column-scaled design `A D⁻¹` (unit-norm
    /// columns): independent of the units of each column.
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
    /// A has a (numerical) null space: `direction` is a unit vector in it (in the
    /// unknowns of A, not of the scaled design).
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

/// The norm of every column of `a` (1 for a zero column, which stays zero and so
/// rank-deficient), and `a` with its columns divided by them.
fn scale_columns(a: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let norms = DVector::from_iterator(
        a.ncols(),
        a.column_iter().map(|c| match c.norm() {
            n if n > 0.0 && n.is_finite() => n,
            _ => 1.0,
        }),
    );
    let mut scaled = a.clone();
    for (mut c, n) in scaled.column_iter_mut().zip(norms.iter()) {
        c /= *n;
    }
    (norms, scaled)
}

/// The weakest direction of the scaled design as a unit vector in A's unknowns:
/// `A D⁻¹ ṽ ≈ 0` means `A v ≈ 0` for `v = D⁻¹ ṽ`.
fn weakest_direction(vt: &DMatrix<f64>, imin: usize, norms: &DVector<f64>) -> Vec<f64> {
    let v = vt.row(imin).transpose().component_div(norms);
    let n = v.norm();
    v.iter().map(|x| if n > 0.0 { x / n } else { *x }).collect()
}

fn smallest(sv: &DVector<f64>) -> (usize, f64) {
    sv.iter().enumerate().fold(
        (0, f64::INFINITY),
        |acc, (i, &s)| if s < acc.1 { (i, s) } else { acc },
    )
}

/// Rank, condition number (both of the column-scaled design) and the weakest
/// direction of `a`.
pub fn rank_and_condition(a: &DMatrix<f64>) -> Result<(usize, f64, Vec<f64>), LsqError> {
    if a.iter().any(|v| !v.is_finite()) {
        return Err(LsqError::NonFinite);
    }
    let (norms, scaled) = scale_columns(a);
    let svd = svd(&scaled, false)?;
    let sv = &svd.singular_values;
    let max = sv.max();
    let (imin, min) = smallest(sv);
    let rank = sv.iter().filter(|&&s| s > RANK_TOL * max).count();
    let direction = svd
        .v_t
        .as_ref()
        .map(|vt| weakest_direction(vt, imin, &norms))
        .unwrap_or_default();
    let condition = if min > 0.0 { max / min } else { f64::INFINITY };
    Ok((rank, condition, direction))
}

/// Condition number σ_max / σ_min of `a` centred about its column `bias`: every
/// other column minus its projection on column `bias` (for a constant column, minus
/// its mean), then every column scaled to unit norm. Adding multiples of the bias
/// column to the other columns (a constant raw offset) leaves it unchanged.
pub fn offset_free_condition(a: &DMatrix<f64>, bias: usize) -> Result<f64, LsqError> {
    if bias >= a.ncols() {
        return Err(LsqError::NonFinite);
    }
    let c = a.column(bias).into_owned();
    let cc = c.norm_squared();
    let mut centred = a.clone();
    if cc > 0.0 {
        for k in (0..a.ncols()).filter(|&k| k != bias) {
            let along = c.dot(&a.column(k)) / cc;
            centred.column_mut(k).axpy(-along, &c, 1.0);
        }
    }
    let (_, scaled) = scale_columns(&centred);
    let sv = svd(&scaled, false)?.singular_values;
    let (max, min) = (sv.max(), smallest(&sv).1);
    Ok(if min > 0.0 { max / min } else { f64::INFINITY })
}

/// [`solve`] of a design whose column `bias` is the bias (constant) column: the
/// same fit, its `condition` that of the centred design ([`offset_free_condition`]).
pub fn solve_with_bias(a: &DMatrix<f64>, y: &DMatrix<f64>, bias: usize) -> Result<Fit, LsqError> {
    let mut fit = solve(a, y)?;
    fit.condition = offset_free_condition(a, bias)?;
    Ok(fit)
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
    let (norms, scaled) = scale_columns(a);
    let svd = svd(&scaled, true)?;
    let (Some(u), Some(vt)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return Err(LsqError::NonFinite);
    };
    let sv = &svd.singular_values;
    let max = sv.max();
    let rank = sv.iter().filter(|&&s| s > RANK_TOL * max).count();
    if rank < p {
        return Err(LsqError::RankDeficient {
            rank,
            direction: weakest_direction(vt, smallest(sv).0, &norms),
        });
    }
    let min = sv.min();
    // With Ã = A D⁻¹ = U Σ Vᵀ: X = D⁻¹ V Σ⁻¹ Uᵀ Y ; (AᵀA)⁻¹ = D⁻¹ V Σ⁻² Vᵀ D⁻¹
    let inv = DMatrix::from_diagonal(&sv.map(|s| 1.0 / s));
    let d_inv = DMatrix::from_diagonal(&norms.map(|n| 1.0 / n));
    let w = &d_inv * vt.transpose();
    let x = &w * &inv * (u.transpose() * y);
    let cov_unscaled = &w * (&inv * &inv) * w.transpose();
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

/// A weighted least-squares fit of one right-hand side whose equation variances are a
/// sum of variance components, `var_i = Σ_k θ_k q_ki`, with the factors `θ_k`
/// estimated from the residuals ([`solve_components`]).
#[derive(Debug, Clone)]
pub struct ComponentFit {
    /// The estimate.
    pub x: DVector<f64>,
    /// Its covariance `(AᵀWA)⁻¹`, `W = diag(1/var_i)` with the estimated factors.
    pub cov: DMatrix<f64>,
    /// Residuals `y − A x`.
    pub residuals: DVector<f64>,
    /// The factor `θ_k` of each component.
    pub factors: Vec<f64>,
    /// The redundancy of each component, `Σ_i θ_k q_ki w_i (1 − h_ii)` (they sum to
    /// `m − p`): how many residual degrees of freedom its factor rests on.
    pub redundancy: Vec<f64>,
    /// Condition number of the weighted design (column-scaled, [`Fit::condition`]).
    pub condition: f64,
}

/// Iterations of [`solve_components`]; the factors settle to 1e-6 in a few dozen.
const COMPONENT_ITERATIONS: usize = 200;

/// The equation variances of factors `theta`, with a floor that keeps a noise-free
/// equation's weight finite (1e-8 of the largest variance, in amplitude 1e4).
fn component_variances(q: &[Vec<f64>], theta: &[f64], m: usize, ymax: f64) -> Vec<f64> {
    let var: Vec<f64> = (0..m)
        .map(|i| q.iter().zip(theta).map(|(qk, t)| t * qk[i]).sum())
        .collect();
    let vmax = var.iter().copied().fold(0.0, f64::max);
    let floor = (1e-12 * ymax).powi(2).max(1e-8 * vmax);
    var.into_iter().map(|v| v.max(floor)).collect()
}

/// One weighted fit: the estimate, `(AᵀWA)⁻¹`, the residuals and each equation's
/// redundancy number `r_i = 1 − h_ii`, `h_ii = w_i a_iᵀ (AᵀWA)⁻¹ a_i`.
fn weighted_pass(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    var: &[f64],
) -> Result<(Fit, DVector<f64>, Vec<f64>), LsqError> {
    let (m, p) = a.shape();
    let w: Vec<f64> = var.iter().map(|v| 1.0 / v.sqrt()).collect();
    let aw = DMatrix::from_fn(m, p, |r, c| a[(r, c)] * w[r]);
    let yw = DMatrix::from_fn(m, 1, |r, _| y[r] * w[r]);
    let fit = solve(&aw, &yw)?;
    let residuals = y - a * fit.x.column(0);
    let r: Vec<f64> = (0..m)
        .map(|i| {
            let ai = aw.row(i).transpose();
            1.0 - ai.dot(&(&fit.cov_unscaled * &ai))
        })
        .collect();
    Ok((fit, residuals, r))
}

/// Solve `y ≈ A x` with equation variances `var_i = Σ_k θ_k q_ki` (`q[k]`: component
/// k's a priori variance of each equation, 0 where it does not enter) and the factors
/// estimated from the residuals by Förstner's iteration of Helmert's estimate:
/// `θ_k ← θ_k · (Σ_i q_ki w_i² v_i²) / (Σ_i q_ki w_i r_i)` with `w_i = 1/var_i`, the
/// residuals `v` and redundancy numbers `r_i = 1 − h_ii` of the current weighted fit,
/// until no factor moves by more than 1e-6 of itself. A component that is one group's
/// a priori variance gets `θ_k = χ²_k / r_k`, its own residuals' χ² over its own
/// redundancy. Each factor is kept at or above `floor[k]` (1 for a component whose a
/// priori variance is a known lower bound, such as the samples' own noise), and starts
/// at `start[k]` (> 0).
pub fn solve_components(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    q: &[Vec<f64>],
    start: &[f64],
    floor: &[f64],
) -> Result<ComponentFit, LsqError> {
    let m = a.nrows();
    let ymax = y.amax().max(1.0);
    let mut theta: Vec<f64> = start
        .iter()
        .zip(floor)
        .map(|(s, f)| s.max(*f).max(f64::MIN_POSITIVE))
        .collect();
    let mut iterations = 0;
    loop {
        let var = component_variances(q, &theta, m, ymax);
        let (fit, v, r) = weighted_pass(a, y, &var)?;
        let redundancy: Vec<f64> = q
            .iter()
            .zip(&theta)
            .map(|(qk, t)| (0..m).map(|i| t * qk[i] * r[i] / var[i]).sum())
            .collect();
        let next: Vec<f64> = q
            .iter()
            .zip(&theta)
            .zip(floor)
            .map(|((qk, t), f)| {
                let num: f64 = (0..m).map(|i| qk[i] * (v[i] / var[i]).powi(2)).sum();
                let den: f64 = (0..m).map(|i| qk[i] * r[i] / var[i]).sum();
                // A component whose equations hold less than one residual degree of
                // freedom (a group the unknowns fit exactly) keeps its factor.
                let dof: f64 = (0..m).filter(|&i| qk[i] > 0.0).map(|i| r[i]).sum();
                let t = if dof >= 1.0 && den > 0.0 && num.is_finite() {
                    t * num / den
                } else {
                    *t
                };
                t.max(*f)
            })
            .collect();
        iterations += 1;
        let settled = next
            .iter()
            .zip(&theta)
            .all(|(n, t)| (n - t).abs() <= 1e-6 * t.abs().max(f64::MIN_POSITIVE));
        if settled || iterations >= COMPONENT_ITERATIONS {
            return Ok(ComponentFit {
                x: fit.x.column(0).into_owned(),
                cov: fit.cov_unscaled,
                residuals: v,
                factors: theta,
                redundancy,
                condition: fit.condition,
            });
        }
        theta = next.into_iter().map(|t| t.max(f64::MIN_POSITIVE)).collect();
    }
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

    /// A design whose third column is the sum of the first two (to rounding), and one
    /// that is well conditioned, both with a constant column like the accelerometer's.
    fn designs() -> (DMatrix<f64>, DMatrix<f64>) {
        let rows = [
            [1.0, 0.1, -0.2],
            [0.0, 1.0, 0.3],
            [-1.0, 0.2, 0.9],
            [0.5, -0.7, 0.1],
            [0.3, 0.4, -1.0],
            [-0.6, -0.5, 0.2],
            [0.8, 0.3, 0.6],
        ];
        let good = DMatrix::from_fn(7, 4, |r, c| if c == 3 { 1.0 } else { rows[r][c] });
        let flat = DMatrix::from_fn(7, 4, |r, c| match c {
            2 => (rows[r][0] + rows[r][1]) * (1.0 + 1e-14 * r as f64),
            3 => 1.0,
            _ => rows[r][c],
        });
        (good, flat)
    }

    // Issue 12: rank and condition are of the column-scaled design, so raw outputs in
    // counts (columns × 4096, the constant column not) give the figures of the same
    // data in g, and a singular design is refused at any scale.
    #[test]
    fn rank_and_condition_do_not_depend_on_the_column_units() {
        let (good, flat) = designs();
        let y = DMatrix::from_fn(7, 2, |r, j| good.row(r).sum() + j as f64);
        let base = solve(&good, &y).unwrap();
        for scale in [1e-6, 4096.0, 1e6] {
            let mut g = good.clone();
            let mut f = flat.clone();
            for c in 0..3 {
                g.column_mut(c).scale_mut(scale);
                f.column_mut(c).scale_mut(scale);
            }
            let fit = solve(&g, &y).unwrap();
            assert!(
                (fit.condition / base.condition - 1.0).abs() < 1e-9,
                "{scale}: {} vs {}",
                fit.condition,
                base.condition
            );
            // The same model in the scaled unknowns: x / scale, covariance / scale².
            for r in 0..3 {
                assert!((fit.x[(r, 0)] * scale / base.x[(r, 0)] - 1.0).abs() < 1e-9);
                let c = fit.cov_unscaled[(r, r)] * scale * scale;
                assert!((c / base.cov_unscaled[(r, r)] - 1.0).abs() < 1e-9);
            }
            assert!((fit.x[(3, 1)] - base.x[(3, 1)]).abs() < 1e-9);
            let (rank, cond, _) = rank_and_condition(&g).unwrap();
            assert_eq!(rank, 4);
            assert!((cond / base.condition - 1.0).abs() < 1e-9);
            match solve(&f, &y) {
                Err(LsqError::RankDeficient { rank, direction }) => {
                    assert_eq!(rank, 3, "{scale}");
                    // x + y − z = 0: the null direction in the unknowns of f.
                    let d = DVector::from_vec(direction);
                    assert!((&f * &d).norm() < 1e-9 * f.norm(), "{scale}: {d}");
                }
                other => panic!("{scale}: expected rank deficiency, got {other:?}"),
            }
        }
    }

    // Issue 21: a constant offset on the raw columns (o × the constant column added to
    // each) leaves the centred condition number and the slopes as they are; the
    // constant absorbs −slopes·o.
    #[test]
    fn the_centred_condition_does_not_change_with_a_constant_offset() {
        let (good, _) = designs();
        let y = DMatrix::from_fn(7, 2, |r, j| good.row(r).sum() + j as f64 + 0.01 * r as f64);
        let base = solve_with_bias(&good, &y, 3).unwrap();
        let mut shifted = good.clone();
        for c in 0..3 {
            shifted.column_mut(c).add_scalar_mut(32768.0);
        }
        let fit = solve_with_bias(&shifted, &y, 3).unwrap();
        assert!(
            (fit.condition / base.condition - 1.0).abs() < 1e-6,
            "{} vs {}",
            fit.condition,
            base.condition
        );
        // The plain scaled design's number is far larger with the offset.
        assert!(solve(&shifted, &y).unwrap().condition > 100.0 * base.condition);
        for j in 0..2 {
            for r in 0..3 {
                assert!((fit.x[(r, j)] - base.x[(r, j)]).abs() < 1e-6, "{r} {j}");
            }
            let moved: f64 = (0..3).map(|r| base.x[(r, j)] * 32768.0).sum();
            assert!((fit.x[(3, j)] - (base.x[(3, j)] - moved)).abs() < 1e-6 * moved.abs().max(1.0));
        }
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

    // Two groups, one with 10× the a priori noise it states: the factors come out near
    // 1 and 100, and the coefficient's σ from (AᵀWA)⁻¹ matches the true scatter.
    #[test]
    fn variance_components_find_each_group_its_factor() {
        let m = 400;
        let a = DMatrix::from_fn(
            m,
            2,
            |r, c| if c == 0 { (r as f64 * 0.37).sin() } else { 1.0 },
        );
        // Deterministic pseudo-normal noise (sum of 12 uniforms).
        let mut state = 12345u64;
        let mut normal = || {
            let mut s = 0.0;
            for _ in 0..12 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                s += (state >> 11) as f64 / (1u64 << 53) as f64;
            }
            s - 6.0
        };
        let y = DVector::from_fn(m, |r, _| {
            let sd = if r % 2 == 0 { 0.01 } else { 0.1 };
            2.0 * a[(r, 0)] + 0.5 + sd * normal()
        });
        let q0: Vec<f64> = (0..m)
            .map(|r| if r % 2 == 0 { 1e-4 } else { 0.0 })
            .collect();
        let q1: Vec<f64> = (0..m)
            .map(|r| if r % 2 == 0 { 0.0 } else { 1e-4 })
            .collect();
        let fit = solve_components(&a, &y, &[q0, q1], &[1.0, 1.0], &[1.0, 1.0]).unwrap();
        assert!((fit.factors[0] - 1.0).abs() < 0.25, "{:?}", fit.factors);
        assert!(
            (fit.factors[1] / 100.0 - 1.0).abs() < 0.25,
            "{:?}",
            fit.factors
        );
        let r: f64 = fit.redundancy.iter().sum();
        assert!((r - (m - 2) as f64).abs() < 1e-6, "{r}");
        assert!((fit.x[0] - 2.0).abs() < 4.0 * fit.cov[(0, 0)].sqrt());
    }
}
