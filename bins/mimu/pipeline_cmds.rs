//! The pipeline's subcommands: `publish`, `compensate`, `monitor` (one role each, one
//! process each) and `run` (all three for each method). Parsing and printing only.

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use mimu::coeffs::Coefficients;
use mimu::estimate::calibrate_simulated;
use mimu::kernel::status::RawLimits;
use mimu::kernel::Method;
use mimu::pipeline::compensator::{compensate, CompensatorConfig};
use mimu::pipeline::monitor::{monitor, MonitorConfig};
use mimu::pipeline::publisher::{publish, PublisherConfig, Source};
use mimu::pipeline::run::{run_methods, Cores, RunConfig};
use mimu::pipeline::summary;
use mimu::pipeline::{report, signals, Pacing, WaitMode};
use mimu::procedure::Procedure;
use mimu::simulate::ImuTruth;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The pipeline's subcommands.
#[derive(Subcommand)]
pub enum PipelineCommand {
    /// Stream raw MIMU samples (simulated, or replayed from a turntable record) into
    /// the raw service.
    Publish(PublishArgs),
    /// Compensate the raw stream with a coefficient file and publish the corrected one.
    Compensate(CompensateArgs),
    /// Receive the corrected stream: latency histograms, sequence gaps, and the
    /// difference from an f64 recomputation.
    Monitor(MonitorArgs),
    /// The main job: publisher, compensator and monitor as three processes, once per
    /// method on the same input, then a side-by-side table.
    Run(RunArgs),
}

/// Options every role has.
#[derive(Args)]
pub struct RoleArgs {
    /// Instance name: services are `mimu/<instance>/raw` and `mimu/<instance>/corrected`.
    #[arg(long, default_value = "mimu")]
    instance: String,
    /// Pin to this core (defaults: publisher 0, compensator 1, monitor 0).
    #[arg(long)]
    core: Option<usize>,
    /// Do not pin.
    #[arg(long, conflicts_with = "core")]
    no_pin: bool,
    /// Write the final report as JSON here.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Print no report (it still goes to --summary); warnings still go to stderr.
    #[arg(long)]
    quiet: bool,
}

impl RoleArgs {
    /// Lock this process's memory before the role maps any shared memory (every later
    /// mapping is then faulted in at creation); says so on stderr when it may not.
    fn lock_memory(&self) -> bool {
        let lock = mimu::pipeline::memory::lock_all();
        if let Some(w) = lock.warning() {
            eprintln!("{w}");
        }
        lock.is_locked()
    }

    fn core(&self, default: usize) -> Option<usize> {
        if self.no_pin {
            None
        } else {
            Some(self.core.unwrap_or(default))
        }
    }
}

/// `mimu publish`.
#[derive(Args)]
pub struct PublishArgs {
    #[command(flatten)]
    role: RoleArgs,
    /// Samples per second; 0 streams as fast as possible.
    #[arg(long, default_value_t = 10_000.0)]
    rate_hz: f64,
    /// Samples per message (1 ..= 1024).
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// Stream for this many seconds (default 10 for a simulated source).
    #[arg(long)]
    duration: Option<f64>,
    /// Stream this many samples.
    #[arg(long)]
    samples: Option<u64>,
    /// Seed of the simulated sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Replay the raw columns of this turntable record (contracts.md §1) instead.
    #[arg(long)]
    replay: Option<PathBuf>,
    /// With --replay: stream NaN and infinite values instead of refusing the record
    /// (fault injection; the compensator flags them).
    #[arg(long, requires = "replay")]
    allow_non_finite: bool,
    /// How to keep the rate: auto (= sleep), sleep, spin, yield, burst (see docs/pipeline.md).
    #[arg(long, default_value = "auto")]
    pacing: Pacing,
    /// Wait for this many subscribers on the raw service before streaming.
    #[arg(long, default_value_t = 2)]
    wait_subscribers: usize,
    /// Give up waiting for subscribers after this many seconds (default: wait).
    #[arg(long)]
    wait_timeout: Option<f64>,
    /// Nice value to run at (negative values need CAP_SYS_NICE; refused silently and
    /// reported); keeps the publisher on time next to a spinning monitor.
    #[arg(long, default_value_t = mimu::pipeline::publisher::DEFAULT_NICE, allow_hyphen_values = true)]
    nice: i32,
}

/// `mimu compensate`.
#[derive(Args)]
pub struct CompensateArgs {
    #[command(flatten)]
    role: RoleArgs,
    /// direct, inverse-per-sample, inverse-cached or relay.
    #[arg(long, default_value = "direct")]
    method: Method,
    /// Coefficient file (default: a simulated calibration of the default unit, the
    /// same in every role).
    #[arg(long)]
    coeffs: Option<PathBuf>,
    /// spin (busy-poll), event (block on the raw event) or yield (poll with
    /// sched_yield).
    #[arg(long, default_value = "spin")]
    wait: WaitMode,
    /// Keep running after the end of a stream (wait for the next one).
    #[arg(long)]
    keep_running: bool,
}

/// `mimu monitor`.
#[derive(Args)]
pub struct MonitorArgs {
    #[command(flatten)]
    role: RoleArgs,
    /// Coefficient file of the compensator (default: the same simulated calibration).
    #[arg(long)]
    coeffs: Option<PathBuf>,
    /// spin (busy-poll), event (block on the corrected event) or yield (poll with
    /// sched_yield).
    #[arg(long, default_value = "spin")]
    wait: WaitMode,
    /// Compare one batch in this many with the f64 reference (0: none).
    #[arg(long, default_value_t = 1)]
    verify_every: u64,
    /// Write the histograms as an HdrHistogram interval log here.
    #[arg(long)]
    hlog: Option<PathBuf>,
    /// Interval length of the log, s.
    #[arg(long, default_value_t = 1.0)]
    interval_s: f64,
    /// Keep running after the end of a stream.
    #[arg(long)]
    keep_running: bool,
}

/// `mimu run`.
#[derive(Args)]
pub struct RunArgs {
    /// Bound of the whole run, s (split between the methods).
    #[arg(long, default_value_t = 12.0)]
    duration: f64,
    /// Samples per second.
    #[arg(long, default_value_t = 10_000.0)]
    rate_hz: f64,
    /// Samples per message (1 ..= 1024).
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// Seed of the simulated sensor noise (the same stream for every method).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Coefficient file (default: a simulated calibration of the default unit).
    #[arg(long)]
    coeffs: Option<PathBuf>,
    /// Methods to run, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "direct,inverse-per-sample,inverse-cached"
    )]
    methods: Vec<Method>,
    /// Write the report (contracts.md §4) here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Directory for the children's reports and interval logs (default: a new one
    /// under the temporary directory).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Instance name prefix (default: run-<pid>).
    #[arg(long)]
    instance: Option<String>,
    /// Core of the publisher.
    #[arg(long, default_value_t = 0)]
    publisher_core: usize,
    /// Core of the compensator (default: 1, or 0 on a single core).
    #[arg(long)]
    compensator_core: Option<usize>,
    /// Core of the monitor.
    #[arg(long, default_value_t = 0)]
    monitor_core: usize,
    /// Compensator's wait: spin, event or yield.
    #[arg(long, default_value = "spin")]
    compensator_wait: WaitMode,
    /// Monitor's wait: spin, event, yield, or auto (on the publisher's core: spin next
    /// to a sleeping publisher, yield next to a yielding one, event next to a spinning
    /// one).
    #[arg(long, default_value = "auto")]
    monitor_wait: String,
    /// Publisher pacing: auto, sleep, spin, yield or burst.
    #[arg(long, default_value = "auto")]
    pacing: Pacing,
    /// Compare one batch in this many with the f64 reference (0: none); at very high
    /// rates the monitor's f64 recomputation is the bottleneck.
    #[arg(long, default_value_t = 1)]
    verify_every: u64,
}

/// Run a pipeline subcommand.
pub fn run(cmd: PipelineCommand) -> anyhow::Result<std::process::ExitCode> {
    signals::install();
    match cmd {
        PipelineCommand::Publish(a) => run_publish(a),
        PipelineCommand::Compensate(a) => run_compensate(a),
        PipelineCommand::Monitor(a) => run_monitor(a),
        PipelineCommand::Run(a) => run_run(a),
    }?;
    Ok(std::process::ExitCode::SUCCESS)
}

fn seconds(name: &str, s: f64) -> anyhow::Result<Duration> {
    if !s.is_finite() || s < 0.0 {
        bail!("--{name} must be a number of seconds ≥ 0, got {s}");
    }
    Ok(Duration::from_secs_f64(s))
}

/// Seed of the simulated calibration that gives the default coefficients.
const CALIBRATION_SEED: u64 = 1;

/// The coefficients of a role: the file, or a simulated calibration of the default
/// unit (the paper's procedure, seeded: compensator and monitor started by hand
/// compute the same coefficients without a file).
fn coefficients(path: Option<&Path>) -> anyhow::Result<(Coefficients, String)> {
    match path {
        Some(p) => Ok((
            Coefficients::read(p).with_context(|| format!("coefficients {}", p.display()))?,
            p.display().to_string(),
        )),
        None => {
            let truth = ImuTruth::default_unit();
            let cal = calibrate_simulated(&truth, &Procedure::paper(), CALIBRATION_SEED)
                .context("simulated calibration of the default unit")?;
            Ok((
                cal.coefficients(),
                format!("simulated calibration of the default unit (paper procedure, seed {CALIBRATION_SEED})"),
            ))
        }
    }
}

fn write_summary<T: serde::Serialize>(path: Option<&Path>, value: &T) -> anyhow::Result<()> {
    if let Some(p) = path {
        summary::write(p, value)?;
    }
    Ok(())
}

fn run_publish(a: PublishArgs) -> anyhow::Result<()> {
    let mut cfg = PublisherConfig::new(&a.role.instance);
    cfg.rate_hz = a.rate_hz;
    cfg.batch = a.batch;
    cfg.samples = a.samples;
    cfg.duration = match (a.duration, a.samples.is_some() || a.replay.is_some()) {
        (Some(d), _) => Some(seconds("duration", d)?),
        (None, true) => None,
        (None, false) => Some(Duration::from_secs(10)),
    };
    cfg.source = match a.replay {
        Some(p) if a.allow_non_finite => Source::ReplayLenient(p),
        Some(p) => Source::Replay(p),
        None => Source::Simulated { seed: a.seed },
    };
    cfg.pacing = a.pacing;
    cfg.wait_subscribers = a.wait_subscribers;
    cfg.wait_timeout = a
        .wait_timeout
        .map(|s| seconds("wait-timeout", s))
        .transpose()?;
    cfg.core = a.role.core(0);
    cfg.nice = Some(a.nice);
    if !a.role.quiet && cfg.wait_subscribers > 0 {
        eprintln!(
            "publish: waiting for {} subscriber(s) on mimu/{}/raw …",
            cfg.wait_subscribers, cfg.instance
        );
    }
    let memory_locked = a.role.lock_memory();
    let mut s = publish(&cfg)?;
    s.memory_locked = memory_locked;
    write_summary(a.role.summary.as_deref(), &s)?;
    if !a.role.quiet {
        println!("{}", report::publisher_line(&s));
    }
    Ok(())
}

fn run_compensate(a: CompensateArgs) -> anyhow::Result<()> {
    let (coeffs, _) = coefficients(a.coeffs.as_deref())?;
    let cfg = CompensatorConfig {
        instance: a.role.instance.clone(),
        method: a.method,
        coeffs,
        limits: RawLimits::default_unit(),
        wait: a.wait,
        core: a.role.core(1.min(mimu::pipeline::clock::core_count() - 1)),
        exit_on_end: !a.keep_running,
    };
    let memory_locked = a.role.lock_memory();
    let mut s = compensate(&cfg)?;
    s.memory_locked = memory_locked;
    write_summary(a.role.summary.as_deref(), &s)?;
    if !a.role.quiet {
        println!("{}", report::compensator_line(&s));
    }
    Ok(())
}

fn run_monitor(a: MonitorArgs) -> anyhow::Result<()> {
    let (coeffs, _) = coefficients(a.coeffs.as_deref())?;
    let mut cfg = MonitorConfig::new(&a.role.instance, coeffs);
    cfg.wait = a.wait;
    cfg.core = a.role.core(0);
    cfg.exit_on_end = !a.keep_running;
    cfg.verify_every = a.verify_every;
    cfg.hlog = a.hlog;
    cfg.interval = seconds("interval-s", a.interval_s)?.max(Duration::from_millis(10));
    let memory_locked = a.role.lock_memory();
    let mut s = monitor(&cfg)?;
    s.memory_locked = memory_locked;
    write_summary(a.role.summary.as_deref(), &s)?;
    if !a.role.quiet {
        print!("{}", report::monitor_table(&s));
    }
    Ok(())
}

fn run_run(a: RunArgs) -> anyhow::Result<()> {
    let duration = seconds("duration", a.duration)?;
    let monitor_wait = match a.monitor_wait.as_str() {
        "auto" => None,
        other => Some(other.parse::<WaitMode>()?),
    };
    let (coeffs, origin) = coefficients(a.coeffs.as_deref())?;
    let pid = std::process::id();
    let instance = a.instance.unwrap_or_else(|| format!("run-{pid}"));
    let out_dir = a
        .out_dir
        .unwrap_or_else(|| std::env::temp_dir().join(format!("mimu-{instance}")));
    let cores = Cores {
        publisher: Some(a.publisher_core),
        compensator: Some(
            a.compensator_core
                .unwrap_or(Cores::default_placement().compensator.unwrap_or(0)),
        ),
        monitor: Some(a.monitor_core),
    };
    let cfg = RunConfig {
        exe: std::env::current_exe().context("locating the mimu binary")?,
        instance,
        coeffs,
        coeffs_origin: origin,
        methods: a.methods,
        duration,
        rate_hz: a.rate_hz,
        batch: a.batch,
        seed: a.seed,
        cores,
        compensator_wait: a.compensator_wait,
        monitor_wait,
        pacing: a.pacing,
        verify_every: a.verify_every,
        out_dir: out_dir.clone(),
    };
    eprintln!(
        "mimu run: {} method(s), {} Hz, batch {}, {:.1} s in all; files in {}",
        cfg.methods.len(),
        cfg.rate_hz,
        cfg.batch,
        a.duration,
        out_dir.display()
    );
    let outcome = run_methods(&cfg)?;
    print!("{}", report::run_table(&outcome));
    if outcome.chains.iter().any(|c| c.interrupted) {
        println!("(interrupted: the figures cover the part that ran)");
    }
    if let Some(path) = a.report {
        let json = report::run_json(&outcome, a.duration);
        let text = serde_json::to_vec_pretty(&json)?;
        mimu::atomic_file::write_atomic(&path, &text)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("report: {}", path.display());
    }
    Ok(())
}
