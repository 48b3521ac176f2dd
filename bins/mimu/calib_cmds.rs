//! The calibration half of the command line: `simulate`, `calibrate`, `verify`.
//! Each parses its arguments and calls the library.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use mimu::coeffs::Coefficients;
use mimu::estimate::{calibrate_record, EstimateOptions};
use mimu::procedure::Procedure;
use mimu::sensor::FullScale;
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::truth_file;
use mimu::simulate::turntable::{write_record_file, TurntableConfig, DEFAULT_LATITUDE_DEG};
use mimu::verify::{calibrate_simulated, verification_procedure, verify_record, verify_simulated};
use nalgebra::Vector3;
use std::fs::File;
use std::io::BufReader;
use std::path::PathBuf;

/// Calibration subcommands.
#[derive(Subcommand)]
pub enum CalibCommand {
    /// Write a simulated turntable record (contracts.md §1) of the default unit or of
    /// a truth file.
    Simulate(SimulateArgs),
    /// Estimate both models from a turntable record and write the coefficient TOML.
    Calibrate(CalibrateArgs),
    /// The paper's Table 3 and Figures 4–6: errors before/after both compensations.
    /// With no arguments: simulate the default unit, calibrate it, verify, print.
    Verify(VerifyArgs),
}

/// `mimu simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    /// Output record (CSV); replaced only if the whole simulation succeeds.
    #[arg(short, long)]
    output: PathBuf,
    /// Raw samples per test point [default: the procedure's, 500 for the paper's].
    #[arg(long)]
    samples: Option<usize>,
    /// Repeats of the whole procedure [default: the procedure's, 5 for the paper's].
    #[arg(long)]
    repeats: Option<usize>,
    /// Seed of the noise; the same seed gives the same file.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Noise-free: no noise, quantization, saturation or Earth rate.
    #[arg(long)]
    exact: bool,
    /// Procedure file (TOML) instead of the paper's schedule.
    #[arg(long)]
    procedure: Option<PathBuf>,
    /// Write the verification schedule (rate sweeps, positions) instead.
    #[arg(long, conflicts_with = "procedure")]
    verification: bool,
    /// Latitude of the turntable, degrees north (Earth rate).
    #[arg(long, default_value_t = DEFAULT_LATITUDE_DEG, allow_hyphen_values = true)]
    latitude: f64,
    /// Leave Earth rate out.
    #[arg(long)]
    no_earth_rate: bool,
    /// Sample rate, Hz (how far the table turns between samples).
    #[arg(long, default_value_t = 100.0)]
    sample_rate: f64,
    /// Also write the procedure used, as an editable TOML file.
    #[arg(long)]
    write_procedure: Option<PathBuf>,
    /// The simulated unit's truth (TOML: s, c, noise, quantum, range per triad)
    /// instead of the default unit.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Also write the truth used, as an editable TOML file.
    #[arg(long)]
    write_truth: Option<PathBuf>,
}

/// `mimu calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// Turntable record (CSV, contracts.md §1).
    record: PathBuf,
    /// Coefficient file to write (TOML, contracts.md §2); replaced only on success.
    #[arg(short, long)]
    output: PathBuf,
    /// Latitude, degrees north: remove the vertical Earth rate from the gyro bias
    /// [default: Earth rate neglected].
    #[arg(long, allow_hyphen_values = true)]
    latitude: Option<f64>,
    /// Gyro full scale in raw units, `x,y,z` or one value: points with a sample at or
    /// beyond it are left out as saturated.
    #[arg(long, value_parser = parse_triple, default_value = "300,300,3600")]
    gyro_full_scale: Vector3<f64>,
    /// Accelerometer full scale in raw units, `x,y,z` or one value.
    #[arg(long, value_parser = parse_triple, default_value = "50")]
    accel_full_scale: Vector3<f64>,
}

/// `mimu verify`.
#[derive(Args)]
pub struct VerifyArgs {
    /// Coefficients to verify [default: calibrate the simulated default unit first].
    #[arg(long)]
    coeffs: Option<PathBuf>,
    /// Verification record (CSV, same format) [default: simulate the default unit].
    #[arg(long, requires = "coeffs")]
    record: Option<PathBuf>,
    /// Directory for table3.csv, points.csv and one PNG per sweep.
    #[arg(long, default_value = "out/verify")]
    out_dir: PathBuf,
    /// Seed of the simulated calibration (the verification uses seed + 1).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Samples per verification point when simulating.
    #[arg(long, default_value_t = 500)]
    samples: usize,
    /// Do not write files, only print.
    #[arg(long)]
    no_files: bool,
    /// Truth of the simulated unit (TOML, see `mimu simulate --write-truth`)
    /// [default: the default unit].
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Gyro full scale for a verification record (saturation flag).
    #[arg(long, value_parser = parse_triple, default_value = "300,300,3600")]
    gyro_full_scale: Vector3<f64>,
    /// Accelerometer full scale for a verification record.
    #[arg(long, value_parser = parse_triple, default_value = "50")]
    accel_full_scale: Vector3<f64>,
}

fn parse_triple(s: &str) -> Result<Vector3<f64>, String> {
    let parts: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("`{p}`: {e}")))
        .collect::<Result<_, _>>()?;
    if parts.iter().any(|v| v.is_nan() || *v <= 0.0) {
        return Err("full scales must be positive".into());
    }
    match parts.as_slice() {
        [v] => Ok(Vector3::repeat(*v)),
        [x, y, z] => Ok(Vector3::new(*x, *y, *z)),
        _ => Err("expected one value or three, comma-separated".into()),
    }
}

/// Run a calibration subcommand.
pub fn run(cmd: CalibCommand) -> Result<()> {
    match cmd {
        CalibCommand::Simulate(a) => simulate(a),
        CalibCommand::Calibrate(a) => calibrate(a),
        CalibCommand::Verify(a) => verify(a),
    }
}

fn simulate(a: SimulateArgs) -> Result<()> {
    let mut procedure = match (&a.procedure, a.verification) {
        (Some(p), _) => Procedure::load(p)?,
        (None, true) => verification_procedure(500),
        (None, false) => Procedure::paper(),
    };
    if let Some(n) = a.samples {
        procedure.samples_per_point = n;
    }
    if let Some(r) = a.repeats {
        procedure.repeats = r;
    }
    procedure.validate()?;
    if !(a.sample_rate.is_finite() && a.sample_rate > 0.0) {
        bail!("--sample-rate must be a positive number of Hz");
    }
    if !a.latitude.is_finite() || a.latitude.abs() > 90.0 {
        bail!("--latitude must be within -90..90 degrees");
    }
    let mut truth = load_truth(a.truth.as_deref())?;
    let mut config = TurntableConfig {
        latitude_deg: (!a.no_earth_rate).then_some(a.latitude),
        sample_rate_hz: a.sample_rate,
    };
    if a.exact {
        truth = truth.without_imperfections();
        config.latitude_deg = None;
    }
    let comments = vec![
        format!(
            "mimu {} simulated turntable record: {}{}, seed {}, {} points x {} samples x {} repeats",
            env!("CARGO_PKG_VERSION"),
            match &a.truth {
                Some(p) => format!("unit of {}", p.display()),
                None => "default unit".into(),
            },
            if a.exact { " (exact: no noise, quantization, saturation)" } else { "" },
            a.seed,
            procedure.points.len(),
            procedure.samples_per_point,
            procedure.repeats
        ),
        match config.latitude_deg {
            Some(l) => format!("Earth rate at latitude {l} deg included in the raw outputs, not in ref_w"),
            None => "no Earth rate".to_string(),
        },
    ];
    write_record_file(&a.output, &truth, &procedure, &config, a.seed, &comments)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    if let Some(p) = &a.write_truth {
        mimu::atomic_file::write_atomic(p, truth_file::to_toml(&truth).as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.write_procedure {
        mimu::atomic_file::write_atomic(p, procedure.to_toml().as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    println!("wrote {} ({} rows)", a.output.display(), procedure.rows());
    Ok(())
}

fn calibrate(a: CalibrateArgs) -> Result<()> {
    let options = EstimateOptions {
        latitude_deg: a.latitude,
        full_scale: FullScale {
            gyro: a.gyro_full_scale,
            accel: a.accel_full_scale,
        },
    };
    let file =
        File::open(&a.record).with_context(|| format!("cannot open {}", a.record.display()))?;
    let cal = calibrate_record(BufReader::with_capacity(1 << 18, file), &options)
        .with_context(|| format!("{}", a.record.display()))?;
    print!("{}", cal.report());
    let coeffs = cal.coefficients();
    coeffs
        .write(&a.output)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    println!("\nwrote {}", a.output.display());
    Ok(())
}

fn load_truth(path: Option<&std::path::Path>) -> Result<ImuTruth> {
    match path {
        Some(p) => truth_file::load(p).with_context(|| format!("{}", p.display())),
        None => Ok(ImuTruth::default_unit()),
    }
}

fn verify(a: VerifyArgs) -> Result<()> {
    let truth = load_truth(a.truth.as_deref())?;
    let coeffs = match &a.coeffs {
        Some(p) => Coefficients::read(p).with_context(|| format!("{}", p.display()))?,
        None => {
            let cal = calibrate_simulated(&truth, &Procedure::paper(), a.seed)?;
            println!(
                "calibration of the simulated default unit (seed {}):",
                a.seed
            );
            print!("{}", cal.report());
            println!();
            cal.coefficients()
        }
    };
    let verification = match &a.record {
        Some(p) => {
            let file = File::open(p).with_context(|| format!("cannot open {}", p.display()))?;
            let options = EstimateOptions {
                latitude_deg: None,
                full_scale: FullScale {
                    gyro: a.gyro_full_scale,
                    accel: a.accel_full_scale,
                },
            };
            verify_record(BufReader::with_capacity(1 << 18, file), &coeffs, &options)
                .with_context(|| format!("{}", p.display()))?
        }
        None => verify_simulated(&truth, &coeffs, a.samples, a.seed.wrapping_add(1))?,
    };
    print!("{}", verification.table_text());
    if !a.no_files {
        let written = verification.write_outputs(&a.out_dir)?;
        println!();
        for p in written {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
