//! `sensor_msgs/msg/Imu` in CDR, encoded and decoded by hand: the message is fixed but for its
//! `frame_id`, so a general serializer would only add a dependency.
//!
//! Layout (OMG CDR, little-endian, as ROS 2's middlewares write it): a 4-byte
//! encapsulation header `00 01 00 00` (CDR_LE), then the fields in declaration order,
//! each aligned to its own size (4 for `int32`/`uint32`, 8 for `float64`) counted from
//! the end of the encapsulation header. A string is a `uint32` length that includes the
//! terminating NUL, its bytes, then the NUL; fixed arrays (`float64[9]`) have no length.
//!
//! | offset after header | field |
//! |---|---|
//! | 0 | `header.stamp.sec` int32 |
//! | 4 | `header.stamp.nanosec` uint32 |
//! | 8 | `header.frame_id` length (uint32), then its bytes and a NUL |
//! | next multiple of 8 | `orientation` x, y, z, w, then `orientation_covariance[9]`, `angular_velocity` x, y, z, `angular_velocity_covariance[9]`, `linear_acceleration` x, y, z, `linear_acceleration_covariance[9]`: 37 float64 |

use thiserror::Error;

/// Schema name of the channel (MCAP `Schema.name`).
pub const IMU_SCHEMA_NAME: &str = "sensor_msgs/msg/Imu";

/// Schema encoding: a `.msg` definition with its dependencies (MCAP `Schema.encoding`).
pub const IMU_SCHEMA_ENCODING: &str = "ros2msg";

/// Message encoding of the channel (MCAP `Channel.message_encoding`).
pub const MESSAGE_ENCODING: &str = "cdr";

/// The complete `ros2msg` definition of `sensor_msgs/msg/Imu`, as rosbag2 stores it:
/// the top-level definition first, then each type it uses after a line of 80 `=` and a
/// `MSG: <package>/msg/<Type>` line.
pub const IMU_SCHEMA_TEXT: &str = "\
# An IMU sample: orientation (if estimated), angular velocity in rad/s and linear
# acceleration in m/s^2. A covariance of all zeros means \"unknown\"; -1 in element 0
# means the associated estimate is not available and must be disregarded.

std_msgs/Header header

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance # Row major x, y z
================================================================================
MSG: std_msgs/msg/Header
# Standard metadata for higher-level stamped data types.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
================================================================================
MSG: builtin_interfaces/msg/Time
# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 10e9).
uint32 nanosec
================================================================================
MSG: geometry_msgs/msg/Quaternion
# This represents an orientation in free space in quaternion form.

float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/msg/Vector3
# This represents a vector in free space.

float64 x
float64 y
float64 z
";

/// CDR encapsulation header: representation CDR_LE, options 0.
pub const ENCAPSULATION_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// What one `Imu` message says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuMessage<'a> {
    /// `header.stamp`, ns (split into `sec`, `nanosec`; seconds beyond `i32::MAX`
    /// are clamped, which `CLOCK_MONOTONIC` and Unix times before 2038 never reach).
    pub stamp_ns: u64,
    /// `header.frame_id`.
    pub frame_id: &'a str,
    /// `angular_velocity` x, y, z, rad/s.
    pub angular_velocity_rad_s: [f64; 3],
    /// `linear_acceleration` x, y, z, m/s².
    pub linear_acceleration_m_s2: [f64; 3],
    /// The angular velocity is not to be used (a gyro status bit is set):
    /// `angular_velocity_covariance[0] = -1`.
    pub angular_velocity_invalid: bool,
    /// The linear acceleration is not to be used (an accel status bit is set):
    /// `linear_acceleration_covariance[0] = -1`.
    pub linear_acceleration_invalid: bool,
}

/// Bytes of the encoded message for a `frame_id` of `frame_len` bytes.
pub fn imu_encoded_len(frame_len: usize) -> usize {
    let fixed_start = (8 + 4 + frame_len + 1).next_multiple_of(8);
    ENCAPSULATION_LE.len() + fixed_start + 37 * 8
}

/// Appends CDR fields, aligning each relative to the end of the encapsulation header.
struct CdrWriter<'a> {
    buf: &'a mut Vec<u8>,
}

impl CdrWriter<'_> {
    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - ENCAPSULATION_LE.len();
        let pad = pos.next_multiple_of(n) - pos;
        self.buf.extend(std::iter::repeat_n(0u8, pad));
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64s(&mut self, v: &[f64]) {
        self.align(8);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    fn string(&mut self, s: &str) {
        // Length counts the NUL. A frame id longer than u32 cannot come from a user.
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
}

/// A covariance matrix: all zeros ("unknown"), or -1 in element 0 ("no data").
fn covariance(invalid: bool) -> [f64; 9] {
    let mut c = [0.0; 9];
    if invalid {
        c[0] = -1.0;
    }
    c
}

/// Encode `msg` into `out` (cleared first), encapsulation header included.
/// The orientation is all zeros with `orientation_covariance[0] = -1`: a MIMU gives no
/// orientation.
pub fn encode_imu(msg: &ImuMessage<'_>, out: &mut Vec<u8>) {
    out.clear();
    out.reserve(imu_encoded_len(msg.frame_id.len()));
    out.extend_from_slice(&ENCAPSULATION_LE);
    let mut w = CdrWriter { buf: out };
    let sec = (msg.stamp_ns / 1_000_000_000).min(i32::MAX as u64) as i32;
    let nanosec = (msg.stamp_ns % 1_000_000_000) as u32;
    w.u32(sec as u32); // int32: the same four bytes
    w.u32(nanosec);
    w.string(msg.frame_id);
    w.f64s(&[0.0; 4]);
    w.f64s(&covariance(true));
    w.f64s(&msg.angular_velocity_rad_s);
    w.f64s(&covariance(msg.angular_velocity_invalid));
    w.f64s(&msg.linear_acceleration_m_s2);
    w.f64s(&covariance(msg.linear_acceleration_invalid));
}

/// CDR encapsulation header: representation CDR_BE, options 0.
pub const ENCAPSULATION_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why bytes are not a `sensor_msgs/msg/Imu` in CDR. Offsets count from the start of
/// the message (encapsulation header included).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CdrError {
    /// The message ends before a field.
    #[error("the message ends at byte {len}, before `{field}` ({need} bytes from byte {at})")]
    TooShort {
        /// The field being read.
        field: &'static str,
        /// Where it starts.
        at: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes in the message.
        len: usize,
    },
    /// The encapsulation header is not plain CDR (little- or big-endian).
    #[error(
        "encapsulation {found:02x?} is not plain CDR (00 01 little-endian or 00 00 big-endian)"
    )]
    Encapsulation {
        /// The first two bytes.
        found: [u8; 2],
    },
    /// `header.frame_id` has length 0 (a CDR string counts its NUL) or does not end
    /// with a NUL.
    #[error("header.frame_id at byte {at} is not NUL-terminated")]
    FrameIdNotTerminated {
        /// Where the string's bytes start.
        at: usize,
    },
    /// `header.frame_id` holds a NUL before its terminating one (ROS would read a
    /// shorter name than the bytes carry).
    #[error("header.frame_id at byte {at} holds a NUL before its end")]
    FrameIdInteriorNul {
        /// Where the string's bytes start.
        at: usize,
    },
    /// `header.frame_id` is not UTF-8.
    #[error("header.frame_id at byte {at} is not UTF-8")]
    FrameIdNotUtf8 {
        /// Where the string's bytes start.
        at: usize,
    },
    /// `header.stamp.sec` is negative (before the time base's epoch).
    #[error("header.stamp.sec {sec} is negative")]
    NegativeStamp {
        /// The seconds.
        sec: i32,
    },
    /// `header.stamp.nanosec` is not below 10⁹.
    #[error("header.stamp.nanosec {nanosec} is not below 1000000000")]
    Nanosec {
        /// The nanoseconds.
        nanosec: u32,
    },
}

/// Reads CDR fields, aligning each relative to the end of the encapsulation header.
struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    fn take(&mut self, n: usize, align: usize, field: &'static str) -> Result<&'a [u8], CdrError> {
        let body = self.pos - ENCAPSULATION_LE.len();
        let at = self.pos + (body.next_multiple_of(align) - body);
        let data = self.data;
        let bytes =
            at.checked_add(n)
                .and_then(|end| data.get(at..end))
                .ok_or(CdrError::TooShort {
                    field,
                    at,
                    need: n,
                    len: data.len(),
                })?;
        self.pos = at + n;
        Ok(bytes)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(4, 4, field)?.try_into().expect("4 bytes");
        Ok(if self.big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn f64s<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            let b: [u8; 8] = self.take(8, 8, field)?.try_into().expect("8 bytes");
            *v = if self.big_endian {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            };
        }
        Ok(out)
    }

    fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let len = self.u32(field)? as usize;
        let at = self.pos;
        let bytes = self.take(len, 1, field)?;
        let Some((0, text)) = bytes.split_last() else {
            return Err(CdrError::FrameIdNotTerminated { at });
        };
        if text.contains(&0) {
            return Err(CdrError::FrameIdInteriorNul { at });
        }
        std::str::from_utf8(text).map_err(|_| CdrError::FrameIdNotUtf8 { at })
    }
}

/// Decode a `sensor_msgs/msg/Imu` in CDR (little- or big-endian), encapsulation
/// header included, as ROS 2 and [`encode_imu`] write it. The orientation is skipped
/// (a MIMU has none); a covariance with -1 in element 0 marks its vector invalid;
/// bytes after the last field (alignment padding) are ignored. Never panics.
pub fn decode_imu(data: &[u8]) -> Result<ImuMessage<'_>, CdrError> {
    let Some(head) = data.get(..ENCAPSULATION_LE.len()) else {
        return Err(CdrError::TooShort {
            field: "encapsulation header",
            at: 0,
            need: ENCAPSULATION_LE.len(),
            len: data.len(),
        });
    };
    let big_endian = match [head[0], head[1]] {
        le if le == ENCAPSULATION_LE[..2] => false,
        be if be == ENCAPSULATION_BE[..2] => true,
        found => return Err(CdrError::Encapsulation { found }),
    };
    let mut r = CdrReader {
        data,
        pos: ENCAPSULATION_LE.len(),
        big_endian,
    };
    let sec = r.u32("header.stamp.sec")? as i32;
    let nanosec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?;
    let _orientation: [f64; 4] = r.f64s("orientation")?;
    let _orientation_covariance: [f64; 9] = r.f64s("orientation_covariance")?;
    let angular_velocity_rad_s = r.f64s("angular_velocity")?;
    let gyro_cov: [f64; 9] = r.f64s("angular_velocity_covariance")?;
    let linear_acceleration_m_s2 = r.f64s("linear_acceleration")?;
    let accel_cov: [f64; 9] = r.f64s("linear_acceleration_covariance")?;
    if sec < 0 {
        return Err(CdrError::NegativeStamp { sec });
    }
    if nanosec >= 1_000_000_000 {
        return Err(CdrError::Nanosec { nanosec });
    }
    Ok(ImuMessage {
        stamp_ns: sec as u64 * 1_000_000_000 + nanosec as u64,
        frame_id,
        angular_velocity_rad_s,
        linear_acceleration_m_s2,
        angular_velocity_invalid: gyro_cov[0] == -1.0,
        linear_acceleration_invalid: accel_cov[0] == -1.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(frame_id: &str, i: u64) -> ImuMessage<'_> {
        let x = i as f64;
        ImuMessage {
            stamp_ns: 1_700_000_000_000_000_000 + i * 999,
            frame_id,
            angular_velocity_rad_s: [x * 0.5, -x, 1e-3 * x],
            linear_acceleration_m_s2: [9.81 + x, f64::MIN_POSITIVE, -x * 7.25],
            angular_velocity_invalid: i.is_multiple_of(2),
            linear_acceleration_invalid: i.is_multiple_of(3),
        }
    }

    #[test]
    fn decode_inverts_encode_for_every_frame_id_length() {
        let mut out = Vec::new();
        for len in 0..20 {
            let id = "é".repeat(len / 2) + &"f".repeat(len % 2);
            let msg = sample(&id, len as u64);
            encode_imu(&msg, &mut out);
            assert_eq!(decode_imu(&out), Ok(msg), "frame id of {len} bytes");
        }
    }

    #[test]
    fn big_endian_messages_decode_too() {
        // Hand-swapped: sec 2, nanosec 5, frame "", then 37 float64 big-endian.
        let mut data = vec![0, 0, 0, 0];
        data.extend(2u32.to_be_bytes());
        data.extend(5u32.to_be_bytes());
        data.extend(1u32.to_be_bytes());
        data.extend([0u8; 4]); // NUL, pad to 16
        let mut floats = [0.0f64; 37];
        floats[4 + 9] = 1.5; // angular_velocity.x
        floats[4 + 9 + 3] = -1.0; // angular_velocity_covariance[0]
        floats[4 + 9 + 3 + 9 + 2] = 9.75; // linear_acceleration.z
        for f in floats {
            data.extend(f.to_be_bytes());
        }
        let msg = decode_imu(&data).unwrap();
        assert_eq!(msg.stamp_ns, 2_000_000_005);
        assert_eq!(msg.angular_velocity_rad_s, [1.5, 0.0, 0.0]);
        assert_eq!(msg.linear_acceleration_m_s2, [0.0, 0.0, 9.75]);
        assert!(msg.angular_velocity_invalid && !msg.linear_acceleration_invalid);
    }

    #[test]
    fn malformed_messages_are_refused_with_their_fault() {
        let mut good = Vec::new();
        encode_imu(&sample("ab", 1), &mut good);
        assert!(matches!(
            decode_imu(&good[..3]),
            Err(CdrError::TooShort { at: 0, .. })
        ));
        for cut in [4, 8, 12, 15, 20, good.len() - 1] {
            assert!(
                matches!(decode_imu(&good[..cut]), Err(CdrError::TooShort { .. })),
                "cut at {cut}"
            );
        }
        let mut bad = good.clone();
        bad[1] = 2;
        assert_eq!(
            decode_imu(&bad),
            Err(CdrError::Encapsulation { found: [0, 2] })
        );
        let mut bad = good.clone();
        bad[18] = b'c'; // the NUL after "ab"
        assert_eq!(
            decode_imu(&bad),
            Err(CdrError::FrameIdNotTerminated { at: 16 })
        );
        let mut bad = good.clone();
        bad[12..16].copy_from_slice(&0u32.to_le_bytes());
        assert_eq!(
            decode_imu(&bad),
            Err(CdrError::FrameIdNotTerminated { at: 16 })
        );
        let mut bad = good.clone();
        bad[16] = 0xff;
        assert_eq!(decode_imu(&bad), Err(CdrError::FrameIdNotUtf8 { at: 16 }));
        let mut bad = good.clone();
        bad[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(decode_imu(&bad), Err(CdrError::TooShort { .. })));
        let mut bad = good.clone();
        bad[4..8].copy_from_slice(&(-1i32).to_le_bytes());
        assert_eq!(decode_imu(&bad), Err(CdrError::NegativeStamp { sec: -1 }));
        let mut bad = good;
        bad[8..12].copy_from_slice(&1_000_000_000u32.to_le_bytes());
        assert_eq!(
            decode_imu(&bad),
            Err(CdrError::Nanosec {
                nanosec: 1_000_000_000
            })
        );
    }

    #[test]
    fn random_bytes_never_panic() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        let mut good = Vec::new();
        encode_imu(&sample("imu_link", 3), &mut good);
        for round in 0..20_000 {
            let data: Vec<u8> = if round % 2 == 0 {
                let len = rng.random_range(0..400);
                (0..len).map(|_| rng.random()).collect()
            } else {
                // A valid message with a few bytes flipped and a random cut.
                let mut d = good.clone();
                for _ in 0..rng.random_range(1..4) {
                    let at = rng.random_range(0..d.len());
                    d[at] = rng.random();
                }
                d.truncate(rng.random_range(0..=d.len()));
                d
            };
            let _ = decode_imu(&data);
        }
    }

    fn f64_le(v: f64) -> [u8; 8] {
        v.to_le_bytes()
    }

    #[test]
    fn the_bytes_are_the_hand_computed_layout() {
        let msg = ImuMessage {
            stamp_ns: 3_000_000_123,
            frame_id: "ab",
            angular_velocity_rad_s: [1.0, -2.0, 0.5],
            linear_acceleration_m_s2: [0.25, 0.0, 9.81],
            angular_velocity_invalid: true,
            linear_acceleration_invalid: false,
        };
        let mut out = Vec::new();
        encode_imu(&msg, &mut out);
        // Built by hand: header, sec 3, nanosec 123, length 3, "ab\0", pad to 16
        // (15 bytes used), then 37 float64 from offset 16.
        let mut want: Vec<u8> = vec![0, 1, 0, 0];
        want.extend([3, 0, 0, 0]);
        want.extend([123, 0, 0, 0]);
        want.extend([3, 0, 0, 0]);
        want.extend([b'a', b'b', 0]);
        want.push(0); // pad: 15 → 16
        let mut floats = vec![0.0; 4]; // orientation
        floats.extend([-1.0, 0., 0., 0., 0., 0., 0., 0., 0.]);
        floats.extend([1.0, -2.0, 0.5]);
        floats.extend([-1.0, 0., 0., 0., 0., 0., 0., 0., 0.]);
        floats.extend([0.25, 0.0, 9.81]);
        floats.extend([0.0; 9]);
        assert_eq!(floats.len(), 37);
        for v in floats {
            want.extend(f64_le(v));
        }
        assert_eq!(out, want);
        assert_eq!(out.len(), imu_encoded_len(2));
        assert_eq!(out.len(), 4 + 16 + 296);
    }

    #[test]
    fn padding_follows_the_frame_id_length() {
        let mut out = Vec::new();
        for (len, fixed_start) in [
            (0usize, 16usize),
            (3, 16),
            (4, 24),
            (9, 24),
            (11, 24),
            (12, 32),
        ] {
            let id = "x".repeat(len);
            let msg = ImuMessage {
                stamp_ns: 0,
                frame_id: &id,
                angular_velocity_rad_s: [0.0; 3],
                linear_acceleration_m_s2: [0.0; 3],
                angular_velocity_invalid: false,
                linear_acceleration_invalid: false,
            };
            encode_imu(&msg, &mut out);
            assert_eq!(out.len(), 4 + fixed_start + 296, "frame id of {len}");
            assert_eq!(out.len(), imu_encoded_len(len));
            // The orientation covariance's -1 sits right after the quaternion.
            let at = 4 + fixed_start + 32;
            assert_eq!(out[at..at + 8], f64_le(-1.0), "frame id of {len}");
        }
    }

    #[test]
    fn a_large_stamp_clamps_its_seconds() {
        let mut out = Vec::new();
        let msg = ImuMessage {
            stamp_ns: u64::MAX,
            frame_id: "",
            angular_velocity_rad_s: [0.0; 3],
            linear_acceleration_m_s2: [0.0; 3],
            angular_velocity_invalid: false,
            linear_acceleration_invalid: false,
        };
        encode_imu(&msg, &mut out);
        assert_eq!(out[4..8], i32::MAX.to_le_bytes());
        assert_eq!(
            u32::from_le_bytes(out[8..12].try_into().unwrap()),
            (u64::MAX % 1_000_000_000) as u32
        );
    }

    #[test]
    fn the_schema_names_every_dependency_once() {
        for t in [
            "std_msgs/msg/Header",
            "builtin_interfaces/msg/Time",
            "geometry_msgs/msg/Quaternion",
            "geometry_msgs/msg/Vector3",
        ] {
            let line = format!("{}\nMSG: {t}\n", "=".repeat(80));
            assert_eq!(IMU_SCHEMA_TEXT.matches(&line).count(), 1, "{t}");
        }
        assert_eq!(IMU_SCHEMA_TEXT.matches("MSG: ").count(), 4);
    }
}
