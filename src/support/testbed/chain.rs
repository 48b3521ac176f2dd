//! The pipeline's processes placed on the two [`Hosts`]: publisher and compensator on
//! host a, the monitor on host a (local) or on host b behind `mimu bridge --export` /
//! `--import` (across the link), and the Zenoh-only baseline (`mimu bridge probe`)
//! between the same two namespaces. Used by `tests/pipeline/bridge_hosts.rs` and `mimu bench
//! --bridge`.
//!
//! Only processes are started here (the `mimu` binary's commands); nothing of Zenoh is
//! linked, so this builds without the `bridge` feature, and the bridges' and probes'
//! reports come back as JSON values for the caller (built with the feature) to read
//! into `mimu::bridge`'s types.
//!
//! Each role gets its job as JSON on stdin (`mimu <role> --config -`, the library's
//! own configuration structs, as `mimu run` does), writes its report into its host's
//! private `/tmp`, and is read back through [`Host::outside`]. Start order does not
//! matter (the publisher waits for its subscribers, the exporter for the importer, the
//! importer for the monitor); every process is killed if the chain is dropped before
//! it ends (a failing test).

use super::{Host, Hosts, TestbedError};
use crate::kernel::Method;
use crate::pipeline::coeffs_source::CoeffsSource;
use crate::pipeline::compensator::CompensatorConfig;
use crate::pipeline::monitor::MonitorConfig;
use crate::pipeline::publisher::{PublisherConfig, Source};
use crate::pipeline::summary::{CompensatorSummary, MonitorSummary, PublisherSummary};
use crate::pipeline::{Pacing, RoleJob, WaitMode};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicU16, Ordering};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why a chain could not be run or read.
#[derive(Debug, Error)]
pub enum ChainError {
    /// The testbed failed.
    #[error(transparent)]
    Testbed(#[from] TestbedError),
    /// A process could not be started or fed its job.
    #[error("starting {name} on host {host}")]
    Start {
        /// The process's name in the chain.
        name: String,
        /// The host's namespace.
        host: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A process did not end within the watchdog.
    #[error("{name} did not end within {limit:?} (killed); its stderr:\n{stderr}")]
    Hung {
        /// The process's name in the chain.
        name: String,
        /// The watchdog.
        limit: Duration,
        /// What it wrote on stderr.
        stderr: String,
    },
    /// A process wrote no report, or one that does not parse.
    #[error(
        "{name}: no readable report at {path} ({reason}); exit {code:?}; its stderr:\n{stderr}"
    )]
    Report {
        /// The process's name in the chain.
        name: String,
        /// The report, seen from outside the host.
        path: PathBuf,
        /// Why it could not be read.
        reason: String,
        /// The process's exit code.
        code: Option<i32>,
        /// What it wrote on stderr.
        stderr: String,
    },
}

/// Where the monitor runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MonitorSide {
    /// On host a with the publisher and the compensator: iceoryx2 only.
    Local,
    /// On host b, behind an exporting bridge on host a and an importing one on host b.
    Bridged,
}

/// Core and wait mode of one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Seat {
    /// Core to pin to (`None`: not pinned).
    pub core: Option<usize>,
    /// How it waits for its next message.
    pub wait: WaitMode,
}

impl Seat {
    /// Not pinned, blocking on events: shares any core with anything.
    pub const BLOCKING: Seat = Seat {
        core: None,
        wait: WaitMode::Event,
    };
}

/// Placement of every process of a chain (the publisher always sleeps or yields to
/// its deadlines, per its pacing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Placement {
    /// The publisher's core.
    pub publisher: Option<usize>,
    /// The compensator.
    pub compensator: Seat,
    /// The exporting bridge (host a).
    pub export: Seat,
    /// The importing bridge (host b).
    pub import: Seat,
    /// The monitor.
    pub monitor: Seat,
}

impl Placement {
    /// Nothing pinned, nothing spinning: every role blocks on events. Correct on any
    /// number of cores (what the cross-host tests use).
    pub const BLOCKING: Placement = Placement {
        publisher: None,
        compensator: Seat::BLOCKING,
        export: Seat::BLOCKING,
        import: Seat::BLOCKING,
        monitor: Seat::BLOCKING,
    };
}

/// Which streams cross the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Streams {
    /// `corrected` only; the monitor verifies nothing (`verify_every` 0).
    Corrected,
    /// `corrected,raw`; the monitor checks against its f64 reference from the raw
    /// stream (every `verify_every`-th batch).
    CorrectedAndRaw,
}

/// One chain.
#[derive(Debug, Clone)]
pub struct ChainPlan {
    /// The `mimu` binary (built with the `bridge` feature for a bridged chain).
    pub exe: PathBuf,
    /// The instance (unique per chain; see [`unique_instance`]).
    pub instance: String,
    /// Samples per second (0: unpaced).
    pub rate_hz: f64,
    /// Samples per message.
    pub batch: usize,
    /// Samples in all (the first of `samples` and `duration` ends the stream).
    pub samples: Option<u64>,
    /// Streaming time.
    pub duration: Option<Duration>,
    /// The publisher's pacing.
    pub pacing: Pacing,
    /// Compensation method.
    pub method: Method,
    /// Where the monitor runs.
    pub monitor: MonitorSide,
    /// What crosses the link (and whether the monitor verifies).
    pub streams: Streams,
    /// With [`Streams::CorrectedAndRaw`]: verify one batch in this many (at least 1:
    /// the monitor then subscribes to the raw stream the importer publishes).
    pub verify_every: u64,
    /// Cores and waits.
    pub placement: Placement,
    /// The exporter's TCP port on host a.
    pub port: u16,
    /// Roles and bridges exit 0 on loss (it is still reported), and the monitor on
    /// samples it could not verify (their raw twins lost).
    pub allow_loss: bool,
    /// Watchdog of the whole chain, against hangs.
    pub watchdog: Duration,
}

impl ChainPlan {
    /// A bridged chain at `rate_hz` and `batch` for `samples`, every process blocking
    /// on events and unpinned, both streams across, every batch verified, a fresh port.
    pub fn new(exe: &Path, instance: &str, rate_hz: f64, batch: usize, samples: u64) -> Self {
        Self {
            exe: exe.to_path_buf(),
            instance: instance.to_string(),
            rate_hz,
            batch,
            samples: Some(samples),
            duration: None,
            pacing: Pacing::Auto,
            method: Method::Direct,
            monitor: MonitorSide::Bridged,
            streams: Streams::CorrectedAndRaw,
            verify_every: 1,
            placement: Placement::BLOCKING,
            port: fresh_port(),
            allow_loss: false,
            watchdog: Duration::from_secs(120),
        }
    }
}

/// An instance name no other chain of this process (or of another run) uses.
pub fn unique_instance(tag: &str) -> String {
    static N: AtomicU16 = AtomicU16::new(0);
    format!(
        "{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A TCP port for the next listener (a different one per call, so a port of the
/// previous chain in TIME_WAIT is never in the way).
pub fn fresh_port() -> u16 {
    static N: AtomicU16 = AtomicU16::new(0);
    17_000 + N.fetch_add(1, Ordering::Relaxed) % 20_000
}

/// One process on a host, killed if dropped while running.
#[derive(Debug)]
pub struct Proc {
    /// Its name in the chain (`publisher`, `export`, …).
    pub name: String,
    host: String,
    child: Child,
    stderr: PathBuf,
    report: PathBuf,
    /// The exit code once it ended (`None` while running, or killed by a signal).
    pub code: Option<i32>,
    ended: bool,
}

impl Proc {
    fn start(
        host: &Host,
        exe: &Path,
        name: &str,
        args: &[String],
        stdin_json: Option<String>,
    ) -> Result<Proc, ChainError> {
        let err = |source| ChainError::Start {
            name: name.to_string(),
            host: host.name().to_string(),
            source,
        };
        let stderr = host.outside(format!("/tmp/{name}.stderr"));
        let stdout = host.outside(format!("/tmp/{name}.stdout"));
        let mut c = host.command(exe);
        c.args(args)
            .env_remove("RUST_LOG")
            .stdout(std::fs::File::create(&stdout).map_err(err)?)
            .stderr(std::fs::File::create(&stderr).map_err(err)?)
            .stdin(if stdin_json.is_some() {
                Stdio::piped()
            } else {
                Stdio::null()
            });
        let mut child = c.spawn().map_err(err)?;
        if let (Some(json), Some(mut stdin)) = (stdin_json, child.stdin.take()) {
            stdin.write_all(json.as_bytes()).map_err(err)?;
        }
        Ok(Proc {
            name: name.to_string(),
            host: host.name().to_string(),
            child,
            stderr,
            report: host.outside(format!("/tmp/{name}.json")),
            code: None,
            ended: false,
        })
    }

    /// What it wrote on stderr so far.
    pub fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// The host it runs on.
    pub fn host(&self) -> &str {
        &self.host
    }

    /// Whether it has ended; records its exit code.
    pub fn poll(&mut self) -> bool {
        if !self.ended {
            if let Ok(Some(status)) = self.child.try_wait() {
                self.code = status.code();
                self.ended = true;
            }
        }
        self.ended
    }

    fn kill(&mut self) {
        if !self.ended {
            let _ = self.child.kill();
            let _ = self.child.wait();
            self.ended = true;
        }
    }

    fn read_report<T: DeserializeOwned>(&self) -> Result<T, ChainError> {
        let fail = |reason: String| ChainError::Report {
            name: self.name.clone(),
            path: self.report.clone(),
            reason,
            code: self.code,
            stderr: self.stderr_text(),
        };
        let text = std::fs::read_to_string(&self.report).map_err(|e| fail(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| fail(e.to_string()))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Wait until every process ended, at most `limit`; on a timeout every process still
/// running is killed and the first of them named.
fn wait_all(procs: &mut [Proc], limit: Duration) -> Result<(), ChainError> {
    let deadline = Instant::now() + limit;
    loop {
        if procs.iter_mut().all(Proc::poll) {
            return Ok(());
        }
        if Instant::now() > deadline {
            let hung = procs
                .iter()
                .find(|p| !p.ended)
                .map(|p| (p.name.clone(), p.stderr_text()));
            procs.iter_mut().for_each(Proc::kill);
            let (name, stderr) = hung.unwrap_or_default();
            return Err(ChainError::Hung {
                name,
                limit,
                stderr,
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn job_json<C: Serialize>(config: C, name: &str, allow_loss: bool) -> String {
    let job = RoleJob {
        config,
        summary: Some(PathBuf::from(format!("/tmp/{name}.json"))),
        quiet: true,
        allow_loss,
    };
    serde_json::to_string(&job).unwrap_or_default()
}

fn role_args(role: &str) -> Vec<String> {
    vec![role.to_string(), "--config".into(), "-".into()]
}

/// A chain whose processes run.
#[derive(Debug)]
pub struct RunningChain {
    procs: Vec<Proc>,
    watchdog: Duration,
    bridged: bool,
}

/// What every process of a chain reported.
#[derive(Debug, Clone)]
pub struct ChainOutcome {
    /// The publisher's report.
    pub publisher: PublisherSummary,
    /// The compensator's report.
    pub compensator: CompensatorSummary,
    /// The monitor's report.
    pub monitor: MonitorSummary,
    /// The exporting bridge's report (`--report`), bridged chains only.
    pub export: Option<serde_json::Value>,
    /// The importing bridge's report, bridged chains only.
    pub import: Option<serde_json::Value>,
    /// Exit code per process (`None`: killed by a signal).
    pub exit_codes: BTreeMap<String, Option<i32>>,
    /// Stderr per process.
    pub stderr: BTreeMap<String, String>,
}

impl ChainOutcome {
    /// Whether every process exited 0.
    pub fn all_clean(&self) -> bool {
        self.exit_codes.values().all(|c| *c == Some(0))
    }

    /// Exit codes and the stderr of each process that did not exit 0, for a message.
    pub fn describe_failures(&self) -> String {
        let mut out = format!("exit codes {:?}", self.exit_codes);
        for (name, code) in &self.exit_codes {
            if *code != Some(0) {
                out += &format!("\n--- {name} stderr\n{}", self.stderr[name]);
            }
        }
        out
    }
}

/// Start the chain's processes on `hosts`.
pub fn start_chain(hosts: &Hosts, plan: &ChainPlan) -> Result<RunningChain, ChainError> {
    let bridged = plan.monitor == MonitorSide::Bridged;
    let verify = match plan.streams {
        Streams::Corrected => 0,
        // The importer waits for a subscriber on each imported stream: a monitor
        // that receives raw must verify.
        Streams::CorrectedAndRaw => plan.verify_every.max(1),
    };
    let mut procs = Vec::new();
    // The monitor first, then the far end of the link, then the sending side.
    let monitor_host = if bridged { &hosts.b } else { &hosts.a };
    procs.push(start_monitor(monitor_host, plan, verify)?);
    if bridged {
        procs.push(Proc::start(
            &hosts.b,
            &plan.exe,
            "import",
            &bridge_args(hosts, plan, BridgeEnd::Import),
            None,
        )?);
        procs.push(Proc::start(
            &hosts.a,
            &plan.exe,
            "export",
            &bridge_args(hosts, plan, BridgeEnd::Export),
            None,
        )?);
    }
    procs.push(start_compensator(&hosts.a, plan)?);
    procs.push(start_publisher(&hosts.a, plan, bridged, verify)?);
    Ok(RunningChain {
        procs,
        watchdog: plan.watchdog,
        bridged,
    })
}

/// The monitor on `host`, verifying every `verify`-th sample (0: none).
fn start_monitor(host: &Host, plan: &ChainPlan, verify: u64) -> Result<Proc, ChainError> {
    let p = &plan.placement;
    let mut mcfg = MonitorConfig::new(&plan.instance, CoeffsSource::SimulatedDefault);
    mcfg.wait = p.monitor.wait;
    mcfg.core = p.monitor.core;
    mcfg.verify_every = verify;
    // A chain allowed to lose samples may lose a corrected sample's raw twin (an outage
    // drops different samples of the two streams): unverified, not a failure then.
    mcfg.allow_unverified = plan.allow_loss;
    Proc::start(
        host,
        &plan.exe,
        "monitor",
        &role_args("monitor"),
        Some(job_json(mcfg, "monitor", plan.allow_loss)),
    )
}

/// Which end of the link a bridge process is.
#[derive(Clone, Copy)]
enum BridgeEnd {
    /// On host b: connects to the exporter and imports.
    Import,
    /// On host a: listens and exports.
    Export,
}

/// The command line of one bridge process of a bridged chain.
fn bridge_args(hosts: &Hosts, plan: &ChainPlan, end: BridgeEnd) -> Vec<String> {
    let p = &plan.placement;
    let (dir, name, link, seat) = match end {
        BridgeEnd::Import => ("--import", "import", "--connect", p.import),
        BridgeEnd::Export => ("--export", "export", "--listen", p.export),
    };
    let streams = match plan.streams {
        Streams::Corrected => "corrected",
        Streams::CorrectedAndRaw => "corrected,raw",
    };
    let endpoint = format!("tcp/{}:{}", hosts.a.addr(), plan.port);
    let mut a: Vec<String> = [
        "bridge",
        "--instance",
        &plan.instance,
        dir,
        streams,
        link,
        &endpoint,
        "--no-scouting",
        "--wait",
        seat.wait.as_str(),
        "--report",
        &format!("/tmp/{name}.json"),
        "--quiet",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if let Some(c) = seat.core {
        a.extend(["--core".to_string(), c.to_string()]);
    }
    if plan.allow_loss {
        a.push("--allow-loss".into());
    }
    a
}

/// The compensator on `host` (host a), with the simulated unit's coefficients.
fn start_compensator(host: &Host, plan: &ChainPlan) -> Result<Proc, ChainError> {
    let p = &plan.placement;
    let ccfg = CompensatorConfig {
        instance: plan.instance.clone(),
        method: plan.method,
        coeffs: CoeffsSource::SimulatedDefault,
        wait: p.compensator.wait,
        core: p.compensator.core,
        exit_on_end: true,
        paired: false,
    };
    Proc::start(
        host,
        &plan.exe,
        "compensator",
        &role_args("compensate"),
        Some(job_json(ccfg, "compensator", plan.allow_loss)),
    )
}

/// The publisher on `host` (host a) of the simulated unit, waiting for every
/// subscriber the chain has on host a.
fn start_publisher(
    host: &Host,
    plan: &ChainPlan,
    bridged: bool,
    verify: u64,
) -> Result<Proc, ChainError> {
    let mut pcfg = PublisherConfig::new(&plan.instance);
    pcfg.source = Source::Simulated {
        seed: 1,
        thermal: None,
    };
    pcfg.rate_hz = plan.rate_hz;
    pcfg.batch = plan.batch;
    pcfg.samples = plan.samples;
    pcfg.duration = plan.duration;
    pcfg.pacing = plan.pacing;
    pcfg.core = plan.placement.publisher;
    // Raw subscribers on host a: the compensator, and the exporter or the local
    // monitor when the monitor verifies. The corrected stream's subscriber on host a
    // (the exporter, or the local monitor) is waited for too, so no batch goes out
    // before the whole chain listens.
    let raw_reader = match (bridged, plan.streams, verify) {
        (true, Streams::CorrectedAndRaw, _) => 1,
        (false, _, v) if v > 0 => 1,
        _ => 0,
    };
    pcfg.wait_subscribers = 1 + raw_reader;
    pcfg.wait_corrected_subscribers = 1;
    pcfg.wait_timeout = Some(plan.watchdog);
    Proc::start(
        host,
        &plan.exe,
        "publisher",
        &role_args("publish"),
        Some(job_json(pcfg, "publisher", plan.allow_loss)),
    )
}

impl RunningChain {
    /// The processes, in start order (monitor, import, export, compensator, publisher).
    pub fn procs(&mut self) -> &mut [Proc] {
        &mut self.procs
    }

    fn by_name(&self, name: &str) -> Option<&Proc> {
        self.procs.iter().find(|p| p.name == name)
    }

    /// Wait for every process to end (the chain's watchdog) and read the reports.
    pub fn finish(mut self) -> Result<ChainOutcome, ChainError> {
        wait_all(&mut self.procs, self.watchdog)?;
        let get = |n: &str| self.by_name(n).expect("every chain has its roles");
        let bridge = |n: &str| -> Result<Option<serde_json::Value>, ChainError> {
            match self.bridged {
                true => get(n).read_report().map(Some),
                false => Ok(None),
            }
        };
        Ok(ChainOutcome {
            publisher: get("publisher").read_report()?,
            compensator: get("compensator").read_report()?,
            monitor: get("monitor").read_report()?,
            export: bridge("export")?,
            import: bridge("import")?,
            exit_codes: self
                .procs
                .iter()
                .map(|p| (p.name.clone(), p.code))
                .collect(),
            stderr: self
                .procs
                .iter()
                .map(|p| (p.name.clone(), p.stderr_text()))
                .collect(),
        })
    }
}

/// Run a chain from start to end.
pub fn run_chain(hosts: &Hosts, plan: &ChainPlan) -> Result<ChainOutcome, ChainError> {
    let outcome = start_chain(hosts, plan)?.finish();
    remove_instance_files(hosts, &plan.instance);
    outcome
}

/// Remove an instance's files from both hosts' `/dev/shm` and `/run/mimu` (private
/// tmpfs mounts, thrown away with the hosts anyway; this keeps a long benchmark's
/// chains from piling up segments).
pub fn remove_instance_files(hosts: &Hosts, instance: &str) {
    let prefix = format!("mimu_{instance}_");
    for h in hosts.both() {
        for dir in ["/dev/shm", "/run/mimu"] {
            let outside = h.outside(dir);
            remove_under(&outside, &prefix, dir == "/run/mimu");
        }
    }
}

fn remove_under(dir: &Path, prefix: &str, any: bool) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(prefix) {
            let _ = std::fs::remove_file(e.path());
        } else if any && e.path().is_dir() {
            remove_under(&e.path(), prefix, true);
        }
    }
}

/// The Zenoh-only baseline: `mimu bridge probe --send` on host a (listening, as the
/// exporter does), `--receive` on host b (connecting, as the importer does).
#[derive(Debug, Clone)]
pub struct ProbePlan {
    /// The `mimu` binary (with the `bridge` feature).
    pub exe: PathBuf,
    /// The instance in the probe's key.
    pub instance: String,
    /// Samples per second (0: unpaced).
    pub rate_hz: f64,
    /// Samples per message.
    pub batch: usize,
    /// Samples in all.
    pub samples: Option<u64>,
    /// Streaming time.
    pub duration: Option<Duration>,
    /// The sender's pacing.
    pub pacing: Pacing,
    /// The sender's core (as the exporter's).
    pub send_core: Option<usize>,
    /// The receiver's core and wait (as the importer's).
    pub receive: Seat,
    /// The sender's TCP port on host a.
    pub port: u16,
    /// Watchdog.
    pub watchdog: Duration,
}

/// What the two ends of a probe reported.
#[derive(Debug, Clone)]
pub struct ProbeOutcome {
    /// The sender's report.
    pub send: serde_json::Value,
    /// The receiver's report.
    pub receive: serde_json::Value,
    /// Exit code per end.
    pub exit_codes: BTreeMap<String, Option<i32>>,
    /// Stderr per end.
    pub stderr: BTreeMap<String, String>,
}

/// Run a probe from start to end.
pub fn run_probe(hosts: &Hosts, plan: &ProbePlan) -> Result<ProbeOutcome, ChainError> {
    let endpoint = format!("tcp/{}:{}", hosts.a.addr(), plan.port);
    let recv = probe_receive_args(plan, &endpoint);
    let send = probe_send_args(plan, &endpoint);
    let mut procs = vec![
        Proc::start(&hosts.b, &plan.exe, "probe-receive", &recv, None)?,
        Proc::start(&hosts.a, &plan.exe, "probe-send", &send, None)?,
    ];
    wait_all(&mut procs, plan.watchdog)?;
    Ok(ProbeOutcome {
        receive: procs[0].read_report()?,
        send: procs[1].read_report()?,
        exit_codes: procs.iter().map(|p| (p.name.clone(), p.code)).collect(),
        stderr: procs
            .iter()
            .map(|p| (p.name.clone(), p.stderr_text()))
            .collect(),
    })
}

/// The receiving probe's command line (host b, connecting to `endpoint`).
fn probe_receive_args(plan: &ProbePlan, endpoint: &str) -> Vec<String> {
    let mut recv: Vec<String> = [
        "bridge",
        "probe",
        "--receive",
        "--instance",
        &plan.instance,
        "--connect",
        endpoint,
        "--no-scouting",
        "--wait",
        plan.receive.wait.as_str(),
        "--report",
        "/tmp/probe-receive.json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if let Some(c) = plan.receive.core {
        recv.extend(["--core".into(), c.to_string()]);
    }
    recv
}

/// The sending probe's command line (host a, listening on `endpoint`).
fn probe_send_args(plan: &ProbePlan, endpoint: &str) -> Vec<String> {
    let mut send: Vec<String> = [
        "bridge",
        "probe",
        "--send",
        "--instance",
        &plan.instance,
        "--listen",
        endpoint,
        "--no-scouting",
        "--rate-hz",
        &plan.rate_hz.to_string(),
        "--batch",
        &plan.batch.to_string(),
        "--pacing",
        plan.pacing.as_str(),
        "--report",
        "/tmp/probe-send.json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if let Some(n) = plan.samples {
        send.extend(["--samples".into(), n.to_string()]);
    }
    if let Some(d) = plan.duration {
        send.extend(["--duration".into(), d.as_secs_f64().to_string()]);
    }
    if let Some(c) = plan.send_core {
        send.extend(["--core".into(), c.to_string()]);
    }
    send
}
