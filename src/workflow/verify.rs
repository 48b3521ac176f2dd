//! Verify coefficients (`mimu verify`): the paper's Table 3 and figures, errors before
//! and after both compensations, on a recorded or simulated verification run; with
//! no coefficients given, the simulated unit is calibrated first. Over temperature
//! ([`run_thermal`]): a simulated thermal unit calibrated over temperature and at one
//! temperature, both verified at and between the plateaus.

use super::error::{open, Result, StepContext};
use super::simulate::{load_thermal_truth, load_truth};
use crate::coeffs::Coefficients;
use crate::estimate::EstimateOptions;
use crate::procedure::Procedure;
use crate::sensor::FullScale;
use crate::verify::thermal::{verify_over_temperature, ThermalVerification, ThermalVerifyConfig};
use crate::verify::{calibrate_simulated, verify_record_with, verify_simulated_with};
use crate::verify::{NominalScale, Verification};
use nalgebra::Vector3;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What `mimu verify` was asked.
#[derive(Clone, Debug)]
pub struct VerifyConfig {
    /// Coefficients to verify [`None`: calibrate the simulated unit first].
    pub coeffs: Option<PathBuf>,
    /// A recorded verification run (CSV) [`None`: simulate one].
    pub record: Option<PathBuf>,
    /// The simulated unit's truth (TOML) [`None`: the default unit].
    pub truth: Option<PathBuf>,
    /// Seed of the simulated calibration (the verification uses seed + 1).
    pub seed: u64,
    /// Raw samples per simulated verification point.
    pub samples_per_point: usize,
    /// Full scales of a verification record, raw units, per triad [`None`: the
    /// coefficient file's `[sensor]` table, else the simulated default unit's].
    pub gyro_full_scale: Option<Vector3<f64>>,
    /// See `gyro_full_scale`.
    pub accel_full_scale: Option<Vector3<f64>>,
    /// Nominal scales for "before compensation" as given (raw units per °/s, per g).
    pub nominal: NominalScale,
    /// Directory for table3.csv, points.csv and the plots [`None`: write no files].
    pub out_dir: Option<PathBuf>,
}

/// What a verification found and wrote.
#[derive(Clone, Debug)]
pub struct Verified {
    /// The coefficients verified (read, or calibrated on the simulated unit).
    pub coefficients: Coefficients,
    /// Table 3 and its points.
    pub verification: Verification,
    /// Files written in the output directory.
    pub written: Vec<PathBuf>,
}

/// Verify as `config` asks; the report (and the simulated calibration's) goes to `out`.
pub fn run(config: &VerifyConfig, out: &mut dyn Write) -> Result<Verified> {
    let truth = load_truth(config.truth.as_deref())?;
    let coefficients = match &config.coeffs {
        Some(p) => Coefficients::read(p).input(p.display())?,
        None => {
            let cal = calibrate_simulated(&truth, &Procedure::paper(), config.seed).step()?;
            let seed = config.seed;
            writeln!(
                out,
                "calibration of the simulated default unit (seed {seed}):"
            )?;
            write!(out, "{}", cal.report())?;
            writeln!(out)?;
            cal.coefficients()
        }
    };
    let nominal = nominal_scale(config);
    let verification = match &config.record {
        Some(p) => {
            let options = EstimateOptions {
                latitude_deg: None,
                full_scale: record_full_scale(config, &coefficients),
                ..EstimateOptions::default()
            };
            verify_record_with(open(p)?, &coefficients, &options, &nominal).input(p.display())?
        }
        None => {
            let (n, seed) = (config.samples_per_point, config.seed.wrapping_add(1));
            verify_simulated_with(&truth, &coefficients, n, seed, &nominal).step()?
        }
    };
    write!(out, "{}", verification.table_text())?;
    let written = match &config.out_dir {
        Some(dir) => written(&verification.write_outputs(dir).step()?, out)?,
        None => Vec::new(),
    };
    Ok(Verified {
        coefficients,
        verification,
        written,
    })
}

/// The nominal scale: as given; else 1 for the simulated default unit, whose raw
/// outputs are in °/s and g; else none (the verification takes the traditional s
/// diagonal).
fn nominal_scale(config: &VerifyConfig) -> NominalScale {
    let default_unit = config.truth.is_none() && config.record.is_none();
    let fallback =
        |given: Option<Vector3<f64>>| given.or_else(|| default_unit.then(|| Vector3::repeat(1.0)));
    NominalScale {
        gyro: fallback(config.nominal.gyro),
        accel: fallback(config.nominal.accel),
    }
}

/// The full scale a verification record is checked against, per triad: as given,
/// else the coefficient file's `[sensor]` table (the calibrated unit's range), else
/// the simulated default unit's.
fn record_full_scale(config: &VerifyConfig, coeffs: &Coefficients) -> FullScale {
    let file = coeffs.full_scale.unwrap_or_else(FullScale::simulated_unit);
    FullScale {
        gyro: config.gyro_full_scale.unwrap_or(file.gyro),
        accel: config.accel_full_scale.unwrap_or(file.accel),
    }
}

/// Say the files written, after a blank line.
fn written(files: &[PathBuf], out: &mut dyn Write) -> Result<Vec<PathBuf>> {
    writeln!(out)?;
    for p in files {
        writeln!(out, "wrote {}", p.display())?;
    }
    Ok(files.to_vec())
}

/// What `mimu verify --thermal` was asked.
#[derive(Clone, Debug)]
pub struct ThermalVerifyRun {
    /// The thermal unit's truth (TOML) [`None`: the default thermal unit].
    pub truth: Option<PathBuf>,
    /// Degree (1 to 3) of the default thermal unit's terms.
    pub truth_degree: u8,
    /// The chamber, procedure, verification and calibration choices.
    pub config: ThermalVerifyConfig,
    /// Directory for the table, coefficients and plots [`None`: write no files].
    pub out_dir: Option<PathBuf>,
}

/// Verify over temperature as `run` asks; the report goes to `out`.
pub fn run_thermal(
    run: &ThermalVerifyRun,
    out: &mut dyn Write,
) -> Result<(ThermalVerification, Vec<PathBuf>)> {
    let truth = load_thermal_truth(run.truth.as_deref(), run.truth_degree)?;
    let v = verify_over_temperature(&truth, &run.config).step()?;
    let seed = run.config.seed;
    writeln!(
        out,
        "calibration over temperature of the simulated thermal unit (seed {seed}):"
    )?;
    write!(out, "{}", v.calibration.report())?;
    writeln!(out)?;
    write!(out, "{}", v.table_text())?;
    let files = match &run.out_dir {
        Some(dir) => written(&write_thermal(&v, dir)?, out)?,
        None => Vec::new(),
    };
    Ok((v, files))
}

/// The thermal verification's files in `dir`.
fn write_thermal(v: &ThermalVerification, dir: &Path) -> Result<Vec<PathBuf>> {
    v.write_outputs(dir).step()
}
