//! `mimu noise LOG.csv`: the Allan deviation of a static log and its noise figures
//! (the static log of known noise it is checked on: `mimu simulate --static-noise`,
//! `mimu::workflow::simulate`).

use crate::outputs;
use anyhow::{Context, Result};
use clap::Args;
use mimu::coeffs::Coefficients;
use mimu::noise::{analyse_log, NoiseOptions, Units};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

pub const EXAMPLES: &str = "\
Examples:
  mimu simulate --static-noise -o static.csv --duration-s 7200 --rate-hz 200
  mimu noise static.csv                                  # raw taken as nominal deg/s and g
  mimu noise static.csv --coeffs coeffs.toml --out-dir out/noise
  mimu noise imu0.csv                                    # EuRoC / Kalibr CSV: rad/s, m/s^2
  mimu noise counts.csv --gyro-rad-s-per-raw 0.001064 --accel-m-s2-per-raw 0.002394
  mimu noise static.csv --points-per-octave 8 --no-files

Writes noise.json (figures and curves), noise_curve.csv (one row per axis and tau) and
noise_gyro.png, noise_accel.png (log-log Allan deviation with 1-sigma intervals) in
--out-dir. Figures: white noise N (the slope -1/2 line at tau = 1 s), bias
instability B (the curve's minimum / 0.664), rate random walk K (the slope +1/2 line
at tau = 3 s), each with the other terms' variance at its tau taken off, SI (Kalibr's
units) and deg/sqrt(h), deg/h, ... . Record a static log of hours for K.

The log must be still (docs/calibration.md, Stillness): consecutive 1 s means of each axis
within 6 sigma of their white noise plus 0.002 rad/s (gyro) or 0.01 m/s^2 (accel), every
1 s mean within 6 sigma plus 0.05 rad/s or 0.5 m/s^2 of the median one, and the mean
specific force's norm within 10 % of g0. A moving log is refused (exit 1) unless
--allow-motion (then every figure is marked unidentified).";

/// `mimu noise`.
#[derive(Args)]
pub struct NoiseArgs {
    /// Static raw log (docs/formats.md §6, either header, or the EuRoC IMU CSV).
    log: PathBuf,
    /// Directory for noise.json, noise_curve.csv and the plots (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/noise", value_parser = outputs::output_dir)]
    out_dir: PathBuf,
    /// Print only; write no files.
    #[arg(long)]
    no_files: bool,
    /// Convert the raw outputs with this coefficient file's direct models (deg/s, g).
    #[arg(long, value_name = "TOML", conflicts_with_all = ["gyro_rad_s_per_raw", "accel_m_s2_per_raw"])]
    coeffs: Option<PathBuf>,
    /// Scale of the raw gyro outputs, rad/s per raw unit (> 0) [default: EuRoC CSV 1,
    /// raw log pi/180: nominal deg/s].
    #[arg(long, value_name = "RAD_S", value_parser = crate::values::positive_f64)]
    gyro_rad_s_per_raw: Option<f64>,
    /// Scale of the raw accelerometer outputs, m/s^2 per raw unit (> 0) [default:
    /// EuRoC CSV 1, raw log 9.80665: nominal g].
    #[arg(long, value_name = "M_S2", value_parser = crate::values::positive_f64)]
    accel_m_s2_per_raw: Option<f64>,
    /// Analyse a log that is not still anyway (every figure is then marked
    /// unidentified): without it such a log is refused (exit 1).
    #[arg(long)]
    allow_motion: bool,
    /// Cluster times per octave (1 to 16).
    #[arg(long, value_name = "N", default_value_t = 4,
          value_parser = clap::value_parser!(u32).range(1..=16))]
    points_per_octave: u32,
}

pub fn run(args: NoiseArgs) -> Result<()> {
    let units = match (
        &args.coeffs,
        args.gyro_rad_s_per_raw,
        args.accel_m_s2_per_raw,
    ) {
        (Some(p), _, _) => Units::Coefficients(Box::new(
            Coefficients::read(p).with_context(|| format!("--coeffs {}", p.display()))?,
        )),
        (None, None, None) => Units::Auto,
        (None, g, acc) => Units::Scale {
            gyro_rad_s_per_raw: g.unwrap_or(mimu::units::RAD_PER_DEG),
            accel_m_s2_per_raw: acc.unwrap_or(mimu::units::STANDARD_GRAVITY_M_S2),
        },
    };
    let options = NoiseOptions {
        points_per_octave: args.points_per_octave,
        units,
    };
    let file =
        File::open(&args.log).with_context(|| format!("cannot open {}", args.log.display()))?;
    let report = analyse_log(BufReader::with_capacity(1 << 18, file), &options)
        .with_context(|| format!("{}", args.log.display()))?;
    if let Some(st) = report.stillness.as_ref().filter(|s| !s.still) {
        let why = st.reasons.join("; ");
        if !args.allow_motion {
            anyhow::bail!(
                "{}: the sensor moved, so its Allan deviation measures the motion, not the \
                 noise ({why}); {} (--allow-motion analyses it anyway, every figure marked \
                 unidentified)",
                args.log.display(),
                mimu::noise::stillness::RECORD_INSTEAD
            );
        }
        eprintln!("warning: the log is not still ({why}): every figure is marked unidentified");
    }
    print!("{}", report.summary_text());
    if args.no_files {
        return Ok(());
    }
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let json = args.out_dir.join("noise.json");
    write(&json, report.to_json().as_bytes())?;
    let csv = args.out_dir.join("noise_curve.csv");
    write(&csv, report.curve_csv().as_bytes())?;
    let mut written = vec![json, csv];
    written.extend(mimu::noise::plot::draw_noise(&report, &args.out_dir)?);
    println!();
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    mimu::atomic_file::write_atomic(path, bytes)
        .with_context(|| format!("cannot write {}", path.display()))
}
