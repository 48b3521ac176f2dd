//! One chain's configuration (what to stream, through which method, where), the jobs
//! of its three children, and what it measured.

use super::super::coeffs_source::CoeffsSource;
use super::super::compensator::CompensatorConfig;
use super::super::histograms::{tail_points, Percentiles};
use super::super::memory::MemoryTrace;
use super::super::monitor::MonitorConfig;
use super::super::publisher::{PublisherConfig, Source, DEFAULT_NICE};
use super::super::source::TemperatureRamp;
use super::super::summary::{CompensatorSummary, MonitorSummary, PublisherSummary};
use super::super::{clock, Pacing, RoleJob, WaitMode};
use crate::kernel::Method;
use hdrhistogram::Histogram;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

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
    /// Simulate the default thermal unit along this temperature ramp (batches with
    /// temperatures); `None`: the default unit at a constant temperature.
    pub thermal: Option<TemperatureRamp>,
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
    /// The compensator also times every method on each message
    /// ([`crate::pipeline::paired`]).
    pub paired: bool,
    /// The monitor accepts samples it could not verify (`mimu monitor
    /// --allow-unverified`; still counted): for chains that overload on purpose.
    pub allow_unverified: bool,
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
            thermal: None,
            cores: Cores::default_placement(),
            pacing: Pacing::Auto,
            compensator_wait: WaitMode::Spin,
            monitor_wait: None,
            verify_every: 1,
            allow_unverified: false,
            out_dir: out_dir.to_path_buf(),
            grace: Duration::from_secs(20),
            paired: false,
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

    pub(crate) fn file(&self, name: &str) -> PathBuf {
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
    /// Each round's own figures, in the order streamed (empty for a chain run on its
    /// own by [`super::run_chain`]; `mimu run` merges its rounds, [`super::rounds`]).
    pub rounds: Vec<super::rounds::RoundSummary>,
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

    /// The compensator's busy fraction: its time from receipt of a raw batch to the
    /// send of the corrected one, summed, over the streaming time
    /// ([`crate::pipeline::monitor::CompensatorLoad`]); `None` without batches.
    pub fn compensator_busy_fraction(&self) -> Option<f64> {
        self.monitor.compensator_load.busy_fraction()
    }

    /// The kernel's share of the streaming time (Σ `compute_ns` over it).
    pub fn kernel_busy_fraction(&self) -> Option<f64> {
        self.monitor.compensator_load.kernel_fraction()
    }

    /// The end-to-end latency tail: (latency ns, fraction of samples slower), down to
    /// `min_tail` ([`crate::pipeline::histograms::tail_points`]); empty without the
    /// monitor's interval log.
    pub fn latency_tail(&self, min_tail: f64) -> Vec<(u64, f64)> {
        self.histograms
            .get("e2e_ns")
            .map(|h| tail_points(h, min_tail))
            .unwrap_or_default()
    }
}

/// How long a chain's publisher waits for its subscribers before it gives up.
const SUBSCRIBER_WAIT: Duration = Duration::from_secs(15);

/// The jobs of the three children, in start order (monitor, compensator, publisher):
/// the same configurations `mimu monitor`, `mimu compensate` and `mimu publish` fill
/// from their flags.
pub(crate) fn chain_jobs(
    cfg: &ChainConfig,
) -> (
    RoleJob<MonitorConfig>,
    RoleJob<CompensatorConfig>,
    RoleJob<PublisherConfig>,
) {
    let coeffs = CoeffsSource::File(cfg.coeffs_path.clone());
    let mut monitor = MonitorConfig::new(&cfg.instance, coeffs.clone());
    monitor.wait = cfg.effective_monitor_wait();
    monitor.core = cfg.cores.monitor;
    monitor.verify_every = cfg.verify_every;
    monitor.allow_unverified = cfg.allow_unverified;
    monitor.hlog = Some(cfg.hlog_path());
    let compensator = CompensatorConfig {
        instance: cfg.instance.clone(),
        method: cfg.method,
        coeffs,
        wait: cfg.compensator_wait,
        core: cfg.cores.compensator,
        exit_on_end: true,
        paired: cfg.paired,
    };
    let publisher = PublisherConfig {
        instance: cfg.instance.clone(),
        source: match &cfg.replay {
            Some(path) => Source::Replay(path.clone()),
            None => Source::Simulated {
                seed: cfg.seed,
                thermal: cfg.thermal,
            },
        },
        rate_hz: cfg.rate_hz,
        speed: 1.0,
        batch: cfg.batch,
        samples: cfg.samples,
        duration: cfg.duration,
        wait_subscribers: if cfg.verify_every > 0 { 2 } else { 1 },
        // The monitor: without its raw subscription nothing else says it listens.
        wait_corrected_subscribers: 1,
        wait_timeout: Some(SUBSCRIBER_WAIT),
        core: cfg.cores.publisher,
        pacing: cfg.pacing,
        nice: Some(DEFAULT_NICE),
    };
    (
        child_job(cfg, monitor, "monitor.json"),
        child_job(cfg, compensator, "compensator.json"),
        child_job(cfg, publisher, "publisher.json"),
    )
}

fn child_job<C>(cfg: &ChainConfig, config: C, summary: &str) -> RoleJob<C> {
    RoleJob {
        config,
        summary: Some(cfg.file(summary)),
        quiet: true,
        allow_loss: true,
    }
}
