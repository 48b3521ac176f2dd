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
use super::summary::{BridgeSummary, StreamSummary};
use super::{key_expr, normalise_streams, BridgeError, StreamKind};
use crate::pipeline::clock;
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::service::{CorrectedSubscriber, RawSubscriber, Services, SUBSCRIBER_BUFFER};
use crate::pipeline::signals;
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::pipeline::wait::{WaitMode, Waiter};
use crate::wire;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::handlers::FifoChannelHandler;
use zenoh::matching::{MatchingListener, MatchingStatus};
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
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
    wire::validate_instance(&cfg.instance)
        .map_err(|e| BridgeError::Config(format!("--instance {:?}: {e}", cfg.instance)))?;
    let streams = normalise_streams(&cfg.streams);
    if streams.is_empty() {
        return Err(BridgeError::Config(
            "--export needs a stream: corrected, raw or corrected,raw".into(),
        ));
    }
    let session = cfg.zenoh.open()?;
    let mut lanes = Vec::new();
    for &kind in &streams {
        let key = key_expr(&cfg.instance, kind);
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .express(false)
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("declare a publisher on {key}"), e))?;
        let matching = publisher
            .matching_listener()
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("watch the subscribers of {key}"), e))?;
        let service = match kind {
            StreamKind::Raw => wire::raw_service_name(&cfg.instance),
            StreamKind::Corrected => wire::corrected_service_name(&cfg.instance),
        };
        lanes.push(Lane {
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
        });
    }
    let mut summary = BridgeSummary {
        direction: "export".into(),
        instance: cfg.instance.clone(),
        remote_instance: cfg.instance.clone(),
        zenoh: cfg.zenoh.describe(),
        zenoh_id: session.zid().to_string(),
        congestion_control: "block".into(),
        core: cfg.core,
        ..Default::default()
    };
    // Tells the importers this exporter is alive: the token goes with the session
    // (a killed exporter, a link down for longer than Zenoh's lease).
    let token_key = exporter_token(&cfg.instance, &summary.zenoh_id);
    let _token = session
        .liveliness()
        .declare_token(token_key.clone())
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declare the liveliness token {token_key}"), e))?;
    tracing::info!(
        "bridge export: Zenoh session {} ({}); waiting for a subscriber of {}",
        summary.zenoh_id,
        summary.zenoh,
        lanes
            .iter()
            .map(|l| l.s.key_expr.as_str())
            .collect::<Vec<_>>()
            .join(" and ")
    );
    if !wait_for_remote(&mut lanes) {
        return Ok(finish(summary, lanes));
    }
    let instance = role::open(&cfg.instance, "bridge", cfg.core)?;
    let services = &instance.services;
    let has = |k| streams.contains(&k);
    // Corrected first: once the raw publisher sees this subscription, both exist.
    let corrected: Option<CorrectedSubscriber> = match has(StreamKind::Corrected) {
        true => Some(services.corrected_subscriber().map_err(SetupError::from)?),
        false => None,
    };
    let raw: Option<RawSubscriber> = match has(StreamKind::Raw) {
        true => Some(services.raw_subscriber().map_err(SetupError::from)?),
        false => None,
    };
    let waiter = Waiter::new(cfg.wait, || match corrected.is_some() {
        true => services.corrected_listener(),
        false => services.raw_listener(),
    })
    .map_err(SetupError::from)?;
    tracing::info!(
        "bridge export: a remote subscriber matches; forwarding {}",
        streams
            .iter()
            .map(|k| k.as_str())
            .collect::<Vec<_>>()
            .join(" and ")
    );
    let (ci, ri) = (
        lanes.iter().position(|l| l.kind == StreamKind::Corrected),
        lanes.iter().position(|l| l.kind == StreamKind::Raw),
    );
    let started = Instant::now();
    let mut drain = signals::Drain::default();
    // `first_seq` of the last raw batch taken (None before the first): a corrected
    // batch waits for raw only until its twin (`first_seq` equal) has been taken.
    let mut raw_taken: Option<u64> = None;
    // Take raw batches until one with `first_seq >= up_to` was taken (`None`: no
    // twin to wait for), at most `limit` of them: the two queues are served in turn,
    // so neither starves the other when the puts are slower than the arrivals. The
    // limit also covers a restarted raw stream (sequence numbers from 0 again). Whether
    // any was taken.
    let take_raw = |lanes: &mut Vec<Lane>,
                    raw_taken: &mut Option<u64>,
                    up_to: Option<u64>,
                    limit: usize|
     -> bool {
        let (Some(sub), Some(i)) = (&raw, ri) else {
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
            let lane = &mut lanes[i];
            let v = lane.check.raw(&b.header, clock::now_ns());
            lane.forward(v, raw_bytes(b));
        }
        any
    };
    while drain.keep_going() {
        // One round: up to ROUND_MESSAGES raw batches, then up to ROUND_MESSAGES
        // corrected ones, each preceded by what is left of its raw twin's queue.
        let mut busy = take_raw(&mut lanes, &mut raw_taken, None, ROUND_MESSAGES);
        if let (Some(sub), Some(i)) = (&corrected, ci) {
            for _ in 0..ROUND_MESSAGES {
                let Ok(Some(c)) = sub.receive() else {
                    break;
                };
                busy = true;
                let b = c.payload();
                // Its raw twin was published before it: let it leave first.
                take_raw(
                    &mut lanes,
                    &mut raw_taken,
                    Some(b.header.first_seq),
                    SUBSCRIBER_BUFFER,
                );
                let lane = &mut lanes[i];
                let v = lane.check.corrected(&b.header, clock::now_ns());
                lane.forward(v, corrected_bytes(b));
            }
        }
        if !busy {
            // Both queues empty: a publisher that died sends nothing more.
            for lane in lanes.iter_mut() {
                if lane.publisher_gone(services) {
                    lane.end_lost();
                    summary.local_publishers_lost += 1;
                }
            }
        }
        if cfg.exit_on_end && lanes.iter().all(Lane::ended) {
            break;
        }
        if !busy {
            waiter.idle();
        }
    }
    summary.elapsed_s = started.elapsed().as_secs_f64();
    drop((corrected, raw, waiter));
    let ended = lanes.iter().all(Lane::ended);
    if ended {
        linger_until_unmatched(&mut lanes);
    }
    drop(instance);
    Ok(finish(summary, lanes))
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

fn finish(mut summary: BridgeSummary, lanes: Vec<Lane>) -> BridgeSummary {
    summary.stopped_by_signal = signals::stop_requested();
    summary.streams = lanes
        .into_iter()
        .map(|l| {
            let mut s = l.s;
            s.accounting = l.check.counts().clone();
            s
        })
        .collect();
    summary
}
