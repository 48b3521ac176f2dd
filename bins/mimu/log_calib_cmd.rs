//! The flags of `mimu calibrate --log` (the test points found in a continuous raw log,
//! placed by a segments file, or a free recording) and of `mimu simulate --log`; the
//! work is `mimu::workflow::calibrate_log` and `mimu::workflow::simulate`.

use crate::{outputs, values};
use anyhow::Result;
use clap::Args;
use mimu::estimate::{EstimateOptions, ThermalOptions};
use mimu::segment::SegmentOptions;
use mimu::workflow::calibrate_log::{self, LogCalibrationConfig, LogPoints};
use std::path::{Path, PathBuf};

/// `mimu calibrate --log` flags.
#[derive(Args)]
pub struct LogArgs {
    /// Instead of a record: a continuous raw log (docs/formats.md §6); its test points
    /// are found (steady intervals matched in order to --procedure) or placed by
    /// --segments.
    #[arg(long, value_name = "LOG", conflicts_with_all = ["record", "warm_up"])]
    pub log: Option<PathBuf>,
    /// With --log: the procedure that was run (TOML) [default: the paper's schedule].
    #[arg(
        long,
        value_name = "TOML",
        requires = "log",
        conflicts_with = "segments"
    )]
    pub procedure: Option<PathBuf>,
    /// With --log: repeats of the procedure in the log [default: the procedure's].
    #[arg(long, value_name = "N", requires = "log", conflicts_with = "segments",
          value_parser = values::count_at_least_1)]
    pub repeats: Option<usize>,
    /// With --log: a segments file (CSV: start_ns,end_ns,point,kind,ref_w*,ref_f*)
    /// placing each point and giving its measured reference, instead of detection.
    #[arg(long, value_name = "CSV", requires = "log")]
    pub segments: Option<PathBuf>,
    /// With --log: also write the points' rows as a turntable record (§1, with t_ns)
    /// to inspect or edit; `mimu calibrate PTS.csv` gives the same coefficients.
    #[arg(long, value_name = "CSV", requires = "log", value_parser = outputs::output_file)]
    pub points_out: Option<PathBuf>,
    /// With --log: also write the detected segmentation as a segments file.
    #[arg(long, value_name = "CSV", requires = "log", conflicts_with = "segments",
          value_parser = outputs::output_file)]
    pub segments_out: Option<PathBuf>,
    /// With --log: average rate points over their whole trimmed plateau instead of a
    /// whole number of table turns (the horizontal Earth rate then does not cancel).
    #[arg(long, requires = "log")]
    pub fixed_window: bool,
    /// With --log: nominal gyro scale, raw units per °/s (e.g. 16.4 for counts), for
    /// the thresholds and the rate matching.
    #[arg(long, value_name = "RAW", default_value_t = 1.0, value_parser = values::positive_f64)]
    pub gyro_raw_per_deg_s: f64,
    /// With --log: nominal accelerometer scale, raw units per g (e.g. 4096 for counts).
    #[arg(long, value_name = "RAW", default_value_t = 1.0, value_parser = values::positive_f64)]
    pub accel_raw_per_g: f64,
    /// With --log: shortest steady interval that is a test point, s.
    #[arg(long, value_name = "S", default_value_t = 1.0, value_parser = values::positive_f64)]
    pub min_steady_s: f64,
    /// With --log: cut off each end of a steady interval, s (less than half of
    /// --min-steady-s).
    #[arg(long, value_name = "S", default_value_t = 0.25, value_parser = values::non_negative_f64)]
    pub trim_s: f64,
    /// With --log: relative tolerance of a plateau's rate against the procedure's
    /// (plus 1 °/s).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.05,
          value_parser = values::non_negative_f64)]
    pub rate_tolerance: f64,
    /// With --log: a free recording (no procedure, no known orientation or angle):
    /// still intervals found by variance, the accelerometers from |K N + b| = g at
    /// every still interval, the gyros from gravity's rotation between them
    /// (docs/calibration.md, "A free recording").
    #[arg(long, requires = "log",
          conflicts_with_all = ["procedure", "repeats", "segments", "segments_out", "points_out", "fixed_window"])]
    pub free: bool,
    /// With --log: the raw full-scale interval of every output, MIN:MAX (offset-binary
    /// 16-bit counts: 0:65535). Samples at either end are saturated; its midpoint is
    /// the raw zero removed before matching.
    #[arg(long, value_name = "MIN:MAX", requires = "log", value_parser = raw_range)]
    pub raw_range: Option<(f64, f64)>,
    /// With --free: local gravity, m/s² [default: g₀ = 9.80665].
    #[arg(long, value_name = "M_S2", requires = "free", value_parser = values::positive_f64)]
    pub local_g: Option<f64>,
}

/// `MIN:MAX`, two finite numbers with MIN < MAX.
fn raw_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: give MIN:MAX, e.g. 0:65535"))?;
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{t}` in `{s}` is not a finite number"))
    };
    let (lo, hi) = (num(a)?, num(b)?);
    if lo >= hi {
        return Err(format!("`{s}`: MIN must be less than MAX"));
    }
    Ok((lo, hi))
}

impl LogArgs {
    /// How the flags place the test points (clap keeps --free, --segments and the
    /// detection's flags apart).
    fn points(&self) -> LogPoints {
        if self.free {
            return LogPoints::Free {
                local_g_m_s2: self.local_g,
            };
        }
        match &self.segments {
            Some(path) => LogPoints::Segments(path.clone()),
            None => LogPoints::Detect {
                procedure: self.procedure.clone(),
                repeats: self.repeats,
                segments_out: self.segments_out.clone(),
            },
        }
    }

    fn options(&self) -> SegmentOptions {
        SegmentOptions {
            gyro_raw_per_deg_s: self.gyro_raw_per_deg_s,
            accel_raw_per_g: self.accel_raw_per_g,
            min_steady_s: self.min_steady_s,
            trim_s: self.trim_s,
            rate_rel_tolerance: self.rate_tolerance,
            whole_turns: !self.fixed_window,
            raw_midpoint: self.raw_range.map_or(0.0, |(a, b)| 0.5 * (a + b)),
            ..SegmentOptions::default()
        }
    }
}

/// `mimu calibrate --log LOG ...`.
pub fn calibrate_log(
    log: &Path,
    args: &LogArgs,
    estimate: &EstimateOptions,
    thermal: &ThermalOptions,
    output: &Path,
) -> Result<()> {
    let config = LogCalibrationConfig {
        log: log.to_path_buf(),
        points: args.points(),
        points_out: args.points_out.clone(),
        segment: args.options(),
        raw_range: args.raw_range,
        estimate: *estimate,
        thermal: *thermal,
        output: output.to_path_buf(),
    };
    calibrate_log::run(&config, &mut std::io::stdout().lock())?;
    Ok(())
}

/// `mimu simulate --log` flags.
#[derive(Args)]
pub struct SimLogArgs {
    /// Instead of a record: write the procedure as one continuous raw log (§6) with
    /// the table's motion between the points.
    #[arg(long, value_name = "LOG", value_parser = outputs::output_file,
          conflicts_with_all = ["output", "thermal", "warm_up", "verification"])]
    pub log: Option<PathBuf>,
    /// With --log: also write its segments file (each point's plateau, the encoder's
    /// measured rates).
    #[arg(long, value_name = "CSV", requires = "log", value_parser = outputs::output_file)]
    pub segments_out: Option<PathBuf>,
    /// With --log: sample rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 1000.0, value_parser = values::positive_f64)]
    pub log_rate_hz: f64,
    /// With --log: the set-up's heading about the vertical, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 30.0, value_parser = values::finite_f64,
          allow_negative_numbers = true)]
    pub heading_deg: f64,
    /// With --log: plateau of a point at rest (and shortest of a rate point), s.
    #[arg(long, value_name = "S", default_value_t = 3.0, value_parser = values::positive_f64)]
    pub hold_s: f64,
    /// With --log: 1σ offset of the table's true rate from the commanded one, °/s.
    #[arg(long, value_name = "DEG_S", default_value_t = 0.02, value_parser = values::non_negative_f64)]
    pub table_rate_error_deg_s: f64,
}
