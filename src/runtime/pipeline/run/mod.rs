//! The orchestration: one chain publisher → compensator → monitor as three child
//! processes of the `mimu` binary ([`run_chain`]), and `mimu run`'s chains, one per
//! method on the same seeded input and the relay chain at the same rate and batch as
//! the machine's baseline ([`RunConfig::baseline`]), taking turns in rounds
//! ([`run_methods`], [`rounds`]): what the relay shows is IPC and scheduling, what a
//! method adds beyond it is the method's. The verdict is in [`verdict`], the figures
//! against the relay in [`reading`], the charts in [`chart`].
//!
//! [`run_chain`] is the benchmark's entry point too (any [`Method`] including
//! `Relay`, any rate including unpaced, any batch). One file per job: [`chain`] (the
//! chain's configuration, its children's jobs, what it measured), `supervise` (the
//! child processes, the watchdog, memory sampling) and this file (the sequencing).
//! The children report through summary files in [`ChainConfig::out_dir`]; the
//! monitor's interval log is read back into full histograms. Start order: monitor,
//! compensator, then the publisher, which waits until both have subscribed, so no
//! sample is published before everyone listens. Every child has a watchdog
//! deadline; on Ctrl-C (or [`signals`]) the children are asked to stop and their
//! final reports are still collected.
//!
//! Core placement (2 vCPUs; two busy-pollers on one core stall for milliseconds):
//! the compensator busy-polls alone on core 1; publisher and monitor share core 0:
//! the paced publisher sleeps to its deadlines and the monitor busy-polls (with
//! `Pacing::Yield` both wait with `sched_yield` instead: lower latency on a quiet
//! machine, fragile on a busy one). A publisher that never waits (unpaced, or
//! `Pacing::Spin`) owns core 0, and the monitor then blocks on the corrected event
//! ([`ChainConfig::monitor_wait`] `None` picks all this automatically).

pub mod chain;
pub mod chart;
pub mod reading;
pub mod rounds;
pub mod scenario;
mod supervise;
pub mod verdict;

pub use chain::{ChainConfig, ChainSummary, Cores};
pub use scenario::{ParseScenarioError, Scenario};

use super::histograms::{read_interval_log, HistLogError};
use super::signals;
use super::source::TemperatureRamp;
use super::summary::{self, CompensatorSummary, MonitorSummary, PublisherSummary, SummaryError};
use super::{service, Pacing, WaitMode};
use crate::coeffs::{Coefficients, CoeffsError};
use crate::kernel::Method;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use supervise::{spawn, supervise, Proc};
use thiserror::Error;

/// Why a chain failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// The instance name.
    #[error(transparent)]
    Instance(#[from] crate::wire::InstanceNameError),
    /// A chain with neither a duration nor a sample count (nor a replay, which ends by
    /// itself) would stream for ever.
    #[error("a chain needs a duration or a sample count")]
    Unbounded,
    /// The chain's publisher settings.
    #[error(transparent)]
    Publisher(Box<super::publisher::PublishError>),
    /// The instance's dead nodes could not be cleaned up before the start.
    #[error(transparent)]
    Ipc(#[from] service::IpcError),
    /// A run with no method.
    #[error("no method to run")]
    NoMethod,
    /// The run's duration cannot hold a turn of every chain.
    #[error(
        "the run's duration {duration_s:.1} s is too short for {chains} chains ({methods} \
         methods{}): give at least {least_s:.1} s",
        if *baseline { " and the relay baseline" } else { "" }
    )]
    TooShort {
        /// The duration asked for, s.
        duration_s: f64,
        /// Chains of the run.
        chains: usize,
        /// Methods among them.
        methods: usize,
        /// Whether the relay baseline is one of them.
        baseline: bool,
        /// The shortest duration that holds them, s.
        least_s: f64,
    },
    /// Merging the rounds' latency histograms (a value beyond their bounds).
    #[error("merging the latency histograms")]
    Histograms(#[source] hdrhistogram::errors::AdditionError),
    /// A file of the run could not be written.
    #[error("{path}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The coefficient file.
    #[error(transparent)]
    Coeffs(#[from] CoeffsError),
    /// A child could not be started.
    #[error("cannot start the {role} ({exe})")]
    Spawn {
        /// Role.
        role: &'static str,
        /// The binary.
        exe: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A child exited with an error.
    #[error("the {role} failed ({status}): {stderr}")]
    ChildFailed {
        /// Role.
        role: &'static str,
        /// Its exit status.
        status: String,
        /// The end of its stderr.
        stderr: String,
    },
    /// A child had to be stopped by the watchdog.
    #[error("the {role} did not finish within the watchdog time; stopped it")]
    Timeout {
        /// Role.
        role: &'static str,
    },
    /// A child's report.
    #[error(transparent)]
    Summary(#[from] SummaryError),
    /// The monitor's interval log.
    #[error(transparent)]
    Log(#[from] HistLogError),
}

/// Check a chain's settings (those of its publisher included) without touching
/// shared memory or files.
pub fn validate_chain(cfg: &ChainConfig) -> Result<(), RunError> {
    crate::wire::validate_instance(&cfg.instance)?;
    if cfg.duration.is_none() && cfg.samples.is_none() && cfg.replay.is_none() {
        return Err(RunError::Unbounded);
    }
    let (_, _, publisher) = chain::chain_jobs(cfg);
    super::publisher::validate(&publisher.config).map_err(|e| RunError::Publisher(Box::new(e)))
}

/// Run one chain to its end and collect the three reports.
pub fn run_chain(cfg: &ChainConfig) -> Result<ChainSummary, RunError> {
    validate_chain(cfg)?;
    std::fs::create_dir_all(&cfg.out_dir).map_err(|source| RunError::Io {
        path: cfg.out_dir.clone(),
        source,
    })?;
    for name in ["publisher.json", "compensator.json", "monitor.json", "hlog"] {
        let _ = std::fs::remove_file(cfg.file(name));
    }
    if let Err(e) = service::cleanup_dead_nodes(&cfg.instance) {
        // Nothing started, but opening the node may have left the instance's counter.
        let _ = service::remove_instance_domain(&cfg.instance);
        return Err(e.into());
    }
    let started = Instant::now();
    let (monitor_job, compensator_job, publisher_job) = chain::chain_jobs(cfg);
    let mut procs: Vec<Proc> = Vec::with_capacity(3);
    let mut memory = BTreeMap::new();
    let result = (|| {
        procs.push(spawn(cfg, "monitor", &monitor_job)?);
        procs.push(spawn(cfg, "compensator", &compensator_job)?);
        procs.push(spawn(cfg, "publisher", &publisher_job)?);
        supervise(cfg, &mut procs, &mut memory)
    })();
    let interrupted = signals::stop_requested();
    if result.is_err() || interrupted {
        for p in procs.iter_mut().rev() {
            p.stop(Duration::from_secs(3));
        }
    }
    // Every child is reaped now. A child that had to be killed leaves its files: remove
    // them as a crash's; then the instance's node counter, which iceoryx2 keeps.
    let _ = service::cleanup_dead_nodes(&cfg.instance);
    let _ = service::remove_instance_domain(&cfg.instance);
    result?;
    for p in &procs {
        if let Some(e) = p.failure() {
            if !interrupted {
                return Err(e);
            }
        }
    }
    let publisher: PublisherSummary = summary::read(&cfg.file("publisher.json"))?;
    let compensator: CompensatorSummary = summary::read(&cfg.file("compensator.json"))?;
    let monitor: MonitorSummary = summary::read(&cfg.file("monitor.json"))?;
    let histograms = read_interval_log(&cfg.hlog_path())?;
    let leftover = service::leftover_files(&cfg.instance);
    Ok(ChainSummary {
        config: cfg.clone(),
        monitor_wait: cfg.effective_monitor_wait(),
        publisher,
        compensator,
        monitor,
        histograms,
        interrupted,
        leftover_files: leftover.len(),
        wall_s: started.elapsed().as_secs_f64(),
        memory,
        rounds: Vec::new(),
    })
}

/// `mimu run`: the chains of several methods on the same input.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The `mimu` binary.
    pub exe: PathBuf,
    /// Instance names are `<instance>-<method>`.
    pub instance: String,
    /// Coefficients (written to `out_dir/coefficients.toml` for the children).
    pub coeffs: Coefficients,
    /// Where the coefficients came from (for the report).
    pub coeffs_origin: String,
    /// Methods; each round runs them in this order rotated by the round's number.
    pub methods: Vec<Method>,
    /// Rounds at most (see [`planned_rounds`]): every chain streams once per round.
    pub rounds: usize,
    /// Also run the relay chain (copies, no compensation) at the same rate and batch
    /// after the methods, as the machine's baseline (skipped when `methods` has the
    /// relay already).
    pub baseline: bool,
    /// Bound of the whole run, from `started`.
    pub duration: Duration,
    /// When the run's time began: the command's start, so that loading the
    /// coefficients counts against `duration` too.
    pub started: Instant,
    /// Samples per second.
    pub rate_hz: f64,
    /// Samples per message.
    pub batch: usize,
    /// Seed of the simulated source (the same stream for every method).
    pub seed: u64,
    /// The simulated unit's temperature ramp (the default thermal unit), or `None`
    /// for the default unit at a constant temperature.
    pub thermal: Option<TemperatureRamp>,
    /// Placement.
    pub cores: Cores,
    /// Compensator's wait mode.
    pub compensator_wait: WaitMode,
    /// Monitor's wait mode (`None`: automatic).
    pub monitor_wait: Option<WaitMode>,
    /// Publisher pacing.
    pub pacing: Pacing,
    /// Verify one batch in this many against the f64 reference (0: none).
    pub verify_every: u64,
    /// Where files go.
    pub out_dir: PathBuf,
    /// Every chain's compensator also times every method on each message
    /// ([`crate::pipeline::paired`]): the paired ratios of [`verdict`].
    pub paired: bool,
}

/// Start-up and shutdown time of one chain on this machine, s (process start, table,
/// timer calibration, end-of-stream hand-over), kept out of the streaming time so
/// that the whole run fits its duration.
pub const CHAIN_OVERHEAD_S: f64 = 0.6;

/// Default of [`RunConfig::rounds`]: at the default 15 s, three rounds of five chains
/// each stream about 0.4 s (some 400 messages at 10⁶ samples/s in batches of 1024).
pub const DEFAULT_ROUNDS: usize = 3;

/// Shortest streaming time of one chain in one round when there is more than one
/// round, s: below it a round's p99 rests on too few messages, and fewer rounds are
/// run instead.
pub const MIN_ROUND_STREAM_S: f64 = 0.3;

/// What `mimu run` measured.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// One chain per method, its rounds merged ([`rounds`]), in the order of the
    /// first round (fewer if interrupted).
    pub chains: Vec<ChainSummary>,
    /// The relay chain run as the machine's baseline, its rounds merged (`None`: not
    /// asked for, or interrupted before it).
    pub baseline: Option<ChainSummary>,
    /// Planned streaming time of each chain over the whole run, s (its rounds'
    /// planned shares summed; a round after slow start-ups streams less, see
    /// `config.duration`).
    pub stream_s: f64,
    /// Rounds run (each chain once per round).
    pub rounds: usize,
    /// Where the coefficients came from.
    pub coeffs_origin: String,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
    /// Turns run again because their probes found the machine in them (their figures
    /// are not in `chains`), in the order they happened.
    pub repeated: Vec<RepeatedTurn>,
}

/// A turn (one chain in one round) run again: its probes showed a disturbed core
/// ([`verdict::turn_disturbed`]); at most [`MAX_REPEATED_TURNS`] a run, and only while
/// the rest still fits the duration.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RepeatedTurn {
    /// The chain's method (`relay` for the baseline).
    pub method: &'static str,
    /// The round, from 0.
    pub round: usize,
    /// What the probe saw.
    pub why: String,
}

/// Most turns a run repeats: more say the machine, not a turn, is disturbed.
pub const MAX_REPEATED_TURNS: usize = 3;

/// Whether a run adds the relay baseline chain (asked for, and relay not already one
/// of its methods).
pub fn runs_baseline(cfg: &RunConfig) -> bool {
    cfg.baseline && !cfg.methods.contains(&Method::Relay)
}

/// Chains of a run: the methods and the baseline.
fn chain_count(cfg: &RunConfig) -> usize {
    cfg.methods.len() + usize::from(runs_baseline(cfg))
}

/// Planned streaming time of each chain in each of `rounds` rounds, s: equal shares
/// of the duration less the time kept for the chart and the report, each less a
/// chain's start-up and shutdown.
fn round_stream_s(cfg: &RunConfig, rounds: usize) -> f64 {
    let turns = (chain_count(cfg) * rounds.max(1)).max(1) as f64;
    (cfg.duration.as_secs_f64() - FINISH_S) / turns - CHAIN_OVERHEAD_S
}

/// The rounds a run streams: [`RunConfig::rounds`], fewer when each chain's turn
/// would stream less than [`MIN_ROUND_STREAM_S`] (at least one).
pub fn planned_rounds(cfg: &RunConfig) -> usize {
    (1..=cfg.rounds.max(1))
        .rev()
        .find(|&r| r == 1 || round_stream_s(cfg, r) >= MIN_ROUND_STREAM_S)
        .unwrap_or(1)
}

/// The time left in the run (the chart and report's time kept) for each of the
/// turns from the `done`th on, of `turns` in all, s.
fn left_share_s(cfg: &RunConfig, done: usize, turns: usize) -> f64 {
    let left_s = cfg.duration.as_secs_f64() - FINISH_S - cfg.started.elapsed().as_secs_f64();
    left_s / turns.saturating_sub(done).max(1) as f64
}

/// The chains of a run in the order of its first round: the methods, then the relay.
fn chain_plan(cfg: &RunConfig) -> Vec<Method> {
    let relay = runs_baseline(cfg).then_some(Method::Relay);
    cfg.methods.iter().copied().chain(relay).collect()
}

/// Whether one more round of `chains` turns fits in the time left, each streaming
/// at least [`MIN_ROUND_STREAM_S`] after a start-up and shutdown of `overhead_s`.
fn round_fits(cfg: &RunConfig, chains: usize, overhead_s: f64) -> bool {
    let left_s = cfg.duration.as_secs_f64() - FINISH_S - cfg.started.elapsed().as_secs_f64();
    left_s >= chains as f64 * (MIN_ROUND_STREAM_S + overhead_s)
}

/// Check a run's settings (every chain's included) without touching files or
/// shared memory.
pub fn validate_run(cfg: &RunConfig) -> Result<(), RunError> {
    if cfg.methods.is_empty() {
        return Err(RunError::NoMethod);
    }
    if round_stream_s(cfg, 1) < MIN_STREAM_S {
        return Err(RunError::TooShort {
            duration_s: cfg.duration.as_secs_f64(),
            chains: chain_count(cfg),
            methods: cfg.methods.len(),
            baseline: runs_baseline(cfg),
            least_s: (MIN_STREAM_S + CHAIN_OVERHEAD_S) * chain_count(cfg) as f64 + FINISH_S,
        });
    }
    cfg.methods
        .iter()
        .chain(runs_baseline(cfg).then_some(&Method::Relay))
        .try_for_each(|&method| validate_chain(&method_chain(cfg, method)))
}

/// The chain of one method of a run.
fn method_chain(cfg: &RunConfig, method: Method) -> ChainConfig {
    let mut chain = ChainConfig::new(
        &cfg.exe,
        &format!("{}-{}", cfg.instance, method.as_str()),
        method,
        &cfg.out_dir.join(COEFFS_FILE),
        &cfg.out_dir,
    );
    chain.rate_hz = cfg.rate_hz;
    chain.batch = cfg.batch;
    chain.duration = Some(Duration::from_secs_f64(round_stream_s(
        cfg,
        planned_rounds(cfg),
    )));
    chain.seed = cfg.seed;
    chain.thermal = cfg.thermal;
    chain.cores = cfg.cores;
    chain.compensator_wait = cfg.compensator_wait;
    chain.monitor_wait = cfg.monitor_wait;
    chain.pacing = cfg.pacing;
    chain.verify_every = cfg.verify_every;
    chain.paired = cfg.paired;
    chain
}

/// The coefficient file a run writes for its children, in its `out_dir`.
const COEFFS_FILE: &str = "coefficients.toml";

/// Shortest streaming time of a chain, s.
const MIN_STREAM_S: f64 = 0.2;

/// Time kept after the last chain for the chart and the report, s.
const FINISH_S: f64 = 0.3;

/// Run every chain (the methods, then the baseline) in [`planned_rounds`] rounds
/// within `cfg.duration`, the order rotated by one each round ([`rounds`]): each
/// turn streams for its share of the time left less the largest start-up and
/// shutdown time seen so far (at least [`CHAIN_OVERHEAD_S`]), at most the planned
/// share, so that slow starts on a busy machine shorten the later turns instead of
/// overrunning the duration.
pub fn run_methods(cfg: &RunConfig) -> Result<RunOutcome, RunError> {
    validate_run(cfg)?;
    std::fs::create_dir_all(&cfg.out_dir).map_err(|source| RunError::Io {
        path: cfg.out_dir.clone(),
        source,
    })?;
    cfg.coeffs.write(&cfg.out_dir.join(COEFFS_FILE))?;
    let started = Instant::now();
    let mut turns = Turns::plan(cfg);
    let mut rounds_run = 0;
    'rounds: for round in 0..turns.rounds {
        if round > 0 && !round_fits(cfg, turns.plan.len(), turns.overhead_s) {
            // Slow start-ups (a busy machine): fewer, whole rounds, within the duration.
            break;
        }
        rounds_run += 1;
        for (position, i) in rounds::order(turns.plan.len(), round)
            .into_iter()
            .enumerate()
        {
            if signals::stop_requested() {
                break 'rounds;
            }
            turns.run(cfg, round, position, i)?;
        }
    }
    Ok(turns.outcome(cfg, rounds_run, started))
}

/// The turns of a run: the plan, the time each may stream, and what they measured,
/// merged per chain.
struct Turns {
    /// The chains, in the order of the first round.
    plan: Vec<Method>,
    rounds: usize,
    /// Turns planned in all.
    count: usize,
    /// Planned streaming time of one turn, s.
    planned_s: f64,
    /// The largest start-up and shutdown time seen so far, s.
    overhead_s: f64,
    /// Turns done (a repeat counts once).
    done: usize,
    merged: Vec<Option<ChainSummary>>,
    repeated: Vec<RepeatedTurn>,
}

impl Turns {
    fn plan(cfg: &RunConfig) -> Self {
        let plan = chain_plan(cfg);
        let rounds = planned_rounds(cfg);
        let count = plan.len() * rounds;
        // Equal shares of what is left now (the coefficients took some).
        let planned_s = (left_share_s(cfg, 0, count) - CHAIN_OVERHEAD_S)
            .clamp(MIN_STREAM_S, round_stream_s(cfg, rounds).max(MIN_STREAM_S));
        Self {
            merged: vec![None; plan.len()],
            plan,
            rounds,
            count,
            planned_s,
            overhead_s: CHAIN_OVERHEAD_S,
            done: 0,
            repeated: Vec::new(),
        }
    }

    /// Chain `i` streams its turn in `round` at `position`: its share of the time left,
    /// at most the planned share; run again while its probes find the machine in it
    /// (see [`RepeatedTurn`]); merged into the chain's rounds.
    fn run(
        &mut self,
        cfg: &RunConfig,
        round: usize,
        position: usize,
        i: usize,
    ) -> Result<(), RunError> {
        let stream = (left_share_s(cfg, self.done, self.count) - self.overhead_s)
            .clamp(MIN_STREAM_S, self.planned_s);
        let mut chain = method_chain(cfg, self.plan[i]);
        chain.duration = Some(Duration::from_secs_f64(stream));
        let mut summary = run_chain(&chain)?;
        self.overhead_s = self.overhead_s.max(summary.wall_s - stream);
        while let Some(why) = verdict::turn_disturbed(&summary) {
            if !self.may_repeat(cfg) {
                break;
            }
            let method = self.plan[i].as_str();
            self.repeated.push(RepeatedTurn { method, round, why });
            summary = run_chain(&chain)?;
        }
        summary.rounds = vec![rounds::RoundSummary::of(&summary, round, position)];
        match &mut self.merged[i] {
            Some(total) => rounds::merge(total, summary),
            slot => *slot = Some(summary),
        }
        self.done += 1;
        Ok(())
    }

    /// Whether one more turn fits: fewer than [`MAX_REPEATED_TURNS`] so far, and the
    /// turns left still stream at least [`MIN_STREAM_S`] each with it (a repeat
    /// shortens the turns after it a little rather than leaving a disturbed one in).
    fn may_repeat(&self, cfg: &RunConfig) -> bool {
        let share_s = left_share_s(cfg, self.done, self.count + 1) - self.overhead_s;
        self.repeated.len() < MAX_REPEATED_TURNS
            && share_s >= MIN_STREAM_S
            && !signals::stop_requested()
    }

    fn outcome(self, cfg: &RunConfig, rounds_run: usize, started: Instant) -> RunOutcome {
        let mut chains: Vec<ChainSummary> = self.merged.into_iter().flatten().collect();
        let baseline = match runs_baseline(cfg) && chains.len() == self.plan.len() {
            true => chains.pop(),
            false => None,
        };
        RunOutcome {
            chains,
            baseline,
            stream_s: self.planned_s * rounds_run as f64,
            rounds: rounds_run,
            coeffs_origin: cfg.coeffs_origin.clone(),
            wall_s: started.elapsed().as_secs_f64(),
            repeated: self.repeated,
        }
    }
}
