//! Steady intervals of a log from its block summaries (the imu_tk way: variance under
//! a threshold for a minimum time), trimmed at both ends.
//!
//! Threshold of output i: `variance_factor × q_i + floor_i²`, where `q_i` is the
//! `quiet_quantile` of the blocks' variances (the log's quietest blocks: its noise)
//! and the floor is `gyro_floor_deg_s` (`accel_floor_g`) in raw units via the nominal
//! scale. A block continues a steady run when every output's variance is under its
//! threshold and its mean is within the threshold's σ (`√threshold`) of the run's
//! mean so far (a slow ramp has quiet blocks whose means drift).

use super::blocks::{Block, LogBlocks};
use super::SegmentOptions;
use nalgebra::Vector3;

/// A steady interval, trimmed.
#[derive(Debug, Clone, PartialEq)]
pub struct Plateau {
    /// First and last sample time of the steady run before trimming, ns.
    pub steady_ns: (u64, u64),
    /// The trimmed range, ns, half-open `[start, end)`.
    pub range_ns: (u64, u64),
    /// Samples in the steady run (before trimming).
    pub samples: u64,
    /// Mean raw gyro output over the run, sensor units.
    pub gyro_mean: Vector3<f64>,
    /// Mean raw accelerometer output over the run, sensor units.
    pub accel_mean: Vector3<f64>,
}

/// What detection found besides the plateaus.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The plateaus, in log order.
    pub plateaus: Vec<Plateau>,
    /// The variance threshold of each output (gyro x, y, z, accel x, y, z), raw units².
    pub threshold: [f64; 6],
    /// Steady runs shorter than `min_steady_s` (left out as transitions).
    pub short_runs: usize,
    /// Samples outside every plateau (transitions and short runs).
    pub transition_samples: u64,
}

/// The `q` quantile of `values` (0 for none).
fn quantile(mut values: Vec<f32>, q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((values.len() - 1) as f64 * q).round() as usize;
    *values.select_nth_unstable_by(k, f32::total_cmp).1 as f64
}

/// The variance thresholds of the six outputs.
pub fn thresholds(log: &LogBlocks, o: &SegmentOptions) -> [f64; 6] {
    let full = log.blocks.len() > 1;
    let mut t = [0.0; 6];
    for (i, ti) in t.iter_mut().enumerate() {
        // The last block may be partial: leave it out when there are others.
        let v: Vec<f32> = log
            .blocks
            .iter()
            .take(if full { log.blocks.len() - 1 } else { 1 })
            .map(|b| b.var[i])
            .collect();
        let floor = if i < 3 {
            o.gyro_floor_deg_s * o.gyro_raw_per_deg_s
        } else {
            o.accel_floor_g * o.accel_raw_per_g
        };
        *ti = o.variance_factor * quantile(v, o.quiet_quantile) + floor * floor;
    }
    t
}

/// A steady run being grown.
struct Run {
    first: usize,
    last: usize,
    n: u64,
    sum: [f64; 6],
}

impl Run {
    fn start(i: usize, b: &Block) -> Self {
        let n = b.samples as u64;
        Self {
            first: i,
            last: i,
            n,
            sum: b.mean.map(|m| m * n as f64),
        }
    }

    fn mean(&self, i: usize) -> f64 {
        self.sum[i] / self.n as f64
    }

    fn add(&mut self, i: usize, b: &Block) {
        let n = b.samples as f64;
        for (s, m) in self.sum.iter_mut().zip(b.mean) {
            *s += m * n;
        }
        self.n += b.samples as u64;
        self.last = i;
    }
}

/// Find the plateaus of a log.
pub fn plateaus(log: &LogBlocks, o: &SegmentOptions) -> Detection {
    let threshold = thresholds(log, o);
    let sigma = threshold.map(f64::sqrt);
    let quiet = |b: &Block| (0..6).all(|i| b.var[i] as f64 <= threshold[i]);
    let mut out = Detection {
        plateaus: Vec::new(),
        threshold,
        short_runs: 0,
        transition_samples: 0,
    };
    let mut run: Option<Run> = None;
    let min_ns = (o.min_steady_s * 1e9) as u64;
    let trim_ns = (o.trim_s * 1e9) as u64;
    let close = |run: Run, out: &mut Detection| {
        let (a, b) = (&log.blocks[run.first], &log.blocks[run.last]);
        if b.last_ns - a.first_ns < min_ns {
            out.short_runs += 1;
            out.transition_samples += run.n;
            return;
        }
        let m = |i| run.mean(i);
        out.plateaus.push(Plateau {
            steady_ns: (a.first_ns, b.last_ns),
            range_ns: (a.first_ns + trim_ns, b.last_ns + 1 - trim_ns),
            samples: run.n,
            gyro_mean: Vector3::new(m(0), m(1), m(2)),
            accel_mean: Vector3::new(m(3), m(4), m(5)),
        });
    };
    for (i, b) in log.blocks.iter().enumerate() {
        if !quiet(b) {
            if let Some(r) = run.take() {
                close(r, &mut out);
            }
            out.transition_samples += b.samples as u64;
            continue;
        }
        match &mut run {
            Some(r) if (0..6).all(|k| (b.mean[k] - r.mean(k)).abs() <= sigma[k]) => r.add(i, b),
            _ => {
                if let Some(r) = run.take() {
                    close(r, &mut out);
                }
                run = Some(Run::start(i, b));
            }
        }
    }
    if let Some(r) = run.take() {
        close(r, &mut out);
    }
    out
}
