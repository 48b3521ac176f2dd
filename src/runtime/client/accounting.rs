//! The sequence accounting of a client: [`crate::pipeline::stream_check`] over the
//! corrected headers this client receives.

use crate::pipeline::clock;
use crate::pipeline::stream_check::{StreamCheck, StreamCounts, Verdict};
use crate::wire::CorrectedHeader;

/// What a [`super::CorrectedSubscriber`] has received, missed and refused so far (the
/// project's one accounting, [`StreamCounts`]).
///
/// Loss is counted from the first sample this client saw, not from sequence 0: a
/// client that joins a running stream late did not lose the samples sent before it
/// joined, it never asked for them; `first_seq_seen` says how many those were. After a
/// stream restart (a new `stream_id` after the end marker, while this client listens)
/// the new stream is accounted from its sequence 0, since the client was there. A
/// message of another `stream_id` before the end marker (a second publisher), a
/// malformed header or an implausible sequence is counted in `faults` and never
/// handed out.
pub type SubscriberStats = StreamCounts;

/// The accounting state behind [`SubscriberStats`].
#[derive(Debug, Default)]
pub(crate) struct Accounting {
    check: StreamCheck,
}

impl Accounting {
    /// What has been counted.
    pub fn stats(&self) -> &SubscriberStats {
        self.check.counts()
    }

    /// Account for one received header; whether to hand the message out: a batch in
    /// sequence or the end marker the first time. Refused messages, batches behind
    /// the sequence (duplicates) and a repeated end marker (the sender retries its
    /// marker until every subscriber has it) are counted and skipped.
    pub fn note(&mut self, h: &CorrectedHeader) -> bool {
        matches!(
            self.check.corrected(h, clock::now_ns()),
            Verdict::InOrder(_) | Verdict::End
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::FLAG_END_OF_STREAM;

    fn batch(stream_id: u64, first_seq: u64, count: u32) -> CorrectedHeader {
        CorrectedHeader {
            stream_id,
            first_seq,
            count,
            ..Default::default()
        }
    }

    #[test]
    fn a_client_hands_out_only_what_is_in_sequence() {
        let mut a = Accounting::default();
        assert!(a.note(&batch(7, 0, 4)));
        assert!(a.note(&batch(7, 8, 4)));
        assert!(!a.note(&batch(7, 4, 4)), "behind the sequence");
        assert!(!a.note(&batch(9, 12, 4)), "another stream");
        assert!(!a.note(&batch(7, 12, 5000)), "malformed");
        let end = CorrectedHeader {
            flags: FLAG_END_OF_STREAM,
            ..batch(7, 12, 0)
        };
        assert!(a.note(&end));
        assert!(!a.note(&end), "a repeated end marker");
        let s = a.stats();
        assert_eq!((s.samples_received, s.samples_lost), (8, 4));
        assert_eq!(s.out_of_order_messages, 1);
        assert_eq!(s.faults.interleaved_messages, 1);
        assert_eq!(s.faults.malformed_messages, 1);
        assert_eq!(s.stream_samples, Some(12));
    }
}
