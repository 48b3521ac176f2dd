//! Points left out as saturated, named in a refusal before what their absence caused.
//!
//! A point with any sample at or beyond the full scale (raw units, per axis) is left
//! out of that triad's estimate. When the points that remain cannot determine the
//! triad (an axis not excited, too few equations, no rest point), the refusal names
//! the points left out first — each by the sample of its largest |raw output|: line,
//! `t_ns`, axis, value and the full scale it reached — because a full scale that does
//! not fit the raw units (°/s defaults against counts) is then the real cause.
//!
//! A triad whose rest points' *means* are beyond the full scale reads a zero input
//! beyond full scale: its raw outputs carry a large offset (offset-binary counts read
//! about 32768 at zero) and are not in the full scale's units; the refusal says so.

use super::points::PeakSample;
use super::{EstimateError, EstimateOptions, PointMean, AXIS_NAMES};
use crate::procedure::PointKind;
use nalgebra::Vector3;

/// Midpoint of 16-bit offset-binary counts: a zero input reads this.
pub const OFFSET_BINARY_16_MIDPOINT: f64 = 32768.0;

/// One point left out as saturated.
#[derive(Debug, Clone, PartialEq)]
pub struct SaturatedPoint {
    /// The point's label.
    pub label: String,
    /// Its kind's name (`static`, `rate`, `position`, `rotation`).
    pub kind: &'static str,
    /// Output axis of the sample named (`x`, `y`, `z`).
    pub axis: &'static str,
    /// The point's sample of largest |raw output| on that axis.
    pub sample: PeakSample,
    /// The full scale of that axis, raw units.
    pub full_scale: f64,
}

impl std::fmt::Display for SaturatedPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.sample;
        write!(f, "{} ({}, line {}", self.label, self.kind, s.line)?;
        if let Some(t) = s.t_ns {
            write!(f, ", t_ns {t}")?;
        }
        write!(
            f,
            ": {} = {} at or beyond the full scale {} raw units)",
            self.axis, s.value, self.full_scale
        )
    }
}

/// The points' raw peaks and the full scale of one triad.
fn triad_of(
    sensor: &str,
    p: &PointMean,
    options: &EstimateOptions,
) -> ([PeakSample; 3], Vector3<f64>) {
    if sensor == "gyro" {
        (p.gyro_peak, options.full_scale.gyro)
    } else {
        (p.accel_peak, options.full_scale.accel)
    }
}

/// The points of `points` that `sensor`'s estimate leaves out as saturated, each
/// named by its first axis at or beyond full scale.
pub fn saturated_points(
    sensor: &'static str,
    points: &[&PointMean],
    options: &EstimateOptions,
) -> Vec<SaturatedPoint> {
    points
        .iter()
        .filter_map(|p| {
            let (peaks, fs) = triad_of(sensor, p, options);
            let i = (0..3).find(|&i| peaks[i].value.abs() >= fs[i])?;
            Some(SaturatedPoint {
                label: p.label.clone(),
                kind: p.kind.name(),
                axis: AXIS_NAMES[i],
                sample: peaks[i],
                full_scale: fs[i],
            })
        })
        .collect()
}

/// The median |mean raw output| of `sensor`'s rest points (kind `static` or
/// `position`) when every one of them has a mean at or beyond the full scale on
/// some axis — a zero input (gyro) or 1 g (accelerometers) reading beyond full
/// scale, which raw outputs in the full scale's units cannot do. `None` otherwise.
pub fn counts_level(
    sensor: &'static str,
    points: &[&PointMean],
    options: &EstimateOptions,
) -> Option<f64> {
    let rests: Vec<&&PointMean> = points
        .iter()
        .filter(|p| matches!(p.kind, PointKind::Static | PointKind::Position))
        .collect();
    let mut levels = Vec::with_capacity(rests.len());
    for p in &rests {
        let (mean, fs) = if sensor == "gyro" {
            (p.gyro_mean, options.full_scale.gyro)
        } else {
            (p.accel_mean, options.full_scale.accel)
        };
        let i = (0..3).find(|&i| mean[i].abs() >= fs[i])?;
        levels.push(mean[i].abs());
    }
    levels.sort_by(f64::total_cmp);
    levels.get(levels.len() / 2).copied()
}

/// `e`, a refusal of `sensor`'s estimate, preceded by the points left out as
/// saturated when there are any and `e` is what their absence can cause.
pub fn named_first(
    e: EstimateError,
    sensor: &'static str,
    points: &[&PointMean],
    options: &EstimateOptions,
) -> EstimateError {
    let caused = matches!(
        e,
        EstimateError::NotExcited { .. }
            | EstimateError::OutputNotExcited { .. }
            | EstimateError::TooFewEquations { .. }
            | EstimateError::NoStaticPoint
    );
    let left_out = saturated_points(sensor, points, options);
    if !caused || left_out.is_empty() {
        return e;
    }
    // The count is said here; the inner refusal would repeat it.
    let without = match e {
        EstimateError::TooFewEquations {
            sensor,
            what,
            have,
            need,
            ..
        } => EstimateError::TooFewEquations {
            sensor,
            what,
            have,
            need,
            saturated: 0,
        },
        other => other,
    };
    EstimateError::Saturated {
        sensor,
        of: points.len(),
        counts_level: counts_level(sensor, points, options),
        points: left_out,
        without: Box::new(without),
    }
}

/// The refusal's text after the list of points: what the raw outputs look like and
/// the option to set.
pub(crate) fn advice(sensor: &str, counts_level: Option<f64>) -> String {
    let option = format!("the {sensor} full scale (--{sensor}-full-scale)");
    match counts_level {
        Some(level) => {
            let offset_binary = (level / OFFSET_BINARY_16_MIDPOINT - 1.0).abs() < 0.1;
            format!(
                "every rest point reads {level:.0} raw units (median) at or beyond the full scale: \
                 the raw outputs look like counts{}, not the full scale's units; give {option} \
                 in counts{}",
                if offset_binary {
                    " (about 32768, the midpoint of 16-bit offset-binary counts)"
                } else {
                    ""
                },
                if offset_binary {
                    " (65535 for 16-bit offset-binary counts)"
                } else {
                    ""
                }
            )
        }
        None => {
            format!("check {option} against the raw units: raw outputs in counts need it in counts")
        }
    }
}

/// The points as a list for a message (the first eight, then how many more).
pub(crate) fn list(points: &[SaturatedPoint]) -> String {
    let mut s: Vec<String> = points.iter().take(8).map(|p| p.to_string()).collect();
    if points.len() > 8 {
        s.push(format!("and {} more", points.len() - 8));
    }
    s.join(", ")
}
