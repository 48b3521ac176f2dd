//! The pipeline half of `mimu bench`: end-to-end latency through the three processes
//! for every method next to the relay chain (same processes, the middle one only
//! copying), and the highest sample rate sustained without loss per batch size.

use crate::progress::Progress;
use hdrhistogram::Histogram;
use mimu::kernel::Method;
use mimu::pipeline::histograms::Percentiles;
use mimu::pipeline::run::{run_chain, ChainConfig, ChainSummary, Cores, RunError};
use mimu::pipeline::Pacing;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Duration;

/// Where and how the chains run.
#[derive(Debug, Clone)]
pub struct PipelinePlan {
    /// The `mimu` binary.
    pub exe: PathBuf,
    /// Prefix of the chains' instance names.
    pub instance: String,
    /// Coefficient file for the compensators.
    pub coeffs_path: PathBuf,
    /// Files of the chains.
    pub out_dir: PathBuf,
    /// Placement of the three roles.
    pub cores: Cores,
    /// Rate of the latency comparison, samples/s.
    pub latency_rate_hz: f64,
    /// Batch of the latency comparison.
    pub latency_batch: usize,
    /// Streaming time of each latency chain.
    pub latency_duration: Duration,
    /// Rounds of the latency comparison (each round runs every chain once).
    pub latency_rounds: usize,
    /// Batch sizes of the throughput search.
    pub throughput_batches: Vec<usize>,
    /// Streaming time of each throughput trial.
    pub throughput_trial: Duration,
    /// Paced trials after the unpaced one, per batch size.
    pub throughput_steps: usize,
    /// Length of each confirmation trial (`None`: no confirmation, `--quick`).
    pub throughput_confirm: Option<Duration>,
}

/// One chain's latency over all rounds.
#[derive(Debug, Clone, Serialize)]
pub struct ChainLatency {
    /// `relay` or a method name.
    pub chain: &'static str,
    /// End-to-end latency over all rounds merged, ns.
    pub latency_ns: Percentiles,
    /// p50 of each round, ns (the spread between runs).
    pub p50_by_round_ns: Vec<u64>,
    /// Compensation time per sample inside the compensator, ns: p50.
    pub kernel_ns_per_sample_p50: f64,
    /// Samples published / received / lost over all rounds.
    pub samples_published: u64,
    /// Corrected samples received.
    pub samples_received: u64,
    /// Samples lost.
    pub samples_lost: u64,
    /// The monitor's wait mode.
    pub monitor_wait: String,
    /// Points of the CDF: (latency ns, fraction at or below).
    #[serde(skip)]
    pub cdf: Vec<(f64, f64)>,
}

/// One trial of the throughput search.
#[derive(Debug, Clone, Serialize)]
pub struct ThroughputTrial {
    /// Requested rate, samples/s (0: unpaced).
    pub requested_hz: f64,
    /// Rate achieved by the publisher, samples/s.
    pub achieved_hz: f64,
    /// Samples published.
    pub published: u64,
    /// Samples lost (sequence gaps at the monitor, plus those never delivered).
    pub lost: u64,
}

impl ThroughputTrial {
    /// Nothing lost, and (paced) the publisher kept at least 97 % of the requested
    /// rate: a publisher that fell behind was sending in catch-up bursts, which is not
    /// the requested stream.
    pub fn passed(&self) -> bool {
        self.lost == 0 && (self.requested_hz <= 0.0 || self.achieved_hz >= 0.97 * self.requested_hz)
    }
}

/// The throughput of one batch size.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    /// Samples per message.
    pub batch: usize,
    /// The headline: the achieved rate of the confirmation trial that held (nothing
    /// lost over its whole length), samples/s; 0 if none held. Without confirmation
    /// (`--quick`) the best short trial's rate, and `confirmed` is false.
    pub sustained_hz: f64,
    /// Samples lost in the trial behind `sustained_hz` (0 unless none held: then the
    /// last confirmation's loss).
    pub lost: u64,
    /// Whether `sustained_hz` held for a whole confirmation trial.
    pub confirmed: bool,
    /// The best short trial's achieved rate, samples/s (where the confirmations start).
    pub search_hz: f64,
    /// Every search trial, in order.
    pub trials: Vec<ThroughputTrial>,
    /// The confirmation trials, in order: at the search's rate, then each 25 % lower
    /// after a failure, at most [`CONFIRM_ATTEMPTS`].
    pub confirmations: Vec<ThroughputTrial>,
}

/// Confirmation trials per batch size before the search gives up.
pub const CONFIRM_ATTEMPTS: usize = 3;

fn chain(plan: &PipelinePlan, name: &str, method: Method) -> ChainConfig {
    let mut cfg = ChainConfig::new(
        &plan.exe,
        &format!("{}-{name}", plan.instance),
        method,
        &plan.coeffs_path,
        &plan.out_dir,
    );
    cfg.cores = plan.cores;
    cfg
}

fn cdf_points(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    (0..=200)
        .map(|i| {
            // Denser towards the tail: q = 1 − 10^(−4 i / 200).
            let q = 1.0 - 10f64.powf(-4.0 * i as f64 / 200.0);
            (h.value_at_quantile(q) as f64, q)
        })
        .chain(std::iter::once((h.max() as f64, 1.0)))
        .collect()
}

/// A chain's latency entry before its first round.
fn empty_latency(chain: &'static str) -> ChainLatency {
    ChainLatency {
        chain,
        latency_ns: Percentiles::default(),
        p50_by_round_ns: Vec::new(),
        kernel_ns_per_sample_p50: 0.0,
        samples_published: 0,
        samples_received: 0,
        samples_lost: 0,
        monitor_wait: String::new(),
        cdf: Vec::new(),
    }
}

/// Latency of the relay and of every compensating method at the plan's rate and batch,
/// the chains interleaved round by round.
pub fn latency(plan: &PipelinePlan, progress: &Progress) -> Result<Vec<ChainLatency>, RunError> {
    let chains: Vec<(&'static str, Method)> = std::iter::once(("relay", Method::Relay))
        .chain(Method::ALL_COMPENSATING.iter().map(|m| (m.as_str(), *m)))
        .collect();
    let mut merged: Vec<Option<Histogram<u64>>> = vec![None; chains.len()];
    let mut out: Vec<ChainLatency> = chains.iter().map(|(name, _)| empty_latency(name)).collect();
    let mut kernel_p50s: Vec<Vec<f64>> = vec![Vec::new(); chains.len()];
    for round in 0..plan.latency_rounds {
        for (i, (name, method)) in chains.iter().enumerate() {
            let mut cfg = chain(plan, &format!("lat-{name}-{round}"), *method);
            cfg.rate_hz = plan.latency_rate_hz;
            cfg.batch = plan.latency_batch;
            cfg.duration = Some(plan.latency_duration);
            let s = run_chain(&cfg)?;
            progress.stage(format_args!(
                "latency round {}/{}, {name}: p50 {} ns, lost {}",
                round + 1,
                plan.latency_rounds,
                s.latency_ns().p50,
                s.samples_lost()
            ));
            let o = &mut out[i];
            o.p50_by_round_ns.push(s.latency_ns().p50);
            o.samples_published += s.samples_published();
            o.samples_received += s.samples_received();
            o.samples_lost += s.samples_lost();
            o.monitor_wait = s.monitor_wait.as_str().to_string();
            kernel_p50s[i].push(s.kernel_ns_per_sample().0);
            if let Some(h) = s.histograms.get("e2e_ns") {
                match &mut merged[i] {
                    Some(m) => m.add(h).map_err(RunError::Histograms)?,
                    slot => *slot = Some(h.clone()),
                }
            }
        }
    }
    for ((o, h), mut k) in out.iter_mut().zip(merged).zip(kernel_p50s) {
        if let Some(h) = h {
            o.latency_ns = Percentiles::of(&h);
            o.cdf = cdf_points(&h);
        }
        k.sort_by(f64::total_cmp);
        o.kernel_ns_per_sample_p50 = k.get(k.len() / 2).copied().unwrap_or(0.0);
    }
    Ok(out)
}

fn trial(
    plan: &PipelinePlan,
    progress: &Progress,
    batch: usize,
    rate_hz: f64,
    label: &str,
    duration: Duration,
) -> Result<ThroughputTrial, RunError> {
    let mut cfg = chain(plan, &format!("tp-{batch}-{label}"), Method::Direct);
    cfg.rate_hz = rate_hz;
    cfg.batch = batch;
    cfg.duration = Some(duration);
    // The monitor counts and times every corrected batch but does not subscribe to the
    // raw stream: at 10^8 samples/s, receiving it too (even to verify one batch in a
    // thousand) takes the share of core 0 the monitor needs next to the publisher
    // (measured here: 70 M samples/s lost 1–2 % with it, nothing without). The
    // output is checked against the f64 reference in the latency chains of the same
    // run, every batch.
    cfg.verify_every = 0;
    // Short batch periods: wake at most every 250 µs and send what fell due (see
    // `Pacing::Burst`); the monitor keeps polling next to the sleeping publisher.
    cfg.pacing = Pacing::Burst;
    let s: ChainSummary = run_chain(&cfg)?;
    let span_ns = s
        .publisher
        .last_publish_ns
        .saturating_sub(s.publisher.first_publish_ns)
        .max(1);
    let lost = s.samples_lost()
        + s.samples_published()
            .saturating_sub(s.samples_received() + s.samples_lost());
    let t = ThroughputTrial {
        requested_hz: rate_hz,
        achieved_hz: s.samples_published() as f64 * 1e9 / span_ns as f64,
        published: s.samples_published(),
        lost,
    };
    progress.stage(format_args!(
        "throughput batch {batch}, trial {label}: requested {:.0}, achieved {:.0} samples/s, lost {}",
        t.requested_hz, t.achieved_hz, t.lost
    ));
    Ok(t)
}

/// The highest rate sustained without loss for each batch size: an unpaced trial
/// first (the publisher as fast as it can); if it lost samples, paced trials halve the
/// rate until one is loss-free, then bisect between it and the lowest lossy rate.
/// A trial passes when nothing is lost and the publisher kept at least 97 % of the
/// requested rate.
pub fn throughput(plan: &PipelinePlan, progress: &Progress) -> Result<Vec<Throughput>, RunError> {
    let mut out = Vec::new();
    for &batch in &plan.throughput_batches {
        let short = plan.throughput_trial;
        let mut trials = vec![trial(plan, progress, batch, 0.0, "0", short)?];
        if trials[0].lost > 0 {
            let (mut good, mut bad) = (None::<f64>, trials[0].achieved_hz);
            for step in 0..plan.throughput_steps {
                let rate = good.map_or(bad / 2.0, |g| (g + bad) / 2.0);
                let t = trial(plan, progress, batch, rate, &(step + 1).to_string(), short)?;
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
            .max_by(|a, b| a.achieved_hz.total_cmp(&b.achieved_hz));
        let (search_hz, search_lost) = best.map_or((0.0, 0), |b| (b.achieved_hz, b.lost));
        // A passing unpaced trial is confirmed unpaced; a paced one at its rate.
        let requested = best.map(|b| b.requested_hz);
        let mut confirmations = Vec::new();
        if let (Some(d), Some(mut rate)) = (plan.throughput_confirm, requested) {
            for attempt in 1..=CONFIRM_ATTEMPTS {
                let label = format!("confirm-{attempt}");
                let t = trial(plan, progress, batch, rate, &label, d)?;
                let (passed, achieved) = (t.passed(), t.achieved_hz);
                confirmations.push(t);
                if passed {
                    break;
                }
                rate = 0.75 * if rate > 0.0 { rate } else { achieved };
            }
        }
        let confirming = plan.throughput_confirm.is_some();
        let (sustained_hz, lost, confirmed) =
            headline(confirming, search_hz, search_lost, &confirmations);
        out.push(Throughput {
            batch,
            sustained_hz,
            lost,
            confirmed,
            search_hz,
            trials,
            confirmations,
        });
    }
    Ok(out)
}

/// The headline rate, its loss and whether it was confirmed: the confirmation that
/// held, never a shorter trial's rate — unless no confirmation was asked for.
fn headline(
    confirming: bool,
    search_hz: f64,
    search_lost: u64,
    confirmations: &[ThroughputTrial],
) -> (f64, u64, bool) {
    if !confirming {
        return (search_hz, search_lost, false);
    }
    match confirmations.iter().find(|t| t.passed()) {
        Some(held) => (held.achieved_hz, 0, true),
        None => (0.0, confirmations.last().map_or(0, |t| t.lost), false),
    }
}

/// The default placement's description for the report.
pub fn describe_cores(cores: &Cores) -> String {
    let c = |x: Option<usize>| x.map_or("unpinned".to_string(), |c| format!("core {c}"));
    format!(
        "publisher {}, compensator {}, monitor {}",
        c(cores.publisher),
        c(cores.compensator),
        c(cores.monitor)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(requested_hz: f64, achieved_hz: f64, lost: u64) -> ThroughputTrial {
        ThroughputTrial {
            requested_hz,
            achieved_hz,
            published: 1000,
            lost,
        }
    }

    #[test]
    fn the_headline_is_the_rate_that_held_a_whole_confirmation() {
        // The short trial found 1.7e8, its 10 s confirmation lost, the next held.
        let c = [t(1.7e8, 1.7e8, 2_882_560), t(1.275e8, 1.27e8, 0)];
        assert_eq!(headline(true, 1.7e8, 0, &c), (1.27e8, 0, true));
        // None held: no headline rate, the last loss shown.
        assert_eq!(headline(true, 1.7e8, 0, &c[..1]), (0.0, 2_882_560, false));
        // A quick run confirms nothing: the search's rate, marked unconfirmed.
        assert_eq!(headline(false, 1.7e8, 0, &[]), (1.7e8, 0, false));
    }

    #[test]
    fn a_trial_passes_without_loss_at_the_requested_rate_only() {
        assert!(t(1e6, 0.99e6, 0).passed());
        assert!(!t(1e6, 0.99e6, 1).passed());
        // Fell behind: catch-up bursts, not the requested stream.
        assert!(!t(3.8e6, 2.5e6, 0).passed());
        // Unpaced: as fast as it went.
        assert!(t(0.0, 7e6, 0).passed());
    }
}
