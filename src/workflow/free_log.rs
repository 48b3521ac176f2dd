//! Calibrate a free recording (`mimu calibrate --log LOG --free`): no procedure, no
//! known orientation or angle. Still intervals are found by variance; the
//! accelerometers from |K N + b| = g at every still interval, the gyros from
//! gravity's rotation between them (docs/calibration.md, "A free recording").

use super::calibrate_log::{LogCalibration, LogCalibrationConfig};
use super::error::{open, Result, StepContext, WorkflowError};
use crate::coeffs::Coefficients;
use crate::estimate::free_accel::{self, FreeAccelEstimate, FreeAccelOptions};
use crate::estimate::TriadEstimate;
use crate::model::Imu;
use crate::segment::still::{read_free_log, FreeLog, RawLimits};
use crate::segment::{log_time_s, SegmentOptions};
use crate::sensor::FullScale;
use crate::units::STANDARD_GRAVITY_M_S2;
use std::io::Write;
use std::path::Path;

/// Calibrate the free log of `config` (local gravity `local_g_m_s2`, m/s², or g₀).
pub(super) fn run(
    config: &LogCalibrationConfig,
    local_g_m_s2: Option<f64>,
    out: &mut dyn Write,
) -> Result<LogCalibration> {
    let (path, o) = (&config.log, &config.segment);
    let log = read_free_log(open(path)?, o, free_limits(config)).input(path.display())?;
    let first_ns = log.samples.t_ns.first().copied().unwrap_or(0);
    write!(out, "{}", free_log_text(path, &log, o))?;
    check_counts(&log, config, first_ns)?;
    let accel_options = FreeAccelOptions {
        gravity_g: local_g_m_s2.map_or(1.0, |g| g / STANDARD_GRAVITY_M_S2),
        ..FreeAccelOptions::default()
    };
    let accel = free_accel::estimate(&log.stills, &accel_options).input(path.display())?;
    write!(out, "{}", free_accel_text(&accel))?;
    let gyro =
        free_gyro_fit(&log, &accel.triad.direct, o.gyro_raw_per_deg_s).input(path.display())?;
    write!(out, "{}", free_gyro_text(&gyro, log.stills.len()))?;
    let coefficients = Coefficients {
        direct: Imu {
            gyro: gyro.direct,
            accel: accel.triad.direct,
        },
        traditional: Imu {
            gyro: gyro.traditional,
            accel: accel.triad.traditional,
        },
        sigma: Some(Imu {
            gyro: gyro.sigma,
            accel: accel.triad.sigma,
        }),
        full_scale: Some(run_time_full_scale(config)).filter(FullScale::is_finite),
        thermal: Imu::default(),
        g_sensitivity: None,
        extra: toml::Table::new(),
    };
    coefficients.write(&config.output).writing(&config.output)?;
    writeln!(out, "\nwrote {}", config.output.display())?;
    Ok(LogCalibration {
        coefficients,
        segments: Vec::new(),
        written: vec![config.output.clone()],
    })
}

/// The log's raw limits: the raw range, else the symmetric full scale.
fn free_limits(config: &LogCalibrationConfig) -> RawLimits {
    match config.raw_range {
        Some((min, max)) => RawLimits::Interval { min, max },
        None => RawLimits::Symmetric(config.estimate.full_scale),
    }
}

/// Refuse a free log whose still intervals were all left out as saturated, or whose
/// raw outputs look like counts under the default scales, naming the flag to set.
fn check_counts(log: &FreeLog, config: &LogCalibrationConfig, first_ns: u64) -> Result<()> {
    let no_range = config.raw_range.is_none();
    if let Some(s) = log.saturated.first() {
        if log.stills.len() <= log.saturated.len() {
            return Err(WorkflowError::AllStillsSaturated {
                saturated: log.saturated.len(),
                stills: log.saturated.len() + log.stills.len(),
                time_s: log_time_s(s.t_ns, first_ns),
                sample: s.sample + 1,
                output: s.output.to_string(),
                value: s.value,
                range_missing: no_range,
            });
        }
    }
    let o = &config.segment;
    let zero = config.raw_range.map_or(0.0, |(lo, hi)| 0.5 * (lo + hi));
    let mut size: Vec<f64> = log
        .stills
        .iter()
        .map(|s| (s.accel_mean - nalgebra::Vector3::repeat(zero)).norm() / o.accel_raw_per_g)
        .collect();
    size.sort_by(f64::total_cmp);
    match size.get(size.len() / 2) {
        Some(&median)
            if median > 20.0 && o.gyro_raw_per_deg_s == 1.0 && o.accel_raw_per_g == 1.0 =>
        {
            Err(WorkflowError::LooksLikeCounts {
                median,
                range_missing: no_range,
            })
        }
        _ => Ok(()),
    }
}

/// The gyro half of the free path (`estimate::free_gyro`): gravity's rotation between
/// consecutive still intervals, through the free accelerometer fit, starting from the
/// nominal scale `gyro_raw_per_deg_s` (raw units per °/s).
fn free_gyro_fit(
    log: &FreeLog,
    accel: &crate::model::DirectModel,
    gyro_raw_per_deg_s: f64,
) -> std::result::Result<TriadEstimate, crate::estimate::EstimateError> {
    use crate::estimate::free_gyro::{self, FreeGyroOptions};
    let opts = FreeGyroOptions {
        gyro_raw_per_deg_s,
        ..FreeGyroOptions::default()
    };
    free_gyro::estimate(&log.samples, &log.stills, accel, &opts)
}

/// The `[sensor]` full scale written for a free calibration, raw units. The run-time
/// check is symmetric (`|N| >= full scale`), so a raw interval `MIN:MAX` (counts) is
/// written as its larger magnitude: the top rail is flagged at run time, a count at
/// the bottom rail of offset-binary data is not (docs/calibration.md says so).
fn run_time_full_scale(config: &LogCalibrationConfig) -> FullScale {
    match config.raw_range {
        Some((min, max)) => {
            let m = min.abs().max(max.abs());
            FullScale {
                gyro: nalgebra::Vector3::repeat(m),
                accel: nalgebra::Vector3::repeat(m),
            }
        }
        None => config.estimate.full_scale,
    }
}

/// What the free path found in the log: samples, still intervals, the first saturated
/// plateaus (named by log time, sample and output).
fn free_log_text(log_path: &Path, log: &FreeLog, o: &SegmentOptions) -> String {
    use std::fmt::Write;
    let first_ns = log.samples.t_ns.first().copied().unwrap_or(0);
    let last_ns = log.samples.t_ns.last().copied().unwrap_or(0);
    let mut s = format!(
        "{}: {} samples, {:.1} s; {} still intervals, {} samples in transitions, {} steady runs shorter than {} s, {} left out as saturated\n",
        log_path.display(),
        log.samples.len(),
        log_time_s(last_ns, first_ns),
        log.stills.len(),
        log.detection.transition_samples,
        log.detection.short_runs,
        o.min_steady_s,
        log.saturated.len()
    );
    for x in log.saturated.iter().take(8) {
        let _ = writeln!(
            s,
            "  saturated: log time {:.3} s, sample {}: {} = {}",
            log_time_s(x.t_ns, first_ns),
            x.sample + 1,
            x.output,
            x.value
        );
    }
    s
}
/// The free gyro fit as text: the direct model with σ, the gravity direction's miss
/// after the transitions, and every transition left out as saturated (named).
fn free_gyro_text(t: &TriadEstimate, stills: usize) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let f = &t.direct_fit;
    let _ = writeln!(
        s,
        "\ngyros (free: gravity's rotation over {} transitions between {stills} still intervals, bias from the still intervals; body frame of the accelerometers above):",
        t.points_used.saturating_sub(stills)
    );
    for r in 0..3 {
        let _ = writeln!(
            s,
            "  K[{r}] = [{:+.7e} ± {:.1e}, {:+.7e} ± {:.1e}, {:+.7e} ± {:.1e}] deg/s/raw   b[{r}] = {:+.5} ± {:.1e} deg/s",
            t.direct.k[(r, 0)], t.sigma.k[(r, 0)], t.direct.k[(r, 1)], t.sigma.k[(r, 1)],
            t.direct.k[(r, 2)], t.sigma.k[(r, 2)], t.direct.bias[r], t.sigma.bias[r]
        );
    }
    let _ = writeln!(
        s,
        "  gravity direction after a transition: rms ({:.5}, {:.5}, {:.5}) deg (body x, y, z), worst {:.5} deg at {}; condition {:.1}",
        f.residual_rms[0], f.residual_rms[1], f.residual_rms[2], f.worst_residual, f.worst_label, f.condition
    );
    for why in &t.saturated {
        let _ = writeln!(s, "  left out as saturated: {why}");
    }
    s
}

/// The free accelerometer fit as text.
fn free_accel_text(e: &FreeAccelEstimate) -> String {
    use std::fmt::Write;
    let t = &e.triad;
    let mut s = String::new();
    let rms = t.direct_fit.residual_rms[0];
    let expected = (e.expected_sigma_g.iter().map(|v| v * v).sum::<f64>()
        / e.expected_sigma_g.len().max(1) as f64)
        .sqrt();
    let _ = writeln!(
        s,
        "\naccelerometers (free: |K N + b| = g at {} still intervals, {} distinct orientations; K lower-triangular: body x along accel x, y in the accel x-y plane):",
        t.points_used, e.distinct_orientations
    );
    for r in 0..3 {
        let _ = writeln!(
            s,
            "  K[{r}] = [{:+.7e} ± {:.1e}, {:+.7e} ± {:.1e}, {:+.7e} ± {:.1e}] g/raw   b[{r}] = {:+.6} ± {:.1e} g",
            t.direct.k[(r, 0)], t.sigma.k[(r, 0)], t.direct.k[(r, 1)], t.sigma.k[(r, 1)],
            t.direct.k[(r, 2)], t.sigma.k[(r, 2)], t.direct.bias[r], t.sigma.bias[r]
        );
    }
    let _ = writeln!(
        s,
        "  |f| − g at the holds: rms {:.3} mg (the samples' noise allows {:.3} mg per hold), worst {:.3} mg at {}; variance factor {:.2}; condition {:.1}; {} iterations",
        rms * 1e3,
        expected * 1e3,
        t.direct_fit.worst_residual * 1e3,
        t.direct_fit.worst_label,
        e.variance_factor,
        t.direct_fit.condition,
        e.iterations
    );
    s
}
