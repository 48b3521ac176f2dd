//! Test points found in a continuous raw log (docs/calibration.md, "Calibrating from
//! a continuous log").
//!
//! Data flow, streaming and with memory per block of samples, not per row:
//!
//! 1. [`BlockReducer`] (push-based, O(1) per sample): one [`Block`] summary per
//!    [`SegmentOptions::block_samples`] samples.
//! 2. Plateaus ([`Plateau`]): steady intervals — every output's within-block variance
//!    under a threshold, and every block's mean within that threshold's σ of the
//!    interval's mean, for at least [`SegmentOptions::min_steady_s`] — with
//!    [`SegmentOptions::trim_s`] cut off both ends (the table's accelerations and
//!    the rotations between positions never reach a point).
//! 3. [`match_procedure`]: the plateaus matched in order to the
//!    procedure's points over its repeats; a missing, extra or unfitting plateau is
//!    refused, naming the log time and the point.
//! 4. Whole turns: a rate point's window is cut to a whole number of
//!    table revolutions, centred in its plateau (the horizontal Earth rate, which
//!    turns once per revolution in the body frame, averages out).
//! 5. [`Assigner`]: a second pass over the log turns the samples inside the
//!    windows into record rows (`name@k` labels, `t_ns`, `temp_c`), counting the rest.
//!
//! A segments file ([`segments_file`]) replaces steps 1–3 and gives measured
//! references.

pub mod segments_file;

// The segmentation's steps: named at this module's root; `still` stays reachable for
// the binary and the tests.
mod assign;
mod blocks;
mod detect;
mod matching;
#[doc(hidden)]
pub mod still;
mod turns;

pub use assign::{AssignSummary, Assigner};
pub use blocks::{Block, BlockReducer, LogBlocks};
pub use detect::{Detection, Plateau};
pub use matching::match_procedure;
pub use still::{read_free_log, FreeLog, FreeSamples, RawLimits, SaturatedStill, StillInterval};

use crate::procedure::PointKind;
use crate::raw_log::RawLogError;
use crate::record::ReadOptions;
use nalgebra::Vector3;
use thiserror::Error;

/// Settings of the segmentation. The defaults suit a turntable log at 100 Hz–10 kHz
/// in nominal units (°/s, g); give the raw units' nominal scale for counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOptions {
    /// Samples per block summary (≥ 2). Default 25.
    pub block_samples: usize,
    /// Shortest steady interval that is a plateau, s. Default 1.0 s.
    pub min_steady_s: f64,
    /// Cut off each end of a plateau, s (the table settling). Default 0.25 s; less
    /// than half of `min_steady_s`.
    pub trim_s: f64,
    /// A block is quiet when each output's variance is at most `variance_factor` × the
    /// variance of the log's quietest blocks (the `quiet_quantile` of all blocks) plus
    /// the floor². Default 6.
    pub variance_factor: f64,
    /// Which quantile of the blocks' variances is the noise floor. Default 0.1.
    pub quiet_quantile: f64,
    /// Floor of the gyro threshold, as a standard deviation in °/s (nominal). Default
    /// 0.02 °/s (a noise-free unit's steady interval has zero variance).
    pub gyro_floor_deg_s: f64,
    /// Floor of the accelerometer threshold, g (nominal). Default 2e-4 g.
    pub accel_floor_g: f64,
    /// Nominal gyro scale, raw units per °/s (16.4 for a ±2000 °/s MEMS in counts).
    /// Default 1.
    pub gyro_raw_per_deg_s: f64,
    /// Nominal accelerometer scale, raw units per g. Default 1.
    pub accel_raw_per_g: f64,
    /// The raw zero of both triads' outputs, raw units: the midpoint of the raw
    /// full-scale interval for offset-binary counts (32768 for 0..65535), subtracted
    /// before the plateaus are matched. Default 0.
    pub raw_midpoint: f64,
    /// A plateau fits a point when its rate (gyro mean less the rest level, over the
    /// nominal scale) is within `rate_rel_tolerance` × |Ω| + `rate_abs_tolerance_deg_s`
    /// of the reference. Default 0.05.
    pub rate_rel_tolerance: f64,
    /// See `rate_rel_tolerance`. Default 1 °/s.
    pub rate_abs_tolerance_deg_s: f64,
    /// … and its accelerometer mean within this angle of the reference force, degrees.
    /// Default 5° (the paper's positions are 15° apart).
    pub direction_tolerance_deg: f64,
    /// Average rate points over whole table turns (default true); false uses the whole
    /// trimmed plateau (a fixed window).
    pub whole_turns: bool,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        Self {
            block_samples: 25,
            min_steady_s: 1.0,
            trim_s: 0.25,
            variance_factor: 6.0,
            quiet_quantile: 0.1,
            gyro_floor_deg_s: 0.02,
            accel_floor_g: 2e-4,
            gyro_raw_per_deg_s: 1.0,
            accel_raw_per_g: 1.0,
            raw_midpoint: 0.0,
            rate_rel_tolerance: 0.05,
            rate_abs_tolerance_deg_s: 1.0,
            direction_tolerance_deg: 5.0,
            whole_turns: true,
        }
    }
}

impl SegmentOptions {
    /// Refuse settings that cannot work, naming the setting.
    pub fn validate(&self) -> Result<(), SegmentError> {
        let bad = |what: &str| Err(SegmentError::Options(what.to_string()));
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if self.block_samples < 2 {
            return bad("block_samples must be at least 2");
        }
        if !(positive(self.min_steady_s) && self.trim_s.is_finite() && self.trim_s >= 0.0) {
            return bad("min_steady_s must be > 0 and trim_s ≥ 0");
        }
        if 2.0 * self.trim_s >= self.min_steady_s {
            return bad("trim_s must be less than half of min_steady_s");
        }
        if !(positive(self.variance_factor)
            && self.quiet_quantile > 0.0
            && self.quiet_quantile < 1.0)
        {
            return bad("variance_factor must be > 0 and quiet_quantile within (0, 1)");
        }
        for (name, x) in [
            ("gyro_raw_per_deg_s", self.gyro_raw_per_deg_s),
            ("accel_raw_per_g", self.accel_raw_per_g),
            ("direction_tolerance_deg", self.direction_tolerance_deg),
        ] {
            if !positive(x) {
                return bad(&format!("{name} must be a positive number"));
            }
        }
        if !self.raw_midpoint.is_finite() {
            return bad("raw_midpoint must be a finite number");
        }
        for (name, x) in [
            ("gyro_floor_deg_s", self.gyro_floor_deg_s),
            ("accel_floor_g", self.accel_floor_g),
            ("rate_rel_tolerance", self.rate_rel_tolerance),
            ("rate_abs_tolerance_deg_s", self.rate_abs_tolerance_deg_s),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return bad(&format!("{name} must be a number ≥ 0"));
            }
        }
        Ok(())
    }
}

/// One test point's place in the log: the samples of `window_ns` become its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Record label, `name@k` (k = repeat, 1-based).
    pub point: String,
    /// Kind of the point.
    pub kind: PointKind,
    /// Reference rate, body frame, °/s (Earth rate excluded): the procedure's commanded
    /// value, or a segments file's measured one.
    pub ref_rate_deg_s: Vector3<f64>,
    /// Reference specific force, body frame, g.
    pub ref_force_g: Vector3<f64>,
    /// The steady range available to the point (trimmed plateau, its share of one, or
    /// a segments file's range), ns, half-open `[start, end)`.
    pub range_ns: (u64, u64),
    /// The samples used, ns, half-open: `range_ns`, or for a rate point the whole
    /// turns centred in it.
    pub window_ns: (u64, u64),
    /// Whole table turns in the window (rate points with whole turns on).
    pub turns: Option<u64>,
    /// A rate point whose range is shorter than one turn (averaged over its whole
    /// range instead; the horizontal Earth rate does not cancel).
    pub short_of_a_turn: bool,
    /// A `rotation` point's turn, rotation vector in the body frame, ° (a segments
    /// file's `ref_rot_*`; zero on other kinds).
    pub ref_rot_deg: Vector3<f64>,
}

/// Seconds from the log's first sample, for messages.
pub fn log_time_s(t_ns: u64, first_ns: u64) -> f64 {
    t_ns.saturating_sub(first_ns) as f64 * 1e-9
}

/// Errors of the segmentation: every one names where (log time in s from the first
/// sample and `t_ns`; or the segments file's line and column) and, when a procedure
/// point is involved, its label.
#[derive(Debug, Error)]
pub enum SegmentError {
    /// The raw log is malformed (line and column named).
    #[error(transparent)]
    Log(#[from] RawLogError),
    /// A setting cannot work.
    #[error("segmentation settings: {0}")]
    Options(String),
    /// The segments file is malformed.
    #[error("segments file line {line}{}: {problem}", column.map(|c| format!(", column {c}")).unwrap_or_default())]
    SegmentsFile {
        /// 1-based line.
        line: u64,
        /// 1-based column, if one is at fault.
        column: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// A field of a segments file line is unreadable: not UTF-8, a field count, a time
    /// or a number that does not parse (line, column and its name named).
    #[error("segments file {}", segments_file::field_problem(.0))]
    SegmentsField(#[from] crate::csv_fields::FieldError),
    /// The segments file could not be read.
    #[error("segments file: {0}")]
    Io(#[from] std::io::Error),
    /// A plateau does not fit the procedure point expected there.
    #[error("log time {t_s:.3} s (t_ns {t_ns}): the plateau there does not fit procedure point `{point}`: {why}")]
    Mismatch {
        /// Label of the point expected (`name@k`).
        point: String,
        /// Start of the plateau, s from the first sample.
        t_s: f64,
        /// The same, ns (the log's time base).
        t_ns: u64,
        /// What differs (measured vs expected).
        why: String,
    },
    /// The log lacks the plateau of a point: the plateau where it was expected fits
    /// the point after it.
    #[error("log time {t_s:.3} s (t_ns {t_ns}): no plateau for procedure point `{point}`: the plateau there fits the next point `{next}` (a missing hold or rate in the log, or a procedure that was not run as written)")]
    Missing {
        /// The point with no plateau.
        point: String,
        /// The point the plateau fits.
        next: String,
        /// Where the plateau starts, s.
        t_s: f64,
        /// The same, ns.
        t_ns: u64,
    },
    /// A plateau the procedure does not have.
    #[error("log time {t_s:.3} s (t_ns {t_ns}): an extra plateau ({what}) before procedure point `{point}`, which fits the plateau after it (an extra hold or rate in the log; edit the procedure or cut the log)")]
    Extra {
        /// The point expected next.
        point: String,
        /// Where the extra plateau starts, s.
        t_s: f64,
        /// The same, ns.
        t_ns: u64,
        /// The plateau's rate and force.
        what: String,
    },
    /// Plateaus left over after the procedure's last point.
    #[error("log time {t_s:.3} s (t_ns {t_ns}): {count} plateau(s) after the procedure's last point `{point}` ({what}); the log holds more than the procedure (more repeats?)")]
    Trailing {
        /// The procedure's last point.
        point: String,
        /// Plateaus left.
        count: usize,
        /// Where the first starts, s.
        t_s: f64,
        /// The same, ns.
        t_ns: u64,
        /// The first one's rate and force.
        what: String,
    },
    /// The log ends before a point.
    #[error("log time {t_s:.3} s (t_ns {t_ns}): the log ends (no more plateaus) before procedure point `{point}` ({left} points of the procedure left)")]
    Ended {
        /// The first point without a plateau.
        point: String,
        /// Points without plateaus.
        left: usize,
        /// The log's last sample, s.
        t_s: f64,
        /// The same, ns.
        t_ns: u64,
    },
    /// Several look-alike points met a number of look-alike plateaus that is neither
    /// one nor theirs.
    #[error("log time {t_s:.3} s (t_ns {t_ns}): {plateaus} look-alike plateaus for the {points} consecutive look-alike points from `{point}` (expected 1 plateau, split evenly, or {points})")]
    LookAlike {
        /// The first of the points.
        point: String,
        /// How many points look alike.
        points: usize,
        /// How many plateaus were found.
        plateaus: usize,
        /// Where the first plateau starts, s.
        t_s: f64,
        /// The same, ns.
        t_ns: u64,
    },
}

/// The push-based segmenter (the block reduction: any reader can drive it).
pub use blocks::BlockReducer as Segmenter;

/// A log's segmentation against a procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct Detected {
    /// One segment per procedure point and repeat, in log order.
    pub segments: Vec<Segment>,
    /// The plateaus, thresholds and transition counts.
    pub detection: detect::Detection,
    /// The rest level used for the rates (raw gyro units).
    pub rest_level: Vector3<f64>,
    /// The accelerometer offset removed before the orientations were matched (raw
    /// units).
    pub accel_offset: Vector3<f64>,
}

/// Detect the plateaus of `log` and match them to `procedure`.
pub fn segment_blocks(
    log: &LogBlocks,
    procedure: &crate::procedure::Procedure,
    o: &SegmentOptions,
) -> Result<Detected, SegmentError> {
    o.validate()?;
    let detection = detect::plateaus(log, o);
    let segments = match_procedure(&detection.plateaus, procedure, o, log.first_ns, log.last_ns)?;
    Ok(Detected {
        rest_level: matching::rest_level(&detection.plateaus, o),
        accel_offset: matching::accel_offset(&detection.plateaus, o),
        segments,
        detection,
    })
}

/// Read a raw log (§6) through a [`Segmenter`] into its blocks, parsing on every core
/// ([`crate::raw_log::for_each_chunk`]: the samples still arrive in file order).
pub fn read_blocks<R: std::io::BufRead + Send>(
    reader: R,
    o: &SegmentOptions,
) -> Result<LogBlocks, SegmentError> {
    o.validate()?;
    let mut seg = Segmenter::new(o.block_samples);
    crate::raw_log::for_each_chunk(reader, ReadOptions::default(), 0, |chunk| {
        seg.push_chunk(chunk);
        Ok::<(), SegmentError>(())
    })?;
    Ok(seg.finish())
}

/// Read a raw log and hand the rows of the samples inside the segments' windows to
/// `sink`, in log order.
pub fn assign_log<R, E>(
    reader: R,
    segments: &[Segment],
    mut sink: impl FnMut(&crate::record::Row<'_>) -> Result<(), E>,
) -> Result<AssignSummary, E>
where
    R: std::io::BufRead + Send,
    E: From<RawLogError>,
{
    let mut a = Assigner::new(segments);
    crate::raw_log::for_each_chunk(reader, ReadOptions::default(), 0, |chunk| {
        for s in chunk {
            if let Some(row) = a.push(s) {
                sink(&row)?;
            }
        }
        Ok::<(), E>(())
    })?;
    Ok(a.finish())
}
