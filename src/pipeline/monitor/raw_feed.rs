//! The raw stream as the monitor reads it, for the f64 check: raw batches are held
//! (zero-copy, borrowed) until their corrected twins arrive.

use crate::pipeline::clock;
use crate::pipeline::service::{Ipc, RawSubscriber, MAX_BORROWED};
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::wire::{CorrectedHeader, RawBatch};
use std::collections::VecDeque;

pub(crate) type RawSample = iceoryx2::sample::Sample<Ipc, RawBatch, ()>;

/// Raw batches held until their corrected twins arrive.
const HOLD: usize = MAX_BORROWED - 8;

/// Without corrected messages for this long (a stopped compensator, not a stall of a
/// busy machine), the raw queue is drained anyway, to see its end marker; raw batches
/// drained then may have to go before their twins arrive.
pub(crate) const IDLE_DRAIN_NS: u64 = 500_000_000;

/// The raw stream as the monitor reads it: lazily, as far as the next corrected
/// batch needs, so a backlog never pushes raw batches out before their twins come.
pub(crate) struct RawFeed {
    sub: Option<RawSubscriber>,
    hold: VecDeque<RawSample>,
    /// (stream id, samples) of the raw end marker, once seen.
    pub end: Option<(u64, u64)>,
    /// The raw stream's accounting: only valid raw batches are held and counted.
    pub check: StreamCheck,
    /// The time its receipts are accounted at, `CLOCK_MONOTONIC` ns: set by the
    /// monitor's loop (a clock read per corrected batch, not per raw one).
    pub now_ns: u64,
}

impl RawFeed {
    /// A feed of `sub` (`None`: the check is off).
    pub fn new(sub: Option<RawSubscriber>) -> Self {
        Self {
            sub,
            hold: VecDeque::with_capacity(HOLD + 1),
            end: None,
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
                return true;
            }
            Verdict::InOrder(_) | Verdict::Late(_) => {}
            Verdict::RepeatedEnd | Verdict::Refused(_) => return true,
        }
        if self.hold.len() >= HOLD {
            self.hold.pop_front();
        }
        self.hold.push_back(r);
        true
    }

    /// Receive everything waiting; whether anything was.
    pub fn drain(&mut self) -> bool {
        let mut any = false;
        while self.pull() {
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
}
