//! Verification: the paper's Table 3 and Figures 4–6.
//!
//! A verification record (same CSV format as a calibration record) holds *sweeps*: the
//! points whose label starts with the same text before `/` (e.g. `gyro_x/+30`,
//! `gyro_x/-300@2`). A sweep with rate points is a gyro sweep: its input axis is the
//! axis with the largest reference rates, its input the reference rate about it
//! (°/s). A sweep of positions only is an accelerometer sweep: its input is the angle
//! (°) of the reference force from the sweep's first point, about the axis normal to
//! the sweep's plane.
//!
//! For every point and every output axis: the error before compensation (raw output in
//! nominal units minus the reference: `N_i / s_i − x_i`, with `s_i` the nominal scale
//! of axis i, raw units per °/s or g — given by the user ([`NominalScale`]), or else
//! the diagonal of the traditional `S` verified, so that raw outputs in counts give
//! errors in °/s and g), after the direct compensation `K N + b` and after the
//! traditional one `S⁻¹ (N − c)`. Points with a sample at full scale are flagged
//! saturated and left out of the summary.
//!
//! A `rotation` point (a turn through a known angle, `ref_rot_*`) is compared by the
//! angle turned, not by a rate: `K ∫N dt + b T` and `S⁻¹ (∫N dt − c T)` against its
//! `ref_rot` (°), `T` its duration. A sweep of rotations only is a sweep of angles
//! ([`Sweep::angles`], unit `deg`), its input the angle about its main axis.
//!
//! This is where the simulator and the estimator meet, so the simulate-then-estimate
//! conveniences live here too ([`calibrate_simulated`], [`verify_simulated`]): `estimate`
//! and `kernel` never import `simulate`.

pub mod thermal;

// The figures and Table 3's rows: named at this module's root.
pub(crate) mod plot;
pub(crate) mod table;

pub use plot::{draw_over_temperature, draw_sweep};
pub use table::{ErrorStats, SummaryRow};

use crate::coeffs::Coefficients;
use crate::estimate::{
    accel, calibrate_points, gyro, Accumulator, Calibration, EstimateError, EstimateOptions,
    PointMean,
};
use crate::model::{ModelError, Sensor};
use crate::procedure::{position_force_g, unit_axis, PointKind, Procedure, TestPoint};
use crate::record::{RecordError, RecordReader};
use crate::sensor::FullScale;
use crate::simulate::truth::ImuTruth;
use crate::simulate::turntable::{simulate_rows, TurntableConfig};
use nalgebra::Vector3;
use std::io::BufRead;
use std::path::PathBuf;
use thiserror::Error;

/// Errors of a verification.
#[derive(Debug, Error)]
pub enum VerifyError {
    /// The verification record is malformed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A coefficient set cannot be applied (singular `s`).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The record has no sweep.
    #[error("the verification record has no points")]
    Empty,
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The calibration over temperature failed.
    #[error("calibration over temperature")]
    Thermal(#[from] crate::estimate::ThermalError),
    /// The chamber schedule is invalid.
    #[error("chamber: {0}")]
    Chamber(#[from] crate::simulate::chamber::ChamberError),
    /// The simulated plateaus form one plateau at the tolerance.
    #[error("the plateaus {plateaus_c:?} °C are one plateau at a tolerance of {tolerance_c} °C: give two or more plateaus further apart")]
    OnePlateau {
        /// The plateaus asked for, °C.
        plateaus_c: Vec<f64>,
        /// The plateau tolerance, °C.
        tolerance_c: f64,
    },
    /// A coefficient file could not be formatted.
    #[error("cannot write {path}: {message}")]
    Coeffs {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A nominal scale is zero or not finite.
    #[error("{sensor} nominal scale of axis {axis} ({origin}) is {value}: it must be a finite, nonzero number of raw units per {unit}", unit = if *sensor == "gyro" { "deg/s" } else { "g" })]
    NominalScale {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// `x`, `y` or `z`.
        axis: &'static str,
        /// The scale.
        value: f64,
        /// Where it came from.
        origin: &'static str,
    },
    /// A plot could not be drawn.
    #[error("cannot draw {path}: {message}")]
    Plot {
        /// The PNG.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
}

/// One verification point.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyPoint {
    /// Record label.
    pub label: String,
    /// Sweep input: rate about the input axis (°/s) or angle (°).
    pub input: f64,
    /// Reference rate (°/s) or specific force (g), body frame.
    pub reference: Vector3<f64>,
    /// Raw output in nominal units minus reference: `N_i / s_i − x_i` with `s_i`
    /// the sweep's [`Sweep::nominal_scale`] (°/s or g).
    pub raw_error: Vector3<f64>,
    /// Direct compensation minus reference.
    pub direct_error: Vector3<f64>,
    /// Traditional compensation minus reference.
    pub traditional_error: Vector3<f64>,
    /// 1σ of the point's mean raw output per axis (noise of this point).
    pub noise_sigma: Vector3<f64>,
    /// A sample reached full scale.
    pub saturated: bool,
}

/// One sweep (one figure of the paper).
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Name (label prefix), used for file names.
    pub name: String,
    /// Gyro or accelerometer.
    pub sensor: Sensor,
    /// Input axis (gyro) or the axis normal to the plane of the forces (accel).
    pub axis: usize,
    /// Points, in record order.
    pub points: Vec<VerifyPoint>,
    /// The nominal scale the errors before compensation used, raw units per input
    /// unit (°/s or g), per output axis.
    pub nominal_scale: Vector3<f64>,
    /// Every point is a `rotation`: inputs, references and errors are turned angles
    /// (°), not rates.
    pub angles: bool,
}

/// The nominal scale of each triad, raw units per input unit per axis (e.g. 16.4 LSB
/// per °/s, 4096 LSB per g; 1 for raw outputs already in °/s and g): "before
/// compensation" is `N_i / s_i − x_i`. `None`: the diagonal of the traditional `S` of
/// the coefficients verified (the unit's own scale factors, so the error before
/// compensation is then its misalignment, cross-coupling and bias only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NominalScale {
    /// Gyro, raw units per °/s.
    pub gyro: Option<Vector3<f64>>,
    /// Accelerometers, raw units per g.
    pub accel: Option<Vector3<f64>>,
}

impl NominalScale {
    /// Raw outputs already in nominal units (°/s, g): scale 1 on every axis, so
    /// "before compensation" is raw − reference (the simulated default unit).
    pub fn unit() -> Self {
        Self {
            gyro: Some(Vector3::repeat(1.0)),
            accel: Some(Vector3::repeat(1.0)),
        }
    }

    /// The scale of `sensor`: the given one, or the diagonal of `coeffs`'s traditional
    /// `S`. Refused when an axis's scale is not a finite nonzero number.
    pub fn resolve(
        &self,
        sensor: Sensor,
        coeffs: &Coefficients,
    ) -> Result<Vector3<f64>, VerifyError> {
        let given = match sensor {
            Sensor::Gyro => self.gyro,
            Sensor::Accel => self.accel,
        };
        let scale = given.unwrap_or_else(|| coeffs.traditional.of(sensor).s.diagonal());
        match scale.iter().position(|v| !v.is_finite() || *v == 0.0) {
            Some(axis) => Err(VerifyError::NominalScale {
                sensor: sensor.name(),
                axis: ["x", "y", "z"][axis],
                value: scale[axis],
                origin: if given.is_some() {
                    "given"
                } else {
                    "the diagonal of the traditional s"
                },
            }),
            None => Ok(scale),
        }
    }
}

impl Sweep {
    /// Unit of the sweep's references and errors: `deg/s`, `deg` (turned angles) or `g`.
    pub fn unit(&self) -> &'static str {
        match self.sensor {
            Sensor::Gyro if self.angles => "deg",
            s => s.input_unit(),
        }
    }

    /// Description of the input, with unit.
    pub fn input_label(&self) -> String {
        let a = ["x", "y", "z"][self.axis];
        match self.sensor {
            Sensor::Gyro if self.angles => format!("angle turned about {a} [deg]"),
            Sensor::Gyro => format!("input rate about {a} [deg/s]"),
            Sensor::Accel => format!("angle about {a} from the first position [deg]"),
        }
    }
}

/// The result of a verification.
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    /// All sweeps, gyro first, in record order.
    pub sweeps: Vec<Sweep>,
}

/// Verification rates of the x and y gyros, °/s: −300…300 in steps of 30.
pub fn xy_rates_deg_s() -> Vec<f64> {
    (-10..=10).map(|i| 30.0 * i as f64).collect()
}

/// Verification rates of the z gyro, °/s: −3600…3600 in steps of 360.
pub fn z_rates_deg_s() -> Vec<f64> {
    (-10..=10).map(|i| 360.0 * i as f64).collect()
}

/// The verification schedule: rate sweeps about x, y (x or y up, ±300 °/s) and z (z up,
/// ±3600 °/s), and for the accelerometers full turns in the three position set-ups
/// every 15° (off the calibration angles where they can be).
pub fn verification_procedure(samples_per_point: usize) -> Procedure {
    let mut points = Vec::new();
    for axis in 0..3 {
        let name = ["x", "y", "z"][axis];
        let rates = if axis == 2 {
            z_rates_deg_s()
        } else {
            xy_rates_deg_s()
        };
        for r in rates {
            points.push(TestPoint {
                label: format!("gyro_{name}/{r:+}"),
                kind: PointKind::Rate,
                rate_deg_s: unit_axis(axis) * r,
                force_g: unit_axis(axis),
            });
        }
    }
    for (down, about) in crate::procedure::POSITION_SETUPS {
        let mut plane_axes = [down, 3 - down - about];
        plane_axes.sort();
        let plane: String = plane_axes.iter().map(|&i| ["x", "y", "z"][i]).collect();
        for step in 0..24 {
            let angle = 7.5 + 15.0 * step as f64;
            points.push(TestPoint {
                label: format!("accel_{plane}/{angle:05.1}"),
                kind: PointKind::Position,
                rate_deg_s: Vector3::zeros(),
                force_g: position_force_g(down, about, angle),
            });
        }
    }
    Procedure {
        points,
        samples_per_point,
        repeats: 1,
    }
}

fn sweep_name(base: &str) -> &str {
    base.split('/').next().unwrap_or(base)
}

/// The models a verification applies, and the nominal scales of "before".
struct Models<'a> {
    coeffs: &'a Coefficients,
    gyro_inv: crate::model::DirectModel,
    accel_inv: crate::model::DirectModel,
    gyro_nominal: Vector3<f64>,
    accel_nominal: Vector3<f64>,
}

/// A point's reference: rate (°/s), turned angle (°, a `rotation` point) or force (g).
fn reference(p: &PointMean, gyro: bool) -> Vector3<f64> {
    match p.kind {
        PointKind::Rotation => p.ref_rot_deg,
        _ if gyro => p.ref_rate_deg_s,
        _ => p.ref_force_g,
    }
}

/// Raw output, its variance and both compensations of a gyro point. A `rotation`
/// point is compared by its angle: `K ∫N dt + b T` (direct) and `S⁻¹(∫N dt − c T)`
/// (traditional), with `T` its duration; before compensation `∫N dt / s`. Its noise
/// is not known from its own samples (their spread is the turn's changing rate): 0.
fn gyro_outputs(p: &PointMean, m: &Models<'_>) -> [Vector3<f64>; 4] {
    if p.kind == PointKind::Rotation {
        let t = p.duration_s;
        let d = &m.coeffs.direct.gyro;
        let n = p.gyro_integral;
        let trad = m.gyro_inv.k * n + m.gyro_inv.bias * t;
        return [n, Vector3::zeros(), d.k * n + d.bias * t, trad];
    }
    [
        p.gyro_mean,
        p.gyro_var_of_mean,
        m.coeffs.direct.gyro.apply(&p.gyro_mean),
        m.gyro_inv.apply(&p.gyro_mean),
    ]
}

/// The sweep `name` of `members` (record order).
fn sweep(name: &str, members: &[&PointMean], m: &Models<'_>, options: &EstimateOptions) -> Sweep {
    let gyro = members.iter().any(|p| p.kind != PointKind::Position);
    let angles = members.iter().all(|p| p.kind == PointKind::Rotation);
    let refs: Vec<Vector3<f64>> = members.iter().map(|p| reference(p, gyro)).collect();
    let energy = refs.iter().fold(Vector3::zeros(), |a: Vector3<f64>, r| {
        a + r.component_mul(r)
    });
    let axis = if gyro { energy.imax() } else { energy.imin() };
    let nominal_scale = if gyro {
        m.gyro_nominal
    } else {
        m.accel_nominal
    };
    let f0 = refs[0];
    let points = members
        .iter()
        .zip(&refs)
        .map(|(p, r)| {
            let ([raw, var, direct, trad], sat) = if gyro {
                (gyro_outputs(p, m), gyro::saturated(p, options))
            } else {
                let a = &p.accel_mean;
                let out = [
                    *a,
                    p.accel_var_of_mean,
                    m.coeffs.direct.accel.apply(a),
                    m.accel_inv.apply(a),
                ];
                (out, accel::saturated(p, options))
            };
            VerifyPoint {
                label: p.label.clone(),
                input: if gyro {
                    r[axis]
                } else {
                    angle_from(&f0, r, axis)
                },
                reference: *r,
                raw_error: raw.component_div(&nominal_scale) - r,
                direct_error: direct - r,
                traditional_error: trad - r,
                noise_sigma: var.map(f64::sqrt),
                saturated: sat,
            }
        })
        .collect();
    Sweep {
        name: name.to_string(),
        sensor: if gyro { Sensor::Gyro } else { Sensor::Accel },
        axis,
        points,
        nominal_scale,
        angles,
    }
}

/// Angle of force `r` from the sweep's first force `f0` about `axis`, 0 ≤ angle < 360 °.
fn angle_from(f0: &Vector3<f64>, r: &Vector3<f64>, axis: usize) -> f64 {
    let n = unit_axis(axis);
    let a = f0.cross(r).dot(&n).atan2(f0.dot(r)).to_degrees();
    if a < -1e-9 {
        a + 360.0
    } else {
        a.max(0.0)
    }
}

/// Verify `coeffs` on averaged verification points. `options` gives the full scales;
/// "before compensation" uses the diagonal of the traditional `S` as the nominal scale.
pub fn verify_points(
    points: &[PointMean],
    coeffs: &Coefficients,
    options: &EstimateOptions,
) -> Result<Verification, VerifyError> {
    verify_points_with(points, coeffs, options, &NominalScale::default())
}

/// [`verify_points`] with the nominal scale of "before compensation" given.
pub fn verify_points_with(
    points: &[PointMean],
    coeffs: &Coefficients,
    options: &EstimateOptions,
    nominal: &NominalScale,
) -> Result<Verification, VerifyError> {
    if points.is_empty() {
        return Err(VerifyError::Empty);
    }
    let gyro_nominal = nominal.resolve(Sensor::Gyro, coeffs)?;
    let accel_nominal = nominal.resolve(Sensor::Accel, coeffs)?;
    let gyro_inv = coeffs.traditional.gyro.to_direct()?;
    let accel_inv = coeffs.traditional.accel.to_direct()?;
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        let n = sweep_name(&p.base);
        if !names.contains(&n) {
            names.push(n);
        }
    }
    let models = Models {
        coeffs,
        gyro_inv,
        accel_inv,
        gyro_nominal,
        accel_nominal,
    };
    let mut sweeps: Vec<Sweep> = names
        .into_iter()
        .map(|name| {
            let members: Vec<&PointMean> = points
                .iter()
                .filter(|p| sweep_name(&p.base) == name)
                .collect();
            sweep(name, &members, &models, options)
        })
        .collect();
    sweeps.sort_by_key(|s| s.sensor == Sensor::Accel);
    Ok(Verification { sweeps })
}

/// Verify `coeffs` on a verification record read streaming ("before compensation"
/// with the diagonal of the traditional `S` as the nominal scale).
pub fn verify_record<R: BufRead>(
    reader: R,
    coeffs: &Coefficients,
    options: &EstimateOptions,
) -> Result<Verification, VerifyError> {
    verify_record_with(reader, coeffs, options, &NominalScale::default())
}

/// [`verify_record`] with the nominal scale of "before compensation" given.
pub fn verify_record_with<R: BufRead>(
    reader: R,
    coeffs: &Coefficients,
    options: &EstimateOptions,
    nominal: &NominalScale,
) -> Result<Verification, VerifyError> {
    let mut rows = RecordReader::new(reader);
    let mut acc = Accumulator::new();
    while let Some(row) = rows.next_row()? {
        acc.add(&row)?;
    }
    verify_points_with(&acc.finish(), coeffs, options, nominal)
}

/// Simulate the verification schedule on `truth` (default turntable, 45° N) and verify
/// `coeffs` on it; full scales are the truth's ranges, "before compensation" uses the
/// diagonal of the traditional `S` as the nominal scale.
pub fn verify_simulated(
    truth: &ImuTruth,
    coeffs: &Coefficients,
    samples_per_point: usize,
    seed: u64,
) -> Result<Verification, VerifyError> {
    verify_simulated_with(
        truth,
        coeffs,
        samples_per_point,
        seed,
        &NominalScale::default(),
    )
}

/// [`verify_simulated`] with the nominal scale of "before compensation" given.
pub fn verify_simulated_with(
    truth: &ImuTruth,
    coeffs: &Coefficients,
    samples_per_point: usize,
    seed: u64,
    nominal: &NominalScale,
) -> Result<Verification, VerifyError> {
    let procedure = verification_procedure(samples_per_point.max(2));
    let mut acc = Accumulator::new();
    simulate_rows(
        truth,
        &procedure,
        &TurntableConfig::default(),
        seed,
        |row| acc.add(row),
    )?;
    let options = EstimateOptions {
        latitude_deg: None,
        full_scale: ranges(truth),
        ..EstimateOptions::default()
    };
    verify_points_with(&acc.finish(), coeffs, &options, nominal)
}

/// The simulated unit's full scale: its clamping ranges (infinite for an exact unit).
fn ranges(truth: &ImuTruth) -> FullScale {
    FullScale {
        gyro: truth.gyro.range,
        accel: truth.accel.range,
    }
}

/// Simulate `procedure` on `truth` in memory (turntable at the default latitude,
/// 45° N, with Earth rate) and calibrate from it. The estimate removes the vertical
/// Earth rate and leaves out saturated points (full scale = the truth's ranges, which
/// the coefficient file then carries when they are finite).
pub fn calibrate_simulated(
    truth: &ImuTruth,
    procedure: &Procedure,
    seed: u64,
) -> Result<Calibration, EstimateError> {
    procedure.validate()?;
    let config = TurntableConfig::default();
    let mut acc = Accumulator::new();
    simulate_rows(truth, procedure, &config, seed, |row| acc.add(row))?;
    let options = EstimateOptions {
        latitude_deg: config.latitude_deg,
        full_scale: ranges(truth),
        ..EstimateOptions::default()
    };
    calibrate_points(&acc.finish(), &options)
}
