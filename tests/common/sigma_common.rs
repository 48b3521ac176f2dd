//! Coverage statistics of normalised errors `z = (estimate − truth) / σ` over a fixed
//! range of seeds: the RMS of z and the share of |z| beyond 3, against the bounds the
//! σ-coverage tests share.
//!
//! Bounds: RMS z within 0.8..=1.25 and at most 1 % of |z| beyond 3 (0.27 % expected
//! for normal z). With a few hundred z values the RMS of unit-variance z has a relative
//! spread of about 1/√(2n) (≈ 0.03 at n = 480), far inside the band; the 1 % share
//! allows the 1–2 values beyond 3σ that 0.27 % gives at that count plus the heavier
//! tails of σ estimated from tens of residuals.

#![allow(dead_code)]

/// RMS z, count beyond 3σ and count of a set of normalised errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZStats {
    /// Number of z values.
    pub n: usize,
    /// √(mean z²).
    pub rms: f64,
    /// How many have |z| > 3.
    pub beyond_3: usize,
}

impl ZStats {
    /// Share of |z| > 3.
    pub fn share_beyond_3(&self) -> f64 {
        self.beyond_3 as f64 / self.n.max(1) as f64
    }
}

impl std::fmt::Display for ZStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} z: rms {:.3}, {} beyond 3σ ({:.2} %)",
            self.n,
            self.rms,
            self.beyond_3,
            100.0 * self.share_beyond_3()
        )
    }
}

/// The statistics of `z`.
pub fn stats(z: &[f64]) -> ZStats {
    let n = z.len();
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / n.max(1) as f64).sqrt();
    ZStats {
        n,
        rms,
        beyond_3: z.iter().filter(|v| v.abs() > 3.0).count(),
    }
}

/// Assert the shared bounds (RMS z in 0.8..=1.25, at most 1 % beyond 3σ); `what`
/// names the set in the message.
pub fn assert_covers(what: &str, z: &[f64]) {
    let s = stats(z);
    assert!(!z.is_empty(), "{what}: no z values");
    assert!(
        z.iter().all(|v| v.is_finite()),
        "{what}: a z value is not finite"
    );
    assert!((0.8..=1.25).contains(&s.rms), "{what}: {s}");
    assert!(s.share_beyond_3() <= 0.01, "{what}: {s}");
}

/// The normalised errors `(estimate − truth) / σ` of the direct `K` and `b` of both
/// triads (24 values: gyro K, gyro b, accel K, accel b), against the exact direct
/// model `exact` of the simulated unit.
pub fn direct_z(
    cal: &mimu::estimate::Calibration,
    exact: &mimu::model::Imu<mimu::model::DirectModel>,
) -> Vec<f64> {
    let mut z = Vec::with_capacity(24);
    for (est, t) in [(&cal.gyro, &exact.gyro), (&cal.accel, &exact.accel)] {
        z.extend((0..9).map(|i| (est.direct.k[i] - t.k[i]) / est.sigma.k[i]));
        z.extend((0..3).map(|j| (est.direct.bias[j] - t.bias[j]) / est.sigma.bias[j]));
    }
    z
}

/// The normalised errors `(estimate − truth) / σ` of every coefficient of both models
/// of both triads (direct `K`, `b`, traditional `S`, `c`): 48 per calibration, against
/// the simulated unit `truth`.
pub fn both_models_z(
    cal: &mimu::estimate::Calibration,
    truth: &mimu::simulate::truth::ImuTruth,
) -> Vec<f64> {
    let exact = truth.direct().unwrap();
    let mut z = Vec::with_capacity(48);
    for (est, d, t) in [
        (&cal.gyro, &exact.gyro, &truth.gyro.model),
        (&cal.accel, &exact.accel, &truth.accel.model),
    ] {
        for i in 0..9 {
            z.push((est.direct.k[i] - d.k[i]) / est.sigma.k[i]);
            z.push((est.traditional.s[i] - t.s[i]) / est.sigma.s[i]);
        }
        for i in 0..3 {
            z.push((est.direct.bias[i] - d.bias[i]) / est.sigma.bias[i]);
            z.push((est.traditional.c[i] - t.c[i]) / est.sigma.c[i]);
        }
    }
    z
}
