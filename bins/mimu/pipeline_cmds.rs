//! The pipeline's subcommands: `publish`, `compensate`, `monitor` (one role each, one
//! process each) and `run` (all three for each method). Parsing and printing only:
//! each role command fills the library's role configuration (or reads it whole with
//! `--config`, as `mimu run` starts its children) and calls the role.

use crate::{exit, outputs, values};
use anyhow::Context;
use clap::{Args, Subcommand};
use mimu::kernel::Method;
use mimu::pipeline::coeffs_source::CoeffsSource;
use mimu::pipeline::compensator::{compensate, CompensatorConfig};
use mimu::pipeline::monitor::{monitor, MonitorConfig};
use mimu::pipeline::publisher::{publish, replay_kind, PublisherConfig, Source, DEFAULT_NICE};
use mimu::pipeline::run::chart::{cost_accuracy_chart, latency_chart};
use mimu::pipeline::run::verdict;
use mimu::pipeline::run::{
    run_methods, runs_baseline, scenario, validate_run, Cores, RunConfig, Scenario,
};
use mimu::pipeline::summary::{self, StreamFaults};
use mimu::pipeline::udp_ingest::{self, UdpIngestConfig, UdpIngestSummary};
use mimu::pipeline::{report, signals, Pacing, RoleJob, WaitMode};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// The pipeline's subcommands.
#[derive(Subcommand)]
pub enum PipelineCommand {
    /// Stream raw MIMU samples (simulated, or replayed from a turntable record) into
    /// mimu/<instance>/raw.
    #[command(after_help = PUBLISH_EXAMPLES)]
    Publish(PublishArgs),
    /// Compensate mimu/<instance>/raw with a coefficient file and publish
    /// mimu/<instance>/corrected.
    #[command(after_help = COMPENSATE_EXAMPLES)]
    Compensate(CompensateArgs),
    /// Receive mimu/<instance>/corrected: latency histograms, sequence gaps, and the
    /// difference from an f64 recomputation.
    #[command(after_help = MONITOR_EXAMPLES)]
    Monitor(MonitorArgs),
    /// The main job: publisher, compensator and monitor as three processes, once per
    /// method on the same input, then a side-by-side table.
    #[command(after_help = RUN_EXAMPLES)]
    Run(RunArgs),
}

const PUBLISH_EXAMPLES: &str = "Examples:
  mimu publish                                     # simulated unit, 10 kHz, batch 1, 10 s
  mimu publish --rate-hz 100000 --batch 64 --duration 5
  mimu publish --replay record.csv --rate-hz 1000  # the raw columns of a turntable record
  mimu publish --replay faults.csv --allow-non-finite
  mimu publish --replay imu.csv                    # a raw log (t_ns,gx,..,az) or EuRoC imu0/data.csv, in its own time
  mimu publish --replay imu.csv --speed 10         # ten times faster than recorded
  mimu publish --replay imu.csv --as-fast-as-possible --batch 256
  mimu publish --config job.json                   # a whole job as JSON (what `mimu run` uses; - for stdin)

--replay tells a turntable record from a raw log by its header. A raw log keeps its sample
times on the wire (sample_ns = the file's t_ns, flag FILE_TIME) and its rate is the file's:
--rate-hz is refused with it; gaps in its time stamps are reported.
The publisher waits until the compensator and the monitor listen (--wait-subscribers).
Exit codes: 0 clean; 1 error; 2 bad command line; 3 messages not delivered (see --allow-loss).
With --udp (docs/formats.md §8): 3 also for lost or late datagrams (--allow-loss excuses
them) and for refused input, which --allow-loss does not excuse: malformed datagrams,
datagrams from another address than the first sender's, an end datagram behind what
arrived, samples whose time or index does not increase.";

const COMPENSATE_EXAMPLES: &str = "Examples:
  mimu compensate                                  # direct method, default coefficients, core 1
  mimu compensate --coeffs coeffs.toml --method inverse-per-sample
  mimu compensate --wait event --no-pin --keep-running

Give the monitor the same --coeffs. One compensator per instance: a second one is refused.
Exit codes: 0 clean; 1 error; 2 bad command line; 3 raw samples lost (see --allow-loss).";

const MONITOR_EXAMPLES: &str = "Examples:
  mimu monitor --hlog latency.hlog                 # core 0, busy-polls, checks every batch
  mimu monitor --coeffs coeffs.toml --wait event --verify-every 10
  mimu monitor --summary monitor.json --quiet

Exit codes: 0 every sample received and matching; 1 error; 2 bad command line;
3 samples lost, out of order or mismatched (see --allow-loss), or samples --verify-every
asked for not verified (the reasons are in the report; see --allow-unverified).";

const RUN_EXAMPLES: &str = "Examples:
  mimu run                                         # 15 s: the four methods and the relay baseline in 3 rotated rounds, 10^6 samples/s in 1024-sample messages, a thermal unit warming 25 -> 35 °C
  mimu run --constant-temperature                  # the same with constant coefficients (no temperature on the wire)
  mimu run --scenario classic                      # 10^4 samples/s, one sample a message, constant coefficients (= --rate-hz 10000 --batch 1)
  mimu run --duration 30 --report run.json --plot latency.png
  mimu run --methods direct,relay --rate-hz 100000 --batch 64
  mimu run --coeffs coeffs.toml --out-dir out/run --no-baseline

The chains (each method, then the relay) take turns in up to --rounds rounds, the order
rotated by one each round; every turn streams the same seeded input, (duration − 0.3 s) /
(chains × rounds) − 0.6 s (fewer rounds when a turn would stream under 0.3 s, so the run
keeps --duration). The headline is paired: each compensator also times every method on the
message it served, so every message gives each method's cost ÷ direct's on the same data
(median, 95 % block-bootstrap interval); the verdict ranks from it, or says the machine was
too busy to tell (loss, or > 2 % of a role core's idle time taken). The relay baseline (copies,
no compensation) at the same rate and batch shows the machine's share: what a method adds to
the relay's p50 is the method's when its kernel's extra time per message explains it, a p99
within 2× the relay's is the machine's. The latency chart (PNG, percentile against µs, both
log) goes to --plot, by default latency.png in --out-dir.

Exit codes: 0 every chain clean; 1 error; 2 bad command line; 3 a chain lost, reordered or
mismatched samples (see --allow-loss).";

/// Options every role has.
#[derive(Args)]
pub struct RoleArgs {
    /// Instance name: services are mimu/<instance>/raw and mimu/<instance>/corrected.
    #[arg(long, default_value = "mimu")]
    instance: String,
    /// Pin to this core (defaults: publisher 0, compensator 1, monitor 0).
    #[arg(long, value_parser = values::core)]
    core: Option<usize>,
    /// Do not pin.
    #[arg(long, conflicts_with = "core")]
    no_pin: bool,
    /// Write the final report as JSON here.
    #[arg(long, value_parser = outputs::output_file)]
    summary: Option<PathBuf>,
    /// Print no report (it still goes to --summary); warnings still go to stderr.
    #[arg(long)]
    quiet: bool,
    /// Exit 0 even when samples were lost or mismatched (they are still reported); a stream with
    /// refused messages, a lost publisher or two publishers still exits 3.
    #[arg(long)]
    allow_loss: bool,
    /// Read the whole job (configuration, summary path, quiet) as JSON from this file
    /// (`-`: stdin) instead of the other flags.
    #[arg(long, exclusive = true)]
    config: Option<PathBuf>,
}

impl RoleArgs {
    fn core(&self, default: usize) -> Option<usize> {
        if self.no_pin {
            None
        } else {
            Some(self.core.unwrap_or(default))
        }
    }

    /// The job: read from `--config`, or `config` wrapped with these flags.
    fn job<C: DeserializeOwned>(&self, config: impl FnOnce() -> C) -> anyhow::Result<RoleJob<C>> {
        match &self.config {
            Some(path) => read_job(path),
            None => Ok(RoleJob {
                config: config(),
                summary: self.summary.clone(),
                quiet: self.quiet,
                allow_loss: self.allow_loss,
            }),
        }
    }
}

fn read_job<C: DeserializeOwned>(path: &Path) -> anyhow::Result<RoleJob<C>> {
    let mut text = String::new();
    if path == Path::new("-") {
        std::io::stdin()
            .read_to_string(&mut text)
            .context("reading the job from stdin")?;
    } else {
        text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the job {}", path.display()))?;
    }
    let job: RoleJob<C> =
        serde_json::from_str(&text).with_context(|| format!("the job in {}", path.display()))?;
    // The job's summary path is checked before the role starts, as --summary is.
    if let Some(summary) = &job.summary {
        outputs::check_output_file(summary)
            .map_err(|e| anyhow::anyhow!("the job in {}: summary {e}", path.display()))?;
    }
    Ok(job)
}

/// `mimu publish`.
#[derive(Args)]
pub struct PublishArgs {
    #[command(flatten)]
    role: RoleArgs,
    /// Samples per second, Hz; 0 streams as fast as possible [default: 10000; a raw
    /// log's rate is its own and this is refused with it].
    #[arg(long, value_parser = values::rate_hz, allow_negative_numbers = true)]
    rate_hz: Option<f64>,
    /// Replay a raw log this many times faster than recorded (1: real time; 0: as
    /// fast as possible).
    #[arg(
        long,
        default_value = "1",
        allow_negative_numbers = true,
        requires = "replay"
    )]
    speed: f64,
    /// Replay a raw log unpaced (the same as --speed 0).
    #[arg(long, conflicts_with = "speed", requires = "replay")]
    as_fast_as_possible: bool,
    /// Samples per message (1 ..= 1024); not with --udp, where each datagram is one
    /// message.
    #[arg(long, default_value = "1", value_parser = values::batch_size, allow_negative_numbers = true)]
    batch: usize,
    /// Stream for this many seconds (default: 10 for a simulated source, the whole
    /// record for a replay).
    #[arg(long, value_parser = values::seconds, allow_negative_numbers = true)]
    duration: Option<Duration>,
    /// Stream this many samples in all (the first limit reached ends the stream).
    #[arg(long, value_parser = values::count, allow_negative_numbers = true)]
    samples: Option<u64>,
    /// Seed of the simulated sensor noise.
    #[arg(long, default_value = "1", value_parser = values::seed, allow_negative_numbers = true)]
    seed: u64,
    /// Replay this file instead: the raw columns of a turntable record
    /// (docs/formats.md §1), or a raw log or EuRoC IMU CSV (§6), or an MCAP file's
    /// sensor_msgs/msg/Imu messages (§7), with its own timing.
    #[arg(long)]
    replay: Option<PathBuf>,
    /// With --replay: stream NaN and infinite values instead of refusing the record
    /// (fault injection; the compensator flags them).
    #[arg(long, requires = "replay")]
    allow_non_finite: bool,
    /// With --replay of an MCAP file with several sensor_msgs/msg/Imu channels: the
    /// topic of the one to play.
    #[arg(long, requires = "replay")]
    topic: Option<String>,
    /// How to keep the rate: auto (sleep if a batch period is ≥ 40 µs, else yield),
    /// sleep, spin, yield or burst (see docs/pipeline.md).
    #[arg(long, default_value = "auto")]
    pacing: Pacing,
    /// Wait for this many subscribers on the raw service before streaming.
    #[arg(long, default_value = "2", value_parser = values::count, allow_negative_numbers = true)]
    wait_subscribers: u64,
    /// Give up waiting for subscribers after this many seconds and exit 1 (default:
    /// wait until stopped, saying every 5 s what it waits for)
    #[arg(long, value_parser = values::seconds, allow_negative_numbers = true)]
    wait_timeout: Option<Duration>,
    /// Nice value to run at (negative values need CAP_SYS_NICE; refused silently and
    /// reported); keeps the publisher on time next to a spinning monitor.
    #[arg(long, default_value_t = DEFAULT_NICE, allow_negative_numbers = true)]
    nice: i32,
    /// Receive a live sensor's UDP datagrams on ADDR:PORT instead (docs/pipeline.md
    /// "UDP input"); the stream ends with the sender's end datagram, after
    /// --idle-timeout, or on Ctrl-C.
    #[arg(long, value_name = "ADDR:PORT", value_parser = crate::udp_cmd::addr_port,
          conflicts_with_all = ["replay", "rate_hz", "samples", "duration", "seed", "pacing", "batch"])]
    udp: Option<String>,
    /// With --udp: end the stream after this many seconds without a datagram.
    #[arg(long, requires = "udp", value_parser = values::seconds, allow_negative_numbers = true)]
    idle_timeout: Option<Duration>,
}

impl PublishArgs {
    fn udp_config(&self) -> UdpIngestConfig {
        UdpIngestConfig {
            instance: self.role.instance.clone(),
            listen: self.udp.clone().unwrap_or_default(),
            wait_subscribers: self.wait_subscribers as usize,
            wait_timeout: self.wait_timeout,
            idle_timeout: self.idle_timeout,
            core: self.role.core(0),
        }
    }

    fn config(&self) -> PublisherConfig {
        let bounded = self.samples.is_some() || self.replay.is_some();
        let log = self
            .replay
            .as_deref()
            .and_then(replay_kind)
            .is_some_and(|k| k.is_raw_log());
        PublisherConfig {
            instance: self.role.instance.clone(),
            source: match &self.replay {
                Some(p) if log => Source::ReplayLog {
                    path: p.clone(),
                    allow_non_finite: self.allow_non_finite,
                    topic: self.topic.clone(),
                },
                Some(p) if self.allow_non_finite => Source::ReplayLenient(p.clone()),
                Some(p) => Source::Replay(p.clone()),
                None => Source::Simulated {
                    seed: self.seed,
                    thermal: None,
                },
            },
            // A log's rate is its own; one given anyway is refused by the publisher.
            rate_hz: self.rate_hz.unwrap_or(if log { 0.0 } else { 10_000.0 }),
            speed: if self.as_fast_as_possible {
                0.0
            } else {
                self.speed
            },
            batch: self.batch,
            samples: self.samples,
            duration: self
                .duration
                .or((!bounded).then_some(Duration::from_secs(10))),
            wait_subscribers: self.wait_subscribers as usize,
            wait_corrected_subscribers: 0,
            wait_timeout: self.wait_timeout,
            core: self.role.core(0),
            pacing: self.pacing,
            nice: Some(self.nice),
        }
    }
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
    #[arg(long, default_value = "1", value_parser = values::count, allow_negative_numbers = true)]
    verify_every: u64,
    /// Exit 0 even when batches --verify-every asked for could not be compared (they are
    /// still counted by reason); without it they exit 3, --allow-loss or not.
    #[arg(long)]
    allow_unverified: bool,
    /// Write the histograms as an HdrHistogram interval log here.
    #[arg(long, value_parser = outputs::output_file)]
    hlog: Option<PathBuf>,
    /// Interval length of the log, seconds (at least 0.01).
    #[arg(long, default_value = "1", value_parser = values::seconds, allow_negative_numbers = true)]
    interval_s: Duration,
    /// Keep running after the end of a stream.
    #[arg(long)]
    keep_running: bool,
}

/// `mimu run`.
#[derive(Args)]
pub struct RunArgs {
    /// Bound of the whole run, seconds (split between the methods and the baseline).
    #[arg(long, default_value = "15", value_parser = values::seconds, allow_negative_numbers = true)]
    duration: Duration,
    /// Rounds at most: every chain (each method, then the relay) streams once per
    /// round, the order rotated by one each round; fewer when a turn would stream
    /// under 0.3 s.
    #[arg(long, default_value_t = mimu::pipeline::run::DEFAULT_ROUNDS, value_parser = rounds)]
    rounds: usize,
    /// Rate and batch: batched (10^6 samples/s in 1024-sample messages, where the kernel
    /// is a visible part of the latency) or classic (10^4 samples/s, one sample a
    /// message: the IPC's floor); --rate-hz and --batch override either.
    #[arg(long, default_value = "batched")]
    scenario: Scenario,
    /// Samples per second, Hz; 0 streams as fast as possible [default: the scenario's].
    #[arg(long, value_parser = values::rate_hz, allow_negative_numbers = true)]
    rate_hz: Option<f64>,
    /// Samples per message (1 ..= 1024) [default: the scenario's].
    #[arg(long, value_parser = values::batch_size, allow_negative_numbers = true)]
    batch: Option<usize>,
    /// Do not run the relay baseline chain after the methods.
    #[arg(long)]
    no_baseline: bool,
    /// Write the latency chart (PNG) here [default: latency.png in --out-dir].
    #[arg(long, value_name = "PNG", value_parser = outputs::output_file)]
    plot: Option<PathBuf>,
    /// Draw no latency chart.
    #[arg(long, conflicts_with = "plot")]
    no_plot: bool,
    /// Seed of the simulated sensor noise (the same stream for every method).
    #[arg(long, default_value = "1", value_parser = values::seed, allow_negative_numbers = true)]
    seed: u64,
    /// Coefficient file [default: the batched scenario's thermal unit's exact
    /// coefficients (format /2), the classic scenario's simulated calibration of the
    /// default unit]. A file with temperature terms streams the thermal unit along the
    /// warm-up ramp.
    #[arg(long)]
    coeffs: Option<PathBuf>,
    /// Stream the default unit at a constant temperature with constant coefficients
    /// (no temperature on the wire), whatever the scenario.
    #[arg(long)]
    constant_temperature: bool,
    /// Methods to run, comma-separated: direct, inverse-per-sample, inverse-cached,
    /// inverse-textbook (the traditional model as usually written: S(T), c(T) and a
    /// general 3×3 inverse per sample, scalar f64 — the yardstick, not a product
    /// kernel), relay.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "direct,inverse-per-sample,inverse-cached,inverse-textbook"
    )]
    methods: Vec<Method>,
    /// Do not time every method on each message beside the served one (the paired
    /// ratios of the verdict).
    #[arg(long)]
    no_paired: bool,
    /// Write the report (docs/formats.md §4) here.
    #[arg(long, value_parser = outputs::output_file)]
    report: Option<PathBuf>,
    /// Directory for the children's reports and interval logs (default: a new one
    /// under the temporary directory).
    #[arg(long, value_parser = outputs::output_dir)]
    out_dir: Option<PathBuf>,
    /// Instance name prefix (default: run-<pid>).
    #[arg(long)]
    instance: Option<String>,
    /// Core of the publisher.
    #[arg(long, default_value = "0", value_parser = values::core)]
    publisher_core: usize,
    /// Core of the compensator (default: 1, or 0 on a single core).
    #[arg(long, value_parser = values::core)]
    compensator_core: Option<usize>,
    /// Core of the monitor.
    #[arg(long, default_value = "0", value_parser = values::core)]
    monitor_core: usize,
    /// Compensator's wait: spin, event or yield.
    #[arg(long, default_value = "spin")]
    compensator_wait: WaitMode,
    /// Monitor's wait: spin, event, yield, or auto (on the publisher's core: spin next
    /// to a sleeping publisher, yield next to a yielding one, event next to a spinning
    /// one).
    #[arg(long, default_value = "auto", value_parser = monitor_wait)]
    monitor_wait: AutoWait,
    /// Publisher pacing: auto (sleep if a batch period is ≥ 40 µs, else yield), sleep,
    /// spin, yield or burst.
    #[arg(long, default_value = "auto")]
    pacing: Pacing,
    /// Compare one batch in this many with the f64 reference (0: none); at very high
    /// rates the monitor's f64 recomputation is the bottleneck.
    #[arg(long, default_value = "1", value_parser = values::count, allow_negative_numbers = true)]
    verify_every: u64,
    /// Exit 0 even when a chain lost or mismatched samples (they are still reported); a stream with
    /// refused messages, a lost publisher or two publishers still exits 3.
    #[arg(long)]
    allow_loss: bool,
}

/// `--rounds`: a whole number of at least 1.
fn rounds(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("0 rounds run nothing: give at least 1".into()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("{s:?} is not a whole number of rounds")),
    }
}

/// A wait mode, or `auto` (`None`).
#[derive(Debug, Clone, Copy)]
pub struct AutoWait(Option<WaitMode>);

fn monitor_wait(s: &str) -> Result<AutoWait, String> {
    match s {
        "auto" => Ok(AutoWait(None)),
        other => other
            .parse()
            .map(|m| AutoWait(Some(m)))
            .map_err(|e: mimu::pipeline::wait::ParseWaitModeError| format!("{e} or auto")),
    }
}

/// Run a pipeline subcommand.
pub fn run(cmd: PipelineCommand) -> anyhow::Result<ExitCode> {
    signals::install();
    match cmd {
        PipelineCommand::Publish(args) if args.udp.is_some() => {
            let job = args.role.job(|| args.udp_config())?;
            run_role(job, udp_ingest::ingest, report_udp)
        }
        PipelineCommand::Publish(args) => {
            let job = args.role.job(|| args.config())?;
            run_role(job, publish, report::publisher_line)
        }
        PipelineCommand::Compensate(args) => {
            signals::install_reload();
            let job = args.role.job(|| CompensatorConfig {
                instance: args.role.instance.clone(),
                method: args.method,
                coeffs: CoeffsSource::from_path(args.coeffs.clone()),
                wait: args.wait,
                core: args
                    .role
                    .core(1.min(mimu::pipeline::clock::core_count() - 1)),
                exit_on_end: !args.keep_running,
                paired: false,
            })?;
            run_role(job, compensate, report::compensator_line)
        }
        PipelineCommand::Monitor(args) => {
            signals::install_reload();
            let job = args.role.job(|| {
                let mut cfg = MonitorConfig::new(
                    &args.role.instance,
                    CoeffsSource::from_path(args.coeffs.clone()),
                );
                cfg.wait = args.wait;
                cfg.core = args.role.core(0);
                cfg.exit_on_end = !args.keep_running;
                cfg.verify_every = args.verify_every;
                cfg.allow_unverified = args.allow_unverified;
                cfg.hlog = args.hlog.clone();
                cfg.interval = args.interval_s.max(Duration::from_millis(10));
                cfg
            })?;
            run_role(job, monitor, report::monitor_table)
        }
        PipelineCommand::Run(args) => run_pipeline(args),
    }
}

/// A summary that records whether its process locked its memory.
trait LockedMemory {
    fn set_memory_locked(&mut self, locked: bool);
}

macro_rules! locked_memory {
    ($($t:ty),*) => {$(
        impl LockedMemory for $t {
            fn set_memory_locked(&mut self, locked: bool) {
                self.memory_locked = locked;
            }
        }
    )*};
}
locked_memory!(
    UdpIngestSummary,
    summary::PublisherSummary,
    summary::CompensatorSummary,
    summary::MonitorSummary
);

fn report_udp(s: &UdpIngestSummary) -> String {
    let d = &s.datagrams;
    format!(
        "published {} samples ({} messages) from {} datagrams; lost {} in {} gaps, late {}, \
         malformed {}, foreign {}; samples refused {}; sender numbered {} samples; end {}",
        s.samples_published,
        s.messages_published,
        d.received,
        d.lost,
        d.gaps,
        d.late,
        d.malformed,
        d.foreign,
        s.samples_time_not_increasing + s.samples_index_not_increasing,
        s.stream_samples,
        if s.end_received {
            "received"
        } else {
            "not received"
        }
    )
}

/// Lock memory, run the role, write and print its report; exit code 3 when the stream
/// had faults and the job does not allow loss.
fn run_role<C, S, E>(
    job: RoleJob<C>,
    role: impl FnOnce(&C) -> Result<S, E>,
    report_text: impl FnOnce(&S) -> String,
) -> anyhow::Result<ExitCode>
where
    S: Serialize + StreamFaults + LockedMemory,
    E: std::error::Error + Send + Sync + 'static,
{
    // Before the role maps any shared memory: every later mapping is then faulted in
    // at creation.
    let lock = mimu::pipeline::memory::lock_all();
    if let Some(w) = lock.warning() {
        tracing::warn!("{w}");
    }
    let mut s = role(&job.config)?;
    s.set_memory_locked(lock.is_locked());
    if let Some(p) = &job.summary {
        summary::write(p, &s)?;
    }
    if !job.quiet {
        let text = report_text(&s);
        print!("{text}");
        if !text.ends_with('\n') {
            println!();
        }
    }
    Ok(verdict(&s.faults(), s.untrusted(), job.allow_loss))
}

/// Say each fault on stderr; the exit code they give.
fn verdict(faults: &[String], untrusted: bool, allow_loss: bool) -> ExitCode {
    for f in faults {
        eprintln!("warning: {f}");
    }
    exit::of_stream(!faults.is_empty(), untrusted, allow_loss)
}

/// The cost and accuracy chart's file name, beside the latency chart.
const COST_CHART: &str = "cost-accuracy.png";

/// `mimu run`: every method's chain (and the relay baseline), the side-by-side table,
/// the charts and the report; the exit code from the faults of every chain's roles.
fn run_pipeline(args: RunArgs) -> anyhow::Result<ExitCode> {
    let started = std::time::Instant::now();
    let cfg = run_config(&args, started)?;
    validate_run(&cfg)?;
    tracing::info!(
        "mimu run: {} method(s){}, {} Hz, batch {}, {:.1} s in all; files in {}",
        cfg.methods.len(),
        if runs_baseline(&cfg) {
            " and the relay baseline"
        } else {
            ""
        },
        cfg.rate_hz,
        cfg.batch,
        args.duration.as_secs_f64(),
        cfg.out_dir.display()
    );
    let outcome = run_methods(&cfg)?;
    print!("{}", report::run_table(&outcome));
    if outcome.interrupted() {
        println!("(interrupted: the figures cover the part that ran)");
    }
    let plot = (!args.no_plot).then(|| {
        args.plot
            .clone()
            .unwrap_or_else(|| cfg.out_dir.join("latency.png"))
    });
    let cost_plot = plot.as_ref().map(|p| p.with_file_name(COST_CHART));
    if let (Some(path), Some(cost)) = (&plot, &cost_plot) {
        write_charts(&outcome, path, cost)?;
    }
    if let Some(path) = &args.report {
        write_run_report(&outcome, &args, path, plot.as_deref(), cost_plot)?;
    }
    Ok(verdict(
        &outcome.faults(),
        outcome.untrusted(),
        args.allow_loss,
    ))
}

/// The run's configuration from its flags: the coefficients (the default thermal
/// unit's for a thermal scenario without --coeffs), instance, files, cores.
fn run_config(args: &RunArgs, started: std::time::Instant) -> anyhow::Result<RunConfig> {
    let thermal_default =
        args.scenario.thermal() && !args.constant_temperature && args.coeffs.is_none();
    let (coeffs, coeffs_origin) = if thermal_default {
        (
            scenario::thermal_coefficients().context("the default thermal unit's coefficients")?,
            scenario::thermal_origin(),
        )
    } else {
        let source = CoeffsSource::from_path(args.coeffs.clone());
        (source.load()?, source.describe())
    };
    let thermal = (coeffs.is_thermal() && !args.constant_temperature).then_some(scenario::WARM_UP);
    let pid = std::process::id();
    let instance = args
        .instance
        .clone()
        .unwrap_or_else(|| format!("run-{pid}"));
    let out_dir = args
        .out_dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("mimu-{instance}")));
    let cores = Cores {
        publisher: Some(args.publisher_core),
        compensator: Some(
            args.compensator_core
                .unwrap_or(Cores::default_placement().compensator.unwrap_or(0)),
        ),
        monitor: Some(args.monitor_core),
    };
    Ok(RunConfig {
        exe: std::env::current_exe().context("locating the mimu binary")?,
        instance,
        coeffs,
        coeffs_origin,
        methods: args.methods.clone(),
        rounds: args.rounds,
        baseline: !args.no_baseline,
        duration: args.duration,
        started,
        rate_hz: args.rate_hz.unwrap_or(args.scenario.rate_hz()),
        batch: args.batch.unwrap_or(args.scenario.batch()),
        seed: args.seed,
        thermal,
        cores,
        compensator_wait: args.compensator_wait,
        monitor_wait: args.monitor_wait.0,
        pacing: args.pacing,
        verify_every: args.verify_every,
        out_dir,
        paired: !args.no_paired,
    })
}

/// The latency chart, and the cost and accuracy chart when a chain has a point on it.
fn write_charts(
    outcome: &mimu::pipeline::run::RunOutcome,
    path: &Path,
    cost: &Path,
) -> anyhow::Result<()> {
    latency_chart(path, outcome)?;
    println!("latency chart: {}", path.display());
    if !verdict::points(outcome).is_empty() {
        cost_accuracy_chart(cost, outcome)?;
        println!("cost and accuracy chart: {}", cost.display());
    }
    Ok(())
}

/// `--report`: the run's JSON report (docs/formats.md), the charts' paths in it.
fn write_run_report(
    outcome: &mimu::pipeline::run::RunOutcome,
    args: &RunArgs,
    path: &Path,
    plot: Option<&Path>,
    cost_plot: Option<PathBuf>,
) -> anyhow::Result<()> {
    let mut json = report::run_json(outcome, args.duration.as_secs_f64(), plot);
    json["cost_accuracy_plot"] = cost_plot
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .into();
    let text = serde_json::to_vec_pretty(&json)?;
    mimu::atomic_file::write_atomic(path, &text)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("report: {}", path.display());
    Ok(())
}
