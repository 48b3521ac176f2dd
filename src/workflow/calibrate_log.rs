//! Calibrate from a continuous raw log (`mimu calibrate --log`): the test points found
//! in the log (steady intervals matched in order to a procedure) or placed by a
//! segments file, their rows accumulated into point means, both models estimated and
//! the coefficient file written. A free recording (no procedure) goes to
//! the free fits (`free_log`).

use super::error::{open, Result, StepContext, WorkflowError};
use crate::atomic_file::{write_atomic, AtomicFile};
use crate::coeffs::Coefficients;
use crate::estimate::{calibrate_any, Accumulator, EstimateOptions, PointMean, ThermalOptions};
use crate::procedure::Procedure;
use crate::raw_log::{sniff_path, FileKind};
use crate::record::{RecordColumns, RecordWriter};
use crate::segment::{self, log_time_s, segments_file, AssignSummary, Segment, SegmentOptions};
use std::io::Write;
use std::path::PathBuf;

/// How the log's test points are placed.
#[derive(Clone, Debug)]
pub enum LogPoints {
    /// Steady intervals detected and matched in order to a procedure's points.
    Detect {
        /// The procedure run (TOML) [`None`: the paper's schedule].
        procedure: Option<PathBuf>,
        /// Repeats of the procedure in the log [`None`: the procedure's].
        repeats: Option<usize>,
        /// Also write the detected segmentation as a segments file.
        segments_out: Option<PathBuf>,
    },
    /// Placed by a segments file (docs/formats.md), with its measured references.
    Segments(PathBuf),
    /// A free recording: still intervals found by variance, no procedure.
    Free {
        /// Local gravity, m/s² [`None`: g₀ = 9.80665].
        local_g_m_s2: Option<f64>,
    },
}

/// What `mimu calibrate --log` was asked.
#[derive(Clone, Debug)]
pub struct LogCalibrationConfig {
    /// The continuous raw log (docs/formats.md §6).
    pub log: PathBuf,
    /// How its test points are placed.
    pub points: LogPoints,
    /// Also write the points' rows as a turntable record (not with [`LogPoints::Free`]).
    pub points_out: Option<PathBuf>,
    /// Thresholds and nominal scales of the segmentation.
    pub segment: SegmentOptions,
    /// The raw full-scale interval of every output, `(min, max)` raw units
    /// (`--raw-range`; its midpoint is already `segment.raw_midpoint`).
    pub raw_range: Option<(f64, f64)>,
    /// The estimator's options.
    pub estimate: EstimateOptions,
    /// The options of a calibration over temperature.
    pub thermal: ThermalOptions,
    /// The coefficient file to write (TOML, docs/formats.md §2).
    pub output: PathBuf,
}

/// What a log calibration found and wrote.
#[derive(Clone, Debug)]
pub struct LogCalibration {
    /// The coefficients written to the output file.
    pub coefficients: Coefficients,
    /// The test points placed in the log, in log order (empty for a free recording).
    pub segments: Vec<Segment>,
    /// Files written, in the order written (the points record, then the coefficients).
    pub written: Vec<PathBuf>,
}

/// Calibrate from the log of `config`; the report goes to `out` as the work proceeds
/// (the segmentation, the estimate, the files written).
pub fn run(config: &LogCalibrationConfig, out: &mut dyn Write) -> Result<LogCalibration> {
    config.segment.validate().step()?;
    let (segments, source) = match &config.points {
        LogPoints::Free { local_g_m_s2 } => {
            return super::free_log::run(config, *local_g_m_s2, out);
        }
        LogPoints::Segments(path) => {
            let lines = segments_file::read_path(path).input(path.display())?;
            let whole_turns = config.segment.whole_turns;
            let source = format!("segments file {}", path.display());
            (segments_file::to_segments(&lines, whole_turns), source)
        }
        LogPoints::Detect { .. } => (detect(config, out)?, "detection".to_string()),
    };
    let (points, summary) = assign_points(config, &segments, &source)?;
    let trim_s = match config.points {
        LogPoints::Segments(_) => 0.0,
        _ => config.segment.trim_s,
    };
    write!(out, "{}", summary_text(&segments, &summary, trim_s))?;
    let log = config.log.display();
    let cal = calibrate_any(&points, &config.estimate, &config.thermal)
        .map_err(|e| with_log_flags(e, config))
        .input(log)?;
    write!(out, "{}", cal.report())?;
    let coefficients = cal.coefficients();
    coefficients.write(&config.output).writing(&config.output)?;
    let mut written: Vec<PathBuf> = config.points_out.iter().cloned().collect();
    written.push(config.output.clone());
    for p in &written {
        writeln!(out, "\nwrote {}", p.display())?;
    }
    Ok(LogCalibration {
        coefficients,
        segments,
        written,
    })
}

/// The points of the procedure found in the log: its segments, after one line of
/// what the detection saw; the segmentation also written if asked.
fn detect(config: &LogCalibrationConfig, out: &mut dyn Write) -> Result<Vec<Segment>> {
    let LogPoints::Detect {
        procedure,
        repeats,
        segments_out,
    } = &config.points
    else {
        unreachable!("detect is called for LogPoints::Detect only");
    };
    let mut procedure = match procedure {
        Some(p) => Procedure::load(p).step()?,
        None => Procedure::paper(),
    };
    if let Some(r) = repeats {
        procedure.repeats = *r;
    }
    procedure.validate().step()?;
    let (log, o) = (&config.log, &config.segment);
    let blocks = segment::read_blocks(open(log)?, o).input(log.display())?;
    let d = segment::segment_blocks(&blocks, &procedure, o).input(format_args!(
        "{}: segmenting against the procedure",
        log.display()
    ))?;
    writeln!(
        out,
        "{}: {} samples, {:.1} s; {} plateaus, {} samples in transitions, {} steady runs shorter than {} s",
        log.display(),
        blocks.samples,
        log_time_s(blocks.last_ns, blocks.first_ns),
        d.detection.plateaus.len(),
        d.detection.transition_samples,
        d.detection.short_runs,
        o.min_steady_s
    )?;
    if let Some(p) = segments_out {
        let comments = [format!("segmentation of {}", log.display())];
        let lines = segments_file::lines_of(&d.segments);
        let text = segments_file::write(Vec::new(), &comments, &lines).step()?;
        write_atomic(p, &text).writing(p)?;
    }
    Ok(d.segments)
}

/// What a row's sink returns: the accumulator's or the points writer's error.
type RowResult = std::result::Result<(), super::BoxError>;

/// The log's rows inside the segments' windows, accumulated into point means (and
/// written as a turntable record if asked).
fn assign_points(
    config: &LogCalibrationConfig,
    segments: &[Segment],
    source: &str,
) -> Result<(Vec<PointMean>, AssignSummary)> {
    let log = &config.log;
    let temp_c = sniff_path(log).step()? == FileKind::RawLogTemp;
    let mut acc = Accumulator::new();
    let summary = match &config.points_out {
        Some(p) => {
            let mut file = AtomicFile::create(p).writing(p)?;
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
            let summary = {
                let mut w = RecordWriter::with_columns(file.writer(), &comments, columns).step()?;
                segment::assign_log(open(log)?, segments, |row| -> RowResult {
                    acc.add(row)?;
                    w.write_row(row)?;
                    Ok(())
                })
                .input(log.display())?
            };
            file.commit().writing(p)?;
            summary
        }
        None => segment::assign_log(open(log)?, segments, |row| -> RowResult {
            acc.add(row)?;
            Ok(())
        })
        .input(log.display())?,
    };
    Ok((acc.finish(), summary))
}

/// A refusal of the estimate with what to do in this mode: a segments file without
/// a gyro reference (holds alone) needs `rotation` lines or a free calibration; raw
/// outputs that look like counts need the full scales in counts (the raw range only
/// places the raw zero for the matching).
fn with_log_flags(
    e: crate::estimate::ThermalError,
    config: &LogCalibrationConfig,
) -> super::BoxError {
    use crate::estimate::{EstimateError, ThermalError};
    let ThermalError::Estimate(estimate) = &e else {
        return e.into();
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
    let hint = match (&config.points, estimate) {
        (LogPoints::Segments(path), _) if no_gyro_reference => format!(
            "the segments file {} places no rate pair and no turn: add `rotation` lines (the turn's window from rest to rest, its ref_rot_x,ref_rot_y,ref_rot_z in deg), or calibrate the log with --free instead (still intervals and transitions found in the log, no segments file)",
            path.display()
        ),
        (_, EstimateError::Saturated { counts_level: Some(_), .. }) => "with --log: --raw-range sets the raw zero of the matching only; the estimate's saturation check needs --gyro-full-scale and --accel-full-scale in counts (e.g. 65535 for 16-bit offset-binary), or use --free".to_string(),
        _ => return e.into(),
    };
    Box::new(WorkflowError::Input {
        what: hint,
        source: e.into(),
    })
}

/// The segmentation table: per point its window, rows used, samples of its range left
/// out, turns; `trim_s` is what the detection trimmed off each plateau's ends, s.
fn summary_text(segments: &[Segment], s: &AssignSummary, trim_s: f64) -> String {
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
    for ((seg, &used), &in_range) in segments.iter().zip(&s.used).zip(&s.in_range) {
        let _ = writeln!(
            t,
            "{:<22} {:>8} {:>10.3} {:>10.3} {:>8} {:>8} {:>8}",
            seg.point,
            seg.kind.name(),
            log_time_s(seg.window_ns.0, s.first_ns),
            log_time_s(seg.window_ns.1, s.first_ns),
            used,
            in_range.saturating_sub(used),
            seg.turns.map_or("-".to_string(), |n| n.to_string())
        );
    }
    t.push_str(&left_out_text(segments, s));
    t
}

/// The rate points shorter than a turn and the points with no sample, named.
fn left_out_text(segments: &[Segment], s: &AssignSummary) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let short: Vec<&str> = segments
        .iter()
        .filter(|seg| seg.short_of_a_turn)
        .map(|seg| seg.point.as_str())
        .collect();
    let empty: Vec<&str> = segments
        .iter()
        .zip(&s.used)
        .filter(|(_, &used)| used == 0)
        .map(|(seg, _)| seg.point.as_str())
        .collect();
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
