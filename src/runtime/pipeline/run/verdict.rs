//! The run's headline: every method's kernel cost paired against the others on the
//! same messages (the compensators' [`PairedTimes`], pooled over the chains), the
//! median paired ratio with a 95 % interval, each method's accuracy against the f64
//! reference beside it, and the verdict as one sentence computed from them.
//!
//! The interval is a block bootstrap ([`paired_ci`]): the blocks are the chains'
//! rounds (each a fresh start of a compensator: its messages share a placement of
//! the shared memory, a process start and the machine's state then, so neighbouring
//! messages are not independent, and the spread between rounds is the one that
//! matters); [`BOOTSTRAP_RESAMPLES`] resamples of the blocks with replacement, from
//! a fixed seed, the pooled median of each, and the 2.5 % and 97.5 % quantiles of
//! those medians. With fewer than [`MIN_BLOCKS`] turns in all, each turn's messages
//! are cut into blocks of [`BLOCK_MESSAGES`] consecutive ones instead. [`median_ci`] (messages
//! taken as independent) is kept for other uses.
//!
//! The machine's share ([`too_busy`]): the idle-loop gaps of every busy-polling role
//! ([`GapCounts`]: the compensator's core and the monitor's, which in the default
//! placement is the publisher's too), the publisher's late batches when it has a
//! core of its own, and the loss. When more than [`DISTURBED_SHARE`] of a probed
//! core's idle time went to other tasks, a spinning role never found itself idle (a
//! backlog), more than [`DISTURBED_SHARE`] of an unprobed publisher's batches were
//! late, or any chain lost samples, the verdict says the machine was too busy
//! instead of ranking.

use super::reading::{self, MACHINE_P99_FACTOR};
use super::{ChainSummary, RunOutcome};
use crate::kernel::Method;
use crate::pipeline::paired::{GapCounts, PairedTimes};
use std::fmt::Write;

/// Bootstrap resamples of [`paired_ci`].
pub const BOOTSTRAP_RESAMPLES: usize = 1000;

/// Seed of the bootstrap's block draws (fixed: the same figures give the same
/// interval).
pub const BOOTSTRAP_SEED: u64 = 1;

/// Messages per block when a run has fewer than [`MIN_BLOCKS`] turns.
pub const BLOCK_MESSAGES: usize = 64;

/// Fewest turns (chain-rounds) used as the bootstrap's blocks: with fewer, resampling
/// them cannot show their spread (four blocks give a handful of distinct pooled
/// medians), and runs of [`BLOCK_MESSAGES`] messages within each turn are the blocks.
pub const MIN_BLOCKS: usize = 8;

/// Share of a probed core's idle time lost in gaps (or of an unprobed publisher's
/// batches sent late) above which the machine is too disturbed for a ranking (a quiet 2-core VM loses well under 0.5 %; a second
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
    /// Blocks of the bootstrap (0: the order-statistics interval of [`median_ci`],
    /// values taken as independent).
    pub blocks: usize,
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
        blocks: 0,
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

/// The paired times of every round of every chain: the bootstrap's blocks (a chain
/// without rounds is one block).
pub fn all_blocks(outcome: &RunOutcome) -> Vec<&PairedTimes> {
    chains(outcome)
        .flat_map(|c| {
            let rounds: Vec<&PairedTimes> =
                c.rounds.iter().filter_map(|r| r.paired.as_ref()).collect();
            match rounds.is_empty() {
                true => c.compensator.paired.iter().collect(),
                false => rounds,
            }
        })
        .collect()
}

/// The median paired ratio `method ÷ base` over `blocks` with its block-bootstrap
/// 95 % interval (module doc); `None` for fewer than 10 ratios or any NaN.
pub fn paired_ci(blocks: &[&PairedTimes], method: Method, base: Method) -> Option<MedianCi> {
    let mut groups: Vec<Vec<f64>> = blocks
        .iter()
        .map(|t| paired_ratios(&[t], method, base))
        .filter(|g| !g.is_empty())
        .collect();
    if groups.len() < MIN_BLOCKS {
        groups = groups
            .iter()
            .flat_map(|g| g.chunks(BLOCK_MESSAGES).map(<[f64]>::to_vec))
            .collect();
    }
    let pooled = median_ci(groups.concat())?;
    let (lo, hi) = bootstrap_interval(&mut groups)?;
    Some(MedianCi {
        lo: lo.min(pooled.median),
        hi: hi.max(pooled.median),
        blocks: groups.len(),
        ..pooled
    })
}

/// The 2.5 % and 97.5 % quantiles of the pooled medians of resampled `groups`
/// (sorted in place); `None` for fewer than two groups.
fn bootstrap_interval(groups: &mut [Vec<f64>]) -> Option<(f64, f64)> {
    if groups.len() < 2 {
        return None;
    }
    groups.iter_mut().for_each(|g| g.sort_by(f64::total_cmp));
    let mut all: Vec<f64> = groups.concat();
    all.sort_by(f64::total_cmp);
    let mut rng = SplitMix(BOOTSTRAP_SEED);
    let mut weights = vec![0usize; groups.len()];
    let mut medians: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            weights.iter_mut().for_each(|w| *w = 0);
            for _ in 0..groups.len() {
                weights[rng.below(groups.len())] += 1;
            }
            weighted_median(groups, &weights, &all)
        })
        .collect();
    medians.sort_by(f64::total_cmp);
    let at = |q: f64| medians[(q * (medians.len() - 1) as f64).round() as usize];
    Some((at(0.025), at(0.975)))
}

/// The lower median of the multiset holding each sorted `groups[i]` `weights[i]`
/// times: the smallest value of `all` (every value, sorted) with at least half the
/// weighted count at or below it (a binary search, no copy).
fn weighted_median(groups: &[Vec<f64>], weights: &[usize], all: &[f64]) -> f64 {
    let total: usize = groups.iter().zip(weights).map(|(g, w)| g.len() * w).sum();
    let half = total.div_ceil(2);
    let at_most = |v: f64| -> usize {
        groups
            .iter()
            .zip(weights)
            .filter(|(_, &w)| w > 0)
            .map(|(g, w)| g.partition_point(|&x| x <= v) * w)
            .sum()
    };
    let i = all.partition_point(|&v| at_most(v) < half);
    all[i.min(all.len() - 1)]
}

/// SplitMix64: a small, fixed-seed generator for the bootstrap's draws.
struct SplitMix(u64);

impl SplitMix {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z as u128 * n as u128) >> 64) as usize
    }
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
    let blocks = all_blocks(outcome);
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
            vs_direct: paired_ci(&blocks, m, Method::Direct),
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
    role_gaps(outcome, |c| c.compensator.idle_gaps.as_ref())
}

/// The monitors' idle-loop gaps summed over the run's chains (the publisher's core
/// too in the default placement).
pub fn monitor_gaps(outcome: &RunOutcome) -> Option<GapCounts> {
    role_gaps(outcome, |c| c.monitor.idle_gaps.as_ref())
}

fn role_gaps(
    outcome: &RunOutcome,
    gaps: impl Fn(&ChainSummary) -> Option<&GapCounts>,
) -> Option<GapCounts> {
    chains(outcome)
        .filter_map(gaps)
        .fold(None, |sum, g| super::rounds::merge_gaps(sum, Some(g)))
}

/// Why the machine was too busy for a ranking (module doc), or `None`.
pub fn too_busy(outcome: &RunOutcome) -> Option<String> {
    // A backlog leaves a role no idle pass to measure; loss says it instead.
    let lost: u64 = chains(outcome).map(|c| c.samples_lost()).sum();
    if lost > 0 {
        return Some(format!("{lost} samples lost (a role fell behind)"));
    }
    let probes = [
        ("compensator's", machine_gaps(outcome)),
        ("monitor's", monitor_gaps(outcome)),
    ];
    probes_disturbed(&probes).or_else(|| publisher_late(outcome))
}

/// Why one turn (a chain's round, before merging) was disturbed by the machine, by its
/// probes alone ([`DISTURBED_SHARE`] of a probed core's idle time, or a role never
/// idle), or `None`. A turn that lost samples is not "disturbed": its loss is kept
/// and counted, and [`too_busy`] says so.
pub fn turn_disturbed(turn: &ChainSummary) -> Option<String> {
    if turn.samples_lost() > 0 {
        return None;
    }
    let probes = [
        ("compensator's", turn.compensator.idle_gaps.clone()),
        ("monitor's", turn.monitor.idle_gaps.clone()),
    ];
    probes_disturbed(&probes)
}

/// The first probe that shows a disturbed core, said as the verdict says it.
fn probes_disturbed(probes: &[(&str, Option<GapCounts>)]) -> Option<String> {
    probes.iter().find_map(|(role, gaps)| {
        let g = gaps.as_ref()?;
        match g.share() {
            None => Some(format!(
                "the {role} busy-poll never found itself idle (a backlog)"
            )),
            Some(share) if share > DISTURBED_SHARE => Some(format!(
                "the {role} core lost {:.1} % of its idle time to other tasks (gaps > 50 \
                 µs, the longest {:.1} ms; the rule: above {:.0} % on any probed core)",
                100.0 * share,
                g.max_gap_ns as f64 / 1e6,
                100.0 * DISTURBED_SHARE
            )),
            Some(_) => None,
        }
    })
}

/// The publisher's late batches, when no probe watches its core (a core of its own):
/// too many say its core was busy.
fn publisher_late(outcome: &RunOutcome) -> Option<String> {
    let unprobed = |c: &&ChainSummary| {
        c.config.cores.publisher != c.config.cores.monitor || c.monitor.idle_gaps.is_none()
    };
    let (late, sent) = chains(outcome).filter(unprobed).fold((0, 0), |(l, s), c| {
        (
            l + c.publisher.late_batches,
            s + c.publisher.messages_published,
        )
    });
    (sent > 0 && late as f64 > DISTURBED_SHARE * sent as f64).then(|| {
        format!(
            "the publisher sent {late} of {sent} batches late (its core is not probed; the \
             rule: above {:.0} %)",
            100.0 * DISTURBED_SHARE
        )
    })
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
/// loses, and how the medians and tails compare with the relay's; or that the
/// machine was too busy to tell.
pub fn verdict(outcome: &RunOutcome) -> String {
    let no_relay = match outcome.baseline {
        None => {
            ". No relay baseline: no telling the method's share of the latency from the machine's"
        }
        Some(_) => "",
    };
    if let Some(why) = too_busy(outcome) {
        return format!(
            "verdict: the machine was too busy to tell: {why}; the paired ratios are \
             shown, not ranked{no_relay}{}",
            repeated_text(outcome)
        );
    }
    let mut out = ranking(outcome);
    if let Some(relay) = relay_sentence(outcome) {
        let _ = write!(out, ". {relay}");
    }
    out.push_str(no_relay);
    out.push_str(&repeated_text(outcome));
    out
}

/// The turns run again because their probes found the machine in them
/// ([`super::RepeatedTurn`]), as a closing sentence ("" for none).
fn repeated_text(outcome: &RunOutcome) -> String {
    if outcome.repeated.is_empty() {
        return String::new();
    }
    let turns: Vec<String> = outcome
        .repeated
        .iter()
        .map(|r| format!("{} round {} ({})", r.method, r.round + 1, r.why))
        .collect();
    format!(
        ". Run again, their figures left out, as their probes found the machine in them: {}",
        turns.join("; ")
    )
}

/// The ranking sentence of [`verdict`].
fn ranking(outcome: &RunOutcome) -> String {
    let points = points(outcome);
    let blocks = all_blocks(outcome);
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
        let Some(r) = paired_ci(&blocks, p.method, best.method) else {
            continue;
        };
        let is_exact = exact.iter().any(|e| e.method == p.method);
        others.push(other_text(p, best, &r, is_exact));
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

/// One other method against the cheapest exact one `best`, `r` its paired ratio.
fn other_text(p: &MethodPoint, best: &MethodPoint, r: &MedianCi, is_exact: bool) -> String {
    let cost = match (r.includes_one(), r.median < 1.0) {
        (true, _) => format!("no measurable difference in cost ({})", ratio_text(r)),
        (false, true) => format!(
            "saves {:.0} % ({})",
            100.0 * (1.0 - r.median),
            ratio_text(r)
        ),
        (false, false) => format!("costs {}", ratio_text(r)),
    };
    match (is_exact, p.max_error, best.max_error) {
        (false, Some((g, a)), Some((bg, ba))) => format!(
            "{} {cost} and errs {:.0}× as much (gyro {g:.1e} vs {bg:.1e} rad/s, accel \
             {a:.1e} vs {ba:.1e} m/s²)",
            p.method,
            (g / bg.max(f64::MIN_POSITIVE)).max(a / ba.max(f64::MIN_POSITIVE))
        ),
        _ => format!("{} {cost}", p.method),
    }
}

/// Expected excess of a method's latency p50 over the relay's beyond its kernel
/// time per message, ns (the end-to-end figures' resolution on an idle machine).
pub const P50_SLACK_NS: f64 = 1_000.0;

/// The relay sentence of [`verdict`]: whether direct's p50 is at or above the
/// relay's and exceeds it by at most its kernel time per message plus
/// [`P50_SLACK_NS`] (computing and copying cannot beat copying; what it adds is its
/// kernel), and which methods' p99s are beyond [`MACHINE_P99_FACTOR`] × the relay's.
fn relay_sentence(outcome: &RunOutcome) -> Option<String> {
    let relay = outcome.baseline.as_ref()?;
    let direct = outcome
        .chains
        .iter()
        .find(|c| c.config.method == Method::Direct)?;
    let share = reading::share(direct, Some(relay));
    let over = share.p50_over_relay_ns? as f64;
    let bound = share.kernel_us_per_batch * 1e3 + P50_SLACK_NS;
    let mut out = format!(
        "Latency p50: direct {:+.1} µs over the relay (its kernel {:.1} µs a message)",
        over / 1e3,
        share.kernel_us_per_batch
    );
    out.push_str(match (over >= 0.0, over <= bound) {
        (true, true) => ", as expected",
        (false, _) => {
            ": below the relay, which computing cannot be: the end-to-end medians \
             differ by the machine's drift here, trust the paired ratios"
        }
        (true, false) => {
            ": more than its kernel + 1 µs explains: the machine's share, trust the \
             paired ratios"
        }
    });
    let beyond: Vec<String> = outcome
        .chains
        .iter()
        .map(|c| reading::share(c, Some(relay)))
        .filter(|s| s.p99_is_machine() == Some(false))
        .map(|s| beyond_text(&s))
        .collect();
    match beyond.is_empty() {
        true => {
            let _ = write!(
                out,
                "; every p99 within ×{MACHINE_P99_FACTOR} of the relay's"
            );
        }
        false => {
            let _ = write!(
                out,
                "; p99 beyond ×{MACHINE_P99_FACTOR} the relay's: {}",
                beyond.join(", ")
            );
        }
    }
    Some(out)
}

/// A method whose p99 is beyond [`MACHINE_P99_FACTOR`] × the relay's, and whose tail
/// it is: how many µs of the excess over the relay's p99 the compensator's own work
/// explains ([`reading::MethodShare::own_share_of_excess`]) — mostly the machine's
/// when that is less than half, the rest being the message's wait for a core — and,
/// when its kernel alone takes longer per message than the bound allows, so (the
/// textbook inverse's 1024-sample message costs it ~80 µs: its tail is its arithmetic).
fn beyond_text(s: &reading::MethodShare) -> String {
    let mut text = format!("{} ×{:.1}", s.method, s.p99_over_relay.unwrap_or(0.0));
    let mut why = Vec::new();
    if let Some((own, excess)) = s.own_share_of_excess() {
        let whose = match own < excess / 2.0 {
            true => "mostly waiting for a core: the machine's",
            false => "mostly its own work",
        };
        why.push(format!(
            "its own work {own:.0} µs of the {excess:.0} µs excess, {whose}"
        ));
    }
    if let Some(k) = s
        .kernel_over_relay_p99()
        .filter(|&k| k > MACHINE_P99_FACTOR - 1.0)
    {
        why.push(format!(
            "its kernel alone {:.0} µs a message, ×{k:.1} the relay's p99",
            s.kernel_us_per_batch
        ));
    }
    if !why.is_empty() {
        let _ = write!(text, " ({})", why.join("; "));
    }
    text
}
