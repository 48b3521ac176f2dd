//! `mimu export`: the coefficients (and noise figures) as Kalibr's imu.yaml and as JSON.

use crate::outputs;
use anyhow::{bail, Context, Result};
use clap::Args;
use mimu::coeffs::Coefficients;
use mimu::export::{
    checked_figures, coefficients_json, KalibrExtras, KalibrFigure, KalibrImu, KalibrIntrinsics,
    KalibrStream,
};
use mimu::noise::NoiseReport;
use std::path::{Path, PathBuf};

pub const EXAMPLES: &str = "\
Examples:
  mimu noise static.csv --coeffs coeffs.toml --out-dir out/noise
  mimu export --coeffs coeffs.toml --noise out/noise/noise.json --kalibr imu.yaml
  mimu export --coeffs coeffs.toml --noise out/noise/noise.json --kalibr imu_raw.yaml --stream raw
  mimu export --coeffs coeffs.toml --json coeffs.json

Kalibr reads ROS 1 bags; `mimu record` writes ROS 2 MCAP. Convert with rosbags
(`pip install rosbags`): rosbags-convert --src run.mcap --dst run.bag

The two pairings (the file describes one stream of the bag):
  --stream corrected (default): topic /mimu/<instance>/imu, mimu's compensation already
      applied: run Kalibr with --imu-models calibrated. No intrinsics are written.
  --stream raw: topic /mimu/<instance>/imu_raw (`mimu record --raw`), the raw outputs
      scaled nominally to SI: run Kalibr with --imu-models scale-misalignment. mimu's
      intrinsics of that stream go under the key mimu_intrinsics, which Kalibr does not
      read (its result file keeps it, apart from Kalibr's own estimates), from the
      traditional models and --gyro-rad-s-per-raw / --accel-m-s2-per-raw (the scale
      `mimu record --raw` applies; default nominal deg/s and g).
update_rate must be the bag's IMU rate (--rate-hz; default: the noise log's rate).

--kalibr needs --noise (the noise.json of `mimu noise`): Kalibr's noise densities and
random walks are the largest axis of each triad. A figure <= 0 is never written (Kalibr
refuses it: exit 1, saying what to record instead, e.g. a longer static log); a figure
`mimu noise` did not identify is refused too, unless --allow-unidentified, which writes
it marked (a comment on its line and the key mimu_unidentified).";

/// `mimu export`.
#[derive(Args)]
pub struct ExportArgs {
    /// Coefficient file (TOML).
    #[arg(long, value_name = "TOML")]
    coeffs: PathBuf,
    /// Write Kalibr's imu.yaml here.
    #[arg(long, value_name = "YAML", value_parser = outputs::output_file, requires = "noise")]
    kalibr: Option<PathBuf>,
    /// Write every coefficient with its sigma and unit as JSON here.
    #[arg(long, value_name = "JSON", value_parser = outputs::output_file)]
    json: Option<PathBuf>,
    /// The noise report of `mimu noise` (noise.json).
    #[arg(long, value_name = "JSON")]
    noise: Option<PathBuf>,
    /// The recorded stream the Kalibr file is for: corrected (Kalibr model
    /// `calibrated`) or raw (`scale-misalignment`).
    #[arg(long, value_name = "STREAM", default_value = "corrected",
          value_parser = ["corrected", "raw"])]
    stream: String,
    /// The instance whose recorded topic is the default rostopic.
    #[arg(long, default_value = "mimu")]
    instance: String,
    /// Kalibr's update_rate: the bag's IMU rate, Hz [default: the noise log's rate].
    #[arg(long, value_name = "HZ", value_parser = crate::values::positive_f64)]
    rate_hz: Option<f64>,
    /// Kalibr's rostopic [default: the stream's topic in `mimu record`'s MCAP,
    /// /mimu/<instance>/imu or /mimu/<instance>/imu_raw].
    #[arg(long, value_name = "TOPIC")]
    rostopic: Option<String>,
    /// The driver's gyro scale, rad/s per raw unit (> 0) [default: pi/180, nominal deg/s].
    #[arg(long, value_name = "RAD_S", value_parser = crate::values::positive_f64)]
    gyro_rad_s_per_raw: Option<f64>,
    /// The driver's accelerometer scale, m/s^2 per raw unit (> 0) [default: 9.80665, nominal g].
    #[arg(long, value_name = "M_S2", value_parser = crate::values::positive_f64)]
    accel_m_s2_per_raw: Option<f64>,
    /// Leave mimu's intrinsics out of a --stream raw imu.yaml (noise figures only).
    #[arg(long)]
    no_intrinsics: bool,
    /// Write figures `mimu noise` did not identify (marked in the file) instead of refusing.
    #[arg(long)]
    allow_unidentified: bool,
}

pub fn run(args: ExportArgs) -> Result<()> {
    if args.kalibr.is_none() && args.json.is_none() {
        bail!("nothing to write: give --kalibr imu.yaml and/or --json FILE.json");
    }
    let coeffs = Coefficients::read(&args.coeffs)
        .with_context(|| format!("--coeffs {}", args.coeffs.display()))?;
    let noise = args.noise.as_deref().map(read_noise).transpose()?;
    if let (Some(path), Some(n)) = (&args.kalibr, &noise) {
        // Checked before any file is written: args refused export writes nothing.
        let yaml = kalibr_yaml(&args, &coeffs, n)?;
        write(path, &yaml)?;
    }
    if let Some(path) = &args.json {
        let value = coefficients_json(&coeffs, noise.as_ref());
        write(path, &(serde_json::to_string_pretty(&value)? + "\n"))?;
    }
    Ok(())
}

fn read_noise(p: &Path) -> Result<NoiseReport> {
    let text = std::fs::read_to_string(p)
        .with_context(|| format!("cannot read --noise {}", p.display()))?;
    NoiseReport::from_json(&text).with_context(|| {
        format!(
            "--noise {}: not a noise report of `mimu noise`",
            p.display()
        )
    })
}

fn write(path: &Path, text: &str) -> Result<()> {
    mimu::atomic_file::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

/// The imu.yaml text, or why the figures or coefficients cannot make one.
fn kalibr_yaml(args: &ExportArgs, coeffs: &Coefficients, n: &NoiseReport) -> Result<String> {
    let noise_path = args.noise.as_deref().unwrap_or(Path::new("")).display();
    let figures = checked_figures(n, args.allow_unidentified)
        .with_context(|| format!("--noise {noise_path}"))?;
    let value = |key: &str| {
        figures
            .iter()
            .find(|f| f.key == key)
            .map_or(0.0, |f| f.value)
    };
    let stream = if args.stream == "raw" {
        KalibrStream::Raw
    } else {
        KalibrStream::Corrected
    };
    let imu = KalibrImu {
        accelerometer_noise_density: value("accelerometer_noise_density"),
        accelerometer_random_walk: value("accelerometer_random_walk"),
        gyroscope_noise_density: value("gyroscope_noise_density"),
        gyroscope_random_walk: value("gyroscope_random_walk"),
        update_rate: args.rate_hz.unwrap_or(n.rate_hz),
        rostopic: args
            .rostopic
            .clone()
            .unwrap_or_else(|| stream.topic(&args.instance)),
    };
    let intrinsics = match stream {
        KalibrStream::Raw if !args.no_intrinsics => Some(intrinsics(args, coeffs)?),
        _ => None,
    };
    let unidentified: Vec<&'static str> = figures
        .iter()
        .filter(|f: &&KalibrFigure| !f.unidentified_axes.is_empty())
        .map(|f| f.key)
        .collect();
    let comment = format!(
        "Kalibr IMU configuration written by mimu {} from {} and {noise_path}",
        env!("CARGO_PKG_VERSION"),
        args.coeffs.display(),
    );
    Ok(imu.to_yaml(&KalibrExtras {
        stream,
        intrinsics: intrinsics.as_ref(),
        unidentified: &unidentified,
        comment: &comment,
    }))
}

fn intrinsics(args: &ExportArgs, coeffs: &Coefficients) -> Result<KalibrIntrinsics> {
    KalibrIntrinsics::from_coefficients(
        coeffs,
        args.gyro_rad_s_per_raw.unwrap_or(mimu::units::RAD_PER_DEG),
        args.accel_m_s2_per_raw
            .unwrap_or(mimu::units::STANDARD_GRAVITY_M_S2),
    )
    .with_context(|| {
        format!(
            "--coeffs {}: a traditional scale matrix is singular or mirrors the frame \
             (det <= 0), which Kalibr's model cannot express; use --no-intrinsics for the \
             noise figures alone",
            args.coeffs.display()
        )
    })
}
