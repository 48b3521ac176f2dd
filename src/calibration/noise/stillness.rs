//! Whether a log is still, as a noise analysis needs: the Allan deviation of a moving
//! sensor measures the motion, not the noise (a flight log's gyro "noise density" is
//! thousands of times the sensor's). Checked on the SI values, streaming, with the
//! log cut into windows of [`WINDOW_NS`] (1 s) of its own time, whose means a still
//! sensor moves only by the white noise of a mean (`σ / √n`, `σ` the per-sample noise
//! from the first differences, which smooth motion hardly raises; `n` the samples of
//! a window) and by slow bias drift:
//!
//! - **Steps**: two consecutive 1 s means of an axis differ by at most
//!   [`SIGMAS`] · √2 σ / √n plus [`GYRO_STEP_RAD_S`] (0.002 rad/s, 0.11 °/s) or
//!   [`ACCEL_STEP_M_S2`] (0.01 m/s², ≈ 1 mg): a MEMS unit's random walk and bias
//!   instability change a 1 s mean by far less in a second; motion changes it more.
//! - **Spread**: every 1 s mean of an axis is within [`SIGMAS`] · σ / √n plus
//!   [`GYRO_SPREAD_RAD_S`] (0.05 rad/s, 2.9 °/s) or [`ACCEL_SPREAD_M_S2`] (0.5 m/s²,
//!   ≈ 0.05 g) of the median 1 s mean: room for hours of drift and a warm-up, not for a
//!   slow turn or tilt.
//! - **The accelerometer norm**: the norm of the log's mean specific force is within
//!   [`NORM_TOLERANCE`] (10 %) of g₀ = 9.80665 m/s²: a sensor at rest reads the
//!   reaction to gravity whatever its orientation (10 % leaves room for an
//!   uncalibrated unit's scale factors; more means motion, or raw units taken wrongly).
//!
//! A log of fewer than [`MIN_WINDOWS`] full windows is judged on the norm alone.

use crate::units::STANDARD_GRAVITY_M_S2;
use serde::{Deserialize, Serialize};

/// Window length, ns of the log's own time.
pub const WINDOW_NS: u64 = 1_000_000_000;
/// Fewest full windows the window tests need.
pub const MIN_WINDOWS: usize = 4;
/// Allowed white-noise part of a window test, in σ of a window mean (of a difference
/// of two: √2 times that).
pub const SIGMAS: f64 = 6.0;
/// Allowed change of a gyro's 1 s mean from one window to the next, beyond the noise,
/// rad/s.
pub const GYRO_STEP_RAD_S: f64 = 0.002;
/// The same for an accelerometer, m/s².
pub const ACCEL_STEP_M_S2: f64 = 0.01;
/// Allowed distance of a gyro's 1 s mean from the median 1 s mean, beyond the noise,
/// rad/s.
pub const GYRO_SPREAD_RAD_S: f64 = 0.05;
/// The same for an accelerometer, m/s².
pub const ACCEL_SPREAD_M_S2: f64 = 0.5;
/// Allowed relative distance of the mean specific force's norm from g₀.
pub const NORM_TOLERANCE: f64 = 0.10;

/// The verdict on a log's stillness (in the noise report).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stillness {
    /// Whether every check passed.
    pub still: bool,
    /// Full windows of [`WINDOW_NS`] the window test used.
    pub windows: usize,
    /// Per axis `gx … az`: the largest change of the 1 s mean from one window to the
    /// next, SI (0 when there are too few windows).
    pub largest_window_step: [f64; 6],
    /// Per axis: the change allowed.
    pub allowed_window_step: [f64; 6],
    /// Per axis: the largest distance of a 1 s mean from the median 1 s mean, SI.
    pub largest_window_offset: [f64; 6],
    /// Per axis: the distance allowed.
    pub allowed_window_offset: [f64; 6],
    /// Norm of the log's mean specific force, m/s².
    pub accel_norm_m_s2: f64,
    /// What failed, in words (empty when still).
    pub reasons: Vec<String>,
}

/// Accumulates what the checks need, one sample at a time.
#[derive(Debug, Default)]
pub struct StillnessCheck {
    first_t_ns: Option<u64>,
    window: u64,
    sum: [f64; 6],
    count: u64,
    /// Means and sample counts of the closed windows.
    means: Vec<([f64; 6], u64)>,
    previous: Option<[f64; 6]>,
    diff_sq: [f64; 6],
    diffs: u64,
    total: [f64; 6],
    samples: u64,
}

impl StillnessCheck {
    /// Add a sample at `t_ns` (the log's time, increasing) with SI values `v`
    /// (`gx … az`).
    pub fn push(&mut self, t_ns: u64, v: &[f64; 6]) {
        let t0 = *self.first_t_ns.get_or_insert(t_ns);
        let window = (t_ns - t0) / WINDOW_NS;
        if window != self.window {
            self.close_window();
            self.window = window;
        }
        for (k, x) in v.iter().enumerate() {
            self.sum[k] += x;
            self.total[k] += x;
        }
        self.count += 1;
        self.samples += 1;
        if let Some(p) = self.previous {
            for k in 0..6 {
                self.diff_sq[k] += (v[k] - p[k]).powi(2);
            }
            self.diffs += 1;
        }
        self.previous = Some(*v);
    }

    fn close_window(&mut self) {
        if self.count > 0 {
            let n = self.count as f64;
            self.means.push((self.sum.map(|s| s / n), self.count));
        }
        (self.sum, self.count) = ([0.0; 6], 0);
    }

    /// The verdict.
    pub fn finish(mut self) -> Stillness {
        self.close_window();
        let mean = self.total.map(|s| s / self.samples.max(1) as f64);
        let norm = (mean[3].powi(2) + mean[4].powi(2) + mean[5].powi(2)).sqrt();
        let mut s = Stillness {
            still: true,
            windows: 0,
            largest_window_step: [0.0; 6],
            allowed_window_step: [0.0; 6],
            largest_window_offset: [0.0; 6],
            allowed_window_offset: [0.0; 6],
            accel_norm_m_s2: norm,
            reasons: Vec::new(),
        };
        self.window_test(&mut s);
        if (norm / STANDARD_GRAVITY_M_S2 - 1.0).abs() > NORM_TOLERANCE {
            s.reasons.push(format!(
                "the mean specific force is {norm:.4} m/s², not g0 = 9.80665 m/s² within \
                 {:.0} % (motion, or raw units taken wrongly: give --coeffs or the scales)",
                NORM_TOLERANCE * 100.0
            ));
        }
        s.still = s.reasons.is_empty();
        s
    }

    /// The window means against the noise of a mean, axis by axis.
    fn window_test(&self, s: &mut Stillness) {
        // Full windows only: at least half the median window's samples.
        let mut counts: Vec<u64> = self.means.iter().map(|m| m.1).collect();
        counts.sort_unstable();
        let Some(&typical) = counts.get(counts.len() / 2) else {
            return;
        };
        let full: Vec<&[f64; 6]> = self
            .means
            .iter()
            .filter(|m| 2 * m.1 >= typical)
            .map(|m| &m.0)
            .collect();
        s.windows = full.len();
        if full.len() < MIN_WINDOWS || self.diffs == 0 {
            return;
        }
        for k in 0..6 {
            let sigma = (self.diff_sq[k] / (2.0 * self.diffs as f64)).sqrt();
            let of_mean = SIGMAS * sigma / (typical as f64).sqrt();
            let (step, spread) = if k < 3 {
                (GYRO_STEP_RAD_S, GYRO_SPREAD_RAD_S)
            } else {
                (ACCEL_STEP_M_S2, ACCEL_SPREAD_M_S2)
            };
            let axis: Vec<f64> = full.iter().map(|m| m[k]).collect();
            let steps = axis.windows(2).map(|w| (w[1] - w[0]).abs());
            s.largest_window_step[k] = steps.fold(0.0, f64::max);
            s.allowed_window_step[k] = std::f64::consts::SQRT_2 * of_mean + step;
            let mut sorted = axis.clone();
            sorted.sort_by(f64::total_cmp);
            let median = sorted[sorted.len() / 2];
            s.largest_window_offset[k] =
                axis.iter().map(|m| (m - median).abs()).fold(0.0, f64::max);
            s.allowed_window_offset[k] = of_mean + spread;
            let (name, unit) = (super::CHANNELS[k], if k < 3 { "rad/s" } else { "m/s²" });
            if s.largest_window_step[k] > s.allowed_window_step[k] {
                s.reasons.push(format!(
                    "{name}: a 1 s mean changed by {:.3e} {unit} from the one before, more \
                     than the {:.3e} {unit} a still sensor's noise and drift explain",
                    s.largest_window_step[k], s.allowed_window_step[k]
                ));
            }
            if s.largest_window_offset[k] > s.allowed_window_offset[k] {
                s.reasons.push(format!(
                    "{name}: a 1 s mean is {:.3e} {unit} from the median 1 s mean, more than \
                     the {:.3e} {unit} allowed",
                    s.largest_window_offset[k], s.allowed_window_offset[k]
                ));
            }
        }
    }
}

/// What to record instead of a moving log, for messages.
pub const RECORD_INSTEAD: &str = "record the sensor at rest (on a table or a vibration-free \
     mount, not handled, for hours if the rate random walk is wanted) and give that log";

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// `seconds` at 200 Hz of white noise (σ 0.01 rad/s, 0.02 m/s²) on a z-up unit,
    /// plus `motion(t)` added to gx and ax.
    fn check(seconds: u64, seed: u64, motion: impl Fn(f64) -> f64) -> Stillness {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let (g, a) = (
            Normal::new(0.0, 0.01).unwrap(),
            Normal::new(0.0, 0.02).unwrap(),
        );
        let mut c = StillnessCheck::default();
        for i in 0..seconds * 200 {
            let t = i as f64 / 200.0;
            let m = motion(t);
            let v = [
                g.sample(&mut rng) + m,
                g.sample(&mut rng),
                g.sample(&mut rng) + 1e-4,
                a.sample(&mut rng) + m,
                a.sample(&mut rng),
                a.sample(&mut rng) + 9.80665,
            ];
            c.push(5_000_000 * i, &v);
        }
        c.finish()
    }

    #[test]
    fn white_noise_at_rest_is_still_for_every_seed() {
        for seed in 1..=20 {
            let s = check(120, seed, |_| 0.0);
            assert!(s.still, "seed {seed}: {:?}", s.reasons);
            assert_eq!(s.windows, 120);
            assert!((s.accel_norm_m_s2 - 9.80665).abs() < 0.01);
        }
    }

    #[test]
    fn a_slow_swing_or_a_tilted_mean_is_motion() {
        // 0.1 rad/s (and m/s²) at 0.1 Hz: within a few per-sample σ, plain in the 1 s
        // means.
        let s = check(120, 1, |t| 0.1 * (0.2 * std::f64::consts::PI * t).sin());
        assert!(!s.still);
        assert!(
            s.reasons.iter().any(|r| r.starts_with("gx:")),
            "{:?}",
            s.reasons
        );
        assert!(
            s.reasons.iter().any(|r| r.starts_with("ax:")),
            "{:?}",
            s.reasons
        );
        assert!(s.largest_window_step[0] > s.allowed_window_step[0]);
        // A slow drift of 0.1 m/s² an hour (a warm-up) on every axis is still.
        assert!(check(600, 4, |t| 0.1 * t / 3600.0).still);
        // A slow turn: gx ramps to 0.6 rad/s over two minutes, 0.005 rad/s a second
        // (below the step allowance): the spread finds it.
        let s = check(120, 5, |t| 0.6 * t / 120.0);
        assert!(!s.still, "{s:?}");
        let gx: Vec<&String> = s.reasons.iter().filter(|r| r.starts_with("gx:")).collect();
        assert!(gx.len() == 1 && gx[0].contains("median"), "{:?}", s.reasons);
        // A constant 2 m/s² on x: steady (no window test fails) but |f| is 10.01 m/s²,
        // inside 10 %; 5 m/s² is not.
        assert!(check(60, 2, |_| 2.0).still);
        let s = check(60, 2, |_| 5.0);
        assert!(
            !s.still && s.reasons[0].contains("mean specific force"),
            "{:?}",
            s.reasons
        );
        // Too short for windows: only the norm is judged.
        let s = check(3, 3, |t| 0.5 * t);
        assert_eq!(s.windows, 3);
        assert!(s.still, "{:?}", s.reasons);
    }
}
