//! Weighted least squares of one coefficient against temperature, and the χ² upper
//! tail for the degree test (the thermal estimator's numerics, [`super::thermal`]).
//!
//! A fit of `y_p ± σ_p` (one value per plateau) by `Σ_{j=0..=d} a_j ΔT_p^j`: the rows are
//! divided by `σ_p` (known σ, so `Cov(a) = (AᵀWA)⁻¹` without a residual rescale) and
//! `ΔT` is scaled by its largest |value| before the SVD, so that `ΔT³` at 60 °C does not
//! make the design ill conditioned.

use nalgebra::{DMatrix, DVector, SVD};

/// A polynomial fit of one coefficient.
#[derive(Debug, Clone, PartialEq)]
pub struct PolyFit {
    /// `a_0 ..= a_d`: the value at `ΔT = 0` and the terms per °C^j.
    pub coef: Vec<f64>,
    /// Covariance of `coef`, `(d+1)×(d+1)`.
    pub cov: DMatrix<f64>,
    /// Residual of each plateau in its σ, `(y_p − poly(ΔT_p)) / σ_p`.
    pub residual_sigma: Vec<f64>,
    /// `Σ_p residual_sigma²`.
    pub chi2: f64,
}

impl PolyFit {
    /// The polynomial's value at `dt` (°C from the reference).
    pub fn value(&self, dt: f64) -> f64 {
        self.coef.iter().rev().fold(0.0, |acc, a| acc * dt + a)
    }

    /// 1σ of the value at `dt`: `√(gᵀ C g)` with `g = [1, ΔT, …, ΔT^d]`.
    pub fn sigma(&self, dt: f64) -> f64 {
        let g = DVector::from_iterator(
            self.coef.len(),
            (0..self.coef.len()).map(|j| dt.powi(j as i32)),
        );
        g.dot(&(&self.cov * &g)).max(0.0).sqrt()
    }
}

/// Smallest σ a plateau's value is given, relative to the value: a noise-free
/// simulation reports σ = 0, which would make the weights infinite.
const SIGMA_FLOOR_RELATIVE: f64 = 1e-12;

/// Fit `y ± sigma` at offsets `dt` (°C) by a polynomial of `degree`. Needs
/// `dt.len() ≥ degree + 1` distinct offsets (the caller checks the count);
/// `None` if the design is singular or not finite.
pub fn fit(dt: &[f64], y: &[f64], sigma: &[f64], degree: usize) -> Option<PolyFit> {
    let m = dt.len();
    let n = degree + 1;
    if m < n {
        return None;
    }
    let scale = dt.iter().fold(0.0f64, |a, d| a.max(d.abs())).max(1.0);
    let sig: Vec<f64> = y
        .iter()
        .zip(sigma)
        .map(|(v, s)| s.max(SIGMA_FLOOR_RELATIVE * v.abs()).max(f64::MIN_POSITIVE))
        .collect();
    let a = DMatrix::from_fn(m, n, |p, j| (dt[p] / scale).powi(j as i32) / sig[p]);
    let b = DVector::from_fn(m, |p, _| y[p] / sig[p]);
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    let svd = SVD::try_new(a, true, true, f64::EPSILON, 10_000)?;
    let sv = &svd.singular_values;
    if sv.min() <= 1e-12 * sv.max() {
        return None;
    }
    let vt = svd.v_t.as_ref()?;
    let x_scaled = svd.solve(&b, 0.0).ok()?;
    // (AᵀA)⁻¹ = V Σ⁻² Vᵀ of the scaled design.
    let inv_s2 = DMatrix::from_diagonal(&sv.map(|s| 1.0 / (s * s)));
    let cov_scaled = vt.transpose() * inv_s2 * vt;
    let unscale = |j: usize| scale.powi(j as i32);
    let coef: Vec<f64> = (0..n).map(|j| x_scaled[j] / unscale(j)).collect();
    let cov = DMatrix::from_fn(n, n, |i, j| cov_scaled[(i, j)] / (unscale(i) * unscale(j)));
    let mut out = PolyFit {
        coef,
        cov,
        residual_sigma: Vec::with_capacity(m),
        chi2: 0.0,
    };
    for p in 0..m {
        let r = (y[p] - out.value(dt[p])) / sig[p];
        out.residual_sigma.push(r);
        out.chi2 += r * r;
    }
    out.coef.iter().all(|v| v.is_finite()).then_some(out)
}

/// `P(χ²_k > x)`, the upper tail of the χ² distribution with `k` degrees of freedom:
/// the regularized upper incomplete gamma function `Q(k/2, x/2)`.
pub fn chi2_upper_tail(x: f64, k: usize) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let a = k as f64 / 2.0;
    let z = x / 2.0;
    let log_front = a * z.ln() - z - ln_gamma(a);
    if z < a + 1.0 {
        // Series for the lower function P(a, z) = z^a e^-z / Γ(a+1) Σ z^n / (a+1)…(a+n).
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            ap += 1.0;
            term *= z / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * log_front.exp()).clamp(0.0, 1.0)
    } else {
        // Continued fraction for Q(a, z) (modified Lentz).
        let tiny = 1e-300;
        let mut b = z + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (log_front.exp() * h).clamp(0.0, 1.0)
    }
}

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, 9 terms; |error| < 1e-14 here).
pub(crate) fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let s = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |acc, (i, c)| acc + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_tail_matches_known_quantiles() {
        // χ²(12) 0.999 quantile 32.909; χ²(1) 0.95 quantile 3.841; χ²(2): e^{-x/2}.
        assert!((chi2_upper_tail(32.909, 12) - 0.001).abs() < 2e-6);
        assert!((chi2_upper_tail(3.841, 1) - 0.05).abs() < 1e-4);
        assert!((chi2_upper_tail(3.0, 2) - (-1.5f64).exp()).abs() < 1e-12);
        assert!((chi2_upper_tail(12.0, 12) - 0.445_680).abs() < 1e-5);
        assert_eq!(chi2_upper_tail(0.0, 3), 1.0);
    }

    #[test]
    fn an_exact_cubic_is_recovered_with_its_covariance() {
        let dt = [-45.0, -20.0, 0.0, 20.0, 45.0, 60.0];
        let truth = [1.01, 2e-4, -3e-6, 4e-8];
        let y: Vec<f64> = dt
            .iter()
            .map(|d| truth.iter().rev().fold(0.0, |a, c| a * d + c))
            .collect();
        let s = vec![1e-5; dt.len()];
        let f = fit(&dt, &y, &s, 3).unwrap();
        for (a, t) in f.coef.iter().zip(truth) {
            assert!((a - t).abs() <= 1e-9 * t.abs().max(1e-6), "{a} vs {t}");
        }
        assert!(f.chi2 < 1e-10);
        // σ of the constant with a degree-0 fit of equal σ is σ/√m.
        let f0 = fit(&dt, &y, &s, 0).unwrap();
        assert!((f0.sigma(0.0) - 1e-5 / 6f64.sqrt()).abs() < 1e-12);
        assert!(fit(&dt[..3], &y[..3], &s[..3], 3).is_none());
    }
}
