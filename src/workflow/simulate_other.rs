//! The simulated logs of [`super::simulate`] that run no procedure: a free hand-held
//! recording in counts, a static warm-up log, a static log of known noise.

use super::error::{Result, StepContext};
use super::simulate::{
    load_thermal_truth, load_truth, FreeHandheldChoice, SimulateConfig, Simulated,
};
use crate::atomic_file::write_atomic;
use crate::simulate::truth_file;
use crate::simulate::warm_up::{write_warm_up_file, WarmUp};
use std::io::Write;
use std::path::Path;

/// A free hand-held recording in 16-bit offset-binary counts (and the unit in counts).
pub(super) fn free_handheld(
    config: &SimulateConfig,
    output: &Path,
    choice: &FreeHandheldChoice,
    out: &mut dyn Write,
) -> Result<Simulated> {
    use crate::simulate::free_handheld::{self as free, CountsScale, FreeHandheldConfig};
    let mut base = load_truth(config.truth.as_deref())?;
    let mut recording = FreeHandheldConfig {
        sample_rate_hz: config.rate_hz,
        holds: choice.holds,
        latitude_deg: config.latitude_deg,
        temperature: choice
            .temperature_drift
            .then(free::TemperatureDrift::default),
        ..FreeHandheldConfig::default()
    };
    if let Some(t) = choice.max_tilt_deg {
        recording.orientations = free::Orientations::Faces { max_tilt_deg: t };
    }
    if config.exact {
        base = base.without_imperfections();
        recording.latitude_deg = None;
    }
    let scale = CountsScale::default();
    let unit = free::recording_unit(&base, &scale, recording.temperature.as_ref());
    let plan = free::FreeHandheldLog::plan(&recording, config.seed).step()?;
    let comments = [free_comment(&recording, &scale, config.seed)];
    free::write_log_file(
        output,
        &plan,
        &unit,
        scale.raw_range,
        config.seed,
        &comments,
    )
    .writing(output)?;
    let mut written = vec![output.to_path_buf()];
    if let Some(p) = &config.write_truth {
        let text = match recording.temperature {
            Some(_) => truth_file::thermal_to_toml(&unit),
            None => truth_file::to_toml(&unit.base),
        };
        write_atomic(p, text.as_bytes()).writing(p)?;
        written.push(p.clone());
    }
    writeln!(out, "wrote {} ({} samples)", output.display(), plan.samples)?;
    Ok(Simulated {
        output: output.to_path_buf(),
        count: Some(plan.samples as usize),
        written,
    })
}

/// The free recording's header comment: its still start, holds, rate, seed, counts.
fn free_comment(
    recording: &crate::simulate::free_handheld::FreeHandheldConfig,
    scale: &crate::simulate::free_handheld::CountsScale,
    seed: u64,
) -> String {
    format!(
        "mimu {} simulated free hand-held recording: {} s still, {} holds ({:?}), {} Hz, seed {}, 16-bit offset-binary counts ({} per deg/s, {} per g, 0..65535)",
        env!("CARGO_PKG_VERSION"),
        recording.start_still_s,
        recording.holds,
        recording.orientations,
        recording.sample_rate_hz,
        seed,
        scale.gyro_counts_per_deg_s,
        scale.accel_counts_per_g
    )
}

/// The static warm-up log of the thermal unit (and its truth).
pub(super) fn warm_up(
    config: &SimulateConfig,
    output: &Path,
    warm: &WarmUp,
    out: &mut dyn Write,
) -> Result<Simulated> {
    let mut truth = load_thermal_truth(config.truth.as_deref(), config.truth_degree)?;
    let mut warm = *warm;
    if config.exact {
        truth = truth.without_imperfections();
        warm.latitude_deg = None;
    }
    warm.validate().step()?;
    let s = truth.sensor;
    let comments = vec![
        format!(
            "mimu {} simulated static warm-up: {}, seed {}, z up, die {} -> {} degC linearly over {} s at {} Hz",
            env!("CARGO_PKG_VERSION"),
            match &config.truth {
                Some(p) => format!("unit of {}", p.display()),
                None => format!("default thermal unit of degree {}", config.truth_degree),
            },
            config.seed, warm.start_c, warm.end_c, warm.duration_s, warm.rate_hz
        ),
        format!(
            "temp_c: sensor with {} degC noise, {} s lag, {} degC quantum; {}",
            s.noise_sigma_c,
            s.lag_s,
            s.quantum_c,
            match warm.latitude_deg {
                Some(l) => format!("Earth rate at latitude {l} deg in the gyro outputs"),
                None => "no Earth rate".into(),
            }
        ),
    ];
    write_warm_up_file(output, &truth, &warm, config.seed, &comments).writing(output)?;
    let mut written = vec![output.to_path_buf()];
    if let Some(p) = &config.write_truth {
        write_atomic(p, truth_file::thermal_to_toml(&truth).as_bytes()).writing(p)?;
        written.push(p.clone());
    }
    writeln!(
        out,
        "wrote {} ({} samples)",
        output.display(),
        warm.samples()
    )?;
    Ok(Simulated {
        output: output.to_path_buf(),
        count: Some(warm.samples() as usize),
        written,
    })
}

/// A static raw log of known noise: the default MEMS noise, or a Kalibr imu.yaml's.
pub(super) fn static_noise(
    config: &SimulateConfig,
    output: &Path,
    duration_s: f64,
    noise_from: Option<&Path>,
    out: &mut dyn Write,
) -> Result<Simulated> {
    use crate::export::KalibrImu;
    use crate::simulate::noise::{write_static_noise_file, StaticNoise};
    let truth = load_truth(config.truth.as_deref())?;
    let truth_name = match &config.truth {
        Some(p) => format!("unit of {}", p.display()),
        None => "default unit".into(),
    };
    let mut noise = StaticNoise {
        rate_hz: config.rate_hz,
        duration_s,
        latitude_deg: config.latitude_deg,
        ..StaticNoise::default()
    };
    let mut source = "the default MEMS noise".to_string();
    if let Some(p) = noise_from {
        let k = KalibrImu::read(p).input(format_args!("--noise-from {}", p.display()))?;
        k.apply_to(&mut noise);
        source = format!("the noise of {} (Kalibr imu.yaml)", p.display());
    }
    let (g, acc) = (noise.gyro, noise.accel);
    let comments = vec![
        format!(
            "mimu {} simulated static log: {truth_name}, z up, seed {}, {} s at {} Hz, {source}",
            env!("CARGO_PKG_VERSION"),
            config.seed,
            noise.duration_s,
            noise.rate_hz
        ),
        format!(
            "gyro: N {:e} rad/s/sqrt(Hz), B {:e} rad/s, K {:e} rad/s^2/sqrt(Hz); accel: N {:e} m/s^2/sqrt(Hz), B {:e} m/s^2, K {:e} m/s^3/sqrt(Hz)",
            g.white_density, g.bias_instability, g.rate_random_walk,
            acc.white_density, acc.bias_instability, acc.rate_random_walk
        ),
    ];
    write_static_noise_file(output, &truth, &noise, config.seed, &comments).writing(output)?;
    writeln!(
        out,
        "wrote {} ({} samples)",
        output.display(),
        noise.samples()
    )?;
    Ok(Simulated {
        output: output.to_path_buf(),
        count: Some(noise.samples() as usize),
        written: vec![output.to_path_buf()],
    })
}
