//! The procedure-free view of a continuous raw log (docs/calibration.md, "A free
//! recording"): every sample kept in memory ([`FreeSamples`]) and the still intervals
//! found in it by variance ([`StillInterval`]), at any orientation and any zero-rate
//! offset — what the free accelerometer fit (`estimate::free_accel`) and the free gyro
//! fit (`estimate::free_gyro`, gravity's rotation between consecutive still
//! intervals) take.
//!
//! A still interval is a [`Plateau`] of the plateau detection (each output's
//! block variance under its threshold, block means within the threshold's σ of the
//! run's mean), trimmed at both ends by [`SegmentOptions::trim_s`]; its mean and
//! per-sample variance are then computed exactly from the samples in its trimmed
//! range. Detection looks at variances and at the drift of the means, never at a
//! value near zero, so a gyro offset of any size (offset-binary counts, 32768 at
//! rest) does not matter.

use super::detect::{self, Detection, Plateau};
use super::{LogBlocks, SegmentError, SegmentOptions};
use crate::raw_log::RawSample;
use crate::record::ReadOptions;
use crate::sensor::FullScale;
use nalgebra::Vector3;

/// Where a raw output saturates, raw units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RawLimits {
    /// Every output's raw full-scale interval `[min, max]` (offset-binary 16-bit
    /// counts: `0..=65535`, midpoint 32768): a value at or beyond either end is
    /// saturated.
    Interval {
        /// Lowest raw value the unit can output.
        min: f64,
        /// Highest raw value.
        max: f64,
    },
    /// Symmetric full scale per axis: `|N_i| ≥ full scale_i` is saturated.
    Symmetric(FullScale),
}

impl Default for RawLimits {
    /// No limit.
    fn default() -> Self {
        Self::Symmetric(FullScale::unlimited())
    }
}

impl RawLimits {
    /// Whether raw gyro `g` or accelerometer `a` output reaches the limit; the first
    /// output that does (0–2 gyro x–z, 3–5 accel x–z) and its value.
    pub fn saturated(&self, g: &[f64; 3], a: &[f64; 3]) -> Option<(usize, f64)> {
        let out = |i: usize| if i < 3 { g[i] } else { a[i - 3] };
        (0..6).map(|i| (i, out(i))).find(|&(i, v)| match self {
            Self::Interval { min, max } => v <= *min || v >= *max,
            Self::Symmetric(fs) => {
                let limit = if i < 3 { fs.gyro[i] } else { fs.accel[i - 3] };
                v.abs() >= limit
            }
        })
    }

    /// The midpoint of an interval (the raw zero of offset-binary counts), else 0.
    pub fn midpoint(&self) -> f64 {
        match self {
            Self::Interval { min, max } => 0.5 * (min + max),
            Self::Symmetric(_) => 0.0,
        }
    }
}

/// Every sample of a raw log, as arrays (structure of arrays), in log order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FreeSamples {
    /// Sample times, ns (the log's time base, strictly increasing).
    pub t_ns: Vec<u64>,
    /// Raw gyro outputs x, y, z, sensor units (raw units, e.g. counts).
    pub gyro: Vec<[f64; 3]>,
    /// Raw accelerometer outputs x, y, z, sensor units.
    pub accel: Vec<[f64; 3]>,
    /// The sensor's temperature, °C, one per sample, when the log has `temp_c`.
    pub temp_c: Option<Vec<f64>>,
    /// Where the raw outputs saturate ([`FreeSamples::is_saturated`]).
    pub limits: RawLimits,
}

impl FreeSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// Append one sample (in log order).
    pub fn push(&mut self, s: &RawSample) {
        if self.t_ns.is_empty() {
            self.temp_c = s.temp_c.map(|_| Vec::new());
        }
        self.t_ns.push(s.t_ns);
        self.gyro.push(s.gyro_raw);
        self.accel.push(s.accel_raw);
        if let Some(t) = &mut self.temp_c {
            t.push(s.temp_c.unwrap_or(f64::NAN));
        }
    }

    /// Whether sample `i` has an output at its raw limit (a saturated sample: a gyro
    /// integration through it is wrong).
    pub fn is_saturated(&self, i: usize) -> bool {
        self.limits
            .saturated(&self.gyro[i], &self.accel[i])
            .is_some()
    }

    /// Index of the first sample at or after `t_ns`.
    pub fn index_at(&self, t_ns: u64) -> usize {
        self.t_ns.partition_point(|&t| t < t_ns)
    }
}

/// One still interval of a [`FreeSamples`]: the sample index range and the raw
/// outputs' statistics over it.
#[derive(Debug, Clone, PartialEq)]
pub struct StillInterval {
    /// First sample (index into [`FreeSamples`]).
    pub start: usize,
    /// One past the last sample: the interval is `[start, end)`.
    pub end: usize,
    /// Mean raw gyro output, sensor units.
    pub gyro_mean: Vector3<f64>,
    /// Mean raw accelerometer output, sensor units.
    pub accel_mean: Vector3<f64>,
    /// Per-sample variance of each raw gyro output (n − 1 denominator), units².
    pub gyro_var: Vector3<f64>,
    /// Per-sample variance of each raw accelerometer output, units².
    pub accel_var: Vector3<f64>,
}

impl StillInterval {
    /// Samples in the interval.
    pub fn samples(&self) -> usize {
        self.end - self.start
    }

    /// The statistics of samples `[start, end)` (at least one).
    pub fn of(s: &FreeSamples, start: usize, end: usize) -> Self {
        let (gyro_mean, gyro_var) = mean_var(&s.gyro[start..end]);
        let (accel_mean, accel_var) = mean_var(&s.accel[start..end]);
        Self {
            start,
            end,
            gyro_mean,
            accel_mean,
            gyro_var,
            accel_var,
        }
    }
}

/// Mean and per-sample variance (n − 1; 0 for one sample), shifted by the first
/// value so that a large offset does not cancel the variance.
fn mean_var(x: &[[f64; 3]]) -> (Vector3<f64>, Vector3<f64>) {
    let n = x.len().max(1) as f64;
    let shift = x.first().copied().unwrap_or([0.0; 3]);
    let (mut sum, mut sq) = ([0.0; 3], [0.0; 3]);
    for v in x {
        for i in 0..3 {
            let d = v[i] - shift[i];
            sum[i] += d;
            sq[i] += d * d;
        }
    }
    let mean = Vector3::from_fn(|i, _| shift[i] + sum[i] / n);
    let var = Vector3::from_fn(|i, _| {
        let m = sum[i] / n;
        if n > 1.0 {
            ((sq[i] - n * m * m) / (n - 1.0)).max(0.0)
        } else {
            0.0
        }
    });
    (mean, var)
}

/// A still interval left out because one of its samples is saturated.
#[derive(Debug, Clone, PartialEq)]
pub struct SaturatedStill {
    /// The first saturated sample (index into [`FreeSamples`]).
    pub sample: usize,
    /// Its time, ns.
    pub t_ns: u64,
    /// The output (`gx`, `gy`, `gz`, `ax`, `ay`, `az`).
    pub output: &'static str,
    /// Its raw value.
    pub value: f64,
}

/// The raw log's output column names, gyro then accelerometer.
pub const OUTPUTS: [&str; 6] = ["gx", "gy", "gz", "ax", "ay", "az"];

/// A free recording read: its samples, the detection and the still intervals (in log
/// order).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeLog {
    /// Every sample.
    pub samples: FreeSamples,
    /// The detection (plateaus, thresholds, transition counts).
    pub detection: Detection,
    /// One still interval per plateau with at least two samples in its trimmed range
    /// and no saturated sample.
    pub stills: Vec<StillInterval>,
    /// Plateaus left out as saturated (a still interval is never saturated).
    pub saturated: Vec<SaturatedStill>,
}

/// The still intervals of `samples` from `plateaus` (those with at least two samples
/// in their trimmed range), and those left out as saturated.
pub fn still_intervals(
    samples: &FreeSamples,
    plateaus: &[Plateau],
) -> (Vec<StillInterval>, Vec<SaturatedStill>) {
    let (mut stills, mut saturated) = (Vec::new(), Vec::new());
    for p in plateaus {
        let (a, b) = (
            samples.index_at(p.range_ns.0),
            samples.index_at(p.range_ns.1),
        );
        if b < a + 2 {
            continue;
        }
        let hit = (a..b).find_map(|i| {
            let (g, x) = (&samples.gyro[i], &samples.accel[i]);
            samples.limits.saturated(g, x).map(|(k, v)| (i, k, v))
        });
        match hit {
            Some((i, k, value)) => saturated.push(SaturatedStill {
                sample: i,
                t_ns: samples.t_ns[i],
                output: OUTPUTS[k],
                value,
            }),
            None => stills.push(StillInterval::of(samples, a, b)),
        }
    }
    (stills, saturated)
}

/// Read a raw log (§6) into memory, detect its steady intervals (by variance only)
/// and return them as still intervals; `limits` says where the outputs saturate.
pub fn read_free_log<R: std::io::BufRead + Send>(
    reader: R,
    o: &SegmentOptions,
    limits: RawLimits,
) -> Result<FreeLog, SegmentError> {
    o.validate()?;
    let mut seg = super::Segmenter::new(o.block_samples);
    let mut samples = FreeSamples {
        limits,
        ..FreeSamples::default()
    };
    crate::raw_log::for_each_chunk(reader, ReadOptions::default(), 0, |chunk| {
        seg.push_chunk(chunk);
        for s in chunk {
            samples.push(s);
        }
        Ok::<(), SegmentError>(())
    })?;
    let blocks: LogBlocks = seg.finish();
    Ok(free_log(samples, &blocks, o))
}

/// The detection and still intervals of samples already in memory (`blocks` their
/// block summaries).
pub fn free_log(samples: FreeSamples, blocks: &LogBlocks, o: &SegmentOptions) -> FreeLog {
    let detection = detect::plateaus(blocks, o);
    let (stills, saturated) = still_intervals(&samples, &detection.plateaus);
    FreeLog {
        samples,
        detection,
        stills,
        saturated,
    }
}
