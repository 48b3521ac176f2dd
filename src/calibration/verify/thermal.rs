//! Verification over temperature: the Table 3 comparison at each calibration plateau
//! and at the temperatures halfway between them, for a single-temperature calibration
//! (the plateau nearest `t_ref`, format /1) and for the calibration over temperature
//! (format /2, evaluated at each temperature), on a simulated thermal unit.
//!
//! Both calibrations come from the same simulated thermal record (the procedure run at
//! every chamber plateau, [`simulate_thermal_rows`], `temp_c` as the unit's sensor
//! reads it); at every verification temperature the verification schedule is
//! simulated once and both coefficient sets are applied to the same samples.

use super::{verification_procedure, verify_points_with, NominalScale, Verification, VerifyError};
use crate::coeffs::Coefficients;
use crate::estimate::thermal::{
    calibrate_any, AnyCalibration, ThermalCalibration, ThermalError, ThermalOptions,
};
use crate::estimate::EstimateError;
use crate::estimate::{Accumulator, EstimateOptions};
use crate::model::Sensor;
use crate::procedure::Procedure;
use crate::sensor::FullScale;
use crate::simulate::chamber::{simulate_thermal_rows, Chamber};
use crate::simulate::thermal::ThermalTruth;
use crate::simulate::truth::ImuTruth;
use crate::simulate::turntable::{simulate_rows, TurntableConfig};
use std::fmt::Write;

/// Largest |error| over all sweeps and output axes of one sensor (°/s or g).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorstErrors {
    /// Before compensation.
    pub raw: f64,
    /// After the direct compensation.
    pub direct: f64,
    /// After the traditional compensation.
    pub traditional: f64,
}

/// Both sensors' worst errors of one coefficient set at one temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorErrors {
    /// Gyro, °/s.
    pub gyro: WorstErrors,
    /// Accelerometer, g.
    pub accel: WorstErrors,
}

/// One verification temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct TemperatureRow {
    /// Temperature, °C.
    pub temp_c: f64,
    /// Whether it is a calibration plateau (otherwise halfway between two).
    pub plateau: bool,
    /// Single-temperature calibration (/1).
    pub single: SensorErrors,
    /// Calibration over temperature (/2 at this temperature).
    pub thermal: SensorErrors,
    /// The full Table 3 of the thermal calibration here.
    pub thermal_verification: Verification,
    /// The full Table 3 of the single-temperature calibration here.
    pub single_verification: Verification,
}

/// The result of a verification over temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalVerification {
    /// The calibration over temperature.
    pub calibration: ThermalCalibration,
    /// Its coefficient file (/2).
    pub thermal_coeffs: Coefficients,
    /// The single-temperature coefficient file (/1, the plateau nearest `t_ref`).
    pub single_coeffs: Coefficients,
    /// Plateaus and midpoints, in order of temperature.
    pub rows: Vec<TemperatureRow>,
}

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalVerifyConfig {
    /// The chamber schedule of the calibration record (two plateaus or more).
    pub chamber: Chamber,
    /// Calibration procedure run at every plateau.
    pub procedure: Procedure,
    /// Samples per verification point (≥ 2).
    pub verify_samples_per_point: usize,
    /// Seed of the calibration; the verification at temperature i uses seed + 1000 + i.
    pub seed: u64,
    /// Degree and plateau tolerance of the calibration.
    pub thermal: ThermalOptions,
}

fn worst(v: &Verification, sensor: Sensor) -> WorstErrors {
    let rows: Vec<_> = v
        .summary()
        .into_iter()
        .filter(|r| r.sensor == sensor)
        .collect();
    let max = |f: fn(&super::table::SummaryRow) -> f64| rows.iter().map(f).fold(0.0, f64::max);
    WorstErrors {
        raw: max(|r| r.raw.max_abs),
        direct: max(|r| r.direct.max_abs),
        traditional: max(|r| r.traditional.max_abs),
    }
}

fn errors(v: &Verification) -> SensorErrors {
    SensorErrors {
        gyro: worst(v, Sensor::Gyro),
        accel: worst(v, Sensor::Accel),
    }
}

fn full_scale(truth: &ImuTruth) -> FullScale {
    FullScale {
        gyro: truth.gyro.range,
        accel: truth.accel.range,
    }
}

/// The coefficient file of `coeffs` at `temp_c`: its models there, no terms (what a
/// constant-temperature verification applies).
fn at_temperature(coeffs: &Coefficients, temp_c: f64) -> Coefficients {
    Coefficients {
        direct: coeffs.direct_at(temp_c),
        traditional: coeffs.traditional_at(temp_c),
        thermal: Default::default(),
        ..coeffs.clone()
    }
}

/// Calibrate a simulated thermal unit over temperature and at one temperature, and
/// verify both at the plateaus and between them.
pub fn verify_over_temperature(
    truth: &ThermalTruth,
    config: &ThermalVerifyConfig,
) -> Result<ThermalVerification, VerifyError> {
    config
        .procedure
        .validate()
        .map_err(|e| ThermalError::from(EstimateError::from(e)))?;
    config.chamber.validate()?;
    let calibration = calibrate_in_chamber(truth, config)?;
    let thermal_coeffs = calibration.coefficients();
    let single_coeffs = calibration.reference_calibration().coefficients();
    let procedure = verification_procedure(config.verify_samples_per_point.max(2));
    let nominal = NominalScale {
        gyro: Some(NominalScale::default().resolve(Sensor::Gyro, &single_coeffs)?),
        accel: Some(NominalScale::default().resolve(Sensor::Accel, &single_coeffs)?),
    };
    let both = [&single_coeffs, &thermal_coeffs];
    let mut rows = Vec::new();
    for (i, (temp_c, plateau)) in verify_temperatures(&calibration).into_iter().enumerate() {
        let seed = config.seed.wrapping_add(1000 + i as u64);
        rows.push(verify_at(
            truth, temp_c, plateau, &procedure, seed, both, &nominal,
        )?);
    }
    Ok(ThermalVerification {
        calibration,
        thermal_coeffs,
        single_coeffs,
        rows,
    })
}

/// Simulate the chamber run of `truth` and calibrate it over temperature (refused
/// when it has one plateau).
fn calibrate_in_chamber(
    truth: &ThermalTruth,
    config: &ThermalVerifyConfig,
) -> Result<ThermalCalibration, VerifyError> {
    let mut acc = Accumulator::new();
    let turntable = TurntableConfig::default();
    simulate_thermal_rows(
        truth,
        &config.procedure,
        &config.chamber,
        &turntable,
        config.seed,
        |row| acc.add(row),
    )?;
    let points = acc.finish();
    let options = EstimateOptions {
        latitude_deg: turntable.latitude_deg,
        full_scale: full_scale(&truth.base),
        ..EstimateOptions::default()
    };
    match calibrate_any(&points, &options, &config.thermal)? {
        AnyCalibration::Thermal(t) => Ok(*t),
        AnyCalibration::Single(_) => Err(VerifyError::OnePlateau {
            plateaus_c: config.chamber.plateaus_c.clone(),
            tolerance_c: config.thermal.plateau_tolerance_c,
        }),
    }
}

/// The verification temperatures, °C, ascending: each plateau's (`true`) and the
/// midpoints between neighbours (`false`).
fn verify_temperatures(calibration: &ThermalCalibration) -> Vec<(f64, bool)> {
    let mut temps: Vec<(f64, bool)> = calibration
        .plateaus
        .iter()
        .map(|p| (p.temp_c, true))
        .collect();
    temps.extend(
        calibration
            .plateaus
            .windows(2)
            .map(|w| (0.5 * (w[0].temp_c + w[1].temp_c), false)),
    );
    temps.sort_by(|a, b| a.0.total_cmp(&b.0));
    temps
}

/// Verify the one-temperature and the thermal coefficients (`coeffs`, in that order)
/// on the unit at `temp_c` (°C), its verification run drawn from `seed`.
fn verify_at(
    truth: &ThermalTruth,
    temp_c: f64,
    plateau: bool,
    procedure: &Procedure,
    seed: u64,
    [single_coeffs, thermal_coeffs]: [&Coefficients; 2],
    nominal: &NominalScale,
) -> Result<TemperatureRow, VerifyError> {
    let truth = truth.at(temp_c);
    let mut acc = Accumulator::new();
    simulate_rows(
        &truth,
        procedure,
        &TurntableConfig::default(),
        seed,
        |row| acc.add(row),
    )?;
    let pts = acc.finish();
    let opts = EstimateOptions {
        latitude_deg: None,
        full_scale: full_scale(&truth),
        ..EstimateOptions::default()
    };
    // One nominal scale for both and every temperature (the one-temperature
    // calibration's S diagonal), so that "before compensation" is the same data.
    let single_verification = verify_points_with(&pts, single_coeffs, &opts, nominal)?;
    let thermal_verification = verify_points_with(
        &pts,
        &at_temperature(thermal_coeffs, temp_c),
        &opts,
        nominal,
    )?;
    Ok(TemperatureRow {
        temp_c,
        plateau,
        single: errors(&single_verification),
        thermal: errors(&thermal_verification),
        thermal_verification,
        single_verification,
    })
}

fn sci(v: f64) -> String {
    format!("{v:>9.2e}")
}

impl ThermalVerification {
    /// The comparison as text: per temperature and sensor, the largest |error| over
    /// all sweeps before compensation and after each calibration and model.
    pub fn table_text(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "Verification over temperature: largest |error| over all sweeps and axes (gyro deg/s, accel g)"
        );
        let _ = writeln!(
            out,
            "single = calibration at {:.2} °C only (/1); thermal = K(T), b(T) / S(T), c(T) (/2); * = calibration plateau",
            self.calibration.t_ref_c
        );
        let _ = writeln!(
            out,
            "{:>9} {:<6} {:>9} | {:>9} {:>9} | {:>9} {:>9}",
            "T [°C]", "sensor", "raw", "single K", "single S", "thermal K", "thermal S"
        );
        for r in &self.rows {
            for (name, s, t) in [
                ("gyro", r.single.gyro, r.thermal.gyro),
                ("accel", r.single.accel, r.thermal.accel),
            ] {
                let _ = writeln!(
                    out,
                    "{:>8.2}{} {:<6} {} | {} {} | {} {}",
                    r.temp_c,
                    if r.plateau { "*" } else { " " },
                    name,
                    sci(s.raw),
                    sci(s.direct),
                    sci(s.traditional),
                    sci(t.direct),
                    sci(t.traditional)
                );
            }
        }
        out
    }

    /// The same as CSV.
    pub fn csv(&self) -> String {
        let mut out = String::from("temp_c,plateau,sensor,unit,raw_max_abs,single_direct_max_abs,single_traditional_max_abs,thermal_direct_max_abs,thermal_traditional_max_abs\n");
        for r in &self.rows {
            for (name, unit, s, t) in [
                ("gyro", "deg/s", r.single.gyro, r.thermal.gyro),
                ("accel", "g", r.single.accel, r.thermal.accel),
            ] {
                let _ = writeln!(
                    out,
                    "{},{},{name},{unit},{:e},{:e},{:e},{:e},{:e}",
                    r.temp_c, r.plateau, s.raw, s.direct, s.traditional, t.direct, t.traditional
                );
            }
        }
        out
    }
}

impl ThermalVerification {
    /// Write `thermal_table.csv`, `thermal_coeffs.toml` (the /2 file), `single_coeffs.toml`
    /// and the two PNGs of the residual against temperature into `dir` (created if
    /// needed). Returns the paths written.
    pub fn write_outputs(
        &self,
        dir: &std::path::Path,
    ) -> Result<Vec<std::path::PathBuf>, VerifyError> {
        std::fs::create_dir_all(dir).map_err(|source| VerifyError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let io = |path: &std::path::Path| {
            let path = path.to_path_buf();
            move |source| VerifyError::Io { path, source }
        };
        let mut written = Vec::new();
        let table = dir.join("thermal_table.csv");
        crate::atomic_file::write_atomic(&table, self.csv().as_bytes()).map_err(io(&table))?;
        written.push(table);
        for (name, c) in [
            ("thermal_coeffs.toml", &self.thermal_coeffs),
            ("single_coeffs.toml", &self.single_coeffs),
        ] {
            let path = dir.join(name);
            let text = c.to_toml().map_err(|e| VerifyError::Coeffs {
                path: path.clone(),
                message: e.to_string(),
            })?;
            crate::atomic_file::write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
            written.push(path);
        }
        written.extend(super::plot::draw_over_temperature(self, dir)?);
        Ok(written)
    }
}
