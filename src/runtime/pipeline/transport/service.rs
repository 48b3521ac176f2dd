//! iceoryx2 set-up shared by the three roles: one node per process with the
//! instance's own configuration prefix, the two publish-subscribe services and their
//! event services, all opened with the same settings so any role may create them.
//!
//! Settings (every role uses these, so `open_or_create` never sees a mismatch):
//! subscriber buffer [`SUBSCRIBER_BUFFER`] messages, no safe overflow (a full buffer
//! rejects the new message and the publisher counts it: drops are never silent),
//! history 0, at most [`MAX_BORROWED`] samples held per subscriber.

use crate::pipeline::delivery::{self, DeliveryLedger, SubscriberDelivery};
use crate::pipeline::ipc_root::{self, IpcRoot, IpcRootError};
use crate::wire::{self, CorrectedBatch, RawBatch};
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Messages a subscriber's queue holds before the publisher must drop (1024 messages:
/// 100 ms at 10 kHz and batch 1; the VM's own stalls reach ~2 ms, but a busy shared
/// machine can hold a process off its core for tens of ms).
pub const SUBSCRIBER_BUFFER: usize = 1024;
/// Samples one subscriber may hold at once (the monitor holds raw batches until their
/// corrected twins arrive).
pub const MAX_BORROWED: usize = 40;
/// Publishers per service: one, plus a restarted one while the dead one is cleaned up.
pub const MAX_PUBLISHERS: usize = 3;
/// Subscribers per service by default: compensator and monitor, a restarted one while
/// the dead one is cleaned up, and one extra client. (iceoryx2 preallocates every
/// publisher's data segment for this many full queues: 4 × (1024 + 40) batches ≈
/// 140 MiB.) [`CLIENTS_ENV`] gives an instance room for more.
pub const MAX_SUBSCRIBERS: usize = 4;
/// Environment variable with the number of extra clients an instance has room for
/// (default 1, at most [`MAX_CLIENTS`]): each service then takes `3 + N` subscribers,
/// each costing ~36 MiB of shared memory per publisher. The role that creates the
/// instance (the first one started) decides; a later role asking for more is refused.
pub const CLIENTS_ENV: &str = "MIMU_CLIENTS";
/// Most extra clients [`CLIENTS_ENV`] may ask for.
pub const MAX_CLIENTS: usize = 12;

/// Subscribers per service this process asks for: `3 +` the clients of
/// [`CLIENTS_ENV`] (1 if it is not set).
pub fn requested_subscribers() -> Result<usize, IpcError> {
    let clients = match std::env::var(CLIENTS_ENV) {
        Err(_) => 1,
        Ok(v) => match v.trim().parse::<usize>() {
            Ok(n) if n <= MAX_CLIENTS => n,
            _ => {
                return Err(IpcError {
                    what: "room for clients",
                    detail: format!(
                        "{CLIENTS_ENV} must be a whole number 0 ..= {MAX_CLIENTS}, got {v:?}"
                    ),
                })
            }
        },
    };
    Ok(MAX_SUBSCRIBERS - 1 + clients)
}
/// Nodes per service.
pub const MAX_NODES: usize = 16;

/// An iceoryx2 call failed.
#[derive(Debug, Error)]
#[error("iceoryx2: {what}: {detail}")]
pub struct IpcError {
    /// What was being done.
    pub what: &'static str,
    /// iceoryx2's error.
    pub detail: String,
}

/// Name of a failed node creation (its detail names the directory or file at fault:
/// see [`node_error`]).
const NODE_HINT: &str = "create node";

impl IpcError {
    /// Wrap an iceoryx2 error.
    pub fn new(what: &'static str, e: impl std::fmt::Debug) -> Self {
        Self {
            what,
            detail: format!("{e:?}"),
        }
    }
}

/// The iceoryx2 service type of the pipeline (inter-process).
pub type Ipc = ipc::Service;
/// The raw publish-subscribe service.
pub type RawService = PubSubFactory<Ipc, RawBatch, ()>;
/// The corrected publish-subscribe service.
pub type CorrectedService = PubSubFactory<Ipc, CorrectedBatch, ()>;
/// The iceoryx2 port publishing raw batches (the roles' own; a user's process publishes
/// through [`crate::client::RawPublisher`], which adds the numbering and the end marker).
pub type RawPublisherPort = Publisher<Ipc, RawBatch, ()>;
/// The iceoryx2 port receiving raw batches.
pub type RawSubscriberPort = Subscriber<Ipc, RawBatch, ()>;
/// The iceoryx2 port publishing corrected batches.
pub type CorrectedPublisherPort = Publisher<Ipc, CorrectedBatch, ()>;
/// The iceoryx2 port receiving corrected batches (a user's process reads through
/// [`crate::client::CorrectedSubscriber`], which adds the loss accounting).
pub type CorrectedSubscriberPort = Subscriber<Ipc, CorrectedBatch, ()>;

/// One process's view of an instance: its node and the four services (publish-subscribe
/// and event for `mimu/<instance>/raw` and `mimu/<instance>/corrected`). Ports are
/// created through its methods, so every role uses the same settings.
pub struct Services {
    // Declared first so that it drops last: the node goes after the services and any
    // port made from them (ports are created by the caller and dropped before this).
    node: Node<Ipc>,
    raw: RawService,
    raw_event: EventFactory<Ipc>,
    corrected: CorrectedService,
    corrected_event: EventFactory<Ipc>,
    /// `<role> (pid N)`: the name of this process's subscriber ports.
    port_name: String,
    raw_misses: DeliveryLedger,
    corrected_misses: DeliveryLedger,
}

/// The iceoryx2 configuration of an instance: the default one with the instance's file
/// prefix, so instances (and parallel tests) never share a file, and this user's
/// private root directory (created 0700 if missing, refused if it is a
/// symlink or another user's), so no other user can read, plant or redirect its node
/// and service files. Foreign clients must set both (docs/pipeline.md).
pub fn config(instance: &str) -> Result<Config, IpcError> {
    config_and_root(instance).map(|(config, _)| config)
}

fn config_and_root(instance: &str) -> Result<(Config, IpcRoot), IpcError> {
    let root = ipc_root::choose().map_err(|e| root_error("iceoryx2 root directory", e))?;
    ipc_root::ensure(&root).map_err(|e| root_error("iceoryx2 root directory", e))?;
    let mut config = Config::default();
    config.global.prefix = FileName::new(wire::file_prefix(instance).as_bytes())
        .map_err(|e| IpcError::new("instance file prefix", e))?;
    let path = iceoryx2::prelude::Path::new(root.path.as_os_str().as_bytes())
        .map_err(|e| IpcError::new("iceoryx2 root directory", e))?;
    config.global.set_root_path(&path);
    Ok((config, root))
}

/// An [`IpcRootError`] with its whole chain in the detail.
fn root_error(what: &'static str, e: IpcRootError) -> IpcError {
    let mut detail = e.to_string();
    let mut cause = std::error::Error::source(&e);
    while let Some(c) = cause {
        detail.push_str(&format!(": {c}"));
        cause = c.source();
    }
    IpcError { what, detail }
}

/// Create a node of the instance safely against other users: first remove (as root)
/// or refuse the files in `/dev/shm` that carry the instance's name but are not
/// ours, and an empty node counter (on which iceoryx2 would wait forever), then
/// create the node, then close its node counter (0666 from iceoryx2) to everyone
/// else.
fn create_node(instance: &str, name: Option<&NodeName>) -> Result<Node<Ipc>, IpcError> {
    let (config, root) = config_and_root(instance)?;
    let prefix = wire::file_prefix(instance);
    let shm_error = |e| root_error("the instance's files in /dev/shm", e);
    ipc_root::reclaim_shm_names(&prefix, root.access).map_err(shm_error)?;
    let suffix = config.global.node.global_mgmt_suffix.to_string();
    for counter in node_counters(&prefix, &suffix) {
        ipc_root::remove_empty_counter(&counter).map_err(shm_error)?;
    }
    let mut builder = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled);
    if let Some(name) = name {
        builder = builder.name(name);
    }
    let node = builder
        .create::<Ipc>()
        .map_err(|e| node_error(e, &root, &prefix))?;
    for counter in node_counters(&prefix, &suffix) {
        ipc_root::tighten_shm_file(&counter, root.access).map_err(shm_error)?;
    }
    Ok(node)
}

/// A node creation error that names where to look: the node counter in `/dev/shm`
/// when iceoryx2 could not number the node (it is missing, truncated or another
/// user's), else the instance's root directory.
fn node_error(e: NodeCreationFailure, root: &IpcRoot, prefix: &str) -> IpcError {
    let detail = match e {
        NodeCreationFailure::UnableToGenerateUniqueNodeId => format!(
            "{e:?}: the instance's node counter {}/{prefix}<hash>_node.*.global_mgmt cannot \
             be used (truncated, or created by another user or another iceoryx2 version: \
             `ls -l {}/{prefix}*`); remove it when no role of the instance runs",
            ipc_root::SHM_DIR,
            ipc_root::SHM_DIR
        ),
        _ => format!(
            "{e:?}: iceoryx2 keeps this instance's node and service files under {} and its \
             segments in {}/{prefix}*: are they all this user's?",
            root.path.display(),
            ipc_root::SHM_DIR
        ),
    };
    IpcError {
        what: NODE_HINT,
        detail,
    }
}

/// iceoryx2's bookkeeping per sample of a data segment, bytes (measured on 0.10: a
/// segment's file is `samples × (payload + 68) + 206` bytes).
const SEGMENT_BYTES_PER_SAMPLE: usize = 68;
/// iceoryx2's fixed part of a data segment, bytes (206 measured, rounded up to a page).
const SEGMENT_FIXED_BYTES: usize = 4096;

/// Bytes of shared memory one publisher's data segment takes: iceoryx2 preallocates
/// `subscribers × (queue + borrowed) + loaned` samples, and writes every page of it
/// when it creates the segment (so a segment that does not fit dies of SIGBUS).
pub fn segment_bytes(payload: usize, subscribers: usize) -> u64 {
    let samples = subscribers * (SUBSCRIBER_BUFFER + MAX_BORROWED) + 2;
    (samples * (payload + SEGMENT_BYTES_PER_SAMPLE) + SEGMENT_FIXED_BYTES) as u64
}

/// Bytes of an instance's management files (service and event configurations, one
/// connection file per publisher–subscriber pair, ~21 KiB each): a fair upper estimate,
/// 32 KiB per possible pair of both services plus 64 KiB.
fn management_bytes(subscribers: usize) -> u64 {
    (2 * MAX_PUBLISHERS * subscribers * 32 * 1024 + 64 * 1024) as u64
}

/// Shared memory a whole new pipeline instance takes (the raw and the corrected data
/// segment and the management files) with the room for clients this process asks for
/// ([`CLIENTS_ENV`]).
pub fn instance_shm_bytes() -> u64 {
    ShmNeed::whole(requested_subscribers().unwrap_or(MAX_SUBSCRIBERS)).total_bytes()
}

/// What of an instance is still to be created in `/dev/shm`, bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ShmNeed {
    /// The raw data segment, when no raw publisher exists yet.
    raw_bytes: u64,
    /// The corrected data segment, when no corrected publisher exists yet.
    corrected_bytes: u64,
    /// Management files.
    management_bytes: u64,
    /// Subscribers per service the segments are sized for.
    subscribers: usize,
}

impl ShmNeed {
    /// A new instance with room for `subscribers` per service.
    fn whole(subscribers: usize) -> Self {
        Self {
            raw_bytes: segment_bytes(std::mem::size_of::<RawBatch>(), subscribers),
            corrected_bytes: segment_bytes(std::mem::size_of::<CorrectedBatch>(), subscribers),
            management_bytes: management_bytes(subscribers),
            subscribers,
        }
    }

    /// What is left to create of an opened instance: the segment of each service that
    /// has no publisher yet, sized by the service's own room for subscribers (set by
    /// the role that created it, whatever this process asks for).
    fn remaining(raw: &RawService, corrected: &CorrectedService) -> Self {
        let subscribers = raw
            .static_config()
            .max_subscribers()
            .max(corrected.static_config().max_subscribers());
        let whole = Self::whole(subscribers);
        let unmade = |publishers: usize, bytes: u64| if publishers == 0 { bytes } else { 0 };
        Self {
            raw_bytes: unmade(raw.dynamic_config().number_of_publishers(), whole.raw_bytes),
            corrected_bytes: unmade(
                corrected.dynamic_config().number_of_publishers(),
                whole.corrected_bytes,
            ),
            ..whole
        }
    }

    fn total_bytes(&self) -> u64 {
        self.raw_bytes + self.corrected_bytes + self.management_bytes
    }
}

/// Bytes free in `/dev/shm` (`None`: there is none to check; iceoryx2 decides).
fn shm_free_bytes() -> Option<u64> {
    let path = c"/dev/shm";
    // SAFETY: statvfs writes into the zeroed struct we own; the path is NUL-terminated.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

/// Whole MiB, rounded up (a need is never understated by rounding).
fn mib_up(bytes: u64) -> u64 {
    bytes.div_ceil(1 << 20)
}

/// Refuse to start when `/dev/shm` has less room than what is still to be created of
/// the instance: iceoryx2 would create a segment anyway and writing it would die with
/// SIGBUS. The message names the figure still needed, its parts, and what a whole
/// instance takes.
fn check_shm_room(need: &ShmNeed) -> Result<(), IpcError> {
    let Some(free) = shm_free_bytes() else {
        return Ok(());
    };
    if free >= need.total_bytes() {
        return Ok(());
    }
    let mut parts = Vec::new();
    if need.raw_bytes > 0 {
        parts.push(format!("raw data segment {} MiB", mib_up(need.raw_bytes)));
    }
    if need.corrected_bytes > 0 {
        parts.push(format!(
            "corrected data segment {} MiB",
            mib_up(need.corrected_bytes)
        ));
    }
    parts.push(format!(
        "management files {} MiB",
        mib_up(need.management_bytes)
    ));
    let whole = mib_up(ShmNeed::whole(need.subscribers).total_bytes());
    Err(IpcError {
        what: "not enough shared memory",
        detail: format!(
            "/dev/shm has {} MiB free, the instance still needs {} MiB ({}; room for {} \
             subscribers per service); a whole instance takes {whole} MiB: free /dev/shm \
             or enlarge it (in a container: --shm-size={whole}m or more; fewer clients \
             with {CLIENTS_ENV})",
            free >> 20,
            mib_up(need.total_bytes()),
            parts.join(", "),
            need.subscribers,
        ),
    })
}

/// Refuse to create a publisher whose data segment would not fit in `/dev/shm` (a
/// restarted role's segment is new even when the dead one's is still there).
fn check_segment_room(raw: bool, subscribers: usize) -> Result<(), IpcError> {
    let whole = ShmNeed::whole(subscribers);
    check_shm_room(&ShmNeed {
        raw_bytes: if raw { whole.raw_bytes } else { 0 },
        corrected_bytes: if raw { 0 } else { whole.corrected_bytes },
        ..whole
    })
}

impl Services {
    /// Create this process's node (which removes the files of dead nodes of the
    /// instance, i.e. a crashed run's shared memory) and open or create the services.
    pub fn open(instance: &str, role: &str) -> Result<Self, IpcError> {
        wire::validate_instance(instance).map_err(|e| IpcError::new("instance name", e))?;
        let subscribers = requested_subscribers()?;
        let node_name =
            NodeName::new(&format!("mimu-{role}")).map_err(|e| IpcError::new("node name", e))?;
        let node = create_node(instance, Some(&node_name))?;
        node.try_cleanup_dead_nodes();
        let raw_name = service_name(&wire::raw_service_name(instance))?;
        let corrected_name = service_name(&wire::corrected_service_name(instance))?;
        let raw = batch_service::<RawBatch>(&node, &raw_name, subscribers, "open raw service")?;
        let corrected = batch_service::<CorrectedBatch>(
            &node,
            &corrected_name,
            subscribers,
            "open corrected service",
        )?;
        let raw_event = event_service(&node, &raw_name)?;
        let corrected_event = event_service(&node, &corrected_name)?;
        check_shm_room(&ShmNeed::remaining(&raw, &corrected))?;
        Ok(Self {
            node,
            raw,
            raw_event,
            corrected,
            corrected_event,
            port_name: delivery::subscriber_port_name(role),
            raw_misses: DeliveryLedger::default(),
            corrected_misses: DeliveryLedger::default(),
        })
    }

    /// Subscribers currently registered on the raw service (dead ones included until
    /// they are cleaned up).
    pub fn raw_subscribers(&self) -> usize {
        self.raw.dynamic_config().number_of_subscribers()
    }

    /// Subscribers currently registered on the corrected service.
    pub fn corrected_subscribers(&self) -> usize {
        self.corrected.dynamic_config().number_of_subscribers()
    }

    /// Port names of the raw service's subscribers now (`<role> (pid N)` for mimu's
    /// roles, whatever a client chose otherwise).
    pub fn raw_subscriber_names(&self) -> Vec<String> {
        subscriber_names(&self.raw)
            .into_iter()
            .map(|(_, name)| name)
            .collect()
    }

    /// Ids of the raw service's publishers now.
    pub fn raw_publisher_ids(&self) -> Vec<u128> {
        publisher_ids(&self.raw)
    }

    /// Ids of the corrected service's publishers now.
    pub fn corrected_publisher_ids(&self) -> Vec<u128> {
        publisher_ids(&self.corrected)
    }

    /// Subscribers the corrected service has room for (set by the role that created
    /// the instance; see [`CLIENTS_ENV`]).
    pub fn corrected_room(&self) -> usize {
        self.corrected.static_config().max_subscribers()
    }

    /// Publishers currently registered on the raw service.
    pub fn raw_publishers(&self) -> usize {
        self.raw.dynamic_config().number_of_publishers()
    }

    /// Publishers currently registered on the corrected service.
    pub fn corrected_publishers(&self) -> usize {
        self.corrected.dynamic_config().number_of_publishers()
    }

    /// The process's node.
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// A raw publisher that discards a message for a subscriber whose queue is full
    /// (the publisher never blocks on a slow subscriber; it counts the drop).
    /// Its drops are counted per subscriber ([`Services::raw_undelivered_by_subscriber`]).
    pub fn raw_publisher(&self) -> Result<RawPublisherPort, IpcError> {
        check_segment_room(true, self.raw.static_config().max_subscribers())?;
        publisher(&self.raw, &self.raw_misses, "create raw publisher")
    }

    /// A corrected publisher, discarding and counting like [`Services::raw_publisher`].
    pub fn corrected_publisher(&self) -> Result<CorrectedPublisherPort, IpcError> {
        check_segment_room(false, self.corrected.static_config().max_subscribers())?;
        publisher(
            &self.corrected,
            &self.corrected_misses,
            "create corrected publisher",
        )
    }

    /// A raw subscriber with the full queue, its port named `<role> (pid N)`.
    pub fn raw_subscriber(&self) -> Result<RawSubscriberPort, IpcError> {
        subscriber(&self.raw, &self.port_name, "create raw subscriber")
    }

    /// A corrected subscriber with the full queue, named like
    /// [`Services::raw_subscriber`].
    pub fn corrected_subscriber(&self) -> Result<CorrectedSubscriberPort, IpcError> {
        subscriber(
            &self.corrected,
            &self.port_name,
            "create corrected subscriber",
        )
    }

    /// Look up the names of subscribers that just missed a message while they are
    /// still connected (one atomic load per call when nobody missed one). Senders call
    /// it after each send, so a slow client that leaves keeps its name in the count.
    #[inline]
    pub fn name_missed_subscribers(&self) {
        if self.raw_misses.needs_names() {
            self.raw_misses.name_from(&subscriber_names(&self.raw));
        }
        if self.corrected_misses.needs_names() {
            self.corrected_misses
                .name_from(&subscriber_names(&self.corrected));
        }
    }

    /// Run `f` without counting misses: for resending an end marker until every
    /// subscriber has one (a retry is not a message missed).
    pub(crate) fn uncounted<R>(&self, f: impl FnOnce() -> R) -> R {
        self.raw_misses.pause(true);
        self.corrected_misses.pause(true);
        let r = f();
        self.raw_misses.pause(false);
        self.corrected_misses.pause(false);
        r
    }

    /// Messages this process's raw publisher could not deliver, per subscriber.
    pub fn raw_undelivered_by_subscriber(&self) -> Vec<SubscriberDelivery> {
        self.name_missed_subscribers();
        self.raw_misses.by_subscriber()
    }

    /// Messages this process's corrected publisher could not deliver, per subscriber.
    pub fn corrected_undelivered_by_subscriber(&self) -> Vec<SubscriberDelivery> {
        self.name_missed_subscribers();
        self.corrected_misses.by_subscriber()
    }

    /// A notifier on the raw event service.
    pub fn raw_notifier(&self) -> Result<Notifier<Ipc>, IpcError> {
        self.raw_event
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::new("create raw notifier", e))
    }

    /// A notifier on the corrected event service.
    pub fn corrected_notifier(&self) -> Result<Notifier<Ipc>, IpcError> {
        self.corrected_event
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::new("create corrected notifier", e))
    }

    /// A listener on the raw event service.
    pub fn raw_listener(&self) -> Result<Listener<Ipc>, IpcError> {
        self.raw_event
            .listener_builder()
            .create()
            .map_err(|e| IpcError::new("create raw listener", e))
    }

    /// A listener on the corrected event service.
    pub fn corrected_listener(&self) -> Result<Listener<Ipc>, IpcError> {
        self.corrected_event
            .listener_builder()
            .create()
            .map_err(|e| IpcError::new("create corrected listener", e))
    }
}

/// A batch service with the pipeline's settings (the same in every role, so
/// `open_or_create` never sees a mismatch).
fn batch_service<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
    subscribers: usize,
    what: &'static str,
) -> Result<PubSubFactory<Ipc, T, ()>, IpcError> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(MAX_BORROWED)
        .enable_safe_overflow(false)
        .history_size(0)
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(subscribers)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| match format!("{e:?}") {
            d if d.contains("Subscribers") => IpcError {
                what,
                detail: format!(
                    "{d}: the instance was created with room for fewer clients than \
                     {CLIENTS_ENV} asks for here; start every role with the same \
                     {CLIENTS_ENV}, the first one decides"
                ),
            },
            _ => IpcError::new(what, e),
        })
}

fn publisher<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
    misses: &DeliveryLedger,
    what: &'static str,
) -> Result<Publisher<Ipc, T, ()>, IpcError> {
    service
        .publisher_builder()
        .max_loaned_samples(2)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .set_backpressure_handler(misses.handler())
        .create()
        .map_err(|e| IpcError::new(what, e))
}

fn subscriber<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
    port_name: &str,
    what: &'static str,
) -> Result<Subscriber<Ipc, T, ()>, IpcError> {
    let name = PortName::new(port_name).map_err(|e| IpcError::new("subscriber name", e))?;
    service
        .subscriber_builder()
        .name(&name)
        .buffer_size(SUBSCRIBER_BUFFER)
        .create()
        .map_err(|e| IpcError::new(what, e))
}

/// `(port id, port name)` of every subscriber of `service` now.
fn subscriber_names<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
) -> Vec<(u128, String)> {
    let mut names = Vec::new();
    service.dynamic_config().list_subscribers(|s| {
        names.push((s.subscriber_id.value(), s.subscriber_name.to_string()));
        CallbackProgression::Continue
    });
    names
}

/// Port ids of every publisher of `service` now.
fn publisher_ids<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
) -> Vec<u128> {
    let mut ids = Vec::new();
    service.dynamic_config().list_publishers(|p| {
        ids.push(p.publisher_id.value());
        CallbackProgression::Continue
    });
    ids
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::new("service name", e))
}

fn event_service(node: &Node<Ipc>, name: &ServiceName) -> Result<EventFactory<Ipc>, IpcError> {
    node.service_builder(name)
        .event()
        .max_notifiers(8)
        .max_listeners(8)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| IpcError::new("open event service", e))
}

/// Remove the files of an instance's dead nodes (a crashed run): what node creation
/// does anyway, callable on its own before a run. Returns whether the cleanup ran.
pub fn cleanup_dead_nodes(instance: &str) -> Result<(), IpcError> {
    let node = create_node(instance, None)?;
    node.try_cleanup_dead_nodes();
    Ok(())
}

/// Remove the instance's node counter: a 16-byte file iceoryx2 keeps in `/dev/shm`
/// per configuration prefix (`<prefix><40 hex digits>_node.<version>.global_mgmt`)
/// and never deletes itself; iceoryx2 0.10 has no public call for it outside its test
/// helpers, so it is removed as a file. Call it only when no process of the instance
/// runs any more (a node created meanwhile would recreate it at once, and only its
/// node numbering restarts).
pub fn remove_instance_domain(instance: &str) -> Result<(), IpcError> {
    let config = config(instance)?;
    let suffix = config.global.node.global_mgmt_suffix.to_string();
    for counter in node_counters(&wire::file_prefix(instance), &suffix) {
        match std::fs::remove_file(&counter) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(IpcError::new("remove the instance's node counter", e));
            }
            _ => {}
        }
    }
    Ok(())
}

/// The node counters in `/dev/shm` of the instance with file prefix `prefix` (one,
/// or none when no node of it was ever made).
fn node_counters(prefix: &str, suffix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(ipc_root::SHM_DIR) else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter(|e| is_node_counter(&e.file_name().to_string_lossy(), prefix, suffix))
        .map(|e| e.path())
        .collect()
}

/// Whether `name` is the node counter of the instance with file prefix `prefix` (and
/// not of another instance whose name merely starts the same).
fn is_node_counter(name: &str, prefix: &str, suffix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    let (hash, tail) = rest.split_at(rest.len().min(40));
    hash.len() == 40
        && hash.bytes().all(|b| b.is_ascii_hexdigit())
        && tail.starts_with("_node")
        && tail.ends_with(suffix)
}

/// Remove the instance's node counter if no node of the instance is left (the last
/// role to leave tidies up, so a pipeline started by hand leaves nothing in `/dev/shm`
/// either).
pub fn close_instance_if_last(instance: &str) {
    let Ok(config) = config(instance) else {
        return;
    };
    let mut nodes = 0usize;
    let listed = Node::<Ipc>::list(&config, |_| {
        nodes += 1;
        CallbackProgression::Continue
    });
    if listed.is_ok() && nodes == 0 {
        let _ = remove_instance_domain(instance);
    }
}

/// Calls [`close_instance_if_last`] when dropped: kept next to a role's [`Services`]
/// and dropped after it, so it runs after every port and the node are gone.
pub(crate) struct LastOut(String);

impl LastOut {
    pub(crate) fn new(instance: &str) -> Self {
        Self(instance.to_string())
    }
}

impl Drop for LastOut {
    fn drop(&mut self) {
        close_instance_if_last(&self.0);
    }
}

/// Directories where iceoryx2 keeps an instance's files: `/dev/shm` and this user's
/// iceoryx2 root (`ipc_root::choose`; left out if it cannot be chosen).
pub(crate) fn file_dirs() -> Vec<PathBuf> {
    let mut dirs = vec![PathBuf::from(ipc_root::SHM_DIR)];
    dirs.extend(ipc_root::choose().ok().map(|r| r.path));
    dirs
}

/// Files of an instance still present in `/dev/shm` or under this user's iceoryx2
/// root (after a clean run: none).
pub fn leftover_files(instance: &str) -> Vec<PathBuf> {
    let prefix = wire::file_prefix(instance);
    let mut found = Vec::new();
    for dir in file_dirs() {
        collect_with_prefix(&dir, &prefix, &mut found, 0);
    }
    found
}

fn collect_with_prefix(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>, depth: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if name.to_string_lossy().starts_with(prefix) {
            found.push(path.clone());
        }
        if depth < 3 && entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            collect_with_prefix(&path, prefix, found, depth + 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_node_counter_is_recognised_for_its_instance_only() {
        let name = "mimu_a_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";
        assert!(is_node_counter(name, "mimu_a_", ".global_mgmt"));
        // Instance `a_b` has prefix `mimu_a_b_`; instance `a`'s prefix must not take it.
        let other = "mimu_a_b_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt";
        assert!(!is_node_counter(other, "mimu_a_", ".global_mgmt"));
        assert!(is_node_counter(other, "mimu_a_b_", ".global_mgmt"));
        assert!(!is_node_counter(
            "mimu_a_short_node.global_mgmt",
            "mimu_a_",
            ".global_mgmt"
        ));
    }
}
