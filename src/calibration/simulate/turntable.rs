//! The turntable: runs a [`Procedure`] on a simulated unit and produces record rows.
//!
//! For each repeat, point and sample, the true input is the reference rate plus Earth
//! rate in the body frame, and the reference specific force; the raw outputs come from
//! [`TriadTruth::measure`](super::truth::TriadTruth::measure) (noise, quantization,
//! saturation). The record's `ref_w*` excludes Earth rate (docs/formats.md).
//!
//! Earth rate at latitude φ is `Ω_E (cos φ · north + sin φ · up)`. Up is the direction
//! of the reference force; the set-up's heading is fixed by convention: north is the
//! horizontal projection of the first body axis among x, y, z that is not within 25°
//! of vertical. While the table turns at rate `w`, Earth-fixed vectors turn by `−w t`
//! in the body frame (samples at `sample_rate_hz`, each point starting at angle 0).

use super::truth::ImuTruth;
use crate::atomic_file::AtomicFile;
use crate::procedure::{Procedure, TestPoint};
use crate::record::{RecordWriter, Row};
use crate::units::EARTH_RATE_DEG_S;
use nalgebra::{Rotation3, Unit, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use std::io::{self, Write};
use std::path::Path;

/// Where and how fast the turntable records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurntableConfig {
    /// Latitude in degrees north; `None` = no Earth rate.
    pub latitude_deg: Option<f64>,
    /// Sample rate of the recording, Hz.
    pub sample_rate_hz: f64,
}

/// Default latitude of the simulated turntable, degrees north.
pub const DEFAULT_LATITUDE_DEG: f64 = 45.0;

impl Default for TurntableConfig {
    /// 45° N, 100 Hz.
    fn default() -> Self {
        Self {
            latitude_deg: Some(DEFAULT_LATITUDE_DEG),
            sample_rate_hz: 100.0,
        }
    }
}

/// Earth rate in the body frame at the start of a point whose up direction is `up`
/// (a unit vector, body frame), °/s.
pub fn earth_rate_body_deg_s(up: &Vector3<f64>, latitude_deg: f64) -> Vector3<f64> {
    let lat = latitude_deg.to_radians();
    let norm = up.norm();
    if norm < 1e-12 {
        return Vector3::zeros();
    }
    let u = up / norm;
    let e = (0..3)
        .map(|i| {
            let mut v = Vector3::zeros();
            v[i] = 1.0;
            v
        })
        .find(|e| e.dot(&u).abs() < 0.9)
        .unwrap_or_else(Vector3::x);
    let north = (e - u * e.dot(&u)).normalize();
    (north * lat.cos() + u * lat.sin()) * EARTH_RATE_DEG_S
}

/// Simulate the whole procedure (all repeats), handing each row to `sink` in order.
/// Labels carry the repeat as `@k` when there are several repeats. A sample rate that
/// is not a positive finite number is taken as no turning between samples.
pub fn simulate_rows<E>(
    truth: &ImuTruth,
    procedure: &Procedure,
    config: &TurntableConfig,
    seed: u64,
    sink: impl FnMut(&Row<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let mut rng = StdRng::seed_from_u64(seed);
    run_procedure(
        procedure,
        config,
        &mut rng,
        |point, repeat| procedure.record_label(point, repeat),
        |rng, rate, force| {
            let (gyro_raw, accel_raw) = truth.measure(rate, force, rng);
            Measured {
                gyro_raw,
                accel_raw,
                t_ns: None,
                temp_c: None,
            }
        },
        sink,
    )
}

/// One sample's outputs, as a [`run_procedure`] caller's sensor gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Measured {
    /// Raw gyro outputs.
    pub gyro_raw: Vector3<f64>,
    /// Raw accelerometer outputs.
    pub accel_raw: Vector3<f64>,
    /// The `t_ns` column, if written.
    pub t_ns: Option<u64>,
    /// The `temp_c` column, if written.
    pub temp_c: Option<f64>,
}

/// The turntable loop shared by the constant and the thermal simulations: for each
/// repeat, point and sample, the true input (reference rate plus Earth rate turned by
/// the table, °/s; reference force, g) goes to `measure` — called once per sample, in
/// record order, so it can keep time — and the row to `sink`. `label` names a point
/// in a repeat.
pub(crate) fn run_procedure<E>(
    procedure: &Procedure,
    config: &TurntableConfig,
    rng: &mut StdRng,
    label: impl Fn(&TestPoint, usize) -> String,
    mut measure: impl FnMut(&mut StdRng, &Vector3<f64>, &Vector3<f64>) -> Measured,
    mut sink: impl FnMut(&Row<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let dt = sample_period_s(config);
    for repeat in 1..=procedure.repeats {
        for point in &procedure.points {
            let label = label(point, repeat);
            let earth0 = config
                .latitude_deg
                .map(|lat| earth_rate_body_deg_s(&point.force_g, lat))
                .unwrap_or_else(Vector3::zeros);
            let w = point.rate_deg_s;
            let axis = (w.norm() > 0.0).then(|| Unit::new_normalize(w));
            for j in 0..procedure.samples_per_point {
                let earth = match axis {
                    Some(a) => {
                        let angle = -(w.norm() * j as f64 * dt).to_radians();
                        Rotation3::from_axis_angle(&a, angle) * earth0
                    }
                    None => earth0,
                };
                let rate = w + earth;
                let m = measure(rng, &rate, &point.force_g);
                let row = Row {
                    line: 0,
                    point: &label,
                    kind: point.kind,
                    ref_rate_deg_s: w,
                    ref_force_g: point.force_g,
                    gyro_raw: m.gyro_raw,
                    accel_raw: m.accel_raw,
                    t_ns: m.t_ns,
                    temp_c: m.temp_c,
                    ref_rot_deg: Vector3::zeros(),
                };
                sink(&row)?;
            }
        }
    }
    Ok(())
}

/// Time between samples, s; 0 when the sample rate is not a positive finite number.
pub(crate) fn sample_period_s(config: &TurntableConfig) -> f64 {
    if config.sample_rate_hz.is_finite() && config.sample_rate_hz > 0.0 {
        1.0 / config.sample_rate_hz
    } else {
        0.0
    }
}

/// Simulate the procedure and write it as a record (header, `comments` as `#` lines).
pub fn write_record<W: Write>(
    truth: &ImuTruth,
    procedure: &Procedure,
    config: &TurntableConfig,
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    let mut w = RecordWriter::new(out, comments)?;
    simulate_rows(truth, procedure, config, seed, |row| w.write_row(row))?;
    Ok(w.into_inner())
}

/// Simulate the procedure into the record file `path`, atomically: the file is written
/// beside it and renamed over it only when complete, so a failed run leaves an
/// existing file as it was.
pub fn write_record_file(
    path: &Path,
    truth: &ImuTruth,
    procedure: &Procedure,
    config: &TurntableConfig,
    seed: u64,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_record(truth, procedure, config, seed, file.writer(), comments)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn earth_rate_has_the_latitude_split() {
        let up = Vector3::z();
        let w = earth_rate_body_deg_s(&up, 45.0);
        assert!((w.norm() - EARTH_RATE_DEG_S).abs() < 1e-15);
        assert!((w.z - EARTH_RATE_DEG_S * 45f64.to_radians().sin()).abs() < 1e-15);
        // At the north pole Earth rate is all vertical.
        let pole = earth_rate_body_deg_s(&Vector3::new(-1.0, 0.0, 0.0), 90.0);
        assert!((pole - Vector3::new(-EARTH_RATE_DEG_S, 0.0, 0.0)).norm() < 1e-15);
    }
}
