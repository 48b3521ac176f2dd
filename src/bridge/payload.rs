//! The bytes on the wire and their check on arrival.
//!
//! A message is the whole batch as it lies in shared memory (the layout of
//! docs/pipeline.md, "Wire format"): [`raw_bytes`] / [`corrected_bytes`] on the way out.
//! On the way in, [`check`] takes whatever arrived on a key and refuses it unless it
//! has the batch type's exact size and a header that [`StreamCheck`] accepts; it never
//! panics, whatever the bytes.

use super::StreamKind;
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::wire::{CorrectedBatch, CorrectedHeader, RawBatch, RawHeader};
use std::mem::size_of;

/// The bytes of a raw batch, all 36 928 (no padding: every field is a multiple of
/// its alignment, `wire`'s layout tests).
pub fn raw_bytes(b: &RawBatch) -> &[u8] {
    // SAFETY: RawBatch is `repr(C)` plain data without padding bytes (64-byte header
    // and arrays of u64/f32 whose sizes add up to the struct's size), so all its bytes
    // are initialised; the slice borrows `b` for its lifetime.
    unsafe {
        std::slice::from_raw_parts((b as *const RawBatch).cast::<u8>(), size_of::<RawBatch>())
    }
}

/// The bytes of a corrected batch, all 33 920 (no padding, as [`raw_bytes`]).
pub fn corrected_bytes(b: &CorrectedBatch) -> &[u8] {
    // SAFETY: as in `raw_bytes`: `repr(C)`, no padding, every byte initialised.
    unsafe {
        std::slice::from_raw_parts(
            (b as *const CorrectedBatch).cast::<u8>(),
            size_of::<CorrectedBatch>(),
        )
    }
}

/// A heap batch of all-zero bytes (`Box::new_zeroed` needs Rust 1.92; this crate
/// supports 1.89).
fn zeroed<T>() -> Box<T> {
    let layout = std::alloc::Layout::new::<T>();
    // SAFETY: T is RawBatch or CorrectedBatch (non-zero size; integers and floats,
    // valid as all zeros); the pointer comes from the global allocator with T's layout,
    // as `Box::from_raw` requires.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout).cast::<T>();
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(p)
    }
}

/// An all-zero raw batch on the heap (a valid batch: every field is a number).
pub fn zeroed_raw() -> Box<RawBatch> {
    zeroed()
}

/// An all-zero corrected batch on the heap.
pub fn zeroed_corrected() -> Box<CorrectedBatch> {
    zeroed()
}

/// Why a message was refused before its header was looked at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrongSize {
    /// Bytes that arrived.
    pub got: usize,
    /// The batch type's size.
    pub expected: usize,
}

/// The header at the start of `bytes` (which must be at least as long), copied out
/// of a buffer of any alignment.
fn read_header<H: Copy>(bytes: &[u8]) -> H {
    assert!(bytes.len() >= size_of::<H>());
    // SAFETY: the length is checked above; `read_unaligned` allows any alignment; H is
    // only ever RawHeader or CorrectedHeader, integers and floats valid for any bit
    // pattern.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<H>()) }
}

/// Check a message that arrived for stream `kind` at `now_ns`: its size, then its
/// header through the stream's accounting. `Err` for a wrong size (not seen by the
/// accounting); otherwise the accounting's verdict (which counts every refusal).
pub fn check(
    kind: StreamKind,
    bytes: &[u8],
    accounting: &mut StreamCheck,
    now_ns: u64,
) -> Result<Verdict, WrongSize> {
    let expected = kind.payload_bytes();
    if bytes.len() != expected {
        return Err(WrongSize {
            got: bytes.len(),
            expected,
        });
    }
    Ok(match kind {
        StreamKind::Raw => accounting.raw(&read_header::<RawHeader>(bytes), now_ns),
        StreamKind::Corrected => {
            accounting.corrected(&read_header::<CorrectedHeader>(bytes), now_ns)
        }
    })
}

/// `(first_seq, count, flags)` of a message already checked for its size.
pub fn sequence_of(kind: StreamKind, bytes: &[u8]) -> (u64, u32, u32) {
    match kind {
        StreamKind::Raw => {
            let h: RawHeader = read_header(bytes);
            (h.first_seq, h.count, h.flags)
        }
        StreamKind::Corrected => {
            let h: CorrectedHeader = read_header(bytes);
            (h.first_seq, h.count, h.flags)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::stream_check::Refusal;
    use crate::wire::{HeaderFault, FLAG_END_OF_STREAM};

    fn corrected(first_seq: u64, count: u32, flags: u32) -> Box<CorrectedBatch> {
        let mut b = zeroed_corrected();
        b.header.first_seq = first_seq;
        b.header.count = count;
        b.header.flags = flags;
        b.header.stream_id = 7;
        b
    }

    #[test]
    fn sizes_headers_and_sequence_are_checked() {
        let mut acc = StreamCheck::default();
        let good = corrected(0, 4, 0);
        let bytes = corrected_bytes(&good);
        assert_eq!(bytes.len(), 33_920);
        assert_eq!(
            check(StreamKind::Corrected, bytes, &mut acc, 1),
            Ok(Verdict::InOrder(4))
        );
        // One byte short, one too many, empty, the other stream's size.
        for len in [33_919, 0, 64] {
            assert_eq!(
                check(StreamKind::Corrected, &bytes[..len], &mut acc, 2),
                Err(WrongSize {
                    got: len,
                    expected: 33_920
                })
            );
        }
        let mut long = bytes.to_vec();
        long.push(0);
        assert!(check(StreamKind::Corrected, &long, &mut acc, 2).is_err());
        assert!(check(StreamKind::Raw, bytes, &mut acc, 2).is_err());
        // A malformed header (count beyond a batch) is refused and counted.
        let bad = corrected(4, 5000, 0);
        assert_eq!(
            check(StreamKind::Corrected, corrected_bytes(&bad), &mut acc, 3),
            Ok(Verdict::Refused(Refusal::Malformed(HeaderFault::Count(
                5000
            ))))
        );
        // A gap, then the end marker.
        let next = corrected(10, 2, 0);
        assert_eq!(
            check(StreamKind::Corrected, corrected_bytes(&next), &mut acc, 4),
            Ok(Verdict::InOrder(2))
        );
        let end = corrected(12, 0, FLAG_END_OF_STREAM);
        assert_eq!(
            check(StreamKind::Corrected, corrected_bytes(&end), &mut acc, 5),
            Ok(Verdict::End)
        );
        let c = acc.counts();
        assert_eq!((c.samples_received, c.samples_lost, c.gaps), (6, 6, 1));
        assert_eq!(c.faults.malformed_messages, 1);
        assert_eq!(
            sequence_of(StreamKind::Corrected, corrected_bytes(&next)),
            (10, 2, 0)
        );
    }

    #[test]
    fn an_unaligned_buffer_is_read_too() {
        let b = corrected(3, 1, 0);
        let mut buf = vec![0u8; 33_921];
        buf[1..].copy_from_slice(corrected_bytes(&b));
        let mut acc = StreamCheck::default();
        assert_eq!(
            check(StreamKind::Corrected, &buf[1..], &mut acc, 1),
            Ok(Verdict::InOrder(1))
        );
    }
}
