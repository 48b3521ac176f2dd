//! A hand-held calibration session: six holds with a known body axis up (`position`
//! points: +z, −z, +x, −x, +y, −y) and one turn per body axis through a known angle
//! at a varying rate (`rotation` points), written as a §1 record with `t_ns` and
//! `ref_rot_*` — what a person does with a unit, a cube-shaped fixture and a table
//! top, with no turntable and no rate pairs.
//!
//! A turn about body axis `e` starts at rest in the hold before it and lasts `T`:
//! rate `ω(t) = (θ/T) (1 − cos 2πt/T) + 0.3 (θ/T) sin 4πt/T` (°/s; it starts and
//! ends at rest, wobbles, and integrates to θ exactly). The body has turned by
//! `φ(t) = ∫ω` about `e`, so gravity's reaction and Earth rate, fixed in space, turn
//! by `−φ` in the body frame. Samples are at `t_k = k / rate` from 0 to `T`
//! inclusive, so a point's trapezoid integral covers the whole turn.

use super::truth::ImuTruth;
use super::turntable::earth_rate_body_deg_s;
use crate::atomic_file::AtomicFile;
use crate::procedure::PointKind;
use crate::record::{RecordColumns, RecordWriter, Row};
use nalgebra::{Rotation3, Unit, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::f64::consts::PI;
use std::io::{self, Write};
use std::path::Path;

/// How the session is done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandheldConfig {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Length of each hold, s.
    pub hold_s: f64,
    /// Length of each turn, s.
    pub rotation_s: f64,
    /// Angle of each turn, ° (360: back to the starting orientation).
    pub rotation_deg: f64,
    /// Time between points (re-placing the unit), s; not recorded.
    pub gap_s: f64,
    /// Latitude in degrees north; `None` = no Earth rate.
    pub latitude_deg: Option<f64>,
    /// How many times the whole session is done (labels `@k` when more than one).
    pub repeats: usize,
}

impl Default for HandheldConfig {
    /// 200 Hz, 10 s holds, 4 s turns of 360°, 45° N, one session.
    fn default() -> Self {
        Self {
            sample_rate_hz: 200.0,
            hold_s: 10.0,
            rotation_s: 4.0,
            rotation_deg: 360.0,
            gap_s: 3.0,
            latitude_deg: Some(45.0),
            repeats: 1,
        }
    }
}

/// One point of the session.
enum Step {
    /// At rest with this body axis up.
    Hold(&'static str, Vector3<f64>),
    /// A turn about this body axis, starting with the given axis up.
    Turn(&'static str, Vector3<f64>, Vector3<f64>),
}

fn steps() -> Vec<Step> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    vec![
        Step::Hold("hold/zup", z),
        Step::Turn("turn/x", x, z),
        Step::Hold("hold/zdown", -z),
        Step::Hold("hold/xup", x),
        Step::Turn("turn/y", y, x),
        Step::Hold("hold/xdown", -x),
        Step::Hold("hold/yup", y),
        Step::Turn("turn/z", z, y),
        Step::Hold("hold/ydown", -y),
    ]
}

/// Rate of a turn through `angle` in `t_total` at time `t`, °/s, and the angle
/// turned so far, °.
pub(super) fn profile(angle: f64, t_total: f64, t: f64) -> (f64, f64) {
    let a = angle / t_total;
    let u = 2.0 * PI * t / t_total;
    let rate = a * (1.0 - u.cos()) + 0.3 * a * (2.0 * u).sin();
    let turned = a * (t - t_total / (2.0 * PI) * u.sin())
        + 0.3 * a * t_total / (4.0 * PI) * (1.0 - (2.0 * u).cos());
    (rate, turned)
}

/// A step's plan: its name, kind, sample count, up (body frame), the turn's axis
/// (`None` for a hold) and its angle, °.
type StepPlan = (
    &'static str,
    PointKind,
    usize,
    Vector3<f64>,
    Option<Vector3<f64>>,
    f64,
);

/// Plan a step at the sample interval `dt` (s): a hold of `hold_s` or a turn of
/// `rotation_s` through `rotation_deg`.
fn step_plan(step: Step, config: &HandheldConfig, dt: f64) -> StepPlan {
    match step {
        Step::Hold(name, up) => {
            let n = (config.hold_s / dt).round().max(2.0) as usize;
            (name, PointKind::Position, n, up, None, 0.0)
        }
        Step::Turn(name, axis, up) => {
            let n = (config.rotation_s / dt).round().max(2.0) as usize + 1;
            (
                name,
                PointKind::Rotation,
                n,
                up,
                Some(axis),
                config.rotation_deg,
            )
        }
    }
}

/// The body rate (°/s) and specific force (g) at `t` (s) into a step: at rest
/// `earth0` and `up`; in a turn through `angle` (°) over `t_total` (s) about `axis`,
/// the turn's rate plus Earth rate and gravity turned back by the angle so far.
fn motion_at(
    axis: Option<Vector3<f64>>,
    angle: f64,
    t_total: f64,
    t: f64,
    earth0: &Vector3<f64>,
    up: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    match axis {
        None => (*earth0, *up),
        Some(e) => {
            let (w, turned) = profile(angle, t_total, t);
            let back = Rotation3::from_axis_angle(&Unit::new_normalize(e), -turned.to_radians());
            (e * w + back * earth0, back * up)
        }
    }
}

/// Simulate the session, handing each row to `sink` in order.
pub fn simulate_rows<E>(
    truth: &ImuTruth,
    config: &HandheldConfig,
    seed: u64,
    mut sink: impl FnMut(&Row<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let mut rng = StdRng::seed_from_u64(seed);
    let dt = 1.0 / config.sample_rate_hz.max(1.0);
    let mut clock_s = 0.0;
    let earth_at = |up: &Vector3<f64>| {
        config
            .latitude_deg
            .map_or_else(Vector3::zeros, |lat| earth_rate_body_deg_s(up, lat))
    };
    for repeat in 1..=config.repeats.max(1) {
        for step in steps() {
            let (name, kind, n, up, axis, angle) = step_plan(step, config, dt);
            let label = if config.repeats > 1 {
                format!("{name}@{repeat}")
            } else {
                name.to_string()
            };
            let earth0 = earth_at(&up);
            let t_total = (n - 1) as f64 * dt;
            for k in 0..n {
                let t = k as f64 * dt;
                let (rate, force) = motion_at(axis, angle, t_total, t, &earth0, &up);
                let (gyro_raw, accel_raw) = truth.measure(&rate, &force, &mut rng);
                let row = Row {
                    line: 0,
                    point: &label,
                    kind,
                    ref_rate_deg_s: Vector3::zeros(),
                    ref_force_g: up,
                    gyro_raw,
                    accel_raw,
                    t_ns: Some(((clock_s + t) * 1e9).round() as u64),
                    temp_c: None,
                    ref_rot_deg: axis.map_or_else(Vector3::zeros, |e| e * angle),
                };
                sink(&row)?;
            }
            clock_s += t_total + config.gap_s;
        }
    }
    Ok(())
}

/// Simulate the session and write it as a record (`t_ns` and `ref_rot_*` columns).
pub fn write_record<W: Write>(
    truth: &ImuTruth,
    config: &HandheldConfig,
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    let columns = RecordColumns {
        t_ns: true,
        ref_rot: true,
        ..RecordColumns::NONE
    };
    let mut w = RecordWriter::with_columns(out, comments, columns)?;
    simulate_rows(truth, config, seed, |row| w.write_row(row))?;
    Ok(w.into_inner())
}

/// Simulate the session into the record file `path`, atomically.
pub fn write_record_file(
    path: &Path,
    truth: &ImuTruth,
    config: &HandheldConfig,
    seed: u64,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_record(truth, config, seed, file.writer(), comments)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_starts_and_ends_at_rest_and_turns_the_angle() {
        let (w0, a0) = profile(360.0, 4.0, 0.0);
        let (w1, a1) = profile(360.0, 4.0, 4.0);
        assert!(w0.abs() < 1e-12 && a0.abs() < 1e-12);
        assert!(w1.abs() < 1e-9 && (a1 - 360.0).abs() < 1e-9);
        // The angle is the integral of the rate (midpoint check).
        let h = 1e-5;
        let (w, _) = profile(360.0, 4.0, 1.3);
        let d = (profile(360.0, 4.0, 1.3 + h).1 - profile(360.0, 4.0, 1.3 - h).1) / (2.0 * h);
        assert!((d - w).abs() < 1e-5, "{d} vs {w}");
    }
}
