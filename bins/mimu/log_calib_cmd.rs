//! `mimu calibrate --log`: the test points found in a continuous raw log (or placed by
//! a segments file), calibrated; and `mimu simulate --log`: the paper's procedure as
//! one continuous log with its segments file.

use crate::{outputs, values};
use anyhow::{Context, Result};
use clap::Args;
use mimu::coeffs::Coefficients;
use mimu::estimate::free_accel::{self, FreeAccelEstimate, FreeAccelOptions};
use mimu::estimate::TriadEstimate;
use mimu::estimate::{calibrate_any, Accumulator, EstimateOptions, ThermalOptions};
use mimu::model::Imu;
use mimu::procedure::Procedure;
use mimu::raw_log::{sniff_path, FileKind};
use mimu::record::{RecordColumns, RecordWriter};
use mimu::segment::segments_file;
use mimu::segment::still::{read_free_log, FreeLog, RawLimits};
use mimu::segment::{self, log_time_s, AssignSummary, Segment, SegmentOptions};
use mimu::sensor::FullScale;
use mimu::simulate::continuous::{write_log_files, ContinuousConfig, ContinuousLog};
use mimu::simulate::truth::ImuTruth;
use mimu::units::STANDARD_GRAVITY_M_S2;
use std::fs::File;
use std::io::BufReader;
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

fn open(path: &Path) -> Result<BufReader<File>> {
    let f = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    Ok(BufReader::with_capacity(1 << 18, f))
}

/// `mimu calibrate --log LOG ...`.
pub fn calibrate_log(
    log: &Path,
    a: &LogArgs,
    options: &EstimateOptions,
    thermal: &ThermalOptions,
    output: &Path,
) -> Result<()> {
    let o = a.options();
    o.validate()?;
    if a.free {
        return calibrate_free(log, a, &o, options, output);
    }
    let (segments, source) = match &a.segments {
        Some(path) => {
            let lines =
                segments_file::read_path(path).with_context(|| format!("{}", path.display()))?;
            (
                segments_file::to_segments(&lines, o.whole_turns),
                format!("segments file {}", path.display()),
            )
        }
        None => {
            let mut procedure = match &a.procedure {
                Some(p) => Procedure::load(p)?,
                None => Procedure::paper(),
            };
            if let Some(r) = a.repeats {
                procedure.repeats = r;
            }
            procedure.validate()?;
            let blocks = segment::read_blocks(open(log)?, &o)
                .with_context(|| format!("{}", log.display()))?;
            let d = segment::segment_blocks(&blocks, &procedure, &o)
                .with_context(|| format!("{}: segmenting against the procedure", log.display()))?;
            println!(
                "{}: {} samples, {:.1} s; {} plateaus, {} samples in transitions, {} steady runs shorter than {} s",
                log.display(),
                blocks.samples,
                log_time_s(blocks.last_ns, blocks.first_ns),
                d.detection.plateaus.len(),
                d.detection.transition_samples,
                d.detection.short_runs,
                o.min_steady_s
            );
            if let Some(p) = &a.segments_out {
                let text = segments_file::write(
                    Vec::new(),
                    &[format!("segmentation of {}", log.display())],
                    &segments_file::lines_of(&d.segments),
                )?;
                mimu::atomic_file::write_atomic(p, &text)
                    .with_context(|| format!("cannot write {}", p.display()))?;
            }
            (d.segments, "detection".to_string())
        }
    };
    let temp_c = sniff_path(log).map_err(anyhow::Error::from)? == FileKind::RawLogTemp;
    let mut acc = Accumulator::new();
    let mut writer = match &a.points_out {
        Some(p) => {
            let file = mimu::atomic_file::AtomicFile::create(p)
                .with_context(|| format!("cannot write {}", p.display()))?;
            Some(file)
        }
        None => None,
    };
    let columns = RecordColumns {
        t_ns: true,
        temp_c,
        ..RecordColumns::NONE
    };
    let comments = [format!(
        "mimu {}: test points of {} ({source})",
        env!("CARGO_PKG_VERSION"),
        log.display()
    )];
    let summary = match &mut writer {
        Some(file) => {
            let mut w = RecordWriter::with_columns(file.writer(), &comments, columns)?;
            segment::assign_log(open(log)?, &segments, |row| -> Result<()> {
                acc.add(row)?;
                w.write_row(row)?;
                Ok(())
            })
        }
        None => segment::assign_log(open(log)?, &segments, |row| -> Result<()> {
            acc.add(row)?;
            Ok(())
        }),
    }
    .with_context(|| format!("{}", log.display()))?;
    if let (Some(file), Some(p)) = (writer, &a.points_out) {
        file.commit()
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    print!(
        "{}",
        summary_text(
            &segments,
            &summary,
            summary.first_ns,
            if a.segments.is_some() { 0.0 } else { o.trim_s }
        )
    );
    let points = acc.finish();
    let cal = calibrate_any(&points, options, thermal)
        .map_err(|e| with_log_flags(e.into(), a))
        .with_context(|| format!("{}", log.display()))?;
    print!("{}", cal.report());
    cal.coefficients()
        .write(output)
        .with_context(|| format!("cannot write {}", output.display()))?;
    if let Some(p) = &a.points_out {
        println!("\nwrote {}", p.display());
    }
    println!("\nwrote {}", output.display());
    Ok(())
}

/// A refusal of the estimate with what to do in this mode: a segments file without
/// a gyro reference (holds alone) needs `rotation` lines or --free; raw outputs that
/// look like counts need the full scales in counts (--raw-range only places the raw
/// zero for the matching).
fn with_log_flags(e: anyhow::Error, a: &LogArgs) -> anyhow::Error {
    use mimu::estimate::{EstimateError, ThermalError};
    let estimate = match e.downcast_ref::<ThermalError>() {
        Some(ThermalError::Estimate(x)) => x,
        _ => return e,
    };
    let inner = match estimate {
        EstimateError::Saturated { without, .. } => without.as_ref(),
        other => other,
    };
    let no_gyro_reference = matches!(
        inner,
        EstimateError::TooFewEquations {
            sensor: "gyro",
            have: 0,
            ..
        }
    );
    if let (true, Some(path)) = (no_gyro_reference, &a.segments) {
        let hint = format!(
            "the segments file {} places no rate pair and no turn: add `rotation` lines (the turn's window from rest to rest, its ref_rot_x,ref_rot_y,ref_rot_z in deg), or calibrate the log with --free instead (still intervals and transitions found in the log, no segments file)",
            path.display()
        );
        return e.context(hint);
    }
    if let EstimateError::Saturated {
        counts_level: Some(_),
        ..
    } = estimate
    {
        let hint = "with --log: --raw-range sets the raw zero of the matching only; the estimate's saturation check needs --gyro-full-scale and --accel-full-scale in counts (e.g. 65535 for 16-bit offset-binary), or use --free";
        return e.context(hint);
    }
    e
}

/// The segmentation table: per point its window, rows used, samples of its range left
/// out, turns.
fn summary_text(segments: &[Segment], s: &AssignSummary, first_ns: u64, trim_s: f64) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "\nsegmentation: {} points; {} of {} samples used, {} outside the points' windows",
        segments.len(),
        s.used.iter().sum::<u64>(),
        s.samples,
        s.unused
    );
    let _ = writeln!(
        t,
        "(rows: samples used; cut: samples of the point's steady range left out to make whole turns;\n {trim_s} s trimmed off each end of a plateau, and the transitions, are outside every range)"
    );
    let _ = writeln!(
        t,
        "{:<22} {:>8} {:>10} {:>10} {:>8} {:>8} {:>8}",
        "point", "kind", "from_s", "to_s", "rows", "cut", "turns"
    );
    let mut short = Vec::new();
    let mut empty = Vec::new();
    for ((seg, &used), &in_range) in segments.iter().zip(&s.used).zip(&s.in_range) {
        let _ = writeln!(
            t,
            "{:<22} {:>8} {:>10.3} {:>10.3} {:>8} {:>8} {:>8}",
            seg.point,
            seg.kind.name(),
            log_time_s(seg.window_ns.0, first_ns),
            log_time_s(seg.window_ns.1, first_ns),
            used,
            in_range.saturating_sub(used),
            seg.turns.map_or("-".to_string(), |n| n.to_string())
        );
        if seg.short_of_a_turn {
            short.push(seg.point.as_str());
        }
        if used == 0 {
            empty.push(seg.point.as_str());
        }
    }
    if !short.is_empty() {
        let _ = writeln!(
            t,
            "{} rate point(s) shorter than one table turn, averaged over the whole plateau (horizontal Earth rate not cancelled): {}",
            short.len(),
            short.join(", ")
        );
    }
    if !empty.is_empty() {
        let _ = writeln!(
            t,
            "{} point(s) with no sample in their window (left out): {}",
            empty.len(),
            empty.join(", ")
        );
    }
    t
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

/// `mimu simulate --log LOG`: `truth` and `procedure` as the caller loaded them.
pub fn simulate_log(
    log: &Path,
    a: &SimLogArgs,
    truth: &ImuTruth,
    procedure: &Procedure,
    latitude_deg: Option<f64>,
    seed: u64,
) -> Result<()> {
    let config = ContinuousConfig {
        sample_rate_hz: a.log_rate_hz,
        latitude_deg,
        heading_deg: a.heading_deg,
        hold_s: a.hold_s,
        table_rate_error_deg_s: a.table_rate_error_deg_s,
        ..ContinuousConfig::default()
    };
    let plan = ContinuousLog::plan(procedure, &config, seed).map_err(anyhow::Error::msg)?;
    let comments = vec![
        format!(
            "mimu {} simulated continuous log: {} points x {} repeats, seed {seed}, {} Hz, heading {} deg",
            env!("CARGO_PKG_VERSION"),
            procedure.points.len(),
            procedure.repeats,
            config.sample_rate_hz,
            config.heading_deg
        ),
        match latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg in the gyro outputs"),
            None => "no Earth rate".into(),
        },
    ];
    write_log_files(
        &plan,
        truth,
        seed,
        log,
        a.segments_out.as_deref(),
        &comments,
    )
    .with_context(|| format!("cannot write {}", log.display()))?;
    println!("wrote {} ({} samples)", log.display(), plan.samples());
    if let Some(s) = &a.segments_out {
        println!("wrote {} ({} segments)", s.display(), plan.segments().len());
    }
    Ok(())
}

/// The log's raw limits: `--raw-range`, else the symmetric full scale.
fn free_limits(a: &LogArgs, options: &EstimateOptions) -> RawLimits {
    match a.raw_range {
        Some((min, max)) => RawLimits::Interval { min, max },
        None => RawLimits::Symmetric(options.full_scale),
    }
}

/// Refuse a free log whose raw outputs look like counts under the default scales, or
/// whose still intervals were all left out as saturated, naming the flag to set.
fn check_counts(log: &FreeLog, a: &LogArgs, first_ns: u64) -> Result<()> {
    if let Some(s) = log.saturated.first() {
        if log.stills.len() <= log.saturated.len() {
            anyhow::bail!(
                "{} of {} still intervals were left out as saturated (the first at log time {:.3} s, sample {}: {} = {} at or beyond the full scale in raw units){}",
                log.saturated.len(),
                log.saturated.len() + log.stills.len(),
                log_time_s(s.t_ns, first_ns),
                s.sample + 1,
                s.output,
                s.value,
                if a.raw_range.is_none() {
                    ": raw outputs in counts need --raw-range (0:65535 for 16-bit offset-binary counts) or --gyro-full-scale and --accel-full-scale in counts"
                } else {
                    ""
                }
            );
        }
    }
    let zero = a.raw_range.map_or(0.0, |(lo, hi)| 0.5 * (lo + hi));
    let mut size: Vec<f64> = log
        .stills
        .iter()
        .map(|s| (s.accel_mean - nalgebra::Vector3::repeat(zero)).norm() / a.accel_raw_per_g)
        .collect();
    size.sort_by(f64::total_cmp);
    if let Some(&median) = size.get(size.len() / 2) {
        if median > 20.0 && a.gyro_raw_per_deg_s == 1.0 && a.accel_raw_per_g == 1.0 {
            anyhow::bail!(
                "the accelerometers read {median:.0} raw units at rest (median over the still intervals) under the default nominal scale of 1 raw unit per g: the raw outputs look like counts; give --gyro-raw-per-deg-s and --accel-raw-per-g (e.g. 81.92 and 8192 for ±400 °/s and ±4 g over 16 bits){}",
                if a.raw_range.is_none() { ", and --raw-range 0:65535 for offset-binary counts" } else { "" }
            );
        }
    }
    Ok(())
}

/// The gyro half of the free path (`estimate::free_gyro`): gravity's rotation between
/// consecutive still intervals, through the free accelerometer fit, starting from the
/// nominal scale `gyro_raw_per_deg_s` (raw units per °/s).
fn free_gyro_fit(
    samples: &mimu::segment::FreeSamples,
    stills: &[mimu::segment::StillInterval],
    accel: &mimu::model::DirectModel,
    gyro_raw_per_deg_s: f64,
) -> Result<TriadEstimate> {
    use mimu::estimate::free_gyro::{self, FreeGyroOptions};
    let opts = FreeGyroOptions {
        gyro_raw_per_deg_s,
        ..FreeGyroOptions::default()
    };
    Ok(free_gyro::estimate(samples, stills, accel, &opts)?)
}

/// The `[sensor]` full scale written for a free calibration, raw units. The run-time
/// check is symmetric (`|N| >= full scale`), so a raw interval `MIN:MAX` (counts) is
/// written as its larger magnitude: the top rail is flagged at run time, a count at
/// the bottom rail of offset-binary data is not (docs/calibration.md says so).
fn run_time_full_scale(a: &LogArgs, options: &EstimateOptions) -> FullScale {
    match a.raw_range {
        Some((min, max)) => {
            let m = min.abs().max(max.abs());
            FullScale {
                gyro: nalgebra::Vector3::repeat(m),
                accel: nalgebra::Vector3::repeat(m),
            }
        }
        None => options.full_scale,
    }
}

/// `mimu calibrate --log LOG --free`.
fn calibrate_free(
    log_path: &Path,
    a: &LogArgs,
    o: &SegmentOptions,
    options: &EstimateOptions,
    output: &Path,
) -> Result<()> {
    let log = read_free_log(open(log_path)?, o, free_limits(a, options))
        .with_context(|| format!("{}", log_path.display()))?;
    let first_ns = log.samples.t_ns.first().copied().unwrap_or(0);
    print!("{}", free_log_text(log_path, &log, o));
    check_counts(&log, a, first_ns)?;
    let accel_options = FreeAccelOptions {
        gravity_g: a.local_g.map_or(1.0, |g| g / STANDARD_GRAVITY_M_S2),
        ..FreeAccelOptions::default()
    };
    let accel = free_accel::estimate(&log.stills, &accel_options)
        .with_context(|| format!("{}", log_path.display()))?;
    print!("{}", free_accel_text(&accel));
    let gyro = free_gyro_fit(
        &log.samples,
        &log.stills,
        &accel.triad.direct,
        a.gyro_raw_per_deg_s,
    )
    .with_context(|| format!("{}", log_path.display()))?;
    print!("{}", free_gyro_text(&gyro, log.stills.len()));
    let coeffs = Coefficients {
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
        full_scale: Some(run_time_full_scale(a, options)).filter(FullScale::is_finite),
        thermal: Imu::default(),
        g_sensitivity: None,
        extra: toml::Table::new(),
    };
    coeffs
        .write(output)
        .with_context(|| format!("cannot write {}", output.display()))?;
    println!("\nwrote {}", output.display());
    Ok(())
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
