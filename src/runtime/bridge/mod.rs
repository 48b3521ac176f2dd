//! `mimu bridge` (cargo feature `bridge`): an instance's iceoryx2 streams carried
//! between hosts over Zenoh, so that a monitor, a client or a recorder on another host
//! works as it does next to the compensator.
//!
//! ```text
//! host A: publish ─raw─▶ compensate ─corrected─▶ bridge --export ══ Zenoh (TCP/TLS) ══▶
//! host B: ══▶ bridge --import ─corrected(+raw)─▶ monitor / clients / record
//! ```
//!
//! - Key expressions: `mimu/<instance>/corrected` and `mimu/<instance>/raw`
//!   ([`key_expr`]), the iceoryx2 service names.
//! - Payload: one Zenoh message per batch, the batch **packed**: the
//!   bytes of the iceoryx2 sample (`mimu::CorrectedBatch/2`, `mimu::RawBatch/2`) in
//!   their documented layout with every array cut to its first `count` elements
//!   (`temp_c` only with `FLAG_TEMPERATURE`): plain slices, never converted, split or
//!   merged. A corrected batch of 1 is 161 B, a raw one 96 B (100 with temperature);
//!   a full 1024-sample batch is the whole batch (33 920 B, 36 928 B with temperature);
//!   an end marker is its header alone (128 B, 64 B).
//! - Export ([`export()`]): subscribes to the local streams (ports named `bridge (pid N)`,
//!   so what its queue misses is counted by the local publisher against it), checks
//!   each header with the receivers' sequence accounting and puts it with
//!   congestion control `Block` (the drop point stays in iceoryx2's queue, where it is
//!   attributed and counted).
//! - Import ([`import()`]): the network is hostile-input territory. Every message is
//!   checked (key, a whole header, the header, the length its `count` makes,
//!   sequence) before it is published on the local instance (scattered into a
//!   loaned sample, the elements past `count` zeroed); a refused one is counted and
//!   never published.
//! - The probe ([`ProbeSendConfig`], [`ProbeReceiveConfig`]): the same packed bytes at
//!   the same rate over plain Zenoh, for the benchmark's baseline.

// The bridge's parts, named at this module's root; `payload` and `probe` stay
// reachable for the tests and the bench.
mod endpoint;
mod export;
mod import;
#[doc(hidden)]
pub mod payload;
#[doc(hidden)]
pub mod probe;
mod role;
mod summary;

pub use endpoint::{Mode, ZenohOptions};
pub use export::{export, ExportConfig};
pub use import::{import, ImportConfig};
pub use probe::{ProbeReceiveConfig, ProbeSendConfig, ProbeSummary};
pub use summary::{BridgeSummary, StreamSummary};

use crate::pipeline::SetupError;
use crate::wire::{CorrectedBatch, RawBatch};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// One of an instance's two streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StreamKind {
    /// `mimu/<instance>/corrected`, [`CorrectedBatch`].
    Corrected,
    /// `mimu/<instance>/raw`, [`RawBatch`].
    Raw,
}

impl StreamKind {
    /// Both, corrected first.
    pub const ALL: [StreamKind; 2] = [StreamKind::Corrected, StreamKind::Raw];

    /// `corrected` or `raw`: the last part of the key expression and service name.
    pub fn as_str(self) -> &'static str {
        match self {
            StreamKind::Corrected => "corrected",
            StreamKind::Raw => "raw",
        }
    }

    /// Bytes of the whole batch type (of a message of a full batch; a message of
    /// fewer samples is packed, `payload::packed_len`).
    pub fn batch_bytes(self) -> usize {
        match self {
            StreamKind::Corrected => std::mem::size_of::<CorrectedBatch>(),
            StreamKind::Raw => std::mem::size_of::<RawBatch>(),
        }
    }

    /// The payload's iceoryx2 type name (`mimu::CorrectedBatch/2`, `mimu::RawBatch/2`).
    pub fn type_name(self) -> &'static str {
        match self {
            StreamKind::Corrected => "mimu::CorrectedBatch/2",
            StreamKind::Raw => "mimu::RawBatch/2",
        }
    }
}

impl fmt::Display for StreamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown stream name.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown stream `{name}` (expected corrected or raw)")]
pub struct ParseStreamError {
    /// The name given.
    name: String,
}

impl FromStr for StreamKind {
    type Err = ParseStreamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "corrected" => Ok(StreamKind::Corrected),
            "raw" => Ok(StreamKind::Raw),
            _ => Err(ParseStreamError {
                name: s.to_string(),
            }),
        }
    }
}

/// The Zenoh key expression of an instance's stream: `mimu/<instance>/<stream>`, the
/// same as its iceoryx2 service name.
pub fn key_expr(instance: &str, kind: StreamKind) -> String {
    format!("mimu/{instance}/{}", kind.as_str())
}

/// A setting of a bridge or a probe that an error names; the command line says
/// which of its flags sets it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// The local instance's name (`ExportConfig::instance`, `ImportConfig::instance`).
    Instance,
    /// The exporting host's instance name (`ImportConfig::remote_instance`).
    RemoteInstance,
    /// An endpoint to listen on (`ZenohOptions::listen`).
    Listen,
    /// An endpoint to connect to (`ZenohOptions::connect`).
    Connect,
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Setting::Instance => "the instance name",
            Setting::RemoteInstance => "the remote instance name",
            Setting::Listen => "the listen endpoint",
            Setting::Connect => "the connect endpoint",
        })
    }
}

/// Why a bridge could not run.
#[derive(Debug, Error)]
pub enum BridgeError {
    /// An instance name that is not valid.
    #[error("{setting} {name:?}: {source}")]
    InvalidInstance {
        /// Which name: [`Setting::Instance`] or [`Setting::RemoteInstance`].
        setting: Setting,
        /// The name.
        name: String,
        /// Why it is not valid.
        source: crate::wire::InstanceNameError,
    },
    /// No stream to bridge.
    #[error("the {direction} needs a stream: corrected, raw or corrected,raw")]
    NoStreams {
        /// `export` or `import`.
        direction: String,
    },
    /// An endpoint Zenoh does not parse.
    #[error(
        "{setting} {value:?} is not a Zenoh endpoint ({detail}); give PROTOCOL/ADDRESS:PORT, \
         e.g. tcp/192.168.1.20:7447 or tls/host.lab:7447"
    )]
    NotAnEndpoint {
        /// Which endpoint: [`Setting::Listen`] or [`Setting::Connect`].
        setting: Setting,
        /// The endpoint.
        value: String,
        /// Zenoh's message.
        detail: String,
    },
    /// An endpoint of a protocol this build has not.
    #[error(
        "{setting} {value:?}: protocol {protocol:?} is not built into this mimu (tcp and tls \
         are)"
    )]
    ProtocolNotBuilt {
        /// Which endpoint: [`Setting::Listen`] or [`Setting::Connect`].
        setting: Setting,
        /// The endpoint.
        value: String,
        /// Its protocol.
        protocol: String,
    },
    /// A Zenoh configuration key refused its value.
    #[error(
        "Zenoh configuration key {key}{}: {detail}",
        value.as_ref().map_or(String::new(), |v| format!(" = {v}"))
    )]
    ZenohKey {
        /// The key.
        key: String,
        /// The value set (`None`: not named in the message).
        value: Option<String>,
        /// Zenoh's message.
        detail: String,
    },
    /// An endpoint list that could not be written as JSON.
    #[error(transparent)]
    EndpointList(#[from] serde_json::Error),
    /// Client mode with neither an endpoint to connect to nor scouting.
    #[error(
        "client mode needs a router: give a connect endpoint, e.g. tcp/ROUTER:7447, or leave \
         scouting on to find one"
    )]
    ClientNeedsRouter,
    /// The local subscribers did not come in time.
    #[error("{0}, or for none")]
    NoSubscribers(#[source] crate::pipeline::role::NoSubscribers),
    /// The probe's batch size is outside what a batch holds.
    #[error(
        "the probe's batch {batch} outside 1 ..= {}",
        crate::wire::BATCH_CAPACITY
    )]
    BatchOutOfRange {
        /// The batch size asked for.
        batch: usize,
    },
    /// The probe's rate is neither 0 nor at least 1 Hz.
    #[error("the probe's rate {rate_hz} Hz must be 0 (unpaced) or at least 1")]
    RateOutOfRange {
        /// The rate asked for, Hz.
        rate_hz: f64,
    },
    /// The probe's pacing timer could not be made.
    #[error("the probe's timer: {0}")]
    Timer(#[source] std::io::Error),
    /// The Zenoh configuration file could not be read or has an invalid key.
    #[error("Zenoh configuration {path}: {detail}")]
    ZenohConfig {
        /// The file.
        path: String,
        /// Zenoh's message.
        detail: String,
    },
    /// A Zenoh call failed.
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's message.
        detail: String,
    },
    /// Pinning or iceoryx2.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// Another process publishes the stream on the local instance already.
    #[error(
        "another publisher already streams on {service} (a compensator, a publisher or \
         another bridge): the two streams would interleave; stop it, or import into \
         another instance"
    )]
    AlreadyPublishing {
        /// The service.
        service: String,
    },
    /// The probe's latency histogram could not be made.
    #[error("histogram: {0}")]
    Histogram(#[source] hdrhistogram::CreationError),
}

impl BridgeError {
    pub(crate) fn zenoh(what: impl Into<String>, e: impl fmt::Display) -> Self {
        BridgeError::Zenoh {
            what: what.into(),
            detail: e.to_string(),
        }
    }
}

/// The streams asked for, each once, corrected first (the order the exporter reads
/// them in: a raw batch before its corrected twin).
pub fn normalise_streams(streams: &[StreamKind]) -> Vec<StreamKind> {
    StreamKind::ALL
        .into_iter()
        .filter(|k| streams.contains(k))
        .collect()
}

/// The next message on a Zenoh subscriber for a receiver waiting in `wait` (the
/// importer and the probe receive alike): `Event` blocks up to 100 ms; `Spin` and
/// `Yield` poll and, with nothing there, spin or yield once. `Ok(None)`: nothing came.
pub(crate) fn receive_next(
    subscriber: &zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>,
    wait: crate::pipeline::wait::WaitMode,
    key: &str,
) -> Result<Option<zenoh::sample::Sample>, BridgeError> {
    use crate::pipeline::wait::WaitMode;
    let next = match wait {
        WaitMode::Event => subscriber.recv_timeout(std::time::Duration::from_millis(100)),
        WaitMode::Spin | WaitMode::Yield => subscriber.try_recv(),
    };
    let sample = next.map_err(|e| BridgeError::zenoh(format!("receive on {key}"), e))?;
    if sample.is_none() {
        match wait {
            WaitMode::Spin => std::hint::spin_loop(),
            WaitMode::Yield => crate::pipeline::clock::yield_now(),
            WaitMode::Event => {}
        }
    }
    Ok(sample)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_names_keys_and_sizes_are_as_documented() {
        assert_eq!(key_expr("lab", StreamKind::Corrected), "mimu/lab/corrected");
        assert_eq!(key_expr("lab", StreamKind::Raw), "mimu/lab/raw");
        assert_eq!(
            key_expr("lab", StreamKind::Raw),
            crate::wire::raw_service_name("lab")
        );
        assert_eq!(StreamKind::Corrected.batch_bytes(), 33_920);
        assert_eq!(StreamKind::Raw.batch_bytes(), 36_928);
        for k in StreamKind::ALL {
            assert_eq!(k.as_str().parse::<StreamKind>(), Ok(k));
        }
        assert!("both".parse::<StreamKind>().is_err());
        assert_eq!(
            normalise_streams(&[StreamKind::Raw, StreamKind::Corrected, StreamKind::Raw]),
            vec![StreamKind::Corrected, StreamKind::Raw]
        );
    }

    #[test]
    fn configuration_errors_name_the_option_the_value_and_the_cause() {
        let cause = crate::wire::validate_instance("a/b").unwrap_err();
        let e = BridgeError::InvalidInstance {
            setting: Setting::RemoteInstance,
            name: "a/b".into(),
            source: cause.clone(),
        };
        assert_eq!(
            e.to_string(),
            format!("the remote instance name \"a/b\": {cause}")
        );
        let key = |value: Option<&str>| BridgeError::ZenohKey {
            key: "mode".into(),
            value: value.map(str::to_string),
            detail: "no".into(),
        };
        assert_eq!(
            key(Some("\"x\"")).to_string(),
            "Zenoh configuration key mode = \"x\": no"
        );
        assert_eq!(key(None).to_string(), "Zenoh configuration key mode: no");
        assert_eq!(
            BridgeError::BatchOutOfRange { batch: 0 }.to_string(),
            "the probe's batch 0 outside 1 ..= 1024"
        );
        let e = "both".parse::<StreamKind>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown stream `both` (expected corrected or raw)"
        );
    }
}
