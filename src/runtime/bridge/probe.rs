//! `mimu bridge probe`: the Zenoh-only baseline of the bridge's latency.
//!
//! The sender puts corrected batches packed as the bridge puts them ([`payload::pack`]:
//! 128 + 33 × `batch` bytes, `batch` samples each)
//! at `rate_hz` on `mimu/<instance>/probe`, with the bridge's publisher settings
//! (congestion control `Block`, not express), stamping each batch's `raw_publish_ns`
//! right before the put. The receiver subscribes as the importer does, accounts for
//! every sequence number ([`StreamCheck`]) and records receipt − `raw_publish_ns` once
//! per sample into an HdrHistogram: the same quantity as the monitor's end-to-end
//! latency, without iceoryx2, the compensator or the bridge's copies, so that the
//! bridge's own cost shows as the ratio of the two. Across hosts both ends must share
//! a synchronised `CLOCK_MONOTONIC` (docs/pipeline.md, "Across hosts").

use super::endpoint::ZenohOptions;
use super::payload::{self, corrected_bytes};
use super::StreamKind;
use super::{BridgeError, Setting};
use crate::pipeline::clock;
use crate::pipeline::fault::{when, BridgeFault, Fault, Reader};
use crate::pipeline::histograms::{Percentiles, MAX_VALUE};
use crate::pipeline::pacing::{Pacer, Pacing};
use crate::pipeline::signals;
use crate::pipeline::stream_check::{StreamCheck, StreamCounts, Verdict};
use crate::pipeline::summary::StreamFaults;
use crate::pipeline::wait::WaitMode;
use crate::wire::{self, CorrectedBatch, BATCH_CAPACITY, FLAG_END_OF_STREAM};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::handlers::FifoChannel;
use zenoh::Wait;

/// The probe's key expression.
pub fn probe_key(instance: &str) -> String {
    format!("mimu/{instance}/probe")
}

/// Configuration of `mimu bridge probe --send`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSendConfig {
    /// Instance name in the key (`mimu/<instance>/probe`).
    pub instance: String,
    /// The Zenoh session.
    pub zenoh: ZenohOptions,
    /// Samples per second (0: as fast as possible).
    pub rate_hz: f64,
    /// Samples per batch, 1 ..= 1024.
    pub batch: usize,
    /// Samples in all.
    pub samples: Option<u64>,
    /// Stream length.
    pub duration: Option<Duration>,
    /// How to wait for each batch's deadline.
    pub pacing: Pacing,
    /// Core to pin to.
    pub core: Option<usize>,
}

/// Configuration of `mimu bridge probe --receive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeReceiveConfig {
    /// Instance name in the key.
    pub instance: String,
    /// The Zenoh session.
    pub zenoh: ZenohOptions,
    /// How to wait for the next message.
    pub wait: WaitMode,
    /// Core to pin to.
    pub core: Option<usize>,
}

/// What a probe run did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ProbeSummary {
    /// `send` or `receive`.
    pub direction: String,
    /// The key expression.
    pub key_expr: String,
    /// Mode, endpoints and scouting.
    pub zenoh: String,
    /// Rate asked for, Hz (send).
    pub rate_hz: f64,
    /// Samples per batch (send; receive: of the first batch).
    pub batch: usize,
    /// Bytes per message (packed; receive: of the first batch).
    pub payload_bytes: usize,
    /// Batches sent (send).
    pub messages_sent: u64,
    /// Samples sent (send).
    pub samples_sent: u64,
    /// Puts Zenoh refused (send).
    pub put_errors: u64,
    /// Messages whose length is not the packed length of their header (receive);
    /// refused.
    pub wrong_size_messages: u64,
    /// The receiver's accounting.
    pub accounting: StreamCounts,
    /// Receipt − put time per sample, ns (receive).
    pub latency_ns: Percentiles,
    /// Seconds from the first message to the last.
    pub elapsed_s: f64,
    /// Whether a signal ended it.
    pub stopped_by_signal: bool,
}

impl ProbeSummary {
    /// One line for the terminal.
    pub fn text(&self) -> String {
        if self.direction == "send" {
            format!(
                "probe sent {} samples in {} messages of {} bytes on {} in {:.2} s; put errors {}",
                self.samples_sent,
                self.messages_sent,
                self.payload_bytes,
                self.key_expr,
                self.elapsed_s,
                self.put_errors
            )
        } else {
            let a = &self.accounting;
            let l = &self.latency_ns;
            format!(
                "probe received {} samples ({} messages) on {}; lost {} in {} gaps, late {}, \
                 refused {}; latency µs p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}",
                a.samples_received,
                a.messages_received,
                self.key_expr,
                a.samples_lost,
                a.gaps,
                a.out_of_order_messages,
                a.faults.refused_messages() + self.wrong_size_messages,
                l.p50 as f64 / 1e3,
                l.p99 as f64 / 1e3,
                l.p999 as f64 / 1e3,
                l.max as f64 / 1e3
            )
        }
    }
}

impl StreamFaults for ProbeSummary {
    fn fault_list(&self) -> Vec<Fault> {
        let (a, mut f) = (&self.accounting, Vec::new());
        when(&mut f, a.samples_lost, |samples| BridgeFault::ProbeLost {
            samples,
            gaps: a.gaps,
        });
        let late = a.out_of_order_messages;
        when(&mut f, late, |messages| BridgeFault::ProbeOutOfOrder {
            messages,
        });
        when(&mut f, self.put_errors, |puts| {
            BridgeFault::ProbePutErrors { puts }
        });
        let wrong_size = self.wrong_size_messages;
        when(&mut f, wrong_size, |messages| BridgeFault::ProbeWrongSize {
            messages,
        });
        f.extend(a.faults.fault_list(Reader::ProbeReceiver));
        f
    }

    fn untrusted(&self) -> bool {
        self.wrong_size_messages > 0 || self.accounting.faults.any()
    }
}

fn pin(core: Option<usize>) -> Result<(), BridgeError> {
    if let Some(c) = core {
        clock::pin_to_core(c)
            .map_err(|e| BridgeError::Setup(crate::pipeline::SetupError::from(e)))?;
    }
    Ok(())
}

/// Send the probe stream, then its end marker.
pub fn send(cfg: &ProbeSendConfig) -> Result<ProbeSummary, BridgeError> {
    check_send(cfg)?;
    pin(cfg.core)?;
    let key = probe_key(&cfg.instance);
    let session = cfg.zenoh.open()?;
    let publisher = super::role::block_publisher(&session, &key)?;
    tracing::info!("probe: waiting for a subscriber of {key}");
    while !matched(&publisher) {
        if signals::stop_requested() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut s = ProbeSummary {
        direction: "send".into(),
        key_expr: key,
        zenoh: cfg.zenoh.describe(),
        rate_hz: cfg.rate_hz,
        batch: cfg.batch,
        payload_bytes: payload::packed_len(StreamKind::Corrected, cfg.batch, 0),
        ..Default::default()
    };
    let started = Instant::now();
    stream(cfg, &publisher, &mut s)?;
    s.elapsed_s = started.elapsed().as_secs_f64();
    // Stay until the receiver has left (it leaves at the end marker), at most 2 s.
    let end = Instant::now() + crate::pipeline::LINGER;
    while Instant::now() < end && matched(&publisher) {
        std::thread::sleep(Duration::from_millis(2));
    }
    s.stopped_by_signal = signals::stop_requested();
    Ok(s)
}

/// The sender's flags, checked before anything is opened.
fn check_send(cfg: &ProbeSendConfig) -> Result<(), BridgeError> {
    wire::validate_instance(&cfg.instance).map_err(|source| BridgeError::InvalidInstance {
        setting: Setting::Instance,
        name: cfg.instance.clone(),
        source,
    })?;
    if cfg.batch == 0 || cfg.batch > BATCH_CAPACITY {
        return Err(BridgeError::BatchOutOfRange { batch: cfg.batch });
    }
    if !(cfg.rate_hz == 0.0 || (cfg.rate_hz.is_finite() && cfg.rate_hz >= 1.0)) {
        return Err(BridgeError::RateOutOfRange {
            rate_hz: cfg.rate_hz,
        });
    }
    Ok(())
}

fn matched(publisher: &zenoh::pubsub::Publisher<'_>) -> bool {
    publisher
        .matching_status()
        .wait()
        .map(|m| m.matching())
        .unwrap_or(false)
}

/// The paced batches, then the end marker, counted in `s`.
fn stream(
    cfg: &ProbeSendConfig,
    publisher: &zenoh::pubsub::Publisher<'_>,
    s: &mut ProbeSummary,
) -> Result<(), BridgeError> {
    let mut b = payload::zeroed_corrected();
    b.header.stream_id = clock::now_ns() | 1;
    let mut packed = Vec::with_capacity(std::mem::size_of::<CorrectedBatch>());
    // The packing and the copy into the message, as the exporter makes them.
    let mut put = |b: &CorrectedBatch| {
        payload::pack(StreamKind::Corrected, corrected_bytes(b), &mut packed);
        publisher.put(ZBytes::from(&packed[..])).wait().is_ok()
    };
    let total = cfg.samples.unwrap_or(u64::MAX);
    let start = clock::now_ns();
    let stop_at = cfg.duration.map(|d| start + d.as_nanos() as u64);
    let mut pacer =
        Pacer::new(cfg.pacing, cfg.rate_hz, cfg.batch, start).map_err(BridgeError::Timer)?;
    let mut seq = 0u64;
    while seq < total && !signals::stop_requested() {
        let n = (cfg.batch as u64).min(total - seq);
        let next_n = (cfg.batch as u64).min(total - seq - n);
        let slot = pacer.wait(seq, n, next_n, clock::now_ns());
        if stop_at.is_some_and(|t| clock::now_ns() >= t) {
            break;
        }
        pacer.fill_times(seq, &mut b.sample_ns[..n as usize], clock::now_ns());
        b.header.first_seq = seq;
        b.header.count = n as u32;
        b.header.flags = 0;
        b.header.raw_publish_ns = clock::now_ns();
        if put(&b) {
            s.messages_sent += 1;
            s.samples_sent += n;
        } else {
            s.put_errors += 1;
        }
        pacer.after_send(slot, b.header.raw_publish_ns);
        seq += n;
    }
    b.header.first_seq = seq;
    b.header.count = 0;
    b.header.flags = FLAG_END_OF_STREAM;
    b.header.raw_publish_ns = clock::now_ns();
    if !put(&b) {
        s.put_errors += 1;
    }
    Ok(())
}

/// Receive the probe stream until its end marker or a stop request.
pub fn receive(cfg: &ProbeReceiveConfig) -> Result<ProbeSummary, BridgeError> {
    wire::validate_instance(&cfg.instance).map_err(|source| BridgeError::InvalidInstance {
        setting: Setting::Instance,
        name: cfg.instance.clone(),
        source,
    })?;
    pin(cfg.core)?;
    let key = probe_key(&cfg.instance);
    let session = cfg.zenoh.open()?;
    let subscriber = session
        .declare_subscriber(key.clone())
        .with(FifoChannel::new(super::import::ZENOH_QUEUE))
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declare a subscriber on {key}"), e))?;
    let mut hist =
        Histogram::<u64>::new_with_bounds(1, MAX_VALUE, 3).map_err(BridgeError::Histogram)?;
    let mut check = StreamCheck::default();
    let mut s = ProbeSummary {
        direction: "receive".into(),
        key_expr: key.clone(),
        zenoh: cfg.zenoh.describe(),
        ..Default::default()
    };
    let mut started: Option<Instant> = None;
    let mut last = Instant::now();
    let mut drain = signals::Drain::default();
    while drain.keep_going() {
        let Some(sample) = super::receive_next(&subscriber, cfg.wait, &key)? else {
            continue;
        };
        let now = clock::now_ns();
        started.get_or_insert_with(Instant::now);
        last = Instant::now();
        let bytes = sample.payload().to_bytes();
        match payload::check(StreamKind::Corrected, &bytes, &mut check, now) {
            Err(_) => s.wrong_size_messages += 1,
            Ok(Verdict::InOrder(n)) => {
                let sent = put_time(&bytes);
                if s.batch == 0 {
                    s.batch = n;
                    s.payload_bytes = bytes.len();
                }
                hist.saturating_record_n(now.saturating_sub(sent).clamp(1, MAX_VALUE), n as u64);
            }
            Ok(Verdict::End) => break,
            Ok(_) => {}
        }
    }
    s.elapsed_s = started.map_or(0.0, |t| (last - t).as_secs_f64());
    s.accounting = check.counts().clone();
    s.latency_ns = Percentiles::of(&hist);
    s.stopped_by_signal = signals::stop_requested();
    drop(subscriber);
    Ok(s)
}

/// `raw_publish_ns` of a corrected batch's bytes (offset 8).
fn put_time(bytes: &[u8]) -> u64 {
    bytes
        .get(8..16)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_le_bytes)
}
