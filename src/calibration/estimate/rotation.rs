//! Gyro estimate of a session with known-angle rotations (hand-held, Ferraris-style):
//! one joint least squares per gyro axis j over every equation the record has,
//!
//! ```text
//! rotation:  K_j·∫N dt + G_j·∫f dt + b_j T = θ_j      (θ: ref_rot, °; T: duration, s)
//! rest:      K_j·N̄     + G_j·f     + b_j   = ω_E,j    (static, zero-rate, position)
//! rate pair: K_j·ΔN                         = Δω_j
//! ```
//!
//! and the traditional counterpart (`S_j·θ + H_j·∫f + c_j T = ∫N_j`, …). `∫f dt` of a
//! rotation is the accelerometers' own integral through their direct calibration
//! (`K_a ∫N_a dt + b_a T`), or the starting reference force × T without one.
//!
//! Weights: each equation's a priori variance — the point's noise (rests: variance of
//! the mean; rotations: per-sample variance pooled from the rest points × Σw² of the
//! trapezoid weights; pairs: both means), through a first unweighted pass's `K`, plus
//! the Earth rate the record cannot give (× T for a rotation). Variance components
//! ([`lsq::solve_components`], Förstner's iteration of Helmert's estimate): each group
//! — rotations, rest points, rate pairs — has its own factor on that a priori
//! variance, estimated from its own residuals and floored at 1, and a rotation's
//! stated angle has an error variance of its own along its axis (°², floor 0). The
//! covariance is `(AᵀWA)⁻¹` with those weights: a hand turn whose angle was not the
//! stated one is weighted by its real error, so it neither pulls the bias nor gets σ
//! it does not have.

use super::gsens::{wald, GSensitivityEstimate, Weighted, SIGNIFICANCE_P};
use super::gyro::{known_earth_rate, unknown_earth_rate_sigma, RatePair};
use super::lsq;
use super::poly_fit::chi2_upper_tail;
use super::{
    dominant, fit_report, EstimateError, EstimateOptions, FitReport, PointMean, TriadEstimate,
    AXIS_NAMES,
};
use crate::coeffs::TriadSigma;
use crate::model::{DirectModel, TraditionalModel};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

const SENSOR: &str = "gyro";
const WHAT: &str = "rotations, rate pairs and rest points";

/// One equation of both fits.
struct Equation {
    label: String,
    /// Direct regressors `[N (3), f (3), t]` and target (°/s or °).
    direct: [f64; 7],
    direct_target: Vector3<f64>,
    /// Traditional regressors `[ω or θ (3), f (3), t]` and target (raw, or raw × s).
    trad: [f64; 7],
    trad_target: Vector3<f64>,
    /// Variance of the raw outputs entering the direct regressors, per axis.
    raw_var: Vector3<f64>,
    /// Unknown Earth rate (× T for a rotation), 1σ per axis, °/s or °.
    earth: Vector3<f64>,
    /// A rest point's equation (no reference rate or angle).
    rest: bool,
    /// Its group of the variance components ([`GROUPS`]).
    group: usize,
}

/// The equation groups, each with its own variance factor (floored at 1: the a priori
/// variance is the samples' own noise and the unknown Earth rate, a lower bound), and
/// a fourth component: the error of a rotation's stated angle, along its axis
/// (variance `θ_a u_j²` in row j, `u` the rotation's unit axis; `θ_a` in °², estimated
/// from the residuals, floor 0), which a hand turn has and a turntable's does not.
const GROUPS: [&str; 4] = [
    "rotations",
    "rest points",
    "rate pairs",
    "rotation angle (deg^2)",
];

/// Index of the rotation-angle component in [`GROUPS`].
const ANGLE: usize = 3;

/// The points of a rotation session, sorted by role.
pub(crate) struct Session<'a> {
    /// Opposite-rate pairs.
    pub pairs: Vec<RatePair<'a>>,
    /// Static, zero-rate and position points.
    pub rests: Vec<&'a PointMean>,
    /// Rotation points.
    pub rotations: Vec<&'a PointMean>,
}

fn v3(a: &[f64; 7], at: usize) -> Vector3<f64> {
    Vector3::new(a[at], a[at + 1], a[at + 2])
}

/// The session's equations: rotations (group 0), rests (1), rate pairs (2).
fn equations(
    s: &Session<'_>,
    accel: Option<&DirectModel>,
    options: &EstimateOptions,
) -> Vec<Equation> {
    let lat = options.latitude_deg;
    let mut eqs = rotation_equations(s, accel, lat);
    eqs.extend(s.rests.iter().map(|p| rest_equation(p, lat)));
    eqs.extend(s.pairs.iter().map(pair_equation));
    eqs
}

/// One equation per rotation: `K·∫N dt + G·∫f dt + b T = θ` (°); `accel` gives `∫f dt`
/// (g s), else the starting reference force × T.
fn rotation_equations(
    s: &Session<'_>,
    accel: Option<&DirectModel>,
    lat: Option<f64>,
) -> Vec<Equation> {
    // Per-sample raw variance, pooled over the rest points (a rotation's own sample
    // variance is mostly its changing rate).
    let sample_var = s
        .rests
        .iter()
        .map(|p| p.gyro_var_of_mean * p.samples as f64)
        .sum::<Vector3<f64>>()
        / s.rests.len().max(1) as f64;
    let mut eqs = Vec::new();
    for p in &s.rotations {
        let t = p.duration_s;
        let f_int = match accel {
            Some(a) => a.k * p.accel_integral + a.bias * t,
            None => p.ref_force_g * t,
        };
        let n = p.gyro_integral;
        let th = p.ref_rot_deg;
        eqs.push(Equation {
            label: p.label.clone(),
            direct: [n.x, n.y, n.z, f_int.x, f_int.y, f_int.z, t],
            direct_target: th,
            trad: [th.x, th.y, th.z, f_int.x, f_int.y, f_int.z, t],
            trad_target: n,
            raw_var: sample_var * p.integral_weight_sq_s2,
            earth: unknown_earth_rate_sigma(p, lat) * t,
            rest: false,
            group: 0,
        });
    }
    eqs
}

/// A rest point's equation: `K·N̄ + G·f + b = ω_E` (°/s).
fn rest_equation(p: &&PointMean, lat: Option<f64>) -> Equation {
    let w = p.ref_rate_deg_s + known_earth_rate(p, lat);
    let (n, f) = (p.gyro_mean, p.ref_force_g);
    Equation {
        label: p.label.clone(),
        direct: [n.x, n.y, n.z, f.x, f.y, f.z, 1.0],
        direct_target: w,
        trad: [w.x, w.y, w.z, f.x, f.y, f.z, 1.0],
        trad_target: n,
        raw_var: p.gyro_var_of_mean,
        earth: unknown_earth_rate_sigma(p, lat),
        rest: true,
        group: 1,
    }
}

/// A rate pair's equation: `K·ΔN = Δω` (°/s).
fn pair_equation(pr: &RatePair<'_>) -> Equation {
    let n = pr.plus.gyro_mean - pr.minus.gyro_mean;
    let w = pr.plus.ref_rate_deg_s - pr.minus.ref_rate_deg_s;
    Equation {
        label: format!("{} / {}", pr.plus.label, pr.minus.label),
        direct: [n.x, n.y, n.z, 0.0, 0.0, 0.0, 0.0],
        direct_target: w,
        trad: [w.x, w.y, w.z, 0.0, 0.0, 0.0, 0.0],
        trad_target: n,
        raw_var: pr.plus.gyro_var_of_mean + pr.minus.gyro_var_of_mean,
        earth: Vector3::zeros(),
        rest: false,
        group: 2,
    }
}

/// The columns of a design: K (or S), G (or H) when fitted, then the constant.
fn columns(with_g: bool) -> Vec<usize> {
    if with_g {
        (0..7).collect()
    } else {
        vec![0, 1, 2, 6]
    }
}

fn design(eqs: &[Equation], cols: &[usize], pick: fn(&Equation) -> &[f64; 7]) -> DMatrix<f64> {
    DMatrix::from_fn(eqs.len(), cols.len(), |r, c| pick(&eqs[r])[cols[c]])
}

/// One model's three row fits and what the triad estimate needs of them.
struct Rows {
    fits: Vec<Weighted>,
    matrix: Matrix3<f64>,
    matrix_sigma: Matrix3<f64>,
    vector: Vector3<f64>,
    vector_sigma: Vector3<f64>,
    residuals: DMatrix<f64>,
    condition: f64,
    /// The groups' variance factors (groups with equations only).
    factors: Vec<super::VarianceFactor>,
}

/// One row's weighted fit with a variance factor per equation group: component k is
/// group k's a priori variance (zero elsewhere), each factor floored at 1.
fn group_fit(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    var: &[f64],
    groups: &[usize],
    angle_q: &[f64],
) -> Result<(Weighted, Vec<f64>, Vec<f64>), lsq::LsqError> {
    let mut q: Vec<Vec<f64>> = (0..ANGLE)
        .map(|k| {
            var.iter()
                .zip(groups)
                .map(|(v, g)| if *g == k { *v } else { 0.0 })
                .collect()
        })
        .collect();
    q.push(angle_q.to_vec());
    // The angle component starts far below the rotations' noise (1e-6 of it): the
    // iteration multiplies it up by the residuals' excess in a few steps.
    let rot_var = var
        .iter()
        .zip(groups)
        .filter(|(_, g)| **g == 0)
        .map(|(v, _)| *v)
        .fold(0.0, f64::max);
    let start = [1.0, 1.0, 1.0, (1e-6 * rot_var).max(f64::MIN_POSITIVE)];
    let f = lsq::solve_components(a, y, &q, &start, &[1.0, 1.0, 1.0, 0.0])?;
    // The condition of the a priori weighted design centred about its constant (last)
    // column: a constant raw offset moves only the bias, not the condition.
    let weighted = DMatrix::from_fn(a.nrows(), a.ncols(), |r, c| a[(r, c)] / var[r].sqrt());
    let fit = Weighted {
        x: f.x,
        cov_unscaled: f.cov.clone(),
        cov: f.cov,
        residuals: f.residuals,
        condition: lsq::offset_free_condition(&weighted, a.ncols() - 1)?,
        weights: Vec::new(),
    };
    Ok((fit, f.factors, f.redundancy))
}

fn rows(
    a: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    vars: &[Vec<f64>; 3],
    groups: &[usize],
    angle_q: &[Vec<f64>; 3],
) -> Result<Rows, EstimateError> {
    let p = a.ncols();
    let mut out = Rows {
        fits: Vec::with_capacity(3),
        matrix: Matrix3::zeros(),
        matrix_sigma: Matrix3::zeros(),
        vector: Vector3::zeros(),
        vector_sigma: Vector3::zeros(),
        residuals: DMatrix::zeros(a.nrows(), 3),
        condition: 0.0,
        factors: Vec::new(),
    };
    let mut factor = [Vector3::zeros(); GROUPS.len()];
    let mut redundancy = [Vector3::zeros(); GROUPS.len()];
    for (j, var) in vars.iter().enumerate() {
        let y = targets.column(j).into_owned();
        let (fit, f, r) =
            group_fit(a, &y, var, groups, &angle_q[j]).map_err(|e| refused(e, a.nrows()))?;
        for k in 0..GROUPS.len() {
            factor[k][j] = f[k];
            redundancy[k][j] = r[k];
        }
        for i in 0..3 {
            out.matrix[(j, i)] = fit.x[i];
            out.matrix_sigma[(j, i)] = fit.cov[(i, i)].max(0.0).sqrt();
        }
        out.vector[j] = fit.x[p - 1];
        out.vector_sigma[j] = fit.cov[(p - 1, p - 1)].max(0.0).sqrt();
        out.residuals.set_column(j, &fit.residuals);
        out.condition = out.condition.max(fit.condition);
        out.fits.push(fit);
    }
    let rotations = groups.contains(&0);
    out.factors = (0..GROUPS.len())
        .filter(|k| groups.contains(k) || (*k == ANGLE && rotations))
        .map(|k| super::VarianceFactor {
            group: GROUPS[k].to_string(),
            factor: factor[k],
            redundancy: redundancy[k],
        })
        .collect();
    Ok(out)
}

fn refused(e: lsq::LsqError, have: usize) -> EstimateError {
    match e {
        lsq::LsqError::TooFewRows { need, .. } => EstimateError::TooFewEquations {
            sensor: SENSOR,
            what: WHAT,
            have,
            need,
            saturated: 0,
        },
        lsq::LsqError::RankDeficient { direction, .. } => EstimateError::OutputNotExcited {
            sensor: SENSOR,
            axis: AXIS_NAMES[dominant(&direction, 3)],
            direction,
        },
        lsq::LsqError::NonFinite => EstimateError::NonFinite {
            what: "gyro design".into(),
        },
    }
}

/// The G part (columns 3..6) of three row fits, with the type-B term `earth` (1σ per
/// row, per g) added, and its Wald test.
fn g_block(r: &Rows, earth: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>, f64) {
    let mut g = Matrix3::zeros();
    let mut gs = Matrix3::zeros();
    let mut gv: [DVector<f64>; 3] = Default::default();
    let mut gc: [DMatrix<f64>; 3] = Default::default();
    for (j, fit) in r.fits.iter().enumerate() {
        let mut cov = fit.cov.view((3, 3), (3, 3)).into_owned();
        for i in 0..3 {
            cov[(i, i)] += earth[j].powi(2);
            g[(j, i)] = fit.x[3 + i];
            gs[(j, i)] = cov[(i, i)].max(0.0).sqrt();
        }
        gv[j] = fit.x.rows(3, 3).into_owned();
        gc[j] = cov;
    }
    (g, gs, wald(&gv, &gc).unwrap_or(0.0))
}

/// Estimate the gyro triad of a rotation session, with `G` when `with_g`.
pub(crate) fn estimate(
    s: &Session<'_>,
    accel: Option<&DirectModel>,
    options: &EstimateOptions,
    with_g: bool,
    saturated: Vec<String>,
    unpaired: Vec<String>,
) -> Result<(TriadEstimate, Option<GSensitivityEstimate>), EstimateError> {
    if s.rests.is_empty() {
        return Err(EstimateError::NoStaticPoint);
    }
    let eqs = equations(s, accel, options);
    check_excited(&eqs)?;
    let cols = columns(with_g);
    let (direct, trad) = fit_both(&eqs, &cols)?;
    let traditional = TraditionalModel {
        s: trad.matrix,
        c: trad.vector,
    };
    traditional
        .to_direct()
        .map_err(|source| EstimateError::Model {
            sensor: SENSOR,
            source,
        })?;
    let earth = s
        .rests
        .iter()
        .map(|p| unknown_earth_rate_sigma(p, options.latitude_deg))
        .sum::<Vector3<f64>>()
        / s.rests.len() as f64;
    let g = with_g.then(|| g_estimate(&direct, &trad, &earth, s.rests.len()));
    let fit_reports = fit_reports(&eqs, &cols, &direct, &trad);
    let estimate = TriadEstimate {
        direct: DirectModel {
            k: direct.matrix,
            bias: direct.vector,
        },
        traditional,
        sigma: TriadSigma {
            k: direct.matrix_sigma,
            bias: direct.vector_sigma,
            s: trad.matrix_sigma,
            c: trad.vector_sigma,
        },
        direct_fit: fit_reports.0,
        traditional_fit: fit_reports.1,
        points_used: 2 * s.pairs.len() + s.rests.len() + s.rotations.len(),
        static_scatter_rms: None,
        earth_rate_sigma: Some(earth),
        saturated,
        unpaired,
        g_sensitivity: None,
    };
    Ok((estimate, g))
}

/// Excitation of K: the rotation vectors and pair rates must span 3 dimensions.
fn check_excited(eqs: &[Equation]) -> Result<(), EstimateError> {
    let m = eqs.len();
    let refs: Vec<Vector3<f64>> = eqs
        .iter()
        .filter(|e| !e.rest)
        .map(|e| v3(&e.trad, 0))
        .collect();
    // At least 3 rows (zeros), so that a missing axis is the SVD's null direction.
    let ref_design = DMatrix::from_fn(refs.len().max(3), 3, |r, c| {
        refs.get(r).map_or(0.0, |v| v[c])
    });
    let (rank, _, direction) = lsq::rank_and_condition(&ref_design).map_err(|e| refused(e, m))?;
    if rank < 3 || refs.len() < 3 {
        let axis = AXIS_NAMES[dominant(&direction, 3)];
        return Err(EstimateError::NotExcited {
            sensor: SENSOR,
            what: "rotations and rate pairs",
            axis,
            hint: format!("no rotation or rate pair about {axis}: add a rotation about {axis}"),
            direction,
        });
    }
    Ok(())
}

/// The a priori variances of the equations and of their stated angles, per row j.
struct Weights {
    /// Direct row j: the raw noise through the first pass's `K` plus the Earth term (°²).
    var_d: [Vec<f64>; 3],
    /// Traditional row j: the raw noise plus the Earth term through `S_jj` (raw²).
    var_t: [Vec<f64>; 3],
    /// Each equation's group (0 rotations, 1 rests, 2 pairs).
    groups: Vec<usize>,
    /// A stated angle's error along the rotation's axis in the direct row j (u_j²).
    angle_d: [Vec<f64>; 3],
    /// The same in the traditional row j, through `S_jj`.
    angle_t: [Vec<f64>; 3],
}

/// The weights of the equations from a first unweighted pass's `K` (`k0.x = Kᵀ`) and
/// `S` (`s0.x = Sᵀ`).
fn weights(eqs: &[Equation], k0: &lsq::Fit, s0: &lsq::Fit) -> Weights {
    let var_d: [Vec<f64>; 3] = std::array::from_fn(|j| {
        eqs.iter()
            .map(|e| {
                (0..3)
                    .map(|i| k0.x[(i, j)].powi(2) * e.raw_var[i])
                    .sum::<f64>()
                    + e.earth[j].powi(2)
            })
            .collect()
    });
    let var_t: [Vec<f64>; 3] = std::array::from_fn(|j| {
        eqs.iter()
            .map(|e| e.raw_var[j] + (s0.x[(j, j)] * e.earth[j]).powi(2))
            .collect()
    });
    let groups: Vec<usize> = eqs.iter().map(|e| e.group).collect();
    // A stated angle's error along the rotation's axis: in the direct row j as °
    // (u_j²), in the traditional row j through S_jj (raw × s per °).
    let axis_sq = |e: &Equation, j: usize| -> f64 {
        let th = v3(&e.trad, 0);
        match e.group {
            0 if th.norm() > 0.0 => (th[j] / th.norm()).powi(2),
            _ => 0.0,
        }
    };
    let angle_d: [Vec<f64>; 3] =
        std::array::from_fn(|j| eqs.iter().map(|e| axis_sq(e, j)).collect());
    let angle_t: [Vec<f64>; 3] = std::array::from_fn(|j| {
        eqs.iter()
            .map(|e| axis_sq(e, j) * s0.x[(j, j)].powi(2))
            .collect()
    });
    Weights {
        var_d,
        var_t,
        groups,
        angle_d,
        angle_t,
    }
}

/// Both models' weighted row fits over the columns `cols`: a first unweighted pass
/// gives the weights ([`weights`]).
fn fit_both(eqs: &[Equation], cols: &[usize]) -> Result<(Rows, Rows), EstimateError> {
    let m = eqs.len();
    let a_d = design(eqs, cols, |e| &e.direct);
    let a_t = design(eqs, cols, |e| &e.trad);
    let y_d = DMatrix::from_fn(m, 3, |r, j| eqs[r].direct_target[j]);
    let y_t = DMatrix::from_fn(m, 3, |r, j| eqs[r].trad_target[j]);
    // First pass, unweighted: the K and S the weights need.
    let k0 = lsq::solve(&a_d, &y_d).map_err(|e| refused(e, m))?;
    let s0 = lsq::solve(&a_t, &y_t).map_err(|e| refused(e, m))?;
    let w = weights(eqs, &k0, &s0);
    let direct = rows(&a_d, &y_d, &w.var_d, &w.groups, &w.angle_d)?;
    let trad = rows(&a_t, &y_t, &w.var_t, &w.groups, &w.angle_t)?;
    Ok((direct, trad))
}

/// `G` and `H` of the row fits with their Wald test; `earth` is the mean unknown
/// Earth rate's σ (°/s) of the `rest_points` rest points.
fn g_estimate(
    direct: &Rows,
    trad: &Rows,
    earth: &Vector3<f64>,
    rest_points: usize,
) -> GSensitivityEstimate {
    // Type B as in `gyro_rest`: the unknown Earth rate can mimic a G of its size.
    let (g, gs, chi2) = g_block(direct, earth);
    let (h, hs, _) = g_block(trad, &(earth * trad.matrix.diagonal().amax()));
    let p_value = chi2_upper_tail(chi2, 9);
    GSensitivityEstimate {
        direct: g,
        direct_sigma: gs,
        traditional: h,
        traditional_sigma: hs,
        chi2,
        p_value,
        significant: p_value < SIGNIFICANCE_P,
        applied: false,
        rest_points,
    }
}

/// The fit reports of the direct and the traditional rows, the direct one with the
/// errors-in-variables ratio.
fn fit_reports(
    eqs: &[Equation],
    cols: &[usize],
    direct: &Rows,
    trad: &Rows,
) -> (FitReport, FitReport) {
    let labels: Vec<String> = eqs.iter().map(|e| e.label.clone()).collect();
    let report = |r: &Rows, unit: &'static str, eiv: Option<f64>| -> FitReport {
        let fit = lsq::Fit {
            x: DMatrix::zeros(cols.len(), 3),
            cov_unscaled: DMatrix::zeros(cols.len(), cols.len()),
            residuals: r.residuals.clone(),
            sigma2: DVector::zeros(3),
            rank: cols.len(),
            condition: r.condition,
        };
        FitReport {
            variance_factors: r.factors.clone(),
            ..fit_report(&fit, &labels, unit, eiv)
        }
    };
    // Errors-in-variables: noise of each raw regressor against its size.
    let eiv = (0..3)
        .map(|i| {
            let noise: f64 = eqs.iter().map(|e| e.raw_var[i]).sum();
            let size: f64 = eqs.iter().map(|e| e.direct[i].powi(2)).sum();
            noise / size.max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max);
    (
        report(direct, "deg/s, deg", Some(eiv)),
        report(trad, "raw, raw s", None),
    )
}
