//! An ArduPilot-style static warm-up: the unit still in one position (default z up)
//! while its die warms from cold, logged as a continuous raw log with `temp_c`
//! (docs/formats.md §6). The second procedure of the calibration over temperature,
//! for the bias-only case ([`crate::estimate::warm_up`]).
//!
//! The die temperature ramps linearly from [`WarmUp::start_c`] to [`WarmUp::end_c`]
//! over [`WarmUp::duration_s`]; each sample's truth is [`ThermalTruth::at`] it. The
//! temperature sensor lags it (first order, `lag_s`, starting at the die temperature):
//! on a ramp of `r` °C/s the reading settles `r · lag_s` behind, which the estimate
//! corrects. The gyro input is Earth rate at the position (none without a latitude),
//! the accelerometer input the reaction to gravity, [`WarmUp::force_g`].

use super::thermal::ThermalTruth;
use super::turntable::earth_rate_body_deg_s;
use crate::atomic_file::AtomicFile;
use crate::raw_log::{RawLogWriter, RawSample};
use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::io::{self, Write};
use std::path::Path;
use thiserror::Error;

/// A warm-up run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmUp {
    /// Die temperature at the start, °C.
    pub start_c: f64,
    /// Die temperature at the end, °C.
    pub end_c: f64,
    /// Length of the log, s.
    pub duration_s: f64,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Reference specific force of the position, body frame, g (+1 g on the axis
    /// pointing up).
    pub force_g: Vector3<f64>,
    /// Latitude, degrees north, for Earth rate in the gyro input; `None`: none.
    pub latitude_deg: Option<f64>,
}

impl Default for WarmUp {
    /// −10 → 60 °C over 10 min at 100 Hz, z up, 45° N.
    fn default() -> Self {
        Self {
            start_c: -10.0,
            end_c: 60.0,
            duration_s: 600.0,
            rate_hz: 100.0,
            force_g: Vector3::z(),
            latitude_deg: Some(super::turntable::DEFAULT_LATITUDE_DEG),
        }
    }
}

/// Errors of a warm-up's parameters; each names the field.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum WarmUpError {
    /// A temperature is not finite or beyond the chamber's limits.
    #[error("warm-up: {field} = {value} °C must be finite and within {} ..= {} °C", super::chamber::PLATEAU_LIMITS_C[0], super::chamber::PLATEAU_LIMITS_C[1])]
    Temperature {
        /// `start_c` or `end_c`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The duration or the rate is not a positive finite number, or the log would
    /// have fewer than 2 or more than 10⁹ samples.
    #[error("warm-up: {field} = {value} must be a positive finite number giving 2 to 1e9 samples")]
    Timing {
        /// `duration_s` or `rate_hz`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The force is not finite.
    #[error("warm-up: force_g must be finite")]
    Force,
}

impl WarmUp {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), WarmUpError> {
        let [lo, hi] = super::chamber::PLATEAU_LIMITS_C;
        for (field, value) in [("start_c", self.start_c), ("end_c", self.end_c)] {
            if !(lo..=hi).contains(&value) {
                return Err(WarmUpError::Temperature { field, value });
            }
        }
        for (field, value) in [("duration_s", self.duration_s), ("rate_hz", self.rate_hz)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(WarmUpError::Timing { field, value });
            }
        }
        let n = self.duration_s * self.rate_hz;
        if !(2.0..=1e9).contains(&n) {
            return Err(WarmUpError::Timing {
                field: "duration_s",
                value: self.duration_s,
            });
        }
        if self.force_g.iter().any(|x| !x.is_finite()) {
            return Err(WarmUpError::Force);
        }
        Ok(())
    }

    /// Number of samples of the log.
    pub fn samples(&self) -> u64 {
        (self.duration_s * self.rate_hz).round() as u64
    }

    /// Ramp rate, °C/s.
    pub fn ramp_c_per_s(&self) -> f64 {
        (self.end_c - self.start_c) / self.duration_s
    }

    /// (die, lagged sensor) temperature at `t_s`, °C: the ramp `T = T0 + r t` through
    /// the lag `y' = (T − y)/λ` from `y(0) = T0` gives `y = T − r λ (1 − e^(−t/λ))`.
    pub fn temperatures_at(&self, t_s: f64, lag_s: f64) -> (f64, f64) {
        let r = self.ramp_c_per_s();
        let die = self.start_c + r * t_s;
        let behind = if lag_s > 0.0 {
            r * lag_s * (1.0 - (-t_s / lag_s).exp())
        } else {
            0.0
        };
        (die, die - behind)
    }
}

/// Simulate the warm-up, handing each sample (with `temp_c`) to `sink` in order. The
/// parameters must be valid ([`WarmUp::validate`]; the write functions check it).
pub fn simulate_warm_up<E>(
    truth: &ThermalTruth,
    warm: &WarmUp,
    seed: u64,
    mut sink: impl FnMut(&RawSample) -> Result<(), E>,
) -> Result<(), E> {
    let mut rng = StdRng::seed_from_u64(seed);
    let rate = warm
        .latitude_deg
        .map(|lat| earth_rate_body_deg_s(&warm.force_g, lat))
        .unwrap_or_else(Vector3::zeros);
    let dt = 1.0 / warm.rate_hz;
    for i in 0..warm.samples() {
        let t_s = i as f64 * dt;
        let (die, lagged) = warm.temperatures_at(t_s, truth.sensor.lag_s);
        let unit = truth.at(die);
        let gyro = unit.gyro.measure(&rate, &mut rng);
        let accel = unit.accel.measure(&warm.force_g, &mut rng);
        let z = if truth.sensor.noise_sigma_c > 0.0 {
            StandardNormal.sample(&mut rng)
        } else {
            0.0
        };
        sink(&RawSample {
            line: 0,
            t_ns: (t_s * 1e9).round() as u64,
            gyro_raw: gyro.into(),
            accel_raw: accel.into(),
            temp_c: Some(truth.sensor.read(lagged, z)),
        })?;
    }
    Ok(())
}

/// Simulate the warm-up and write it as a raw log with `temp_c` (`comments` as `#`
/// lines). Invalid parameters are refused (`InvalidInput`, the field named).
pub fn write_warm_up_log<W: Write>(
    truth: &ThermalTruth,
    warm: &WarmUp,
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    warm.validate()
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    let mut w = RawLogWriter::new(out, comments, true)?;
    simulate_warm_up(truth, warm, seed, |s| w.write_sample(s))?;
    Ok(w.into_inner())
}

/// [`write_warm_up_log`] into the file `path`, atomically.
pub fn write_warm_up_file(
    path: &Path,
    truth: &ThermalTruth,
    warm: &WarmUp,
    seed: u64,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_warm_up_log(truth, warm, seed, file.writer(), comments)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reading_settles_ramp_times_lag_behind() {
        let w = WarmUp::default();
        let (die, read) = w.temperatures_at(300.0, 2.0);
        assert!((die - 25.0).abs() < 1e-12);
        assert!((die - read - w.ramp_c_per_s() * 2.0).abs() < 1e-12);
        assert_eq!(w.temperatures_at(0.0, 2.0), (-10.0, -10.0));
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let w = WarmUp {
            duration_s: 0.0,
            ..WarmUp::default()
        };
        assert!(w.validate().unwrap_err().to_string().contains("duration_s"));
        let w = WarmUp {
            end_c: f64::INFINITY,
            ..WarmUp::default()
        };
        assert!(w.validate().unwrap_err().to_string().contains("end_c"));
    }
}
