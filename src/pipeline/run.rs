//! The orchestration: one chain publisher → compensator → monitor as three child
//! processes of the `mimu` binary ([`run_chain`]), and `mimu run`'s sequence of chains,
//! one per method on the same seeded input ([`run_methods`]).
//!
//! [`run_chain`] is the benchmark's entry point too (any [`Method`] including
//! `Relay`, any rate including unpaced, any batch). The children report through
//! summary files in [`ChainConfig::out_dir`]; the monitor's interval log is read back
//! into full histograms. Start order: monitor, compensator, then the publisher, which
//! waits until both have subscribed, so no sample is published before everyone
//! listens. Every child has a watchdog deadline; on Ctrl-C (or [`signals`]) the
//! children are asked to stop and their final reports are still collected.
//!
//! Core placement (2 vCPUs; two busy-pollers on one core stall for milliseconds):
//! the compensator busy-polls alone on core 1; publisher and monitor share core 0:
//! the paced publisher sleeps to its deadlines and the monitor busy-polls (with
//! `Pacing::Yield` both wait with `sched_yield` instead: lower latency on a quiet
//! machine, fragile on a busy one). A publisher that never waits (unpaced, or
//! `Pacing::Spin`) owns core 0, and the monitor then blocks on the corrected event
//! ([`ChainConfig::monitor_wait`] `None` picks all this automatically).

use super::histograms::{read_interval_log, HistLogError, Percentiles};
use super::memory::{self, MemoryTrace};
use super::signals;
use super::summary::{self, CompensatorSummary, MonitorSummary, PublisherSummary, SummaryError};
use super::{clock, service, Pacing, WaitMode};
use crate::coeffs::{Coefficients, CoeffsError};
use crate::kernel::Method;
use hdrhistogram::Histogram;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Cores of the three roles (`None`: not pinned).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cores {
    /// Publisher.
    pub publisher: Option<usize>,
    /// Compensator.
    pub compensator: Option<usize>,
    /// Monitor.
    pub monitor: Option<usize>,
}

impl Cores {
    /// Publisher and monitor on core 0, compensator on core 1 (on a single-core
    /// machine everything on core 0).
    pub fn default_placement() -> Self {
        let second = if clock::core_count() > 1 { 1 } else { 0 };
        Self {
            publisher: Some(0),
            compensator: Some(second),
            monitor: Some(0),
        }
    }
}

/// One chain: what to stream, through which method, where.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainConfig {
    /// The `mimu` binary (`std::env::current_exe()` from `mimu` itself; tests pass
    /// `env!("CARGO_BIN_EXE_mimu")`).
    pub exe: PathBuf,
    /// Instance name, unique per concurrent chain.
    pub instance: String,
    /// Method of the compensator (`Relay` for the relay baseline).
    pub method: Method,
    /// Coefficient file read by compensator and monitor.
    pub coeffs_path: PathBuf,
    /// Samples per second; 0: unpaced.
    pub rate_hz: f64,
    /// Samples per message.
    pub batch: usize,
    /// How long the publisher streams.
    pub duration: Option<Duration>,
    /// How many samples it streams (the first limit reached ends the stream).
    pub samples: Option<u64>,
    /// Seed of the simulated source.
    pub seed: u64,
    /// Replay this turntable record instead of simulating.
    pub replay: Option<PathBuf>,
    /// Placement.
    pub cores: Cores,
    /// Publisher pacing.
    pub pacing: Pacing,
    /// Compensator's wait mode.
    pub compensator_wait: WaitMode,
    /// Monitor's wait mode; `None`: spin unless the publisher spins.
    pub monitor_wait: Option<WaitMode>,
    /// Verify one batch in this many against the f64 reference (0: none).
    pub verify_every: u64,
    /// Where summaries, logs and stderr of the children go (created if needed).
    pub out_dir: PathBuf,
    /// Extra time beyond the stream's duration before the watchdog stops the chain.
    pub grace: Duration,
}

impl ChainConfig {
    /// A chain with the defaults of `mimu run`: 10 kHz, batch 1, 3 s, seed 1, default
    /// placement, auto pacing, spinning compensator, every batch verified.
    pub fn new(
        exe: &Path,
        instance: &str,
        method: Method,
        coeffs_path: &Path,
        out_dir: &Path,
    ) -> Self {
        Self {
            exe: exe.to_path_buf(),
            instance: instance.to_string(),
            method,
            coeffs_path: coeffs_path.to_path_buf(),
            rate_hz: 10_000.0,
            batch: 1,
            duration: Some(Duration::from_secs(3)),
            samples: None,
            seed: 1,
            replay: None,
            cores: Cores::default_placement(),
            pacing: Pacing::Auto,
            compensator_wait: WaitMode::Spin,
            monitor_wait: None,
            verify_every: 1,
            out_dir: out_dir.to_path_buf(),
            grace: Duration::from_secs(20),
        }
    }

    /// The monitor's wait mode this chain uses: with `monitor_wait` `None`, `spin`,
    /// except on the publisher's core when the publisher never waits (`event`) or
    /// yields (`yield`).
    pub fn effective_monitor_wait(&self) -> WaitMode {
        self.monitor_wait.unwrap_or_else(|| {
            let shared = self.cores.monitor.is_some() && self.cores.monitor == self.cores.publisher;
            if !shared {
                WaitMode::Spin
            } else if self.pacing.publisher_spins(self.rate_hz, self.batch) {
                WaitMode::Event
            } else if self.pacing.resolved(self.rate_hz, self.batch) == Pacing::Yield {
                WaitMode::Yield
            } else {
                WaitMode::Spin
            }
        })
    }

    fn file(&self, name: &str) -> PathBuf {
        self.out_dir.join(format!("{}.{name}", self.instance))
    }

    /// The monitor's interval log of this chain.
    pub fn hlog_path(&self) -> PathBuf {
        self.file("hlog")
    }
}

/// What one chain measured.
#[derive(Debug, Clone)]
pub struct ChainSummary {
    /// The chain's configuration.
    pub config: ChainConfig,
    /// The monitor's wait mode used.
    pub monitor_wait: WaitMode,
    /// Publisher's report.
    pub publisher: PublisherSummary,
    /// Compensator's report (of its last incarnation).
    pub compensator: CompensatorSummary,
    /// Monitor's report.
    pub monitor: MonitorSummary,
    /// Full distributions from the interval log, by tag (`e2e_ns`, …,
    /// `kernel_ps_per_sample`).
    pub histograms: BTreeMap<String, Histogram<u64>>,
    /// Whether Ctrl-C (or a stop request) cut the chain short.
    pub interrupted: bool,
    /// iceoryx2 files of the instance left after the chain (0 after a clean run).
    pub leftover_files: usize,
    /// Wall time of the chain, s.
    pub wall_s: f64,
    /// Resident memory of each role over the chain, sampled once a second
    /// (`publisher`, `compensator`, `monitor`).
    pub memory: BTreeMap<String, MemoryTrace>,
}

impl ChainSummary {
    /// Raw samples published.
    pub fn samples_published(&self) -> u64 {
        self.publisher.samples_published
    }

    /// Corrected samples the monitor received.
    pub fn samples_received(&self) -> u64 {
        self.monitor.samples_received
    }

    /// Samples missing in the sequence numbers the monitor saw.
    pub fn samples_lost(&self) -> u64 {
        self.monitor.samples_lost
    }

    /// End-to-end latency percentiles, ns.
    pub fn latency_ns(&self) -> Percentiles {
        self.percentiles("e2e_ns")
    }

    /// Percentiles of one histogram tag (the full log if read, else the monitor's).
    pub fn percentiles(&self, tag: &str) -> Percentiles {
        match self.histograms.get(tag) {
            Some(h) => Percentiles::of(h),
            None => self
                .monitor
                .histograms
                .get(tag)
                .copied()
                .unwrap_or_default(),
        }
    }

    /// Kernel compute time per sample, ns: (p50, p99, max).
    pub fn kernel_ns_per_sample(&self) -> (f64, f64, f64) {
        let p = self.percentiles("kernel_ps_per_sample");
        (p.p50 as f64 / 1e3, p.p99 as f64 / 1e3, p.max as f64 / 1e3)
    }
}

/// Why a chain failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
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

struct Proc {
    role: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    stderr: PathBuf,
}

impl Proc {
    fn poll(&mut self) -> bool {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status.is_some()
    }

    fn signal(&mut self, sig: libc::c_int) {
        if !self.poll() {
            // SAFETY: kill(2) on the pid of our own child that has not been reaped.
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) };
        }
    }

    /// Wait until `deadline`; returns whether it exited.
    fn wait_until(&mut self, deadline: Instant) -> bool {
        while !self.poll() {
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        true
    }

    /// SIGINT, then SIGKILL after `patience`.
    fn stop(&mut self, patience: Duration) {
        self.signal(libc::SIGINT);
        if !self.wait_until(Instant::now() + patience) {
            self.signal(libc::SIGKILL);
            self.wait_until(Instant::now() + Duration::from_secs(5));
        }
    }

    fn failure(&self) -> Option<RunError> {
        let status = self.status?;
        if status.success() {
            return None;
        }
        let text = std::fs::read_to_string(&self.stderr).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(6).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        Some(RunError::ChildFailed {
            role: self.role,
            status: status.to_string(),
            stderr: tail.join(" | "),
        })
    }
}

fn spawn(cfg: &ChainConfig, role: &'static str, args: Vec<String>) -> Result<Proc, RunError> {
    let stderr_path = cfg.file(&format!("{role}.stderr"));
    let stderr = std::fs::File::create(&stderr_path).map_err(|source| RunError::Io {
        path: stderr_path.clone(),
        source,
    })?;
    let child = Command::new(&cfg.exe)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .map_err(|source| RunError::Spawn {
            role,
            exe: cfg.exe.clone(),
            source,
        })?;
    Ok(Proc {
        role,
        child,
        status: None,
        stderr: stderr_path,
    })
}

fn core_args(core: Option<usize>) -> Vec<String> {
    match core {
        Some(c) => vec!["--core".into(), c.to_string()],
        None => vec!["--no-pin".into()],
    }
}

/// The command lines of the three roles of a chain, in start order (monitor,
/// compensator, publisher): what [`run_chain`] runs, and what a user types in three
/// terminals.
pub fn chain_commands(cfg: &ChainConfig) -> [(&'static str, Vec<String>); 3] {
    let s = |x: &str| x.to_string();
    let p = |x: &Path| x.display().to_string();
    let mut monitor = vec![
        s("monitor"),
        s("--instance"),
        s(&cfg.instance),
        s("--coeffs"),
        p(&cfg.coeffs_path),
        s("--wait"),
        s(cfg.effective_monitor_wait().as_str()),
        s("--verify-every"),
        cfg.verify_every.to_string(),
        s("--summary"),
        p(&cfg.file("monitor.json")),
        s("--hlog"),
        p(&cfg.hlog_path()),
        s("--quiet"),
    ];
    monitor.extend(core_args(cfg.cores.monitor));
    let mut compensate = vec![
        s("compensate"),
        s("--instance"),
        s(&cfg.instance),
        s("--method"),
        s(cfg.method.as_str()),
        s("--coeffs"),
        p(&cfg.coeffs_path),
        s("--wait"),
        s(cfg.compensator_wait.as_str()),
        s("--summary"),
        p(&cfg.file("compensator.json")),
        s("--quiet"),
    ];
    compensate.extend(core_args(cfg.cores.compensator));
    let subscribers = if cfg.verify_every > 0 { 2 } else { 1 };
    let mut publish = vec![
        s("publish"),
        s("--instance"),
        s(&cfg.instance),
        s("--rate-hz"),
        cfg.rate_hz.to_string(),
        s("--batch"),
        cfg.batch.to_string(),
        s("--pacing"),
        s(cfg.pacing.as_str()),
        s("--wait-subscribers"),
        subscribers.to_string(),
        s("--wait-timeout"),
        s("15"),
        s("--summary"),
        p(&cfg.file("publisher.json")),
        s("--quiet"),
    ];
    if let Some(d) = cfg.duration {
        publish.extend([s("--duration"), d.as_secs_f64().to_string()]);
    }
    if let Some(n) = cfg.samples {
        publish.extend([s("--samples"), n.to_string()]);
    }
    match &cfg.replay {
        Some(path) => publish.extend([s("--replay"), p(path)]),
        None => publish.extend([s("--seed"), cfg.seed.to_string()]),
    }
    publish.extend(core_args(cfg.cores.publisher));
    [
        ("monitor", monitor),
        ("compensator", compensate),
        ("publisher", publish),
    ]
}

/// Run one chain to its end and collect the three reports.
pub fn run_chain(cfg: &ChainConfig) -> Result<ChainSummary, RunError> {
    crate::wire::validate_instance(&cfg.instance).map_err(|e| RunError::Config(e.to_string()))?;
    if cfg.duration.is_none() && cfg.samples.is_none() && cfg.replay.is_none() {
        return Err(RunError::Config(
            "a chain needs a duration or a sample count".into(),
        ));
    }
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
        return Err(RunError::Config(e.to_string()));
    }
    let started = Instant::now();
    let [(_, monitor_args), (_, compensator_args), (_, publisher_args)] = chain_commands(cfg);
    let mut procs: Vec<Proc> = Vec::with_capacity(3);
    let mut memory = BTreeMap::new();
    let result = (|| {
        procs.push(spawn(cfg, "monitor", monitor_args)?);
        procs.push(spawn(cfg, "compensator", compensator_args)?);
        procs.push(spawn(cfg, "publisher", publisher_args)?);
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
    })
}

/// How often the resident memory of the children is read.
const MEMORY_PERIOD: Duration = Duration::from_secs(1);

/// Watch the children until the publisher has finished and the others followed,
/// reading their resident memory once a second.
fn supervise(
    cfg: &ChainConfig,
    procs: &mut [Proc],
    memory: &mut BTreeMap<String, MemoryTrace>,
) -> Result<(), RunError> {
    let started = Instant::now();
    let warm_up_s = memory::warm_up_s(cfg.duration.map_or(10.0, |d| d.as_secs_f64()));
    let mut next_reading = started + MEMORY_PERIOD;
    let stream = cfg
        .duration
        .unwrap_or(Duration::ZERO)
        .max(Duration::from_secs_f64(
            // Unpaced: assume at least 10^6 samples/s for the watchdog.
            cfg.samples.unwrap_or(0) as f64 / if cfg.rate_hz > 0.0 { cfg.rate_hz } else { 1e6 },
        ));
    let deadline = Instant::now() + stream + cfg.grace;
    loop {
        if signals::stop_requested() {
            for p in procs.iter_mut() {
                p.signal(libc::SIGINT);
            }
            for p in procs.iter_mut() {
                if !p.wait_until(Instant::now() + Duration::from_secs(5)) {
                    p.stop(Duration::from_secs(1));
                }
            }
            return Ok(());
        }
        let mut all_done = true;
        for p in procs.iter_mut() {
            all_done &= p.poll();
            if let Some(e) = p.failure() {
                return Err(e);
            }
        }
        if all_done {
            return Ok(());
        }
        if Instant::now() >= next_reading {
            next_reading += MEMORY_PERIOD;
            let at_s = started.elapsed().as_secs_f64();
            for p in procs.iter_mut() {
                if p.poll() {
                    continue;
                }
                if let Some(r) = memory::read(p.child.id()) {
                    let trace = memory.entry(p.role.to_string()).or_default();
                    trace.push(at_s, warm_up_s, r);
                }
            }
        }
        if Instant::now() >= deadline {
            let role = procs
                .iter_mut()
                .find_map(|p| (!p.poll()).then_some(p.role))
                .unwrap_or("chain");
            return Err(RunError::Timeout { role });
        }
        std::thread::sleep(Duration::from_millis(10));
    }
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
    /// Methods, run one after the other.
    pub methods: Vec<Method>,
    /// Bound of the whole run.
    pub duration: Duration,
    /// Samples per second.
    pub rate_hz: f64,
    /// Samples per message.
    pub batch: usize,
    /// Seed of the simulated source (the same stream for every method).
    pub seed: u64,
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
}

/// Start-up and shutdown time of one chain on this machine, s (process start, table,
/// timer calibration, end-of-stream hand-over), kept out of the streaming time so
/// that the whole run fits its duration.
pub const CHAIN_OVERHEAD_S: f64 = 0.6;

/// What `mimu run` measured.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// One chain per method, in order (fewer if interrupted).
    pub chains: Vec<ChainSummary>,
    /// Streaming time of each chain, s.
    pub stream_s: f64,
    /// Where the coefficients came from.
    pub coeffs_origin: String,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}

/// Run every method's chain within `cfg.duration`.
pub fn run_methods(cfg: &RunConfig) -> Result<RunOutcome, RunError> {
    if cfg.methods.is_empty() {
        return Err(RunError::Config("no method to run".into()));
    }
    let per_chain = cfg.duration.as_secs_f64() / cfg.methods.len() as f64 - CHAIN_OVERHEAD_S;
    if per_chain < 0.2 {
        return Err(RunError::Config(format!(
            "--duration {:.1} s is too short for {} methods (at least {:.1} s)",
            cfg.duration.as_secs_f64(),
            cfg.methods.len(),
            (0.2 + CHAIN_OVERHEAD_S) * cfg.methods.len() as f64
        )));
    }
    std::fs::create_dir_all(&cfg.out_dir).map_err(|source| RunError::Io {
        path: cfg.out_dir.clone(),
        source,
    })?;
    let coeffs_path = cfg.out_dir.join("coefficients.toml");
    cfg.coeffs.write(&coeffs_path)?;
    let started = Instant::now();
    let mut chains = Vec::new();
    for &method in &cfg.methods {
        if signals::stop_requested() {
            break;
        }
        let mut chain = ChainConfig::new(
            &cfg.exe,
            &format!("{}-{}", cfg.instance, method.as_str()),
            method,
            &coeffs_path,
            &cfg.out_dir,
        );
        chain.rate_hz = cfg.rate_hz;
        chain.batch = cfg.batch;
        chain.duration = Some(Duration::from_secs_f64(per_chain));
        chain.seed = cfg.seed;
        chain.cores = cfg.cores;
        chain.compensator_wait = cfg.compensator_wait;
        chain.monitor_wait = cfg.monitor_wait;
        chain.pacing = cfg.pacing;
        chain.verify_every = cfg.verify_every;
        chains.push(run_chain(&chain)?);
    }
    Ok(RunOutcome {
        chains,
        stream_s: per_chain,
        coeffs_origin: cfg.coeffs_origin.clone(),
        wall_s: started.elapsed().as_secs_f64(),
    })
}
