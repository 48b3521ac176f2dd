//! The start-up hand-over between a raw publisher and the mimu roles that read it.
//!
//! A receiving role maps a publisher's data segment the first time it sees that
//! publisher, and with memory locked (`mlockall`, [`crate::pipeline::memory`]) mapping a segment
//! of ~150 MiB takes ~130 ms on this machine (strace: `mmap` 129 ms). A stream that
//! starts before its readers have mapped queues its first batches behind that: the
//! first ~130 ms of messages arrive late, enough to put a short chain's p99 at 30–50 ms.
//! So each mimu reader says *ready* once it is connected to every publisher it reads,
//! and the raw publisher ([`crate::pipeline::publisher::publish`]) waits for the ready
//! of each mimu reader present, at most [`crate::pipeline::publisher::READY_TIMEOUT`],
//! before its first batch.
//!
//! The signal is an event on the instance's raw event service whose id names the role
//! ([`COMPENSATOR_READY`], [`MONITOR_READY`], [`BRIDGE_READY`]); batch notifications
//! carry id 0. Readers
//! that are not mimu roles (a client written from the docs) send none and are not
//! waited for: the publisher waits for the roles whose subscriber ports are named
//! `compensate (pid N)`, `monitor (pid N)` and `bridge (pid N)` ([`crate::pipeline::delivery`]).

use crate::pipeline::clock;
use crate::pipeline::service::{Ipc, IpcError, Services};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::EventId;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Event id of the compensator's ready.
pub const COMPENSATOR_READY: usize = 1;
/// Event id of the monitor's ready.
pub const MONITOR_READY: usize = 2;
/// Event id of a bridge exporter's ready (`mimu bridge --export`, a reader of both
/// streams).
pub const BRIDGE_READY: usize = 3;

/// How often a reader looks for a publisher it has not yet told it is ready, ns.
const CHECK_PERIOD_NS: u64 = 1_000_000;

/// The ready event of a role, by the role name its subscriber ports carry.
fn ready_id_of(role: &str) -> Option<usize> {
    match role {
        "compensate" => Some(COMPENSATOR_READY),
        "monitor" => Some(MONITOR_READY),
        "bridge" => Some(BRIDGE_READY),
        _ => None,
    }
}

/// The role of a subscriber port named `<role> (pid N)`.
fn role_of_port(name: &str) -> &str {
    name.rsplit_once(" (pid ").map_or(name, |(role, _)| role)
}

/// A reader's side: tells the raw publisher once this role has mapped every publisher
/// it reads, and again whenever a new one appears.
pub(crate) struct ReadySignal {
    notifier: Notifier<Ipc>,
    id: EventId,
    /// The monitor also reads the corrected stream: when a compensator reads the raw
    /// one, its corrected publisher (created before its raw subscriber) must be mapped
    /// too.
    reads_corrected: bool,
    /// The publishers (raw and corrected) connected when the last ready went out.
    told: Vec<u128>,
    next_check_ns: u64,
}

impl ReadySignal {
    /// The signal of `role` (`"compensate"`, `"monitor"`, `"bridge"`); `reads_corrected`: the
    /// role subscribes to the corrected stream too.
    pub fn new(services: &Services, role: &str, reads_corrected: bool) -> Result<Self, IpcError> {
        Ok(Self {
            notifier: services.raw_notifier()?,
            id: EventId::new(ready_id_of(role).unwrap_or(0)),
            reads_corrected,
            told: Vec::new(),
            next_check_ns: 0,
        })
    }

    /// Call in the idle pass of the receive loop: at most once per
    /// [`CHECK_PERIOD_NS`], when a publisher is present that was not there at the last
    /// ready, `connect()` maps every publisher (it returns whether all connections
    /// were made) and the ready goes out.
    pub fn poll(&mut self, services: &Services, connect: impl FnOnce() -> bool) {
        let now = clock::now_ns();
        if now < self.next_check_ns {
            return;
        }
        self.next_check_ns = now + CHECK_PERIOD_NS;
        let mut present = services.raw_publisher_ids();
        if present.is_empty() {
            return;
        }
        if self.reads_corrected {
            let corrected = services.corrected_publisher_ids();
            // The names (a String each) only when they decide something.
            if corrected.is_empty()
                && services
                    .raw_subscriber_names()
                    .iter()
                    .any(|p| role_of_port(p) == "compensate")
            {
                return;
            }
            present.extend(corrected);
        }
        if present.iter().all(|p| self.told.contains(p)) {
            return;
        }
        if connect() && self.notifier.notify_with_custom_event_id(self.id).is_ok() {
            self.told = present;
        }
    }
}

/// How a publisher's wait for its readers' ready ended.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReadyWaited {
    /// Time from the subscribers' arrival to the last ready (or the timeout), ms.
    pub waited_ms: f64,
    /// The mimu roles present whose ready did not come before the timeout (the stream
    /// started without them: its first messages may wait for their mapping).
    pub not_ready: Vec<String>,
}

/// A publisher's side: listens for the readers' ready. Open it before the raw
/// publisher port, so that no reader can say ready before it listens.
pub(crate) struct ReadyWait {
    listener: Listener<Ipc>,
}

impl ReadyWait {
    /// A listener on the raw event service.
    pub fn open(services: &Services) -> Result<Self, IpcError> {
        Ok(Self {
            listener: services.raw_listener()?,
        })
    }

    /// Wait until every mimu role among the raw service's subscribers said ready, at
    /// most `timeout`. The listener closes here: the stream's notifications do not
    /// wake it.
    pub fn wait(self, services: &Services, timeout: Duration) -> ReadyWaited {
        let start = clock::now_ns();
        let end = start + timeout.as_nanos() as u64;
        let mut heard: Vec<usize> = Vec::new();
        loop {
            let missing = missing_roles(&services.raw_subscriber_names(), &heard);
            let now = clock::now_ns();
            if missing.is_empty() || now >= end || crate::pipeline::signals::stop_requested() {
                return ReadyWaited {
                    waited_ms: (now - start) as f64 / 1e6,
                    not_ready: missing,
                };
            }
            let _ = self
                .listener
                .timed_wait(|e| heard.push(e.id.as_value()), Duration::from_millis(1));
        }
    }
}

/// The roles among `ports` (subscriber port names) with a ready event not in `heard`.
fn missing_roles(ports: &[String], heard: &[usize]) -> Vec<String> {
    let mut missing: Vec<String> = ports
        .iter()
        .map(|p| role_of_port(p))
        .filter(|r| ready_id_of(r).is_some_and(|id| !heard.contains(&id)))
        .map(str::to_string)
        .collect();
    missing.sort();
    missing.dedup();
    missing
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_port_name_gives_its_role() {
        assert_eq!(role_of_port("compensate (pid 412)"), "compensate");
        assert_eq!(role_of_port("monitor (pid 7)"), "monitor");
        assert_eq!(role_of_port("a client"), "a client");
    }

    #[test]
    fn only_mimu_roles_not_heard_are_missing() {
        let ports = [
            "compensate (pid 1)".to_string(),
            "monitor (pid 2)".to_string(),
            "my-client".to_string(),
        ];
        assert_eq!(missing_roles(&ports, &[]), ["compensate", "monitor"]);
        assert_eq!(missing_roles(&ports, &[MONITOR_READY]), ["compensate"]);
        assert!(missing_roles(&ports, &[MONITOR_READY, COMPENSATOR_READY]).is_empty());
        assert!(missing_roles(&ports[2..], &[]).is_empty());
    }
}
