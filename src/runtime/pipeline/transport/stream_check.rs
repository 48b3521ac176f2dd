//! The one sequence accounting of the project: every reader of a stream (the
//! compensator of the raw stream, the monitor, a Rust client and the MCAP recorder of
//! the corrected stream) hands each header it receives to a [`StreamCheck`], which
//! validates it and says what to do with the message ([`Verdict`]).
//!
//! What it guarantees, for any sequence of headers whatever their content:
//! - nothing overflows (checked and saturating arithmetic) and nothing panics;
//! - every message falls in exactly one class, each counted but the repeated end
//!   marker: in order (its samples in `samples_received`), out of order, the end
//!   marker, a repeated end marker, malformed, of a foreign stream, an implausible
//!   jump or an implausible end marker;
//! - for the stream followed, `samples_received + samples_lost` equals the sequence
//!   span from the first sample seen to the next expected one (to the end marker's
//!   total once it came): a rejected message never changes the legitimate stream's
//!   figures.
//!
//! Rules:
//! - A header that breaks the wire contract ([`crate::wire::HeaderFault`]) is
//!   malformed.
//! - The first message sets the stream and where its accounting starts (a late
//!   joiner did not lose what came before it, `first_seq_seen` says how much that
//!   was). A new `stream_id` after the followed stream's end marker is a restart,
//!   accounted from sequence 0; before the end marker it is a foreign stream
//!   (interleaved publishers), counted apart and never followed.
//! - A forward jump larger than the stream could have produced since the last
//!   accepted message ([`StreamCheck::max_gap`]) is an implausible jump, not loss; an
//!   end marker behind what was received or beyond that bound is an implausible end
//!   marker and does not end the stream.

use crate::pipeline::fault::{Fault, Reader, StreamFault};
use crate::pipeline::service::SUBSCRIBER_BUFFER;
use crate::wire::{
    validate_corrected, validate_raw, CorrectedHeader, HeaderFault, RawHeader, BATCH_CAPACITY,
    FLAG_END_OF_STREAM, FLAG_SOURCE_LOST,
};
use serde::{Deserialize, Serialize};

/// Highest sample rate believed of any stream, samples/s: the bound of an unpaced
/// stream (`rate_hz` 0) and of the corrected stream, whose header carries no rate.
/// About 60× what this 2-core machine moves unpaced.
pub const MAX_RATE_HZ: f64 = 1e10;

/// A paced stream may run this many times faster than its declared `rate_hz`.
pub const RATE_MARGIN: f64 = 4.0;

/// Lateness a publisher may catch up on (a stall, SIGSTOP), s: its backlog is sent
/// faster than the rate.
pub const CATCH_UP_S: f64 = 10.0;

/// Samples a gap may always have: one full queue of full batches.
pub const SLACK_SAMPLES: u64 = (BATCH_CAPACITY * SUBSCRIBER_BUFFER) as u64;

/// What a reader has received, missed and refused of a stream. Loss is counted from
/// the first sample this reader saw (see `first_seq_seen`); after a restart (a new
/// `stream_id` after the end marker) the new stream is accounted from its sequence 0,
/// since the reader was there.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamCounts {
    /// Messages with samples received in order (end markers not counted).
    pub messages_received: u64,
    /// Samples of those messages.
    pub samples_received: u64,
    /// Samples missing between the received messages (the sum of all gaps), counted
    /// from the first sample seen; a gap before the end marker counts too.
    pub samples_lost: u64,
    /// Places where the sequence jumped forward.
    pub gaps: u64,
    /// The largest gap, samples.
    pub largest_gap: u64,
    /// Messages whose first sequence number was behind what had already arrived
    /// (duplicates, a second compensator); their samples are not in
    /// `samples_received`.
    pub out_of_order_messages: u64,
    /// Samples of those messages.
    pub out_of_order_samples: u64,
    /// Messages refused and streams cut short: the faults other than loss.
    pub faults: StreamFaultCounts,
    /// Sequence number of the first sample (or end marker) this reader received:
    /// `Some(0)` for a reader there from the start, larger for a late joiner (it
    /// missed that many samples before it joined); `None` before the first message.
    pub first_seq_seen: Option<u64>,
    /// `stream_id` of the stream followed now (0 before the first message).
    pub stream_id: u64,
    /// Times a new `stream_id` replaced the one followed after its end (a restarted
    /// publisher).
    pub stream_restarts: u64,
    /// Whether the end marker of the current stream arrived.
    pub end_of_stream_seen: bool,
    /// Samples the current stream published in all, from its end marker.
    pub stream_samples: Option<u64>,
    /// The sequence number the next sample should have.
    pub next_seq: u64,
}

impl StreamCounts {
    /// `(samples_lost, gaps)` counted from sequence 0 rather than from the first
    /// sample seen: the samples before it are one more gap. For a reader that must
    /// account for the whole stream (the monitor, the recorder); after a restart the
    /// new stream is counted from 0 anyway.
    pub fn loss_from_zero(&self) -> (u64, u64) {
        let before = self.first_seq_seen.unwrap_or(0);
        (
            self.samples_lost.saturating_add(before),
            self.gaps.saturating_add((before > 0) as u64),
        )
    }
}

/// The faults of a stream other than loss and reordering, as every reader counts
/// them (a part of [`StreamCounts`] and of the role summaries, whose JSON has these
/// fields at the top level).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct StreamFaultCounts {
    /// Messages whose header broke the wire contract (count, flags, sequence range,
    /// rate): not used, not loss.
    pub malformed_messages: u64,
    /// Messages of another `stream_id` while the followed stream had not ended (two
    /// publishers interleaving): not used, not loss.
    pub interleaved_messages: u64,
    /// Samples of those messages.
    pub interleaved_samples: u64,
    /// The last foreign `stream_id` seen, if any.
    pub interleaved_stream_id: Option<u64>,
    /// Messages whose sequence jumped further ahead than the stream could have sent
    /// since the last message (see [`StreamCheck::max_gap`]): not used, not loss.
    pub implausible_jumps: u64,
    /// End markers whose total was behind the samples received or implausibly far
    /// ahead: not used (the stream goes on).
    pub implausible_end_markers: u64,
    /// Streams that ended without their publisher's end marker: the publisher died
    /// (the compensator's end marker with [`FLAG_SOURCE_LOST`], or found by the
    /// reader itself).
    pub publishers_lost: u64,
}

impl StreamFaultCounts {
    /// Messages refused as faults of the stream (malformed, interleaved, implausible).
    pub fn refused_messages(&self) -> u64 {
        self.malformed_messages
            .saturating_add(self.interleaved_messages)
            .saturating_add(self.implausible_jumps)
            .saturating_add(self.implausible_end_markers)
    }

    /// Whether the stream was not what its publisher sent: a message refused or a
    /// publisher lost. `--allow-loss` does not excuse these.
    pub fn any(&self) -> bool {
        self.refused_messages() > 0 || self.publishers_lost > 0
    }

    /// The faults (loss and reordering each reader reports itself), as `reader` saw
    /// them.
    pub fn fault_list(&self, reader: Reader) -> Vec<Fault> {
        let interleaved = self
            .interleaved_stream_id
            .map(|stream_id| StreamFault::Interleaved {
                messages: self.interleaved_messages,
                samples: self.interleaved_samples,
                stream_id,
            });
        [
            (self.malformed_messages > 0).then_some(StreamFault::Malformed {
                messages: self.malformed_messages,
            }),
            interleaved,
            (self.implausible_jumps > 0).then_some(StreamFault::ImplausibleJumps {
                messages: self.implausible_jumps,
            }),
            (self.implausible_end_markers > 0).then_some(StreamFault::ImplausibleEndMarkers {
                markers: self.implausible_end_markers,
            }),
            (self.publishers_lost > 0).then_some(StreamFault::PublishersLost {
                streams: self.publishers_lost,
            }),
        ]
        .into_iter()
        .flatten()
        .map(|fault| Fault::Stream {
            reader: reader.clone(),
            fault,
        })
        .collect()
    }
}

/// What to do with a message, from [`StreamCheck::raw`] or [`StreamCheck::corrected`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Samples in sequence: use its first `n`.
    InOrder(usize),
    /// Valid samples behind what already arrived (a duplicate or a late message).
    Late(usize),
    /// The end marker of the followed stream, the first time.
    End,
    /// A repeat of the end marker already seen (senders retry their marker).
    RepeatedEnd,
    /// Refused, counted under its reason.
    Refused(Refusal),
}

/// Why a message was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Refusal {
    /// Its header breaks the wire contract.
    Malformed(HeaderFault),
    /// It belongs to another stream than the one followed.
    Interleaved,
    /// Its sequence jumped implausibly far.
    ImplausibleJump,
    /// An end marker with an implausible total.
    ImplausibleEnd,
}

impl Verdict {
    /// The samples to use, for a data message (in order or late).
    pub fn samples(&self) -> Option<usize> {
        match *self {
            Verdict::InOrder(n) | Verdict::Late(n) => Some(n),
            _ => None,
        }
    }
}

/// The fields of a header the accounting reads.
#[derive(Debug, Clone, Copy)]
struct Fields {
    first_seq: u64,
    count: u32,
    flags: u32,
    stream_id: u64,
    /// Declared rate, Hz (0: unknown or unpaced).
    rate_hz: f64,
}

/// The accounting of one reader (see the module documentation).
#[derive(Debug, Default, Clone)]
pub struct StreamCheck {
    c: StreamCounts,
    started: bool,
    /// Receipt time of the last message accepted, `CLOCK_MONOTONIC` ns.
    last_ns: u64,
    /// Declared rate of the followed stream, Hz (0: unknown).
    rate_hz: f64,
    /// The foreign stream refused last and its (messages, samples) in its latest
    /// run of refusals.
    last_foreign: (u64, u64, u64),
    /// The foreign stream refused before that run.
    prev_foreign: Option<u64>,
}

impl StreamCheck {
    /// What has been counted.
    pub fn counts(&self) -> &StreamCounts {
        &self.c
    }

    /// Whether a stream is followed and its end has not come.
    pub fn is_open(&self) -> bool {
        self.started && !self.c.end_of_stream_seen
    }

    /// Time since the last accepted message, ns (0 before the first).
    pub fn silent_ns(&self, now_ns: u64) -> u64 {
        if self.started {
            now_ns.saturating_sub(self.last_ns)
        } else {
            0
        }
    }

    /// Account for a raw header received at `now_ns`.
    pub fn raw(&mut self, h: &RawHeader, now_ns: u64) -> Verdict {
        let f = Fields {
            first_seq: h.first_seq,
            count: h.count,
            flags: h.flags,
            stream_id: h.stream_id,
            rate_hz: h.rate_hz,
        };
        self.note(f, validate_raw(h), now_ns)
    }

    /// Account for a corrected header received at `now_ns`.
    pub fn corrected(&mut self, h: &CorrectedHeader, now_ns: u64) -> Verdict {
        let f = Fields {
            first_seq: h.first_seq,
            count: h.count,
            flags: h.flags,
            stream_id: h.stream_id,
            rate_hz: 0.0,
        };
        self.note(f, validate_corrected(h), now_ns)
    }

    /// End the open stream without its end marker (its publisher died); the number of
    /// samples it is accounted up to (its `next_seq`).
    pub fn end_without_marker(&mut self) -> u64 {
        self.c.end_of_stream_seen = true;
        self.c.faults.publishers_lost = self.c.faults.publishers_lost.saturating_add(1);
        self.c.next_seq
    }

    /// End the open stream without its end marker because `successor` took its
    /// place (its publisher died and a new one started): the messages of `successor`
    /// refused as interleaved in a row just before are taken out of the interleaving
    /// count (they were a restart; they show as the new stream's loss). The number
    /// of samples the old stream is accounted up to.
    pub fn end_for_successor(&mut self, successor: u64) -> u64 {
        let (id, messages, samples) = self.last_foreign;
        let f = &mut self.c.faults;
        if id == successor && f.interleaved_stream_id == Some(id) {
            f.interleaved_messages = f.interleaved_messages.saturating_sub(messages);
            f.interleaved_samples = f.interleaved_samples.saturating_sub(samples);
            f.interleaved_stream_id = match f.interleaved_messages {
                0 => None,
                _ => self.prev_foreign,
            };
        }
        self.last_foreign = (0, 0, 0);
        self.end_without_marker()
    }

    /// The largest forward jump believed at `now_ns`, samples: what the stream can
    /// have sent since the last accepted message at [`RATE_MARGIN`] times its declared
    /// rate (or [`MAX_RATE_HZ`]), plus [`CATCH_UP_S`] of backlog and
    /// [`SLACK_SAMPLES`].
    pub fn max_gap(&self, now_ns: u64) -> u64 {
        let rate = if self.rate_hz > 0.0 {
            (self.rate_hz * RATE_MARGIN).min(MAX_RATE_HZ)
        } else {
            MAX_RATE_HZ
        };
        let elapsed_s = self.silent_ns(now_ns) as f64 * 1e-9;
        // `as` saturates a float beyond u64 to u64::MAX.
        ((rate * (elapsed_s + CATCH_UP_S)).ceil() as u64).saturating_add(SLACK_SAMPLES)
    }

    fn note(&mut self, h: Fields, valid: Result<(), HeaderFault>, now_ns: u64) -> Verdict {
        if let Err(fault) = valid {
            let f = &mut self.c.faults;
            f.malformed_messages = f.malformed_messages.saturating_add(1);
            return Verdict::Refused(Refusal::Malformed(fault));
        }
        if let Some(refused) = self.follow(h, now_ns) {
            return refused;
        }
        let reach = self.c.next_seq.saturating_add(self.max_gap(now_ns));
        if h.flags & FLAG_END_OF_STREAM != 0 {
            self.end_marker(h, reach, now_ns)
        } else {
            self.data(h, reach, now_ns)
        }
    }

    /// Set the stream followed from the first message, or restart it after its end
    /// marker; refuse (`Some`) a message of another stream before that end.
    fn follow(&mut self, h: Fields, now_ns: u64) -> Option<Verdict> {
        let c = &mut self.c;
        if !self.started {
            self.started = true;
            c.stream_id = h.stream_id;
            c.first_seq_seen = Some(h.first_seq);
            c.next_seq = h.first_seq;
            self.last_ns = now_ns;
            self.rate_hz = h.rate_hz;
        } else if h.stream_id != c.stream_id {
            if !c.end_of_stream_seen {
                self.interleaved(h);
                return Some(Verdict::Refused(Refusal::Interleaved));
            }
            c.stream_restarts = c.stream_restarts.saturating_add(1);
            c.stream_id = h.stream_id;
            c.next_seq = 0;
            c.end_of_stream_seen = false;
            c.stream_samples = None;
            self.rate_hz = h.rate_hz;
        }
        None
    }

    /// Count a message of a foreign stream, and the run of them it continues.
    fn interleaved(&mut self, h: Fields) {
        let n = h.count as u64;
        let f = &mut self.c.faults;
        f.interleaved_messages = f.interleaved_messages.saturating_add(1);
        f.interleaved_samples = f.interleaved_samples.saturating_add(n);
        f.interleaved_stream_id = Some(h.stream_id);
        let (id, m, k) = self.last_foreign;
        self.last_foreign = if id == h.stream_id && m > 0 {
            (id, m + 1, k.saturating_add(n))
        } else {
            self.prev_foreign = (m > 0).then_some(id);
            (h.stream_id, 1, n)
        };
    }

    /// An end marker of the stream followed, `reach` the furthest sequence believed.
    fn end_marker(&mut self, h: Fields, reach: u64, now_ns: u64) -> Verdict {
        let c = &mut self.c;
        if c.end_of_stream_seen {
            return Verdict::RepeatedEnd;
        }
        if h.first_seq < c.next_seq || h.first_seq > reach {
            c.faults.implausible_end_markers = c.faults.implausible_end_markers.saturating_add(1);
            return Verdict::Refused(Refusal::ImplausibleEnd);
        }
        advance(c, h.first_seq, 0);
        c.end_of_stream_seen = true;
        c.stream_samples = Some(h.first_seq);
        if h.flags & FLAG_SOURCE_LOST != 0 {
            c.faults.publishers_lost = c.faults.publishers_lost.saturating_add(1);
        }
        self.last_ns = now_ns;
        Verdict::End
    }

    /// A data message of the stream followed, `reach` the furthest sequence believed.
    fn data(&mut self, h: Fields, reach: u64, now_ns: u64) -> Verdict {
        let c = &mut self.c;
        let n = h.count as u64;
        if h.first_seq < c.next_seq || c.end_of_stream_seen {
            c.out_of_order_messages = c.out_of_order_messages.saturating_add(1);
            c.out_of_order_samples = c.out_of_order_samples.saturating_add(n);
            return Verdict::Late(h.count as usize);
        }
        if h.first_seq > reach {
            c.faults.implausible_jumps = c.faults.implausible_jumps.saturating_add(1);
            return Verdict::Refused(Refusal::ImplausibleJump);
        }
        advance(c, h.first_seq, n);
        c.messages_received = c.messages_received.saturating_add(1);
        c.samples_received = c.samples_received.saturating_add(n);
        self.last_ns = now_ns;
        if h.rate_hz > 0.0 {
            self.rate_hz = h.rate_hz;
        }
        Verdict::InOrder(h.count as usize)
    }
}

/// Move the expected sequence to `first + n` (`first` ≥ `next_seq`, the sum checked
/// by the header validation), counting the gap before `first`.
fn advance(c: &mut StreamCounts, first: u64, n: u64) {
    let gap = first - c.next_seq;
    if gap > 0 {
        c.gaps = c.gaps.saturating_add(1);
        c.samples_lost = c.samples_lost.saturating_add(gap);
        c.largest_gap = c.largest_gap.max(gap);
    }
    c.next_seq = first.saturating_add(n);
}

#[cfg(test)]
mod tests;
