//! The sending side: an instance's local streams put on Zenoh.
//!
//! Order of start-up, so that no sample is published before the whole chain listens:
//! the Zenoh publishers are declared first and the exporter waits until a subscriber
//! on the network matches every exported key (the importer on the other host, which
//! itself waits for its local subscribers); only then does it subscribe to the local
//! streams, corrected before raw, so a publisher waiting for its subscribers
//! (`mimu publish --wait-subscribers 2`: the compensator and this bridge) starts when
//! the far end is ready.
//!
//! Each batch is put packed ([`payload`]: its header and the first `count` elements of
//! each array, plain copies of the shared-memory bytes), with congestion control `Block`
//! (see docs/pipeline.md, "Across hosts": the drop point stays in iceoryx2's queue,
//! where the local sender counts the messages this bridge missed against its port
//! `bridge (pid N)`). The two local queues are served in turn, at most
//! [`ROUND_MESSAGES`] messages of one before the other is looked at (an unbounded
//! drain of raw, whose puts are slower than its arrivals, would leave the corrected
//! queue unread for ever); before each corrected batch the raw queue is read up to
//! its raw twin (same `first_seq`, at most a queue's worth), so a raw batch always leaves before its corrected
//! twin (the remote monitor holds raw batches until their twins come).
//!
//! A local publisher that dies (SIGKILL) sends no end marker. When both queues are
//! empty and a stream is open, the exporter looks for its publisher as the compensator
//! does (`role::Liveness`: iceoryx2's dead-node clean-up, then the service's publisher
//! count, at most every 200 ms; never on the hot path). Gone, the stream is ended here
//! as cut short and on Zenoh: a corrected end marker flagged
//! [`wire::FLAG_SOURCE_LOST`]; a raw end marker (whose header cannot carry that flag)
//! with the attachment [`SOURCE_LOST_ATTACHMENT`]; either with the samples accounted.

use super::endpoint::ZenohOptions;
use super::payload::{self, corrected_bytes, raw_bytes};
use super::role as bridge_role;
use super::summary::{BridgeSummary, StreamSummary};
use super::{key_expr, BridgeError, StreamKind};
use crate::pipeline::clock;
use crate::pipeline::ready::ReadySignal;
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::service::{
    CorrectedSubscriberPort, RawSubscriberPort, Services, SUBSCRIBER_BUFFER,
};
use crate::pipeline::signals;
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::pipeline::wait::{WaitMode, Waiter};
use crate::wire;
use iceoryx2::port::update_connections::UpdateConnections;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::handlers::FifoChannelHandler;
use zenoh::matching::{MatchingListener, MatchingStatus};
use zenoh::pubsub::Publisher;
use zenoh::Wait;

/// Messages of one stream taken per round before the other stream's queue is looked
/// at again. Small against the local queues, so a slow put never leaves one queue
/// unread for long. (Before a corrected batch, the raw batches up to its twin are
/// taken, at most a queue's worth, [`SUBSCRIBER_BUFFER`]: they were all published
/// before it, so they are in the queue already and the wait is bounded.)
pub const ROUND_MESSAGES: usize = 16;

/// The Zenoh attachment of a raw end marker the exporter wrote for a local publisher
/// that died without one: the importer ends the raw stream as cut short instead of
/// publishing the marker, so its local readers find the publisher gone.
pub const SOURCE_LOST_ATTACHMENT: &[u8] = b"mimu:source-lost";

/// Configuration of `mimu bridge --export`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportConfig {
    /// The local instance (and the instance in the key expressions).
    pub instance: String,
    /// Streams to export.
    pub streams: Vec<StreamKind>,
    /// The Zenoh session.
    pub zenoh: ZenohOptions,
    /// Core to pin to.
    pub core: Option<usize>,
    /// How to wait for local messages (event by default: the bridge leaves its core to
    /// others between batches).
    pub wait: WaitMode,
    /// End after forwarding the end marker of every exported stream.
    pub exit_on_end: bool,
    /// How long Zenoh may be unable to send (the link, the importer or Zenoh's own
    /// threads held up) before a put blocks: sizes Zenoh's transmission queue
    /// (`tx_queue`).
    #[serde(default = "default_stall_budget")]
    pub stall_budget: Duration,
    /// The stream's rate the queue is sized for, samples/s (0: unpaced, the largest
    /// queue).
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// The stream's samples per message the queue is sized for.
    #[serde(default = "default_batch")]
    pub batch: usize,
}

/// The stall budget `mimu bridge --export` sizes for by default: the VM's usual stalls
/// are 5–10 ms, under load a few reach 100–200 ms.
pub const DEFAULT_STALL_BUDGET: Duration = Duration::from_millis(250);

fn default_stall_budget() -> Duration {
    DEFAULT_STALL_BUDGET
}

fn default_rate_hz() -> f64 {
    10_000.0
}

fn default_batch() -> usize {
    1
}

/// Bytes of one Zenoh batch (its default `transport/link/tx/batch_size`, the most).
pub const ZENOH_BATCH_BYTES: usize = 65_535;
/// Batches Zenoh's queue of one priority holds by default (`data`) and at most.
pub const ZENOH_QUEUE_BATCHES: std::ops::RangeInclusive<usize> = 4..=16;
/// Zenoh's framing per put inside a batch, bytes (message header, declared key id,
/// attachment flag, length): a generous bound for the sizing.
const ZENOH_PUT_OVERHEAD_BYTES: usize = 32;

/// The transmission queue the exporter asks of Zenoh, and what it holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TxQueue {
    /// Batches of [`ZENOH_BATCH_BYTES`] in the data priority's queue.
    pub batches: usize,
    /// How long they hold the exported streams at the sized rate, ms (infinite at
    /// rate 0: no rate to hold).
    pub holds_ms: f64,
    /// Whether that is at least the stall budget.
    pub covers_budget: bool,
}

/// Size Zenoh's queue so that the streams `streams`, at `rate_hz` samples/s in
/// messages of `batch`, fill it in no less than `budget`: while Zenoh cannot send, the
/// puts fill its batches up to [`ZENOH_BATCH_BYTES`] each, so the queue needs
/// `bytes/s × budget / batch bytes` of them, between Zenoh's default and its maximum
/// ([`ZENOH_QUEUE_BATCHES`]). Unpaced (`rate_hz` 0): the maximum.
pub fn tx_queue(rate_hz: f64, batch: usize, streams: &[StreamKind], budget: Duration) -> TxQueue {
    let batch = batch.clamp(1, wire::BATCH_CAPACITY);
    let message_bytes: usize = streams
        .iter()
        .map(|&k| payload::packed_len(k, batch, 0) + ZENOH_PUT_OVERHEAD_BYTES)
        .sum();
    let bytes_per_s = rate_hz.max(0.0) / batch as f64 * message_bytes as f64;
    let max = *ZENOH_QUEUE_BATCHES.end();
    let needed = bytes_per_s * budget.as_secs_f64() / ZENOH_BATCH_BYTES as f64;
    let batches = if bytes_per_s > 0.0 && needed.is_finite() {
        (needed.ceil() as usize).clamp(*ZENOH_QUEUE_BATCHES.start(), max)
    } else {
        max
    };
    let holds_ms = batches as f64 * ZENOH_BATCH_BYTES as f64 / bytes_per_s * 1e3;
    TxQueue {
        batches,
        holds_ms,
        covers_budget: holds_ms >= budget.as_secs_f64() * 1e3,
    }
}

/// The Zenoh configuration of `cfg` with the data queue sized by [`tx_queue`] (over
/// what a configuration file says: the budget is the flag's).
fn sized_config(cfg: &ExportConfig, streams: &[StreamKind]) -> Result<zenoh::Config, BridgeError> {
    let q = tx_queue(cfg.rate_hz, cfg.batch, streams, cfg.stall_budget);
    let budget_ms = cfg.stall_budget.as_secs_f64() * 1e3;
    if q.covers_budget {
        tracing::info!(
            "bridge export: Zenoh's queue {} batches, {:.0} ms of the streams at {} Hz × {} \
             (stall budget {budget_ms:.0} ms)",
            q.batches,
            q.holds_ms,
            cfg.rate_hz,
            cfg.batch
        );
    } else {
        tracing::warn!(
            "bridge export: a stall budget of {budget_ms:.0} ms at {} Hz × {} needs more than \
             Zenoh's largest queue ({} batches: {:.0} ms); longer stalls back up into the \
             local iceoryx2 queue ({SUBSCRIBER_BUFFER} messages), then count as undelivered",
            cfg.rate_hz,
            cfg.batch,
            q.batches,
            q.holds_ms
        );
    }
    let mut config = cfg.zenoh.config()?;
    let key = "transport/link/tx/queue/size/data";
    config
        .insert_json5(key, &q.batches.to_string())
        .map_err(|e| BridgeError::ZenohKey {
            key: key.to_string(),
            value: None,
            detail: e.to_string(),
        })?;
    Ok(config)
}

/// One exported stream.
struct Lane {
    kind: StreamKind,
    // Declared (so dropped) before its publisher: it is undeclared through it.
    matching: MatchingListener<FifoChannelHandler<MatchingStatus>>,
    publisher: Publisher<'static>,
    matched: bool,
    check: StreamCheck,
    /// When the stream's local publisher was last looked for (idle only).
    liveness: role::Liveness,
    s: StreamSummary,
    /// The packed message being put (reused).
    packed: Vec<u8>,
}

impl Lane {
    /// Declare the Zenoh publisher of `instance`'s stream `kind` and watch its
    /// remote subscribers.
    fn declare(
        session: &zenoh::Session,
        instance: &str,
        kind: StreamKind,
    ) -> Result<Lane, BridgeError> {
        let key = key_expr(instance, kind);
        let publisher = bridge_role::block_publisher(session, &key)?;
        let matching = publisher
            .matching_listener()
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("watch the subscribers of {key}"), e))?;
        let service = match kind {
            StreamKind::Raw => wire::raw_service_name(instance),
            StreamKind::Corrected => wire::corrected_service_name(instance),
        };
        Ok(Lane {
            kind,
            publisher,
            matching,
            matched: false,
            check: StreamCheck::default(),
            liveness: role::Liveness::default(),
            s: StreamSummary {
                stream: kind.as_str().into(),
                key_expr: key,
                service,
                ..Default::default()
            },
            packed: Vec::with_capacity(kind.batch_bytes()),
        })
    }

    /// Follow the matching status's changes (one channel poll).
    fn update_matching(&mut self) {
        while let Ok(Some(status)) = self.matching.try_recv() {
            self.matched = status.matching();
        }
    }

    /// Account for a local message (`batch`: the whole batch's bytes) and put it on
    /// Zenoh, packed.
    fn forward(&mut self, verdict: Verdict, batch: &[u8]) {
        match verdict {
            Verdict::InOrder(n) | Verdict::Late(n) => {
                self.s.messages_forwarded += 1;
                self.s.samples_forwarded += n as u64;
            }
            Verdict::End => self.s.end_markers_forwarded += 1,
            // The sender repeats its end marker until every subscriber has it.
            Verdict::RepeatedEnd => return,
            Verdict::Refused(why) => {
                tracing::debug!(
                    "local {} message refused, not forwarded: {why:?}",
                    self.kind
                );
                return;
            }
        }
        payload::pack(self.kind, batch, &mut self.packed);
        self.put(None);
    }

    /// Put the packed message (with `attachment`, if any).
    fn put(&mut self, attachment: Option<&'static [u8]>) {
        self.update_matching();
        if !self.matched {
            self.s.puts_without_subscriber += 1;
        }
        let put = self
            .publisher
            .put(ZBytes::from(&self.packed[..]))
            .attachment(attachment.map(ZBytes::from));
        if let Err(e) = put.wait() {
            self.s.put_errors += 1;
            tracing::debug!("put on {} failed: {e}", self.s.key_expr);
        }
    }

    /// Whether the open stream's local publisher is gone (looked at once per
    /// `role::LIVENESS_PERIOD_NS`; false in between).
    fn publisher_gone(&mut self, services: &Services) -> bool {
        let publishers = match self.kind {
            StreamKind::Raw => Services::raw_publishers,
            StreamKind::Corrected => Services::corrected_publishers,
        };
        self.check.is_open()
            && self
                .liveness
                .at_most(services, clock::now_ns(), 0, publishers)
    }

    /// End the stream whose local publisher died without its end marker: in the
    /// accounting (`publishers_lost`) and on Zenoh, with an end marker of the samples
    /// accounted (see the module documentation).
    fn end_lost(&mut self) {
        let total = self.check.end_without_marker();
        let stream_id = self.check.counts().stream_id;
        let now = clock::now_ns();
        tracing::warn!(
            "the local publisher of {} (stream {stream_id:016x}) died without an end marker; \
             ending {} at sequence {total} as cut short",
            self.s.service,
            self.s.key_expr
        );
        let attachment = match self.kind {
            StreamKind::Corrected => {
                let mut end = payload::zeroed_corrected();
                end.header.first_seq = total;
                end.header.flags = wire::FLAG_END_OF_STREAM | wire::FLAG_SOURCE_LOST;
                end.header.stream_id = stream_id;
                end.header.raw_publish_ns = now;
                end.header.receive_ns = now;
                end.header.done_ns = now;
                payload::pack(self.kind, corrected_bytes(&end), &mut self.packed);
                None
            }
            StreamKind::Raw => {
                let mut end = payload::zeroed_raw();
                end.header.first_seq = total;
                end.header.publish_ns = now;
                end.header.flags = wire::FLAG_END_OF_STREAM;
                end.header.stream_id = stream_id;
                payload::pack(self.kind, raw_bytes(&end), &mut self.packed);
                Some(SOURCE_LOST_ATTACHMENT)
            }
        };
        self.s.end_markers_forwarded += 1;
        self.put(attachment);
    }

    fn ended(&self) -> bool {
        self.check.counts().end_of_stream_seen
    }
}

/// Forward the instance's streams until the end marker of each went out (with
/// `exit_on_end`) or a stop request.
pub fn export(cfg: &ExportConfig) -> Result<BridgeSummary, BridgeError> {
    let streams = bridge_role::check(&cfg.instance, None, &cfg.streams, "export")?.streams;
    let session = zenoh::open(sized_config(cfg, &streams)?)
        .wait()
        .map_err(|e| cfg.zenoh.explain(BridgeError::zenoh("open the session", e)))?;
    let mut lanes = streams
        .iter()
        .map(|&kind| Lane::declare(&session, &cfg.instance, kind))
        .collect::<Result<Vec<_>, _>>()?;
    let mut summary = bridge_role::summary_header(
        "export",
        &cfg.instance,
        &cfg.instance,
        &cfg.zenoh,
        &session,
        cfg.core,
    );
    // Tells the importers this exporter is alive: the token goes with the session
    // (a killed exporter, a link down for longer than Zenoh's lease).
    let _token = declare_token(&session, &cfg.instance, &summary.zenoh_id)?;
    tracing::info!(
        "bridge export: Zenoh session {} ({}); waiting for a subscriber of {}",
        summary.zenoh_id,
        summary.zenoh,
        bridge_role::joined(lanes.iter().map(|l| l.s.key_expr.as_str()))
    );
    if !wait_for_remote(&mut lanes) {
        return Ok(finish(summary, lanes));
    }
    let instance = role::open(&cfg.instance, "bridge", cfg.core)?;
    let services = &instance.services;
    let mut local = LocalStreams::subscribe(services, &lanes, cfg.wait)?;
    tracing::info!(
        "bridge export: a remote subscriber matches; forwarding {}",
        bridge_role::joined(streams.iter().map(|k| k.as_str()))
    );
    let started = Instant::now();
    summary.local_publishers_lost += forward(&mut local, &mut lanes, services, cfg.exit_on_end);
    summary.elapsed_s = started.elapsed().as_secs_f64();
    drop(local);
    if lanes.iter().all(Lane::ended) {
        linger_until_unmatched(&mut lanes);
    }
    drop(instance);
    Ok(finish(summary, lanes))
}

/// The token that tells the importers this exporter is alive.
fn declare_token(
    session: &zenoh::Session,
    instance: &str,
    zid: &str,
) -> Result<zenoh::liveliness::LivelinessToken, BridgeError> {
    let token_key = exporter_token(instance, zid);
    session
        .liveliness()
        .declare_token(token_key.clone())
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declare the liveliness token {token_key}"), e))
}

/// Forward until the end marker of each stream went out (with `exit_on_end`) or a
/// stop request; the local publishers found dead meanwhile.
fn forward(
    local: &mut LocalStreams,
    lanes: &mut [Lane],
    services: &Services,
    exit_on_end: bool,
) -> u64 {
    let mut publishers_lost = 0;
    let mut drain = signals::Drain::default();
    while drain.keep_going() {
        let busy = local.round(lanes);
        if !busy {
            // Both queues empty: a publisher that died sends nothing more.
            publishers_lost += end_dead_publishers(lanes, services);
        }
        if exit_on_end && lanes.iter().all(Lane::ended) {
            break;
        }
        if !busy {
            local.say_ready(services);
            local.waiter.idle();
        }
    }
    publishers_lost
}

/// End the open streams whose local publisher is gone; how many were.
fn end_dead_publishers(lanes: &mut [Lane], services: &Services) -> u64 {
    let mut lost = 0;
    for lane in lanes.iter_mut() {
        if lane.publisher_gone(services) {
            lane.end_lost();
            lost += 1;
        }
    }
    lost
}

/// The exporter's local subscriptions and how far the raw one has been read.
struct LocalStreams {
    corrected: Option<(CorrectedSubscriberPort, usize)>,
    raw: Option<(RawSubscriberPort, usize)>,
    waiter: Waiter,
    /// Tells the raw publisher once both streams are mapped ([`crate::pipeline::ready`]).
    ready: ReadySignal,
    /// `first_seq` of the last raw batch taken (None before the first): a corrected
    /// batch waits for raw only until its twin (`first_seq` equal) has been taken.
    raw_taken: Option<u64>,
}

impl LocalStreams {
    /// Subscribe to the lanes' local streams, corrected first: once the raw publisher
    /// sees this subscription, both exist.
    fn subscribe(services: &Services, lanes: &[Lane], wait: WaitMode) -> Result<Self, SetupError> {
        let lane_of = |k| lanes.iter().position(|l: &Lane| l.kind == k);
        let corrected = match lane_of(StreamKind::Corrected) {
            Some(i) => Some((services.corrected_subscriber()?, i)),
            None => None,
        };
        let raw = match lane_of(StreamKind::Raw) {
            Some(i) => Some((services.raw_subscriber()?, i)),
            None => None,
        };
        let waiter = Waiter::new(wait, || match corrected.is_some() {
            true => services.corrected_listener(),
            false => services.raw_listener(),
        })?;
        let ready = ReadySignal::new(services, "bridge", corrected.is_some())?;
        Ok(LocalStreams {
            corrected,
            raw,
            waiter,
            ready,
            raw_taken: None,
        })
    }

    /// Map every local publisher and say ready once (a new publisher: again); called
    /// when idle, so the stream's first messages do not wait for the mapping.
    fn say_ready(&mut self, services: &Services) {
        let (corrected, raw) = (&self.corrected, &self.raw);
        self.ready.poll(services, || {
            corrected
                .as_ref()
                .is_none_or(|(s, _)| s.update_connections().is_ok())
                && raw
                    .as_ref()
                    .is_none_or(|(s, _)| s.update_connections().is_ok())
        });
    }

    /// One round: up to [`ROUND_MESSAGES`] raw batches, then up to [`ROUND_MESSAGES`]
    /// corrected ones, each preceded by what is left of its raw twin's queue; whether
    /// any message was taken.
    fn round(&mut self, lanes: &mut [Lane]) -> bool {
        let mut busy = self.take_raw(lanes, None, ROUND_MESSAGES);
        let Some((sub, i)) = &self.corrected else {
            return busy;
        };
        for _ in 0..ROUND_MESSAGES {
            let Ok(Some(c)) = sub.receive() else {
                break;
            };
            busy = true;
            let b = c.payload();
            // Its raw twin was published before it: let it leave first.
            let up_to = Some(b.header.first_seq);
            Self::take_raw_of(
                &self.raw,
                &mut self.raw_taken,
                lanes,
                up_to,
                SUBSCRIBER_BUFFER,
            );
            let lane = &mut lanes[*i];
            let v = lane.check.corrected(&b.header, clock::now_ns());
            lane.forward(v, corrected_bytes(b));
        }
        busy
    }

    fn take_raw(&mut self, lanes: &mut [Lane], up_to: Option<u64>, limit: usize) -> bool {
        Self::take_raw_of(&self.raw, &mut self.raw_taken, lanes, up_to, limit)
    }

    /// Take raw batches until one with `first_seq >= up_to` was taken (`None`: no
    /// twin to wait for), at most `limit` of them: the two queues are served in turn,
    /// so neither starves the other when the puts are slower than the arrivals. The
    /// limit also covers a restarted raw stream (sequence numbers from 0 again).
    /// Whether any was taken.
    fn take_raw_of(
        raw: &Option<(RawSubscriberPort, usize)>,
        raw_taken: &mut Option<u64>,
        lanes: &mut [Lane],
        up_to: Option<u64>,
        limit: usize,
    ) -> bool {
        let Some((sub, i)) = raw else {
            return false;
        };
        let mut any = false;
        for _ in 0..limit {
            if let (Some(t), Some(u)) = (*raw_taken, up_to) {
                if t >= u {
                    break;
                }
            }
            let Ok(Some(r)) = sub.receive() else {
                break;
            };
            any = true;
            let b = r.payload();
            *raw_taken = Some(b.header.first_seq);
            let lane = &mut lanes[*i];
            let v = lane.check.raw(&b.header, clock::now_ns());
            lane.forward(v, raw_bytes(b));
        }
        any
    }
}

/// The liveliness token of an exporter of `instance` (session `zid`); importers watch
/// `mimu/<instance>/bridge-export/*`.
pub fn exporter_token(instance: &str, zid: &str) -> String {
    format!("mimu/{instance}/bridge-export/{zid}")
}

/// Wait until a remote subscriber matches every lane's key, saying every 5 s which
/// ones it waits for; false on a stop request.
fn wait_for_remote(lanes: &mut [Lane]) -> bool {
    let started = Instant::now();
    let mut next_report = role::WAIT_REPORT_PERIOD;
    loop {
        for l in lanes.iter_mut() {
            l.update_matching();
            if !l.matched {
                // The listener reports changes only: ask once directly too.
                l.matched = l
                    .publisher
                    .matching_status()
                    .wait()
                    .map(|m| m.matching())
                    .unwrap_or(false);
            }
        }
        if lanes.iter().all(|l| l.matched) {
            return true;
        }
        if signals::stop_requested() {
            return false;
        }
        if started.elapsed() >= next_report {
            next_report += role::WAIT_REPORT_PERIOD;
            let missing: Vec<_> = lanes
                .iter()
                .filter(|l| !l.matched)
                .map(|l| l.s.key_expr.as_str())
                .collect();
            tracing::info!(
                "still waiting after {:.0} s for a Zenoh subscriber of {} (start `mimu bridge \
                 --import` on the receiving host; check --listen/--connect on both sides)",
                started.elapsed().as_secs_f64(),
                missing.join(" and ")
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// After the last end marker: stay until the remote subscribers are gone (the
/// importer leaves once it has the end markers), at most [`role::LINGER`], so the
/// session is not closed with the last messages still queued.
fn linger_until_unmatched(lanes: &mut [Lane]) {
    let end = Instant::now() + role::LINGER;
    while Instant::now() < end {
        lanes.iter_mut().for_each(Lane::update_matching);
        if lanes.iter().all(|l| !l.matched) {
            return;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn finish(summary: BridgeSummary, lanes: Vec<Lane>) -> BridgeSummary {
    let streams = lanes
        .into_iter()
        .map(|l| bridge_role::closed(l.s, &l.check));
    bridge_role::finish(summary, streams)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOTH: [StreamKind; 2] = StreamKind::ALL;

    #[test]
    fn the_queue_holds_the_budget_at_the_two_host_default() {
        // 10 kHz × 1, both streams: (161 + 32) + (96 + 32) B a sample, 3.21 MB/s;
        // 250 ms of it is 802 500 B, 12.2 batches of 65 535 B: 13.
        let q = tx_queue(10_000.0, 1, &BOTH, DEFAULT_STALL_BUDGET);
        assert_eq!(q.batches, 13, "{q:?}");
        assert!(q.covers_budget && q.holds_ms >= 250.0, "{q:?}");
        // One stream needs fewer; a longer budget more.
        let corrected = tx_queue(10_000.0, 1, &[StreamKind::Corrected], DEFAULT_STALL_BUDGET);
        assert!(
            corrected.batches < q.batches && corrected.covers_budget,
            "{corrected:?}"
        );
        let longer = tx_queue(10_000.0, 1, &BOTH, Duration::from_millis(300));
        assert!(
            longer.batches > q.batches && longer.covers_budget,
            "{longer:?}"
        );
    }

    #[test]
    fn the_queue_stays_within_zenohs_bounds_and_says_when_it_falls_short() {
        // A slow stream keeps Zenoh's default.
        let slow = tx_queue(100.0, 1, &BOTH, DEFAULT_STALL_BUDGET);
        assert_eq!(slow.batches, *ZENOH_QUEUE_BATCHES.start(), "{slow:?}");
        assert!(slow.covers_budget);
        // 10^6 samples/s in whole batches: ~70 MB/s, more than 16 batches hold.
        let fast = tx_queue(1e6, 1024, &BOTH, DEFAULT_STALL_BUDGET);
        assert_eq!(fast.batches, *ZENOH_QUEUE_BATCHES.end(), "{fast:?}");
        assert!(!fast.covers_budget && fast.holds_ms < 250.0, "{fast:?}");
        // Unpaced: no rate to size for, the largest queue.
        let unpaced = tx_queue(0.0, 1, &BOTH, DEFAULT_STALL_BUDGET);
        assert_eq!(unpaced.batches, *ZENOH_QUEUE_BATCHES.end());
        // A batch beyond the capacity is sized as a whole one.
        assert_eq!(
            tx_queue(1e6, 5000, &BOTH, DEFAULT_STALL_BUDGET),
            tx_queue(1e6, 1024, &BOTH, DEFAULT_STALL_BUDGET)
        );
    }
}
