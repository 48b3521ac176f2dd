//! What the three roles share, so that each role's body is only its loop: opening the
//! instance (pinning, the services, the tidy-up of the last one out), delivering a
//! header-only message (the end-of-stream marker) to every subscriber, and lingering
//! until the subscribers have left.

use crate::pipeline::clock::{self, PinError};
use crate::pipeline::service::{IpcError, LastOut, RawPublisherPort, Services};
use crate::wire::{RawBatch, RawHeader, FLAG_END_OF_STREAM};
use std::ptr::addr_of_mut;
use std::time::Duration;
use thiserror::Error;

/// How long a sending role waits after its end marker for the subscribers to leave:
/// the samples queued for them live in the sender's memory.
pub const LINGER: Duration = Duration::from_secs(2);

/// How long an end marker is retried while a subscriber's queue is full.
pub const END_RETRY: Duration = Duration::from_secs(2);

/// Why a role could not start.
#[derive(Debug, Error)]
pub enum SetupError {
    /// iceoryx2 (node, services, ports).
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Pinning to the requested core.
    #[error(transparent)]
    Pin(#[from] PinError),
}

/// A role's hold on its instance: the services, and the guard that removes the
/// instance's last file when this process is the last one out. Ports made from
/// `services` must be dropped before it (declare them after it).
pub(crate) struct Instance {
    pub services: Services,
    _last_out: LastOut,
}

/// Pin to `core` (if any) and open the instance's services as node `mimu-<role>`.
pub(crate) fn open(
    instance: &str,
    role: &str,
    core: Option<usize>,
) -> Result<Instance, SetupError> {
    if let Some(core) = core {
        clock::pin_to_core(core)?;
    }
    let last_out = LastOut::new(instance);
    Ok(Instance {
        services: Services::open(instance, role)?,
        _last_out: last_out,
    })
}

/// Send a message until every subscriber present has it (a full queue refuses it
/// like any message) or [`END_RETRY`] passes; whether all got it. `send` loans, fills
/// and sends one copy and returns to how many subscribers it was delivered.
/// The retries are not counted as messages a subscriber missed.
pub(crate) fn deliver_to_all(
    services: &Services,
    subscribers: impl Fn() -> usize,
    mut send: impl FnMut() -> Option<usize>,
) -> bool {
    let give_up = clock::now_ns() + END_RETRY.as_nanos() as u64;
    services.uncounted(|| loop {
        let wanted = subscribers();
        // A subscriber that already has the message may get it again; the roles
        // ignore a repeated end marker.
        if matches!(send(), Some(n) if n >= wanted) {
            return true;
        }
        if clock::now_ns() > give_up {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    })
}

/// Stay while `subscribers()` is not 0, at most [`LINGER`].
pub(crate) fn linger(subscribers: impl Fn() -> usize) {
    let end = clock::now_ns() + LINGER.as_nanos() as u64;
    while subscribers() > 0 && clock::now_ns() < end {
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Whether `f` became true within `timeout` (`None`: wait until a stop request),
/// checking every millisecond.
pub(crate) fn wait_for(timeout: Option<Duration>, mut f: impl FnMut() -> bool) -> bool {
    let end = timeout.map(|t| clock::now_ns() + t.as_nanos() as u64);
    loop {
        if f() {
            return true;
        }
        if crate::pipeline::signals::stop_requested() || end.is_some_and(|e| clock::now_ns() >= e) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// How often a role waiting for its subscribers says so.
pub const WAIT_REPORT_PERIOD: Duration = Duration::from_secs(5);

/// A raw publisher's subscribers did not come before its wait timeout.
#[derive(Debug, Error)]
#[error(
    "no stream: waited {waited_s:.1} s for {waiting_for}; start the compensator and \
     the monitor on this instance, or wait for fewer subscribers"
)]
pub struct NoSubscribers {
    /// What it waited for and how many were present at the timeout.
    pub waiting_for: String,
    /// Seconds waited.
    pub waited_s: f64,
}

/// Wait until `raw` subscribers of the raw service and `corrected` of the corrected
/// one are there, saying every [`WAIT_REPORT_PERIOD`] what it waits for and how many
/// came; give up after `timeout`. A stop request ends the wait (the stream then ends at
/// once). The wait of every raw publisher (`mimu publish`, `publish --udp`).
pub(crate) fn wait_for_subscribers(
    services: &Services,
    instance: &str,
    raw: usize,
    corrected: usize,
    timeout: Option<Duration>,
) -> Result<(), NoSubscribers> {
    let ready =
        || services.raw_subscribers() >= raw && services.corrected_subscribers() >= corrected;
    let waiting_for = || {
        let mut text = format!(
            "{raw} subscriber(s) on {} ({} present)",
            crate::wire::raw_service_name(instance),
            services.raw_subscribers()
        );
        if corrected > 0 {
            text += &format!(
                " and {corrected} on {} ({} present)",
                crate::wire::corrected_service_name(instance),
                services.corrected_subscribers()
            );
        }
        text
    };
    wait_reporting(timeout, ready, waiting_for).map_err(|waited_s| NoSubscribers {
        waiting_for: waiting_for(),
        waited_s,
    })
}

/// Wait until `ready()`, saying every [`WAIT_REPORT_PERIOD`] what it waits for
/// (`describe()`: what and how many are present); `Err(seconds waited)` after
/// `timeout`. A stop request ends the wait as if ready (the stream then ends at once).
fn wait_reporting(
    timeout: Option<Duration>,
    ready: impl Fn() -> bool,
    describe: impl Fn() -> String,
) -> Result<(), f64> {
    if ready() {
        return Ok(());
    }
    tracing::info!("waiting for {}", describe());
    let started = std::time::Instant::now();
    loop {
        let left = timeout.map(|t| t.saturating_sub(started.elapsed()));
        let slice = left.map_or(WAIT_REPORT_PERIOD, |l| l.min(WAIT_REPORT_PERIOD));
        if wait_for(Some(slice), &ready) || crate::pipeline::signals::stop_requested() {
            return Ok(());
        }
        if left.is_some_and(|l| l <= slice) {
            return Err(started.elapsed().as_secs_f64());
        }
        tracing::info!(
            "still waiting for {} after {:.0} s{}",
            describe(),
            started.elapsed().as_secs_f64(),
            match timeout {
                Some(t) => format!(" (giving up after {:.0} s)", t.as_secs_f64()),
                None => " (no --wait-timeout: waiting until stopped)".into(),
            }
        );
    }
}

/// An error and its causes on one line, for a log message.
pub(crate) fn error_text(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let more = c.to_string();
        if !text.ends_with(&more) {
            text = format!("{text}: {more}");
        }
        cause = c.source();
    }
    text
}

/// A stream identifier: the monotonic clock mixed with the pid (unique per stream on
/// this host, never 0).
pub(crate) fn new_stream_id() -> u64 {
    let mut x = clock::now_ns() ^ ((std::process::id() as u64) << 40);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x.max(1)
}

/// Loan, write and send one end-of-stream marker of a raw stream: `header`'s stream id
/// and flags, `count` 0, `first_seq` = `total` (the samples the stream published); to
/// how many subscribers it went. The one writer of raw end markers (the publisher, the
/// UDP ingest and the client's `RawPublisher` call it through [`deliver_to_all`]).
pub(crate) fn send_raw_end_marker(
    publisher: &RawPublisherPort,
    header: RawHeader,
    total: u64,
) -> Option<usize> {
    let mut sample = publisher.loan_uninit().ok()?;
    let b: *mut RawBatch = sample.payload_mut().as_mut_ptr();
    // SAFETY: `b` points to a loaned, exclusively owned RawBatch; only the header is
    // written. The arrays hold initialised bytes (zero-filled shared memory, only ever
    // written with integers and floats, valid for any bit pattern) and `count` 0 says
    // none is used, so `assume_init` is sound.
    let sample = unsafe {
        addr_of_mut!((*b).header).write(RawHeader {
            first_seq: total,
            publish_ns: clock::now_ns(),
            count: 0,
            flags: header.flags | FLAG_END_OF_STREAM,
            rate_hz: 0.0,
            ..header
        });
        sample.assume_init()
    };
    sample.send().ok()
}

/// How often a reader whose stream is open and silent looks for dead publishers, ns.
pub const LIVENESS_PERIOD_NS: u64 = 200_000_000;

/// A rate-limited look at the publishers alive, through iceoryx2's dead-node
/// detection: the node of a process that died (SIGKILL) is cleaned up, and its ports
/// with it, so the service's publisher count no longer includes it.
#[derive(Debug, Default)]
pub(crate) struct Liveness {
    next_ns: u64,
}

impl Liveness {
    /// Whether `publishers(services)` is at most `left` after dead nodes are cleaned
    /// up; looked at once per [`LIVENESS_PERIOD_NS`] (false in between).
    pub fn at_most(
        &mut self,
        services: &Services,
        now_ns: u64,
        left: usize,
        publishers: impl Fn(&Services) -> usize,
    ) -> bool {
        if now_ns < self.next_ns {
            return false;
        }
        self.next_ns = now_ns.saturating_add(LIVENESS_PERIOD_NS);
        services.node().try_cleanup_dead_nodes();
        publishers(services) <= left
    }
}
