//! The raw stream as the monitor reads it, for the f64 check: raw batches are held
//! (zero-copy, borrowed) until their corrected twins arrive.
//!
//! The feed reads lazily, as far as the next corrected batch needs, so a backlog of
//! the compensator leaves the raw batches in the monitor's own raw queue (as deep as
//! the compensator's) instead of pushing them out. It reads ahead of the corrected
//! stream only while the corrected stream is silent, and then only as far as it can
//! hold, unless no compensator is alive: then no twin will come, and it reads to the
//! raw end marker, releasing the oldest batches.

use crate::pipeline::clock;
use crate::pipeline::service::{Ipc, RawSubscriberPort, MAX_BORROWED};
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::wire::{CorrectedHeader, RawBatch};
use iceoryx2::port::update_connections::UpdateConnections;
use std::collections::VecDeque;

pub(crate) type RawSample = iceoryx2::sample::Sample<Ipc, RawBatch, ()>;

/// Raw batches held until their corrected twins arrive (iceoryx2 lets a subscriber
/// borrow [`MAX_BORROWED`]; a few are left for the batch being received).
pub const RAW_HOLD: usize = MAX_BORROWED - 8;

/// Without corrected messages for this long (a stopped compensator, not a stall of a
/// busy machine), the raw queue is read ahead, to see its end marker.
pub(crate) const IDLE_DRAIN_NS: u64 = 500_000_000;

/// Why a corrected batch has no raw twin in the feed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Missing {
    /// It arrived and was released before the corrected batch came.
    Released,
    /// It never arrived (or was refused).
    NotReceived,
}

/// The raw stream as the monitor reads it (see the module documentation).
pub(crate) struct RawFeed {
    sub: Option<RawSubscriberPort>,
    hold: VecDeque<RawSample>,
    /// (stream id, samples) of the raw end marker, once seen.
    pub end: Option<(u64, u64)>,
    /// When the raw end marker was received, `CLOCK_MONOTONIC` ns (0: not yet).
    pub end_at_ns: u64,
    /// (stream id, end sequence) of the newest batch released before its twin came.
    released: Option<(u64, u64)>,
    /// The raw stream's accounting: only valid raw batches are held and counted.
    pub check: StreamCheck,
    /// The time its receipts are accounted at, `CLOCK_MONOTONIC` ns: set by the
    /// monitor's loop (a clock read per corrected batch, not per raw one).
    pub now_ns: u64,
}

impl RawFeed {
    /// Map every raw publisher present now (the start-up hand-over,
    /// [`crate::pipeline::ready`]); whether all connections were made.
    pub fn connect(&self) -> bool {
        self.sub
            .as_ref()
            .is_none_or(|s| s.update_connections().is_ok())
    }

    /// A feed of `sub` (`None`: the check is off).
    pub fn new(sub: Option<RawSubscriberPort>) -> Self {
        Self {
            sub,
            hold: VecDeque::with_capacity(RAW_HOLD + 1),
            end: None,
            end_at_ns: 0,
            released: None,
            check: StreamCheck::default(),
            now_ns: clock::now_ns(),
        }
    }

    pub fn enabled(&self) -> bool {
        self.sub.is_some()
    }

    /// Receive one raw message; false when none is waiting.
    fn pull(&mut self) -> bool {
        let Some(sub) = &self.sub else {
            return false;
        };
        let Ok(Some(r)) = sub.receive() else {
            return false;
        };
        let h = r.payload().header;
        match self.check.raw(&h, self.now_ns) {
            Verdict::End => {
                self.end = Some((h.stream_id, h.first_seq));
                self.end_at_ns = self.now_ns;
                return true;
            }
            Verdict::InOrder(_) | Verdict::Late(_) => {}
            Verdict::RepeatedEnd | Verdict::Refused(_) => return true,
        }
        if self.hold.len() >= RAW_HOLD {
            self.release_front();
        }
        self.hold.push_back(r);
        true
    }

    /// Let the oldest held batch go before its twin came (remembered for the reason).
    fn release_front(&mut self) {
        if let Some(old) = self.hold.pop_front() {
            let h = old.payload().header;
            self.released = Some((h.stream_id, h.first_seq.saturating_add(h.count as u64)));
        }
    }

    /// Read ahead of the corrected stream: as far as the hold has room, or, when
    /// `no_twins_coming` (no compensator alive), everything waiting. Whether anything
    /// was received.
    pub fn read_ahead(&mut self, no_twins_coming: bool) -> bool {
        let mut any = false;
        while (no_twins_coming || self.hold.len() < RAW_HOLD) && self.pull() {
            any = true;
        }
        any
    }

    /// The raw batch of corrected header `h`, if it arrived: older raw batches are
    /// released, newer ones kept for the next corrected batches.
    pub fn twin(&mut self, h: &CorrectedHeader) -> Option<&RawSample> {
        loop {
            while let Some(front) = self.hold.front() {
                let fh = front.payload().header;
                if fh.stream_id != h.stream_id || fh.first_seq < h.first_seq {
                    self.hold.pop_front();
                } else {
                    break;
                }
            }
            if !self.hold.is_empty() || !self.pull() {
                break;
            }
        }
        self.hold.front().filter(|f| {
            let fh = f.payload().header;
            fh.first_seq == h.first_seq && fh.count == h.count
        })
    }

    /// Why [`RawFeed::twin`] found no twin for `h`.
    pub fn why_missing(&self, h: &CorrectedHeader) -> Missing {
        match self.released {
            Some((stream, end)) if stream == h.stream_id && h.first_seq < end => Missing::Released,
            _ => Missing::NotReceived,
        }
    }
}
