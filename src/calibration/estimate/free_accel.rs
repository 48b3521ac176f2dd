//! The accelerometer triad without known orientations (docs/calibration.md, "A free
//! recording"): at rest, whatever the orientation, the specific force has the size of
//! gravity, so every still interval `i` gives one equation
//!
//! ```text
//! r_i = |K N̄_i + b| − g = 0        (N̄_i the interval's mean raw output; g in g)
//! ```
//!
//! solved by Levenberg–Marquardt (nalgebra) over the 9 unknowns below.
//!
//! **The body frame** is fixed by a convention, since `|f|` does not change when the
//! frame turns: `K` is *lower* triangular (`K_xy = K_xz = K_yz = 0`), which is the
//! same as `S = K⁻¹` lower triangular, i.e. the body x axis lies along the
//! accelerometer x's sensitive axis, the body y axis in the plane of the x and y
//! sensitive axes, and z completes a right-handed frame. Unknowns: the 6 elements
//! `K_xx, K_yx, K_yy, K_zx, K_zy, K_zz` and `b` (3). [`convention_rotation`] turns any
//! unit's frame into this one (how a truth is compared with the estimate, and how the
//! gyro estimated against these accelerometers is read).
//!
//! **Scaling.** The fit runs on centred, scaled outputs `x_i = (N̄_i − c₀) / r₀`
//! (`c₀`, `r₀` per axis from an axis-aligned ellipsoid through the means, a linear
//! fit that is also the starting point `K = I, b = 0`), so that a raw offset of
//! 32768 counts changes neither the iterations nor the condition number; `K`, `b`
//! are mapped back to raw units at the end (`K = K̃ / r₀`, `b = b̃ − K c₀`, the
//! covariance with them).
//!
//! **Weights and σ.** Equation `i` has the a-priori variance
//! `σ_i² = Σ_j (uᵢᵀ K)_j² var(N_j) / n_i` (its samples' per-sample variance `var(N_j)`
//! over their count `n_i`, `u_i` the unit force direction). The covariance is
//! `max(ŝ², 1) (JᵀWJ)⁻¹` at the solution, `W = diag(1/σ_i²)`, with the variance
//! factor `ŝ² = Σ r_i²/σ_i² / (m − 9)` from the residuals (reported: near 1 when the
//! holds were still and the noise white; above 1 when something else — temperature
//! drift, a hold that was not still — moves the means). The a-priori noise is a floor:
//! with some 30 equations `ŝ²` scatters by ±25 %, and a factor below 1 is that
//! scatter, not a unit quieter than its own samples.
//!
//! **The traditional model** is the direct one inverted: `S = K⁻¹`, `c = −S b`, its
//! σ by first-order propagation of the covariance of `K`, `b`.

use super::{lsq, EstimateError, FitReport, TriadEstimate};
use crate::coeffs::TriadSigma;
use crate::model::{DirectModel, TraditionalModel};
use crate::segment::StillInterval;
use nalgebra::{DMatrix, Matrix3, Rotation3, SMatrix, SVector, Vector3};
use thiserror::Error;

/// Unknowns of the fit (6 of a lower-triangular `K`, 3 of `b`).
pub const UNKNOWNS: usize = 9;

/// Gravity directions closer than this, degrees, are one orientation.
pub const DISTINCT_DEG: f64 = 2.0;

/// The (row, column) of `K`'s unknowns, in order.
const LOWER: [(usize, usize); 6] = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)];

type P = SVector<f64, UNKNOWNS>;

/// Settings of the free accelerometer fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeAccelOptions {
    /// Local gravity, in g (`g_local / g₀`, g₀ = 9.80665 m/s²). Default 1.
    pub gravity_g: f64,
    /// Levenberg–Marquardt iteration cap. Default 100.
    pub max_iterations: usize,
}

impl Default for FreeAccelOptions {
    fn default() -> Self {
        Self {
            gravity_g: 1.0,
            max_iterations: 100,
        }
    }
}

/// Why the free accelerometer fit was refused.
#[derive(Debug, Error)]
pub enum FreeAccelError {
    /// Fewer still intervals than unknowns + 1.
    #[error("accel (free): {have} still intervals, at least {need} are needed (9 unknowns — 6 of K in the stated frame and 3 of b — plus one for the residual variance): record at least {need} holds at orientations spread over the whole sphere (e.g. the six faces and four corners up), each still for a few seconds")]
    TooFewStills {
        /// Still intervals given.
        have: usize,
        /// Needed.
        need: usize,
    },
    /// Too few distinct orientations.
    #[error("accel (free): the {have} still intervals have only {distinct} distinct orientations (gravity directions more than {DISTINCT_DEG}° apart), at least {need} are needed for the 9 unknowns: hold the unit at more orientations, not the same one again")]
    TooSimilar {
        /// Still intervals.
        have: usize,
        /// Distinct orientations among them.
        distinct: usize,
        /// Needed.
        need: usize,
    },
    /// The orientations do not span the sphere.
    #[error("accel (free): the gravity directions of the {have} still intervals hardly vary along the {axis} axis (share of their spread {share:.1e}, at least {min:.0e} is needed), so the {axis} scale and bias cannot be separated: add holds with the {axis} axis up and down")]
    NotExcited {
        /// Still intervals.
        have: usize,
        /// Raw axis closest to the direction of least spread.
        axis: &'static str,
        /// Smallest eigenvalue of the directions' scatter matrix (of 1/3 when uniform).
        share: f64,
        /// The threshold.
        min: f64,
    },
    /// Local gravity is not a positive number of g.
    #[error("accel (free): local gravity must be a positive number of g, not {gravity_g}")]
    Gravity {
        /// The value given, g.
        gravity_g: f64,
    },
    /// The still intervals' mean outputs fit no ellipsoid.
    #[error("accel (free): the still intervals' mean outputs do not lie on an ellipsoid (a dead output, or holds that were not at rest)")]
    NoEllipsoid,
    /// Levenberg–Marquardt did not converge.
    #[error("accel (free): Levenberg–Marquardt did not converge in {iterations} iterations (the holds may not be still, or the outputs not those of one accelerometer triad)")]
    NotConverged {
        /// The iterations allowed.
        iterations: usize,
    },
    /// The Jacobian is singular at the solution.
    #[error("accel (free): the Jacobian at the solution is singular ({cause:?}): the orientations do not determine every unknown")]
    SingularJacobian {
        /// The least-squares solver's refusal.
        cause: lsq::LsqError,
    },
    /// The estimated `K` is singular or a number is not finite.
    #[error("accel (free): {0}")]
    Estimate(#[from] EstimateError),
}

/// The free accelerometer estimate: the triad (both models, σ, fit report) and what
/// the fit saw at each still interval.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeAccelEstimate {
    /// Both models, their 1σ and the fit's report; `points_used` = still intervals.
    pub triad: TriadEstimate,
    /// `|K N̄_i + b| − g` per still interval, g.
    pub residuals_g: Vec<f64>,
    /// The a-priori 1σ of each residual from its samples' variance (module docs), g.
    pub expected_sigma_g: Vec<f64>,
    /// The variance factor `ŝ²` (module docs).
    pub variance_factor: f64,
    /// Distinct orientations among the still intervals.
    pub distinct_orientations: usize,
    /// Iterations of Levenberg–Marquardt.
    pub iterations: usize,
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// The smallest share of the directions' spread the fit needs along any axis (1/3
/// when uniform over the sphere; the six faces give 1/3 too; all holds within ~10°
/// of one plane give less than 0.01).
pub const MIN_SPREAD: f64 = 0.01;

/// Centre and per-axis radius of the axis-aligned ellipsoid through `points`
/// (`Σ A_j x_j² + Σ B_j x_j = 1`, linear least squares); `None` if degenerate.
pub(crate) fn ellipsoid(points: &[Vector3<f64>]) -> Option<(Vector3<f64>, Vector3<f64>)> {
    // Shift by the mean first, so that a large offset does not make the design
    // ill-conditioned.
    let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let spread = points.iter().map(|p| (p - mean).norm()).sum::<f64>() / points.len() as f64;
    if !(spread.is_finite() && spread > 0.0) {
        return None;
    }
    let mut a = DMatrix::zeros(points.len(), 6);
    let y = DMatrix::from_element(points.len(), 1, 1.0);
    for (r, p) in points.iter().enumerate() {
        let x = (p - mean) / spread;
        for j in 0..3 {
            a[(r, j)] = x[j] * x[j];
            a[(r, 3 + j)] = x[j];
        }
    }
    let fit = lsq::solve(&a, &y).ok()?;
    let (aa, bb) = (
        Vector3::from_fn(|j, _| fit.x[(j, 0)]),
        Vector3::from_fn(|j, _| fit.x[(3 + j, 0)]),
    );
    if aa.iter().any(|&v| v <= 0.0) {
        return None;
    }
    let centre = Vector3::from_fn(|j, _| -bb[j] / (2.0 * aa[j]));
    let rhs = 1.0 + (0..3).map(|j| bb[j] * bb[j] / (4.0 * aa[j])).sum::<f64>();
    let radius = Vector3::from_fn(|j, _| (rhs / aa[j]).sqrt());
    let ok = radius.iter().all(|r| r.is_finite() && *r > 0.0);
    ok.then(|| (mean + centre * spread, radius * spread))
}

/// Directions more than [`DISTINCT_DEG`] apart (greedy clusters).
fn distinct(dirs: &[Vector3<f64>]) -> usize {
    let cos = DISTINCT_DEG.to_radians().cos();
    let mut heads: Vec<Vector3<f64>> = Vec::new();
    for d in dirs {
        if heads.iter().all(|h| h.dot(d) < cos) {
            heads.push(*d);
        }
    }
    heads.len()
}

/// Refuse intervals that cannot determine the 9 unknowns (count, distinct
/// orientations, spread), given their scaled outputs `x`.
fn check_geometry(x: &[Vector3<f64>]) -> Result<usize, FreeAccelError> {
    let have = x.len();
    let need = UNKNOWNS + 1;
    if have < need {
        return Err(FreeAccelError::TooFewStills { have, need });
    }
    let dirs: Vec<Vector3<f64>> = x.iter().filter_map(|v| v.try_normalize(1e-12)).collect();
    let d = distinct(&dirs);
    if d < need {
        return Err(FreeAccelError::TooSimilar {
            have,
            distinct: d,
            need,
        });
    }
    let scatter = dirs.iter().map(|u| u * u.transpose()).sum::<Matrix3<f64>>() / have as f64;
    let eig = scatter.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    if eig.eigenvalues[k] < MIN_SPREAD {
        let v = eig.eigenvectors.column(k);
        return Err(FreeAccelError::NotExcited {
            have,
            axis: AXES[v.iamax()],
            share: eig.eigenvalues[k],
            min: MIN_SPREAD,
        });
    }
    Ok(d)
}

/// `K̃` (lower triangular) and `b̃` of a parameter vector.
fn unpack(p: &P) -> (Matrix3<f64>, Vector3<f64>) {
    let mut k = Matrix3::zeros();
    for (i, &(r, c)) in LOWER.iter().enumerate() {
        k[(r, c)] = p[i];
    }
    (k, Vector3::new(p[6], p[7], p[8]))
}

/// The scaled problem: outputs `x_i`, their per-sample variance over the count
/// (scaled), gravity.
struct Problem<'a> {
    x: &'a [Vector3<f64>],
    var: &'a [Vector3<f64>],
    g: f64,
}

impl Problem<'_> {
    /// Residuals, a-priori variances and Jacobian rows at `p`.
    fn linearize(&self, p: &P) -> (Vec<f64>, Vec<f64>, Vec<SVector<f64, UNKNOWNS>>) {
        let (k, b) = unpack(p);
        let mut out = (Vec::new(), Vec::new(), Vec::new());
        for (x, var) in self.x.iter().zip(self.var) {
            let f = k * x + b;
            let n = f.norm().max(f64::MIN_POSITIVE);
            let u = f / n;
            let mut row = P::zeros();
            for (i, &(r, c)) in LOWER.iter().enumerate() {
                row[i] = u[r] * x[c];
            }
            row.fixed_rows_mut::<3>(6).copy_from(&u);
            let uk = k.transpose() * u;
            let v: f64 = (0..3).map(|j| uk[j] * uk[j] * var[j]).sum();
            out.0.push(n - self.g);
            out.1.push(v);
            out.2.push(row);
        }
        out
    }

    /// Weighted cost `Σ r²/σ²` with the weights `w` held fixed.
    fn cost(&self, p: &P, w: &[f64]) -> f64 {
        let (k, b) = unpack(p);
        self.x
            .iter()
            .zip(w)
            .map(|(x, w)| ((k * x + b).norm() - self.g).powi(2) * w)
            .sum()
    }
}

/// Weights `1/σ²`, the σ² floored so that a noise-free interval does not take all the
/// weight (the floor: 1e-12 of the mean, or 1e-24 g² when every one is 0).
fn weights(v: &[f64]) -> Vec<f64> {
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let floor = (mean * 1e-12).max(1e-24);
    v.iter().map(|&s| 1.0 / s.max(floor)).collect()
}

/// Levenberg–Marquardt from `K̃ = I, b̃ = 0`; the weights are refreshed from the
/// current `K̃` each iteration. Returns the solution and the iterations used.
fn solve(pr: &Problem<'_>, max_iterations: usize) -> Result<(P, usize), FreeAccelError> {
    let mut p = P::zeros();
    p[0] = pr.g;
    p[2] = pr.g;
    p[5] = pr.g;
    let mut lambda = 1e-3;
    for it in 1..=max_iterations {
        let (r, v, rows) = pr.linearize(&p);
        let w = weights(&v);
        let cost = pr.cost(&p, &w);
        let mut jtj = SMatrix::<f64, UNKNOWNS, UNKNOWNS>::zeros();
        let mut jtr = P::zeros();
        for ((row, ri), wi) in rows.iter().zip(&r).zip(&w) {
            jtj += row * row.transpose() * *wi;
            jtr += row * (ri * wi);
        }
        let mut accepted = false;
        for _ in 0..30 {
            let mut a = jtj;
            for d in 0..UNKNOWNS {
                a[(d, d)] += lambda * jtj[(d, d)].max(1e-300);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let trial = p + step;
            let c = pr.cost(&trial, &w);
            if c.is_finite() && c <= cost {
                p = trial;
                lambda = (lambda * 0.1).max(1e-12);
                accepted = true;
                let small = step.norm() <= 1e-13 * (1.0 + p.norm());
                if small || cost - c <= 1e-15 * cost {
                    return Ok((p, it));
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No step lowers the cost: at the minimum to rounding.
            return Ok((p, it));
        }
    }
    Err(FreeAccelError::NotConverged {
        iterations: max_iterations,
    })
}

/// The rotation `C` (unit frame → the convention's frame, module docs) of a unit whose
/// accelerometer forward model is `N = S f + c`: `S Cᵀ` is lower triangular with a
/// positive diagonal. In the convention's frame that unit's direct models are
/// `K' = C K`, `b' = C b` (accelerometer and gyro alike).
pub fn convention_rotation(s: &Matrix3<f64>) -> Rotation3<f64> {
    // Sᵀ = Q R (QR), so S = Rᵀ Qᵀ: S Q = Rᵀ is lower triangular, and C = Qᵀ.
    let qr = s.transpose().qr();
    let (mut q, r) = (qr.q(), qr.r());
    for j in 0..3 {
        if r[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    if q.determinant() < 0.0 {
        q.column_mut(2).neg_mut();
    }
    Rotation3::from_matrix_unchecked(q.transpose())
}

/// A direct model turned into the convention's frame by `c` ([`convention_rotation`]).
pub fn in_convention(model: &DirectModel, c: &Rotation3<f64>) -> DirectModel {
    DirectModel {
        k: c.matrix() * model.k,
        bias: c * model.bias,
    }
}

/// Estimate the accelerometer triad from still intervals at unknown orientations.
pub fn estimate(
    stills: &[StillInterval],
    options: &FreeAccelOptions,
) -> Result<FreeAccelEstimate, FreeAccelError> {
    let g = options.gravity_g;
    if !(g.is_finite() && g > 0.0) {
        return Err(FreeAccelError::Gravity { gravity_g: g });
    }
    let means: Vec<Vector3<f64>> = stills.iter().map(|s| s.accel_mean).collect();
    if means.len() < UNKNOWNS + 1 {
        return Err(FreeAccelError::TooFewStills {
            have: means.len(),
            need: UNKNOWNS + 1,
        });
    }
    // A first look about the means' centroid names a geometry that cannot work before
    // the ellipsoid is fitted; the check is repeated about the ellipsoid's centre.
    let centroid = means.iter().sum::<Vector3<f64>>() / means.len() as f64;
    check_geometry(&means.iter().map(|m| m - centroid).collect::<Vec<_>>())?;
    let (c0, r0) = ellipsoid(&means).ok_or(FreeAccelError::NoEllipsoid)?;
    let x: Vec<Vector3<f64>> = means.iter().map(|m| (m - c0).component_div(&r0)).collect();
    let distinct_orientations = check_geometry(&x)?;
    let var: Vec<Vector3<f64>> = stills
        .iter()
        .map(|s| s.accel_var.component_div(&r0.component_mul(&r0)) / s.samples() as f64)
        .collect();
    let pr = Problem {
        x: &x,
        var: &var,
        g,
    };
    let (p, iterations) = solve(&pr, options.max_iterations)?;
    let AtSolution {
        r,
        v,
        fit,
        variance_factor,
        cov_p,
    } = covariance_at(&pr, &p)?;
    let triad = raw_triad(&p, &cov_p, &c0, &r0, &fit, &r)?;
    let expected_sigma_g = v.iter().map(|s| s.sqrt()).collect();
    Ok(FreeAccelEstimate {
        triad,
        residuals_g: r,
        expected_sigma_g,
        variance_factor,
        distinct_orientations,
        iterations,
    })
}

/// The fit at the solution.
struct AtSolution {
    /// Residuals `|f| − g` per still interval (g).
    r: Vec<f64>,
    /// Their a priori variances (g²).
    v: Vec<f64>,
    /// The whitened fit: rank, condition, `(JᵀWJ)⁻¹`.
    fit: lsq::Fit,
    /// `rᵀWr / (m − 9)`.
    variance_factor: f64,
    /// Covariance of the scaled parameters `p`.
    cov_p: DMatrix<f64>,
}

/// The fit at the solution `p` of `pr` ([`AtSolution`]).
fn covariance_at(pr: &Problem<'_>, p: &P) -> Result<AtSolution, FreeAccelError> {
    let (r, v, rows) = pr.linearize(p);
    let w = weights(&v);
    // The whitened design √W J at the solution gives (JᵀWJ)⁻¹, rank and condition.
    let m = r.len();
    let a = DMatrix::from_fn(m, UNKNOWNS, |i, j| rows[i][j] * w[i].sqrt());
    let y = DMatrix::from_fn(m, 1, |i, _| r[i] * w[i].sqrt());
    let fit = lsq::solve(&a, &y).map_err(|cause| FreeAccelError::SingularJacobian { cause })?;
    let variance_factor = y.norm_squared() / (m - UNKNOWNS) as f64;
    // The samples' own noise is a floor: a factor below 1 is the scatter of its
    // estimate from m − 9 residuals, not a unit quieter than its samples.
    let cov_p = &fit.cov_unscaled * variance_factor.max(1.0);
    Ok(AtSolution {
        r,
        v,
        fit,
        variance_factor,
        cov_p,
    })
}

/// The raw-unit parameters `q = T p` of the scaled ones (linear, module docs).
fn to_raw(p: &P, c0: &Vector3<f64>, r0: &Vector3<f64>) -> P {
    let (kt, bt) = unpack(p);
    let k = Matrix3::from_fn(|i, j| kt[(i, j)] / r0[j]);
    let b = bt - k * c0;
    let mut q = P::zeros();
    for (i, &(r, c)) in LOWER.iter().enumerate() {
        q[i] = k[(r, c)];
    }
    q.fixed_rows_mut::<3>(6).copy_from(&b);
    q
}

/// Both models in raw units with their 1σ, from the scaled solution `p` and its
/// covariance.
fn raw_triad(
    p: &P,
    cov_p: &DMatrix<f64>,
    c0: &Vector3<f64>,
    r0: &Vector3<f64>,
    fit: &lsq::Fit,
    residuals: &[f64],
) -> Result<TriadEstimate, FreeAccelError> {
    let q = to_raw(p, c0, r0);
    let t = DMatrix::from_fn(UNKNOWNS, UNKNOWNS, |i, j| {
        to_raw(&P::ith(j, 1.0), c0, r0)[i]
    });
    let cov = &t * cov_p * t.transpose();
    let (k, bias) = unpack(&q);
    let direct = DirectModel { k, bias };
    let traditional = direct.to_traditional().map_err(|source| {
        FreeAccelError::Estimate(EstimateError::Model {
            sensor: "accel",
            source,
        })
    })?;
    let sigma = propagate(&direct, &traditional, &cov);
    let report = still_fit_report(fit, residuals);
    let est = TriadEstimate {
        direct,
        traditional,
        sigma,
        direct_fit: report.clone(),
        traditional_fit: report,
        points_used: residuals.len(),
        static_scatter_rms: None,
        earth_rate_sigma: None,
        saturated: Vec::new(),
        unpaired: Vec::new(),
        g_sensitivity: None,
    };
    check_finite(&est.sigma)?;
    Ok(est)
}

/// The fit report of the still intervals' residuals `||f| − g|` (g).
fn still_fit_report(fit: &lsq::Fit, residuals: &[f64]) -> FitReport {
    let labels: Vec<String> = (1..=residuals.len())
        .map(|i| format!("still {i}"))
        .collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
    let (worst, worst_residual) =
        residuals.iter().enumerate().fold(
            (0, -1.0),
            |a, (i, r)| if r.abs() > a.1 { (i, r.abs()) } else { a },
        );
    FitReport {
        equations: residuals.len(),
        unknowns: UNKNOWNS,
        rank: fit.rank,
        condition: fit.condition,
        residual_rms: Vector3::repeat(rms),
        residual_unit: "g (|f| − g)",
        worst_label: labels[worst].clone(),
        worst_residual,
        eiv_relative_bias: None,
        variance_factors: Vec::new(),
    }
}

/// Refuse a σ that is not finite.
fn check_finite(sigma: &TriadSigma) -> Result<(), FreeAccelError> {
    let all = sigma.k.iter().chain(&sigma.bias).chain(&sigma.s);
    if all.chain(&sigma.c).any(|v| !v.is_finite()) {
        return Err(FreeAccelError::Estimate(EstimateError::NonFinite {
            what: "accel (free) σ".into(),
        }));
    }
    Ok(())
}

/// 1σ of `K`, `b` (from `cov` of `q`) and of `S = K⁻¹`, `c = −S b` to first order:
/// `dS = −S dK S`, `dc = −dS b − S db`.
fn propagate(d: &DirectModel, t: &TraditionalModel, cov: &DMatrix<f64>) -> TriadSigma {
    let mut jac = DMatrix::zeros(12, UNKNOWNS);
    for j in 0..UNKNOWNS {
        let (dk, db) = unpack(&P::ith(j, 1.0));
        let ds = -t.s * dk * t.s;
        let dc = -ds * d.bias - t.s * db;
        for i in 0..9 {
            jac[(i, j)] = ds[(i / 3, i % 3)];
        }
        for i in 0..3 {
            jac[(9 + i, j)] = dc[i];
        }
    }
    let cov_t = &jac * cov * jac.transpose();
    let sd = |v: f64| v.max(0.0).sqrt();
    let mut k = Matrix3::zeros();
    for (i, &(r, c)) in LOWER.iter().enumerate() {
        k[(r, c)] = sd(cov[(i, i)]);
    }
    TriadSigma {
        k,
        bias: Vector3::from_fn(|i, _| sd(cov[(6 + i, 6 + i)])),
        s: Matrix3::from_fn(|r, c| sd(cov_t[(3 * r + c, 3 * r + c)])),
        c: Vector3::from_fn(|i, _| sd(cov_t[(9 + i, 9 + i)])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact means of a unit `N = S f + c` at force directions `dirs`.
    fn stills(s: &Matrix3<f64>, c: &Vector3<f64>, dirs: &[Vector3<f64>]) -> Vec<StillInterval> {
        dirs.iter()
            .enumerate()
            .map(|(i, f)| StillInterval {
                start: 100 * i,
                end: 100 * i + 100,
                gyro_mean: Vector3::zeros(),
                accel_mean: s * f.normalize() + c,
                gyro_var: Vector3::zeros(),
                accel_var: Vector3::repeat(1.0),
            })
            .collect()
    }

    fn spread_dirs(n: usize) -> Vec<Vector3<f64>> {
        // A golden-angle spiral: n directions spread over the sphere.
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let a = i as f64 * 2.399_963;
                let r = (1.0 - z * z).sqrt();
                Vector3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    }

    #[test]
    fn exact_counts_are_recovered_in_the_convention_frame() {
        let s = Matrix3::new(
            8100.0, 30.0, -50.0, -40.0, 8270.0, 45.0, 30.0, -60.0, 8290.0,
        );
        let c = Vector3::new(32930.0, 32650.0, 32970.0);
        let e = estimate(
            &stills(&s, &c, &spread_dirs(20)),
            &FreeAccelOptions::default(),
        )
        .unwrap();
        let truth = TraditionalModel { s, c }.to_direct().unwrap();
        let want = in_convention(&truth, &convention_rotation(&s));
        assert!(
            (e.triad.direct.k - want.k).abs().max() < 1e-12,
            "{}",
            e.triad.direct.k
        );
        assert!((e.triad.direct.bias - want.bias).abs().max() < 1e-9);
        assert!(want.k[(0, 1)].abs() < 1e-18 && e.triad.direct.k[(0, 1)] == 0.0);
    }

    #[test]
    fn too_few_and_too_similar_orientations_are_refused_by_name() {
        let (s, c) = (Matrix3::identity(), Vector3::zeros());
        let e = estimate(
            &stills(&s, &c, &spread_dirs(7)),
            &FreeAccelOptions::default(),
        );
        assert!(matches!(
            e.unwrap_err(),
            FreeAccelError::TooFewStills { have: 7, need: 10 }
        ));
        // Twelve holds, but only the six faces.
        let faces: Vec<Vector3<f64>> = (0..12)
            .map(|i| Vector3::ith(i % 3, if i % 6 < 3 { 1.0 } else { -1.0 }))
            .collect();
        let e = estimate(&stills(&s, &c, &faces), &FreeAccelOptions::default()).unwrap_err();
        assert!(
            matches!(e, FreeAccelError::TooSimilar { distinct: 6, .. }),
            "{e}"
        );
        // Every hold with z horizontal.
        let flat: Vec<Vector3<f64>> = (0..12)
            .map(|i| {
                let a = i as f64 * 0.5;
                Vector3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let e = estimate(&stills(&s, &c, &flat), &FreeAccelOptions::default()).unwrap_err();
        assert!(e.to_string().contains("the z axis up and down"), "{e}");
    }

    #[test]
    fn a_gravity_that_is_not_positive_is_refused_with_its_value() {
        let (s, c) = (Matrix3::identity(), Vector3::zeros());
        for gravity_g in [0.0, -1.0, f64::NAN] {
            let o = FreeAccelOptions {
                gravity_g,
                ..Default::default()
            };
            let e = estimate(&stills(&s, &c, &spread_dirs(20)), &o).unwrap_err();
            assert!(
                matches!(e, FreeAccelError::Gravity { gravity_g: g } if g.to_bits() == gravity_g.to_bits()),
                "{e}"
            );
        }
    }
}
