//! Each method's figures set against the relay's, for the report's `vs_relay` keys
//! and the relay sentence of the verdict ([`super::verdict`]): the relay chain
//! (copies, no compensation) at the same rate and batch shows what IPC and
//! scheduling cost on this machine now; what a method adds to the relay's median is
//! its own when its kernel's extra time per message explains it, and a tail within a
//! small factor of the relay's tail is the machine's. A tail beyond that factor is
//! split into its stages: when the compensator's own work at p99 stays near the
//! relay's and the message's tail is a wait for a core, the tail is still the
//! machine's (a core taken by another task while messages queued).

use super::ChainSummary;
use crate::pipeline::histograms::{IN_COMPENSATOR, TAGS, TO_COMPENSATOR, TO_MONITOR};

/// A method's p99 latency at most this many times the relay's p99 is read as the
/// machine's (scheduling noise): one stall of a few ms lands in any chain's p99.
pub const MACHINE_P99_FACTOR: f64 = 2.0;

/// Medians this close are the same on this machine, ns (run-to-run spread of an idle
/// chain's p50 at 10⁶ samples/s: about a µs).
pub const P50_NOISE_NS: f64 = 2_000.0;

/// One method's figures set against the relay's.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodShare {
    /// Method name.
    pub method: &'static str,
    /// Kernel time per sample, p50, ns.
    pub kernel_ns_per_sample: f64,
    /// Kernel time of one whole message at p50, µs (per sample × batch): what a
    /// method adds to the latency of every sample of the message.
    pub kernel_us_per_batch: f64,
    /// Latency p50 minus the relay's p50, ns (negative: faster than the relay).
    pub p50_over_relay_ns: Option<i64>,
    /// The kernel's time per message minus the relay's copy's, µs: what the method
    /// should add to the median.
    pub kernel_us_over_relay: Option<f64>,
    /// Latency p99 ÷ the relay's p99.
    pub p99_over_relay: Option<f64>,
    /// The relay's latency p99, µs.
    pub relay_p99_us: Option<f64>,
    /// The tail split into its stages, p99 of each, µs: waiting for the compensator
    /// (raw publish → its receipt), the compensator's own work (receipt → corrected
    /// send: the kernel, the flags, the send) and waiting for the monitor.
    pub stages_p99_us: StagesP99,
    /// The method's latency p99, µs.
    pub p99_us: f64,
    /// The relay's stages' p99s, µs (`None` without a relay).
    pub relay_stages_p99_us: Option<StagesP99>,
}

/// The p99 of each stage of a message's path, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StagesP99 {
    /// Raw publish → compensator receipt.
    pub to_compensator_us: f64,
    /// Compensator receipt → corrected send.
    pub in_compensator_us: f64,
    /// Corrected send → monitor receipt.
    pub to_monitor_us: f64,
}

impl StagesP99 {
    /// The stages' p99s of chain `c`.
    pub fn of(c: &ChainSummary) -> Self {
        let p99_us = |tag: usize| c.percentiles(TAGS[tag]).p99 as f64 / 1e3;
        Self {
            to_compensator_us: p99_us(TO_COMPENSATOR),
            in_compensator_us: p99_us(IN_COMPENSATOR),
            to_monitor_us: p99_us(TO_MONITOR),
        }
    }
}

impl MethodShare {
    /// Whether the method's p99 is within [`MACHINE_P99_FACTOR`] of the relay's.
    pub fn p99_is_machine(&self) -> Option<bool> {
        self.p99_over_relay.map(|r| r <= MACHINE_P99_FACTOR)
    }

    /// The kernel's time per message ÷ the relay's p99: above
    /// [`MACHINE_P99_FACTOR`] − 1 the method's own arithmetic puts its p99 beyond the
    /// factor, whatever the machine does.
    pub fn kernel_over_relay_p99(&self) -> Option<f64> {
        self.relay_p99_us
            .filter(|&p| p > 0.0)
            .map(|p| self.kernel_us_per_batch / p)
    }

    /// How much of the p99's excess over the relay's p99 the compensator's own work
    /// explains: (its work's p99 − the relay's work's p99, at least 0; the p99 excess),
    /// µs. The stages' tails fall on different messages, so this is a share, not a
    /// sum; the rest is waiting for a core (the compensator's or the monitor's).
    /// `None` without a relay or without an excess.
    pub fn own_share_of_excess(&self) -> Option<(f64, f64)> {
        let excess = self.p99_us - self.relay_p99_us?;
        let relay_work = self.relay_stages_p99_us?.in_compensator_us;
        let own = (self.stages_p99_us.in_compensator_us - relay_work).max(0.0);
        (excess > 0.0).then_some((own.min(excess), excess))
    }

    /// The compensator's own work at p99 ÷ the relay's: the part of the tail that is
    /// the method's (the waits are the cores being elsewhere).
    pub fn own_p99_over_relay(&self) -> Option<f64> {
        let relay_work = self.relay_stages_p99_us?.in_compensator_us;
        (relay_work > 0.0).then(|| self.stages_p99_us.in_compensator_us / relay_work)
    }

    /// Whether a tail beyond the relay's is mostly the machine's: the compensator's
    /// own work explains less than half of the excess ([`Self::own_share_of_excess`]);
    /// the rest is the message waiting for a core that ran something else. `None`
    /// without a relay or an excess.
    pub fn tail_is_waiting(&self) -> Option<bool> {
        self.own_share_of_excess()
            .map(|(own, excess)| own < excess / 2.0)
    }

    /// Whether the kernel explains the median's excess over the relay's: they differ
    /// by at most the larger of the kernel's extra time and [`P50_NOISE_NS`]. If not,
    /// the difference is the machine's (a busy core, a backlog), not the method's.
    pub fn p50_explained_by_kernel(&self) -> Option<bool> {
        let excess = self.p50_over_relay_ns? as f64;
        let kernel = self.kernel_us_over_relay? * 1e3;
        Some((excess - kernel).abs() <= kernel.abs().max(P50_NOISE_NS))
    }
}

/// The method's share of chain `c` against the `relay` baseline.
pub fn share(c: &ChainSummary, relay: Option<&ChainSummary>) -> MethodShare {
    let lat = c.latency_ns();
    let base = relay.map(|r| r.latency_ns());
    let per_batch = |c: &ChainSummary| c.kernel_ns_per_sample().0 * c.config.batch as f64 / 1e3;
    MethodShare {
        method: c.config.method.as_str(),
        kernel_ns_per_sample: c.kernel_ns_per_sample().0,
        kernel_us_per_batch: per_batch(c),
        p50_over_relay_ns: base.map(|b| lat.p50 as i64 - b.p50 as i64),
        kernel_us_over_relay: relay.map(|r| per_batch(c) - per_batch(r)),
        p99_over_relay: base
            .filter(|b| b.p99 > 0)
            .map(|b| lat.p99 as f64 / b.p99 as f64),
        relay_p99_us: base.map(|b| b.p99 as f64 / 1e3),
        stages_p99_us: StagesP99::of(c),
        p99_us: lat.p99 as f64 / 1e3,
        relay_stages_p99_us: relay.map(StagesP99::of),
    }
}
