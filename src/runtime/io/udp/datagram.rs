//! The datagram: encoding, decoding and the sequence accounting.

use thiserror::Error;

/// The datagram's first four bytes.
pub const MAGIC: [u8; 4] = *b"MIMU";
/// The version this code writes and reads.
pub const VERSION: u8 = 1;
/// Header flag: the last datagram of a stream.
pub const FLAG_END: u8 = 1 << 0;
/// Bytes before the first sample.
pub const HEADER_BYTES: usize = 24;
/// Bytes per sample.
pub const SAMPLE_BYTES: usize = 32;
/// Samples that fit the largest UDP payload (65 507 bytes).
pub const MAX_SAMPLES: usize = (65_507 - HEADER_BYTES) / SAMPLE_BYTES;
/// Samples that fit one Ethernet frame (MTU 1500: 1 472 bytes of UDP payload).
pub const MTU_SAMPLES: usize = (1_472 - HEADER_BYTES) / SAMPLE_BYTES;

/// One raw sample of a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UdpSample {
    /// Sample time, ns.
    pub t_ns: u64,
    /// Raw gyro x, y, z, sensor units.
    pub gyro: [f32; 3],
    /// Raw accelerometer x, y, z, sensor units.
    pub accel: [f32; 3],
}

/// A decoded datagram's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DatagramHeader {
    /// `FLAG_*` bits.
    pub flags: u8,
    /// Samples that follow.
    pub count: usize,
    /// Datagram sequence number.
    pub datagram_seq: u64,
    /// Stream index of the first sample.
    pub first_sample: u64,
}

impl DatagramHeader {
    /// Whether this is the stream's last datagram.
    pub fn is_end(&self) -> bool {
        self.flags & FLAG_END != 0
    }
}

/// Why a datagram was refused (it is counted as malformed, never published).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DatagramError {
    /// Shorter than the header.
    #[error("datagram of {0} bytes is shorter than the {HEADER_BYTES}-byte header")]
    Short(usize),
    /// Not `MIMU`.
    #[error("datagram does not start with MIMU")]
    Magic,
    /// Another version.
    #[error("datagram version {0}, expected {VERSION}")]
    Version(u8),
    /// The count is beyond [`MAX_SAMPLES`] (no UDP payload holds that many).
    #[error("datagram announces {0} samples, more than the {MAX_SAMPLES} a UDP payload holds")]
    Count(usize),
    /// A flag bit this version does not define is set.
    #[error("datagram flags {0:#04x} set a bit version {VERSION} does not define (only bit 0, end of stream)")]
    Flags(u8),
    /// `first_sample + count` is beyond the largest sample index (u64).
    #[error("datagram samples from index {first_sample} run past the largest sample index")]
    SampleIndex {
        /// The header's first sample index.
        first_sample: u64,
    },
    /// The length does not match the count.
    #[error("datagram of {len} bytes announces {count} samples ({expected} bytes)")]
    Length {
        /// Bytes received.
        len: usize,
        /// Samples announced.
        count: usize,
        /// Bytes `count` samples take.
        expected: usize,
    },
}

/// Decode a datagram into its header and samples (`out` is cleared first).
pub fn decode(bytes: &[u8], out: &mut Vec<UdpSample>) -> Result<DatagramHeader, DatagramError> {
    out.clear();
    if bytes.len() < HEADER_BYTES {
        return Err(DatagramError::Short(bytes.len()));
    }
    if bytes[0..4] != MAGIC {
        return Err(DatagramError::Magic);
    }
    if bytes[4] != VERSION {
        return Err(DatagramError::Version(bytes[4]));
    }
    if bytes[5] & !FLAG_END != 0 {
        return Err(DatagramError::Flags(bytes[5]));
    }
    let count = u16::from_le_bytes([bytes[6], bytes[7]]) as usize;
    if count > MAX_SAMPLES {
        return Err(DatagramError::Count(count));
    }
    let expected = HEADER_BYTES + count * SAMPLE_BYTES;
    if bytes.len() != expected {
        return Err(DatagramError::Length {
            len: bytes.len(),
            count,
            expected,
        });
    }
    let header = DatagramHeader {
        flags: bytes[5],
        count,
        datagram_seq: u64_at(bytes, 8),
        first_sample: u64_at(bytes, 16),
    };
    // The stream's sample numbers must not wrap: the last index is first + count - 1.
    if header.first_sample.checked_add(count as u64).is_none() {
        return Err(DatagramError::SampleIndex {
            first_sample: header.first_sample,
        });
    }
    out.extend(
        bytes[HEADER_BYTES..]
            .chunks_exact(SAMPLE_BYTES)
            .map(|s| UdpSample {
                t_ns: u64_at(s, 0),
                gyro: [f32_at(s, 8), f32_at(s, 12), f32_at(s, 16)],
                accel: [f32_at(s, 20), f32_at(s, 24), f32_at(s, 28)],
            }),
    );
    Ok(header)
}

/// Encode a datagram (`out` is cleared first). At most [`MAX_SAMPLES`] samples.
pub fn encode(header: &DatagramHeader, samples: &[UdpSample], out: &mut Vec<u8>) {
    debug_assert!(samples.len() <= MAX_SAMPLES);
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(header.flags);
    out.extend_from_slice(&(samples.len() as u16).to_le_bytes());
    out.extend_from_slice(&header.datagram_seq.to_le_bytes());
    out.extend_from_slice(&header.first_sample.to_le_bytes());
    for s in samples {
        out.extend_from_slice(&s.t_ns.to_le_bytes());
        for v in s.gyro.iter().chain(s.accel.iter()) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Datagram accounting of a receiver: what arrived, what the sequence numbers say was
/// lost, and what was refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DatagramCounts {
    /// Datagrams accepted.
    pub received: u64,
    /// Datagrams missing in the sequence numbers.
    pub lost: u64,
    /// Gaps (runs of missing datagrams).
    pub gaps: u64,
    /// Datagrams older than one already accepted (reordered or repeated): dropped.
    pub late: u64,
    /// Datagrams refused by [`decode`].
    pub malformed: u64,
    /// Datagrams from another address than the stream's sender (the source of the
    /// first well-formed datagram): refused unread.
    #[serde(default)]
    pub foreign: u64,
    /// Samples accepted.
    pub samples: u64,
}

/// Follows the datagram sequence of one stream.
#[derive(Debug, Default)]
pub struct DatagramTrack {
    /// The highest sequence number accepted (not "the next expected", which could not
    /// be represented after `u64::MAX`).
    last: Option<u64>,
    /// The counts so far.
    pub counts: DatagramCounts,
}

impl DatagramTrack {
    /// Account for a decoded datagram; whether to publish it (false for a late one).
    pub fn accept(&mut self, h: &DatagramHeader) -> bool {
        match self.last {
            Some(last) if h.datagram_seq <= last => {
                self.counts.late += 1;
                return false;
            }
            Some(last) if h.datagram_seq - last > 1 => {
                self.counts.gaps += 1;
                self.counts.lost += h.datagram_seq - last - 1;
            }
            // The first datagram of a receiver: what came before is not counted
            // (a receiver started late), unless the sender numbered from 0.
            None if h.datagram_seq > 0 => {
                self.counts.gaps += 1;
                self.counts.lost += h.datagram_seq;
            }
            _ => {}
        }
        self.last = Some(h.datagram_seq);
        self.counts.received += 1;
        self.counts.samples += h.count as u64;
        true
    }

    /// Count a datagram [`decode`] refused.
    pub fn malformed(&mut self) {
        self.counts.malformed += 1;
    }

    /// Count a datagram from another address than the sender's.
    pub fn foreign(&mut self) {
        self.counts.foreign += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(n: usize) -> Vec<UdpSample> {
        (0..n)
            .map(|i| UdpSample {
                t_ns: 1_000_000 * i as u64,
                gyro: [i as f32, -0.5, 300.0],
                accel: [0.01, f32::NAN, 1.0],
            })
            .collect()
    }

    #[test]
    fn a_datagram_round_trips_bit_for_bit_with_the_documented_layout() {
        let h = DatagramHeader {
            flags: 0,
            count: 3,
            datagram_seq: 7,
            first_sample: 21,
        };
        let s = samples(3);
        let mut bytes = Vec::new();
        encode(&h, &s, &mut bytes);
        assert_eq!(bytes.len(), HEADER_BYTES + 3 * SAMPLE_BYTES);
        assert_eq!(&bytes[0..4], b"MIMU");
        assert_eq!(u64_at(&bytes, 8), 7);
        assert_eq!(u64_at(&bytes, 16), 21);
        assert_eq!(u64_at(&bytes, 24 + 32), 1_000_000);
        assert_eq!(f32_at(&bytes, 24 + 32 + 8), 1.0);
        let mut back = Vec::new();
        assert_eq!(decode(&bytes, &mut back), Ok(h));
        for (a, b) in back.iter().zip(&s) {
            assert_eq!(a.t_ns, b.t_ns);
            assert_eq!(a.gyro, b.gyro);
            // NaN passes through (the compensator flags it).
            assert_eq!(a.accel.map(f32::to_bits), b.accel.map(f32::to_bits));
        }
        assert_eq!(MTU_SAMPLES, 45);
    }

    #[test]
    fn malformed_datagrams_are_refused_with_the_reason() {
        let mut out = Vec::new();
        assert_eq!(decode(&[0; 10], &mut out), Err(DatagramError::Short(10)));
        let mut bytes = Vec::new();
        let h = DatagramHeader {
            flags: 0,
            count: 2,
            datagram_seq: 0,
            first_sample: 0,
        };
        encode(&h, &samples(2), &mut bytes);
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert_eq!(decode(&bad, &mut out), Err(DatagramError::Magic));
        let mut bad = bytes.clone();
        bad[4] = 9;
        assert_eq!(decode(&bad, &mut out), Err(DatagramError::Version(9)));
        assert!(matches!(
            decode(&bytes[..bytes.len() - 1], &mut out),
            Err(DatagramError::Length { count: 2, .. })
        ));
        // A count that claims more than was sent.
        let mut bad = bytes.clone();
        bad[6] = 200;
        assert!(matches!(
            decode(&bad, &mut out),
            Err(DatagramError::Length { .. })
        ));
    }

    #[test]
    fn loss_is_counted_from_the_datagram_sequence_and_late_ones_dropped() {
        let mut t = DatagramTrack::default();
        let h = |seq| DatagramHeader {
            flags: 0,
            count: 4,
            datagram_seq: seq,
            first_sample: seq * 4,
        };
        for seq in [0, 1, 2, 5, 6, 4, 6, 9] {
            t.accept(&h(seq));
        }
        // 3, 4 missing (4 arrives late and is dropped), 7, 8 missing.
        assert_eq!(t.counts.lost, 4);
        assert_eq!(t.counts.gaps, 2);
        assert_eq!(t.counts.late, 2);
        assert_eq!(t.counts.received, 6);
        assert_eq!(t.counts.samples, 24);
        t.malformed();
        assert_eq!(t.counts.malformed, 1);
    }
}
