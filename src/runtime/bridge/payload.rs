//! The bytes on the wire and their check on arrival.
//!
//! A message is a batch **packed**: the batch's documented layout (docs/pipeline.md,
//! "Wire format") with every array cut to its first `count` elements. In order:
//!
//! - the header's bytes as they are (raw 64, corrected 128);
//! - raw: `sample_ns` (`u64`), `gyro_raw` x, y, z, `accel_raw` x, y, z (`f32`), and
//!   `temp_c` (`f32`) only when the header has [`FLAG_TEMPERATURE`]: 8 + 24 (+ 4)
//!   bytes per sample;
//! - corrected: `sample_ns` (`u64`), `gyro_rad_s` x, y, z, `accel_m_s2` x, y, z
//!   (`f32`), `status` (`u8`): 33 bytes per sample.
//!
//! So a raw batch of 1 is 96 bytes (100 with temperature), a corrected batch of 1 is
//! 161, a full batch of 1024 is the whole batch (raw 36 928 with temperature, 32 832
//! without; corrected 33 920) and an end marker is its header alone. The values are
//! copied as plain slices of the batch's bytes (little-endian, the host's order),
//! never converted: still the documented batch bytes, not re-encoded.
//!
//! Out: [`pack`] (of [`raw_bytes`] / [`corrected_bytes`]). In: [`check`] takes
//! whatever arrived on a key and refuses it unless it holds a whole header, the header
//! passes the stream's header check, and its length is exactly [`packed_len`] of the
//! header's `count` and flags — all before anything else of it is used; [`scatter`]
//! then writes every byte of the batch (the elements past `count` zeroed). Neither
//! panics, whatever the bytes.

use super::StreamKind;
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::wire::{
    validate_corrected, validate_raw, CorrectedBatch, CorrectedHeader, RawBatch, RawHeader,
    BATCH_CAPACITY, FLAG_TEMPERATURE,
};
use std::fmt;
use std::mem::{offset_of, size_of, MaybeUninit};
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

/// One array of a batch: where it starts in the batch, the bytes of one element, and
/// whether it travels only with [`FLAG_TEMPERATURE`].
#[derive(Debug, Clone, Copy)]
struct Array {
    offset: usize,
    elem: usize,
    temperature_only: bool,
}

const fn array(offset: usize, elem: usize) -> Array {
    Array {
        offset,
        elem,
        temperature_only: false,
    }
}

const F32_AXIS: usize = 4 * BATCH_CAPACITY;

/// A raw batch's arrays in layout order.
const RAW_ARRAYS: [Array; 8] = [
    array(offset_of!(RawBatch, sample_ns), 8),
    array(offset_of!(RawBatch, gyro_raw), 4),
    array(offset_of!(RawBatch, gyro_raw) + F32_AXIS, 4),
    array(offset_of!(RawBatch, gyro_raw) + 2 * F32_AXIS, 4),
    array(offset_of!(RawBatch, accel_raw), 4),
    array(offset_of!(RawBatch, accel_raw) + F32_AXIS, 4),
    array(offset_of!(RawBatch, accel_raw) + 2 * F32_AXIS, 4),
    Array {
        offset: offset_of!(RawBatch, temp_c),
        elem: 4,
        temperature_only: true,
    },
];

/// A corrected batch's arrays in layout order.
const CORRECTED_ARRAYS: [Array; 8] = [
    array(offset_of!(CorrectedBatch, sample_ns), 8),
    array(offset_of!(CorrectedBatch, gyro_rad_s), 4),
    array(offset_of!(CorrectedBatch, gyro_rad_s) + F32_AXIS, 4),
    array(offset_of!(CorrectedBatch, gyro_rad_s) + 2 * F32_AXIS, 4),
    array(offset_of!(CorrectedBatch, accel_m_s2), 4),
    array(offset_of!(CorrectedBatch, accel_m_s2) + F32_AXIS, 4),
    array(offset_of!(CorrectedBatch, accel_m_s2) + 2 * F32_AXIS, 4),
    array(offset_of!(CorrectedBatch, status), 1),
];

fn arrays(kind: StreamKind) -> &'static [Array; 8] {
    match kind {
        StreamKind::Raw => &RAW_ARRAYS,
        StreamKind::Corrected => &CORRECTED_ARRAYS,
    }
}

/// Bytes of a stream's header (raw 64, corrected 128).
pub fn header_len(kind: StreamKind) -> usize {
    match kind {
        StreamKind::Raw => size_of::<RawHeader>(),
        StreamKind::Corrected => size_of::<CorrectedHeader>(),
    }
}

fn travels(a: &Array, flags: u32) -> bool {
    !a.temperature_only || flags & FLAG_TEMPERATURE != 0
}

/// Bytes of a packed message of `count` samples with these header flags: the header,
/// then `count` elements of each array that travels (`temp_c` only with
/// [`FLAG_TEMPERATURE`]). `count` above [`BATCH_CAPACITY`] is taken as the capacity.
pub fn packed_len(kind: StreamKind, count: usize, flags: u32) -> usize {
    let n = count.min(BATCH_CAPACITY);
    header_len(kind)
        + arrays(kind)
            .iter()
            .filter(|a| travels(a, flags))
            .map(|a| a.elem * n)
            .sum::<usize>()
}

/// `(count, flags)` at offsets 16 and 20 of either header (`bytes` holds a header).
fn count_and_flags(bytes: &[u8]) -> (u32, u32) {
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .and_then(|b| b.try_into().ok())
            .map_or(0, u32::from_ne_bytes)
    };
    (word(16), word(20))
}

/// Pack the whole batch `batch` (its [`raw_bytes`] or [`corrected_bytes`]) into `out`
/// (cleared first): its header, then the first `count` elements of each array that
/// travels. A `count` beyond the capacity packs the whole arrays (the exporter only
/// packs batches its accounting accepted).
pub fn pack(kind: StreamKind, batch: &[u8], out: &mut Vec<u8>) {
    out.clear();
    let h = header_len(kind).min(batch.len());
    out.extend_from_slice(&batch[..h]);
    let (count, flags) = count_and_flags(batch);
    let n = (count as usize).min(BATCH_CAPACITY);
    for a in arrays(kind).iter().filter(|a| travels(a, flags)) {
        if let Some(part) = batch.get(a.offset..a.offset + a.elem * n) {
            out.extend_from_slice(part);
        }
    }
}

/// Why a message was refused for its length (not seen by the accounting).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrongSize {
    /// Bytes that arrived.
    pub got: usize,
    /// Bytes it should have had: the header's for a message too short for one, else
    /// [`packed_len`] of the header's `count` and flags.
    pub expected: usize,
    /// The header's `count` and flags (`None`: shorter than a header).
    pub header: Option<(u32, u32)>,
}

impl fmt::Display for WrongSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.header {
            None => write!(
                f,
                "{} bytes, shorter than the {}-byte header",
                self.got, self.expected
            ),
            Some((count, flags)) => write!(
                f,
                "{} bytes, but its header's count {count}{} makes a packed message of {} bytes",
                self.got,
                if flags & FLAG_TEMPERATURE != 0 {
                    " with temperature"
                } else {
                    ""
                },
                self.expected
            ),
        }
    }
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

/// Whether `bytes` holds a header, and then that its length is the packed length of
/// the header's `count` and flags. Only for a header that passed its header check
/// (so `count` is 0 ..= [`BATCH_CAPACITY`]).
fn length_check(kind: StreamKind, bytes: &[u8]) -> Result<(), WrongSize> {
    let (count, flags) = count_and_flags(bytes);
    let expected = packed_len(kind, count as usize, flags);
    if bytes.len() != expected {
        return Err(WrongSize {
            got: bytes.len(),
            expected,
            header: Some((count, flags)),
        });
    }
    Ok(())
}

fn short(kind: StreamKind, bytes: &[u8]) -> Option<WrongSize> {
    (bytes.len() < header_len(kind)).then(|| WrongSize {
        got: bytes.len(),
        expected: header_len(kind),
        header: None,
    })
}

/// Check a message that arrived for stream `kind` at `now_ns`, before anything of it
/// is trusted: a whole header, then the header check (a header it fails, e.g. a
/// `count` outside 1 ..= 1024, goes to the accounting, which refuses and counts it as
/// malformed), then the length the header's `count` and flags make ([`packed_len`]),
/// then the accounting's verdict on the sequence. `Err` for a wrong length (not seen
/// by the accounting); otherwise the accounting's verdict (which counts every
/// refusal).
pub fn check(
    kind: StreamKind,
    bytes: &[u8],
    accounting: &mut StreamCheck,
    now_ns: u64,
) -> Result<Verdict, WrongSize> {
    if let Some(e) = short(kind, bytes) {
        return Err(e);
    }
    Ok(match kind {
        StreamKind::Raw => {
            let h = read_header::<RawHeader>(bytes);
            if validate_raw(&h).is_ok() {
                length_check(kind, bytes)?;
            }
            accounting.raw(&h, now_ns)
        }
        StreamKind::Corrected => {
            let h = read_header::<CorrectedHeader>(bytes);
            if validate_corrected(&h).is_ok() {
                length_check(kind, bytes)?;
            }
            accounting.corrected(&h, now_ns)
        }
    })
}

/// Write the batch of the packed message `packed` into `dst` (a whole batch of
/// `kind`, e.g. a loaned, uninitialised iceoryx2 payload): every byte of it, the
/// header and the first `count` elements of each array from `packed`, everything
/// else zero (`temp_c` too when the header has no [`FLAG_TEMPERATURE`]). `Err`, with
/// `dst` not fully written, unless `packed` has a header with `count` at most
/// [`BATCH_CAPACITY`] and exactly its packed length, and `dst` a batch's size.
pub fn scatter(
    kind: StreamKind,
    packed: &[u8],
    dst: &mut [MaybeUninit<u8>],
) -> Result<(), WrongSize> {
    if let Some(e) = short(kind, packed) {
        return Err(e);
    }
    let (count, flags) = count_and_flags(packed);
    if count as usize > BATCH_CAPACITY || dst.len() != kind.batch_bytes() {
        return Err(WrongSize {
            got: packed.len(),
            expected: packed_len(kind, count as usize, flags),
            header: Some((count, flags)),
        });
    }
    length_check(kind, packed)?;
    let n = count as usize;
    let copy = |dst: &mut [MaybeUninit<u8>], src: &[u8]| {
        dst.iter_mut().zip(src).for_each(|(d, s)| {
            d.write(*s);
        });
    };
    let zero = |dst: &mut [MaybeUninit<u8>]| {
        dst.iter_mut().for_each(|d| {
            d.write(0);
        });
    };
    let h = header_len(kind);
    copy(&mut dst[..h], &packed[..h]);
    let mut at = h;
    for a in arrays(kind) {
        let whole = &mut dst[a.offset..a.offset + a.elem * BATCH_CAPACITY];
        let (valid, rest) = whole.split_at_mut(if travels(a, flags) { a.elem * n } else { 0 });
        copy(valid, &packed[at..at + valid.len()]);
        at += valid.len();
        zero(rest);
    }
    Ok(())
}

/// A packed raw message unpacked into a heap batch ([`scatter`]).
pub fn unpack_raw(packed: &[u8]) -> Result<Box<RawBatch>, WrongSize> {
    let mut b = zeroed_raw();
    // SAFETY: the box's bytes are initialised (zeroed), so viewing them as
    // `MaybeUninit<u8>` is sound; `scatter` writes only plain bytes into a batch of
    // integers and floats (valid for any bit pattern); the view ends before `b` is used.
    let dst = unsafe {
        std::slice::from_raw_parts_mut(
            (&mut *b as *mut RawBatch).cast::<MaybeUninit<u8>>(),
            size_of::<RawBatch>(),
        )
    };
    scatter(StreamKind::Raw, packed, dst)?;
    Ok(b)
}

/// A packed corrected message unpacked into a heap batch ([`scatter`]).
pub fn unpack_corrected(packed: &[u8]) -> Result<Box<CorrectedBatch>, WrongSize> {
    let mut b = zeroed_corrected();
    // SAFETY: as in `unpack_raw`.
    let dst = unsafe {
        std::slice::from_raw_parts_mut(
            (&mut *b as *mut CorrectedBatch).cast::<MaybeUninit<u8>>(),
            size_of::<CorrectedBatch>(),
        )
    };
    scatter(StreamKind::Corrected, packed, dst)?;
    Ok(b)
}

/// A raw batch packed ([`pack`]) into a new buffer.
pub fn packed_raw(b: &RawBatch) -> Vec<u8> {
    let mut out = Vec::new();
    pack(StreamKind::Raw, raw_bytes(b), &mut out);
    out
}

/// A corrected batch packed ([`pack`]) into a new buffer.
pub fn packed_corrected(b: &CorrectedBatch) -> Vec<u8> {
    let mut out = Vec::new();
    pack(StreamKind::Corrected, corrected_bytes(b), &mut out);
    out
}

/// `(first_seq, count, flags)` of a message that holds a header (0s otherwise).
pub fn sequence_of(kind: StreamKind, bytes: &[u8]) -> (u64, u32, u32) {
    if bytes.len() < header_len(kind) {
        return (0, 0, 0);
    }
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

    /// A corrected batch whose every element (valid or not) is distinct and non-zero.
    fn corrected(first_seq: u64, count: u32, flags: u32) -> Box<CorrectedBatch> {
        let mut b = zeroed_corrected();
        b.header.first_seq = first_seq;
        b.header.count = count;
        b.header.flags = flags;
        b.header.stream_id = 7;
        b.header.raw_publish_ns = 11;
        b.header.coeffs_id = 0xc0ef;
        for i in 0..BATCH_CAPACITY {
            b.sample_ns[i] = 1_000 + i as u64;
            for k in 0..3 {
                b.gyro_rad_s[k][i] = (i * 3 + k) as f32 + 0.5;
                b.accel_m_s2[k][i] = -((i * 3 + k) as f32) - 0.25;
            }
            b.status[i] = (i % 15) as u8 + 1;
        }
        b
    }

    fn raw(first_seq: u64, count: u32, flags: u32) -> Box<RawBatch> {
        let mut b = zeroed_raw();
        b.header.first_seq = first_seq;
        b.header.count = count;
        b.header.flags = flags;
        b.header.stream_id = 9;
        b.header.rate_hz = 1e4;
        for i in 0..BATCH_CAPACITY {
            b.sample_ns[i] = 5_000 + i as u64;
            for k in 0..3 {
                b.gyro_raw[k][i] = (i * 3 + k) as f32 + 0.125;
                b.accel_raw[k][i] = (i * 3 + k) as f32 - 0.75;
            }
            b.temp_c[i] = 20.0 + i as f32 / 64.0;
        }
        b
    }

    /// The batch with every element past `count` zeroed (and `temp_c` too without
    /// the flag): what an import must give.
    fn cut_corrected(b: &CorrectedBatch) -> Box<CorrectedBatch> {
        let mut c = zeroed_corrected();
        let n = b.header.count as usize;
        c.header = b.header;
        c.sample_ns[..n].copy_from_slice(&b.sample_ns[..n]);
        for k in 0..3 {
            c.gyro_rad_s[k][..n].copy_from_slice(&b.gyro_rad_s[k][..n]);
            c.accel_m_s2[k][..n].copy_from_slice(&b.accel_m_s2[k][..n]);
        }
        c.status[..n].copy_from_slice(&b.status[..n]);
        c
    }

    fn cut_raw(b: &RawBatch) -> Box<RawBatch> {
        let mut c = zeroed_raw();
        let n = b.header.count as usize;
        c.header = b.header;
        c.sample_ns[..n].copy_from_slice(&b.sample_ns[..n]);
        for k in 0..3 {
            c.gyro_raw[k][..n].copy_from_slice(&b.gyro_raw[k][..n]);
            c.accel_raw[k][..n].copy_from_slice(&b.accel_raw[k][..n]);
        }
        if b.header.flags & FLAG_TEMPERATURE != 0 {
            c.temp_c[..n].copy_from_slice(&b.temp_c[..n]);
        }
        c
    }

    #[test]
    fn the_arrays_tile_each_batch_after_its_header() {
        for kind in StreamKind::ALL {
            let mut at = header_len(kind);
            for a in arrays(kind) {
                assert_eq!(a.offset, at, "{kind}");
                at += a.elem * BATCH_CAPACITY;
            }
            assert_eq!(at, kind.batch_bytes(), "{kind}");
        }
    }

    #[test]
    fn packed_sizes_are_as_documented() {
        use StreamKind::{Corrected, Raw};
        assert_eq!(packed_len(Corrected, 1, 0), 161);
        assert_eq!(packed_len(Raw, 1, 0), 96);
        assert_eq!(packed_len(Raw, 1, FLAG_TEMPERATURE), 100);
        assert_eq!(packed_len(Corrected, 1024, 0), 33_920);
        assert_eq!(packed_len(Raw, 1024, FLAG_TEMPERATURE), 36_928);
        assert_eq!(packed_len(Raw, 1024, 0), 32_832);
        assert_eq!(packed_len(Corrected, 0, FLAG_END_OF_STREAM), 128);
        assert_eq!(packed_len(Raw, 0, FLAG_END_OF_STREAM), 64);
    }

    #[test]
    fn pack_then_unpack_gives_the_first_count_elements() {
        for count in [1u32, 7, 1024] {
            let b = corrected(40, count, 0);
            let p = packed_corrected(&b);
            assert_eq!(
                p.len(),
                packed_len(StreamKind::Corrected, count as usize, 0)
            );
            let u = unpack_corrected(&p).unwrap();
            assert_eq!(corrected_bytes(&u), corrected_bytes(&cut_corrected(&b)));
            for flags in [0, FLAG_TEMPERATURE] {
                let b = raw(40, count, flags);
                let p = packed_raw(&b);
                assert_eq!(p.len(), packed_len(StreamKind::Raw, count as usize, flags));
                let u = unpack_raw(&p).unwrap();
                assert_eq!(raw_bytes(&u), raw_bytes(&cut_raw(&b)));
            }
        }
        // A full batch packs to itself.
        let full = corrected(0, 1024, 0);
        assert_eq!(packed_corrected(&full), corrected_bytes(&full));
        let full = raw(0, 1024, FLAG_TEMPERATURE);
        assert_eq!(packed_raw(&full), raw_bytes(&full));
        // An end marker is its header alone, and unpacks to the header and zeros.
        let end = corrected(12, 0, FLAG_END_OF_STREAM);
        let p = packed_corrected(&end);
        assert_eq!(p, corrected_bytes(&end)[..128]);
        let u = unpack_corrected(&p).unwrap();
        assert_eq!(u.header, end.header);
        assert!(corrected_bytes(&u)[128..].iter().all(|&x| x == 0));
        let end = raw(12, 0, FLAG_END_OF_STREAM | FLAG_TEMPERATURE);
        let p = packed_raw(&end);
        assert_eq!(p.len(), 64);
        assert_eq!(
            raw_bytes(&unpack_raw(&p).unwrap()),
            raw_bytes(&cut_raw(&end))
        );
    }

    #[test]
    fn every_truncation_and_extension_is_refused() {
        let mut messages = Vec::new();
        for count in [1u32, 2, 3, 7] {
            messages.push((
                StreamKind::Corrected,
                packed_corrected(&corrected(0, count, 0)),
            ));
            for flags in [0, FLAG_TEMPERATURE] {
                messages.push((StreamKind::Raw, packed_raw(&raw(0, count, flags))));
            }
        }
        messages.push((
            StreamKind::Corrected,
            packed_corrected(&corrected(0, 0, FLAG_END_OF_STREAM)),
        ));
        messages.push((StreamKind::Raw, packed_raw(&raw(0, 0, FLAG_END_OF_STREAM))));
        for (kind, good) in messages {
            let mut acc = StreamCheck::default();
            assert!(matches!(
                check(kind, &good, &mut acc, 1),
                Ok(Verdict::InOrder(_) | Verdict::End)
            ));
            let mut dst = vec![MaybeUninit::<u8>::uninit(); kind.batch_bytes()];
            assert!(scatter(kind, &good, &mut dst).is_ok());
            let mut longer = good.clone();
            longer.extend(std::iter::repeat_n(0xa5, 400));
            for len in (0..longer.len()).filter(|&l| l != good.len()) {
                let m = &longer[..len];
                let mut acc = StreamCheck::default();
                let e = check(kind, m, &mut acc, 1).unwrap_err();
                assert_eq!(e.got, len);
                assert_eq!(acc.counts().messages_received, 0, "{kind} {len}");
                assert!(scatter(kind, m, &mut dst).is_err(), "{kind} {len}");
                if len < header_len(kind) {
                    assert_eq!((e.expected, e.header), (header_len(kind), None));
                } else {
                    assert_eq!(e.expected, good.len(), "{kind} {len}");
                    assert!(e.to_string().contains(&format!("{len} bytes")), "{e}");
                }
            }
        }
    }

    #[test]
    fn headers_and_sequence_are_checked() {
        let mut acc = StreamCheck::default();
        let good = packed_corrected(&corrected(0, 4, 0));
        assert_eq!(
            check(StreamKind::Corrected, &good, &mut acc, 1),
            Ok(Verdict::InOrder(4))
        );
        // A raw message on the corrected key, or the reverse: the lengths differ.
        assert!(check(StreamKind::Raw, &good, &mut acc, 2).is_err());
        // A malformed header (count beyond a batch), whatever the length: refused and
        // counted, its length never trusted.
        let mut bad = packed_corrected(&corrected(4, 1024, 0));
        bad[16..20].copy_from_slice(&5000u32.to_ne_bytes());
        for m in [&bad[..], &bad[..200]] {
            assert!(matches!(
                check(StreamKind::Corrected, m, &mut acc, 3),
                Ok(Verdict::Refused(Refusal::Malformed(HeaderFault::Count(
                    5000
                ))))
            ));
            let mut dst = vec![MaybeUninit::<u8>::uninit(); 33_920];
            assert!(scatter(StreamKind::Corrected, m, &mut dst).is_err());
        }
        // A gap, then the end marker.
        let next = packed_corrected(&corrected(10, 2, 0));
        assert_eq!(
            check(StreamKind::Corrected, &next, &mut acc, 4),
            Ok(Verdict::InOrder(2))
        );
        let end = packed_corrected(&corrected(12, 0, FLAG_END_OF_STREAM));
        assert_eq!(
            check(StreamKind::Corrected, &end, &mut acc, 5),
            Ok(Verdict::End)
        );
        let c = acc.counts();
        assert_eq!((c.samples_received, c.samples_lost, c.gaps), (6, 6, 1));
        assert_eq!(c.faults.malformed_messages, 2);
        assert_eq!(sequence_of(StreamKind::Corrected, &next), (10, 2, 0));
        assert_eq!(sequence_of(StreamKind::Corrected, &next[..5]), (0, 0, 0));
    }

    #[test]
    fn an_unaligned_buffer_is_read_too() {
        let p = packed_corrected(&corrected(3, 1, 0));
        let mut buf = vec![0u8; p.len() + 1];
        buf[1..].copy_from_slice(&p);
        let mut acc = StreamCheck::default();
        assert_eq!(
            check(StreamKind::Corrected, &buf[1..], &mut acc, 1),
            Ok(Verdict::InOrder(1))
        );
        let u = unpack_corrected(&buf[1..]).unwrap();
        assert_eq!(u.status[0], 1);
        assert_eq!(u.sample_ns[..2], [1_000, 0]);
    }
}
