//! Residuals per rate: after the gyro fit, the residual of the direct model at every
//! rate test point, averaged over its repeats, on each output axis:
//! `r = ω_ref − (K N̄ + b)` (°/s; with a latitude the known vertical Earth rate is
//! added to `ω_ref`, as for the bias).
//!
//! A linear sensor leaves residuals within their 1σ. A scale-factor nonlinearity shows
//! on the input axis as a trend with |Ω|, split here per rate magnitude into the part
//! odd in Ω, `(r₊ − r₋)/2` (an odd nonlinearity, e.g. cubic: the pairs see it, K
//! absorbs only its best straight line), and the even part `(r₊ + r₋)/2` (a
//! scale-factor asymmetry or an even, quadratic term: it cancels in the ±Ω pairs the
//! paper's fit uses, so only this table shows it; a constant even part is a bias
//! error).
//!
//! The 1σ of a residual combines the noise of the point means, the 1σ of `K` (times
//! the raw output; correlations between coefficients neglected) and of `b`; the odd
//! part carries no bias term (it cancels).

use super::gyro::{known_earth_rate, saturated};
use super::{dominant, EstimateOptions, PointMean, TriadEstimate};
use crate::procedure::PointKind;
use nalgebra::Vector3;

/// Largest mismatch `|Ω₊ + Ω₋| / |Ω₊|` of two averaged points taken as +Ω and −Ω of one
/// rate: measured table rates differ slightly between directions.
pub const PAIR_TOLERANCE: f64 = 0.01;

/// One rate test point, averaged over the repeats that were not saturated.
#[derive(Debug, Clone, PartialEq)]
pub struct RateResidual {
    /// Test point label without the repeat suffix.
    pub label: String,
    /// Repeats averaged.
    pub repeats: usize,
    /// Body axis with the largest reference rate (0 = x).
    pub input_axis: usize,
    /// Reference rate, body frame, °/s, averaged over the repeats.
    pub ref_rate_deg_s: Vector3<f64>,
    /// Mean raw gyro output over the repeats, sensor units.
    pub raw_mean: Vector3<f64>,
    /// Variance of `raw_mean` from the within-point sample variances, sensor units².
    pub raw_var: Vector3<f64>,
    /// `ω_ref − (K N̄ + b)` per output axis, °/s.
    pub residual_deg_s: Vector3<f64>,
    /// 1σ of the residual from the noise of the point means alone, °/s.
    pub noise_sigma_deg_s: Vector3<f64>,
    /// 1σ of the residual if the model were right: noise, `K` and `b`, °/s.
    pub sigma_deg_s: Vector3<f64>,
}

impl RateResidual {
    /// The reference rate about the input axis (signed), °/s.
    pub fn input_rate_deg_s(&self) -> f64 {
        self.ref_rate_deg_s[self.input_axis]
    }

    /// Residual on the input axis in units of its 1σ.
    pub fn input_z_score(&self) -> f64 {
        let a = self.input_axis;
        ratio(self.residual_deg_s[a], self.sigma_deg_s[a])
    }
}

fn ratio(v: f64, s: f64) -> f64 {
    if s > 0.0 {
        v / s
    } else if v == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

/// +Ω and −Ω of one rate magnitude about one axis, on the input axis.
#[derive(Debug, Clone, PartialEq)]
pub struct RateSymmetry {
    /// Input axis (0 = x).
    pub input_axis: usize,
    /// |Ω|, the mean of the two magnitudes, °/s.
    pub rate_deg_s: f64,
    /// Index of the +Ω point in [`RateResiduals::points`].
    pub plus: usize,
    /// Index of the −Ω point.
    pub minus: usize,
    /// `(r₊ − r₋)/2`, °/s: odd in Ω (scale-factor nonlinearity of odd order).
    pub odd_deg_s: f64,
    /// Its 1σ, °/s.
    pub odd_sigma_deg_s: f64,
    /// `(r₊ + r₋)/2`, °/s: even in Ω (asymmetry, even nonlinearity, bias error).
    pub even_deg_s: f64,
    /// Its 1σ, °/s.
    pub even_sigma_deg_s: f64,
}

/// The residuals per rate of one calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct RateResiduals {
    /// Every rate point with a nonzero reference, in record order.
    pub points: Vec<RateResidual>,
    /// The ±Ω pairs among them, by input axis, then rate.
    pub symmetry: Vec<RateSymmetry>,
}

/// 1σ on output axis `j` of `Σ w_k r_k` over `terms` (weight, point).
fn combination_sigma(
    est: &TriadEstimate,
    j: usize,
    terms: &[(f64, &RateResidual)],
    with_noise_only: bool,
) -> f64 {
    let k = &est.direct.k;
    let sk = &est.sigma.k;
    let mut var = 0.0;
    for i in 0..3 {
        let noise: f64 = terms.iter().map(|(w, p)| w * w * p.raw_var[i]).sum();
        var += k[(j, i)].powi(2) * noise;
        if !with_noise_only {
            let n: f64 = terms.iter().map(|(w, p)| w * p.raw_mean[i]).sum();
            var += sk[(j, i)].powi(2) * n * n;
        }
    }
    if !with_noise_only {
        let wsum: f64 = terms.iter().map(|(w, _)| w).sum();
        var += wsum * wsum * est.sigma.bias[j].powi(2);
    }
    var.max(0.0).sqrt()
}

/// The residuals of the gyro's direct model at the rate points of `points` (those the
/// estimate used: kind `rate`, nonzero reference, not saturated).
pub fn rate_residuals(
    points: &[&PointMean],
    gyro: &TriadEstimate,
    options: &EstimateOptions,
) -> RateResiduals {
    // Group by test point (label without @k), in order of first appearance.
    let mut groups: Vec<(String, Vec<&PointMean>)> = Vec::new();
    for &p in points {
        let rate = p.kind == PointKind::Rate && p.ref_rate_deg_s != Vector3::zeros();
        if !rate || saturated(p, options) {
            continue;
        }
        match groups.iter_mut().find(|(b, _)| *b == p.base) {
            Some(g) => g.1.push(p),
            None => groups.push((p.base.clone(), vec![p])),
        }
    }
    let mut out = Vec::with_capacity(groups.len());
    for (label, members) in groups {
        let r = members.len() as f64;
        let ref_rate = members
            .iter()
            .map(|p| p.ref_rate_deg_s)
            .sum::<Vector3<f64>>()
            / r;
        let earth = members
            .iter()
            .map(|p| known_earth_rate(p, options.latitude_deg))
            .sum::<Vector3<f64>>()
            / r;
        let raw_mean = members.iter().map(|p| p.gyro_mean).sum::<Vector3<f64>>() / r;
        let raw_var = members
            .iter()
            .map(|p| p.gyro_var_of_mean)
            .sum::<Vector3<f64>>()
            / (r * r);
        let residual = ref_rate + earth - gyro.direct.apply(&raw_mean);
        let mut point = RateResidual {
            label,
            repeats: members.len(),
            input_axis: dominant(ref_rate.as_slice(), 3),
            ref_rate_deg_s: ref_rate,
            raw_mean,
            raw_var,
            residual_deg_s: residual,
            noise_sigma_deg_s: Vector3::zeros(),
            sigma_deg_s: Vector3::zeros(),
        };
        for j in 0..3 {
            point.noise_sigma_deg_s[j] = combination_sigma(gyro, j, &[(1.0, &point)], true);
            point.sigma_deg_s[j] = combination_sigma(gyro, j, &[(1.0, &point)], false);
        }
        out.push(point);
    }
    let symmetry = symmetry(&out, gyro);
    RateResiduals {
        points: out,
        symmetry,
    }
}

/// Match each +Ω point to the −Ω point of the same input axis nearest its opposite.
fn symmetry(points: &[RateResidual], gyro: &TriadEstimate) -> Vec<RateSymmetry> {
    let mut used = vec![false; points.len()];
    let mut out = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let a = p.input_axis;
        if p.input_rate_deg_s() <= 0.0 {
            continue;
        }
        let tol = PAIR_TOLERANCE * p.ref_rate_deg_s.norm();
        let best = points
            .iter()
            .enumerate()
            .filter(|(k, q)| !used[*k] && q.input_axis == a && q.input_rate_deg_s() < 0.0)
            .map(|(k, q)| (k, (q.ref_rate_deg_s + p.ref_rate_deg_s).norm()))
            .filter(|(_, d)| *d <= tol)
            .min_by(|x, y| x.1.total_cmp(&y.1));
        let Some((k, _)) = best else { continue };
        used[k] = true;
        let q = &points[k];
        let (rp, rm) = (p.residual_deg_s[a], q.residual_deg_s[a]);
        out.push(RateSymmetry {
            input_axis: a,
            rate_deg_s: (p.input_rate_deg_s() - q.input_rate_deg_s()) / 2.0,
            plus: i,
            minus: k,
            odd_deg_s: (rp - rm) / 2.0,
            odd_sigma_deg_s: combination_sigma(gyro, a, &[(0.5, p), (-0.5, q)], false),
            even_deg_s: (rp + rm) / 2.0,
            even_sigma_deg_s: combination_sigma(gyro, a, &[(0.5, p), (0.5, q)], false),
        });
    }
    out.sort_by(|x, y| {
        (x.input_axis, x.rate_deg_s)
            .partial_cmp(&(y.input_axis, y.rate_deg_s))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

impl RateResiduals {
    /// χ² of the input-axis residuals against their 1σ, and the number of points.
    pub fn input_axis_chi2(&self) -> (f64, usize) {
        let chi2 = self.points.iter().map(|p| p.input_z_score().powi(2)).sum();
        (chi2, self.points.len())
    }
}
