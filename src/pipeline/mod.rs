//! The real-time pipeline: three processes over iceoryx2 shared memory.
//!
//! ```text
//! publisher ──raw──▶ compensator ──corrected──▶ monitor
//!     └────────────────────raw───────────────────▲ (for the f64 reference)
//! ```
//!
//! One file per job: [`service`] (iceoryx2 set-up), [`clock`] (timestamps, sleeps,
//! pinning), [`signals`] (Ctrl-C), [`source`] (what is streamed), [`publisher`],
//! [`compensator`], [`monitor`], [`histograms`] (hdrhistogram and interval logs),
//! [`summary`] (each role's final report), [`run`] (the orchestration of child
//! processes, reusable by the benchmark) and [`report`] (the run report of
//! contracts.md §4 and its table). The wire types are in [`crate::wire`].

pub mod clock;
pub mod compensator;
pub mod histograms;
pub mod memory;
pub mod monitor;
pub mod publisher;
pub mod report;
pub mod run;
pub mod service;
pub mod signals;
pub mod source;
pub mod summary;

use std::fmt;
use std::str::FromStr;

/// How a role waits for its next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    /// `spin` or `event`.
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
#[error("unknown wait mode `{0}` (expected spin, event or yield)")]
pub struct ParseWaitModeError(pub String);

impl FromStr for WaitMode {
    type Err = ParseWaitModeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "spin" => Ok(WaitMode::Spin),
            "event" => Ok(WaitMode::Event),
            "yield" => Ok(WaitMode::Yield),
            _ => Err(ParseWaitModeError(s.to_string())),
        }
    }
}

/// How the publisher keeps its rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// The default: [`Pacing::Sleep`] when the batch period is at least
    /// [`SLEEP_MIN_PERIOD_NS`]; below (a sleep on this VM wakes tens of µs late, so
    /// such periods could not be kept) [`Pacing::Yield`], which leaves the time between
    /// batches to the monitor on the same core (at 100 M samples/s in batches of
    /// 1024 here: 3 % lost against 70 % with a spinning publisher).
    Auto,
    /// Sleep to each absolute deadline on a `CLOCK_MONOTONIC` timerfd (1 ns timer
    /// slack), armed for the next deadline right after waking, so that after the send
    /// the publisher only blocks (arming a timer costs microseconds on this VM). A
    /// woken sleeper gets its core promptly even on a busy machine.
    Sleep,
    /// Busy-wait to the deadline: the publisher then owns its core (the monitor on
    /// that core must block on events).
    Spin,
    /// Wait for the deadline calling `sched_yield`, next to a monitor that yields too:
    /// each gets the core when it has work, and no timer is armed. For short batch
    /// periods (the throughput benchmark); at 10 kHz not better than `Sleep`, and
    /// fragile on a busy machine: the scheduler (EEVDF) pushes a yielding task's
    /// deadline back at every yield, so other CPU-bound work can starve the pair for
    /// 100 ms and more, and samples are lost.
    Yield,
    /// Sleep on the timerfd, but never for less than [`BURST_PERIOD_NS`]: the
    /// batches that fall due meanwhile go out back to back at the wake-up (each
    /// wake-up preempts the monitor on the same core, and a context switch costs
    /// microseconds here: fewer, larger bursts leave it more of the core). No timer is
    /// armed while behind schedule, so short batch periods are kept on average
    /// without the publisher spinning or yielding; the monitor next to it keeps
    /// polling. Latency then includes up to one sleep of queueing, so this is for
    /// throughput, not for latency measurements.
    Burst,
}

impl Pacing {
    /// `auto`, `sleep`, `spin` or `yield`.
    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::Auto => "auto",
            Pacing::Sleep => "sleep",
            Pacing::Spin => "spin",
            Pacing::Yield => "yield",
            Pacing::Burst => "burst",
        }
    }

    /// What the publisher does at `rate_hz` (> 0) with `batch` samples per message:
    /// `Auto` resolved by the batch period.
    pub fn resolved(self, rate_hz: f64, batch: usize) -> Pacing {
        match self {
            Pacing::Auto if (batch as f64 * 1e9 / rate_hz) < SLEEP_MIN_PERIOD_NS as f64 => {
                Pacing::Yield
            }
            Pacing::Auto => Pacing::Sleep,
            p => p,
        }
    }

    /// Whether a publisher at `rate_hz` (0: unpaced) with `batch` samples per message
    /// never gives its core away: then a monitor on the same core must block on
    /// events instead of polling.
    pub fn publisher_spins(self, rate_hz: f64, batch: usize) -> bool {
        rate_hz <= 0.0 || self.resolved(rate_hz, batch) == Pacing::Spin
    }
}

/// Shortest batch period for which [`Pacing::Auto`] sleeps, ns.
pub const SLEEP_MIN_PERIOD_NS: u64 = 40_000;

/// Shortest sleep of [`Pacing::Burst`], ns: 250 µs, 25 batches of 1024 at 10⁸
/// samples/s, well inside a subscriber's queue of
/// [`service::SUBSCRIBER_BUFFER`] messages.
pub const BURST_PERIOD_NS: u64 = 250_000;

/// An unknown pacing mode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown pacing `{0}` (expected auto, sleep, spin, yield or burst)")]
pub struct ParsePacingError(pub String);

impl FromStr for Pacing {
    type Err = ParsePacingError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Pacing::Auto),
            "sleep" => Ok(Pacing::Sleep),
            "spin" => Ok(Pacing::Spin),
            "yield" => Ok(Pacing::Yield),
            "burst" => Ok(Pacing::Burst),
            _ => Err(ParsePacingError(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacing_names_round_trip_and_auto_resolves_by_batch_period() {
        for p in [
            Pacing::Auto,
            Pacing::Sleep,
            Pacing::Spin,
            Pacing::Yield,
            Pacing::Burst,
        ] {
            assert_eq!(p.as_str().parse::<Pacing>(), Ok(p));
        }
        assert!("fast".parse::<Pacing>().is_err());
        // 10 kHz, batch 1: a 100 µs period sleeps; 1 MHz, batch 1: 1 µs yields.
        assert_eq!(Pacing::Auto.resolved(10_000.0, 1), Pacing::Sleep);
        assert_eq!(Pacing::Auto.resolved(1e6, 1), Pacing::Yield);
        // A bursting publisher sleeps: the monitor next to it may poll.
        assert!(!Pacing::Burst.publisher_spins(1e6, 1));
        assert!(Pacing::Burst.publisher_spins(0.0, 1));
    }
}
