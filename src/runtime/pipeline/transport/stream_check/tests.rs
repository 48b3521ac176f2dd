use super::*;
use crate::wire::{FLAG_FILE_TIME, FLAG_RAW_UNITS};
use proptest::prelude::*;

const S: u64 = 0x5eed;

fn raw(stream_id: u64, first_seq: u64, count: u32) -> RawHeader {
    RawHeader {
        stream_id,
        first_seq,
        count,
        rate_hz: 1000.0,
        ..Default::default()
    }
}

fn raw_end(stream_id: u64, total: u64) -> RawHeader {
    RawHeader {
        flags: FLAG_END_OF_STREAM,
        ..raw(stream_id, total, 0)
    }
}

fn feed(c: &mut StreamCheck, hs: &[RawHeader]) -> Vec<Verdict> {
    hs.iter().map(|h| c.raw(h, 0)).collect()
}

#[test]
fn a_whole_stream_has_no_loss_and_a_late_joiner_counts_from_its_first_sample() {
    let mut c = StreamCheck::default();
    let v = feed(&mut c, &[raw(S, 0, 4), raw(S, 4, 4), raw_end(S, 8)]);
    assert_eq!(v, [Verdict::InOrder(4), Verdict::InOrder(4), Verdict::End]);
    let k = c.counts();
    assert_eq!((k.samples_received, k.samples_lost, k.gaps), (8, 0, 0));
    assert_eq!((k.first_seq_seen, k.stream_samples), (Some(0), Some(8)));
    assert!(k.faults.fault_list(Reader::Monitor).is_empty());

    let mut late = StreamCheck::default();
    feed(
        &mut late,
        &[raw(S, 100, 4), raw(S, 106, 4), raw_end(S, 112)],
    );
    let k = late.counts();
    assert_eq!(k.first_seq_seen, Some(100));
    assert_eq!((k.samples_lost, k.gaps, k.largest_gap), (4, 2, 2));
}

// Defect: a count above 1024 was cut to 1024 silently (and the monitor added the
// unclamped count); a count of 0, unknown flags or a sequence overflow went through.
#[test]
fn malformed_headers_are_refused_and_counted_apart_from_loss() {
    let mut c = StreamCheck::default();
    let mut unknown_flag = raw(S, 8, 4);
    unknown_flag.flags = 1 << 9;
    let mut nan_rate = raw(S, 8, 4);
    nan_rate.rate_hz = f64::NAN;
    let mut end_with_count = raw_end(S, 8);
    end_with_count.count = 3;
    let v = feed(
        &mut c,
        &[
            raw(S, 0, 4),
            raw(S, 4, u32::MAX),
            raw(S, 4, 1025),
            raw(S, 4, 0),
            unknown_flag,
            nan_rate,
            end_with_count,
            raw(S, u64::MAX - 1, 4),
            raw(S, 4, 4),
            raw_end(S, 8),
        ],
    );
    assert!(v[1..8]
        .iter()
        .all(|v| matches!(v, Verdict::Refused(Refusal::Malformed(_)))));
    let k = c.counts();
    assert_eq!(k.faults.malformed_messages, 7);
    assert_eq!((k.samples_received, k.samples_lost), (8, 0));
    let f = k.faults.fault_list(Reader::Compensator);
    assert!(
        matches!(
            f.as_slice(),
            [Fault::Stream {
                reader: Reader::Compensator,
                fault: StreamFault::Malformed { messages: 7 },
            }]
        ),
        "{f:?}"
    );
}

// Defect: two 2^63 gaps wrapped the loss counter to 0.
#[test]
fn an_implausible_jump_is_a_fault_not_loss_and_nothing_wraps() {
    let mut c = StreamCheck::default();
    let v = feed(
        &mut c,
        &[
            raw(S, 0, 4),
            raw(S, 1 << 63, 4),
            raw(S, 4, 4),
            raw(S, (1 << 63) + 8, 4),
            raw(S, 8, 4),
            raw_end(S, 12),
        ],
    );
    assert_eq!(v[1], Verdict::Refused(Refusal::ImplausibleJump));
    assert_eq!(v[3], Verdict::Refused(Refusal::ImplausibleJump));
    let k = c.counts();
    assert_eq!((k.samples_received, k.samples_lost, k.gaps), (12, 0, 0));
    assert_eq!(k.faults.implausible_jumps, 2);
    // A gap the rate allows is loss.
    let mut ok = StreamCheck::default();
    feed(&mut ok, &[raw(S, 0, 4), raw(S, 5000, 4)]);
    assert_eq!(ok.counts().samples_lost, 4996);
}

// Defect: one foreign stream_id restarted the sequence (210 lost of 210); a garbage
// end marker was trusted (1.8e19 lost).
#[test]
fn a_foreign_stream_and_a_garbage_end_marker_leave_the_stream_intact() {
    let mut c = StreamCheck::default();
    let v = feed(
        &mut c,
        &[
            raw(S, 0, 10),
            raw(99, 0, 10),
            raw(S, 10, 10),
            raw_end(S, u64::MAX - 5),
            raw_end(S, 3),
            raw(S, 20, 10),
            raw_end(S, 30),
            raw_end(S, 30),
        ],
    );
    assert_eq!(v[1], Verdict::Refused(Refusal::Interleaved));
    assert_eq!(v[3], Verdict::Refused(Refusal::ImplausibleEnd));
    assert_eq!(v[4], Verdict::Refused(Refusal::ImplausibleEnd));
    assert_eq!(v[6], Verdict::End);
    assert_eq!(v[7], Verdict::RepeatedEnd);
    let k = c.counts();
    assert_eq!(
        (k.samples_received, k.samples_lost, k.stream_restarts),
        (30, 0, 0)
    );
    assert_eq!(k.faults.interleaved_stream_id, Some(99));
    assert_eq!(
        (
            k.faults.interleaved_messages,
            k.faults.implausible_end_markers
        ),
        (1, 2)
    );
    let f = k.faults.fault_list(Reader::Monitor);
    assert!(
        matches!(
            f.as_slice(),
            [
                Fault::Stream {
                    fault: StreamFault::Interleaved {
                        messages: 1,
                        stream_id: 99,
                        ..
                    },
                    ..
                },
                Fault::Stream {
                    fault: StreamFault::ImplausibleEndMarkers { markers: 2 },
                    ..
                },
            ]
        ),
        "{f:?}"
    );
    // The sentence names the stream id in hex and the reader.
    assert!(f[0]
        .to_string()
        .contains("0000000000000063 interleaved with the stream followed at the monitor"));
}

#[test]
fn a_new_stream_after_the_end_is_a_restart_from_zero() {
    let mut c = StreamCheck::default();
    let v = feed(&mut c, &[raw(S, 50, 2), raw_end(S, 52), raw(9, 3, 2)]);
    assert_eq!(v[2], Verdict::InOrder(2));
    let k = c.counts();
    assert_eq!((k.stream_restarts, k.stream_id, k.samples_lost), (1, 9, 3));
    assert!(!k.end_of_stream_seen && c.is_open());
}

#[test]
fn a_late_message_is_out_of_order_and_not_received_twice() {
    let mut c = StreamCheck::default();
    let v = feed(
        &mut c,
        &[raw(S, 0, 4), raw(S, 8, 4), raw(S, 4, 4), raw(S, 4, 4)],
    );
    assert_eq!(v[2], Verdict::Late(4));
    let k = c.counts();
    assert_eq!((k.samples_received, k.samples_lost), (8, 4));
    assert_eq!((k.out_of_order_messages, k.out_of_order_samples), (2, 8));
}

#[test]
fn a_lost_source_ends_the_stream_and_is_a_fault() {
    let mut c = StreamCheck::default();
    feed(&mut c, &[raw(S, 0, 4)]);
    assert!(c.is_open());
    assert_eq!(c.end_without_marker(), 4);
    assert!(!c.is_open());
    assert_eq!(c.counts().faults.publishers_lost, 1);
    let mut m = StreamCheck::default();
    let end = CorrectedHeader {
        stream_id: S,
        first_seq: 0,
        flags: FLAG_END_OF_STREAM | FLAG_SOURCE_LOST,
        ..Default::default()
    };
    assert_eq!(m.corrected(&end, 0), Verdict::End);
    assert_eq!(m.counts().faults.publishers_lost, 1);
    let data = CorrectedHeader {
        flags: FLAG_SOURCE_LOST,
        count: 1,
        ..end
    };
    assert!(matches!(m.corrected(&data, 0), Verdict::Refused(_)));
}

#[test]
fn the_bound_follows_the_declared_rate_and_time() {
    let mut c = StreamCheck::default();
    c.raw(&raw(S, 0, 1), 0);
    let at_once = c.max_gap(0);
    assert_eq!(at_once, (4000.0 * CATCH_UP_S) as u64 + SLACK_SAMPLES);
    assert_eq!(c.max_gap(2_000_000_000), at_once + 8000);
    // Unpaced: the stated bound.
    let mut u = StreamCheck::default();
    u.raw(
        &RawHeader {
            rate_hz: 0.0,
            ..raw(S, 0, 1)
        },
        0,
    );
    assert_eq!(
        u.max_gap(0),
        (MAX_RATE_HZ * CATCH_UP_S) as u64 + SLACK_SAMPLES
    );
}

/// A header of any content.
fn any_header() -> impl Strategy<Value = RawHeader> {
    (
        prop_oneof![Just(S), Just(7u64), any::<u64>()],
        prop_oneof![0..5000u64, any::<u64>()],
        prop_oneof![0..1100u32, any::<u32>()],
        prop_oneof![
            Just(0u32),
            Just(FLAG_END_OF_STREAM),
            Just(FLAG_FILE_TIME),
            any::<u32>()
        ],
        prop_oneof![Just(1000.0f64), Just(0.0), any::<f64>()],
    )
        .prop_map(|(stream_id, first_seq, count, flags, rate_hz)| RawHeader {
            stream_id,
            first_seq,
            count,
            flags,
            rate_hz,
            ..Default::default()
        })
}

/// A header that is certainly refused while stream `S` is open at `next` (`next` ≥ 1
/// and small): kind `k` of seven, its numbers from `x`.
fn hostile_header(next: u64, k: u8, x: u64) -> RawHeader {
    let far = (1u64 << 40) + x % (u64::MAX / 2);
    match k % 7 {
        0 => raw(S, next, 1025 + (x % (u32::MAX as u64 - 1025)) as u32),
        1 => raw(S, next, 0),
        2 => RawHeader {
            // Bits 6 ..= 31: none is defined for a raw header (bit 4 is FLAG_TEMPERATURE,
            // bit 5 FLAG_SI_UNITS).
            flags: 1 << (6 + x % 26),
            ..raw(S, next, 4)
        },
        3 => raw(if x == S { S + 1 } else { x }, next, 4),
        4 => raw(S, far, 4),
        5 => raw_end(S, far),
        _ => raw_end(S, x % next),
    }
}

proptest! {
    /// Any headers at all: nothing panics or wraps, each message is counted once,
    /// and received + lost spans the sequence followed.
    #[test]
    fn every_message_is_counted_once_and_the_span_adds_up(hs in prop::collection::vec(any_header(), 0..60)) {
        let mut c = StreamCheck::default();
        let mut ends = 0u64;
        for (i, h) in hs.iter().enumerate() {
            if matches!(c.raw(h, i as u64 * 1_000_000), Verdict::End | Verdict::RepeatedEnd) {
                ends += 1;
            }
        }
        let k = c.counts();
        prop_assert_eq!(
            k.messages_received + k.out_of_order_messages + k.faults.refused_messages() + ends,
            hs.len() as u64
        );
        if k.stream_restarts == 0 {
            if let Some(first) = k.first_seq_seen {
                prop_assert_eq!(k.samples_received + k.samples_lost, k.next_seq - first);
            }
        }
    }

    /// A legitimate stream with random losses, with certainly-bad messages mixed in:
    /// its figures are exactly what it would have without them, and every bad
    /// message is counted as refused.
    #[test]
    fn hostile_messages_never_change_the_legitimate_figures(
        batches in prop::collection::vec(
            (1u32..=1024, any::<bool>(), prop::option::of((any::<u8>(), any::<u64>()))),
            1..40,
        ),
    ) {
        let mut c = StreamCheck::default();
        let (mut next, mut received, mut lost, mut hostile) = (0u64, 0u64, 0u64, 0u64);
        for (i, &(n, delivered, attack)) in batches.iter().enumerate() {
            // The first batch is always delivered: it sets where accounting starts.
            if delivered || i == 0 {
                prop_assert_eq!(c.raw(&raw(S, next, n), 0), Verdict::InOrder(n as usize));
                received += n as u64;
            } else {
                lost += n as u64;
            }
            next += n as u64;
            if let Some((k, x)) = attack {
                let h = hostile_header(c.counts().next_seq, k, x);
                prop_assert!(matches!(c.raw(&h, 0), Verdict::Refused(_)), "{:?}", h);
                hostile += 1;
            }
        }
        prop_assert_eq!(c.raw(&raw_end(S, next), 0), Verdict::End);
        let k = c.counts();
        prop_assert_eq!((k.samples_received, k.samples_lost), (received, lost));
        prop_assert_eq!(k.faults.refused_messages(), hostile);
        prop_assert_eq!(k.stream_samples, Some(next));
    }
}

#[test]
fn corrected_headers_accept_their_own_flags() {
    let mut c = StreamCheck::default();
    let h = CorrectedHeader {
        stream_id: S,
        count: 3,
        flags: FLAG_RAW_UNITS | FLAG_FILE_TIME,
        ..Default::default()
    };
    assert_eq!(c.corrected(&h, 0), Verdict::InOrder(3));
    let raw_with_raw_units = RawHeader {
        flags: FLAG_RAW_UNITS,
        ..raw(S, 3, 1)
    };
    assert!(matches!(
        StreamCheck::default().raw(&raw_with_raw_units, 0),
        Verdict::Refused(Refusal::Malformed(HeaderFault::Flags(_)))
    ));
}

#[test]
fn loss_from_zero_adds_what_a_late_joiner_missed_as_one_gap() {
    let mut c = StreamCheck::default();
    feed(&mut c, &[raw(S, 100, 4), raw(S, 106, 4)]);
    assert_eq!(c.counts().loss_from_zero(), (102, 2));
    let mut on_time = StreamCheck::default();
    feed(&mut on_time, &[raw(S, 0, 4), raw(S, 6, 4)]);
    assert_eq!(on_time.counts().loss_from_zero(), (2, 1));
}

#[test]
fn a_successor_refused_meanwhile_is_not_counted_as_interleaved() {
    let mut c = StreamCheck::default();
    let v = feed(
        &mut c,
        &[
            raw(S, 0, 4),
            raw(98, 0, 4),
            raw(99, 0, 4),
            raw(99, 4, 4),
            raw(99, 8, 4),
        ],
    );
    assert!(v[1..]
        .iter()
        .all(|v| *v == Verdict::Refused(Refusal::Interleaved)));
    assert_eq!(c.end_for_successor(99), 4);
    let f = &c.counts().faults;
    // Stream 98 stays an interleaving fault; 99 was the successor.
    assert_eq!((f.interleaved_messages, f.interleaved_samples), (1, 4));
    assert_eq!(f.interleaved_stream_id, Some(98));
    assert_eq!(f.publishers_lost, 1);
    assert_eq!(c.raw(&raw(99, 12, 4), 0), Verdict::InOrder(4));
    assert_eq!(c.counts().stream_restarts, 1);
}
