//! The error of a workflow: which step failed, on which file or flag, and the library's
//! typed error beneath it as the source. The command line prints the chain of
//! messages (each step's, then its causes), so a workflow's message names the input
//! (a path, a flag and its path) and leaves the cause to the source.

use std::fmt::Display;
use std::path::{Path, PathBuf};

/// A library error beneath a workflow step (typed; boxed so one step enum carries
/// every operation's error as its source).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Why a workflow stopped.
#[derive(Debug, thiserror::Error)]
pub enum WorkflowError {
    /// An input file could not be opened.
    #[error("cannot open {}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// An output file could not be written (created, filled or committed).
    #[error("cannot write {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The reason (an I/O error, or the writer's own).
        source: BoxError,
    },
    /// Reading, checking or estimating from an input failed; `what` names the input
    /// (its path, a flag and its path) or the step on it.
    #[error("{what}")]
    Input {
        /// The input or the step, as the user named it.
        what: String,
        /// The library's error.
        source: BoxError,
    },
    /// A thermal truth's polynomial degree other than 1 to 3.
    #[error("truth degree {degree}: must be 1 to 3")]
    TruthDegree {
        /// The degree asked for.
        degree: u8,
    },
    /// Every still interval of a free log was left out as saturated.
    #[error(
        "{saturated} of {stills} still intervals were left out as saturated (the first at \
         log time {time_s:.3} s, sample {sample}: {output} = {value} at or beyond the full \
         scale in raw units){}",
        if *range_missing {
            ": raw outputs in counts need --raw-range (0:65535 for 16-bit offset-binary \
             counts) or --gyro-full-scale and --accel-full-scale in counts"
        } else {
            ""
        }
    )]
    AllStillsSaturated {
        /// Still intervals left out.
        saturated: usize,
        /// Still intervals found in all.
        stills: usize,
        /// Log time of the first left out, s.
        time_s: f64,
        /// Its first saturated sample, 1-based.
        sample: usize,
        /// The output at full scale (`gx`, …).
        output: String,
        /// Its value, raw units.
        value: f64,
        /// Whether no raw range was given (then counts are the likely cause).
        range_missing: bool,
    },
    /// The accelerometers read far more than 1 g at rest under the default scale of 1
    /// raw unit per g: the outputs look like counts.
    #[error(
        "the accelerometers read {median:.0} raw units at rest (median over the still \
         intervals) under the default nominal scale of 1 raw unit per g: the raw outputs \
         look like counts; give --gyro-raw-per-deg-s and --accel-raw-per-g (e.g. 81.92 and \
         8192 for ±400 °/s and ±4 g over 16 bits){}",
        if *range_missing { ", and --raw-range 0:65535 for offset-binary counts" } else { "" }
    )]
    LooksLikeCounts {
        /// The median norm of the still intervals' mean force, raw units.
        median: f64,
        /// Whether no raw range was given.
        range_missing: bool,
    },
    /// A library step failed on values the caller gave (no file to name).
    #[error(transparent)]
    Step(BoxError),
    /// The report text could not be written to the caller's sink (stdout).
    #[error("writing the report")]
    Report(#[source] std::io::Error),
}

impl From<std::io::Error> for WorkflowError {
    /// An I/O error of the report sink: the only bare I/O error a workflow passes up
    /// (a file's errors are [`WorkflowError::Open`] or [`WorkflowError::Write`]).
    fn from(e: std::io::Error) -> Self {
        WorkflowError::Report(e)
    }
}

/// The workflows' result.
pub type Result<T> = std::result::Result<T, WorkflowError>;

/// Name the input or the output a library error is about.
pub trait StepContext<T> {
    /// The error is about the input `what` (a path, a flag and its path, a step).
    fn input(self, what: impl Display) -> Result<T>;
    /// The error is about writing `path`.
    fn writing(self, path: &Path) -> Result<T>;
    /// The error needs no name beyond its own message.
    fn step(self) -> Result<T>;
}

impl<T, E: Into<BoxError>> StepContext<T> for std::result::Result<T, E> {
    fn input(self, what: impl Display) -> Result<T> {
        self.map_err(|e| WorkflowError::Input {
            what: what.to_string(),
            source: e.into(),
        })
    }

    fn writing(self, path: &Path) -> Result<T> {
        self.map_err(|e| WorkflowError::Write {
            path: path.to_path_buf(),
            source: e.into(),
        })
    }

    fn step(self) -> Result<T> {
        self.map_err(|e| WorkflowError::Step(e.into()))
    }
}

/// Open an input file for buffered reading (256 KiB: the readers parse whole blocks).
pub fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>> {
    let f = std::fs::File::open(path).map_err(|source| WorkflowError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(std::io::BufReader::with_capacity(1 << 18, f))
}
