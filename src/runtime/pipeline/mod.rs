//! The real-time pipeline: three processes over iceoryx2 shared memory.
//!
//! ```text
//! publisher ──raw──▶ compensator ──corrected──▶ monitor
//!     └────────────────────raw───────────────────▲ (for the f64 reference)
//! ```
//!
//! Each role is one call that reads like iceoryx2's own examples — open, loop (loan →
//! fill → send, or receive → account), finish: [`publish`] (the raw stream, from a
//! [`Source`] at a [`Pacing`]), [`compensate`] (raw → corrected with the coefficients
//! of a [`CoeffsSource`], reloadable), [`monitor`] (the corrected stream against the
//! f64 reference) and [`ingest`] (a live UDP sensor as the raw publisher); beside them
//! [`recorder`] (`mimu record`: the corrected stream into an MCAP file) and
//! [`udp_send`] (`mimu send-udp`: a paced stand-in for a sensor board). Each takes
//! its config, waits as its [`WaitMode`] says, and returns its final report
//! ([`PublisherSummary`], [`CompensatorSummary`], [`MonitorSummary`],
//! [`UdpIngestSummary`]) with its typed [`Fault`]s. Around them: [`service`] (the
//! instance's iceoryx2 services and ports), [`run`] (`mimu run`: child processes, one
//! chain per method) and [`report`] (the run report of docs/formats.md §4 and its
//! table). The wire types are in [`crate::wire`]; a user's own process feeds or reads
//! the pipeline through [`crate::client`].
//!
//! Every role's configuration derives serde: `mimu run` starts each child with its
//! config as JSON on stdin ([`RoleJob`]), the same struct the command line fills.

// The folders: the roles (processes and what they run), the transport between them
// (iceoryx2 services, waiting, pacing, the sequence accounting) and the reports (each
// role's summary, its typed faults, the run report, the histograms); `run/`
// orchestrates them. The folders are not modules of the API: their modules are
// named at this module's root.
mod reports;
mod roles;
mod transport;

pub use reports::report;
pub mod run;
pub use transport::service;

// The roles' parts, named at this module's root (the re-exports below); public but
// hidden because the `mimu` binary and the integration tests reach their constants
// and helpers.
#[doc(hidden)]
pub use reports::{fault, histograms, summary};
pub(crate) use roles::role;
#[doc(hidden)]
pub use roles::{coeffs_source, compensator, monitor, paired, publisher, ready, recorder};
#[doc(hidden)]
pub use roles::{source, udp_ingest, udp_send};
#[doc(hidden)]
pub use transport::{clock, delivery, ipc_root, memory, pacing, signals, stream_check, wait};

pub use coeffs_source::{CoeffsSource, CoeffsSourceError};
pub use compensator::{compensate, CompensateError, CompensatorConfig};
pub use delivery::SubscriberDelivery;
pub use fault::{
    BridgeFault, DeliveryFault, Fault, Reader, SequenceFault, StreamFault, UdpFault, ValueFault,
};
pub use histograms::Percentiles;
pub use memory::MemoryTrace;
pub use monitor::{monitor, MonitorConfig, MonitorError};
pub use pacing::{Pacing, ParsePacingError};
pub use paired::{GapCounts, PairedTimes};
pub use publisher::{publish, PublishError, PublisherConfig, Source};
pub use role::{NoSubscribers, SetupError, LINGER};
pub use source::{RawUnits, SampleTable, SourceError, TemperatureRamp};
pub use stream_check::{StreamCounts, StreamFaultCounts};
pub use summary::{
    CoeffsSpan, CompensatorSummary, MaxAbsError, MonitorSummary, PublisherSummary, StatusCounts,
    StreamFaults, SummaryError, UnverifiedCounts,
};
pub use udp_ingest::{ingest, UdpIngestConfig, UdpIngestError, UdpIngestSummary};
pub use wait::{ParseWaitModeError, WaitMode};

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What a role process is asked to do: its configuration, and where its final report
/// goes. `mimu publish|compensate|monitor --config FILE` (or `-` for stdin) reads it
/// as JSON; `mimu run` writes it for each child.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoleJob<C> {
    /// The role's configuration.
    pub config: C,
    /// Write the final report as JSON here.
    pub summary: Option<PathBuf>,
    /// Print no report on stdout.
    pub quiet: bool,
    /// Exit 0 even when samples were lost or mismatched (the orchestrator reads the
    /// summary and decides itself).
    #[serde(default)]
    pub allow_loss: bool,
}

/// Serde of a [`crate::kernel::Method`] by its command-line name (`direct`, …).
pub(crate) mod method_name {
    use crate::kernel::Method;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(m: &Method, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(m.as_str())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(D::Error::custom)
    }
}
