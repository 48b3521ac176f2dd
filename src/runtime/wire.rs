//! The shared-memory payloads of the pipeline and the names of its services: plain data,
//! in one place, documented byte by byte (docs/pipeline.md repeats the layout for
//! clients in other languages).
//!
//! Two publish-subscribe services per pipeline instance, each with an event service
//! of the same name for blocking waits:
//!
//! | service | payload | type name | sent by |
//! |---|---|---|---|
//! | `mimu/<instance>/raw` | [`RawBatch`] | `mimu::RawBatch/2` | `mimu publish` |
//! | `mimu/<instance>/corrected` | [`CorrectedBatch`] | `mimu::CorrectedBatch/2` | `mimu compensate` |
//!
//! Every message is a batch of up to [`BATCH_CAPACITY`] samples in structure-of-arrays
//! form: one array per axis, element `i` of every array belongs to sample `i`, only the
//! first `count` elements are valid. Values travel as IEEE-754 `f32`: its 24-bit
//! significand resolves 1 part in 1.7·10⁷, while the best axis of this MIMU resolves
//! about 1 part in 10⁵ of its range (noise and quantum), so `f32` loses nothing the
//! sensor has. Integers are little-endian (the host's order; iceoryx2 is same-host
//! shared memory). Timestamps are `CLOCK_MONOTONIC` nanoseconds, the same clock in
//! every process of the host.

use iceoryx2::prelude::ZeroCopySend;

/// Samples a batch can hold. Fixed, so the payload has one layout for every client.
pub const BATCH_CAPACITY: usize = 1024;

/// Corrected-header flag: the values are the raw sensor outputs copied unchanged
/// (`--method relay`, the benchmark's baseline), in the sensor's own units — not rad/s
/// and m/s² as the field names say. A client must not take them for SI values.
pub const FLAG_RAW_UNITS: u32 = 1 << 1;

/// Raw- and corrected-header flag: `sample_ns` holds the sample times of a replayed
/// recording (its own time base, e.g. a log's `t_ns`), not `CLOCK_MONOTONIC` times of
/// this host. `publish_ns` and the other header times are always `CLOCK_MONOTONIC`.
pub const FLAG_FILE_TIME: u32 = 1 << 2;

/// Header flag: the last message of a stream. `count` is 0 and `first_seq` is the
/// number of samples the stream published (the sequence number the next sample would
/// have had).
pub const FLAG_END_OF_STREAM: u32 = 1 << 0;

/// Corrected-header flag, only with [`FLAG_END_OF_STREAM`]: the compensator ended the
/// stream itself because the raw publisher died without an end marker (iceoryx2 found
/// its node dead). `first_seq` is the number of raw samples the compensator had seen
/// (what came after them is unknown); a reader reports the stream as cut short.
pub const FLAG_SOURCE_LOST: u32 = 1 << 3;

/// Raw-header flag: `temp_c` holds the sensor's temperature at each sample (°C).
/// Without it the array's content is unspecified: the source has no temperature, and a
/// compensator with temperature-dependent coefficients applies them at their reference
/// temperature and flags the samples.
pub const FLAG_TEMPERATURE: u32 = 1 << 4;

/// Raw- and corrected-header flag: the raw values are SI already — gyro rad/s,
/// accelerometer m/s² — not the sensor's own units (this MIMU: nominal °/s and g).
/// Set by a replay of an EuRoC CSV or an MCAP file (their values are SI). A compensator
/// compensates such a stream only with coefficients for SI input (a coefficient file
/// with `[input] units = "si"`, such as `assets/identity-si.toml`) and refuses its
/// samples otherwise, as it refuses a stream without the flag with such coefficients.
/// The corrected header keeps it: the corrected values came from SI input.
pub const FLAG_SI_UNITS: u32 = 1 << 5;

/// Every flag a raw header may carry.
pub const RAW_FLAGS: u32 = FLAG_END_OF_STREAM | FLAG_FILE_TIME | FLAG_TEMPERATURE | FLAG_SI_UNITS;

/// Every flag a corrected header may carry.
pub const CORRECTED_FLAGS: u32 =
    FLAG_END_OF_STREAM | FLAG_FILE_TIME | FLAG_RAW_UNITS | FLAG_SOURCE_LOST | FLAG_SI_UNITS;

/// What is wrong with a header received (the message is malformed: not used, counted
/// in `malformed_messages`, never as loss).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum HeaderFault {
    /// A data message's `count` outside `1..=BATCH_CAPACITY`.
    #[error("count {0} outside 1..={BATCH_CAPACITY}")]
    Count(u32),
    /// An end marker whose `count` is not 0.
    #[error("end marker with count {0}, must be 0")]
    EndCount(u32),
    /// Flag bits this version does not define.
    #[error("unknown flag bits {0:#x}")]
    Flags(u32),
    /// `first_seq + count` does not fit in 64 bits.
    #[error("first_seq {0} + count overflows 64 bits")]
    SeqOverflow(u64),
    /// A raw header's `rate_hz` negative or not finite.
    #[error("rate_hz {0} is negative or not finite")]
    Rate(f64),
    /// [`FLAG_SOURCE_LOST`] on a message that is not an end marker.
    #[error("source-lost flag on a data message")]
    SourceLostOnData,
}

/// Check the fields every header has: `count` (1..=[`BATCH_CAPACITY`] for data, 0 for
/// an end marker), only the `known` flag bits, and `first_seq + count` in range.
fn validate_common(first_seq: u64, count: u32, flags: u32, known: u32) -> Result<(), HeaderFault> {
    if flags & !known != 0 {
        return Err(HeaderFault::Flags(flags & !known));
    }
    let end = flags & FLAG_END_OF_STREAM != 0;
    if end && count != 0 {
        return Err(HeaderFault::EndCount(count));
    }
    if !end && (count == 0 || count as usize > BATCH_CAPACITY) {
        return Err(HeaderFault::Count(count));
    }
    if !end && flags & FLAG_SOURCE_LOST != 0 {
        return Err(HeaderFault::SourceLostOnData);
    }
    first_seq
        .checked_add(count as u64)
        .map(|_| ())
        .ok_or(HeaderFault::SeqOverflow(first_seq))
}

/// Check a raw header on receipt (see [`HeaderFault`]).
pub fn validate_raw(h: &RawHeader) -> Result<(), HeaderFault> {
    validate_common(h.first_seq, h.count, h.flags, RAW_FLAGS)?;
    if !(h.rate_hz.is_finite() && h.rate_hz >= 0.0) {
        return Err(HeaderFault::Rate(h.rate_hz));
    }
    Ok(())
}

/// Check a corrected header on receipt (see [`HeaderFault`]).
pub fn validate_corrected(h: &CorrectedHeader) -> Result<(), HeaderFault> {
    validate_common(h.first_seq, h.count, h.flags, CORRECTED_FLAGS)
}

/// Header of a raw batch (64 bytes).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mimu::RawHeader/1")]
pub struct RawHeader {
    /// Sequence number of the batch's first sample; samples are numbered 0, 1, 2, … over
    /// the whole stream without gaps at the source. Byte offset 0.
    pub first_seq: u64,
    /// When the publisher handed the batch to iceoryx2 (taken right before `send`),
    /// `CLOCK_MONOTONIC` ns. Offset 8.
    pub publish_ns: u64,
    /// Valid samples in this batch: `1..=BATCH_CAPACITY`, 0 in an end marker (a
    /// receiver refuses anything else as malformed, [`validate_raw`]). Offset 16.
    pub count: u32,
    /// Bit set of `FLAG_*`. Offset 20.
    pub flags: u32,
    /// Random identifier of the publisher's stream: a restarted publisher starts a new
    /// stream at sequence 0 with a new id. Offset 24.
    pub stream_id: u64,
    /// Nominal sample rate of the stream, Hz; 0 for an unpaced stream. Offset 32.
    pub rate_hz: f64,
    /// Zero. Offset 40, 24 bytes, so the arrays start on a cache line.
    pub reserved: [u64; 3],
}

/// Header of a corrected batch (128 bytes; version 2 added `coeffs_id`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("mimu::CorrectedHeader/2")]
pub struct CorrectedHeader {
    /// Sequence number of the first sample, copied from the raw batch. Offset 0.
    pub first_seq: u64,
    /// `publish_ns` of the raw batch, `CLOCK_MONOTONIC` ns. Offset 8.
    pub raw_publish_ns: u64,
    /// Valid samples, copied from the raw batch. Offset 16.
    pub count: u32,
    /// Bit set of `FLAG_*`: the raw batch's, plus [`FLAG_RAW_UNITS`] from a relay.
    /// Offset 20.
    pub flags: u32,
    /// When the compensator received the raw batch, `CLOCK_MONOTONIC` ns. Offset 24.
    pub receive_ns: u64,
    /// When the compensator handed this batch to iceoryx2 (right before `send`),
    /// `CLOCK_MONOTONIC` ns. Offset 32.
    pub done_ns: u64,
    /// Time of the compensation kernel for the whole batch, ns, measured around the
    /// kernel call alone (TSC, timer overhead subtracted). Offset 40.
    pub compute_ns: u64,
    /// Method code (`mimu::kernel::Method::code`: 1 direct, 2 inverse-per-sample,
    /// 3 inverse-cached, 4 relay). Offset 48.
    pub method: u32,
    /// Overhead of one timed region that was subtracted from `compute_ns`, ns.
    /// Offset 52.
    pub timer_overhead_ns: u32,
    /// `stream_id` of the raw batch. Offset 56.
    pub stream_id: u64,
    /// Identifier of the coefficients that produced this batch
    /// (`mimu::coeffs::Coefficients::id`, a hash of their values); it changes when the
    /// compensator reloads its coefficient file. 0 from a relay. Offset 64.
    pub coeffs_id: u64,
    /// Zero. Offset 72, 56 bytes, so the arrays start on a cache line.
    pub reserved: [u64; 7],
}

/// A batch of raw samples, sensor units (this MIMU: nominal °/s and nominal g, i.e. what
/// a perfect sensor would read), or rad/s and m/s² with [`FLAG_SI_UNITS`]. 36 928 bytes, 64-byte aligned. Version 2 added
/// `temp_c` at the end; the first 32 832 bytes are laid out as in version 1.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | `header` | [`RawHeader`], 64 bytes |
/// | 64 | `sample_ns` | `u64[1024]` |
/// | 8256 | `gyro_raw` | `f32[3][1024]` (x, y, z) |
/// | 20544 | `accel_raw` | `f32[3][1024]` (x, y, z) |
/// | 32832 | `temp_c` | `f32[1024]`, valid with [`FLAG_TEMPERATURE`] |
#[derive(Debug, Clone, ZeroCopySend)]
#[repr(C)]
#[repr(align(64))]
#[type_name("mimu::RawBatch/2")]
pub struct RawBatch {
    /// Sequence, count, publish time.
    pub header: RawHeader,
    /// Sampling time of each sample, `CLOCK_MONOTONIC` ns.
    pub sample_ns: [u64; BATCH_CAPACITY],
    /// Raw gyro outputs per axis (x, y, z), sensor units.
    pub gyro_raw: [[f32; BATCH_CAPACITY]; 3],
    /// Raw accelerometer outputs per axis (x, y, z), sensor units.
    pub accel_raw: [[f32; BATCH_CAPACITY]; 3],
    /// The sensor's temperature at each sample, °C, when the header carries
    /// [`FLAG_TEMPERATURE`]; unspecified otherwise.
    pub temp_c: [f32; BATCH_CAPACITY],
}

/// A batch of corrected samples: body-frame angular rate in rad/s and specific force
/// in m/s² (ROS REP 145 units). 33 920 bytes, 64-byte aligned.
///
/// | offset | field | type |
/// |---|---|---|
/// | 0 | `header` | [`CorrectedHeader`], 128 bytes |
/// | 128 | `sample_ns` | `u64[1024]` |
/// | 8320 | `gyro_rad_s` | `f32[3][1024]` (x, y, z) |
/// | 20608 | `accel_m_s2` | `f32[3][1024]` (x, y, z) |
/// | 32896 | `status` | `u8[1024]` |
#[derive(Debug, Clone, ZeroCopySend)]
#[repr(C)]
#[repr(align(64))]
#[type_name("mimu::CorrectedBatch/2")]
pub struct CorrectedBatch {
    /// Sequence, count, the raw and compensator timestamps, compute time, method.
    pub header: CorrectedHeader,
    /// Sampling time of each sample, `CLOCK_MONOTONIC` ns (copied from the raw batch).
    pub sample_ns: [u64; BATCH_CAPACITY],
    /// Corrected angular rate per axis (x, y, z), rad/s.
    pub gyro_rad_s: [[f32; BATCH_CAPACITY]; 3],
    /// Corrected specific force per axis (x, y, z), m/s².
    pub accel_m_s2: [[f32; BATCH_CAPACITY]; 3],
    /// Per-sample status bits (`mimu::kernel::status`): 1 gyro saturated, 2 accel
    /// saturated, 4 gyro not finite, 8 accel not finite (raw input or output), 16
    /// temperature unknown, 32 temperature outside the coefficients' valid range; 0 is
    /// a good sample.
    pub status: [u8; BATCH_CAPACITY],
}

/// Longest instance name accepted.
pub const MAX_INSTANCE_LEN: usize = 40;

/// Why an instance name was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InstanceNameError {
    /// Empty or longer than [`MAX_INSTANCE_LEN`].
    #[error("instance name must have 1 to {MAX_INSTANCE_LEN} characters, got {0}")]
    Length(usize),
    /// A character outside `A-Z a-z 0-9 _ -`.
    #[error("instance name may only hold A-Z, a-z, 0-9, `_` and `-`; found {0:?}")]
    Character(char),
}

/// Check an instance name: 1 to 40 characters of `A-Z a-z 0-9 _ -` (it becomes part of
/// service names and of file names in `/dev/shm`).
pub fn validate_instance(instance: &str) -> Result<(), InstanceNameError> {
    let n = instance.chars().count();
    if n == 0 || n > MAX_INSTANCE_LEN {
        return Err(InstanceNameError::Length(n));
    }
    match instance
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        Some(c) => Err(InstanceNameError::Character(c)),
        None => Ok(()),
    }
}

/// Name of the raw service (publish-subscribe and event) of an instance.
pub fn raw_service_name(instance: &str) -> String {
    format!("mimu/{instance}/raw")
}

/// Name of the corrected service (publish-subscribe and event) of an instance.
pub fn corrected_service_name(instance: &str) -> String {
    format!("mimu/{instance}/corrected")
}

/// Prefix of every file iceoryx2 creates for an instance (in `/dev/shm` and in
/// `/tmp/iceoryx2/`): each instance has its own iceoryx2 configuration prefix, so
/// instances never see each other and their files can be found and checked.
pub fn file_prefix(instance: &str) -> String {
    format!("mimu_{instance}_")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn raw_layout_is_as_documented() {
        assert_eq!(size_of::<RawHeader>(), 64);
        assert_eq!(offset_of!(RawHeader, publish_ns), 8);
        assert_eq!(offset_of!(RawHeader, count), 16);
        assert_eq!(offset_of!(RawHeader, flags), 20);
        assert_eq!(offset_of!(RawHeader, stream_id), 24);
        assert_eq!(offset_of!(RawHeader, rate_hz), 32);
        assert_eq!(offset_of!(RawBatch, sample_ns), 64);
        assert_eq!(offset_of!(RawBatch, gyro_raw), 8256);
        assert_eq!(offset_of!(RawBatch, accel_raw), 20544);
        assert_eq!(offset_of!(RawBatch, temp_c), 32832);
        assert_eq!(size_of::<RawBatch>(), 36928);
        assert_eq!(align_of::<RawBatch>(), 64);
    }

    #[test]
    fn corrected_layout_is_as_documented() {
        assert_eq!(size_of::<CorrectedHeader>(), 128);
        assert_eq!(offset_of!(CorrectedHeader, raw_publish_ns), 8);
        assert_eq!(offset_of!(CorrectedHeader, count), 16);
        assert_eq!(offset_of!(CorrectedHeader, flags), 20);
        assert_eq!(offset_of!(CorrectedHeader, receive_ns), 24);
        assert_eq!(offset_of!(CorrectedHeader, done_ns), 32);
        assert_eq!(offset_of!(CorrectedHeader, compute_ns), 40);
        assert_eq!(offset_of!(CorrectedHeader, method), 48);
        assert_eq!(offset_of!(CorrectedHeader, timer_overhead_ns), 52);
        assert_eq!(offset_of!(CorrectedHeader, stream_id), 56);
        assert_eq!(offset_of!(CorrectedHeader, coeffs_id), 64);
        assert_eq!(offset_of!(CorrectedHeader, reserved), 72);
        assert_eq!(offset_of!(CorrectedBatch, sample_ns), 128);
        assert_eq!(offset_of!(CorrectedBatch, gyro_rad_s), 8320);
        assert_eq!(offset_of!(CorrectedBatch, accel_m_s2), 20608);
        assert_eq!(offset_of!(CorrectedBatch, status), 32896);
        assert_eq!(size_of::<CorrectedBatch>(), 33920);
        assert_eq!(align_of::<CorrectedBatch>(), 64);
    }

    #[test]
    fn type_names_are_stable() {
        // SAFETY: `type_name` only returns the string given in the attribute.
        unsafe {
            assert_eq!(
                <RawBatch as iceoryx2::prelude::ZeroCopySend>::type_name(),
                "mimu::RawBatch/2"
            );
            assert_eq!(
                <CorrectedBatch as iceoryx2::prelude::ZeroCopySend>::type_name(),
                "mimu::CorrectedBatch/2"
            );
        }
    }

    #[test]
    fn instance_names_are_checked() {
        assert!(validate_instance("run-1_a").is_ok());
        assert_eq!(validate_instance(""), Err(InstanceNameError::Length(0)));
        assert_eq!(
            validate_instance("a/b"),
            Err(InstanceNameError::Character('/'))
        );
        assert!(validate_instance(&"x".repeat(41)).is_err());
        assert_eq!(raw_service_name("t"), "mimu/t/raw");
        assert_eq!(corrected_service_name("t"), "mimu/t/corrected");
    }
}
