//! Which differences between the methods are the method's and which the machine's,
//! computed from a run's figures: the relay chain (copies, no compensation) at the
//! same rate and batch shows what IPC and scheduling cost on this machine now; what a
//! method adds to the relay's median is its own when its kernel's extra time per
//! message explains it, and a tail within a small factor of the relay's tail is the
//! machine's.

use super::{ChainSummary, RunOutcome};
use std::fmt::Write;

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
}

impl MethodShare {
    /// Whether the method's p99 is within [`MACHINE_P99_FACTOR`] of the relay's.
    pub fn p99_is_machine(&self) -> Option<bool> {
        self.p99_over_relay.map(|r| r <= MACHINE_P99_FACTOR)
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
    }
}

fn us(ns: f64) -> String {
    format!("{:.1} µs", ns / 1e3)
}

/// The one-line reading of a run: the kernels' ratio (cheapest to dearest), each
/// method's median over the relay's next to its kernel time per message, and whether
/// the tails differ by more than the machine's noise.
pub fn reading(outcome: &RunOutcome) -> String {
    let relay = outcome.baseline.as_ref();
    let shares: Vec<MethodShare> = outcome.chains.iter().map(|c| share(c, relay)).collect();
    let mut out = String::from("reading: ");
    let by_kernel = |a: &&MethodShare, b: &&MethodShare| {
        a.kernel_ns_per_sample.total_cmp(&b.kernel_ns_per_sample)
    };
    let (Some(cheap), Some(dear)) = (
        shares.iter().min_by(by_kernel),
        shares.iter().max_by(by_kernel),
    ) else {
        out.push_str("no chain ran");
        return out;
    };
    let _ = write!(
        out,
        "kernel {} {:.2} ns/sample",
        cheap.method, cheap.kernel_ns_per_sample
    );
    if dear.method != cheap.method {
        let ratio = match cheap.kernel_ns_per_sample > 0.0 {
            true => format!(
                "×{:.1}",
                dear.kernel_ns_per_sample / cheap.kernel_ns_per_sample
            ),
            false => "×?".into(),
        };
        let _ = write!(
            out,
            " vs {} {:.2} ns/sample ({ratio}; {:.2} vs {:.2} µs per message)",
            dear.method,
            dear.kernel_ns_per_sample,
            cheap.kernel_us_per_batch,
            dear.kernel_us_per_batch
        );
    }
    let Some(relay) = relay else {
        out.push_str("; no relay baseline, so no telling the method's share from the machine's");
        return out;
    };
    let signed = |ns: f64| format!("{}{}", if ns >= 0.0 { "+" } else { "" }, us(ns));
    let over: Vec<String> = shares
        .iter()
        .filter_map(|s| {
            let d = s.p50_over_relay_ns? as f64;
            let k = s.kernel_us_over_relay? * 1e3;
            Some(format!("{} {} (kernel {})", s.method, signed(d), signed(k)))
        })
        .collect();
    let unexplained: Vec<&str> = shares
        .iter()
        .filter(|s| s.p50_explained_by_kernel() == Some(false))
        .map(|s| s.method)
        .collect();
    let _ = write!(out, "; latency p50 over the relay's: {}: ", over.join(", "));
    if unexplained.is_empty() {
        out.push_str("the kernel's, the method's");
    } else {
        let _ = write!(
            out,
            "not the kernel's for {}: the machine's (busy; rerun it idle)",
            unexplained.join(", ")
        );
    }
    let p99s: Vec<u64> = outcome.chains.iter().map(|c| c.latency_ns().p99).collect();
    let spread = p99s.iter().max().unwrap_or(&0) - p99s.iter().min().unwrap_or(&0);
    let relay_p99 = relay.latency_ns().p99;
    let beyond: Vec<String> = shares
        .iter()
        .filter(|s| s.p99_is_machine() == Some(false))
        .map(|s| format!("{} ×{:.1}", s.method, s.p99_over_relay.unwrap_or(0.0)))
        .collect();
    let _ = write!(
        out,
        "; p99 spread across methods {} vs relay p99 {}: ",
        us(spread as f64),
        us(relay_p99 as f64)
    );
    if beyond.is_empty() {
        let _ = write!(
            out,
            "machine (every method within ×{MACHINE_P99_FACTOR} of the relay)"
        );
    } else {
        let _ = write!(
            out,
            "beyond the machine's ×{MACHINE_P99_FACTOR} for {} (the method's, or a stall: rerun to tell)",
            beyond.join(", ")
        );
    }
    out
}
