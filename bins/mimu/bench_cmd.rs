//! `mimu bench`: the pipeline's benchmark program.

use anyhow::Context;
use clap::Args;
use mimu::bench::{run, BenchConfig};
use mimu::pipeline::run::Cores;
use std::path::PathBuf;

/// Measure, side by side in one run, what compensation costs: kernels against memcpy,
/// the three-process chain against the relay chain, and the loss-free throughput.
#[derive(Args)]
pub struct BenchArgs {
    /// Cut every part short: the whole run takes under a minute.
    #[arg(long)]
    quick: bool,
    /// Write the JSON report (contracts.md §5) here.
    #[arg(long, default_value = "out/bench/report.json")]
    report: PathBuf,
    /// Directory of coefficients, chain files and PNG figures.
    #[arg(long, default_value = "out/bench")]
    out_dir: PathBuf,
    /// Prefix of the iceoryx2 instance names (default: bench-<pid>).
    #[arg(long)]
    instance: Option<String>,
    /// Sample rate of the latency comparison, samples/s.
    #[arg(long, default_value_t = 10_000.0)]
    rate_hz: f64,
    /// Samples per message of the latency comparison.
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// Seed of the simulated calibration.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Do not pin the processes to cores.
    #[arg(long)]
    no_pin: bool,
    /// Measure the kernels only: no processes, no latency or throughput.
    #[arg(long)]
    kernels_only: bool,
}

pub fn run_bench(a: BenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.rate_hz.is_finite() && a.rate_hz > 0.0,
        "--rate-hz must be a positive number of samples per second"
    );
    anyhow::ensure!(a.batch >= 1, "--batch must be at least 1");
    mimu::pipeline::signals::install();
    let cores = if a.no_pin {
        Cores {
            publisher: None,
            compensator: None,
            monitor: None,
        }
    } else {
        Cores::default_placement()
    };
    let cfg = BenchConfig {
        quick: a.quick,
        exe: std::env::current_exe().context("locating the mimu binary")?,
        instance: a
            .instance
            .unwrap_or_else(|| format!("bench-{}", std::process::id())),
        out_dir: a.out_dir,
        cores,
        latency_rate_hz: a.rate_hz,
        latency_batch: a.batch,
        seed: a.seed,
        kernels_only: a.kernels_only,
    };
    let report = run(&cfg)?;
    print!("{}", report.table());
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(dir) = a.report.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    mimu::atomic_file::write_atomic(&a.report, json.as_bytes())
        .with_context(|| format!("writing {}", a.report.display()))?;
    println!("report: {}", a.report.display());
    for p in &report.plots {
        println!("figure: {p}");
    }
    Ok(())
}
