//! What the monitor counts per corrected batch: the sequence (received, lost, out of
//! order), the latencies, the status bits, and which batches are checked.

use super::check::Checker;
use super::intervals::Intervals;
use super::raw_feed::RawFeed;
use super::MonitorConfig;
use crate::kernel::status::{NON_FINITE_ACCEL, NON_FINITE_GYRO, SATURATED_ACCEL, SATURATED_GYRO};
use crate::kernel::Method;
use crate::pipeline::clock;
use crate::pipeline::coeffs_source::CoeffsSource;
use crate::pipeline::histograms::{E2E, IN_COMPENSATOR, KERNEL_PS, TO_COMPENSATOR, TO_MONITOR};
use crate::pipeline::signals;
use crate::pipeline::summary::{CoeffsSpan, MonitorSummary};
use crate::wire::{CorrectedBatch, CorrectedHeader, BATCH_CAPACITY, FLAG_END_OF_STREAM};
use std::time::Duration;

/// The expected next sequence number of the stream being followed.
#[derive(Default)]
struct Sequence {
    stream: u64,
    expected: u64,
    started: bool,
}

impl Sequence {
    fn restart(stream: u64) -> Self {
        Self {
            stream,
            expected: 0,
            started: true,
        }
    }
}

pub(crate) struct Tally {
    s: MonitorSummary,
    /// The last foreign coefficient id seen and the monitor's own then (formatted into
    /// the summary at the end, not per batch).
    foreign_ids: Option<(u64, u64)>,
    source: CoeffsSource,
    seq: Sequence,
    batch_index: u64,
    last_activity_ns: u64,
    verify_every: u64,
}

impl Tally {
    pub fn new(cfg: &MonitorConfig) -> Self {
        Self {
            foreign_ids: None,
            source: cfg.coeffs.clone(),
            s: MonitorSummary {
                wait: cfg.wait.as_str().to_string(),
                core: cfg.core,
                hlog: cfg.hlog.clone(),
                ..Default::default()
            },
            seq: Sequence::default(),
            batch_index: 0,
            last_activity_ns: clock::now_ns(),
            verify_every: cfg.verify_every.max(1),
        }
    }

    /// Time since the last corrected message, ns.
    pub fn idle_for(&self, now: u64) -> u64 {
        now.saturating_sub(self.last_activity_ns)
    }

    /// Account for one corrected batch received at `now`; whether it was an end
    /// marker.
    pub fn batch(
        &mut self,
        b: &CorrectedBatch,
        now: u64,
        hist: &mut Intervals,
        feed: &mut RawFeed,
        checker: &mut Checker,
    ) -> bool {
        self.last_activity_ns = now;
        let h = b.header;
        let s = &mut self.s;
        if h.stream_id != self.seq.stream {
            if self.seq.started {
                s.stream_restarts += 1;
            }
            self.seq = Sequence::restart(h.stream_id);
            s.end_of_stream_seen = false;
        }
        if h.flags & FLAG_END_OF_STREAM != 0 {
            if !s.end_of_stream_seen {
                s.end_of_stream_seen = true;
                s.stream_samples = Some(h.first_seq);
                account(s, &mut self.seq, h.first_seq, 0);
            }
            return true;
        }
        let n = (h.count as usize).min(BATCH_CAPACITY);
        let nn = n as u64;
        account(s, &mut self.seq, h.first_seq, nn);
        s.samples_received += nn;
        s.messages_received += 1;
        s.timer_overhead_ns = h.timer_overhead_ns;
        let method = Method::from_code(h.method);
        if s.method.is_none() {
            s.method = method.map(|m| m.as_str().to_string());
        }
        hist.record(E2E, now.saturating_sub(h.raw_publish_ns), nn);
        hist.record(
            TO_COMPENSATOR,
            h.receive_ns.saturating_sub(h.raw_publish_ns),
            nn,
        );
        hist.record(IN_COMPENSATOR, h.done_ns.saturating_sub(h.receive_ns), nn);
        hist.record(TO_MONITOR, now.saturating_sub(h.done_ns), nn);
        if n > 0 {
            hist.record(KERNEL_PS, h.compute_ns * 1000 / nn, 1);
        }
        count_status(s, &b.status[..n]);
        note_coeffs(s, &h);
        if feed.enabled() {
            let wanted = self.batch_index.is_multiple_of(self.verify_every);
            let ours = method == Some(Method::Relay) || checker.follows(h.coeffs_id, &self.source);
            if !ours {
                s.foreign_coeffs_samples += nn;
                self.foreign_ids = Some((h.coeffs_id, checker.id()));
            }
            match (feed.twin(&h), method) {
                (Some(_), Some(_)) if !ours => s.unverified_samples += nn,
                (Some(r), Some(m)) if wanted => checker.check(m, r.payload(), b, n),
                (Some(_), Some(_)) => {}
                _ => s.unverified_samples += nn,
            }
        }
        self.batch_index += 1;
        false
    }

    /// Whether the raw end marker came `grace` ago without a corrected one (a dead
    /// compensator); if so the stream is accounted from the raw marker.
    pub fn raw_end_overdue(&mut self, feed: &RawFeed, grace: Duration, now: u64) -> bool {
        if self.s.end_of_stream_seen || self.idle_for(now) <= grace.as_nanos() as u64 {
            return false;
        }
        let Some((stream, total)) = feed.end else {
            return false;
        };
        if stream != self.seq.stream {
            self.seq = Sequence::restart(stream);
        }
        self.s.stream_samples = Some(total);
        account(&mut self.s, &mut self.seq, total, 0);
        true
    }

    /// The final report.
    pub fn finish(mut self, feed: &mut RawFeed, checker: &Checker) -> MonitorSummary {
        let s = &mut self.s;
        if !s.end_of_stream_seen {
            // Stopped before the corrected end marker came: account from the raw one.
            if let Some((stream, total)) = feed.end {
                if stream == self.seq.stream && s.stream_samples.is_none() {
                    s.stream_samples = Some(total);
                    account(s, &mut self.seq, total, 0);
                }
            }
        }
        if let Some((foreign, own)) = self.foreign_ids {
            s.foreign_coeffs_id = format!("{foreign:016x}");
            s.monitor_coeffs_id = format!("{own:016x}");
        }
        s.raw_samples_received = feed.received;
        s.stopped_by_signal = signals::stop_requested();
        s.verified_samples = checker.verified;
        s.mismatched_samples = checker.mismatched;
        s.max_abs_error_vs_reference = checker.max;
        s.max_error_f32_eps = checker.max_eps;
        self.s
    }
}

/// Most coefficient spans a summary lists (a stream switching more often is counted
/// in `coeffs_switches` only).
const MAX_SPANS: usize = 16;

/// Follow which coefficients made the stream: a new span at each change of id.
#[inline]
fn note_coeffs(s: &mut MonitorSummary, h: &CorrectedHeader) {
    if s.coeffs.last().is_some_and(|c| c.id_value == h.coeffs_id) {
        if let Some(c) = s.coeffs.last_mut() {
            c.samples += h.count as u64;
        }
        return;
    }
    if !s.coeffs.is_empty() {
        s.coeffs_switches += 1;
    }
    if s.coeffs.len() < MAX_SPANS {
        s.coeffs.push(CoeffsSpan {
            id: format!("{:016x}", h.coeffs_id),
            id_value: h.coeffs_id,
            first_seq: h.first_seq,
            samples: h.count as u64,
        });
    }
}

/// Almost every batch is clean: one OR over the bytes (vectorised), and the per-bit
/// counts only when something is set.
#[inline]
fn count_status(s: &mut MonitorSummary, status: &[u8]) {
    if status.iter().fold(0u8, |acc, &x| acc | x) == 0 {
        return;
    }
    for &st in status {
        s.status.saturated_gyro += (st & SATURATED_GYRO != 0) as u64;
        s.status.saturated_accel += (st & SATURATED_ACCEL != 0) as u64;
        s.status.non_finite_gyro += (st & NON_FINITE_GYRO != 0) as u64;
        s.status.non_finite_accel += (st & NON_FINITE_ACCEL != 0) as u64;
    }
}

/// Account for a message starting at `first` with `n` samples (an end marker has
/// `n` 0 and `first` = the stream's total).
fn account(s: &mut MonitorSummary, seq: &mut Sequence, first: u64, n: u64) {
    if first > seq.expected {
        let gap = first - seq.expected;
        s.gaps += 1;
        s.samples_lost += gap;
        s.largest_gap = s.largest_gap.max(gap);
    } else if first < seq.expected && n > 0 {
        s.out_of_order_messages += 1;
    }
    seq.expected = seq.expected.max(first + n);
}
