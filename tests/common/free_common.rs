//! What the free (handheld, no turntable) calibration tests share: a simulated
//! recording read into still intervals as `mimu calibrate --free` reads it, and the
//! noise a transition between two still intervals is expected to carry.

#![allow(dead_code)]

use mimu::segment::still::{self, FreeSamples, RawLimits, StillInterval};
use mimu::segment::{SegmentOptions, Segmenter};
use mimu::simulate::free_handheld::{CountsScale, FreeHandheldLog};
use mimu::simulate::thermal::ThermalTruth;

/// The samples (counts, the default 16-bit offset-binary scale) of `plan` simulated
/// on `unit` with `seed`, in memory, and their still intervals found with `o`.
pub fn free_record(
    plan: &FreeHandheldLog,
    unit: &ThermalTruth,
    seed: u64,
    o: &SegmentOptions,
) -> still::FreeLog {
    let scale = CountsScale::default();
    let mut seg = Segmenter::new(o.block_samples);
    let mut samples = FreeSamples {
        limits: RawLimits::Interval {
            min: scale.raw_range.0,
            max: scale.raw_range.1,
        },
        ..FreeSamples::default()
    };
    plan.run(unit, scale.raw_range, seed, |s| {
        seg.push(s);
        samples.push(s);
        Ok::<(), ()>(())
    })
    .unwrap();
    still::free_log(samples, &seg.finish(), o)
}

/// The transition from still interval `a` to the next one `b` (sample times `t_ns`):
/// its first sample (the last of `a`), the variance of the difference of both holds'
/// means for a per-sample variance `var_f`, and `Σ w_j²` (s²) of the trapezoid
/// weights `w_j` that integrate the gyro over the transition's steps.
pub fn transition_noise(
    t_ns: &[u64],
    a: &StillInterval,
    b: &StillInterval,
    var_f: f64,
) -> (usize, f64, f64) {
    let (first, last) = (a.end - 1, b.start);
    let dt = |j: usize| (t_ns[j + 1] - t_ns[j]) as f64 * 1e-9;
    let sum_w2: f64 = (first..=last)
        .map(|j| {
            let before = if j > first { dt(j - 1) } else { 0.0 };
            let after = if j < last { dt(j) } else { 0.0 };
            (0.5 * (before + after)).powi(2)
        })
        .sum();
    let means = var_f * (1.0 / a.samples() as f64 + 1.0 / b.samples() as f64);
    (first, means, sum_w2)
}
