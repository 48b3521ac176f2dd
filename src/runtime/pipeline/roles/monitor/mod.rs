//! `mimu monitor`: receives the corrected stream, measures it and checks it.
//!
//! - Latency histograms (hdrhistogram): end to end (raw publish → corrected receipt
//!   here), each stage, and the kernel time per sample; written once a second as an
//!   HdrHistogram interval log by a helper thread (`intervals`).
//! - Every sequence number from 0 to the end of the stream is accounted for: received,
//!   or lost (counted per gap), and every message refused as malformed, interleaved or
//!   implausible is counted apart (`tally`, [`crate::pipeline::stream_check`]). A
//!   stream whose compensator forwarded an end marker flagged
//!   [`crate::wire::FLAG_SOURCE_LOST`] (its publisher died) or whose compensator and
//!   publisher both died ends with `publishers_lost` counted.
//! - Correctness: the monitor also subscribes to the raw stream, holds each raw batch
//!   (zero-copy, borrowed) until its corrected twin arrives (`raw_feed`), recomputes
//!   it in f64 and records the largest difference (`check`).
//! - The compensator's load: its busy and kernel time summed from the corrected
//!   headers over the streaming time ([`CompensatorLoad`]).

mod check;
mod intervals;
mod inverse_cache;
mod load;
mod raw_feed;
mod tally;

pub use check::MISMATCH_EPS;
pub use load::CompensatorLoad;

use crate::pipeline::clock;
use crate::pipeline::coeffs_source::{CoeffsSource, CoeffsSourceError};
use crate::pipeline::histograms::HistLogError;
use crate::pipeline::ready::ReadySignal;
use crate::pipeline::role::{self, SetupError};
use crate::pipeline::signals;
use crate::pipeline::summary::MonitorSummary;
use crate::pipeline::wait::{WaitMode, Waiter};
use check::Checker;
use iceoryx2::port::update_connections::UpdateConnections;
use intervals::Intervals;
pub use raw_feed::RAW_HOLD;
use raw_feed::{RawFeed, IDLE_DRAIN_NS};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;
use tally::Tally;
use thiserror::Error;

/// Configuration of a monitor: what `mimu monitor` fills from its flags, and what
/// `mimu run` hands to its monitor child (as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorConfig {
    /// Instance name.
    pub instance: String,
    /// Coefficients of the f64 reference (the compensator's).
    pub coeffs: CoeffsSource,
    /// Busy-poll, yield, or block on the corrected event.
    pub wait: WaitMode,
    /// Core to pin to (the log writer thread shares it).
    pub core: Option<usize>,
    /// Stop at the end of the stream.
    pub exit_on_end: bool,
    /// Compare one corrected batch in this many with the f64 reference (1: all; 0:
    /// none, and the raw stream is not subscribed).
    pub verify_every: u64,
    /// Interval log to write.
    pub hlog: Option<PathBuf>,
    /// Length of one logged interval.
    pub interval: Duration,
    /// With `exit_on_end`: when the raw end marker was seen but no corrected one and
    /// no compensator is alive, stop after this long without corrected messages.
    pub end_grace: Duration,
    /// Accept corrected samples that were to be verified and could not be (still
    /// counted by reason; without it they are a fault: exit 3).
    #[serde(default)]
    pub allow_unverified: bool,
}

impl MonitorConfig {
    /// Defaults: busy-poll on core 0 (which it shares with the sleeping publisher),
    /// exit at the end, verify every batch, 1 s intervals.
    pub fn new(instance: &str, coeffs: CoeffsSource) -> Self {
        Self {
            instance: instance.to_string(),
            coeffs,
            wait: WaitMode::Spin,
            core: Some(0),
            exit_on_end: true,
            verify_every: 1,
            hlog: None,
            interval: Duration::from_secs(1),
            end_grace: Duration::from_secs(2),
            allow_unverified: false,
        }
    }
}

/// Why a monitor failed.
#[derive(Debug, Error)]
pub enum MonitorError {
    /// The coefficients could not be read.
    #[error(transparent)]
    Coeffs(#[from] CoeffsSourceError),
    /// Pinning or iceoryx2.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The interval log.
    #[error(transparent)]
    Log(#[from] HistLogError),
}

/// Run until the end of the stream (with `exit_on_end`) or a stop request.
pub fn monitor(cfg: &MonitorConfig) -> Result<MonitorSummary, MonitorError> {
    let coeffs = cfg.coeffs.load()?;
    let instance = role::open(&cfg.instance, "monitor", cfg.core)?;
    let services = &instance.services;
    let Ports {
        corrected,
        mut feed,
        waiter,
        mut ready,
    } = Ports::open(cfg, services)?;
    let mut intervals = Intervals::start(cfg)?;
    let mut checker = Checker::new(&coeffs);
    let mut tally = Tally::new(cfg);
    let mut liveness = role::Liveness::default();
    let mut compensator = CompensatorWatch::default();
    let mut next_publisher_count_ns = 0;
    let mut drain = signals::Drain::default();
    let mut gaps = crate::pipeline::paired::GapProbe::default();
    'outer: while drain.keep_going() {
        if signals::take_reload_request() {
            checker.reload(&cfg.coeffs);
        }
        let mut busy = false;
        while let Ok(Some(c)) = corrected.receive() {
            busy = true;
            let ended = tally.batch(
                c.payload(),
                clock::now_ns(),
                &mut intervals,
                &mut feed,
                &mut checker,
            );
            if ended && (cfg.exit_on_end || signals::stop_requested()) {
                break 'outer;
            }
        }
        let now = clock::now_ns();
        if tally.idle_for(now) > IDLE_DRAIN_NS {
            // No corrected stream: read the raw one ahead, to the end marker only when
            // no compensator will send the twins.
            feed.now_ns = now;
            busy |= feed.read_ahead(!compensator.alive(services, now));
        }
        intervals.rotate_if_due(now);
        if cfg.exit_on_end
            && feed.end.is_some()
            && tally.raw_end_overdue(&feed, compensator.alive(services, now), cfg.end_grace, now)
        {
            break; // the compensator died before the end: accounted from the raw marker
        }
        if now >= next_publisher_count_ns {
            next_publisher_count_ns = now + role::LIVENESS_PERIOD_NS;
            let (raw, corrected) = publishers_alive(services);
            tally.note_publishers(raw, corrected);
        }
        if cfg.exit_on_end
            && tally.open()
            && tally.idle_for(now) > cfg.end_grace.as_nanos() as u64
            && liveness.at_most(services, now, 0, |s| {
                s.corrected_publishers() + s.raw_publishers()
            })
        {
            // Compensator and publisher both dead (SIGKILL): no marker will come.
            tracing::warn!("the compensator and the publisher died without an end marker");
            tally.end_without_marker();
            break;
        }
        if !busy {
            ready.poll(services, || {
                feed.connect() && corrected.update_connections().is_ok()
            });
            gaps.idle_if(cfg.wait == WaitMode::Spin && tally.open());
            waiter.idle();
        } else {
            gaps.busy();
        }
    }
    // Once more at the end: a second publisher of a short stream lives past it.
    let (raw, corrected) = publishers_alive(services);
    tally.note_publishers(raw, corrected);
    let summary = tally.finish(&mut feed, &checker);
    drop(feed);
    let mut summary = intervals.finish(summary)?;
    summary.idle_gaps = (cfg.wait == WaitMode::Spin).then(|| gaps.counts().clone());
    Ok(summary)
}

/// The monitor's ports on the instance.
struct Ports {
    corrected: crate::pipeline::service::CorrectedSubscriberPort,
    /// The raw subscription (when verifying), held until the twins come.
    feed: RawFeed,
    waiter: Waiter,
    ready: ReadySignal,
}

impl Ports {
    /// Subscribe, corrected first: when the publisher sees the raw subscription, both
    /// exist. Says once when no compensator publishes yet.
    fn open(
        cfg: &MonitorConfig,
        services: &crate::pipeline::service::Services,
    ) -> Result<Self, SetupError> {
        let corrected = services.corrected_subscriber()?;
        let raw = match cfg.verify_every {
            0 => None,
            _ => Some(services.raw_subscriber()?),
        };
        let waiter = Waiter::new(cfg.wait, || services.corrected_listener())?;
        let ready = ReadySignal::new(services, "monitor", true)?;
        if services.corrected_publishers() == 0 {
            tracing::info!(
                "waiting for the corrected stream on {}",
                crate::wire::corrected_service_name(&cfg.instance)
            );
        }
        Ok(Self {
            corrected,
            feed: RawFeed::new(raw),
            waiter,
            ready,
        })
    }
}

/// Raw and corrected publishers alive: counted cheaply, and when one service has more
/// than one, counted again after dead nodes are cleaned up (a killed role not yet
/// cleaned up is not a second publisher).
fn publishers_alive(services: &crate::pipeline::service::Services) -> (usize, usize) {
    let count = || (services.raw_publishers(), services.corrected_publishers());
    let (raw, corrected) = count();
    if raw <= 1 && corrected <= 1 {
        return (raw, corrected);
    }
    services.node().try_cleanup_dead_nodes();
    count()
}

/// Whether a compensator (a corrected publisher) is alive on the instance, looked at
/// once per [`role::LIVENESS_PERIOD_NS`] with iceoryx2's dead-node clean-up first (a
/// SIGKILLed compensator's port is otherwise still listed), and only when the
/// corrected stream is silent (never on the hot path).
#[derive(Debug)]
struct CompensatorWatch {
    next_ns: u64,
    alive: bool,
}

impl Default for CompensatorWatch {
    fn default() -> Self {
        // Until first looked at: alive, so nothing is released or ended early.
        Self {
            next_ns: 0,
            alive: true,
        }
    }
}

impl CompensatorWatch {
    fn alive(&mut self, services: &crate::pipeline::service::Services, now_ns: u64) -> bool {
        if now_ns >= self.next_ns {
            self.next_ns = now_ns.saturating_add(role::LIVENESS_PERIOD_NS);
            services.node().try_cleanup_dead_nodes();
            self.alive = services.corrected_publishers() > 0;
        }
        self.alive
    }
}
