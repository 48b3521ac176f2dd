//! Reading an MCAP file's `sensor_msgs/msg/Imu` messages (CDR) for replay, so that a
//! rosbag2 recording (or `mimu record`'s output) plays as a raw log does: one sample
//! per message, its time `header.stamp` (sec·10⁹ + nanosec, ns), its gyro outputs the
//! `angular_velocity` (rad/s) and its accel outputs the `linear_acceleration` (m/s²),
//! taken as the raw outputs in those units as the EuRoC CSV's are.
//!
//! Chunks may be uncompressed or compressed with zstd or lz4 (what rosbag2 and the
//! MCAP libraries write; the `mcap` crate decompresses them).
//!
//! The channel played is the one whose schema is `sensor_msgs/msg/Imu` and whose
//! message encoding is `cdr`; with several, a topic must choose. The stamps must
//! increase strictly in file order; their gaps are reported as a raw log's are
//! ([`GapFinder`]), a gap's "line" being the message's index in the file (0-based,
//! over every channel, as the messages come).

use super::cdr::{self, CdrError};
use crate::raw_log::{FileKind, GapFinder, LogReport};
use std::collections::BTreeMap;
use std::path::Path;
use thiserror::Error;

/// Why an MCAP file cannot be replayed.
#[derive(Debug, Error)]
pub enum McapReplayError {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid MCAP (or its chunks use a compression other than zstd
    /// and lz4, the two MCAP defines).
    #[error("not a readable MCAP file")]
    Mcap(#[source] mcap::McapError),
    /// No channel holds `sensor_msgs/msg/Imu` in CDR.
    #[error(
        "no channel of {} in {} messages; the file has: {found}",
        cdr::IMU_SCHEMA_NAME,
        cdr::MESSAGE_ENCODING
    )]
    NoImuChannel {
        /// The channels found with messages (topic, schema, encoding, count), or
        /// `no messages`.
        found: String,
    },
    /// Several channels hold IMU messages and no topic chooses.
    #[error("several channels hold {} messages: {}; choose one topic", cdr::IMU_SCHEMA_NAME, topics.join(", "))]
    SeveralImuChannels {
        /// Their topics.
        topics: Vec<String>,
    },
    /// The topic asked for is not one of the IMU channels.
    #[error("no {} channel on topic `{topic}`; the IMU topics are: {}", cdr::IMU_SCHEMA_NAME, imu_topics.join(", "))]
    TopicNotFound {
        /// The topic asked for.
        topic: String,
        /// The IMU channels' topics.
        imu_topics: Vec<String>,
    },
    /// A message does not decode.
    #[error("message {index} (log_time {log_time} ns)")]
    Decode {
        /// The message's 0-based index in the file.
        index: u64,
        /// Its MCAP log time, ns.
        log_time: u64,
        /// The decoder's error.
        #[source]
        source: CdrError,
    },
    /// A stamp is not after the previous message's.
    #[error("message {index} (log_time {log_time} ns): header.stamp {stamp_ns} ns is not after {previous_ns} ns (message {previous_index}): sample times must increase strictly")]
    NotIncreasing {
        /// The message's 0-based index in the file.
        index: u64,
        /// Its MCAP log time, ns.
        log_time: u64,
        /// Its stamp, ns.
        stamp_ns: u64,
        /// The previous IMU message's stamp, ns.
        previous_ns: u64,
        /// The previous IMU message's index.
        previous_index: u64,
    },
    /// A value is NaN or infinite (and non-finite values were not allowed).
    #[error("message {index} (log_time {log_time} ns): a value is not finite")]
    NonFinite {
        /// The message's 0-based index in the file.
        index: u64,
        /// Its MCAP log time, ns.
        log_time: u64,
    },
}

/// The IMU samples of an MCAP file, f64 as in the messages.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuLog {
    /// The channel's topic.
    pub topic: String,
    /// `header.stamp` of each message, ns, strictly increasing.
    pub time_ns: Vec<u64>,
    /// `angular_velocity` x, y, z, rad/s.
    pub gyro_rad_s: [Vec<f64>; 3],
    /// `linear_acceleration` x, y, z, m/s².
    pub accel_m_s2: [Vec<f64>; 3],
    /// Samples, time span and gaps (kind [`FileKind::Mcap`]).
    pub report: LogReport,
}

/// [`read_imu`] of a file, read whole into memory.
pub fn read_imu_file(
    path: &Path,
    topic: Option<&str>,
    allow_non_finite: bool,
) -> Result<ImuLog, McapReplayError> {
    let bytes = std::fs::read(path).map_err(|source| McapReplayError::Io {
        path: path.display().to_string(),
        source,
    })?;
    read_imu(&bytes, topic, allow_non_finite)
}

/// The samples of the IMU channel of an MCAP file's bytes: the only channel of
/// `sensor_msgs/msg/Imu` in CDR, or the one on `topic`. NaN and ±inf are refused
/// unless `allow_non_finite` (fault injection).
pub fn read_imu(
    bytes: &[u8],
    topic: Option<&str>,
    allow_non_finite: bool,
) -> Result<ImuLog, McapReplayError> {
    let channels = channels(bytes)?;
    let (channel_id, topic) = choose(&channels, topic)?;
    let mut log = ImuLog {
        topic,
        time_ns: Vec::new(),
        gyro_rad_s: Default::default(),
        accel_m_s2: Default::default(),
        report: LogReport {
            kind: FileKind::Mcap,
            samples: 0,
            first_t_ns: 0,
            last_t_ns: 0,
            gaps: Default::default(),
        },
    };
    let mut gaps = GapFinder::default();
    let mut previous: Option<(u64, u64)> = None;
    for (index, message) in messages(bytes)?.enumerate() {
        let message = message.map_err(McapReplayError::Mcap)?;
        if message.channel.id != channel_id {
            continue;
        }
        let (index, log_time) = (index as u64, message.log_time);
        let (t, g, a) = checked_sample(
            &message.data,
            (index, log_time),
            previous,
            allow_non_finite,
            &mut gaps,
        )?;
        previous = Some((t, index));
        log.time_ns.push(t);
        for k in 0..3 {
            log.gyro_rad_s[k].push(g[k]);
            log.accel_m_s2[k].push(a[k]);
        }
    }
    log.report.samples = log.time_ns.len() as u64;
    log.report.first_t_ns = log.time_ns.first().copied().unwrap_or(0);
    log.report.last_t_ns = log.time_ns.last().copied().unwrap_or(0);
    log.report.gaps = gaps.report();
    Ok(log)
}

/// One message's sample: its stamp (ns), rad/s and m/s², refused when it does not
/// decode, its stamp does not increase past `previous` (stamp, index), or (unless
/// `allow_non_finite`) a value is NaN or ±inf. Each step between stamps goes to `gaps`.
fn checked_sample(
    data: &[u8],
    (index, log_time): (u64, u64),
    previous: Option<(u64, u64)>,
    allow_non_finite: bool,
    gaps: &mut GapFinder,
) -> Result<(u64, [f64; 3], [f64; 3]), McapReplayError> {
    let imu = cdr::decode_imu(data).map_err(|source| McapReplayError::Decode {
        index,
        log_time,
        source,
    })?;
    let t = imu.stamp_ns;
    if let Some((previous_ns, previous_index)) = previous {
        if t <= previous_ns {
            return Err(McapReplayError::NotIncreasing {
                index,
                log_time,
                stamp_ns: t,
                previous_ns,
                previous_index,
            });
        }
        gaps.push(t - previous_ns, index);
    }
    let (g, a) = (imu.angular_velocity_rad_s, imu.linear_acceleration_m_s2);
    if !allow_non_finite && !g.iter().chain(&a).all(|v| v.is_finite()) {
        return Err(McapReplayError::NonFinite { index, log_time });
    }
    Ok((t, g, a))
}

fn messages(bytes: &[u8]) -> Result<mcap::MessageStream<'_>, McapReplayError> {
    mcap::MessageStream::new(bytes).map_err(McapReplayError::Mcap)
}

/// A channel that has messages, as the file declares it.
#[derive(Debug)]
struct ChannelSeen {
    topic: String,
    schema: String,
    encoding: String,
    messages: u64,
}

impl ChannelSeen {
    fn is_imu(&self) -> bool {
        self.schema == cdr::IMU_SCHEMA_NAME && self.encoding == cdr::MESSAGE_ENCODING
    }
}

/// The channels of the file's messages, by id.
fn channels(bytes: &[u8]) -> Result<BTreeMap<u16, ChannelSeen>, McapReplayError> {
    let mut seen = BTreeMap::new();
    for message in messages(bytes)? {
        let channel = message.map_err(McapReplayError::Mcap)?.channel;
        seen.entry(channel.id)
            .or_insert_with(|| ChannelSeen {
                topic: channel.topic.clone(),
                schema: channel
                    .schema
                    .as_ref()
                    .map_or_else(|| "<no schema>".into(), |s| s.name.clone()),
                encoding: channel.message_encoding.clone(),
                messages: 0,
            })
            .messages += 1;
    }
    Ok(seen)
}

/// The IMU channel to play: the only one, or the one on `topic`.
fn choose(
    channels: &BTreeMap<u16, ChannelSeen>,
    topic: Option<&str>,
) -> Result<(u16, String), McapReplayError> {
    let imu: Vec<(u16, &ChannelSeen)> = channels
        .iter()
        .filter(|(_, c)| c.is_imu())
        .map(|(&id, c)| (id, c))
        .collect();
    let topics = || imu.iter().map(|(_, c)| c.topic.clone()).collect::<Vec<_>>();
    match (topic, imu.as_slice()) {
        (_, []) => Err(McapReplayError::NoImuChannel {
            found: describe(channels),
        }),
        (Some(t), _) => imu
            .iter()
            .find(|(_, c)| c.topic == t)
            .map(|(id, c)| (*id, c.topic.clone()))
            .ok_or_else(|| McapReplayError::TopicNotFound {
                topic: t.to_string(),
                imu_topics: topics(),
            }),
        (None, [(id, c)]) => Ok((*id, c.topic.clone())),
        (None, _) => Err(McapReplayError::SeveralImuChannels { topics: topics() }),
    }
}

fn describe(channels: &BTreeMap<u16, ChannelSeen>) -> String {
    if channels.is_empty() {
        return "no messages".into();
    }
    let list: Vec<String> = channels
        .values()
        .map(|c| {
            format!(
                "{} ({}, {}, {} messages)",
                c.topic, c.schema, c.encoding, c.messages
            )
        })
        .collect();
    list.join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::cdr::{encode_imu, ImuMessage};
    use std::io::Cursor;

    /// A channel: topic, schema name, message encoding, messages `(stamp_ns, gyro x)`.
    type Channel<'a> = (&'a str, &'a str, &'a str, &'a [(u64, f64)]);

    /// An MCAP file with the channels given.
    fn file(channels: &[Channel<'_>]) -> Vec<u8> {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let mut buf = Vec::new();
        for (topic, schema, encoding, msgs) in channels {
            let s = w.add_schema(schema, "ros2msg", b"").unwrap();
            let c = w.add_channel(s, topic, encoding, &BTreeMap::new()).unwrap();
            for (i, &(t, g)) in msgs.iter().enumerate() {
                let msg = ImuMessage {
                    stamp_ns: t,
                    frame_id: "imu",
                    angular_velocity_rad_s: [g, 2.0, 3.0],
                    linear_acceleration_m_s2: [4.0, 5.0, 9.5],
                    angular_velocity_invalid: false,
                    linear_acceleration_invalid: false,
                };
                encode_imu(&msg, &mut buf);
                let header = mcap::records::MessageHeader {
                    channel_id: c,
                    sequence: i as u32,
                    log_time: t + 7,
                    publish_time: t,
                };
                w.write_to_known_channel(&header, &buf).unwrap();
            }
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    const IMU: &str = "sensor_msgs/msg/Imu";

    /// The fixtures written by the Python `mcap-ros2-support` writer
    /// (tests/golden/make_compressed_mcap.py): 600 messages each, 51 chunks.
    const PY_ZSTD: &[u8] = include_bytes!("../../../tests/golden/imu_zstd.mcap");
    const PY_LZ4: &[u8] = include_bytes!("../../../tests/golden/imu_lz4.mcap");

    #[test]
    fn zstd_and_lz4_chunks_of_an_independent_writer_are_read_bit_for_bit() {
        let q = |n: i64| n as f64 / 1024.0;
        for (name, bytes) in [("zstd", PY_ZSTD), ("lz4", PY_LZ4)] {
            let log = read_imu(bytes, None, false).unwrap_or_else(|e| panic!("{name}: {e:?}"));
            assert_eq!(
                (log.topic.as_str(), log.time_ns.len()),
                ("/imu0", 600),
                "{name}"
            );
            for i in 0..600usize {
                let k = i as i64;
                let t = 1_403_715_273_262_142_976 + 5_000_000 * i as u64;
                assert_eq!(log.time_ns[i], t, "{name} message {i}");
                let g = [q(k % 61 - 30), q(k % 37 - 18), q(k % 23 - 11)];
                let a = [q(k % 11 - 5), q(k % 13 - 6), q(10042 + k % 17)];
                for j in 0..3 {
                    assert_eq!(log.gyro_rad_s[j][i].to_bits(), g[j].to_bits(), "{name} {i}");
                    assert_eq!(log.accel_m_s2[j][i].to_bits(), a[j].to_bits(), "{name} {i}");
                }
            }
            assert_eq!(log.report.gaps.median_period_ns, 5_000_000);
            assert_eq!(log.report.gaps.gaps, 0);
        }
    }

    #[test]
    fn the_imu_channel_becomes_samples_with_its_stamps_and_gaps() {
        let msgs = [(1_000, 0.5), (2_000, 0.25), (3_000, -1.0), (6_000, 8.0)];
        let other: &[(u64, f64)] = &[(1_500, 0.0)];
        let bytes = file(&[
            ("/imu", IMU, "cdr", &msgs),
            ("/other", "std_msgs/msg/String", "cdr", other),
        ]);
        let log = read_imu(&bytes, None, false).unwrap();
        assert_eq!(log.topic, "/imu");
        assert_eq!(log.time_ns, vec![1_000, 2_000, 3_000, 6_000]);
        assert_eq!(log.gyro_rad_s[0], vec![0.5, 0.25, -1.0, 8.0]);
        assert_eq!(log.accel_m_s2[2], vec![9.5; 4]);
        let r = &log.report;
        assert_eq!((r.kind, r.samples), (FileKind::Mcap, 4));
        assert_eq!((r.first_t_ns, r.last_t_ns), (1_000, 6_000));
        assert_eq!((r.gaps.median_period_ns, r.gaps.gaps), (1_000, 1));
        assert_eq!(r.gaps.first[0].line, 3);
    }

    #[test]
    fn a_file_without_imu_messages_is_refused_naming_its_channels() {
        let msgs: &[(u64, f64)] = &[(1, 0.0), (2, 0.0)];
        let bytes = file(&[
            ("/chatter", "std_msgs/msg/String", "cdr", msgs),
            ("/imu_json", IMU, "json", msgs),
        ]);
        let e = read_imu(&bytes, None, false).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, McapReplayError::NoImuChannel { .. }), "{e:?}");
        assert!(
            text.contains("/chatter (std_msgs/msg/String, cdr, 2 messages)")
                && text.contains("/imu_json (sensor_msgs/msg/Imu, json, 2 messages)"),
            "{text}"
        );
        let empty = file(&[]);
        let e = read_imu(&empty, None, false).unwrap_err();
        assert!(e.to_string().ends_with("the file has: no messages"), "{e}");
    }

    #[test]
    fn several_imu_channels_need_a_topic() {
        let a: &[(u64, f64)] = &[(1, 1.0), (2, 1.0)];
        let b: &[(u64, f64)] = &[(1, 2.0)];
        let bytes = file(&[("/a", IMU, "cdr", a), ("/b", IMU, "cdr", b)]);
        match read_imu(&bytes, None, false) {
            Err(McapReplayError::SeveralImuChannels { topics }) => assert_eq!(topics, ["/a", "/b"]),
            other => panic!("{other:?}"),
        }
        let log = read_imu(&bytes, Some("/b"), false).unwrap();
        assert_eq!(
            (log.topic.as_str(), log.gyro_rad_s[0].as_slice()),
            ("/b", &[2.0][..])
        );
        assert!(matches!(
            read_imu(&bytes, Some("/c"), false),
            Err(McapReplayError::TopicNotFound { .. })
        ));
    }

    #[test]
    fn bad_messages_are_refused_naming_their_index() {
        let back: &[(u64, f64)] = &[(10, 0.0), (20, 0.0), (20, 0.0)];
        let e = read_imu(&file(&[("/imu", IMU, "cdr", back)]), None, false).unwrap_err();
        assert!(
            matches!(
                e,
                McapReplayError::NotIncreasing {
                    index: 2,
                    log_time: 27,
                    stamp_ns: 20,
                    previous_ns: 20,
                    previous_index: 1
                }
            ),
            "{e:?}"
        );
        let nan: &[(u64, f64)] = &[(10, 0.0), (20, f64::NAN)];
        let bytes = file(&[("/imu", IMU, "cdr", nan)]);
        assert!(matches!(
            read_imu(&bytes, None, false),
            Err(McapReplayError::NonFinite {
                index: 1,
                log_time: 27
            })
        ));
        assert!(read_imu(&bytes, None, true).unwrap().gyro_rad_s[0][1].is_nan());
        assert!(matches!(
            read_imu(b"not mcap", None, false),
            Err(McapReplayError::Mcap(_))
        ));
    }
}
