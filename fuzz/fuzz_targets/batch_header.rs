//! The batch-header validation and sequence accounting every reader of the pipeline
//! uses (`pipeline::stream_check`, docs/pipeline.md "Faults and security"): for any
//! stream of raw or corrected headers, nothing panics or wraps, every message is
//! classified once, and for the stream followed `samples_received + samples_lost`
//! spans the sequence from the first sample seen.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mimu::pipeline::stream_check::{StreamCheck, Verdict};
use mimu::wire::{CorrectedHeader, RawHeader};

/// Bytes per header taken from the input: the fields a sender controls.
const CHUNK: usize = 41;

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fuzz_target!(|data: &[u8]| {
    // The first byte chooses the stream: raw or corrected headers.
    let Some((&kind, rest)) = data.split_first() else {
        return;
    };
    let mut check = StreamCheck::default();
    let (mut messages, mut ends) = (0u64, 0u64);
    let mut now_ns = 0u64;
    for b in rest.chunks_exact(CHUNK) {
        // Small stream ids, so that a stream is followed and foreign ones appear.
        let stream_id = u64::from(b[40] % 4);
        let (first_seq, count, flags) = (u64_at(b, 0), u32_at(b, 8), u32_at(b, 12));
        now_ns = now_ns.saturating_add(u64_at(b, 24) % 1_000_000_000);
        let verdict = if kind % 2 == 0 {
            check.raw(
                &RawHeader {
                    first_seq,
                    count,
                    flags,
                    stream_id,
                    rate_hz: f64::from_bits(u64_at(b, 16)),
                    publish_ns: now_ns,
                    ..RawHeader::default()
                },
                now_ns,
            )
        } else {
            check.corrected(
                &CorrectedHeader {
                    first_seq,
                    count,
                    flags,
                    stream_id,
                    done_ns: now_ns,
                    method: u32_at(b, 32),
                    ..CorrectedHeader::default()
                },
                now_ns,
            )
        };
        if let Verdict::InOrder(n) = verdict {
            assert!((1..=1024).contains(&n), "in order with {n} samples");
        }
        if matches!(verdict, Verdict::End | Verdict::RepeatedEnd) {
            ends += 1;
        }
        messages += 1;
    }
    let k = check.counts();
    assert_eq!(
        k.messages_received + k.out_of_order_messages + k.faults.refused_messages() + ends,
        messages,
        "every message classified once"
    );
    if k.stream_restarts == 0 {
        if let Some(first) = k.first_seq_seen {
            assert_eq!(k.samples_received + k.samples_lost, k.next_seq - first);
        }
    }
});
