//! Gyro bias and g-sensitivity from the rest points, with `K` (and `S`) from the rate
//! pairs: `G f` cancels in a ±Ω pair at one orientation, so the pairs give `K`
//! unbiased, and at rest (true rate = Earth rate)
//!
//! ```text
//! ω_E − K N̄ = G f + b        (direct, per gyro axis j: 4 unknowns G_j, b_j)
//! N̄ − S ω_E = H f + c        (traditional)
//! ```
//!
//! over every static, zero-rate and position point, `f` its reference force. Each row
//! is a weighted least squares ([`solve_weighted`]): an equation's variance is its
//! points' noise (`Σ_i K_ji² var(N̄_i)`) plus the Earth rate the record cannot give at
//! that point; the covariance adds the `K` (or `S`) uncertainty propagated through
//! `K N̄` (`J Cov(K_j) Jᵀ`, `J = −(FᵀWF)⁻¹FᵀW N̄`). The bias σ also keeps, as without
//! `G`, the unknown Earth rate taken as fully correlated across points (conservative);
//! likewise each `G` element keeps the unknown Earth rate's 1σ per g as a type-B term:
//! within one set-up its horizontal part turns smoothly with the orientation, which a
//! `G` of that size can mimic (seen in simulation: 1e-3 °/s per g at 45° N).

use super::gsens::{repeat_correlated, solve_weighted, wald, GSensitivityEstimate, SIGNIFICANCE_P};
use super::gyro::{known_earth_rate, unknown_earth_rate_sigma};
use super::lsq::{self, LsqError};
use super::poly_fit::chi2_upper_tail;
use super::{EstimateOptions, PointMean};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The rest fit: `G`, `H` and the biases that go with them.
#[derive(Debug, Clone)]
pub(crate) struct RestFit {
    /// `G`, `H`, their σ and the significance test (`applied` left false).
    pub g: GSensitivityEstimate,
    /// `b`, °/s, and its 1σ.
    pub bias: (Vector3<f64>, Vector3<f64>),
    /// `c`, raw units, and its 1σ.
    pub c: (Vector3<f64>, Vector3<f64>),
}

/// Whether the rest points' forces excite `G` apart from `b`: `[fᵀ 1]` of rank 4
/// with at least one equation to spare.
pub(crate) fn excited(rests: &[&PointMean]) -> bool {
    if rests.len() < 5 {
        return false;
    }
    let f = force_design(rests, |p| p.ref_force_g, |_| 1.0);
    matches!(lsq::rank_and_condition(&f), Ok((4, _, _)))
}

/// `[fᵀ t]` per point.
pub(crate) fn force_design(
    points: &[&PointMean],
    force: impl Fn(&PointMean) -> Vector3<f64>,
    constant: impl Fn(&PointMean) -> f64,
) -> DMatrix<f64> {
    DMatrix::from_fn(points.len(), 4, |r, c| {
        if c < 3 {
            force(points[r])[c]
        } else {
            constant(points[r])
        }
    })
}

/// One row of the rest fit: `y ≈ F x` with variances `var`, plus the covariance of
/// the matrix row (`cov_m`, 3×3) that entered `y` through `−X m` (`x_reg`, m×3), and
/// that of the unknown Earth rate (1σ `earth`, the same at every point of one
/// orientation).
fn row_fit(
    f: &DMatrix<f64>,
    y: DVector<f64>,
    var: &[f64],
    x_reg: &DMatrix<f64>,
    cov_m: &DMatrix<f64>,
    (bases, earth): (&[&str], &[f64]),
) -> Result<(DVector<f64>, DMatrix<f64>), LsqError> {
    let fit = solve_weighted(f, &y, var)?;
    let w = DMatrix::from_diagonal(&DVector::from_column_slice(&fit.weights));
    let p = &fit.cov_unscaled * f.transpose() * w;
    let jac = -(&p * x_reg);
    let cov = &fit.cov + &jac * cov_m * jac.transpose() + repeat_correlated(&p, bases, earth);
    Ok((fit.x, cov))
}

/// Fit `G`, `b`, `H`, `c` over `rests` with `K`, `S` and their per-row covariances.
pub(crate) fn fit(
    rests: &[&PointMean],
    k: &Matrix3<f64>,
    k_cov: &[DMatrix<f64>; 3],
    s: &Matrix3<f64>,
    s_cov: &[DMatrix<f64>; 3],
    options: &EstimateOptions,
) -> Result<RestFit, LsqError> {
    let m = rests.len();
    let lat = options.latitude_deg;
    let f = force_design(rests, |p| p.ref_force_g, |_| 1.0);
    let known: Vec<Vector3<f64>> = rests
        .iter()
        .map(|p| p.ref_rate_deg_s + known_earth_rate(p, lat))
        .collect();
    let unknown: Vec<Vector3<f64>> = rests
        .iter()
        .map(|p| unknown_earth_rate_sigma(p, lat))
        .collect();
    let n_reg = DMatrix::from_fn(m, 3, |r, i| rests[r].gyro_mean[i]);
    let w_reg = DMatrix::from_fn(m, 3, |r, i| known[r][i]);
    let earth_mean = unknown.iter().sum::<Vector3<f64>>() / m as f64;
    // The unknown Earth rate depends on the orientation only (one heading per
    // set-up): points with the same reference force share it, in every repeat.
    let orientation: Vec<String> = rests
        .iter()
        .map(|p| format!("{:.4?}", p.ref_force_g.as_slice()))
        .collect();
    let bases: Vec<&str> = orientation.iter().map(String::as_str).collect();
    let mut g = Matrix3::zeros();
    let mut g_sigma = Matrix3::zeros();
    let mut h = Matrix3::zeros();
    let mut h_sigma = Matrix3::zeros();
    let (mut b, mut b_sigma, mut c, mut c_sigma) = (
        Vector3::zeros(),
        Vector3::zeros(),
        Vector3::zeros(),
        Vector3::zeros(),
    );
    let mut g_rows: [DVector<f64>; 3] = Default::default();
    let mut g_covs: [DMatrix<f64>; 3] = Default::default();
    for j in 0..3 {
        let kj = k.row(j).transpose();
        let y = DVector::from_fn(m, |r, _| known[r][j] - kj.dot(&rests[r].gyro_mean));
        let var: Vec<f64> = rests
            .iter()
            .zip(&unknown)
            .map(|(p, e)| {
                (0..3)
                    .map(|i| kj[i] * kj[i] * p.gyro_var_of_mean[i])
                    .sum::<f64>()
                    + e[j] * e[j]
            })
            .collect();
        let e: Vec<f64> = unknown.iter().map(|e| e[j]).collect();
        let (x, mut cov) = row_fit(&f, y, &var, &n_reg, &k_cov[j], (&bases, &e))?;
        // Type B: within one set-up the unknown horizontal Earth rate turns smoothly
        // with the orientation, which a G of up to its size per g can mimic.
        for i in 0..3 {
            cov[(i, i)] += earth_mean[j].powi(2);
        }
        for i in 0..3 {
            g[(j, i)] = x[i];
            g_sigma[(j, i)] = cov[(i, i)].max(0.0).sqrt();
        }
        b[j] = x[3];
        b_sigma[j] = (cov[(3, 3)] + earth_mean[j].powi(2)).max(0.0).sqrt();
        g_rows[j] = x.rows(0, 3).into_owned();
        g_covs[j] = cov.view((0, 0), (3, 3)).into_owned();

        let sj = s.row(j).transpose();
        let sjj = s[(j, j)];
        let y = DVector::from_fn(m, |r, _| rests[r].gyro_mean[j] - sj.dot(&known[r]));
        let var: Vec<f64> = rests
            .iter()
            .zip(&unknown)
            .map(|(p, e)| p.gyro_var_of_mean[j] + (sjj * e[j]).powi(2))
            .collect();
        let e: Vec<f64> = unknown.iter().map(|e| sjj * e[j]).collect();
        let (x, mut cov) = row_fit(&f, y, &var, &w_reg, &s_cov[j], (&bases, &e))?;
        for i in 0..3 {
            cov[(i, i)] += (sjj * earth_mean[j]).powi(2);
        }
        for i in 0..3 {
            h[(j, i)] = x[i];
            h_sigma[(j, i)] = cov[(i, i)].max(0.0).sqrt();
        }
        c[j] = x[3];
        c_sigma[j] = (cov[(3, 3)] + (sjj * earth_mean[j]).powi(2))
            .max(0.0)
            .sqrt();
    }
    let chi2 = wald(&g_rows, &g_covs).unwrap_or(0.0);
    let p_value = chi2_upper_tail(chi2, 9);
    Ok(RestFit {
        g: GSensitivityEstimate {
            direct: g,
            direct_sigma: g_sigma,
            traditional: h,
            traditional_sigma: h_sigma,
            chi2,
            p_value,
            significant: p_value < SIGNIFICANCE_P,
            applied: false,
            rest_points: m,
        },
        bias: (b, b_sigma),
        c: (c, c_sigma),
    })
}
