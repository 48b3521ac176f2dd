//! The real-time pipeline: three processes over iceoryx2 shared memory.
//!
//! ```text
//! publisher ──raw──▶ compensator ──corrected──▶ monitor
//!     └────────────────────raw───────────────────▲ (for the f64 reference)
//! ```
//!
//! Each role is one function that reads like iceoryx2's own examples — open, loop
//! (loan → fill → send, or receive → account), finish — over a shared skeleton:
//! [`role`] (pinning, the services, end-of-stream delivery, linger), [`wait`] (how a
//! receiver idles: spin, yield or event), [`pacing`] (how the publisher keeps its
//! rate), [`service`] (iceoryx2 set-up), [`clock`] (timestamps, sleeps, pinning),
//! [`signals`] (Ctrl-C), [`source`] (what is streamed), [`coeffs_source`] (where the
//! coefficients come from). The roles: [`publisher`], [`compensator`], [`monitor`],
//! [`recorder`] (`mimu record`: the corrected stream into an MCAP file) and
//! [`udp_send`] (`mimu send-udp`: a paced stand-in for a sensor board).
//! Around them: [`histograms`] (hdrhistogram and interval logs), [`summary`] (each
//! role's final report), [`run`] (child processes, one chain per method) and
//! [`report`] (the run report of docs/formats.md §4 and its table). The wire types are in
//! [`crate::wire`].
//!
//! Every role's configuration derives serde: `mimu run` starts each child with its
//! config as JSON on stdin ([`RoleJob`]), the same struct the command line fills.

pub mod clock;
pub mod coeffs_source;
pub mod compensator;
pub mod delivery;
pub mod fault;
pub mod histograms;
pub mod ipc_root;
pub mod memory;
pub mod monitor;
pub mod pacing;
pub mod paired;
pub mod publisher;
pub mod ready;
pub mod recorder;
pub mod report;
pub(crate) mod role;
pub mod run;
pub mod service;
pub mod signals;
pub mod source;
pub mod stream_check;
pub mod summary;
pub mod udp_ingest;
pub mod udp_send;
pub mod wait;

pub use pacing::Pacing;
pub use role::{NoSubscribers, SetupError, LINGER};
pub use wait::WaitMode;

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
