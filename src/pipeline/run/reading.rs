//! Which differences between the methods are the method's and which the machine's,
//! computed from a run's figures: the relay chain (copies, no compensation) at the
//! same rate and batch shows what IPC and scheduling cost on this machine now; what a
//! method adds to the relay's median is its own, and a tail within a small factor of
//! the relay's tail is the machine's.

use super::{ChainSummary, RunOutcome};
use std::fmt::Write;

/// A method's p99 latency at most this many times the relay's p99 is read as the
/// machine's (scheduling noise): one stall of a few ms lands in any chain's p99.
pub const MACHINE_P99_FACTOR: f64 = 2.0;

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
    /// Latency p99 ÷ the relay's p99.
    pub p99_over_relay: Option<f64>,
}

impl MethodShare {
    /// Whether the method's p99 is within [`MACHINE_P99_FACTOR`] of the relay's.
    pub fn p99_is_machine(&self) -> Option<bool> {
        self.p99_over_relay.map(|r| r <= MACHINE_P99_FACTOR)
    }
}

/// The method's share of chain `c` against the `relay` baseline.
pub fn share(c: &ChainSummary, relay: Option<&ChainSummary>) -> MethodShare {
    let k50 = c.kernel_ns_per_sample().0;
    let lat = c.latency_ns();
    let base = relay.map(|r| r.latency_ns());
    MethodShare {
        method: c.config.method.as_str(),
        kernel_ns_per_sample: k50,
        kernel_us_per_batch: k50 * c.config.batch as f64 / 1e3,
        p50_over_relay_ns: base.map(|b| lat.p50 as i64 - b.p50 as i64),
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
    let over: Vec<String> = shares
        .iter()
        .filter_map(|s| {
            let d = s.p50_over_relay_ns? as f64;
            Some(format!(
                "{} {}{}",
                s.method,
                if d >= 0.0 { "+" } else { "" },
                us(d)
            ))
        })
        .collect();
    let _ = write!(
        out,
        "; latency p50 over the relay's: {} (the method's)",
        over.join(", ")
    );
    let fastest_p50 = outcome
        .chains
        .iter()
        .map(|c| c.latency_ns().p50)
        .min()
        .unwrap_or(0);
    if relay.latency_ns().p50 as f64 > MACHINE_P99_FACTOR * fastest_p50 as f64 {
        // The relay does less than any method: a median above theirs is a busy machine.
        let _ = write!(
            out,
            " — but the relay's p50 is over ×{MACHINE_P99_FACTOR} a method's: the machine was \
             busy, rerun it idle"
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
