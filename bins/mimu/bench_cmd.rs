//! `mimu bench`: the pipeline's benchmark program (its body is `bench/`).

use crate::bench::{run, BenchConfig};
use crate::progress::Progress;
use crate::{outputs, values};
use anyhow::Context;
use clap::Args;
use mimu::pipeline::run::Cores;
use std::path::PathBuf;

/// Measure, side by side in one run, what compensation costs: kernels against memcpy,
/// the three-process chain against the relay chain, and the loss-free throughput.
#[derive(Args)]
#[command(after_help = "\
Examples:
  mimu bench --quick                                   # everything, cut short: under a minute
  mimu bench --report out/bench/report.json --out-dir out/bench   # the full run, minutes
  mimu bench --kernels-only --quick                    # kernels against memcpy, no processes
  mimu bench --throughput-only --throughput-batches 1024   # the loss-free rate at batch 1024, confirmed
  mimu bench --quick --rate-hz 20000 --batch 8 --no-pin
  mimu bench --bridge --quick                          # across two hosts (root, feature bridge): local vs bridge vs Zenoh only
  mimu bench --bridge --rate-hz 1000000 --batch 1024   # the same comparison at 10^6 samples/s in 1024-sample batches

A full run prints one progress line per stage and trial on stderr when it is a terminal.")]
pub struct BenchArgs {
    /// Cut every part short: the whole run takes under a minute.
    #[arg(long)]
    quick: bool,
    /// Write the JSON report (docs/formats.md §5) here.
    #[arg(long, value_name = "JSON", default_value = "out/bench/report.json")]
    report: PathBuf,
    /// Directory of coefficients, chain files and PNG figures.
    #[arg(long, value_name = "DIR", default_value = "out/bench")]
    out_dir: PathBuf,
    /// Prefix of the iceoryx2 instance names [default: bench-<pid>].
    #[arg(long)]
    instance: Option<String>,
    /// Sample rate of the latency comparison, samples/s (> 0).
    #[arg(long, value_name = "HZ", default_value_t = 10_000.0,
          value_parser = values::positive_f64, allow_negative_numbers = true)]
    rate_hz: f64,
    /// Samples per message of the latency comparison, 1 ..= 1024.
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = values::batch_size, allow_negative_numbers = true)]
    batch: usize,
    /// Seed of the simulated calibration whose coefficients the kernels use.
    #[arg(long, default_value_t = 1, value_parser = values::seed, allow_negative_numbers = true)]
    seed: u64,
    /// Do not pin the processes to cores.
    #[arg(long)]
    no_pin: bool,
    /// Measure the kernels only: no processes, no latency or throughput.
    #[arg(long, conflicts_with = "throughput_only")]
    kernels_only: bool,
    /// Measure the kernels and the throughput only (no latency comparison).
    #[arg(long)]
    throughput_only: bool,
    /// Across two hosts on this machine (two network namespaces and a veth pair; needs
    /// root and the `bridge` feature): latency of the local chain, of the chain across
    /// `mimu bridge`, and of plain Zenoh (`mimu bridge probe`), side by side at --rate-hz
    /// and --batch, and the bridge's loss-free throughput at batch 1024 (instead of the
    /// local latency and throughput suites; the kernels are measured as ever).
    #[arg(long, conflicts_with_all = ["kernels_only", "throughput_only"])]
    bridge: bool,
    /// Batch sizes of the throughput search, comma-separated, each 1 ..= 1024.
    #[arg(long, value_name = "N,N,…", value_delimiter = ',', default_value = "1,8,64,1024",
          value_parser = values::batch_size)]
    throughput_batches: Vec<usize>,
}

/// `mimu bench`: every suite, the table on stdout, the JSON report and the figures.
pub fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    check_bench_outputs(&args)?;
    mimu::pipeline::signals::install();
    let cores = if args.no_pin {
        Cores {
            publisher: None,
            compensator: None,
            monitor: None,
        }
    } else {
        Cores::default_placement()
    };
    let cfg = BenchConfig {
        quick: args.quick,
        exe: std::env::current_exe().context("locating the mimu binary")?,
        instance: args
            .instance
            .unwrap_or_else(|| format!("bench-{}", std::process::id())),
        out_dir: args.out_dir,
        cores,
        latency_rate_hz: args.rate_hz,
        latency_batch: args.batch,
        seed: args.seed,
        kernels_only: args.kernels_only,
        throughput_only: args.throughput_only,
        throughput_batches: args.throughput_batches,
        bridge: args.bridge,
    };
    tracing::debug!(?cfg, "benchmark");
    let progress = Progress::on_terminal();
    let outcome = run(&cfg, &progress)?;
    write_bench_report(outcome, &args.report)
}

/// The outputs checked before minutes of measurement, not after (the report's
/// directory is created if needed, like --out-dir), and --bridge's requirements.
fn check_bench_outputs(args: &BenchArgs) -> anyhow::Result<()> {
    let report_dir = args.report.parent().filter(|d| !d.as_os_str().is_empty());
    outputs::check_output_dir(report_dir.unwrap_or(std::path::Path::new(".")))
        .and_then(|()| match args.report.is_dir() {
            true => Err(format!(
                "{} is a directory: give a file name",
                args.report.display()
            )),
            false => Ok(()),
        })
        .map_err(|e| anyhow::anyhow!("--report {}: {e}", args.report.display()))?;
    outputs::check_output_dir(&args.out_dir)
        .map_err(|e| anyhow::anyhow!("--out-dir {}: {e}", args.out_dir.display()))?;
    if args.bridge {
        // Before minutes of kernels, not after.
        if !cfg!(feature = "bridge") {
            anyhow::bail!("--bridge: {}", crate::bench::NO_BRIDGE);
        }
        mimu::testbed::check_requirements().map_err(|e| anyhow::anyhow!("--bridge: {e}"))?;
    }
    Ok(())
}

/// Print the table (and the bridge's), write the JSON report and name the figures.
fn write_bench_report(
    outcome: crate::bench::BenchOutcome,
    path: &std::path::Path,
) -> anyhow::Result<()> {
    let report = outcome.report;
    print!("{}", report.table());
    let mut json = serde_json::to_value(&report)?;
    if let Some((bridge, table)) = outcome.bridge {
        print!("{table}");
        json["bridge"] = bridge;
    }
    let json = serde_json::to_string_pretty(&json)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    mimu::atomic_file::write_atomic(path, json.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    println!("report: {}", path.display());
    for p in &report.plots {
        println!("figure: {p}");
    }
    Ok(())
}
