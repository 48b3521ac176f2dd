//! The sequence accounting of a client: what a stream of corrected headers says about
//! what this client received, missed and saw twice.

use crate::wire::{CorrectedHeader, BATCH_CAPACITY, FLAG_END_OF_STREAM};

/// What a [`super::CorrectedSubscriber`] has received and missed so far.
///
/// Loss is counted from the first sample this client saw, not from sequence 0: a
/// client that joins a running stream late did not lose the samples sent before it
/// joined, it never asked for them; [`SubscriberStats::first_seq_seen`] says how many
/// those were. After a stream restart (a new `stream_id` while this client listens)
/// the new stream is accounted from its sequence 0, since the client was there.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// Messages with samples received (end markers not counted).
    pub messages_received: u64,
    /// Samples received.
    pub samples_received: u64,
    /// Samples missing between the received messages (the sum of all gaps), counted
    /// from the first sample seen; a gap before the end marker counts too.
    pub samples_lost: u64,
    /// Places where the sequence jumped forward.
    pub gaps: u64,
    /// The largest gap, samples.
    pub largest_gap: u64,
    /// Messages whose first sequence number was behind what had already arrived.
    pub out_of_order_messages: u64,
    /// Sequence number of the first sample (or end marker) this client received:
    /// `Some(0)` for a client there from the start, larger for a late joiner (it
    /// missed that many samples before it joined); `None` before the first message.
    pub first_seq_seen: Option<u64>,
    /// `stream_id` of the stream followed now (0 before the first message).
    pub stream_id: u64,
    /// Times a new `stream_id` replaced the one followed (a restarted publisher).
    pub stream_restarts: u64,
    /// Whether the end marker of the current stream arrived.
    pub end_of_stream_seen: bool,
    /// Samples the current stream published in all, from its end marker.
    pub stream_samples: Option<u64>,
    /// The sequence number the next sample should have.
    pub next_seq: u64,
}

/// The accounting state behind [`SubscriberStats`].
#[derive(Debug, Default)]
pub(crate) struct Accounting {
    stats: SubscriberStats,
    started: bool,
}

impl Accounting {
    /// What has been counted.
    pub fn stats(&self) -> &SubscriberStats {
        &self.stats
    }

    /// Account for one received header; false for a repeat of an end marker already
    /// seen (the sender retries its marker until every subscriber has it, so a
    /// subscriber may get it twice).
    pub fn note(&mut self, h: &CorrectedHeader) -> bool {
        let s = &mut self.stats;
        if !self.started {
            self.started = true;
            s.stream_id = h.stream_id;
            s.first_seq_seen = Some(h.first_seq);
            s.next_seq = h.first_seq;
        } else if h.stream_id != s.stream_id {
            s.stream_restarts += 1;
            s.stream_id = h.stream_id;
            s.next_seq = 0;
            s.end_of_stream_seen = false;
            s.stream_samples = None;
        }
        if h.flags & FLAG_END_OF_STREAM != 0 {
            if s.end_of_stream_seen {
                return false;
            }
            s.end_of_stream_seen = true;
            s.stream_samples = Some(h.first_seq);
            account(s, h.first_seq, 0);
            return true;
        }
        let n = (h.count as usize).min(BATCH_CAPACITY) as u64;
        account(s, h.first_seq, n);
        s.messages_received += 1;
        s.samples_received += n;
        true
    }
}

/// A message starting at `first` with `n` samples (an end marker: `n` 0 and `first`
/// the stream's total).
fn account(s: &mut SubscriberStats, first: u64, n: u64) {
    if first > s.next_seq {
        let gap = first - s.next_seq;
        s.gaps += 1;
        s.samples_lost += gap;
        s.largest_gap = s.largest_gap.max(gap);
    } else if first < s.next_seq && n > 0 {
        s.out_of_order_messages += 1;
    }
    s.next_seq = s.next_seq.max(first + n);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(stream_id: u64, first_seq: u64, count: u32) -> CorrectedHeader {
        CorrectedHeader {
            stream_id,
            first_seq,
            count,
            ..Default::default()
        }
    }

    fn end(stream_id: u64, total: u64) -> CorrectedHeader {
        CorrectedHeader {
            flags: FLAG_END_OF_STREAM,
            ..batch(stream_id, total, 0)
        }
    }

    #[test]
    fn a_whole_stream_has_no_loss() {
        let mut a = Accounting::default();
        for h in [batch(7, 0, 4), batch(7, 4, 4), end(7, 8)] {
            assert!(a.note(&h));
        }
        let s = a.stats();
        assert_eq!((s.samples_received, s.samples_lost, s.gaps), (8, 0, 0));
        assert_eq!(s.first_seq_seen, Some(0));
        assert!(s.end_of_stream_seen);
        assert_eq!(s.stream_samples, Some(8));
    }

    #[test]
    fn a_late_joiner_counts_loss_from_its_first_sample() {
        let mut a = Accounting::default();
        for h in [batch(7, 100, 4), batch(7, 106, 4), end(7, 112)] {
            a.note(&h);
        }
        let s = a.stats();
        assert_eq!(s.first_seq_seen, Some(100));
        // 104..106 missed inside the stream, 110..112 before the end marker.
        assert_eq!((s.samples_lost, s.gaps, s.largest_gap), (4, 2, 2));
    }

    #[test]
    fn a_repeated_end_marker_is_skipped_and_a_late_message_is_out_of_order() {
        let mut a = Accounting::default();
        assert!(a.note(&batch(7, 0, 4)));
        assert!(a.note(&batch(7, 8, 4)));
        assert!(a.note(&batch(7, 4, 4)));
        assert!(a.note(&end(7, 12)));
        assert!(!a.note(&end(7, 12)));
        let s = a.stats();
        assert_eq!(s.out_of_order_messages, 1);
        assert_eq!(s.samples_lost, 4); // counted when the gap was seen
    }

    #[test]
    fn a_restarted_stream_is_accounted_from_zero() {
        let mut a = Accounting::default();
        for h in [batch(7, 50, 2), end(7, 52), batch(9, 3, 2)] {
            a.note(&h);
        }
        let s = a.stats();
        assert_eq!(s.stream_restarts, 1);
        assert_eq!(s.stream_id, 9);
        assert!(!s.end_of_stream_seen);
        assert_eq!(s.samples_lost, 3);
        assert_eq!(s.first_seq_seen, Some(50));
    }
}
