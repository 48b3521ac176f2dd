//! Noise characterisation of a static raw log (docs/formats.md §6): the overlapping
//! Allan deviation of each of the six axes ([`AllanPoint`]), its confidence
//! ([`NoiseType`]), and the read-off of white noise, bias instability and rate random
//! walk ([`ReadOff`]) in
//! the units Kalibr uses (SI: rad/s, m/s²) and the usual ones (°/√h, °/h, …).
//!
//! The log is streamed once; memory is bounded by the number of τs (not by the log's
//! length). Raw outputs become SI by the coefficient file's direct models when given
//! (°/s, g → rad/s, m/s²), else by a scale per triad ([`Units`]).

// The analysis' steps, named at this module's root; `allan`, `figures`, `plot` and
// `stillness` stay reachable for the binary and the tests.
#[doc(hidden)]
pub mod allan;
mod edf;
#[doc(hidden)]
pub mod figures;
#[doc(hidden)]
pub mod plot;
#[doc(hidden)]
pub mod stillness;
mod text;

pub use allan::{AllanAccumulator, AllanPoint};
pub use edf::NoiseType;
pub use figures::{CurvePoint, Figure, ReadOff};
pub use plot::draw_noise;
pub use stillness::Stillness;

use crate::coeffs::Coefficients;
use crate::raw_log::{FileKind, RawLogError, RawLogReader};
use crate::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::io::BufRead;
use stillness::StillnessCheck;
use thiserror::Error;

/// The `format` of a noise report (JSON).
pub const FORMAT: &str = "mimu-noise/1";

/// The six channels, in log order.
pub const CHANNELS: [&str; 6] = ["gx", "gy", "gz", "ax", "ay", "az"];

/// How raw outputs become SI values.
#[derive(Debug, Clone, PartialEq)]
pub enum Units {
    /// The direct models of a coefficient file (°/s, g), then SI.
    Coefficients(Box<Coefficients>),
    /// A scale per triad: rad/s per raw gyro unit, m/s² per raw accelerometer unit.
    Scale {
        /// rad/s per raw gyro unit.
        gyro_rad_s_per_raw: f64,
        /// m/s² per raw accelerometer unit.
        accel_m_s2_per_raw: f64,
    },
    /// By the log's kind: the EuRoC CSV is SI already; a raw log's outputs are taken
    /// in nominal units, °/s and g (as the simulated unit's).
    Auto,
}

/// Settings of the analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseOptions {
    /// τs per octave (1 to 16).
    pub points_per_octave: u32,
    /// Raw → SI.
    pub units: Units,
}

impl Default for NoiseOptions {
    /// 4 τs per octave, [`Units::Auto`].
    fn default() -> Self {
        Self {
            points_per_octave: 4,
            units: Units::Auto,
        }
    }
}

/// Errors of the analysis.
#[derive(Debug, Error)]
pub enum NoiseError {
    /// The log could not be read (the line and column named).
    #[error(transparent)]
    Log(#[from] RawLogError),
    /// Too few samples for any τ.
    #[error("the log has {samples} samples; the Allan deviation needs at least 3 per cluster length and 2 clusters, so give a static log of at least 30 samples (hours for the rate random walk)")]
    TooShort {
        /// Samples read.
        samples: u64,
    },
    /// A conversion scale is not a positive finite number.
    #[error("{name} = {value}: a scale must be a positive finite number")]
    Scale {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Usual-unit versions of a channel's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UsualFigures {
    /// White noise: gyro °/√h (angle random walk), accel m/s/√h (velocity random walk).
    pub random_walk: f64,
    /// Its unit.
    pub random_walk_unit: String,
    /// Bias instability: gyro °/h, accel mg.
    pub bias_instability: f64,
    /// Its unit.
    pub bias_instability_unit: String,
    /// Rate random walk: gyro °/h/√h, accel m/s²/√h.
    pub rate_random_walk: f64,
    /// Its unit.
    pub rate_random_walk_unit: String,
}

/// One channel's curve and figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelNoise {
    /// `gx` … `az`.
    pub name: String,
    /// `gyro` or `accel`.
    pub sensor: String,
    /// SI unit of the channel (`rad/s`, `m/s^2`); the figures are in it (`/sqrt(Hz)`, …).
    pub unit: String,
    /// The read-off, if the curve has points.
    pub figures: Option<ReadOff>,
    /// The figures in the usual units.
    pub usual: Option<UsualFigures>,
    /// The Allan deviation curve, SI.
    pub curve: Vec<CurvePoint>,
}

/// Per-sensor figures as Kalibr takes them: the largest of the three axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Noise density: rad/s/√Hz (gyro), m/s²/√Hz (accel).
    pub noise_density: f64,
    /// Random walk (rate random walk): rad/s²/√Hz, m/s³/√Hz.
    pub random_walk: f64,
    /// Bias instability: rad/s, m/s².
    pub bias_instability: f64,
}

/// The whole analysis: what was read, the curves and figures of the six channels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseReport {
    /// [`FORMAT`].
    pub format: String,
    /// Samples read.
    pub samples: u64,
    /// Rate from the median sample period, Hz.
    pub rate_hz: f64,
    /// First to last sample, s.
    pub duration_s: f64,
    /// Gaps in the time stamps (intervals > 1.5 median periods): the curve treats the
    /// samples as evenly spaced, so a log with many is suspect.
    pub gaps: u64,
    /// How raw outputs were made SI.
    pub units: String,
    /// The method of the confidence intervals.
    pub confidence: String,
    /// Gyro figures for Kalibr.
    pub gyro: SensorNoise,
    /// Accelerometer figures for Kalibr.
    pub accel: SensorNoise,
    /// `gx` … `az`.
    pub channels: Vec<ChannelNoise>,
    /// Whether the log was still ([`Stillness`]); when not, every figure is marked
    /// unidentified (the curves show the motion, not the noise). Absent in reports
    /// of versions that did not check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stillness: Option<Stillness>,
}

/// How each sample is made SI.
enum Convert {
    Coefficients(Box<Coefficients>),
    Scale(f64, f64),
}

impl Convert {
    fn apply(&self, g: &[f64; 3], a: &[f64; 3], temp_c: Option<f64>) -> [f64; 6] {
        let (w, f) = match self {
            Convert::Coefficients(c) => {
                let (w, f) = c.compensate_direct(&Vector3::from(*g), &Vector3::from(*a), temp_c);
                (w * RAD_PER_DEG, f * STANDARD_GRAVITY_M_S2)
            }
            Convert::Scale(sg, sa) => (Vector3::from(*g) * *sg, Vector3::from(*a) * *sa),
        };
        [w[0], w[1], w[2], f[0], f[1], f[2]]
    }
}

/// Analyse a static raw log (either header or the EuRoC CSV), streaming.
pub fn analyse_log<R: BufRead>(
    reader: R,
    options: &NoiseOptions,
) -> Result<NoiseReport, NoiseError> {
    check_scales(&options.units)?;
    let mut log = RawLogReader::new(reader);
    let acc = accumulate(&mut log, options)?;
    let (acc, units, still) = (acc.allan, acc.units, acc.still);
    let report = log.report();
    let samples = report.samples;
    if samples < 30 {
        return Err(NoiseError::TooShort { samples });
    }
    let period_s = report.gaps.median_period_ns as f64 * 1e-9;
    let stillness = still.finish();
    let mut channels: Vec<ChannelNoise> = acc
        .iter()
        .zip(CHANNELS)
        .map(|(a, name)| channel(name, &a.points(), samples, period_s))
        .collect();
    if !stillness.still {
        unidentify_all(&mut channels);
    }
    Ok(NoiseReport {
        format: FORMAT.into(),
        samples,
        rate_hz: report.rate_hz(),
        duration_s: (report.last_t_ns - report.first_t_ns) as f64 * 1e-9,
        gaps: report.gaps.gaps,
        units,
        confidence: "1 sigma (68 %) chi-squared interval, equivalent degrees of freedom of \
                     the overlapping Allan variance by noise type (Howe-Allan-Barnes, NIST \
                     SP 1065), the type from the local slope"
            .into(),
        gyro: sensor_noise(&channels[..3]),
        accel: sensor_noise(&channels[3..]),
        channels,
        stillness: Some(stillness),
    })
}

/// Refuse a raw-unit scale that is not finite and positive, naming it.
fn check_scales(units: &Units) -> Result<(), NoiseError> {
    for (name, value) in match units {
        Units::Scale {
            gyro_rad_s_per_raw,
            accel_m_s2_per_raw,
        } => vec![
            ("gyro_rad_s_per_raw", *gyro_rad_s_per_raw),
            ("accel_m_s2_per_raw", *accel_m_s2_per_raw),
        ],
        _ => vec![],
    } {
        if !(value.is_finite() && value > 0.0) {
            return Err(NoiseError::Scale { name, value });
        }
    }
    Ok(())
}

/// What one pass over a log gathers.
struct Accumulated {
    /// One Allan accumulator per channel (gx, gy, gz, ax, ay, az; SI).
    allan: Vec<AllanAccumulator>,
    /// How the raw outputs were converted (for the report).
    units: String,
    /// The stillness check over the converted samples.
    still: StillnessCheck,
}

/// Convert every sample of `log` to SI and feed the Allan accumulators and the
/// stillness check.
fn accumulate<R: BufRead>(
    log: &mut RawLogReader<R>,
    options: &NoiseOptions,
) -> Result<Accumulated, NoiseError> {
    let mut acc: Vec<AllanAccumulator> = (0..6)
        .map(|_| AllanAccumulator::new(options.points_per_octave))
        .collect();
    let mut convert: Option<Convert> = None;
    let mut units = String::new();
    let mut still = StillnessCheck::default();
    while let Some(s) = log.next_sample()? {
        let c = convert.get_or_insert_with(|| {
            let (c, text) = converter(&options.units, log.kind());
            units = text;
            c
        });
        let v = c.apply(&s.gyro_raw, &s.accel_raw, s.temp_c);
        still.push(s.t_ns, &v);
        for (a, x) in acc.iter_mut().zip(v) {
            a.push(x);
        }
    }
    Ok(Accumulated {
        allan: acc,
        units,
        still,
    })
}

/// Mark every figure unidentified: the curves of a log that is not still measure the
/// motion, so no figure of them is the sensor's noise.
fn unidentify_all(channels: &mut [ChannelNoise]) {
    for f in channels.iter_mut().filter_map(|c| c.figures.as_mut()) {
        for x in [
            &mut f.white,
            &mut f.bias_instability,
            &mut f.rate_random_walk,
        ] {
            x.identified = false;
        }
    }
}

fn converter(units: &Units, kind: Option<FileKind>) -> (Convert, String) {
    match units {
        Units::Coefficients(c) => (
            Convert::Coefficients(c.clone()),
            "direct models of the coefficient file (deg/s, g), then SI".into(),
        ),
        Units::Scale {
            gyro_rad_s_per_raw,
            accel_m_s2_per_raw,
        } => (
            Convert::Scale(*gyro_rad_s_per_raw, *accel_m_s2_per_raw),
            format!(
                "raw x {gyro_rad_s_per_raw} rad/s (gyro), raw x {accel_m_s2_per_raw} m/s^2 (accel)"
            ),
        ),
        Units::Auto if kind == Some(FileKind::Euroc) => (
            Convert::Scale(1.0, 1.0),
            "EuRoC CSV: rad/s and m/s^2 as read".into(),
        ),
        Units::Auto => (
            Convert::Scale(RAD_PER_DEG, STANDARD_GRAVITY_M_S2),
            "raw outputs taken as nominal deg/s and g (no coefficients, no scale given)".into(),
        ),
    }
}

fn channel(name: &str, points: &[allan::AllanPoint], samples: u64, period_s: f64) -> ChannelNoise {
    let gyro = name.starts_with('g');
    let c = figures::curve(points, samples, period_s);
    let f = figures::read_off(&c, samples);
    ChannelNoise {
        name: name.into(),
        sensor: if gyro { "gyro" } else { "accel" }.into(),
        unit: if gyro { "rad/s" } else { "m/s^2" }.into(),
        usual: f.map(|f| usual(&f, gyro)),
        figures: f,
        curve: c,
    }
}

/// The usual units: °/√h, °/h, °/h/√h (gyro); m/s/√h, mg, m/s²/√h (accel).
pub fn usual(f: &ReadOff, gyro: bool) -> UsualFigures {
    let sqrt_h = 60.0; // √(3600 s)
    if gyro {
        let deg = 1.0 / RAD_PER_DEG;
        UsualFigures {
            random_walk: f.white.value * deg * sqrt_h,
            random_walk_unit: "deg/sqrt(h)".into(),
            bias_instability: f.bias_instability.value * deg * 3600.0,
            bias_instability_unit: "deg/h".into(),
            rate_random_walk: f.rate_random_walk.value * deg * 3600.0 * sqrt_h,
            rate_random_walk_unit: "deg/h/sqrt(h)".into(),
        }
    } else {
        UsualFigures {
            random_walk: f.white.value * sqrt_h,
            random_walk_unit: "m/s/sqrt(h)".into(),
            bias_instability: f.bias_instability.value / STANDARD_GRAVITY_M_S2 * 1e3,
            bias_instability_unit: "mg".into(),
            rate_random_walk: f.rate_random_walk.value * sqrt_h,
            rate_random_walk_unit: "m/s^2/sqrt(h)".into(),
        }
    }
}

fn sensor_noise(axes: &[ChannelNoise]) -> SensorNoise {
    let max = |pick: fn(&ReadOff) -> f64| {
        axes.iter()
            .filter_map(|c| c.figures.as_ref().map(pick))
            .fold(0.0, f64::max)
    };
    SensorNoise {
        noise_density: max(|f| f.white.value),
        random_walk: max(|f| f.rate_random_walk.value),
        bias_instability: max(|f| f.bias_instability.value),
    }
}

impl NoiseReport {
    /// The curves as CSV: one row per channel and τ.
    pub fn curve_csv(&self) -> String {
        let mut s = String::from(
            "channel,tau_s,m,adev,adev_lo,adev_hi,edf,slope,noise,terms,stride,unit\n",
        );
        for c in &self.channels {
            for p in &c.curve {
                s.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{},{},{},{}\n",
                    c.name,
                    p.tau_s,
                    p.m,
                    p.adev,
                    p.adev_lo,
                    p.adev_hi,
                    p.edf,
                    p.slope,
                    serde_json::to_value(p.noise)
                        .ok()
                        .and_then(|v| v.as_str().map(String::from))
                        .unwrap_or_default(),
                    p.terms,
                    p.stride,
                    c.unit
                ));
            }
        }
        s
    }

    /// The report as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }

    /// Read a report written by [`NoiseReport::to_json`].
    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }
}
