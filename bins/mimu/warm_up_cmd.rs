//! `mimu calibrate --warm-up LOG --base COEFFS`: the bias-only thermal calibration
//! from a static warm-up log (ArduPilot / PX4 style), added to coefficients calibrated
//! at one temperature.

use anyhow::{bail, Context, Result};
use mimu::coeffs::Coefficients;
use mimu::estimate::warm_up::{estimate_warm_up_log, WarmUpEstimate, WarmUpOptions};
use mimu::raw_log::RawLogReader;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

/// What the warm-up calibration needs besides the log.
pub struct WarmUpArgs<'a> {
    /// Coefficients calibrated at one temperature (format /1).
    pub base: &'a Path,
    /// Where to write the /2 result.
    pub output: &'a Path,
    /// Temperature the base coefficients were calibrated at, °C (the terms' t_ref).
    pub base_temp_c: f64,
    /// Polynomial degree.
    pub degree: usize,
    /// Lag of the temperature reading behind the die, s.
    pub sensor_lag_s: f64,
}

/// Estimate bias(T) of both triads from `log` and write the base coefficients with
/// bias-only `thermal` tables (zero `k` and `s` terms).
pub fn calibrate_warm_up(log: &Path, args: &WarmUpArgs<'_>) -> Result<()> {
    let mut coeffs =
        Coefficients::read(args.base).with_context(|| format!("--base {}", args.base.display()))?;
    if coeffs.is_thermal() {
        bail!(
            "--base {}: the coefficients already depend on temperature; a warm-up log \
             adds bias terms to coefficients calibrated at one temperature (format /1)",
            args.base.display()
        );
    }
    let file = File::open(log).with_context(|| format!("cannot open {}", log.display()))?;
    let options = WarmUpOptions {
        degree: args.degree,
        t_ref_c: args.base_temp_c,
        sensor_lag_s: args.sensor_lag_s,
        ..WarmUpOptions::default()
    };
    let est = estimate_warm_up_log(
        RawLogReader::new(BufReader::with_capacity(1 << 18, file)),
        &options,
    )
    .with_context(|| format!("{}", log.display()))?;
    let range = est.t_range_c;
    let t_ref = est.t_ref_c;
    coeffs.thermal.gyro.direct = Some(est.gyro.direct_terms(&coeffs.direct.gyro.k, t_ref, range));
    coeffs.thermal.accel.direct =
        Some(est.accel.direct_terms(&coeffs.direct.accel.k, t_ref, range));
    coeffs.thermal.gyro.traditional = Some(est.gyro.traditional_terms(t_ref, range));
    coeffs.thermal.accel.traditional = Some(est.accel.traditional_terms(t_ref, range));
    print!("{}", report(&est));
    // Read back what is written: the /2 file's own checks apply to the terms.
    let text = coeffs.to_toml()?;
    Coefficients::parse(&text).context("the warm-up terms")?;
    mimu::atomic_file::write_atomic(args.output, text.as_bytes())
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    println!("\nwrote {}", args.output.display());
    Ok(())
}

fn report(est: &WarmUpEstimate) -> String {
    let mut out = format!(
        "warm-up: {} samples in {} bins over {:.1} … {:.1} °C; bias terms of degree {} \
         about {} °C (raw units per °C^j, ±1σ)\n",
        est.samples, est.bins, est.t_range_c[0], est.t_range_c[1], est.degree, est.t_ref_c
    );
    for (name, w) in [("gyro", &est.gyro), ("accel", &est.accel)] {
        for (j, (n, s)) in w.raw_terms.iter().zip(&w.raw_sigma).enumerate().skip(1) {
            out.push_str(&format!(
                "  {name} c_{j}: [{:+.3e} ± {:.1e}, {:+.3e} ± {:.1e}, {:+.3e} ± {:.1e}]\n",
                n[0], s[0], n[1], s[1], n[2], s[2]
            ));
        }
        out.push_str(&format!(
            "  {name} residual rms [{:.2e}, {:.2e}, {:.2e}], χ²/dof [{:.2}, {:.2}, {:.2}]\n",
            w.residual_rms[0],
            w.residual_rms[1],
            w.residual_rms[2],
            w.chi2_per_dof[0],
            w.chi2_per_dof[1],
            w.chi2_per_dof[2]
        ));
    }
    out
}
