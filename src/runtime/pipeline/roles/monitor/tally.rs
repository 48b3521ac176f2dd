//! What the monitor counts per corrected batch: the sequence (received, lost, out of
//! order), the latencies, the status bits, and which batches are checked.

use super::check::Checker;
use super::intervals::Intervals;
use super::raw_feed::{Missing, RawFeed};
use super::MonitorConfig;
use crate::kernel::status::{NON_FINITE_ACCEL, NON_FINITE_GYRO, SATURATED_ACCEL, SATURATED_GYRO};
use crate::kernel::Method;
use crate::pipeline::clock;
use crate::pipeline::coeffs_source::CoeffsSource;
use crate::pipeline::histograms::{E2E, IN_COMPENSATOR, KERNEL_PS, TO_COMPENSATOR, TO_MONITOR};
use crate::pipeline::signals;
use crate::pipeline::stream_check::{StreamCheck, StreamCounts, Verdict};
use crate::pipeline::summary::{CoeffsSpan, MonitorSummary};
use crate::wire::{CorrectedBatch, CorrectedHeader, FLAG_END_OF_STREAM};
use std::time::Duration;

pub(crate) struct Tally {
    s: MonitorSummary,
    /// The last foreign coefficient id seen and the monitor's own then (formatted into
    /// the summary at the end, not per batch).
    foreign_ids: Option<(u64, u64)>,
    source: CoeffsSource,
    check: StreamCheck,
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
                verify_every: cfg.verify_every,
                unverified_allowed: cfg.allow_unverified,
                ..Default::default()
            },
            check: StreamCheck::default(),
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
        feed.now_ns = now;
        let h = b.header;
        let n = match self.check.corrected(&h, now) {
            Verdict::InOrder(n) => n,
            Verdict::End | Verdict::RepeatedEnd => return true,
            // Counted (out of order, refused), not measured: a duplicate or a foreign
            // batch says nothing about this stream's latency or correctness.
            Verdict::Late(_) | Verdict::Refused(_) => return false,
        };
        let nn = n as u64;
        let s = &mut self.s;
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
            hist.record(KERNEL_PS, h.compute_ns.saturating_mul(1000) / nn, 1);
        }
        s.compensator_load.note(&h);
        count_status(s, &b.status[..n]);
        note_coeffs(s, &h);
        if feed.enabled() {
            self.verify(b, method, feed, checker);
        }
        self.batch_index += 1;
        false
    }

    /// Compare corrected batch `b` (in order) with the f64 recomputation of its raw
    /// twin if `--verify-every` asks for it; else count it skipped, or unverified with
    /// the reason.
    fn verify(
        &mut self,
        b: &CorrectedBatch,
        method: Option<Method>,
        feed: &mut RawFeed,
        checker: &mut Checker,
    ) {
        let h = b.header;
        let (n, nn) = (h.count as usize, h.count as u64);
        let wanted = self.batch_index.is_multiple_of(self.verify_every);
        let ours = method == Some(Method::Relay) || checker.follows(h.coeffs_id, &self.source);
        let s = &mut self.s;
        if !ours {
            s.foreign_coeffs_samples += nn;
            self.foreign_ids = Some((h.coeffs_id, checker.id()));
        }
        // Read the twin even for a batch left out, so the feed keeps pace.
        let twin = feed.twin(&h);
        let u = &mut s.unverified;
        let reason = match (twin, method) {
            _ if !wanted => {
                s.skipped_samples += nn;
                return;
            }
            _ if !ours => &mut u.foreign_coefficients,
            (_, None) => &mut u.unknown_method,
            (Some(r), Some(m)) => {
                checker.check(m, r.payload(), b, n);
                return;
            }
            (None, Some(_)) => match feed.why_missing(&h) {
                Missing::Released => &mut u.raw_twin_released,
                Missing::NotReceived => &mut u.raw_twin_not_received,
            },
        };
        *reason += nn;
        s.unverified_samples += nn;
    }

    /// Whether the raw end marker came without a corrected one and no compensator is
    /// alive to forward it (`compensator_alive`): both the marker and the last
    /// corrected message `grace` ago. If so the stream is accounted from the raw
    /// marker. (A compensator still alive forwards the marker itself, however late:
    /// one held off its core while the whole raw stream went by is not dead.)
    pub fn raw_end_overdue(
        &mut self,
        feed: &RawFeed,
        compensator_alive: bool,
        grace: Duration,
        now: u64,
    ) -> bool {
        let grace = grace.as_nanos() as u64;
        if compensator_alive
            || self.check.counts().end_of_stream_seen
            || self.idle_for(now) <= grace
            || now.saturating_sub(feed.end_at_ns) <= grace
        {
            return false;
        }
        let Some((stream, total)) = feed.end else {
            return false;
        };
        self.end_from_raw(stream, total, now);
        true
    }

    /// Note the raw and corrected publishers alive now (see
    /// `MonitorSummary::concurrent_raw_publishers`).
    pub fn note_publishers(&mut self, raw: usize, corrected: usize) {
        let s = &mut self.s;
        s.concurrent_raw_publishers = s.concurrent_raw_publishers.max(raw as u64);
        s.concurrent_corrected_publishers = s.concurrent_corrected_publishers.max(corrected as u64);
    }

    /// Whether the corrected stream is open (started, no end marker yet).
    pub fn open(&self) -> bool {
        self.check.is_open()
    }

    /// End the open stream without a marker: the compensator and the publisher are
    /// both gone (dead), nothing will come.
    pub fn end_without_marker(&mut self) {
        self.check.end_without_marker();
    }

    /// Account the end of `stream` from the raw end marker's `total` (checked like a
    /// corrected one).
    fn end_from_raw(&mut self, stream: u64, total: u64, now: u64) {
        if self.check.is_open() && stream != self.check.counts().stream_id {
            return; // the raw feed followed another stream: nothing to say about ours
        }
        let marker = CorrectedHeader {
            first_seq: total,
            flags: FLAG_END_OF_STREAM,
            stream_id: stream,
            ..Default::default()
        };
        self.check.corrected(&marker, now);
    }

    /// The final report.
    pub fn finish(mut self, feed: &mut RawFeed, checker: &Checker) -> MonitorSummary {
        if !self.check.counts().end_of_stream_seen {
            // Stopped before the corrected end marker came: account from the raw one.
            if let Some((stream, total)) = feed.end {
                if stream == self.check.counts().stream_id {
                    self.end_from_raw(stream, total, clock::now_ns());
                }
            }
        }
        fill_summary(&mut self.s, self.check.counts());
        let s = &mut self.s;
        if let Some((foreign, own)) = self.foreign_ids {
            s.foreign_coeffs_id = format!("{foreign:016x}");
            s.monitor_coeffs_id = format!("{own:016x}");
        }
        s.raw_samples_received = feed.check.counts().samples_received;
        s.raw_stream_faults = feed.check.counts().faults.clone();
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

/// The corrected stream's accounting into the summary.
fn fill_summary(s: &mut MonitorSummary, c: &StreamCounts) {
    s.samples_received = c.samples_received;
    s.messages_received = c.messages_received;
    // Every sequence number from 0: a monitor that joined late lost the start.
    (s.samples_lost, s.gaps) = c.loss_from_zero();
    s.largest_gap = c.largest_gap.max(c.first_seq_seen.unwrap_or(0));
    s.out_of_order_messages = c.out_of_order_messages;
    s.stream_samples = c.stream_samples;
    s.stream_restarts = c.stream_restarts;
    s.end_of_stream_seen = c.end_of_stream_seen;
    s.stream_faults = c.faults.clone();
}
