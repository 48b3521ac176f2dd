//! The four noise figures of a Kalibr `imu.yaml` from a noise report of `mimu noise`,
//! checked before anything is written. Kalibr takes one figure per triad (mimu writes
//! the largest of the three axes) and its configuration reader refuses a figure ≤ 0, so
//! a figure that is not a positive finite number is always refused; a figure that
//! `mimu noise` marks unidentified on any axis of its triad (the curve does not show
//! its region, so the value is a bound or a chance slope — a 1 h log reads a gyro random
//! walk several times the truth) is refused unless the caller allows it, and is then
//! listed so that the file marks it. Each refusal says what to record instead.

use crate::noise::figures::{Figure, ReadOff};
use crate::noise::{ChannelNoise, NoiseReport};
use thiserror::Error;

/// One of Kalibr's noise keys, as read from a noise report.
#[derive(Debug, Clone, PartialEq)]
pub struct KalibrFigure {
    /// The Kalibr key (`gyroscope_random_walk`, …).
    pub key: &'static str,
    /// The value written: the largest of the triad's axes, SI.
    pub value: f64,
    /// The axes (`gx` …) whose figure `mimu noise` did not identify.
    pub unidentified_axes: Vec<String>,
}

/// What is wrong with one figure.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FigureProblem {
    /// Not a positive finite number: Kalibr refuses it.
    #[error("{key} = {}: Kalibr refuses a figure <= 0 (its configuration reader stops on \
             it); {advice}", show(*.value))]
    NotPositive {
        /// The Kalibr key.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What to record instead.
        advice: String,
    },
    /// Not identified on some axes.
    #[error("{key} = {} is not identified by `mimu noise` on {axes}: {advice}; or give \
             --allow-unidentified to write it marked as a guess", show(*.value))]
    Unidentified {
        /// The Kalibr key.
        key: &'static str,
        /// Its value.
        value: f64,
        /// The axes, comma-separated.
        axes: String,
        /// What to record instead.
        advice: String,
    },
}

/// A figure as the messages show it: `0` for zero, else four significant digits.
fn show(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.3e}")
    }
}

/// The figures cannot all go into a Kalibr file: every problem, one a line.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("no Kalibr imu.yaml written:\n  {}", .problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("\n  "))]
pub struct FiguresError {
    /// Each figure's problem.
    pub problems: Vec<FigureProblem>,
}

/// Accessor of one figure of a channel's read-off.
type Pick = fn(&ReadOff) -> &Figure;

/// The Kalibr keys: key, triad (`g` or `a` channels), figure.
const KEYS: [(&str, char, Pick); 4] = [
    ("accelerometer_noise_density", 'a', |f| &f.white),
    ("accelerometer_random_walk", 'a', |f| &f.rate_random_walk),
    ("gyroscope_noise_density", 'g', |f| &f.white),
    ("gyroscope_random_walk", 'g', |f| &f.rate_random_walk),
];

/// The four figures of `report`, in the order of [`KEYS`] (accelerometer first).
pub fn kalibr_figures(report: &NoiseReport) -> Vec<KalibrFigure> {
    KEYS.iter()
        .map(|&(key, triad, pick)| {
            let axes: Vec<&ChannelNoise> = report
                .channels
                .iter()
                .filter(|c| c.name.starts_with(triad))
                .collect();
            let value = axes
                .iter()
                .filter_map(|c| c.figures.as_ref().map(|f| pick(f).value))
                .fold(f64::NAN, f64::max);
            let unidentified_axes = axes
                .iter()
                .filter(|c| !c.figures.as_ref().is_some_and(|f| pick(f).identified))
                .map(|c| c.name.clone())
                .collect();
            KalibrFigure {
                key,
                value,
                unidentified_axes,
            }
        })
        .collect()
}

/// What to record instead, for `key`, given the log the report came from.
fn advice(key: &str, report: &NoiseReport) -> String {
    if key.ends_with("random_walk") {
        format!(
            "the Allan curve of this {:.0} s log does not rise along the slope +1/2 line of a \
             bias random walk; record a longer static log (several times this one: hours \
             for a MEMS unit) until `mimu noise` marks the rate random walk identified on \
             every axis",
            report.duration_s
        )
    } else {
        format!(
            "the Allan curve of this log ({:.0} s at {:.1} Hz) shows no slope -1/2 region of \
             white noise; record the unit at rest, at its full output rate, for at least \
             a few minutes",
            report.duration_s, report.rate_hz
        )
    }
}

/// The figures of `report` for Kalibr, or every reason they cannot be written: a
/// figure ≤ 0 (or not finite) always, an unidentified one unless `allow_unidentified`.
pub fn checked_figures(
    report: &NoiseReport,
    allow_unidentified: bool,
) -> Result<Vec<KalibrFigure>, FiguresError> {
    let figures = kalibr_figures(report);
    let problems: Vec<FigureProblem> = figures
        .iter()
        .filter_map(|f| {
            if !(f.value.is_finite() && f.value > 0.0) {
                Some(FigureProblem::NotPositive {
                    key: f.key,
                    value: f.value,
                    advice: advice(f.key, report),
                })
            } else if !f.unidentified_axes.is_empty() && !allow_unidentified {
                Some(FigureProblem::Unidentified {
                    key: f.key,
                    value: f.value,
                    axes: f.unidentified_axes.join(", "),
                    advice: advice(f.key, report),
                })
            } else {
                None
            }
        })
        .collect();
    if problems.is_empty() {
        Ok(figures)
    } else {
        Err(FiguresError { problems })
    }
}
