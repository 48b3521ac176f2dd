//! An optional cubic scale-factor term per gyro axis, and the test of whether the
//! data show it.
//!
//! Model (direct form, output axis j): `ω_j = Σ_i K_ji N_i + b_j + q_j u_j³`, with
//! `u_j = N_j / N_max,j` and `N_max,j` the largest |raw output j| at the rate points,
//! so `q_j` (°/s) is the cubic term's value at the top of the calibrated range.
//!
//! Why cubic and not `N|N|` or `N²`: the paper's fit uses ±Ω pair differences, in
//! which every even term of the transfer function cancels (it shows only in the even
//! part of the residuals per rate, [`super::residuals`]); the lowest odd term of a
//! smooth transfer function is the cubic one. It is fitted on the same pair equations
//! as `K`: `Δω_j = K_j ΔN + q_j Δ(u_j³)`.
//!
//! Test: the extra-sum-of-squares F-test of the pair residuals without and with the
//! term, `F = (RSS₀ − RSS₁) / (RSS₁ / (m − 4))` on (1, m − 4) degrees of freedom; the
//! term is significant when `P(F₁,ₘ₋₄ > F) <` [`SIGNIFICANCE`].
//!
//! The term is a diagnostic: no compensation kernel applies it, the coefficient file
//! carries it only under `[diagnostics]`, and `K`, `b` written are those of the linear
//! fit.

use super::gyro::{pair, saturated, RatePair};
use super::lsq;
use super::poly_fit::ln_gamma;
use super::{dominant, EstimateOptions, PointMean};
use crate::procedure::PointKind;
use nalgebra::{DMatrix, Vector3};

/// The test's significance level.
pub const SIGNIFICANCE: f64 = 1e-3;

/// The cubic term of one output axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisCubic {
    /// Output axis (0 = x).
    pub axis: usize,
    /// Pair equations of the fit (all axes' pairs, all repeats).
    pub equations: usize,
    /// Pairs whose rate is about this axis (the ones that determine `q`).
    pub pairs_about: usize,
    /// `N_max,j`: largest |raw output| of this axis at the rate points, sensor units.
    pub raw_max: f64,
    /// Largest |reference rate| about this axis, °/s.
    pub rate_max_deg_s: f64,
    /// `q_j`: the cubic term at `N_j = N_max,j`, °/s.
    pub cubic_deg_s: f64,
    /// Its 1σ, °/s.
    pub cubic_sigma_deg_s: f64,
    /// The F statistic.
    pub f_statistic: f64,
    /// `P(F > f_statistic)` on (1, m − 4) degrees of freedom.
    pub p_value: f64,
    /// Residual RMS of the pair fit without / with the term, °/s.
    pub rms_linear_deg_s: f64,
    /// With the term.
    pub rms_cubic_deg_s: f64,
}

impl AxisCubic {
    /// `p < SIGNIFICANCE`.
    pub fn significant(&self) -> bool {
        self.p_value < SIGNIFICANCE
    }

    /// The cubic term at the largest calibrated rate relative to that rate, ppm, and
    /// its 1σ.
    pub fn ppm_of_rate(&self) -> (f64, f64) {
        let r = self.rate_max_deg_s.max(f64::MIN_POSITIVE);
        (1e6 * self.cubic_deg_s / r, 1e6 * self.cubic_sigma_deg_s / r)
    }

    /// The coefficient of `N_j³`, °/s per raw unit³.
    pub fn coefficient(&self) -> f64 {
        self.cubic_deg_s / self.raw_max.powi(3)
    }
}

/// The cubic-term test of the three gyro axes.
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearityTest {
    /// Per output axis; `Err` says why an axis could not be tested.
    pub axes: [Result<AxisCubic, String>; 3],
}

impl NonlinearityTest {
    /// Whether any axis has a significant cubic term.
    pub fn any_significant(&self) -> bool {
        self.axes
            .iter()
            .any(|a| a.as_ref().is_ok_and(AxisCubic::significant))
    }
}

/// Fit and test the cubic term on the rate pairs the gyro estimate used; `None`
/// when there are too few pairs for the linear fit.
pub fn test_cubic(points: &[&PointMean], options: &EstimateOptions) -> Option<NonlinearityTest> {
    let rates: Vec<&PointMean> = points
        .iter()
        .copied()
        .filter(|p| {
            p.kind == PointKind::Rate
                && p.ref_rate_deg_s != Vector3::zeros()
                && !saturated(p, options)
        })
        .collect();
    let (pairs, _) = pair(&rates);
    let m = pairs.len();
    if m < 6 {
        return None;
    }
    let mut dn = DMatrix::zeros(m, 3);
    let mut dw = DMatrix::zeros(m, 3);
    for (r, pr) in pairs.iter().enumerate() {
        let n = pr.plus.gyro_mean - pr.minus.gyro_mean;
        let w = pr.plus.ref_rate_deg_s - pr.minus.ref_rate_deg_s;
        for i in 0..3 {
            dn[(r, i)] = n[i];
            dw[(r, i)] = w[i];
        }
    }
    let linear = lsq::solve(&dn, &dw).ok()?;
    let axes = [0, 1, 2].map(|j| axis_cubic(j, &rates, &pairs, &dn, &dw, &linear));
    Some(NonlinearityTest { axes })
}

/// Fit and test the cubic term of output axis `j` on the pairs' design (`dn`: raw
/// differences, `dw`: rate differences, °/s) against the `linear` fit.
fn axis_cubic(
    j: usize,
    rates: &[&PointMean],
    pairs: &[RatePair<'_>],
    dn: &DMatrix<f64>,
    dw: &DMatrix<f64>,
    linear: &lsq::Fit,
) -> Result<AxisCubic, String> {
    let m = pairs.len();
    let raw_max = rates
        .iter()
        .map(|p| p.gyro_mean[j].abs())
        .fold(0.0, f64::max);
    let about: Vec<_> = pairs
        .iter()
        .filter(|p| dominant(p.plus.ref_rate_deg_s.as_slice(), 3) == j)
        .collect();
    let rate_max = about
        .iter()
        .map(|p| p.plus.ref_rate_deg_s[j].abs())
        .fold(0.0, f64::max);
    if about.is_empty() || raw_max <= 0.0 {
        return Err(format!("no rate pairs about {}", super::AXIS_NAMES[j]));
    }
    let mut a = DMatrix::zeros(m, 4);
    a.view_mut((0, 0), (m, 3)).copy_from(dn);
    for (r, pr) in pairs.iter().enumerate() {
        let u = |p: &PointMean| (p.gyro_mean[j] / raw_max).powi(3);
        a[(r, 3)] = u(pr.plus) - u(pr.minus);
    }
    let y = dw.column(j).into_owned();
    let y = DMatrix::from_column_slice(m, 1, y.as_slice());
    let cubic =
        lsq::solve(&a, &y).map_err(|e| format!("the cubic term is not determined ({e:?})"))?;
    let rss0 = linear.residuals.column(j).norm_squared();
    let rss1 = cubic.residuals.column(0).norm_squared();
    let dof = (m - 4) as f64;
    let f = f_statistic(rss0, rss1, dof, y.norm());
    Ok(AxisCubic {
        axis: j,
        equations: m,
        pairs_about: about.len(),
        raw_max,
        rate_max_deg_s: rate_max,
        cubic_deg_s: cubic.x[(3, 0)],
        cubic_sigma_deg_s: cubic.sigma(3, 0),
        f_statistic: f,
        p_value: f_upper_tail(f, 1.0, dof),
        rms_linear_deg_s: (rss0 / m as f64).sqrt(),
        rms_cubic_deg_s: (rss1 / m as f64).sqrt(),
    })
}

/// The extra-sum-of-squares F of the cubic term: residual sums of squares without
/// (`rss0`) and with (`rss1`) it, `dof` = m − 4, `y_norm` the targets' norm (°/s).
fn f_statistic(rss0: f64, rss1: f64, dof: f64, y_norm: f64) -> f64 {
    // Residuals at round-off (exact data): nothing for the term to explain.
    let floor = (1e-12 * y_norm).powi(2);
    if rss0 <= floor {
        0.0
    } else if rss1 <= 0.0 {
        f64::INFINITY
    } else {
        ((rss0 - rss1).max(0.0) / (rss1 / dof)).max(0.0)
    }
}

/// `P(F_{d1,d2} > f)` = `I_{d2/(d2 + d1 f)}(d2/2, d1/2)`.
pub fn f_upper_tail(f: f64, d1: f64, d2: f64) -> f64 {
    if f.is_nan() || f <= 0.0 {
        return 1.0;
    }
    if f.is_infinite() {
        return 0.0;
    }
    regularized_beta(d2 / (d2 + d1 * f), d2 / 2.0, d1 / 2.0)
}

/// The regularized incomplete beta function `I_x(a, b)` (continued fraction, modified
/// Lentz, with the symmetry `I_x(a,b) = 1 − I_{1−x}(b,a)` where it converges faster).
fn regularized_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        (ln_front.exp() * beta_fraction(x, a, b) / a).clamp(0.0, 1.0)
    } else {
        (1.0 - ln_front.exp() * beta_fraction(1.0 - x, b, a) / b).clamp(0.0, 1.0)
    }
}

fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    let tiny = 1e-300;
    let clamp = |v: f64| if v.abs() < tiny { tiny } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / clamp(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..1000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / clamp(1.0 + aa * d);
        c = clamp(1.0 + aa / c);
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / clamp(1.0 + aa * d);
        c = clamp(1.0 + aa / c);
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f_tail_matches_known_quantiles() {
        // F(1, 10) 0.05 critical value 4.9646; F(1, 100) 0.001: 11.495; F(2, 20) 0.01: 5.8489.
        assert!((f_upper_tail(4.9646, 1.0, 10.0) - 0.05).abs() < 1e-4);
        assert!((f_upper_tail(11.495, 1.0, 100.0) - 0.001).abs() < 2e-5);
        assert!((f_upper_tail(5.8489, 2.0, 20.0) - 0.01).abs() < 1e-4);
        // F(2, d2) has the closed form (1 + 2f/d2)^(-d2/2).
        let (f, d2): (f64, f64) = (3.7, 17.0);
        let exact = (1.0 + 2.0 * f / d2).powf(-d2 / 2.0);
        assert!((f_upper_tail(f, 2.0, d2) - exact).abs() < 1e-12);
        assert_eq!(f_upper_tail(0.0, 1.0, 10.0), 1.0);
        assert_eq!(f_upper_tail(f64::INFINITY, 1.0, 10.0), 0.0);
    }
}
