//! Confidence of an Allan deviation: the equivalent degrees of freedom of the
//! overlapping estimator by the noise type (Howe, Allan & Barnes 1981, the "simple"
//! formulas of NIST SP 1065 Table 5) and the χ² interval they give, the χ² quantiles by
//! the Wilson–Hilferty approximation (good to < 1 % for ν ≥ 3).

use serde::{Deserialize, Serialize};

/// The power-law noise that dominates at a τ, in the rate (frequency) sense of the
/// Allan literature: an inertial sensor's white rate noise is "white FM".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseType {
    /// White rate noise (angle / velocity random walk): ADEV slope −1/2.
    White,
    /// Flicker rate noise (bias instability): slope 0.
    Flicker,
    /// Random-walk rate noise (rate random walk): slope +1/2.
    RandomWalk,
}

impl NoiseType {
    /// The type a log-log ADEV slope points to (boundaries halfway between −1/2, 0, +1/2;
    /// steeper than −1/2, e.g. quantization, is taken as white).
    pub fn from_slope(slope: f64) -> Self {
        if slope < -0.25 {
            NoiseType::White
        } else if slope <= 0.25 {
            NoiseType::Flicker
        } else {
            NoiseType::RandomWalk
        }
    }
}

/// Equivalent degrees of freedom of the overlapping Allan variance at cluster length
/// `m` from `samples` rate samples (`samples + 1` phase points), at least 1.
pub fn edf(noise: NoiseType, samples: u64, m: u64) -> f64 {
    let n = samples as f64 + 1.0;
    let m = m as f64;
    let v = match noise {
        NoiseType::White => {
            (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * (4.0 * m * m)
                / (4.0 * m * m + 5.0)
        }
        NoiseType::Flicker if m <= 1.0 => 2.0 * (n - 2.0).powi(2) / (2.3 * n - 4.9),
        NoiseType::Flicker => 5.0 * n * n / (4.0 * m * (n + 3.0 * m)),
        NoiseType::RandomWalk => {
            (n - 2.0) / m * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
                / (n - 3.0).powi(2)
        }
    };
    if v.is_finite() {
        v.max(1.0)
    } else {
        1.0
    }
}

/// The `z`-σ quantile of χ² with `nu` degrees of freedom (Wilson–Hilferty).
pub fn chi2_quantile(nu: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * nu);
    (nu * (1.0 - a + z * a.sqrt()).powi(3)).max(1e-12 * nu)
}

/// The 1σ (68.3 %) interval of a deviation `adev` estimated with `nu` degrees of
/// freedom: `[adev √(ν/χ²₊), adev √(ν/χ²₋)]`.
pub fn interval_1sigma(adev: f64, nu: f64) -> [f64; 2] {
    [
        adev * (nu / chi2_quantile(nu, 1.0)).sqrt(),
        adev * (nu / chi2_quantile(nu, -1.0)).sqrt(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_hilferty_matches_tabulated_quantiles() {
        // χ² quantiles at 15.87 % / 84.13 % (±1σ), from tables: ν = 10: 5.50 / 14.56 … use
        // the well-known 2.5 % / 97.5 % pair instead (z = ∓1.96): ν = 10: 3.247 / 20.483.
        assert!((chi2_quantile(10.0, -1.959964) - 3.247).abs() < 0.03);
        assert!((chi2_quantile(10.0, 1.959964) - 20.483).abs() < 0.05);
        assert!((chi2_quantile(100.0, 1.959964) - 129.56).abs() < 0.1);
    }

    #[test]
    fn intervals_shrink_with_more_freedom_and_bracket_the_estimate() {
        let [lo, hi] = interval_1sigma(1.0, 10.0);
        assert!(lo < 1.0 && hi > 1.0);
        let [lo2, hi2] = interval_1sigma(1.0, 1000.0);
        assert!(lo2 > lo && hi2 < hi);
        // Large ν: ±1/√(2ν) relative.
        assert!((hi2 - 1.0 - 1.0 / (2000f64).sqrt()).abs() < 2e-3);
    }

    #[test]
    fn white_edf_is_about_one_and_a_half_clusters_per_length() {
        let v = edf(NoiseType::White, 1_000_000, 100);
        assert!((v / (1.5e6 / 100.0) - 1.0).abs() < 0.01, "{v}");
        // Random walk at long τ keeps fewer degrees of freedom than white.
        assert!(edf(NoiseType::RandomWalk, 1_000_000, 100) < v);
    }
}
