//! The receiving side: what arrives on Zenoh, checked and published on the local
//! instance, so the local monitor, clients and recorder read it as if the
//! compensator ran here.
//!
//! The network is hostile-input territory: a message on a key that is not an
//! imported stream, a deletion, a payload shorter than a header, a header the
//! stream's accounting refuses (malformed, e.g. a `count` outside 1 ..= 1024, of a
//! second stream, an implausible jump or end marker), or a length other than the
//! packed length of the header's `count` and flags ([`payload::check`], before
//! anything else of it is used) is counted and never published. What passes is
//! scattered once into a loaned iceoryx2 sample: the header and the first `count`
//! elements of each array, the rest of the batch zeroed.
//!
//! Start-up: the local publishers first, then the wait for the local subscribers
//! (`wait_subscribers` per imported stream: the monitor), and only then the Zenoh
//! subscriber, so the exporter on the other host (waiting for it) starts forwarding
//! when the local readers listen. One Zenoh subscriber takes every imported key, so
//! messages are handled in their order of arrival (a raw batch before its corrected
//! twin, as the exporter sent them).

use super::endpoint::ZenohOptions;
use super::payload;
use super::role as bridge_role;
use super::summary::{BridgeSummary, StreamSummary};
use super::{key_expr, BridgeError, StreamKind};
use crate::pipeline::clock;
use crate::pipeline::publisher::READY_TIMEOUT;
use crate::pipeline::ready::ReadyWait;
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::service::{CorrectedPublisherPort, Ipc, RawPublisherPort, Services};
use crate::pipeline::signals;
use crate::pipeline::stream_check::{StreamCheck, Verdict};
use crate::pipeline::wait::WaitMode;
use crate::wire::{self, CorrectedBatch, RawBatch};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};
use std::mem::{size_of, MaybeUninit};
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannel;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

/// Messages the Zenoh subscriber queues for this process (about 35 MiB at most);
/// when it is full Zenoh's receiving thread waits (back-pressure on the link, no
/// drop).
pub const ZENOH_QUEUE: usize = 1024;

/// Configuration of `mimu bridge --import`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportConfig {
    /// The local instance the streams are published on.
    pub instance: String,
    /// The instance in the key expressions (`None`: the local one).
    pub remote_instance: Option<String>,
    /// Streams to import.
    pub streams: Vec<StreamKind>,
    /// The Zenoh session.
    pub zenoh: ZenohOptions,
    /// Core to pin to.
    pub core: Option<usize>,
    /// How to wait for the next Zenoh message: event (block on the channel), spin or
    /// yield (poll it).
    pub wait: WaitMode,
    /// Local subscribers to wait for on each imported service before subscribing on
    /// Zenoh (0: none).
    pub wait_subscribers: usize,
    /// Give up waiting for them after this long (`None`: wait until stopped).
    pub wait_timeout: Option<Duration>,
    /// End after the end marker of every imported stream was published.
    pub exit_on_end: bool,
}

/// The local publisher of one imported stream.
enum Local {
    Raw(RawPublisherPort),
    Corrected(CorrectedPublisherPort),
}

/// Loan a sample, scatter the packed message into it ([`payload::scatter`]: every
/// byte written, the elements past `count` zeroed) and send it; to how many
/// subscribers it went (`None`: no sample to loan, a message `scatter` refuses, or the
/// send failed).
fn publish_packed<T: std::fmt::Debug + ZeroCopySend>(
    publisher: &Publisher<Ipc, T, ()>,
    kind: StreamKind,
    packed: &[u8],
) -> Option<usize> {
    if kind.batch_bytes() != size_of::<T>() {
        return None;
    }
    let mut sample = publisher.loan_uninit().ok()?;
    // SAFETY: the loaned, exclusively owned payload is `size_of::<T>()` bytes; viewing
    // them as `MaybeUninit<u8>` asks nothing of their content.
    let dst = unsafe {
        std::slice::from_raw_parts_mut(
            sample.payload_mut().as_mut_ptr().cast::<MaybeUninit<u8>>(),
            size_of::<T>(),
        )
    };
    payload::scatter(kind, packed, dst).ok()?;
    // SAFETY: `scatter` returned Ok, so it wrote every byte of the payload; T is
    // RawBatch or CorrectedBatch, integers and floats valid for any bit pattern.
    let sample = unsafe { sample.assume_init() };
    sample.send().ok()
}

impl Local {
    fn publish(&self, packed: &[u8]) -> Option<usize> {
        match self {
            Local::Raw(p) => publish_packed::<RawBatch>(p, StreamKind::Raw, packed),
            Local::Corrected(p) => {
                publish_packed::<CorrectedBatch>(p, StreamKind::Corrected, packed)
            }
        }
    }
}

/// One imported stream.
struct Lane {
    kind: StreamKind,
    // Ports before the services (drop order is the caller's: lanes drop first).
    local: Local,
    notifier: Notifier<Ipc>,
    check: StreamCheck,
    s: StreamSummary,
    warned_size: bool,
    warned_header: bool,
}

impl Lane {
    /// The local publisher and notifier of stream `kind` of `instance`, refused when
    /// another process publishes it already.
    fn open(
        services: &Services,
        instance: &str,
        remote: &str,
        kind: StreamKind,
    ) -> Result<Lane, BridgeError> {
        let (local, notifier, service, publishers) = match kind {
            StreamKind::Raw => (
                Local::Raw(services.raw_publisher().map_err(SetupError::from)?),
                services.raw_notifier().map_err(SetupError::from)?,
                wire::raw_service_name(instance),
                services.raw_publishers(),
            ),
            StreamKind::Corrected => (
                Local::Corrected(services.corrected_publisher().map_err(SetupError::from)?),
                services.corrected_notifier().map_err(SetupError::from)?,
                wire::corrected_service_name(instance),
                services.corrected_publishers(),
            ),
        };
        // Ours is one of them.
        if publishers > 1 {
            return Err(BridgeError::AlreadyPublishing { service });
        }
        Ok(Lane {
            kind,
            local,
            notifier,
            check: StreamCheck::default(),
            s: StreamSummary {
                stream: kind.as_str().into(),
                key_expr: key_expr(remote, kind),
                service,
                ..Default::default()
            },
            warned_size: false,
            warned_header: false,
        })
    }

    /// Count a message whose length is not its header's packed length.
    fn refused_size(&mut self, ke: &str, e: &impl std::fmt::Display) {
        self.s.wrong_size_messages += 1;
        if !std::mem::replace(&mut self.warned_size, true) {
            tracing::warn!(
                "refused a message on {ke}: {e} (a packed {}; counted, later ones at debug \
                 level)",
                self.kind.type_name()
            );
        } else {
            tracing::debug!("refused a message on {ke}: {e}");
        }
    }

    /// A header the accounting refused (counted there): said once.
    fn refused_header(&mut self, ke: &str, why: &impl std::fmt::Debug, bytes: &[u8]) {
        if !std::mem::replace(&mut self.warned_header, true) {
            let (first, count, flags) = payload::sequence_of(self.kind, bytes);
            tracing::warn!(
                "refused a message on {ke} ({why:?}): first_seq {first}, count {count}, \
                 flags {flags:#x} (counted; later ones at debug level)"
            );
        }
    }

    fn subscribers(&self, services: &Services) -> usize {
        match self.kind {
            StreamKind::Raw => services.raw_subscribers(),
            StreamKind::Corrected => services.corrected_subscribers(),
        }
    }

    fn ended(&self) -> bool {
        self.check.counts().end_of_stream_seen
    }

    /// Publish a checked batch, counting who missed it.
    fn publish(&mut self, services: &Services, bytes: &[u8], n: usize) {
        let subscribers = self.subscribers(services);
        match self.local.publish(bytes) {
            Some(delivered) => {
                self.s.messages_published += 1;
                self.s.samples_published += n as u64;
                self.s.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
            }
            None => self.s.publish_failures += 1,
        }
        let _ = self.notifier.notify();
        services.name_missed_subscribers();
    }

    /// End an open stream whose exporter vanished: the accounting ends it as cut
    /// short (`publishers_lost`), and the local readers of a corrected stream get an
    /// end marker flagged [`wire::FLAG_SOURCE_LOST`] with the samples accounted, as the
    /// compensator writes for a dead publisher (a raw end marker cannot say so: the
    /// readers of the raw stream find its publisher gone when this bridge exits).
    fn end_lost(&mut self, services: &Services) {
        let total = self.check.end_without_marker();
        if self.kind == StreamKind::Corrected {
            let mut end = super::payload::zeroed_corrected();
            end.header.first_seq = total;
            end.header.flags = wire::FLAG_END_OF_STREAM | wire::FLAG_SOURCE_LOST;
            end.header.stream_id = self.check.counts().stream_id;
            end.header.receive_ns = clock::now_ns();
            end.header.done_ns = end.header.receive_ns;
            let bytes = super::payload::packed_corrected(&end);
            self.publish_end(services, &bytes);
        }
    }

    /// Publish the end marker until every local subscriber has it.
    fn publish_end(&mut self, services: &Services, bytes: &[u8]) {
        self.s.end_of_stream_delivered = role::deliver_to_all(
            services,
            || self.subscribers(services),
            || self.local.publish(bytes),
        );
        let _ = self.notifier.notify();
    }
}

/// Whether a message carries the exporter's [`super::export::SOURCE_LOST_ATTACHMENT`].
fn source_lost(sample: &Sample) -> bool {
    sample
        .attachment()
        .is_some_and(|a| *a.to_bytes() == *super::export::SOURCE_LOST_ATTACHMENT)
}

/// Follow the exporters' liveliness tokens; whether the last one just left.
fn last_exporter_left(
    liveliness: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>,
    exporters: &mut std::collections::BTreeSet<String>,
) -> bool {
    let mut left = false;
    while let Ok(Some(s)) = liveliness.try_recv() {
        let key = s.key_expr().as_str().to_string();
        match s.kind() {
            SampleKind::Put => {
                exporters.insert(key);
                left = false;
            }
            SampleKind::Delete => {
                left |= exporters.remove(&key) && exporters.is_empty();
            }
        }
    }
    left
}

/// Import the streams until the end marker of each was published (with
/// `exit_on_end`) or a stop request.
pub fn import(cfg: &ImportConfig) -> Result<BridgeSummary, BridgeError> {
    let checked = bridge_role::check(
        &cfg.instance,
        cfg.remote_instance.as_deref(),
        &cfg.streams,
        "import",
    )?;
    let (remote, streams) = (checked.remote, checked.streams);
    // The Zenoh configuration is checked before anything is created.
    let zenoh_config = cfg.zenoh.config()?;
    let instance = role::open(&cfg.instance, "bridge", cfg.core)?;
    let services = &instance.services;
    // Listening before the raw port exists: no local reader can say ready unheard.
    let ready = match streams.contains(&StreamKind::Raw) {
        true => Some(ReadyWait::open(services).map_err(SetupError::from)?),
        false => None,
    };
    let lanes = streams
        .iter()
        .map(|&kind| Lane::open(services, &cfg.instance, &remote, kind))
        .collect::<Result<Vec<_>, _>>()?;
    wait_for_local_readers(cfg, services, &streams)?;
    // The local readers map the new segments before the first message (`pipeline::ready`).
    if let Some(ready) = ready {
        let waited = ready.wait(services, READY_TIMEOUT);
        if !waited.not_ready.is_empty() {
            tracing::warn!(
                "bridge import: forwarding without the ready of {}",
                waited.not_ready.join(", ")
            );
        }
    }
    let session = zenoh::open(zenoh_config)
        .wait()
        .map_err(|e| BridgeError::zenoh("open the session", e))?;
    let (key, subscriber) = subscribe(&session, &remote, &streams)?;
    let summary = bridge_role::summary_header(
        "import",
        &cfg.instance,
        &remote,
        &cfg.zenoh,
        &session,
        cfg.core,
    );
    tracing::info!(
        "bridge import: Zenoh session {} ({}); subscribed to {key}, publishing on {}",
        summary.zenoh_id,
        summary.zenoh,
        bridge_role::joined(lanes.iter().map(|l| l.s.service.as_str()))
    );
    let liveliness = watch_exporters(&session, &remote)?;
    let mut importer = Importer::new(lanes, summary, &remote);
    let mut drain = signals::Drain::default();
    while drain.keep_going() {
        if importer.exporters_gone(&liveliness, &subscriber, services) && cfg.exit_on_end {
            break;
        }
        let Some(sample) = super::receive_next(&subscriber, cfg.wait, &key)? else {
            continue;
        };
        if importer.take(&sample, services) && cfg.exit_on_end && importer.all_ended() {
            break;
        }
    }
    drop(liveliness);
    // Our Zenoh subscriber goes first: the exporter sees it leave and ends.
    drop(subscriber);
    let summary = importer.finish(services);
    drop(session);
    drop(instance);
    Ok(summary)
}

/// Wait for the local readers (`wait_subscribers` on each imported service) before
/// subscribing on Zenoh, so the exporter starts forwarding when they listen.
fn wait_for_local_readers(
    cfg: &ImportConfig,
    services: &Services,
    streams: &[StreamKind],
) -> Result<(), BridgeError> {
    let wanted = |k| match streams.contains(&k) {
        true => cfg.wait_subscribers,
        false => 0,
    };
    role::wait_for_subscribers(
        services,
        &cfg.instance,
        wanted(StreamKind::Raw),
        wanted(StreamKind::Corrected),
        cfg.wait_timeout,
    )
    .map_err(BridgeError::NoSubscribers)
}

type ZenohSubscriber = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>;

/// One subscriber for every imported key: one queue, in order of arrival. Its key
/// expression and the subscriber.
fn subscribe(
    session: &zenoh::Session,
    remote: &str,
    streams: &[StreamKind],
) -> Result<(String, ZenohSubscriber), BridgeError> {
    let key = match streams {
        [one] => key_expr(remote, *one),
        _ => format!("mimu/{remote}/*"),
    };
    let subscriber = session
        .declare_subscriber(key.clone())
        .with(FifoChannel::new(ZENOH_QUEUE))
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declare a subscriber on {key}"), e))?;
    Ok((key, subscriber))
}

/// The exporters alive: their liveliness tokens (see `export`), with history.
fn watch_exporters(session: &zenoh::Session, remote: &str) -> Result<ZenohSubscriber, BridgeError> {
    let live_key = super::export::exporter_token(remote, "*");
    session
        .liveliness()
        .declare_subscriber(live_key.clone())
        .history(true)
        .with(FifoChannel::new(64))
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("watch the exporters on {live_key}"), e))
}

/// The importer's state between messages.
struct Importer {
    lanes: Vec<Lane>,
    summary: BridgeSummary,
    /// `mimu/<remote>/`: what every imported key starts with.
    prefix: String,
    exporters: std::collections::BTreeSet<String>,
    /// The last exporter left: acted upon once what it sent before has been taken.
    loss_pending: bool,
    started: Option<Instant>,
    warned_key: bool,
}

impl Importer {
    fn new(lanes: Vec<Lane>, summary: BridgeSummary, remote: &str) -> Self {
        Importer {
            lanes,
            summary,
            prefix: format!("mimu/{remote}/"),
            exporters: Default::default(),
            loss_pending: false,
            started: None,
            warned_key: false,
        }
    }

    fn all_ended(&self) -> bool {
        self.lanes.iter().all(Lane::ended)
    }

    /// Follow the exporters; once the last one left and what it sent has been taken,
    /// end the open streams as cut short. Whether it did.
    fn exporters_gone(
        &mut self,
        liveliness: &ZenohSubscriber,
        subscriber: &ZenohSubscriber,
        services: &Services,
    ) -> bool {
        self.loss_pending |= last_exporter_left(liveliness, &mut self.exporters);
        if !self.exporters.is_empty() || !self.lanes.iter().any(|l| l.check.is_open()) {
            self.loss_pending = false;
        }
        if !self.loss_pending || !subscriber.is_empty() {
            return false;
        }
        self.loss_pending = false;
        self.summary.exporters_lost += 1;
        tracing::warn!(
            "the exporter of {} is gone (its Zenoh session ended) before its end markers: \
             ending the imported streams here as cut short",
            self.prefix
        );
        for lane in self.lanes.iter_mut().filter(|l| l.check.is_open()) {
            lane.end_lost(services);
        }
        true
    }

    /// Check one message and publish it if it passes; whether it was an end marker.
    fn take(&mut self, sample: &Sample, services: &Services) -> bool {
        let now = clock::now_ns();
        self.started.get_or_insert_with(Instant::now);
        let ke = sample.key_expr().as_str();
        let lane = ke
            .strip_prefix(&self.prefix)
            .and_then(|k| k.parse::<StreamKind>().ok())
            .and_then(|k| self.lanes.iter_mut().find(|l| l.kind == k));
        let Some(lane) = lane else {
            self.summary.unknown_key_messages += 1;
            if !std::mem::replace(&mut self.warned_key, true) {
                tracing::warn!("refused a message on {ke}: not an imported stream (counted; later ones at debug level)");
            }
            return false;
        };
        lane.s.messages_arrived += 1;
        if sample.kind() != SampleKind::Put {
            self.summary.not_put_messages += 1;
            return false;
        }
        let bytes = sample.payload().to_bytes();
        match payload::check(lane.kind, &bytes, &mut lane.check, now) {
            Err(e) => lane.refused_size(ke, &e),
            Ok(Verdict::InOrder(n)) => lane.publish(services, &bytes, n),
            // Counted by the accounting; downstream it would only be refused again.
            Ok(Verdict::Late(_)) | Ok(Verdict::RepeatedEnd) => {}
            Ok(Verdict::End) if lane.kind == StreamKind::Raw && source_lost(sample) => {
                // The exporter's raw publisher died (a raw header cannot say so): the
                // marker closed the accounting at its total; count the publisher lost
                // and withhold the marker, so the local readers find this publisher
                // gone when the bridge exits.
                lane.check.end_without_marker();
                return true;
            }
            Ok(Verdict::End) => {
                lane.publish_end(services, &bytes);
                return true;
            }
            Ok(Verdict::Refused(why)) => lane.refused_header(ke, &why, &bytes),
        }
        false
    }

    /// Linger for the local readers if every stream ended, and the report.
    fn finish(mut self, services: &Services) -> BridgeSummary {
        self.summary.elapsed_s = self.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        if self.all_ended() {
            role::linger(|| self.lanes.iter().map(|l| l.subscribers(services)).sum());
        }
        for l in &mut self.lanes {
            l.s.undelivered_by_subscriber = match l.kind {
                StreamKind::Raw => services.raw_undelivered_by_subscriber(),
                StreamKind::Corrected => services.corrected_undelivered_by_subscriber(),
            };
        }
        let streams = self
            .lanes
            .into_iter()
            .map(|l| bridge_role::closed(l.s, &l.check));
        bridge_role::finish(self.summary, streams)
    }
}
