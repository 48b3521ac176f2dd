//! How a receiving role waits when no message is there: three modes, one `Waiter`.

use crate::pipeline::clock;
use crate::pipeline::service::{Ipc, IpcError};
use iceoryx2::port::listener::Listener;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::time::Duration;

/// How a role waits for its next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitMode {
    /// Busy-poll the subscriber (lowest latency; owns its core).
    Spin,
    /// Block on the service's iceoryx2 event (costs a wake-up: ~4 µs on the same core,
    /// ~40 µs across cores on this VM; leaves the core to others).
    Event,
    /// Busy-poll, calling `sched_yield` between polls: any other runnable task of the
    /// core (a publisher whose deadline came) gets the core at once, so two such
    /// pollers can share a core without stalling each other.
    Yield,
}

impl WaitMode {
    /// `spin`, `event` or `yield`.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitMode::Spin => "spin",
            WaitMode::Event => "event",
            WaitMode::Yield => "yield",
        }
    }
}

impl fmt::Display for WaitMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown wait mode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown wait mode `{given}` (expected spin, event or yield)")]
pub struct ParseWaitModeError {
    /// The text given.
    pub given: String,
}

impl FromStr for WaitMode {
    type Err = ParseWaitModeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "spin" => Ok(WaitMode::Spin),
            "event" => Ok(WaitMode::Event),
            "yield" => Ok(WaitMode::Yield),
            _ => Err(ParseWaitModeError {
                given: s.to_string(),
            }),
        }
    }
}

/// Longest block on an event: the loop then looks at its queues again, its stop flag
/// and its timeouts. Short because iceoryx2 0.10 loses a wake-up now and then (its
/// notification is a Unix datagram; upstream issue eclipse-iceoryx/iceoryx2#925):
/// measured in `bridge_hosts`' 10 kHz × 1 chain, a monitor slept the whole 100 ms this
/// used to be with a notification pending, and 6–22 messages overflowed its queue
/// (1 024 messages, 102 ms at that rate). 10 ms bounds what a lost wake-up holds up
/// to a tenth of that queue, for ~100 idle wake-ups a second.
pub(crate) const EVENT_TIMEOUT: Duration = Duration::from_millis(10);

/// The idle step of a receiving loop in one [`WaitMode`].
pub(crate) enum Waiter {
    Spin,
    Yield,
    // Boxed: the listener is large and the waiter is made once per role.
    Event(Box<Listener<Ipc>>),
}

impl Waiter {
    /// A waiter for `mode`; `listener` opens the event listener when `mode` needs one.
    pub fn new(
        mode: WaitMode,
        listener: impl FnOnce() -> Result<Listener<Ipc>, IpcError>,
    ) -> Result<Self, IpcError> {
        Ok(match mode {
            WaitMode::Spin => Waiter::Spin,
            WaitMode::Yield => Waiter::Yield,
            WaitMode::Event => Waiter::Event(Box::new(listener()?)),
        })
    }

    /// Wait a little for the next message: one spin hint, one `sched_yield`, or a
    /// block on the event (draining what woke it, so it does not spin).
    #[inline]
    pub fn idle(&self) {
        match self {
            Waiter::Spin => std::hint::spin_loop(),
            Waiter::Yield => clock::yield_now(),
            Waiter::Event(l) => {
                let _ = l.timed_wait(|_| {}, EVENT_TIMEOUT);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wait_mode_names_round_trip() {
        for m in [WaitMode::Spin, WaitMode::Event, WaitMode::Yield] {
            assert_eq!(m.as_str().parse::<WaitMode>(), Ok(m));
            assert_eq!(m.to_string(), m.as_str());
        }
        assert!("poll".parse::<WaitMode>().is_err());
    }
}
