//! The UDP datagram decoder (docs/formats.md §8): never panics; a datagram it accepts
//! has the length its count says, re-encodes to the same bytes, and its accounting
//! never overflows.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mimu::io::udp::{decode, encode, DatagramTrack, HEADER_BYTES, MAX_SAMPLES, SAMPLE_BYTES};

fuzz_target!(|data: &[u8]| {
    let mut track = DatagramTrack::default();
    let mut samples = Vec::new();
    let mut again = Vec::new();
    // The input may hold several datagrams, each prefixed by its length (u16 LE), so
    // that the sequence accounting sees a stream.
    let mut rest = data;
    while rest.len() >= 2 {
        let len = (u16::from_le_bytes([rest[0], rest[1]]) as usize).min(rest.len() - 2);
        let (bytes, tail) = rest[2..].split_at(len);
        rest = tail;
        match decode(bytes, &mut samples) {
            Ok(h) => {
                assert_eq!(bytes.len(), HEADER_BYTES + h.count * SAMPLE_BYTES);
                assert_eq!(samples.len(), h.count);
                assert!(h.count <= MAX_SAMPLES);
                encode(&h, &samples, &mut again);
                assert_eq!(again, bytes, "re-encoding gives the same bytes");
                track.accept(&h);
            }
            Err(_) => track.malformed(),
        }
    }
});
