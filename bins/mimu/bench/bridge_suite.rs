//! `mimu bench --bridge`: the pipeline across two hosts (`mimu::testbed`: two network
//! namespaces joined by a veth pair, each with its own /dev/shm), side by side in one
//! run at the same rate and batch:
//!
//! * **local**: publisher → compensator → monitor, all on host a (iceoryx2 only), in
//!   the pipeline's default placement;
//! * **local-blocking**: the same chain in the bridged chain's seats (the bridged
//!   chain with the bridge taken out);
//! * **bridge**: publisher → compensator → `mimu bridge --export corrected` on host a,
//!   `mimu bridge --import corrected` → monitor on host b;
//! * **zenoh-only**: `mimu bridge probe --send` on host a → `--receive` on host b, the
//!   same bytes (corrected batches packed as the exporter packs them) at the same
//!   rate, the same namespaces and link, and the same Zenoh settings as the bridge;
//!
//! the chains interleaved round by round; then the bridge's loss-free throughput at
//! batch 1024 (unpaced first, then halving and bisecting the rate as the local
//! throughput search does). Every chain's monitor and the probe's receiver report
//! end-to-end latency per sample as receipt − the raw batch's publish time (the probe:
//! − its put time), on the one CLOCK_MONOTONIC both namespaces share.

use super::BenchError;
use crate::progress::Progress;
use mimu::bridge::probe::ProbeSummary;
use mimu::pipeline::histograms::Percentiles;
use mimu::pipeline::{Pacing, WaitMode};
use mimu::testbed::chain::{
    self, ChainOutcome, ChainPlan, MonitorSide, Placement, ProbePlan, Seat, Streams,
};
use mimu::testbed::Hosts;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

/// The target of issue 10: the bridge adds at most this factor to the plain Zenoh
/// latency (p50).
pub const TARGET_BRIDGE_OVER_ZENOH: f64 = 1.5;
/// The target of issue 10: samples/s carried loss-free over the veth pair.
pub const TARGET_THROUGHPUT_SAMPLES_PER_S: f64 = 1e7;

/// What the bridge suite runs.
#[derive(Debug, Clone)]
pub struct BridgePlan {
    /// The `mimu` binary.
    pub exe: PathBuf,
    /// Prefix of the instance names.
    pub instance: String,
    /// Rate of the latency comparison, samples/s.
    pub rate_hz: f64,
    /// Batch of the latency comparison.
    pub batch: usize,
    /// Streaming time of each latency chain.
    pub duration: Duration,
    /// Rounds (each runs local, bridge and zenoh-only once).
    pub rounds: usize,
    /// Streaming time of each throughput trial.
    pub trial: Duration,
    /// Paced trials after the unpaced one.
    pub steps: usize,
    /// Length of the confirmation trial (`None`: none, `--quick`).
    pub confirm: Option<Duration>,
    /// Pin the processes ([`placements`]; `--no-pin`: nothing pinned, all blocking).
    pub pin: bool,
}

/// Where the processes of the cross-host comparison run.
#[derive(Debug, Clone, Copy)]
struct Seats {
    /// `local`: the pipeline's own default placement.
    local: Placement,
    /// `bridge`, and `local-blocking` (the same seats, the monitor reading the
    /// compensator's stream on host a: the bridged chain with the bridge taken out).
    bridged: Placement,
    /// The probe's sender core (as the exporter's) and receiver seat (as the importer's).
    probe_send: Option<usize>,
    probe_receive: Seat,
}

/// Placement on this 2-core machine (at most one spinning process per core).
///
/// `local` is the pipeline's default: the publisher sleeps to its deadlines on core 0
/// at nice −10, the compensator busy-polls alone on core 1, the monitor busy-polls on
/// core 0 next to the sleeping publisher.
///
/// Pinned (the default), the two hosts are two one-core computers: every process of
/// host a (publisher, compensator, exporter) on core 0, every process of host b
/// (importer, monitor) on core 1, all blocking on events but the exporter, which
/// polls with `sched_yield` (`--wait yield`: the one poller of core 0, it gives the
/// core to any thread woken there and saves the compensator → exporter wake-up;
/// measured 2026-12-20 at 10 kHz, batch 1, two quick runs each: bridge p50 90 / 90 µs
/// against 100 / 99 µs with the exporter blocking). Zenoh's I/O threads start
/// in the process that opens the session and inherit its core, so a hand-off between
/// a bridge and its Zenoh threads stays on one core (about 4 µs here; one across cores
/// wakes a halted vCPU, about 40 µs: docs/pipeline.md, "Across hosts"). A spinner would
/// starve those threads (measured with the compensator spinning on core 1: p50 217 ms,
/// half the samples lost). The probe's sender sits where the exporter does and its
/// receiver where the importer does. With `--no-pin` nothing is pinned and everything
/// blocks.
fn placements(pin: bool) -> Seats {
    let local = Placement {
        publisher: Some(0),
        compensator: Seat {
            core: Some(1),
            wait: WaitMode::Spin,
        },
        export: Seat::BLOCKING,
        import: Seat::BLOCKING,
        monitor: Seat {
            core: Some(0),
            wait: WaitMode::Spin,
        },
    };
    if !pin {
        return Seats {
            local: Placement {
                publisher: None,
                ..Placement::BLOCKING
            },
            bridged: Placement::BLOCKING,
            probe_send: None,
            probe_receive: Seat::BLOCKING,
        };
    }
    let on = |core: usize| Seat {
        core: Some(core),
        wait: WaitMode::Event,
    };
    // Host b's core (one core: both hosts share it).
    let b = usize::from(mimu::pipeline::clock::core_count() > 1);
    Seats {
        local,
        bridged: Placement {
            publisher: Some(0),
            compensator: on(0),
            export: Seat {
                core: Some(0),
                wait: WaitMode::Yield,
            },
            import: on(b),
            monitor: on(b),
        },
        probe_send: Some(0),
        probe_receive: on(b),
    }
}

fn core_name(core: Option<usize>) -> String {
    core.map_or("unpinned".to_string(), |c| format!("core {c}"))
}

/// The seats of a chain's processes (the bridges' only when `bridged`).
fn describe(p: &Placement, bridged: bool) -> String {
    let seat = |s: &Seat| format!("{} {}", core_name(s.core), s.wait);
    let bridges = match bridged {
        true => format!(", export {}, import {}", seat(&p.export), seat(&p.import)),
        false => String::new(),
    };
    format!(
        "publisher {}, compensator {}{bridges}, monitor {}",
        core_name(p.publisher),
        seat(&p.compensator),
        seat(&p.monitor)
    )
}

/// The ratios of the report's `ratios` key from the paths' medians: the target's
/// `bridge_over_zenoh_*`, the bridge over the local chains, and
/// `bridge_added_over_zenoh_p50`: what the bridge adds to the same chain (bridge −
/// local-blocking, same seats) over the plain Zenoh latency.
fn ratios(paths: &[PathLatency]) -> std::collections::BTreeMap<String, f64> {
    let get = |name: &str| paths.iter().find(|p| p.path == name);
    let r = |a: f64, b: u64| (b > 0).then(|| a / b as f64);
    let mut out = std::collections::BTreeMap::new();
    let (Some(b), Some(z), Some(l), Some(lb)) = (
        get("bridge"),
        get("zenoh-only"),
        get("local"),
        get("local-blocking"),
    ) else {
        return out;
    };
    let added = b.p50_ns as f64 - lb.p50_ns as f64;
    for (k, v) in [
        ("bridge_over_zenoh_p50", r(b.p50_ns as f64, z.p50_ns)),
        ("bridge_over_zenoh_p99", r(b.p99_ns as f64, z.p99_ns)),
        ("bridge_over_local_p50", r(b.p50_ns as f64, l.p50_ns)),
        ("bridge_over_local_p99", r(b.p99_ns as f64, l.p99_ns)),
        (
            "bridge_over_local_blocking_p50",
            r(b.p50_ns as f64, lb.p50_ns),
        ),
        ("bridge_added_over_zenoh_p50", r(added, z.p50_ns)),
    ] {
        if let Some(v) = v {
            out.insert(k.to_string(), v);
        }
    }
    out
}

/// Latency of one kind of chain over the rounds.
#[derive(Debug, Clone, Serialize)]
pub struct PathLatency {
    /// `local`, `local-blocking`, `bridge` or `zenoh-only`.
    pub path: &'static str,
    /// Median over the rounds of each round's p50, ns.
    pub p50_ns: u64,
    /// Median over the rounds of each round's p99, ns.
    pub p99_ns: u64,
    /// The chains' stages as the monitor times them (`publish_to_compensator_ns`,
    /// `compensator_ns`, `compensator_to_monitor_ns`: across the bridge the last is
    /// exporter, Zenoh, importer and monitor together): median over the rounds of each
    /// round's p50, ns. Empty for `zenoh-only`.
    pub stages_p50_ns: std::collections::BTreeMap<String, u64>,
    /// Each round's end-to-end percentiles, ns.
    pub rounds: Vec<Percentiles>,
    /// Samples published (sent) over all rounds.
    pub samples_published: u64,
    /// Samples received at the end.
    pub samples_received: u64,
    /// Samples lost (gaps at the receiver, plus any never accounted).
    pub samples_lost: u64,
    /// Where the processes ran.
    pub placement: String,
}

/// One throughput trial across the bridge.
#[derive(Debug, Clone, Serialize)]
pub struct BridgeTrial {
    /// Requested rate, samples/s (0: unpaced).
    pub requested_hz: f64,
    /// Rate the publisher achieved, samples/s.
    pub achieved_hz: f64,
    /// Samples published.
    pub published: u64,
    /// Samples lost (the monitor's gaps, plus any published and never accounted).
    pub lost: u64,
    /// Messages the compensator could not deliver to the exporter.
    pub undelivered_to_export: u64,
    /// Streaming time, s.
    pub seconds: f64,
}

impl BridgeTrial {
    /// Nothing lost, and (paced) at least 97 % of the requested rate kept.
    pub fn passed(&self) -> bool {
        self.lost == 0 && (self.requested_hz <= 0.0 || self.achieved_hz >= 0.97 * self.requested_hz)
    }
}

/// The loss-free throughput across the bridge.
#[derive(Debug, Clone, Serialize)]
pub struct BridgeThroughput {
    /// Samples per message.
    pub batch: usize,
    /// The headline: the confirmation trial's achieved rate if it held, else (no
    /// confirmation asked, `--quick`) the best loss-free search trial's; 0 if none.
    pub loss_free_samples_per_s: f64,
    /// Whether the headline held a whole confirmation trial.
    pub confirmed: bool,
    /// Where the processes ran: the publisher as in the latency chains, every other
    /// process unpinned and blocking (at batch 1024 the work is copies and writes, not
    /// wake-ups: any free core will do).
    pub placement: String,
    /// The search trials, in order.
    pub trials: Vec<BridgeTrial>,
    /// The confirmation trials, in order.
    pub confirmations: Vec<BridgeTrial>,
}

/// Everything `mimu bench --bridge` measured (docs/formats.md §5, key `bridge`).
#[derive(Debug, Clone, Serialize)]
pub struct BridgeSuite {
    /// The link: two network namespaces, a veth pair, its subnet.
    pub link: String,
    /// Rate of the latency comparison, samples/s.
    pub rate_hz: f64,
    /// Batch of the latency comparison.
    pub batch: usize,
    /// Streaming time of each latency chain, s.
    pub duration_s: f64,
    /// Rounds of the latency comparison.
    pub rounds: usize,
    /// `local`, `bridge`, `zenoh-only`.
    pub latency: Vec<PathLatency>,
    /// `bridge_over_zenoh_p50`, `bridge_over_zenoh_p99`, `bridge_over_local_p50`,
    /// `bridge_over_local_p99`.
    pub ratios: std::collections::BTreeMap<String, f64>,
    /// The targets of issue 10: `bridge_over_zenoh_p50_max`, `throughput_samples_per_s_min`.
    pub targets: std::collections::BTreeMap<String, f64>,
    /// The loss-free throughput across the bridge.
    pub throughput: BridgeThroughput,
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

fn chain_failed(what: &str, out: &ChainOutcome) -> BenchError {
    BenchError::Bridge(format!("{what}: {}", out.describe_failures()))
}

/// A process that ended with an error (exit 1 or 2, or a signal) is a failure of the
/// benchmark; exit 3 (loss, still reported) is a measurement.
fn check_exits(what: &str, codes: &std::collections::BTreeMap<String, Option<i32>>) -> bool {
    let bad = codes.values().any(|c| !matches!(c, Some(0) | Some(3)));
    if bad {
        tracing::warn!(?codes, "{what}");
    }
    !bad
}

fn lost_of(out: &ChainOutcome) -> u64 {
    let m = &out.monitor;
    let published = out.publisher.samples_published;
    m.samples_lost + published.saturating_sub(m.samples_received + m.samples_lost)
}

/// Run the suite.
/// Stage p50s of each chain (the monitor's histograms other than e2e), per round.
type Stages = Vec<std::collections::BTreeMap<String, Vec<u64>>>;

pub fn run(plan: &BridgePlan, progress: &Progress) -> Result<BridgeSuite, BenchError> {
    progress.stage("making two hosts (network namespaces, veth pair)");
    let hosts = Hosts::new("bench").map_err(|e| BenchError::Bridge(e.to_string()))?;
    let link = link_text(&hosts);
    let seats = placements(plan.pin);
    let mut paths = empty_paths(&seats);
    let mut stages: Stages = vec![Default::default(); 3];
    for round in 0..plan.rounds {
        let at = Round {
            hosts: &hosts,
            plan,
            seats: &seats,
            round,
            progress,
        };
        chain_round(&at, &mut paths, &mut stages)?;
        probe_round(&at, &mut paths[3])?;
    }
    finish_paths(&mut paths, &stages);
    let throughput = throughput(&hosts, plan, seats.bridged, progress)?;
    let ratios = ratios(&paths);
    let targets = std::collections::BTreeMap::from([
        (
            "bridge_over_zenoh_p50_max".to_string(),
            TARGET_BRIDGE_OVER_ZENOH,
        ),
        (
            "throughput_samples_per_s_min".to_string(),
            TARGET_THROUGHPUT_SAMPLES_PER_S,
        ),
    ]);
    Ok(BridgeSuite {
        link,
        rate_hz: plan.rate_hz,
        batch: plan.batch,
        duration_s: plan.duration.as_secs_f64(),
        rounds: plan.rounds,
        latency: paths,
        ratios,
        targets,
        throughput,
    })
}

/// The two hosts' link as the report names it.
fn link_text(hosts: &Hosts) -> String {
    format!(
        "veth pair {} ({}) <-> {} ({}), network namespaces {} and {}",
        hosts.a.iface(),
        hosts.a.addr(),
        hosts.b.iface(),
        hosts.b.addr(),
        hosts.a.name(),
        hosts.b.name()
    )
}

/// The four paths compared, before their first round.
fn empty_paths(seats: &Seats) -> Vec<PathLatency> {
    ["local", "local-blocking", "bridge", "zenoh-only"]
        .iter()
        .map(|&path| PathLatency {
            path,
            p50_ns: 0,
            p99_ns: 0,
            stages_p50_ns: Default::default(),
            rounds: Vec::new(),
            samples_published: 0,
            samples_received: 0,
            samples_lost: 0,
            placement: match path {
                "local" => describe(&seats.local, false),
                "local-blocking" => format!(
                    "{}, all on host a",
                    describe(&seats.bridged, false)
                ),
                "bridge" => describe(&seats.bridged, true),
                _ => format!(
                    "sender {} (as the exporter), paced as the publisher; receiver {} {} (as the importer)",
                    core_name(seats.probe_send),
                    core_name(seats.probe_receive.core),
                    seats.probe_receive.wait
                ),
            },
        })
        .collect()
}

/// One latency round's context.
struct Round<'a> {
    hosts: &'a Hosts,
    plan: &'a BridgePlan,
    seats: &'a Seats,
    round: usize,
    progress: &'a Progress,
}

/// One round of the three chains (local, local-blocking, bridge).
fn chain_round(
    at: &Round<'_>,
    paths: &mut [PathLatency],
    stages: &mut Stages,
) -> Result<(), BenchError> {
    let (hosts, plan, seats, round, progress) =
        (at.hosts, at.plan, at.seats, at.round, at.progress);
    for (i, (side, placement)) in [
        (MonitorSide::Local, seats.local),
        (MonitorSide::Local, seats.bridged),
        (MonitorSide::Bridged, seats.bridged),
    ]
    .into_iter()
    .enumerate()
    {
        let name = paths[i].path;
        let mut c = ChainPlan::new(
            &plan.exe,
            &chain::unique_instance(&format!("{}-{name}", plan.instance)),
            plan.rate_hz,
            plan.batch,
            0,
        );
        c.samples = None;
        c.duration = Some(plan.duration);
        c.monitor = side;
        c.streams = Streams::Corrected;
        c.placement = placement;
        c.allow_loss = true;
        let out = chain::run_chain(hosts, &c)?;
        if !check_exits(name, &out.exit_codes) {
            return Err(chain_failed(name, &out));
        }
        let e2e = out
            .monitor
            .histograms
            .get("e2e_ns")
            .cloned()
            .unwrap_or_default();
        progress.stage(format_args!(
            "bridge latency round {}/{}, {name}: p50 {} ns, p99 {} ns, lost {}",
            round + 1,
            plan.rounds,
            e2e.p50,
            e2e.p99,
            lost_of(&out)
        ));
        for (k, h) in &out.monitor.histograms {
            if k.ends_with("_ns") && k != "e2e_ns" {
                stages[i].entry(k.clone()).or_default().push(h.p50);
            }
        }
        let p = &mut paths[i];
        p.rounds.push(e2e);
        p.samples_published += out.publisher.samples_published;
        p.samples_received += out.monitor.samples_received;
        p.samples_lost += lost_of(&out);
    }
    Ok(())
}

/// One round of the Zenoh-only probe.
fn probe_round(at: &Round<'_>, p: &mut PathLatency) -> Result<(), BenchError> {
    let (hosts, plan, seats, round, progress) =
        (at.hosts, at.plan, at.seats, at.round, at.progress);
    let probe = ProbePlan {
        exe: plan.exe.clone(),
        instance: chain::unique_instance(&format!("{}-probe", plan.instance)),
        rate_hz: plan.rate_hz,
        batch: plan.batch,
        samples: None,
        duration: Some(plan.duration),
        pacing: Pacing::Auto,
        send_core: seats.probe_send,
        receive: seats.probe_receive,
        port: chain::fresh_port(),
        watchdog: plan.duration + Duration::from_secs(60),
    };
    let out = chain::run_probe(hosts, &probe)?;
    if !check_exits("zenoh-only", &out.exit_codes) {
        return Err(BenchError::Bridge(format!(
            "zenoh-only probe: exit codes {:?}; stderr {:?}",
            out.exit_codes, out.stderr
        )));
    }
    let read = |v: &serde_json::Value| -> Result<ProbeSummary, BenchError> {
        serde_json::from_value(v.clone())
            .map_err(|e| BenchError::Bridge(format!("the probe's report: {e}")))
    };
    let (send, recv) = (read(&out.send)?, read(&out.receive)?);
    let a = &recv.accounting;
    let lost = a.samples_lost
        + send
            .samples_sent
            .saturating_sub(a.samples_received + a.samples_lost);
    progress.stage(format_args!(
        "bridge latency round {}/{}, zenoh-only: p50 {} ns, p99 {} ns, lost {lost}",
        round + 1,
        plan.rounds,
        recv.latency_ns.p50,
        recv.latency_ns.p99
    ));
    p.rounds.push(recv.latency_ns);
    p.samples_published += send.samples_sent;
    p.samples_received += a.samples_received;
    p.samples_lost += lost;
    Ok(())
}

/// Each path's p50 and p99: the median over the rounds; its stages' p50s likewise.
fn finish_paths(paths: &mut [PathLatency], stages: &Stages) {
    for (i, p) in paths.iter_mut().enumerate() {
        p.p50_ns = median(p.rounds.iter().map(|r| r.p50).collect());
        p.p99_ns = median(p.rounds.iter().map(|r| r.p99).collect());
        if let Some(st) = stages.get(i) {
            p.stages_p50_ns = st
                .iter()
                .map(|(k, v)| (k.clone(), median(v.clone())))
                .collect();
        }
    }
}

fn trial(
    hosts: &Hosts,
    plan: &BridgePlan,
    placement: Placement,
    rate_hz: f64,
    length: Duration,
    label: &str,
    progress: &Progress,
) -> Result<BridgeTrial, BenchError> {
    const BATCH: usize = 1024;
    let mut c = ChainPlan::new(
        &plan.exe,
        &chain::unique_instance(&format!("{}-tp", plan.instance)),
        rate_hz,
        BATCH,
        0,
    );
    c.samples = None;
    c.duration = Some(length);
    c.streams = Streams::Corrected;
    // Wake at most every 250 µs and send what fell due, as the local throughput search.
    c.pacing = Pacing::Burst;
    c.placement = throughput_placement(placement);
    c.allow_loss = true;
    let out = chain::run_chain(hosts, &c)?;
    if !check_exits("bridge throughput", &out.exit_codes) {
        return Err(chain_failed("bridge throughput", &out));
    }
    let p = &out.publisher;
    let span_ns = p.last_publish_ns.saturating_sub(p.first_publish_ns).max(1);
    let undelivered_to_export = out
        .compensator
        .undelivered_by_subscriber
        .iter()
        .filter(|d| d.subscriber.starts_with("bridge"))
        .map(|d| d.undelivered_messages)
        .sum();
    let t = BridgeTrial {
        requested_hz: rate_hz,
        achieved_hz: p.samples_published as f64 * 1e9 / span_ns as f64,
        published: p.samples_published,
        lost: lost_of(&out),
        undelivered_to_export,
        seconds: span_ns as f64 / 1e9,
    };
    progress.stage(format_args!(
        "bridge throughput batch {BATCH}, trial {label}: requested {:.0}, achieved {:.0} samples/s, lost {}",
        t.requested_hz, t.achieved_hz, t.lost
    ));
    Ok(t)
}

/// The throughput trials' placement ([`BridgeThroughput::placement`]).
fn throughput_placement(latency: Placement) -> Placement {
    Placement {
        publisher: latency.publisher,
        ..Placement::BLOCKING
    }
}

/// Unpaced first; if that lost samples, halve the rate until a trial is loss-free
/// (at most 10 times), then bisect `steps` times; then confirm the best (full runs),
/// 25 % lower after each failure.
fn throughput(
    hosts: &Hosts,
    plan: &BridgePlan,
    placement: Placement,
    progress: &Progress,
) -> Result<BridgeThroughput, BenchError> {
    let mut trials = vec![trial(
        hosts, plan, placement, 0.0, plan.trial, "0", progress,
    )?];
    if !trials[0].passed() {
        let (mut good, mut bad) = (None::<f64>, trials[0].achieved_hz);
        // Halve until a trial is loss-free (at most HALVINGS times), then bisect
        // `steps` times between the best loss-free and the lowest lossy rate.
        const HALVINGS: usize = 10;
        let (mut halvings, mut bisections) = (0, 0);
        while bisections < plan.steps && (good.is_some() || halvings < HALVINGS) {
            let rate = good.map_or(bad / 2.0, |g| (g + bad) / 2.0);
            match good {
                None => halvings += 1,
                Some(_) => bisections += 1,
            }
            let label = (trials.len()).to_string();
            let t = trial(hosts, plan, placement, rate, plan.trial, &label, progress)?;
            if t.passed() {
                good = Some(rate);
            } else {
                bad = rate;
            }
            trials.push(t);
        }
    }
    let best = trials
        .iter()
        .filter(|t| t.passed())
        .max_by(|a, b| a.achieved_hz.total_cmp(&b.achieved_hz))
        .cloned();
    let (headline, confirmations) = match (plan.confirm, &best) {
        (Some(length), Some(best)) => {
            confirm(hosts, plan, placement, best.requested_hz, length, progress)?
        }
        _ => (
            (best.as_ref().map_or(0.0, |b| b.achieved_hz), false),
            Vec::new(),
        ),
    };
    Ok(BridgeThroughput {
        batch: 1024,
        placement: describe(&throughput_placement(placement), true),
        loss_free_samples_per_s: headline.0,
        confirmed: headline.1,
        trials,
        confirmations,
    })
}

/// The confirmation of the best rate: full-length trials at it, 25 % lower after each
/// failure (at most 3); the rate held (samples/s) and whether one was held.
fn confirm(
    hosts: &Hosts,
    plan: &BridgePlan,
    placement: Placement,
    best_requested_hz: f64,
    length: Duration,
    progress: &Progress,
) -> Result<((f64, bool), Vec<BridgeTrial>), BenchError> {
    let mut confirmations = Vec::new();
    let mut headline = (0.0, false);
    let mut rate = best_requested_hz;
    for attempt in 1..=3 {
        let t = trial(
            hosts,
            plan,
            placement,
            rate,
            length,
            &format!("confirm-{attempt}"),
            progress,
        )?;
        let (passed, achieved) = (t.passed(), t.achieved_hz);
        confirmations.push(t);
        if passed {
            headline = (achieved, true);
            break;
        }
        rate = 0.75 * if rate > 0.0 { rate } else { achieved };
    }
    Ok((headline, confirmations))
}

impl BridgeSuite {
    /// The table `mimu bench --bridge` prints.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "\nacross two hosts: {}", self.link);
        let _ = writeln!(
            s,
            "end-to-end latency, {} Hz, batch {}, {} round(s) of {:.1} s (ns; median over rounds)",
            self.rate_hz, self.batch, self.rounds, self.duration_s
        );
        let _ = writeln!(
            s,
            "{:<15} {:>9} {:>9} {:>11} {:>11} {:>7}   placement",
            "path", "p50", "p99", "published", "received", "lost"
        );
        for p in &self.latency {
            let _ = writeln!(
                s,
                "{:<15} {:>9} {:>9} {:>11} {:>11} {:>7}   {}",
                p.path,
                p.p50_ns,
                p.p99_ns,
                p.samples_published,
                p.samples_received,
                p.samples_lost,
                p.placement
            );
        }
        for p in self.latency.iter().filter(|p| !p.stages_p50_ns.is_empty()) {
            let stages: Vec<String> = p
                .stages_p50_ns
                .iter()
                .map(|(k, v)| format!("{} {v}", k.trim_end_matches("_ns")))
                .collect();
            let _ = writeln!(s, "  {:<15} stages p50 (ns): {}", p.path, stages.join(", "));
        }
        for (k, v) in &self.ratios {
            let _ = writeln!(s, "  {k:<31} {v:>8.3}");
        }
        self.throughput_lines(&mut s);
        s
    }

    /// The bridge's throughput and each trial.
    fn throughput_lines(&self, s: &mut String) {
        let t = &self.throughput;
        let _ = writeln!(
            s,
            "bridge throughput, batch {}: loss-free {:.3e} samples/s{} (target >= {:.0e}); \
             bridge over zenoh-only p50 target <= {}",
            t.batch,
            t.loss_free_samples_per_s,
            if t.confirmed {
                ", confirmed"
            } else {
                " (unconfirmed)"
            },
            TARGET_THROUGHPUT_SAMPLES_PER_S,
            TARGET_BRIDGE_OVER_ZENOH
        );
        for tr in t.trials.iter().chain(&t.confirmations) {
            let _ = writeln!(
                s,
                "  requested {:>12.0}  achieved {:>12.0}  over {:>5.2} s  lost {:>9}  undelivered to export {}",
                tr.requested_hz, tr.achieved_hz, tr.seconds, tr.lost, tr.undelivered_to_export
            );
        }
    }
}
