//! `mimu bench`: what compensation costs, measured in one run side by side with the
//! baselines that mark the limits (docs/formats.md §5).
//!
//! * kernel cost per sample of each method next to a copy of the same bytes (memcpy),
//!   in cache (batch 1024) and far beyond the caches;
//! * end-to-end latency through the three processes next to the relay chain (the same
//!   processes with the middle one only copying);
//! * the highest sample rate the three processes sustain without loss;
//! * with `--bridge` (feature `bridge`, root), instead of the two above: the same
//!   chain across two hosts on this machine next to the local chain and a Zenoh-only
//!   baseline, and the bridge's loss-free throughput (`bridge_suite`).

#[cfg(feature = "bridge")]
mod bridge_suite;
mod inputs;
mod kernel_cost;
mod kernel_g;
mod kernel_suite;
mod kernel_thermal;
mod machine;
mod pipeline_suite;
mod plots;
mod report;

use crate::progress::Progress;
use mimu::estimate::EstimateError;
use mimu::pipeline::run::{Cores, RunError};
use mimu::procedure::Procedure;
use mimu::simulate::ImuTruth;
use mimu::verify::calibrate_simulated;
use pipeline_suite::PipelinePlan;
use report::BenchReport;
use std::path::{Path, PathBuf};
use std::time::Duration;
use thiserror::Error;

/// What `mimu bench` runs.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Cut every part short so the whole run takes under a minute.
    pub quick: bool,
    /// The `mimu` binary (for the pipeline's child processes).
    pub exe: PathBuf,
    /// Prefix of the chains' iceoryx2 instance names.
    pub instance: String,
    /// Where coefficients, chain files and plots go.
    pub out_dir: PathBuf,
    /// Placement of the three processes.
    pub cores: Cores,
    /// Rate of the latency comparison, samples/s.
    pub latency_rate_hz: f64,
    /// Batch of the latency comparison.
    pub latency_batch: usize,
    /// Seed of the simulated calibration whose coefficients the kernels use.
    pub seed: u64,
    /// Measure the kernels only (no processes: no latency, no throughput).
    pub kernels_only: bool,
    /// Kernels and throughput only: no latency comparison.
    pub throughput_only: bool,
    /// Batch sizes of the throughput search.
    pub throughput_batches: Vec<usize>,
    /// Measure across two hosts (`bridge_suite`) instead of the local latency and
    /// throughput suites.
    pub bridge: bool,
}

/// The report, and the cross-host part when `--bridge` asked for it.
pub struct BenchOutcome {
    /// The report of docs/formats.md §5 without the `bridge` key.
    pub report: BenchReport,
    /// The `bridge` key's value and its printed table.
    pub bridge: Option<(serde_json::Value, String)>,
}

/// Why the benchmark stopped.
#[derive(Debug, Error)]
pub enum BenchError {
    /// The simulated calibration failed.
    #[error("simulated calibration")]
    Calibration(#[from] EstimateError),
    /// The coefficients could not be prepared or written.
    #[error("coefficients: {0}")]
    Coefficients(String),
    /// A pipeline chain failed.
    #[error("pipeline chain")]
    Pipeline(#[from] RunError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] mimu::plot::PlotError),
    /// The cross-host suite could not run (or this binary has no bridge).
    #[error("across two hosts: {0}")]
    Bridge(String),
    /// A chain on the two hosts failed.
    #[error("across two hosts")]
    Chain(#[from] mimu::testbed::chain::ChainError),
    /// An output could not be written.
    #[error("writing {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> BenchError + '_ {
    move |source| BenchError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Run the benchmark: kernels, then latency and throughput (locally, or with
/// `bridge` across two hosts), figures. The caller writes the report where it wants it
/// ([`BenchReport`] is serialisable; the `bridge` key is added beside it).
pub fn run(cfg: &BenchConfig, progress: &Progress) -> Result<BenchOutcome, BenchError> {
    let report = run_local(cfg, progress)?;
    let bridge = if cfg.bridge {
        Some(run_bridge(cfg, progress)?)
    } else {
        None
    };
    Ok(BenchOutcome { report, bridge })
}

#[cfg(feature = "bridge")]
fn run_bridge(
    cfg: &BenchConfig,
    progress: &Progress,
) -> Result<(serde_json::Value, String), BenchError> {
    let plan = bridge_suite::BridgePlan {
        exe: cfg.exe.clone(),
        instance: cfg.instance.clone(),
        rate_hz: cfg.latency_rate_hz,
        batch: cfg.latency_batch,
        duration: Duration::from_secs_f64(if cfg.quick { 2.0 } else { 5.0 }),
        rounds: if cfg.quick { 1 } else { 3 },
        trial: Duration::from_secs_f64(if cfg.quick { 1.0 } else { 2.0 }),
        steps: if cfg.quick { 3 } else { 6 },
        confirm: (!cfg.quick).then(|| Duration::from_secs(5)),
        pin: cfg.cores.compensator.is_some(),
    };
    let suite = bridge_suite::run(&plan, progress)?;
    let json = serde_json::to_value(&suite)
        .map_err(|e| BenchError::Bridge(format!("serialising the report: {e}")))?;
    Ok((json, suite.table()))
}

#[cfg(not(feature = "bridge"))]
fn run_bridge(
    _cfg: &BenchConfig,
    _progress: &Progress,
) -> Result<(serde_json::Value, String), BenchError> {
    Err(BenchError::Bridge(NO_BRIDGE.to_string()))
}

/// What `--bridge` says in a binary built without the feature.
pub const NO_BRIDGE: &str = "this mimu was built without the `bridge` feature: build it with \
     `cargo build --release --features bridge` to measure across hosts";

fn run_local(cfg: &BenchConfig, progress: &Progress) -> Result<BenchReport, BenchError> {
    std::fs::create_dir_all(&cfg.out_dir).map_err(io_err(&cfg.out_dir))?;
    progress.stage("calibrating the simulated default unit");
    let cal = calibrate_simulated(&ImuTruth::default_unit(), &Procedure::paper(), cfg.seed)?;
    let coeffs = cal.coefficients();
    let coeffs_path = cfg.out_dir.join("coefficients.toml");
    coeffs
        .write(&coeffs_path)
        .map_err(|e| BenchError::Coefficients(e.to_string()))?;

    let kernels = kernel_suite::run(&coeffs, cfg.quick, progress)
        .map_err(|e| BenchError::Coefficients(e.to_string()))?;

    let plan = pipeline_plan(cfg, coeffs_path);
    let (latency, throughput) = if cfg.kernels_only || cfg.bridge {
        (Vec::new(), Vec::new())
    } else {
        let latency = if cfg.throughput_only {
            Vec::new()
        } else {
            pipeline_suite::latency(&plan, progress)?
        };
        (latency, pipeline_suite::throughput(&plan, progress)?)
    };

    let mut report = BenchReport::new(
        cfg.quick,
        pipeline_suite::describe_cores(&cfg.cores),
        kernels,
        latency,
        cfg.latency_rate_hz,
        cfg.latency_batch,
        throughput,
    );
    report.plots = write_plots(cfg, &report)?;
    Ok(report)
}

/// The pipeline suites' plan: the chains' binary, coefficients, cores and lengths
/// (shorter with --quick).
fn pipeline_plan(cfg: &BenchConfig, coeffs_path: std::path::PathBuf) -> PipelinePlan {
    PipelinePlan {
        exe: cfg.exe.clone(),
        instance: cfg.instance.clone(),
        coeffs_path,
        out_dir: cfg.out_dir.join("chains"),
        cores: cfg.cores,
        latency_rate_hz: cfg.latency_rate_hz,
        latency_batch: cfg.latency_batch,
        latency_duration: Duration::from_secs_f64(if cfg.quick { 2.0 } else { 5.0 }),
        latency_rounds: if cfg.quick { 1 } else { 3 },
        throughput_batches: cfg.throughput_batches.clone(),
        throughput_trial: Duration::from_secs_f64(if cfg.quick { 0.5 } else { 2.0 }),
        throughput_steps: if cfg.quick { 4 } else { 8 },
        throughput_confirm: (!cfg.quick).then(|| Duration::from_secs(10)),
    }
}

/// The kernel sweep's figure and, when the chains ran, their latency CDFs.
fn write_plots(cfg: &BenchConfig, report: &BenchReport) -> Result<Vec<String>, BenchError> {
    let kernel_png = cfg.out_dir.join("kernel_ns_per_sample.png");
    plots::kernel_sweep(&kernel_png, &report.kernel_sweep)?;
    if report.latency.is_empty() {
        return Ok(vec![kernel_png.display().to_string()]);
    }
    let cdf_png = cfg.out_dir.join("latency_cdf.png");
    let cdfs: Vec<(String, Vec<(f64, f64)>)> = report
        .latency
        .iter()
        .map(|c| (c.chain.to_string(), c.cdf.clone()))
        .collect();
    plots::latency_cdfs(
        &cdf_png,
        &format!(
            "End-to-end latency CDF, {} Hz, batch {}",
            cfg.latency_rate_hz, cfg.latency_batch
        ),
        &cdfs,
    )?;
    Ok(vec![
        kernel_png.display().to_string(),
        cdf_png.display().to_string(),
    ])
}
