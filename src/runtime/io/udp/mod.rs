//! The UDP datagram a sensor board or a HIL simulator sends to `mimu publish --udp`:
//! one or more raw samples per datagram, with a datagram sequence number (loss is
//! counted from it) and the index of the first sample (so the raw stream keeps the
//! sender's sample numbering, and the monitor sees a lost datagram as a gap).
//!
//! Layout, little-endian, 24-byte header then `count` samples of 32 bytes:
//!
//! | offset | field | type | meaning |
//! |---|---|---|---|
//! | 0 | magic | `[u8; 4]` | `b"MIMU"` |
//! | 4 | version | u8 | 1 |
//! | 5 | flags | u8 | bit 0: end of stream (`count` may be 0) |
//! | 6 | count | u16 | samples in this datagram, 0 ..= [`MAX_SAMPLES`] |
//! | 8 | datagram_seq | u64 | 0, 1, 2, … per datagram of a stream |
//! | 16 | first_sample | u64 | index of the first sample in the stream |
//! | 24 + 32 i | t_ns | u64 | sample time, ns (the sender's clock) |
//! | 32 + 32 i | gyro | f32 × 3 | raw gyro x, y, z, sensor units |
//! | 44 + 32 i | accel | f32 × 3 | raw accelerometer x, y, z, sensor units |
//!
//! 45 samples fit an Ethernet MTU of 1500 bytes (1 464 bytes of UDP payload).

mod datagram;
mod socket;

pub use datagram::{
    decode, encode, DatagramCounts, DatagramError, DatagramHeader, DatagramTrack, UdpSample,
    FLAG_END, HEADER_BYTES, MAGIC, MAX_SAMPLES, MTU_SAMPLES, SAMPLE_BYTES, VERSION,
};
pub use socket::{UdpError, UdpReceiver, UdpSender};
