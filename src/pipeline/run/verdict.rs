//! The run's headline: every method's kernel cost paired against the others on the
//! same messages (the compensators' [`PairedTimes`], pooled over the chains), the
//! median paired ratio with a 95 % interval, each method's accuracy against the f64
//! reference beside it, and the verdict as one sentence computed from them.
//!
//! The interval is the distribution-free one for a median from order statistics:
//! with `n` ratios sorted, ranks `⌊(n − 1.96 √n) / 2⌋` and `⌈1 + (n + 1.96 √n) / 2⌉`
//! (the binomial's normal approximation; 1-based). It assumes the messages'
//! ratios independent; neighbouring messages share a temperature run length, so
//! the run-to-run spread (README) is the honest check of its width.
//!
//! The machine's share: the compensators' idle-loop gaps ([`GapCounts`]). When more
//! than [`DISTURBED_SHARE`] of the compensator's idle time went to other tasks, or any
//! chain lost samples (a backlog, when the compensator has no idle time to measure),
//! the verdict says the machine was too busy instead of ranking.

use super::{ChainSummary, RunOutcome};
use crate::kernel::Method;
use crate::pipeline::paired::{GapCounts, PairedTimes};
use std::fmt::Write;

/// Share of the compensator core's idle time lost in gaps above which the machine is
/// too disturbed for a ranking (a quiet 2-core VM loses well under 0.5 %; a second
/// pipeline or a build on the same core, tens of %).
pub const DISTURBED_SHARE: f64 = 0.02;

/// A method is exact when both its largest errors are within this factor of the
/// median method's (f32 rounding in different orders differs by a few ×; the
/// textbook inverse, in f64, is a few × better still; caching the inverse over a
/// temperature quantum costs 10–20×).
pub const EXACT_FACTOR: f64 = 4.0;

/// A median with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MedianCi {
    /// The median.
    pub median: f64,
    /// Lower end of the 95 % interval.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// How many values.
    pub n: usize,
}

impl MedianCi {
    /// Whether the interval includes 1 (no measurable difference of a ratio).
    pub fn includes_one(&self) -> bool {
        self.lo <= 1.0 && 1.0 <= self.hi
    }
}

/// The median of `values` and its order-statistics 95 % interval (`None` for fewer
/// than 10 values or any NaN).
pub fn median_ci(mut values: Vec<f64>) -> Option<MedianCi> {
    let n = values.len();
    if n < 10 || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let half = 1.96 * (n as f64).sqrt();
    let lo = (((n as f64 - half) / 2.0).floor() as usize).clamp(1, n);
    let hi = ((1.0 + (n as f64 + half) / 2.0).ceil() as usize).clamp(1, n);
    let median = match n % 2 {
        1 => values[n / 2],
        _ => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    };
    Some(MedianCi {
        median,
        lo: values[lo - 1],
        hi: values[hi - 1],
        n,
    })
}

/// Per-message ratios `method ÷ base` over all chains' paired times.
pub fn paired_ratios(times: &[&PairedTimes], method: Method, base: Method) -> Vec<f64> {
    let mut out = Vec::new();
    for t in times {
        let col = |m: Method| t.methods.iter().position(|s| s == m.as_str());
        let (Some(m), Some(b)) = (col(method), col(base)) else {
            continue;
        };
        for (&x, &y) in t.ns[m].iter().zip(&t.ns[b]) {
            if y > 0 {
                out.push(x as f64 / y as f64);
            }
        }
    }
    out
}

/// The paired times of every chain of a run.
pub fn all_times(outcome: &RunOutcome) -> Vec<&PairedTimes> {
    chains(outcome)
        .filter_map(|c| c.compensator.paired.as_ref())
        .collect()
}

fn chains(outcome: &RunOutcome) -> impl Iterator<Item = &ChainSummary> {
    outcome.chains.iter().chain(&outcome.baseline)
}

/// Median paired kernel time per sample of `method`, ns, over all chains.
pub fn paired_ns_per_sample(times: &[&PairedTimes], method: Method) -> Option<f64> {
    let mut per_sample = Vec::new();
    for t in times {
        let Some(m) = t.methods.iter().position(|s| s == method.as_str()) else {
            continue;
        };
        // The mean message size of the chain (all full but the last).
        let size = t.samples as f64 / t.ns[m].len().max(1) as f64;
        per_sample.extend(t.ns[m].iter().map(|&v| v as f64 / size.max(1.0)));
    }
    median_ci(per_sample).map(|m| m.median)
}

/// One method's cost and accuracy.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodPoint {
    /// The method.
    pub method: Method,
    /// Paired kernel cost ÷ `direct`'s on the same messages.
    pub vs_direct: Option<MedianCi>,
    /// Median paired kernel time per sample, ns.
    pub ns_per_sample: Option<f64>,
    /// Largest |error| against the f64 reference of its own chain: (gyro rad/s,
    /// accel m/s²); `None` when the method had no chain of its own.
    pub max_error: Option<(f64, f64)>,
}

/// Every compensating method's point (relay excluded: its output is raw units).
pub fn points(outcome: &RunOutcome) -> Vec<MethodPoint> {
    let times = all_times(outcome);
    Method::ALL
        .into_iter()
        .filter(|&m| m != Method::Relay)
        .filter(|&m| {
            times
                .iter()
                .any(|t| t.methods.iter().any(|s| s == m.as_str()))
        })
        .map(|m| MethodPoint {
            method: m,
            vs_direct: median_ci(paired_ratios(&times, m, Method::Direct)),
            ns_per_sample: paired_ns_per_sample(&times, m),
            max_error: outcome
                .chains
                .iter()
                .find(|c| c.config.method == m && c.monitor.verified_samples > 0)
                .map(|c| {
                    let e = c.monitor.max_abs_error_vs_reference;
                    (e.gyro_rad_s, e.accel_m_s2)
                }),
        })
        .collect()
}

/// The compensators' idle-loop gaps summed over the run's chains.
pub fn machine_gaps(outcome: &RunOutcome) -> Option<GapCounts> {
    let mut sum: Option<GapCounts> = None;
    for g in chains(outcome).filter_map(|c| c.compensator.idle_gaps.as_ref()) {
        let s = sum.get_or_insert_with(GapCounts::default);
        s.gaps += g.gaps;
        s.gap_ns += g.gap_ns;
        s.max_gap_ns = s.max_gap_ns.max(g.max_gap_ns);
        s.observed_ns += g.observed_ns;
    }
    sum
}

/// A ratio and its interval as the verdict says it.
pub fn ratio_text(r: &MedianCi) -> String {
    let digits = if r.median >= 10.0 { 0 } else { 2 };
    format!(
        "{:.digits$}× ({:.digits$}–{:.digits$})",
        r.median, r.lo, r.hi
    )
}

/// The exact methods of `points`: those with both largest errors within
/// [`EXACT_FACTOR`] of the median method's.
fn exact(points: &[MethodPoint]) -> Vec<&MethodPoint> {
    let errs: Vec<(f64, f64)> = points.iter().filter_map(|p| p.max_error).collect();
    let median = |f: fn(&(f64, f64)) -> f64| plain_median(errs.iter().map(f).collect());
    let (mid_g, mid_a) = (median(|e| e.0), median(|e| e.1));
    points
        .iter()
        .filter(|p| {
            p.max_error
                .is_some_and(|(g, a)| g <= EXACT_FACTOR * mid_g && a <= EXACT_FACTOR * mid_a)
        })
        .collect()
}

/// The median of a few values (NaN for none).
fn plain_median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The verdict: the cheapest exact method and by what paired factor each other
/// costs more (or "no measurable difference"), what an inexact method saves and
/// loses; or that the machine was too busy to tell.
pub fn verdict(outcome: &RunOutcome) -> String {
    // A backlog leaves the compensator no idle pass to measure; loss says it instead.
    let lost: u64 = chains(outcome).map(|c| c.samples_lost()).sum();
    if lost > 0 {
        return format!(
            "verdict: the machine was too busy to tell: {lost} samples lost (a role fell \
             behind); the paired ratios are shown, not ranked"
        );
    }
    if let Some(share) = machine_gaps(outcome).and_then(|g| g.share()) {
        if share > DISTURBED_SHARE {
            return format!(
                "verdict: the machine was too busy to tell: the compensator's core lost \
                 {:.1} % of its idle time to other tasks (gaps > 50 µs; the rule: above \
                 {:.0} %); the paired ratios are shown, not ranked",
                100.0 * share,
                100.0 * DISTURBED_SHARE
            );
        }
    }
    let points = points(outcome);
    let times = all_times(outcome);
    let exact = exact(&points);
    let Some(best) = exact
        .iter()
        .filter(|p| p.ns_per_sample.is_some())
        .min_by(|a, b| {
            a.ns_per_sample
                .unwrap()
                .total_cmp(&b.ns_per_sample.unwrap())
        })
    else {
        return "verdict: no method was both timed and checked against the reference".into();
    };
    let mut out = format!("verdict: {} is the cheapest exact method", best.method);
    let mut others = Vec::new();
    for p in points.iter().filter(|p| p.method != best.method) {
        let Some(r) = median_ci(paired_ratios(&times, p.method, best.method)) else {
            continue;
        };
        let is_exact = exact.iter().any(|e| e.method == p.method);
        let cost = match r.includes_one() {
            true => format!("no measurable difference in cost ({})", ratio_text(&r)),
            false => format!("costs {}", ratio_text(&r)),
        };
        let text = match (is_exact, p.max_error, best.max_error) {
            (false, Some((g, a)), Some((bg, ba))) => format!(
                "{} {cost} and errs {:.0}× as much (gyro {g:.1e} vs {bg:.1e} rad/s, accel \
                 {a:.1e} vs {ba:.1e} m/s²)",
                p.method,
                (g / bg.max(f64::MIN_POSITIVE)).max(a / ba.max(f64::MIN_POSITIVE))
            ),
            _ => format!("{} {cost}", p.method),
        };
        others.push(text);
    }
    if !others.is_empty() {
        let _ = write!(
            out,
            "; paired on the same messages, against it: {}",
            others.join("; ")
        );
    }
    out
}
