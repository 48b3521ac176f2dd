//! Interleaved rounds: `mimu run` streams every chain (each method and the relay) in
//! turn, in short rounds, the order rotated by one from round to round, so that a
//! drift of the machine over the run is spread over every method instead of landing
//! on whichever chain streamed while it lasted. Each round of a chain is a fresh
//! start of its three processes on the same seeded input (sequence numbers from 0,
//! its own end marker), so its loss accounting is whole by itself; the rounds of one
//! method are then merged into one [`ChainSummary`]: histograms added, counters
//! summed, maxima kept, and each round's own figures ([`RoundSummary`]) kept beside
//! them for the spread.

use super::chain::ChainSummary;
use crate::pipeline::paired::{GapCounts, PairedTimes};
use crate::pipeline::stream_check::StreamFaultCounts;
use crate::pipeline::summary::{CompensatorSummary, MonitorSummary, PublisherSummary};
use serde::Serialize;

/// The chains of round `round`, by index into the plan of `chains`: the plan rotated
/// left by the round's number, so that over `chains` rounds each chain streams first
/// once and follows every other chain once.
pub fn order(chains: usize, round: usize) -> Vec<usize> {
    (0..chains).map(|p| (p + round) % chains).collect()
}

/// What one round of one chain measured on its own.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RoundSummary {
    /// The round, from 0.
    pub round: usize,
    /// The chain's place in the round's order, from 0.
    pub position: usize,
    /// Streaming time asked of the publisher, s.
    pub stream_s: f64,
    /// Raw samples published.
    pub samples_published: u64,
    /// Corrected samples received by the monitor.
    pub samples_received: u64,
    /// Samples lost (the monitor's sequence accounting of this round's stream).
    pub samples_lost: u64,
    /// End-to-end latency p50, ns.
    pub latency_p50_ns: u64,
    /// End-to-end latency p99, ns.
    pub latency_p99_ns: u64,
    /// The served kernel's time per sample, p50, ns.
    pub kernel_ns_per_sample_p50: f64,
    /// The compensator's paired times of this round (a block of the paired
    /// interval, [`super::verdict::paired_ci`]).
    #[serde(skip)]
    pub paired: Option<PairedTimes>,
}

impl RoundSummary {
    /// The figures of round `round` of chain `c`, its place `position` in the order.
    pub fn of(c: &ChainSummary, round: usize, position: usize) -> Self {
        let lat = c.latency_ns();
        Self {
            round,
            position,
            stream_s: c.config.duration.map_or(0.0, |d| d.as_secs_f64()),
            samples_published: c.samples_published(),
            samples_received: c.samples_received(),
            samples_lost: c.samples_lost(),
            latency_p50_ns: lat.p50,
            latency_p99_ns: lat.p99,
            kernel_ns_per_sample_p50: c.kernel_ns_per_sample().0,
            paired: c.compensator.paired.clone(),
        }
    }
}

/// Add round `next` of a chain to the rounds merged so far (`total`, which holds
/// the first round's identity: configuration, ids, cores, memory traces).
pub fn merge(total: &mut ChainSummary, next: ChainSummary) {
    for (tag, h) in &next.histograms {
        match total.histograms.get_mut(tag) {
            // Same bounds and precision (one interval log format): add cannot fail
            // but for a value beyond the bounds, which the monitor never writes.
            Some(t) => {
                let _ = t.add(h);
            }
            None => {
                total.histograms.insert(tag.clone(), h.clone());
            }
        }
    }
    merge_publisher(&mut total.publisher, &next.publisher);
    merge_compensator(&mut total.compensator, &next.compensator);
    merge_monitor(&mut total.monitor, &next.monitor);
    total.interrupted |= next.interrupted;
    total.leftover_files += next.leftover_files;
    total.wall_s += next.wall_s;
    total.config.duration = match (total.config.duration, next.config.duration) {
        (Some(a), Some(b)) => Some(a + b),
        (a, b) => a.or(b),
    };
    total.rounds.extend(next.rounds);
}

fn merge_publisher(t: &mut PublisherSummary, n: &PublisherSummary) {
    t.samples_published += n.samples_published;
    t.messages_published += n.messages_published;
    t.undelivered_messages += n.undelivered_messages;
    t.undelivered_by_subscriber
        .extend(n.undelivered_by_subscriber.iter().cloned());
    t.send_failures += n.send_failures;
    t.late_batches += n.late_batches;
    t.max_late_ns = t.max_late_ns.max(n.max_late_ns);
    t.catch_up_pauses += n.catch_up_pauses;
    t.last_publish_ns = n.last_publish_ns;
    t.end_of_stream_delivered &= n.end_of_stream_delivered;
    t.stopped_by_signal |= n.stopped_by_signal;
    t.memory_locked &= n.memory_locked;
}

fn merge_compensator(t: &mut CompensatorSummary, n: &CompensatorSummary) {
    t.reloads += n.reloads;
    t.reloads_refused += n.reloads_refused;
    t.samples_received += n.samples_received;
    t.messages_received += n.messages_received;
    t.samples_published += n.samples_published;
    t.raw_samples_lost += n.raw_samples_lost;
    t.raw_gaps += n.raw_gaps;
    t.out_of_order_messages += n.out_of_order_messages;
    t.stream_restarts += n.stream_restarts;
    merge_faults(&mut t.stream_faults, &n.stream_faults);
    t.undelivered_messages += n.undelivered_messages;
    t.undelivered_by_subscriber
        .extend(n.undelivered_by_subscriber.iter().cloned());
    t.send_failures += n.send_failures;
    t.flagged_samples += n.flagged_samples;
    t.units_refused_samples += n.units_refused_samples;
    t.end_of_stream_seen &= n.end_of_stream_seen;
    t.stopped_by_signal |= n.stopped_by_signal;
    t.memory_locked &= n.memory_locked;
    t.paired = match (t.paired.take(), &n.paired) {
        (Some(mut a), Some(b)) => {
            append_paired(&mut a, b);
            Some(a)
        }
        (a, b) => a.or_else(|| b.clone()),
    };
    t.idle_gaps = merge_gaps(t.idle_gaps.take(), n.idle_gaps.as_ref());
}

/// Append `b`'s messages to `a`'s, column by method name.
fn append_paired(a: &mut PairedTimes, b: &PairedTimes) {
    for (name, col) in b.methods.iter().zip(&b.ns) {
        match a.methods.iter().position(|m| m == name) {
            Some(i) => a.ns[i].extend_from_slice(col),
            None => {
                a.methods.push(name.clone());
                a.ns.push(col.clone());
            }
        }
    }
    a.samples += b.samples;
    a.untimed_messages += b.untimed_messages;
}

/// The sum of two gap counts (either may be missing).
pub fn merge_gaps(a: Option<GapCounts>, b: Option<&GapCounts>) -> Option<GapCounts> {
    match (a, b) {
        (Some(mut s), Some(g)) => {
            s.gaps += g.gaps;
            s.gap_ns += g.gap_ns;
            s.max_gap_ns = s.max_gap_ns.max(g.max_gap_ns);
            s.observed_ns += g.observed_ns;
            Some(s)
        }
        (a, b) => a.or_else(|| b.cloned()),
    }
}

fn merge_faults(t: &mut StreamFaultCounts, n: &StreamFaultCounts) {
    t.malformed_messages += n.malformed_messages;
    t.interleaved_messages += n.interleaved_messages;
    t.interleaved_samples += n.interleaved_samples;
    t.interleaved_stream_id = n.interleaved_stream_id.or(t.interleaved_stream_id);
    t.implausible_jumps += n.implausible_jumps;
    t.implausible_end_markers += n.implausible_end_markers;
    t.publishers_lost += n.publishers_lost;
}

fn merge_monitor(t: &mut MonitorSummary, n: &MonitorSummary) {
    t.samples_received += n.samples_received;
    t.messages_received += n.messages_received;
    t.samples_lost += n.samples_lost;
    t.gaps += n.gaps;
    t.largest_gap = t.largest_gap.max(n.largest_gap);
    t.out_of_order_messages += n.out_of_order_messages;
    t.stream_samples = match (t.stream_samples, n.stream_samples) {
        (Some(a), Some(b)) => Some(a + b),
        _ => None,
    };
    t.raw_samples_received += n.raw_samples_received;
    t.verified_samples += n.verified_samples;
    t.unverified_samples += n.unverified_samples;
    let (u, v) = (&mut t.unverified, &n.unverified);
    u.foreign_coefficients += v.foreign_coefficients;
    u.unknown_method += v.unknown_method;
    u.raw_twin_released += v.raw_twin_released;
    u.raw_twin_not_received += v.raw_twin_not_received;
    t.skipped_samples += n.skipped_samples;
    t.mismatched_samples += n.mismatched_samples;
    let (e, f) = (
        &mut t.max_abs_error_vs_reference,
        &n.max_abs_error_vs_reference,
    );
    e.gyro_rad_s = e.gyro_rad_s.max(f.gyro_rad_s);
    e.accel_m_s2 = e.accel_m_s2.max(f.accel_m_s2);
    t.max_error_f32_eps = t.max_error_f32_eps.max(n.max_error_f32_eps);
    let (s, r) = (&mut t.status, &n.status);
    s.saturated_gyro += r.saturated_gyro;
    s.saturated_accel += r.saturated_accel;
    s.non_finite_gyro += r.non_finite_gyro;
    s.non_finite_accel += r.non_finite_accel;
    merge_load(&mut t.compensator_load, &n.compensator_load);
    t.stream_restarts += n.stream_restarts;
    merge_faults(&mut t.stream_faults, &n.stream_faults);
    merge_faults(&mut t.raw_stream_faults, &n.raw_stream_faults);
    t.concurrent_raw_publishers = t.concurrent_raw_publishers.max(n.concurrent_raw_publishers);
    t.concurrent_corrected_publishers = t
        .concurrent_corrected_publishers
        .max(n.concurrent_corrected_publishers);
    t.coeffs_switches += n.coeffs_switches;
    t.foreign_coeffs_samples += n.foreign_coeffs_samples;
    t.end_of_stream_seen &= n.end_of_stream_seen;
    t.stopped_by_signal |= n.stopped_by_signal;
    t.memory_locked &= n.memory_locked;
    t.idle_gaps = merge_gaps(t.idle_gaps.take(), n.idle_gaps.as_ref());
}

/// Sums of the compensator's load; the streaming span is the sum of the rounds'
/// spans (not first to last receipt, which would count the other chains' turns as
/// this compensator's idle time): `first_receive_ns` is set back accordingly.
fn merge_load(
    t: &mut crate::pipeline::monitor::CompensatorLoad,
    n: &crate::pipeline::monitor::CompensatorLoad,
) {
    if n.batches == 0 {
        return;
    }
    let span = t.span_ns() + n.span_ns();
    t.batches += n.batches;
    t.busy_ns += n.busy_ns;
    t.kernel_ns += n.kernel_ns;
    t.last_done_ns = n.last_done_ns.max(t.last_done_ns);
    t.first_receive_ns = t.last_done_ns.saturating_sub(span);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::Method;
    use crate::pipeline::histograms::HistSet;
    use crate::pipeline::run::ChainConfig;
    use std::path::Path;

    #[test]
    fn each_chain_is_first_once_in_as_many_rounds_as_chains() {
        assert_eq!(order(3, 0), [0, 1, 2]);
        assert_eq!(order(3, 1), [1, 2, 0]);
        assert_eq!(order(3, 4), [1, 2, 0]);
        let firsts: Vec<usize> = (0..5).map(|r| order(5, r)[0]).collect();
        assert_eq!(firsts, [0, 1, 2, 3, 4]);
    }

    /// One round of a direct chain: `n` samples published, `lost` of them lost, every
    /// latency `lat_ns`, the compensator's batches spanning `span_ns` from `t0_ns`.
    fn round(n: u64, lost: u64, lat_ns: u64, t0_ns: u64, span_ns: u64) -> ChainSummary {
        let mut set = HistSet::new();
        set.record(crate::pipeline::histograms::E2E, lat_ns, n - lost);
        let histograms = crate::pipeline::histograms::TAGS
            .iter()
            .zip(set.h.iter())
            .map(|(t, h)| (t.to_string(), h.clone()))
            .collect();
        let mut c = ChainSummary {
            config: ChainConfig::new(
                Path::new("/x"),
                "i",
                Method::Direct,
                Path::new("/x"),
                Path::new("/x"),
            ),
            monitor_wait: crate::pipeline::WaitMode::Spin,
            publisher: PublisherSummary {
                samples_published: n,
                max_late_ns: lat_ns,
                ..Default::default()
            },
            compensator: Default::default(),
            monitor: MonitorSummary {
                samples_received: n - lost,
                samples_lost: lost,
                ..Default::default()
            },
            histograms,
            interrupted: false,
            leftover_files: 0,
            wall_s: 1.0,
            memory: Default::default(),
            rounds: Vec::new(),
        };
        for t in [t0_ns, t0_ns + span_ns - 100] {
            c.monitor
                .compensator_load
                .note(&crate::wire::CorrectedHeader {
                    receive_ns: t,
                    done_ns: t + 100,
                    compute_ns: 40,
                    ..Default::default()
                });
        }
        c.rounds = vec![RoundSummary::of(&c, 0, 0)];
        c
    }

    #[test]
    fn merged_rounds_sum_their_counts_keep_their_figures_and_their_own_spans() {
        let mut total = round(1000, 0, 10_000, 1_000_000, 10_000);
        let mut second = round(500, 2, 30_000, 9_000_000, 20_000);
        second.rounds[0].round = 1;
        merge(&mut total, second);
        assert_eq!(total.samples_published(), 1500);
        assert_eq!(total.samples_received(), 1498);
        assert_eq!(total.samples_lost(), 2);
        assert_eq!(total.publisher.max_late_ns, 30_000);
        assert_eq!(total.histograms["e2e_ns"].len(), 1498);
        let lat: Vec<u64> = total.rounds.iter().map(|r| r.latency_p50_ns).collect();
        assert!(lat[0] < 10_100 && lat[1] > 29_900, "{lat:?}");
        assert_eq!(total.rounds[1].samples_lost, 2);
        // 10 µs + 20 µs of streaming, not the 8 ms between the rounds.
        assert_eq!(total.monitor.compensator_load.span_ns(), 30_000);
        assert_eq!(total.monitor.compensator_load.busy_ns, 400);
        assert!((total.compensator_busy_fraction().unwrap() - 400.0 / 30_000.0).abs() < 1e-12);
    }
}
