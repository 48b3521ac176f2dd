//! `mimu record`'s work: subscribe to an instance's corrected stream and write every
//! sample as one `sensor_msgs/msg/Imu` message (CDR) on `/mimu/<instance>/imu` of an
//! MCAP file, until the end-of-stream marker or a stop request; the file is always
//! finished (summary and footer written), so it is valid after Ctrl-C too.
//!
//! With `raw` set, the raw stream goes into the same file too, on
//! `/mimu/<instance>/imu_raw`: the uncompensated outputs in SI, as ROS's `imu/data_raw`
//! topics carry them — sensor units scaled nominally (°/s × π/180, g × 9.80665,
//! [`crate::kernel::WIRE_SCALE`]), SI values ([`FLAG_SI_UNITS`]: a replayed EuRoC CSV
//! or MCAP file) as they are, never scaled twice. The channel is created with the
//! first raw batch, its metadata saying the units and the scale (a later batch in the
//! other units gets a channel of its own on the same topic).
//!
//! A flagged sample (status ≠ 0, `crate::kernel::status`) is recorded, never dropped:
//! `angular_velocity_covariance[0] = -1` when a gyro bit is set (saturated or not
//! finite), `linear_acceleration_covariance[0] = -1` when an accel bit is set, both
//! for any other bit (temperature unknown, and any bit this version does not name):
//! ROS's "no estimate, disregard". A non-finite value stays non-finite in the message.

use crate::io::cdr::{self, ImuMessage};
use crate::kernel::status::{NON_FINITE_ACCEL, NON_FINITE_GYRO, SATURATED_ACCEL, SATURATED_GYRO};
use crate::pipeline::clock;
use crate::pipeline::fault::{when, Fault, Reader, SequenceFault, ValueFault};
use crate::pipeline::role;
use crate::pipeline::service::IpcError;
use crate::pipeline::signals::Drain;
use crate::pipeline::source::RawUnits;
use crate::pipeline::stream_check::{StreamCheck, StreamCounts, StreamFaultCounts, Verdict};
use crate::pipeline::summary::StreamFaults;
use crate::pipeline::wait::{WaitMode, Waiter};
use crate::pipeline::SetupError;
use crate::wire::{self, CorrectedBatch, RawBatch, FLAG_RAW_UNITS, FLAG_SI_UNITS};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Default `header.frame_id`: the MIMU's body frame (REP 145).
pub const DEFAULT_FRAME_ID: &str = "mimu_body";

/// The channel topic of an instance's corrected stream.
pub fn imu_topic(instance: &str) -> String {
    format!("/mimu/{instance}/imu")
}

/// The channel topic of an instance's raw stream (`--raw`).
pub fn raw_topic(instance: &str) -> String {
    format!("/mimu/{instance}/imu_raw")
}

/// How the file's chunks are compressed (`mimu record --compression`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// Uncompressed chunks.
    None,
    /// zstd at its default level (3), as rosbag2's MCAP storage writes by default
    /// (its default writer options: `compression: Zstd`, level `Default`).
    #[default]
    Zstd,
    /// lz4 (frame format) at its default level: faster, larger files.
    Lz4,
}

impl ChunkCompression {
    /// The name the chunks' `compression` field and the command line use.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Zstd => "zstd",
            Self::Lz4 => "lz4",
        }
    }

    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::None => None,
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::Lz4 => Some(mcap::Compression::Lz4),
        }
    }
}

impl std::str::FromStr for ChunkCompression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "zstd" => Ok(Self::Zstd),
            "lz4" => Ok(Self::Lz4),
            other => Err(format!("unknown compression `{other}`: none, zstd or lz4")),
        }
    }
}

/// What to record.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordConfig {
    /// Instance whose `mimu/<instance>/corrected` is recorded.
    pub instance: String,
    /// The MCAP file written (created or truncated).
    pub output: PathBuf,
    /// `header.frame_id` of every message.
    pub frame_id: String,
    /// How to wait for the next batch (default: block on the event).
    pub wait: WaitMode,
    /// Record the raw stream too, on [`raw_topic`].
    pub raw: bool,
    /// The chunks' compression.
    pub compression: ChunkCompression,
}

impl RecordConfig {
    /// Record `instance` into `output` with the defaults: frame `mimu_body`, event wait.
    pub fn new(instance: &str, output: &Path) -> Self {
        Self {
            instance: instance.to_string(),
            output: output.to_path_buf(),
            frame_id: DEFAULT_FRAME_ID.to_string(),
            wait: WaitMode::Event,
            raw: false,
            compression: ChunkCompression::default(),
        }
    }
}

/// Why a recording failed.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The instance name is not valid.
    #[error("instance")]
    Instance(#[from] wire::InstanceNameError),
    /// Opening the instance's services failed.
    #[error("opening the instance")]
    Setup(#[from] SetupError),
    /// Creating the corrected subscriber or its event listener failed.
    #[error("subscribing to the corrected stream")]
    Ipc(#[from] IpcError),
    /// The output file could not be created.
    #[error("creating {}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Writing the MCAP file failed (a full disk, an I/O error).
    #[error("writing {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The MCAP writer's error.
        #[source]
        source: mcap::McapError,
    },
    /// Receiving from the corrected service failed.
    #[error("iceoryx2: receive corrected batch: {error:?}")]
    Receive {
        /// iceoryx2's error.
        error: iceoryx2::port::ReceiveError,
    },
}

/// Progress of a recording, handed to the caller about once a second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordProgress {
    /// Messages (samples) written so far.
    pub messages: u64,
    /// Seconds since the first batch.
    pub elapsed_s: f64,
}

/// The final report of a recording (`mimu record --summary`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RecordSummary {
    /// Instance recorded.
    pub instance: String,
    /// The MCAP file.
    pub output: PathBuf,
    /// Its channel topic.
    pub topic: String,
    /// `header.frame_id` of the messages.
    pub frame_id: String,
    /// The corrected channel's counts (at the top level of the JSON).
    #[serde(flatten)]
    pub channel: ChannelCounts,
    /// Samples recorded with a gyro status bit (`angular_velocity_covariance[0] = -1`).
    pub gyro_flagged_samples: u64,
    /// Samples recorded with an accel status bit (`linear_acceleration_covariance[0] = -1`).
    pub accel_flagged_samples: u64,
    /// Samples of a relay stream: raw sensor units in fields that say rad/s and m/s².
    pub raw_units_samples: u64,
    /// Size of the finished file, bytes.
    pub file_bytes: u64,
    /// From the arrival of the first batch to the end of writing the last, seconds.
    pub elapsed_s: f64,
    /// `messages_written / elapsed_s` (0 when nothing or one batch arrived).
    pub samples_per_s: f64,
    /// `spin`, `event` or `yield`.
    pub wait: String,
    /// The chunks' compression: `none`, `zstd` or `lz4`.
    pub compression: String,
    /// The raw channel, when recorded.
    pub raw: Option<RawChannelSummary>,
}

/// What one channel of the file holds, from the stream's accounting
/// ([`crate::pipeline::stream_check`]), counted from sequence 0: the samples before
/// the first the recorder received are lost too (one more gap), since the file should
/// have held them.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ChannelCounts {
    /// Messages written, one per sample received.
    pub messages_written: u64,
    /// Batches received in order (the end marker not counted).
    pub batches_received: u64,
    /// Sequence number of the first sample received (a recorder that joins late
    /// misses the samples before it); none if nothing arrived.
    pub first_seq: Option<u64>,
    /// Sequence numbers from 0 to the end of the stream that never arrived: before the
    /// first received, gaps, and after the last (when the end marker was seen).
    pub samples_lost: u64,
    /// Separate runs of missing sequence numbers.
    pub gaps: u64,
    /// Batches whose sequence went backwards (two compensators on one instance).
    pub out_of_order_messages: u64,
    /// Samples the stream published, from its end marker.
    pub stream_samples: Option<u64>,
    /// Whether the end marker arrived (else the recording was stopped).
    pub end_of_stream_seen: bool,
    /// Times a new stream id followed the end of the last one (a restarted
    /// publisher).
    pub stream_restarts: u64,
    /// Messages refused (malformed, another stream's, implausible; never written)
    /// and streams cut short by a dead publisher.
    #[serde(flatten)]
    pub stream_faults: StreamFaultCounts,
}

impl ChannelCounts {
    /// Take the stream's figures from its accounting.
    fn fill(&mut self, c: &StreamCounts) {
        (self.samples_lost, self.gaps) = c.loss_from_zero();
        self.out_of_order_messages = c.out_of_order_messages;
        self.stream_samples = c.stream_samples;
        self.end_of_stream_seen = c.end_of_stream_seen;
        self.stream_restarts = c.stream_restarts;
        self.stream_faults = c.faults.clone();
    }

    /// The channel's faults, `raw` for the raw channel's.
    fn fault_list(&self, raw: bool, f: &mut Vec<Fault>) {
        when(f, self.samples_lost, |samples| {
            SequenceFault::RecorderLost {
                samples,
                gaps: self.gaps,
                raw,
            }
        });
        when(f, self.out_of_order_messages, |messages| {
            SequenceFault::OutOfOrder { messages, raw }
        });
        let reader = if raw {
            Reader::RecorderRaw
        } else {
            Reader::Recorder
        };
        f.extend(self.stream_faults.fault_list(reader));
    }
}

/// What the raw channel (`--raw`) holds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RawChannelSummary {
    /// Its topic.
    pub topic: String,
    /// Samples that were SI already ([`FLAG_SI_UNITS`]), written as they are (the
    /// others were scaled nominally).
    pub si_samples: u64,
    /// Its counts, as the corrected channel's.
    #[serde(flatten)]
    pub channel: ChannelCounts,
}

impl StreamFaults for RecordSummary {
    fn untrusted(&self) -> bool {
        self.channel.stream_faults.any()
            || self
                .raw
                .as_ref()
                .is_some_and(|r| r.channel.stream_faults.any())
    }

    fn fault_list(&self) -> Vec<Fault> {
        let mut f = Vec::new();
        self.channel.fault_list(false, &mut f);
        if let Some(r) = &self.raw {
            r.channel.fault_list(true, &mut f);
        }
        let relayed = self.raw_units_samples;
        when(&mut f, relayed, |samples| ValueFault::RelayUnits {
            samples,
        });
        f
    }
}

/// Which triads of a sample are recorded as not to be used (covariance[0] = -1): a
/// gyro status bit marks the angular velocity, an accel bit the acceleration, and any
/// other bit (temperature unknown, or one this version does not name) both: a bit
/// that is not known to concern one triad alone cannot leave either marked good.
fn invalid_triads(status: u8) -> (bool, bool) {
    const GYRO: u8 = SATURATED_GYRO | NON_FINITE_GYRO;
    const ACCEL: u8 = SATURATED_ACCEL | NON_FINITE_ACCEL;
    let both = status & !(GYRO | ACCEL) != 0;
    (status & GYRO != 0 || both, status & ACCEL != 0 || both)
}

/// The raw channel's metadata and the scale to SI (rad/s, m/s² per raw unit) of a
/// raw stream in `units`.
fn raw_channel_metadata(units: RawUnits) -> (BTreeMap<String, String>, (f64, f64)) {
    let (values, scale) = match units {
        RawUnits::Sensor => (
            "uncompensated raw outputs, scaled nominally to SI",
            crate::kernel::WIRE_SCALE,
        ),
        RawUnits::Si => (
            "uncompensated raw outputs, SI as received (FLAG_SI_UNITS), not scaled",
            (1.0, 1.0),
        ),
    };
    let unit_name = match units {
        RawUnits::Sensor => "sensor",
        RawUnits::Si => "si",
    };
    let metadata = BTreeMap::from([
        ("mimu.values".to_string(), values.to_string()),
        ("mimu.raw_units".to_string(), unit_name.to_string()),
        (
            "mimu.gyro_scale_rad_s_per_raw".to_string(),
            scale.0.to_string(),
        ),
        (
            "mimu.accel_scale_m_s2_per_raw".to_string(),
            scale.1.to_string(),
        ),
    ]);
    (metadata, scale)
}

/// The samples of a batch the recorder can hold: `count`, at most the batch's
/// capacity (a header claiming more is not believed), so what is counted is what is
/// written.
fn batch_len(count: u32) -> usize {
    (count as usize).min(wire::BATCH_CAPACITY)
}

/// The MCAP file being written, its corrected channel and (`--raw`) its raw one.
struct ImuFile {
    writer: mcap::Writer<BufWriter<File>>,
    schema: u16,
    channel: u16,
    /// The raw channels created so far (`--raw`): their units, id and scale to SI.
    raw_channels: Vec<(RawUnits, u16, (f64, f64))>,
    raw_topic: String,
    path: PathBuf,
    frame_id: String,
    buf: Vec<u8>,
}

impl ImuFile {
    fn create(cfg: &RecordConfig) -> Result<Self, RecordError> {
        let path = cfg.output.clone();
        let file = File::create(&path).map_err(|source| RecordError::Create {
            path: path.clone(),
            source,
        })?;
        let write_err = |source| RecordError::Write {
            path: path.clone(),
            source,
        };
        // One compression thread: the recorder stays on its own core (a zstd worker
        // pool would take the other roles' cores).
        let options = mcap::WriteOptions::new()
            .compression(cfg.compression.mcap())
            .compression_threads(0)
            .profile("ros2")
            .library(concat!("mimu ", env!("CARGO_PKG_VERSION")));
        let mut writer = options
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(write_err)?;
        let schema = writer
            .add_schema(
                cdr::IMU_SCHEMA_NAME,
                cdr::IMU_SCHEMA_ENCODING,
                cdr::IMU_SCHEMA_TEXT.as_bytes(),
            )
            .map_err(write_err)?;
        let channel = writer
            .add_channel(
                schema,
                &imu_topic(&cfg.instance),
                cdr::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .map_err(write_err)?;
        Ok(Self {
            writer,
            schema,
            channel,
            raw_channels: Vec::new(),
            raw_topic: raw_topic(&cfg.instance),
            path: path.clone(),
            frame_id: cfg.frame_id.clone(),
            buf: Vec::new(),
        })
    }

    /// The raw channel of `units` and its scale to SI, created on first use.
    fn raw_channel(&mut self, units: RawUnits) -> Result<(u16, (f64, f64)), RecordError> {
        if let Some(&(_, id, scale)) = self.raw_channels.iter().find(|c| c.0 == units) {
            return Ok((id, scale));
        }
        let (metadata, scale) = raw_channel_metadata(units);
        let id = self
            .writer
            .add_channel(
                self.schema,
                &self.raw_topic,
                cdr::MESSAGE_ENCODING,
                &metadata,
            )
            .map_err(|e| self.err(e))?;
        self.raw_channels.push((units, id, scale));
        Ok((id, scale))
    }

    fn err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            source,
        }
    }

    /// One message per sample of the batch; counts the flagged ones.
    fn write_batch(
        &mut self,
        b: &CorrectedBatch,
        s: &mut RecordSummary,
    ) -> Result<(), RecordError> {
        let h = &b.header;
        let n = batch_len(h.count);
        for i in 0..n {
            let (gyro_bad, accel_bad) = invalid_triads(b.status[i]);
            s.gyro_flagged_samples += gyro_bad as u64;
            s.accel_flagged_samples += accel_bad as u64;
            let msg = ImuMessage {
                stamp_ns: b.sample_ns[i],
                frame_id: &self.frame_id,
                angular_velocity_rad_s: [0, 1, 2].map(|k| b.gyro_rad_s[k][i] as f64),
                linear_acceleration_m_s2: [0, 1, 2].map(|k| b.accel_m_s2[k][i] as f64),
                angular_velocity_invalid: gyro_bad,
                linear_acceleration_invalid: accel_bad,
            };
            let seq = h.first_seq + i as u64;
            let (w, b, p) = (&mut self.writer, &mut self.buf, &self.path);
            Self::write_message(w, b, p, self.channel, &msg, seq, h.done_ns)?;
        }
        s.channel.messages_written += n as u64;
        // A relay of SI input carries SI values: only sensor units are a fault.
        if h.flags & FLAG_RAW_UNITS != 0 && h.flags & FLAG_SI_UNITS == 0 {
            s.raw_units_samples += n as u64;
        }
        Ok(())
    }

    /// One message per raw sample, in SI: sensor units scaled nominally, SI values as
    /// they are.
    fn write_raw_batch(
        &mut self,
        b: &RawBatch,
        s: &mut RawChannelSummary,
    ) -> Result<(), RecordError> {
        let h = &b.header;
        let units = RawUnits::of_flags(h.flags);
        let (channel, (gs, as_)) = self.raw_channel(units)?;
        if units == RawUnits::Si {
            s.si_samples += batch_len(h.count) as u64;
        }
        let n = batch_len(h.count);
        for i in 0..n {
            let msg = ImuMessage {
                stamp_ns: b.sample_ns[i],
                frame_id: &self.frame_id,
                angular_velocity_rad_s: [0, 1, 2].map(|k| b.gyro_raw[k][i] as f64 * gs),
                linear_acceleration_m_s2: [0, 1, 2].map(|k| b.accel_raw[k][i] as f64 * as_),
                angular_velocity_invalid: false,
                linear_acceleration_invalid: false,
            };
            let seq = h.first_seq + i as u64;
            let (w, b, p) = (&mut self.writer, &mut self.buf, &self.path);
            Self::write_message(w, b, p, channel, &msg, seq, h.publish_ns)?;
        }
        s.channel.messages_written += n as u64;
        Ok(())
    }

    /// Encode and write one message; `seq` is the sample's number (MCAP keeps it
    /// modulo 2³²), its sample time the log time. (Over the fields, not `self`, so
    /// that a message may borrow the frame id.)
    fn write_message(
        writer: &mut mcap::Writer<BufWriter<File>>,
        buf: &mut Vec<u8>,
        path: &Path,
        channel: u16,
        msg: &ImuMessage<'_>,
        seq: u64,
        publish_ns: u64,
    ) -> Result<(), RecordError> {
        cdr::encode_imu(msg, buf);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: seq as u32,
            log_time: msg.stamp_ns,
            publish_time: publish_ns,
        };
        writer
            .write_to_known_channel(&header, buf)
            .map_err(|source| RecordError::Write {
                path: path.to_path_buf(),
                source,
            })
    }

    /// Write the summary section and the footer; the file's size.
    fn finish(mut self) -> Result<u64, RecordError> {
        self.writer.finish().map_err(|e| self.err(e))?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecordError::Write {
                path: self.path.clone(),
                source: mcap::McapError::Io(e.into_error()),
            })?;
        file.sync_all().map_err(|e| RecordError::Write {
            path: self.path.clone(),
            source: mcap::McapError::Io(e),
        })?;
        Ok(file.metadata().map(|m| m.len()).unwrap_or(0))
    }
}

/// Record the corrected stream of `cfg.instance` into `cfg.output` until its end
/// marker or a stop request (`crate::pipeline::signals`, then a drain of
/// `signals::DRAIN`); `progress` is called about once a second while batches arrive.
/// The file is finished in every case but an I/O error.
pub fn record(
    cfg: &RecordConfig,
    mut progress: impl FnMut(&RecordProgress),
) -> Result<RecordSummary, RecordError> {
    wire::validate_instance(&cfg.instance)?;
    // Holds the services and, dropped last, removes the instance's last file if this
    // process is the last one out.
    let instance = role::open(&cfg.instance, "record", None)?;
    let services = &instance.services;
    let subscriber = services.corrected_subscriber()?;
    let waiter = Waiter::new(cfg.wait, || services.corrected_listener())?;
    let mut file = ImuFile::create(cfg)?;
    let mut s = RecordSummary {
        instance: cfg.instance.clone(),
        output: cfg.output.clone(),
        topic: imu_topic(&cfg.instance),
        frame_id: cfg.frame_id.clone(),
        wait: cfg.wait.as_str().to_string(),
        compression: cfg.compression.as_str().to_string(),
        ..RecordSummary::default()
    };
    tracing::info!(
        "recording mimu/{}/corrected into {} ({})",
        cfg.instance,
        cfg.output.display(),
        s.topic
    );
    let mut raw = cfg
        .raw
        .then(|| RawSide::open(services, &cfg.instance))
        .transpose()?;
    let mut rx = CorrectedInput {
        subscriber: &subscriber,
        waiter: &waiter,
        check: StreamCheck::default(),
        first_ns: None,
        last_ns: 0,
        next_progress_ns: 0,
    };
    let result = rx.receive_all(&mut file, &mut raw, &mut s, &mut progress);
    s.channel.fill(rx.check.counts());
    s.raw = raw.map(RawSide::into_summary);
    // Finish the file even after a receive error, so what was written stays readable.
    let finished = file.finish();
    result?;
    s.file_bytes = finished?;
    if let Some(start) = rx.first_ns {
        s.elapsed_s = (rx.last_ns - start) as f64 * 1e-9;
        if s.elapsed_s > 0.0 {
            s.samples_per_s = s.channel.messages_written as f64 / s.elapsed_s;
        }
    }
    drop(subscriber);
    drop(waiter);
    drop(instance);
    Ok(s)
}

/// The corrected stream's subscriber, its accounting and the recording's times
/// (`CLOCK_MONOTONIC` ns).
struct CorrectedInput<'a> {
    subscriber: &'a crate::pipeline::service::CorrectedSubscriberPort,
    waiter: &'a Waiter,
    check: StreamCheck,
    /// Arrival of the first batch written.
    first_ns: Option<u64>,
    /// End of writing the last batch.
    last_ns: u64,
    /// When progress is next handed to the caller.
    next_progress_ns: u64,
}

impl CorrectedInput<'_> {
    /// Write every corrected batch in order (and the raw stream's, with `raw`) until
    /// the end marker or a stop request.
    fn receive_all(
        &mut self,
        file: &mut ImuFile,
        raw: &mut Option<RawSide>,
        s: &mut RecordSummary,
        progress: &mut impl FnMut(&RecordProgress),
    ) -> Result<(), RecordError> {
        let mut drain = Drain::default();
        while drain.keep_going() {
            if let Some(raw) = raw.as_mut() {
                raw.drain(file)?;
            }
            let sample = self
                .subscriber
                .receive()
                .map_err(|error| RecordError::Receive { error })?;
            let Some(sample) = sample else {
                self.waiter.idle();
                continue;
            };
            let b = sample.payload();
            match self.check.corrected(&b.header, clock::now_ns()) {
                Verdict::InOrder(_) => {}
                Verdict::End => break,
                // Counted (behind the sequence, refused, a repeat), never written.
                Verdict::Late(_) | Verdict::RepeatedEnd | Verdict::Refused(_) => continue,
            }
            let start = *self.first_ns.get_or_insert_with(clock::now_ns);
            s.channel.first_seq.get_or_insert(b.header.first_seq);
            s.channel.batches_received += 1;
            file.write_batch(b, s)?;
            self.written(start, s, progress);
        }
        // The raw end marker went out before the corrected one: what is left of the
        // raw stream is in the queue already (a grace period for a slow reader).
        if let Some(raw) = raw.as_mut() {
            raw.finish(file, self.check.counts().end_of_stream_seen)?;
        }
        Ok(())
    }

    /// After a batch was written (the rate covers the recorder's whole work): the
    /// time, and progress about once a second.
    fn written(
        &mut self,
        start: u64,
        s: &RecordSummary,
        progress: &mut impl FnMut(&RecordProgress),
    ) {
        let now = clock::now_ns();
        self.last_ns = now;
        if now >= self.next_progress_ns {
            self.next_progress_ns = now + 1_000_000_000;
            progress(&RecordProgress {
                messages: s.channel.messages_written,
                elapsed_s: (now - start) as f64 * 1e-9,
            });
        }
    }
}

/// The raw stream's subscriber and accounting (`--raw`).
struct RawSide {
    subscriber: crate::pipeline::service::RawSubscriberPort,
    check: StreamCheck,
    summary: RawChannelSummary,
}

impl RawSide {
    fn open(
        services: &crate::pipeline::service::Services,
        instance: &str,
    ) -> Result<Self, RecordError> {
        Ok(Self {
            subscriber: services.raw_subscriber()?,
            check: StreamCheck::default(),
            summary: RawChannelSummary {
                topic: raw_topic(instance),
                ..Default::default()
            },
        })
    }

    /// Write every raw batch that has arrived in order; whether the end marker came.
    fn drain(&mut self, file: &mut ImuFile) -> Result<bool, RecordError> {
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|error| RecordError::Receive { error })?
        {
            let b = sample.payload();
            let h = b.header;
            match self.check.raw(&h, clock::now_ns()) {
                Verdict::InOrder(_) => {}
                Verdict::End => return Ok(true),
                Verdict::Late(_) | Verdict::RepeatedEnd | Verdict::Refused(_) => continue,
            }
            let s = &mut self.summary;
            s.channel.first_seq.get_or_insert(h.first_seq);
            s.channel.batches_received += 1;
            file.write_raw_batch(b, s)?;
        }
        Ok(false)
    }

    /// After the corrected stream: drain the rest of the raw one, until its end
    /// marker (waiting up to [`RAW_GRACE`] for it when the corrected stream ended).
    fn finish(&mut self, file: &mut ImuFile, corrected_ended: bool) -> Result<(), RecordError> {
        let give_up = clock::now_ns() + RAW_GRACE.as_nanos() as u64;
        while !self.check.counts().end_of_stream_seen {
            if self.drain(file)? || !corrected_ended || clock::now_ns() > give_up {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        Ok(())
    }

    /// The raw channel's figures, counted from sequence 0 as the corrected ones.
    fn into_summary(self) -> RawChannelSummary {
        let mut s = self.summary;
        s.channel.fill(self.check.counts());
        s
    }
}

/// How long the recorder waits for the raw end marker after the corrected one.
const RAW_GRACE: std::time::Duration = std::time::Duration::from_secs(1);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_status_bit_marks_its_own_triad_and_a_good_sample_neither() {
        assert_eq!(invalid_triads(0), (false, false));
        assert_eq!(invalid_triads(SATURATED_GYRO), (true, false));
        assert_eq!(invalid_triads(NON_FINITE_GYRO), (true, false));
        assert_eq!(invalid_triads(SATURATED_ACCEL), (false, true));
        assert_eq!(invalid_triads(NON_FINITE_ACCEL), (false, true));
        assert_eq!(
            invalid_triads(SATURATED_GYRO | NON_FINITE_ACCEL),
            (true, true)
        );
        // Temperature unknown, and every bit no triad owns, mark both.
        use crate::kernel::status::TEMPERATURE_UNKNOWN;
        assert_eq!(invalid_triads(TEMPERATURE_UNKNOWN), (true, true));
        for bit in 5..8 {
            assert_eq!(invalid_triads(1 << bit), (true, true), "bit {bit}");
        }
    }

    #[test]
    fn the_raw_channel_says_its_units_and_si_values_are_not_scaled_again() {
        let (m, scale) = raw_channel_metadata(RawUnits::Si);
        assert_eq!(scale, (1.0, 1.0));
        assert_eq!(m["mimu.raw_units"], "si");
        assert_eq!(m["mimu.gyro_scale_rad_s_per_raw"], "1");
        let (m, scale) = raw_channel_metadata(RawUnits::Sensor);
        assert_eq!(scale, crate::kernel::WIRE_SCALE);
        assert_eq!(m["mimu.raw_units"], "sensor");
    }

    #[test]
    fn sequence_accounting_counts_gaps_late_joins_and_the_tail() {
        let h = |first_seq, count, flags| wire::CorrectedHeader {
            stream_id: 7,
            first_seq,
            count,
            flags,
            ..Default::default()
        };
        let mut c = StreamCheck::default();
        for x in [
            h(10, 10, 0), // joined late: 0..10 missed
            h(20, 10, 0),
            h(35, 5, 0),                        // 30..35 missed
            h(30, 5, 0),                        // backwards
            h(50, 0, wire::FLAG_END_OF_STREAM), // 40..50 never came
        ] {
            c.corrected(&x, 0);
        }
        let mut s = RecordSummary::default();
        s.channel.fill(c.counts());
        assert_eq!(
            (
                s.channel.samples_lost,
                s.channel.gaps,
                s.channel.out_of_order_messages
            ),
            (25, 3, 1)
        );
        assert_eq!(s.channel.stream_samples, Some(50));
        let f = s.fault_list();
        assert!(
            matches!(
                f.as_slice(),
                [
                    Fault::Sequence(SequenceFault::RecorderLost {
                        samples: 25,
                        gaps: 3,
                        raw: false
                    }),
                    Fault::Sequence(SequenceFault::OutOfOrder {
                        messages: 1,
                        raw: false
                    }),
                ]
            ),
            "{f:?}"
        );
        // A new stream id after the end starts again at 0 without a gap.
        c.corrected(
            &wire::CorrectedHeader {
                stream_id: 8,
                ..h(0, 5, 0)
            },
            0,
        );
        s.channel.fill(c.counts());
        assert_eq!((s.channel.samples_lost, s.channel.stream_restarts), (25, 1));
    }
}
