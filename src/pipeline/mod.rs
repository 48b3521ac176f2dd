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
}

impl WaitMode {
    /// `spin` or `event`.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitMode::Spin => "spin",
            WaitMode::Event => "event",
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
#[error("unknown wait mode `{0}` (expected spin or event)")]
pub struct ParseWaitModeError(pub String);

impl FromStr for WaitMode {
    type Err = ParseWaitModeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "spin" => Ok(WaitMode::Spin),
            "event" => Ok(WaitMode::Event),
            _ => Err(ParseWaitModeError(s.to_string())),
        }
    }
}

/// How the publisher keeps its rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Sleep to each absolute deadline when the batch period is at least
    /// [`SLEEP_MIN_PERIOD_NS`], spin otherwise.
    Auto,
    /// Always sleep (`clock_nanosleep`, absolute `CLOCK_MONOTONIC` deadline).
    Sleep,
    /// Always busy-wait to the deadline (the publisher then owns its core).
    Spin,
}

/// Shortest batch period for which [`Pacing::Auto`] sleeps: a wake-up from sleep on
/// this VM is late by tens of µs, so shorter periods are paced by spinning.
pub const SLEEP_MIN_PERIOD_NS: u64 = 40_000;

impl Pacing {
    /// `auto`, `sleep` or `spin`.
    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::Auto => "auto",
            Pacing::Sleep => "sleep",
            Pacing::Spin => "spin",
        }
    }

    /// Whether a publisher at `rate_hz` with `batch` samples per message busy-waits
    /// (or, unpaced, never waits at all): the question of who may spin on its core.
    pub fn publisher_spins(self, rate_hz: f64, batch: usize) -> bool {
        if rate_hz <= 0.0 {
            return true;
        }
        match self {
            Pacing::Sleep => false,
            Pacing::Spin => true,
            Pacing::Auto => (batch as f64 * 1e9 / rate_hz) < SLEEP_MIN_PERIOD_NS as f64,
        }
    }
}

/// An unknown pacing mode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown pacing `{0}` (expected auto, sleep or spin)")]
pub struct ParsePacingError(pub String);

impl FromStr for Pacing {
    type Err = ParsePacingError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Pacing::Auto),
            "sleep" => Ok(Pacing::Sleep),
            "spin" => Ok(Pacing::Spin),
            _ => Err(ParsePacingError(s.to_string())),
        }
    }
}
