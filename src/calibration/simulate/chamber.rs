//! A thermal chamber around the turntable: the paper's procedure run at each of
//! several temperature plateaus, written as one record with `t_ns` and `temp_c`
//! (docs/formats.md §1).
//!
//! Time line (s, from the start of the record's first plateau): at each plateau the
//! chamber steps to the plateau temperature and holds it; the unit soaks for
//! [`Chamber::soak_s`], then the whole procedure (all repeats) is recorded, sample
//! after sample at the turntable's rate with no gaps; then the next plateau starts.
//! The die temperature follows the chamber with a first-order lag of
//! [`Chamber::die_time_constant_s`] (from [`Chamber::start_c`] at time 0); the truth of
//! each sample is [`ThermalTruth::at`] the die temperature. The `temp_c` column is
//! what the [`TemperatureSensor`](super::thermal::TemperatureSensor) reads: a
//! first-order lag of `lag_s` behind the die, plus its noise, quantized. Both lags are
//! evaluated in closed form, so a soak of hours costs nothing.
//!
//! Labels: the procedure's label of each point (with its `@k` repeat suffix) prefixed
//! with the plateau, `p{k}{T:+}C/` — `p1-20C/xup/static@3` is the x-up static point of
//! repeat 3 at the first plateau, −20 °C. [`split_plateau`] takes it apart. Rate pairs
//! must be formed among the points of one plateau.

use super::thermal::ThermalTruth;
use super::turntable::{run_procedure, sample_period_s, Measured, TurntableConfig};
use crate::atomic_file::AtomicFile;
use crate::procedure::Procedure;
use crate::record::{RecordColumns, RecordWriter, Row};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::io::{self, Write};
use std::path::Path;
use thiserror::Error;

/// Lowest and highest plateau accepted, °C (beyond any MEMS unit's rating).
pub const PLATEAU_LIMITS_C: [f64; 2] = [-100.0, 200.0];

/// A chamber schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Chamber {
    /// Plateau temperatures in the order they are run, °C.
    pub plateaus_c: Vec<f64>,
    /// Time each plateau is held before its procedure starts, s.
    pub soak_s: f64,
    /// Time constant of the die temperature behind the chamber's, s (0: the die
    /// follows at once).
    pub die_time_constant_s: f64,
    /// Die (and sensor) temperature at time 0, °C.
    pub start_c: f64,
}

impl Default for Chamber {
    /// Plateaus −20, 5, 30, 55 °C (4 plateaus: enough for degree 3), a 1 h soak at a
    /// 5 min die time constant (12 time constants: the die is within 1e-5 of the step
    /// when recording starts), starting from 25 °C.
    fn default() -> Self {
        Self {
            plateaus_c: vec![-20.0, 5.0, 30.0, 55.0],
            soak_s: 3600.0,
            die_time_constant_s: 300.0,
            start_c: 25.0,
        }
    }
}

/// Errors of a chamber schedule; each names the field.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ChamberError {
    /// No plateau.
    #[error("chamber: no plateaus (give at least one temperature, °C)")]
    NoPlateaus,
    /// A plateau is not finite or beyond [`PLATEAU_LIMITS_C`].
    #[error("chamber: plateau {index} = {value} °C must be finite and within {} ..= {} °C", PLATEAU_LIMITS_C[0], PLATEAU_LIMITS_C[1])]
    Plateau {
        /// 1-based plateau.
        index: usize,
        /// Its value, °C.
        value: f64,
    },
    /// A time or the start temperature is not usable.
    #[error("chamber: {field} = {value} must be finite and not negative")]
    Field {
        /// `soak_s`, `die_time_constant_s` or `start_c`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

impl Chamber {
    /// Check the schedule.
    pub fn validate(&self) -> Result<(), ChamberError> {
        if self.plateaus_c.is_empty() {
            return Err(ChamberError::NoPlateaus);
        }
        let [lo, hi] = PLATEAU_LIMITS_C;
        for (i, &p) in self.plateaus_c.iter().enumerate() {
            if !(lo..=hi).contains(&p) {
                return Err(ChamberError::Plateau {
                    index: i + 1,
                    value: p,
                });
            }
        }
        for (field, value) in [
            ("soak_s", self.soak_s),
            ("die_time_constant_s", self.die_time_constant_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ChamberError::Field { field, value });
            }
        }
        if !(lo..=hi).contains(&self.start_c) {
            return Err(ChamberError::Field {
                field: "start_c",
                value: self.start_c,
            });
        }
        Ok(())
    }

    /// `[lowest, highest]` plateau, °C.
    pub fn range_c(&self) -> [f64; 2] {
        let lo = self
            .plateaus_c
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .plateaus_c
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        [lo, hi]
    }
}

/// The record label of a point's `label` (with its repeat suffix) at plateau `k`
/// (1-based) of temperature `plateau_c`.
pub fn plateau_label(k: usize, plateau_c: f64, label: &str) -> String {
    format!("p{k}{plateau_c:+}C/{label}")
}

/// A thermal record's label taken apart: (plateau number, 1-based; plateau °C; the
/// procedure's label with its repeat suffix). `None` if it is not such a label.
pub fn split_plateau(label: &str) -> Option<(usize, f64, &str)> {
    let rest = label.strip_prefix('p')?;
    let (head, tail) = rest.split_once("C/")?;
    let sign = head.find(['+', '-'])?;
    let k: usize = head[..sign].parse().ok()?;
    let t: f64 = head[sign..].parse().ok()?;
    (k >= 1 && t.is_finite()).then_some((k, t, tail))
}

/// `e^(−s/τ)`; 0 for an instant response (`τ = 0`).
fn decay(s: f64, tau: f64) -> f64 {
    if tau > 0.0 {
        (-s / tau).exp()
    } else {
        0.0
    }
}

/// The die and the sensor's lagged temperature through one plateau, in closed form.
#[derive(Debug, Clone, Copy)]
struct Plateau {
    /// Plateau temperature, °C.
    target_c: f64,
    /// Die − target at the plateau's start, °C.
    die0: f64,
    /// Lagged sensor − target at the plateau's start, °C.
    lag0: f64,
    /// Die time constant, s.
    tau: f64,
    /// Sensor lag, s.
    lambda: f64,
}

impl Plateau {
    /// (die, lagged sensor) temperatures `s` seconds into the plateau, °C. The die
    /// `x = P + D e^(−s/τ)` drives the sensor `y' = (x − y)/λ`, whose solution is
    /// `y = P + A e^(−s/τ) + (E − A) e^(−s/λ)` with `A = D τ/(τ − λ)`, or
    /// `y = P + (E + D s/λ) e^(−s/λ)` when `τ = λ`.
    fn at(&self, s: f64) -> (f64, f64) {
        let (p, d, e) = (self.target_c, self.die0, self.lag0);
        let die = p + d * decay(s, self.tau);
        if self.lambda <= 0.0 {
            return (die, die);
        }
        let lagged = if (self.tau - self.lambda).abs() <= 1e-9 * self.lambda {
            p + (e + d * s / self.lambda) * decay(s, self.lambda)
        } else {
            let a = d * self.tau / (self.tau - self.lambda);
            p + a * decay(s, self.tau) + (e - a) * decay(s, self.lambda)
        };
        (die, lagged)
    }
}

/// Simulate the procedure at every plateau of `chamber` (module docs), handing each
/// row (with `t_ns` and `temp_c`) to `sink` in order. The chamber must be valid
/// ([`Chamber::validate`]; the write functions check it).
pub fn simulate_thermal_rows<E>(
    truth: &ThermalTruth,
    procedure: &Procedure,
    chamber: &Chamber,
    config: &TurntableConfig,
    seed: u64,
    mut sink: impl FnMut(&Row<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let mut rng = StdRng::seed_from_u64(seed);
    let dt = sample_period_s(config);
    let sensor = truth.sensor;
    let (mut die, mut lagged) = (chamber.start_c, chamber.start_c);
    let mut start_s = 0.0;
    for (i, &target_c) in chamber.plateaus_c.iter().enumerate() {
        let plateau = Plateau {
            target_c,
            die0: die - target_c,
            lag0: lagged - target_c,
            tau: chamber.die_time_constant_s,
            lambda: sensor.lag_s,
        };
        let mut n = 0u64;
        run_procedure(
            procedure,
            config,
            &mut rng,
            |point, repeat| plateau_label(i + 1, target_c, &procedure.record_label(point, repeat)),
            |rng, rate, force| {
                let s = chamber.soak_s + n as f64 * dt;
                n += 1;
                let (die_c, lagged_c) = plateau.at(s);
                let unit = truth.at(die_c);
                let (gyro_raw, accel_raw) = unit.measure(rate, force, rng);
                let z = if sensor.noise_sigma_c > 0.0 {
                    StandardNormal.sample(rng)
                } else {
                    0.0
                };
                Measured {
                    gyro_raw,
                    accel_raw,
                    t_ns: Some(((start_s + s) * 1e9).round() as u64),
                    temp_c: Some(sensor.read(lagged_c, z)),
                }
            },
            &mut sink,
        )?;
        let end_s = chamber.soak_s + n as f64 * dt;
        (die, lagged) = plateau.at(end_s);
        start_s += end_s;
    }
    Ok(())
}

/// Simulate the thermal record and write it (header with `t_ns,temp_c`, `comments`
/// as `#` lines). An invalid chamber is refused (`InvalidInput`, the field named).
pub fn write_thermal_record<W: Write>(
    truth: &ThermalTruth,
    procedure: &Procedure,
    chamber: &Chamber,
    config: &TurntableConfig,
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    chamber
        .validate()
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    let columns = RecordColumns {
        t_ns: true,
        temp_c: true,
        ..RecordColumns::NONE
    };
    let mut w = RecordWriter::with_columns(out, comments, columns)?;
    simulate_thermal_rows(truth, procedure, chamber, config, seed, |row| {
        w.write_row(row)
    })?;
    Ok(w.into_inner())
}

/// [`write_thermal_record`] into the file `path`, atomically (an existing file is
/// replaced only when the new one is complete).
pub fn write_thermal_record_file(
    path: &Path,
    truth: &ThermalTruth,
    procedure: &Procedure,
    chamber: &Chamber,
    config: &TurntableConfig,
    seed: u64,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_thermal_record(
        truth,
        procedure,
        chamber,
        config,
        seed,
        file.writer(),
        comments,
    )?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plateau_labels_take_apart() {
        let l = plateau_label(1, -20.0, "xup/+6@3");
        assert_eq!(l, "p1-20C/xup/+6@3");
        assert_eq!(split_plateau(&l), Some((1, -20.0, "xup/+6@3")));
        let l = plateau_label(12, 27.5, "zdown/015");
        assert_eq!(split_plateau(&l), Some((12, 27.5, "zdown/015")));
        assert_eq!(split_plateau("xup/static@2"), None);
        assert!(crate::procedure::label_problem(&plateau_label(3, 55.0, "a")).is_none());
    }

    #[test]
    fn the_lagged_sensor_solves_its_equation() {
        for (tau, lambda) in [(300.0, 2.0), (5.0, 5.0), (0.0, 3.0), (10.0, 0.0)] {
            let p = Plateau {
                target_c: 30.0,
                die0: -50.0,
                lag0: -40.0,
                tau,
                lambda,
            };
            // Integrate y' = (x − y)/λ with small steps and compare.
            let (mut y, h) = (p.at(0.0).1, 1e-4);
            for i in 0..100_000 {
                let s = (i as f64 + 0.5) * h;
                if lambda > 0.0 {
                    y += (p.at(s).0 - y) / lambda * h;
                } else {
                    y = p.at(s + 0.5 * h).0;
                }
            }
            assert!((y - p.at(10.0).1).abs() < 1e-3, "{tau} {lambda}: {y}");
        }
    }

    #[test]
    fn a_bad_chamber_names_its_field() {
        let mut c = Chamber::default();
        c.plateaus_c[2] = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("plateau 3"));
        let c = Chamber {
            soak_s: -1.0,
            ..Chamber::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("soak_s"));
        assert!(Chamber {
            plateaus_c: vec![],
            ..Chamber::default()
        }
        .validate()
        .is_err());
    }
}
