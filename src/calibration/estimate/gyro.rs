//! Gyro triad from rate pairs and static points.
//!
//! Direct (the paper's way): for a pair (+Ω, −Ω) of the same repeat,
//! `Δω = K ΔN` (bias and Earth rate cancel); stacking the pairs, `Y = A Kᵀ` with rows
//! `ΔNᵀ` in A and `Δωᵀ` in Y. Bias from the static points: `b = mean(ω_E − K N_static)`.
//!
//! Traditional: `ΔN = S Δω` with the reference rates as regressors;
//! `c = mean(N_static − S ω_E)`.
//!
//! With g-sensitivity ([`super::GSensitivityMode`]), the bias and `G` come from every
//! rest point instead (`gyro_rest`); a record with `rotation` points is estimated by
//! one joint fit (`rotation`).
//!
//! Pairs are matched within a relative tolerance ([`EstimateOptions::pair_tolerance`]):
//! each point's reference is its own measured rate, and `Δω = ω⁺ − ω⁻` uses both.

use super::fits::{self, Equations};
use super::gsens::GSensitivityMode;
use super::{dominant, EstimateError, EstimateOptions, PointMean, TriadEstimate, AXIS_NAMES};
use super::{gyro_rest, lsq, rotation};
use crate::model::DirectModel;
use crate::procedure::PointKind;
use crate::units::EARTH_RATE_DEG_S;
use nalgebra::{DMatrix, Matrix3, Vector3};

const EQUATIONS: Equations = Equations {
    sensor: "gyro",
    what: "rate pairs",
    reference: "reference rates",
};

/// A pair of opposite-rate points of one repeat.
#[derive(Debug, Clone, Copy)]
pub struct RatePair<'a> {
    /// The point whose largest rate component is positive.
    pub plus: &'a PointMean,
    /// Its opposite.
    pub minus: &'a PointMean,
}

/// Whether a point saturates the gyro (any sample at or beyond full scale).
pub fn saturated(p: &PointMean, options: &EstimateOptions) -> bool {
    (0..3).any(|i| p.gyro_peak_abs[i] >= options.full_scale.gyro[i])
}

/// Default relative tolerance of [`pair_within`]: the table's encoder reads 299.98
/// and −300.02 for a commanded ±300 °/s (1.3e-4); 1e-3 of |Ω| takes that and still
/// tells apart the schedule's closest rates (2160 and 2880 °/s, 29 %).
pub const DEFAULT_PAIR_TOLERANCE: f64 = 1e-3;

/// Pair the rate points with nonzero reference: same repeat, reference rates opposite
/// within [`DEFAULT_PAIR_TOLERANCE`] of |Ω|. Returns the pairs and the labels left
/// unpaired.
pub fn pair<'a>(rates: &[&'a PointMean]) -> (Vec<RatePair<'a>>, Vec<String>) {
    pair_within(rates, DEFAULT_PAIR_TOLERANCE)
}

/// Pair the rate points: same repeat, `|ω_p + ω_q| ≤ tolerance × max(|ω_p|, |ω_q|)`,
/// the closest open partner first (in record order). Returns the pairs and, in record
/// order, the labels left unpaired.
pub fn pair_within<'a>(
    rates: &[&'a PointMean],
    tolerance: f64,
) -> (Vec<RatePair<'a>>, Vec<String>) {
    let mut open: Vec<&'a PointMean> = Vec::new();
    let mut pairs = Vec::new();
    for &p in rates {
        let w = p.ref_rate_deg_s;
        let found = open
            .iter()
            .enumerate()
            .filter(|(_, q)| q.repeat == p.repeat)
            .map(|(i, q)| (i, (q.ref_rate_deg_s + w).norm(), q.ref_rate_deg_s.norm()))
            .filter(|&(_, d, qn)| d <= tolerance.max(1e-9) * w.norm().max(qn))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _, _)| i);
        match found {
            Some(i) => {
                let q = open.remove(i);
                let d = dominant(w.as_slice(), 3);
                let (plus, minus) = if w[d] > 0.0 { (p, q) } else { (q, p) };
                pairs.push(RatePair { plus, minus });
            }
            None => open.push(p),
        }
    }
    (pairs, open.iter().map(|p| p.label.clone()).collect())
}

/// Earth rate the estimator can know at a static point: the vertical component,
/// `Ω_E sin φ` along the up direction (the reference force), °/s.
pub fn known_earth_rate(p: &PointMean, latitude_deg: Option<f64>) -> Vector3<f64> {
    match latitude_deg {
        Some(lat) if p.ref_force_g.norm() > 0.5 => {
            p.ref_force_g.normalize() * (EARTH_RATE_DEG_S * lat.to_radians().sin())
        }
        _ => Vector3::zeros(),
    }
}

/// 1σ per body axis of the Earth rate at a static point that the estimator cannot
/// know, °/s: with a latitude, the horizontal component `Ω_E cos φ` in an unknown
/// heading (variance `(1 − u_j²)/2` of it along axis j, `u` = up); without one, all of
/// `Ω_E` in an unknown direction (variance 1/3 of it per axis).
pub fn unknown_earth_rate_sigma(p: &PointMean, latitude_deg: Option<f64>) -> Vector3<f64> {
    match latitude_deg {
        Some(lat) if p.ref_force_g.norm() > 0.5 => {
            let u = p.ref_force_g.normalize();
            let h = EARTH_RATE_DEG_S * lat.to_radians().cos().abs();
            u.map(|uj| h * ((1.0 - uj * uj).max(0.0) / 2.0).sqrt())
        }
        _ => Vector3::repeat(EARTH_RATE_DEG_S / 3f64.sqrt()),
    }
}

fn not_excited(direction: Vec<f64>, pairs: &[RatePair<'_>]) -> EstimateError {
    let axis = dominant(&direction, 3);
    let about = pairs
        .iter()
        .filter(|p| dominant(p.plus.ref_rate_deg_s.as_slice(), 3) == axis)
        .count();
    let hint = if about == 0 {
        format!(
            "no rate pairs about {}: add +Ω/−Ω points turning about {}",
            AXIS_NAMES[axis], AXIS_NAMES[axis]
        )
    } else {
        format!(
            "the pair rates are linearly dependent; add +Ω/−Ω points turning about {}",
            AXIS_NAMES[axis]
        )
    };
    EstimateError::NotExcited {
        sensor: EQUATIONS.sensor,
        what: EQUATIONS.what,
        axis: AXIS_NAMES[axis],
        hint,
        direction,
    }
}

/// The direct `K` fit of the rate pairs by variance components: per gyro axis j, the
/// equation `Δω_j = K_j·ΔN` of a pair has two components of variance,
///
/// * noise: the two points' variance of the mean through the first pass's `K`,
///   `Σ_i K_ji² (var N⁺_i + var N⁻_i)`, a factor floored at 1 (the samples' own noise
///   is a lower bound) — a long plateau (a slow rate's whole turns) gives a far more
///   precise pair than a short one, which one shared factor would not see;
/// * reference: the error of each point's reference rate along its own direction
///   (an encoder's noise, a table's rate error), `θ (d⁺_j² + d⁻_j²)`, the variance per
///   point θ (°/s)² estimated from the residuals (floor 0).
///
/// `(AᵀWA)⁻¹` with the estimated factors is each row's covariance.
struct PairFit {
    /// The fit as the triad estimate reads it: `x = Kᵀ` and the residuals (its
    /// `cov_unscaled` is not used: the rows' covariances differ).
    fit: lsq::Fit,
    /// Covariance of each row `K_j`.
    row_cov: [DMatrix<f64>; 3],
    /// The two components' factors.
    factors: Vec<super::VarianceFactor>,
}

fn unit_or_zero(v: &Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 0.0 {
        v / n
    } else {
        Vector3::zeros()
    }
}

fn pair_components(pairs: &[RatePair<'_>], k0: &Matrix3<f64>, j: usize) -> [Vec<f64>; 2] {
    let noise = pairs
        .iter()
        .map(|p| {
            let v = p.plus.gyro_var_of_mean + p.minus.gyro_var_of_mean;
            (0..3).map(|i| k0[(j, i)].powi(2) * v[i]).sum()
        })
        .collect();
    let reference = pairs
        .iter()
        .map(|p| {
            let (a, b) = (
                unit_or_zero(&p.plus.ref_rate_deg_s),
                unit_or_zero(&p.minus.ref_rate_deg_s),
            );
            a[j].powi(2) + b[j].powi(2)
        })
        .collect();
    [noise, reference]
}

fn weighted_pairs(
    pairs: &[RatePair<'_>],
    dn: &DMatrix<f64>,
    dw: &DMatrix<f64>,
    ols: &lsq::Fit,
) -> Result<PairFit, lsq::LsqError> {
    let (k0, _) = fits::model_matrix(ols);
    let m = pairs.len();
    let mut x = DMatrix::zeros(3, 3);
    let mut residuals = DMatrix::zeros(m, 3);
    let mut row_cov: [DMatrix<f64>; 3] = Default::default();
    let mut factor = [Vector3::zeros(), Vector3::zeros()];
    let mut redundancy = [Vector3::zeros(), Vector3::zeros()];
    let mut condition: f64 = 0.0;
    for j in 0..3 {
        let q = pair_components(pairs, &k0, j);
        // The reference component starts at the mean noise variance: the iteration
        // then moves it by factors, up or down, whatever its size.
        let start_ref = q[0].iter().sum::<f64>() / m.max(1) as f64;
        let y = dw.column(j).into_owned();
        let f = lsq::solve_components(dn, &y, &q, &[1.0, start_ref], &[1.0, 0.0])?;
        x.set_column(j, &f.x);
        residuals.set_column(j, &f.residuals);
        for c in 0..2 {
            factor[c][j] = f.factors[c];
            redundancy[c][j] = f.redundancy[c];
        }
        condition = condition.max(f.condition);
        row_cov[j] = f.cov;
    }
    let factors = ["rate pairs: noise", "rate pairs: reference (deg/s)^2"]
        .iter()
        .enumerate()
        .map(|(c, g)| super::VarianceFactor {
            group: g.to_string(),
            factor: factor[c],
            redundancy: redundancy[c],
        })
        .collect();
    let fit = lsq::Fit {
        x,
        cov_unscaled: DMatrix::zeros(3, 3),
        residuals,
        sigma2: nalgebra::DVector::repeat(3, 1.0),
        rank: 3,
        condition,
    };
    Ok(PairFit {
        fit,
        row_cov,
        factors,
    })
}

/// Estimate the gyro triad (both models) from the given points; a rotation's force
/// integral is taken as its starting reference force × duration (see
/// [`estimate_with_accel`]).
pub fn estimate(
    points: &[&PointMean],
    options: &EstimateOptions,
) -> Result<TriadEstimate, EstimateError> {
    estimate_with_accel(points, options, None)
}

/// The points of a gyro estimate, sorted by their role (saturated points left out).
struct SortedPoints<'a> {
    /// Labels of the saturated rate and static points (positions are not reported).
    saturated: Vec<String>,
    /// Rate points with a nonzero reference rate (to be paired).
    rates: Vec<&'a PointMean>,
    /// Static points and zero-rate points (the bias's points).
    statics: Vec<&'a PointMean>,
    /// Every point at rest, positions included (the g-sensitivity's points).
    rests: Vec<&'a PointMean>,
    /// Rotation points (a joint fit, [`rotation`]).
    rotations: Vec<&'a PointMean>,
}

/// Sort the points by role; a saturated point is left out and, unless a position,
/// named in `saturated`.
fn sort_points<'a>(points: &[&'a PointMean], options: &EstimateOptions) -> SortedPoints<'a> {
    let mut sorted = SortedPoints {
        saturated: Vec::new(),
        rates: Vec::new(),
        statics: Vec::new(),
        rests: Vec::new(),
        rotations: Vec::new(),
    };
    for &p in points {
        let zero_rate = p.kind == PointKind::Rate && p.ref_rate_deg_s == Vector3::zeros();
        let at_rest = p.kind == PointKind::Static || zero_rate;
        if saturated(p, options) {
            if p.kind != PointKind::Position {
                sorted.saturated.push(p.label.clone());
            }
            continue;
        }
        match p.kind {
            _ if at_rest => {
                sorted.statics.push(p);
                sorted.rests.push(p);
            }
            PointKind::Position => sorted.rests.push(p),
            PointKind::Rotation => sorted.rotations.push(p),
            _ => sorted.rates.push(p),
        }
    }
    sorted
}

/// Estimate the gyro triad; `accel`, the accelerometers' direct calibration, gives
/// the force integral of the rotation points (`K_a ∫N_a dt + b_a T`).
pub fn estimate_with_accel(
    points: &[&PointMean],
    options: &EstimateOptions,
    accel: Option<&DirectModel>,
) -> Result<TriadEstimate, EstimateError> {
    let sorted = sort_points(points, options);
    let (pairs, unpaired) = pair_within(&sorted.rates, options.pair_tolerance);
    let excited =
        options.g_sensitivity != GSensitivityMode::Off && gyro_rest::excited(&sorted.rests);
    if !sorted.rotations.is_empty() {
        let session = rotation::Session {
            pairs,
            rests: sorted.rests,
            rotations: sorted.rotations,
        };
        return estimate_rotations(
            &session,
            accel,
            options,
            excited,
            sorted.saturated,
            unpaired,
        );
    }
    let SortedPoints {
        saturated: saturated_labels,
        statics,
        rests,
        ..
    } = sorted;
    let m = pairs.len();
    if m < 4 {
        return Err(EQUATIONS.too_few(m, 4, saturated_labels.len()));
    }
    let design = pair_design(&pairs);
    // Excitation is a property of the reference rates: check it first, so that a
    // missing axis is named as such (the raw outputs of an unexcited axis still
    // carry cross-coupling and noise, which would hide it).
    let (rank, _, direction) =
        lsq::rank_and_condition(&design.dw).map_err(|e| EQUATIONS.refused(e, m, false))?;
    if rank < 3 {
        return Err(not_excited(direction, &pairs));
    }
    let fits = pair_fits(&pairs, &design)?;
    if statics.is_empty() {
        return Err(EstimateError::NoStaticPoint);
    }
    let mut estimate = pair_estimate(
        &design,
        &fits,
        &statics,
        options,
        saturated_labels,
        unpaired,
    )?;
    if excited {
        apply_rest_fit(&mut estimate, &rests, &fits, 2 * m, options)?;
    }
    Ok(estimate)
}

/// Both models' fits of the rate pairs.
struct PairFits {
    /// Direct `Δω = K ΔN`, weighted ([`weighted_pairs`]).
    pair: PairFit,
    /// Traditional `ΔN = S Δω` (ordinary least squares).
    trad: lsq::Fit,
    /// `K` (°/s per raw unit).
    k: Matrix3<f64>,
    /// `S` (raw units per °/s).
    s: Matrix3<f64>,
}

/// Fit both models to the pairs' design.
fn pair_fits(pairs: &[RatePair<'_>], design: &PairDesign) -> Result<PairFits, EstimateError> {
    let m = pairs.len();
    let ols = lsq::solve(&design.dn, &design.dw).map_err(|e| EQUATIONS.refused(e, m, true))?;
    let pair = weighted_pairs(pairs, &design.dn, &design.dw, &ols)
        .map_err(|e| EQUATIONS.refused(e, m, true))?;
    let trad = lsq::solve(&design.dw, &design.dn).map_err(|e| EQUATIONS.refused(e, m, false))?;
    let (k, _) = fits::model_matrix(&pair.fit);
    let (s, _) = fits::model_matrix(&trad);
    Ok(PairFits { pair, trad, k, s })
}

/// The joint rotation fit ([`rotation::estimate`]), with `G` when the rests excite it;
/// refitted without `G` when `G` is neither significant nor forced.
fn estimate_rotations(
    session: &rotation::Session<'_>,
    accel: Option<&DirectModel>,
    options: &EstimateOptions,
    excited: bool,
    saturated_labels: Vec<String>,
    unpaired: Vec<String>,
) -> Result<TriadEstimate, EstimateError> {
    let fit = |with_g| {
        rotation::estimate(
            session,
            accel,
            options,
            with_g,
            saturated_labels.clone(),
            unpaired.clone(),
        )
    };
    let (mut est, g) = fit(excited)?;
    if let Some(mut g) = g {
        g.applied = g.significant || options.g_sensitivity == GSensitivityMode::Always;
        if !g.applied {
            est = fit(false)?.0;
        }
        est.g_sensitivity = Some(g);
    }
    Ok(est)
}

/// The rate pairs' design: one row per pair.
struct PairDesign {
    /// `ΔNᵀ = (N⁺ − N⁻)ᵀ` per pair (raw units).
    dn: DMatrix<f64>,
    /// `Δωᵀ = (ω⁺ − ω⁻)ᵀ` per pair (°/s).
    dw: DMatrix<f64>,
    /// Sum over the pairs of both points' variance of the mean (raw units²).
    dn_var: Vector3<f64>,
    /// "plus / minus" label per pair.
    labels: Vec<String>,
}

/// Stack the pairs' differences into [`PairDesign`].
fn pair_design(pairs: &[RatePair<'_>]) -> PairDesign {
    let m = pairs.len();
    let mut dn = DMatrix::zeros(m, 3);
    let mut dw = DMatrix::zeros(m, 3);
    let mut dn_var = Vector3::zeros();
    let mut labels = Vec::with_capacity(m);
    for (r, pr) in pairs.iter().enumerate() {
        let n = pr.plus.gyro_mean - pr.minus.gyro_mean;
        let w = pr.plus.ref_rate_deg_s - pr.minus.ref_rate_deg_s;
        dn_var += pr.plus.gyro_var_of_mean + pr.minus.gyro_var_of_mean;
        for i in 0..3 {
            dn[(r, i)] = n[i];
            dw[(r, i)] = w[i];
        }
        labels.push(format!("{} / {}", pr.plus.label, pr.minus.label));
    }
    PairDesign {
        dn,
        dw,
        dn_var,
        labels,
    }
}

/// Assemble the triad estimate of the pair fits and the static points' biases.
fn pair_estimate(
    design: &PairDesign,
    fits: &PairFits,
    statics: &[&PointMean],
    options: &EstimateOptions,
    saturated_labels: Vec<String>,
    unpaired: Vec<String>,
) -> Result<TriadEstimate, EstimateError> {
    let k_row_cov = &fits.pair.row_cov;
    let b = static_biases(statics, fits, options);
    let eiv = (0..3)
        .map(|i| design.dn_var[i] / design.dn.column(i).norm_squared().max(f64::MIN_POSITIVE))
        .fold(0.0, f64::max);
    let estimate = EQUATIONS.estimate(
        [&fits.pair.fit, &fits.trad],
        [(b.bias, b.bias_sigma), (b.c, b.c_sigma)],
        &design.labels,
        "deg/s",
        eiv,
        saturated_labels,
    )?;
    Ok(TriadEstimate {
        points_used: 2 * design.labels.len() + statics.len(),
        sigma: crate::coeffs::TriadSigma {
            k: Matrix3::from_fn(|j, i| k_row_cov[j][(i, i)].max(0.0).sqrt()),
            ..estimate.sigma
        },
        direct_fit: super::FitReport {
            variance_factors: fits.pair.factors.clone(),
            ..estimate.direct_fit
        },
        static_scatter_rms: Some(b.scatter.map(f64::sqrt)),
        earth_rate_sigma: Some(b.earth_sigma),
        unpaired,
        ..estimate
    })
}

/// Both models' biases from the static points, with their σ.
struct StaticBiases {
    /// Direct bias `b = mean(ω_E − K N)` (°/s).
    bias: Vector3<f64>,
    /// Its σ (°/s).
    bias_sigma: Vector3<f64>,
    /// Traditional bias `c = mean(N − S ω_E)` (raw units).
    c: Vector3<f64>,
    /// Its σ (raw units).
    c_sigma: Vector3<f64>,
    /// Mean square of the per-point `b` about their mean ((°/s)²).
    scatter: Vector3<f64>,
    /// Type-B σ of the Earth rate the estimator cannot know (°/s).
    earth_sigma: Vector3<f64>,
}

/// The biases of both models from the static points, given the pairs' fits.
fn static_biases(
    statics: &[&PointMean],
    fits: &PairFits,
    options: &EstimateOptions,
) -> StaticBiases {
    let (k, s) = (&fits.k, &fits.s);
    let ns = statics.len() as f64;
    let truth_rates: Vec<Vector3<f64>> = statics
        .iter()
        .map(|p| p.ref_rate_deg_s + known_earth_rate(p, options.latitude_deg))
        .collect();
    let per_point_b: Vec<Vector3<f64>> = statics
        .iter()
        .zip(&truth_rates)
        .map(|(p, w)| w - k * p.gyro_mean)
        .collect();
    let bias = per_point_b.iter().sum::<Vector3<f64>>() / ns;
    let c_per_point: Vec<Vector3<f64>> = statics
        .iter()
        .zip(&truth_rates)
        .map(|(p, w)| p.gyro_mean - s * w)
        .collect();
    let c = c_per_point.iter().sum::<Vector3<f64>>() / ns;
    let n_mean = statics.iter().map(|p| p.gyro_mean).sum::<Vector3<f64>>() / ns;
    let w_mean = truth_rates.iter().sum::<Vector3<f64>>() / ns;
    // Type-B term for the Earth rate the estimator cannot know, taken as fully
    // correlated across the static points (conservative).
    let earth_sigma = statics
        .iter()
        .map(|p| unknown_earth_rate_sigma(p, options.latitude_deg))
        .sum::<Vector3<f64>>()
        / ns;
    let (bias_sigma, c_sigma) = bias_sigmas(statics, fits, &n_mean, &w_mean, &earth_sigma);
    let scatter = per_point_b
        .iter()
        .map(|b| (b - bias).component_mul(&(b - bias)))
        .sum::<Vector3<f64>>()
        / ns;
    StaticBiases {
        bias,
        bias_sigma,
        c,
        c_sigma,
        scatter,
        earth_sigma,
    }
}

/// σ of `b` and `c`: the model matrix's covariance at the mean static output
/// (`n_mean`, raw) or rate (`w_mean`, °/s), the static points' noise, and the
/// Earth-rate term.
fn bias_sigmas(
    statics: &[&PointMean],
    fits: &PairFits,
    n_mean: &Vector3<f64>,
    w_mean: &Vector3<f64>,
    earth_sigma: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (k, k_row_cov, trad_fit) = (&fits.k, &fits.pair.row_cov, &fits.trad);
    let ns = statics.len() as f64;
    let mut bias_sigma = Vector3::zeros();
    let mut c_sigma = Vector3::zeros();
    for j in 0..3 {
        let cov_k = &k_row_cov[j];
        let cov_s = &trad_fit.cov_unscaled * trad_fit.sigma2[j];
        let nm = nalgebra::DVector::from_column_slice(n_mean.as_slice());
        let wm = nalgebra::DVector::from_column_slice(w_mean.as_slice());
        let from_k = nm.dot(&(cov_k * &nm));
        let from_s = wm.dot(&(&cov_s * &wm));
        let noise_b: f64 = statics
            .iter()
            .map(|p| {
                (0..3)
                    .map(|i| k[(j, i)].powi(2) * p.gyro_var_of_mean[i])
                    .sum::<f64>()
            })
            .sum::<f64>()
            / (ns * ns);
        let noise_c: f64 = statics.iter().map(|p| p.gyro_var_of_mean[j]).sum::<f64>() / (ns * ns);
        let eb = earth_sigma[j] * earth_sigma[j];
        bias_sigma[j] = (from_k + noise_b + eb).max(0.0).sqrt();
        c_sigma[j] = (from_s + noise_c + eb).max(0.0).sqrt();
    }
    (bias_sigma, c_sigma)
}

/// With g-sensitivity excited: fit the bias and `G` from every rest point
/// ([`gyro_rest::fit`]) and, when `G` is applied, take its biases. `pair_points` is
/// the number of rate points the pairs used.
fn apply_rest_fit(
    estimate: &mut TriadEstimate,
    rests: &[&PointMean],
    fits: &PairFits,
    pair_points: usize,
    options: &EstimateOptions,
) -> Result<(), EstimateError> {
    let row_cov = |f: &lsq::Fit| -> [DMatrix<f64>; 3] {
        std::array::from_fn(|j| &f.cov_unscaled * f.sigma2[j])
    };
    let trad_cov = row_cov(&fits.trad);
    let rest = gyro_rest::fit(
        rests,
        &fits.k,
        &fits.pair.row_cov,
        &fits.s,
        &trad_cov,
        options,
    )
    .map_err(|e| EQUATIONS.refused(e, rests.len(), false))?;
    let mut g = rest.g;
    g.applied = g.significant || options.g_sensitivity == GSensitivityMode::Always;
    if g.applied {
        estimate.direct.bias = rest.bias.0;
        estimate.sigma.bias = rest.bias.1;
        estimate.traditional.c = rest.c.0;
        estimate.sigma.c = rest.c.1;
        estimate.points_used = pair_points + rests.len();
    }
    estimate.g_sensitivity = Some(g);
    Ok(())
}
