//! What the bridge's two roles share, as [`crate::pipeline::role`] does for the
//! pipeline's: the configuration checked before anything is created, the report's
//! header once the Zenoh session is open, and the report's streams at the end. Each
//! role is then open → wait → rounds → finish, like the pipeline roles.

use super::endpoint::ZenohOptions;
use super::summary::{BridgeSummary, StreamSummary};
use super::{normalise_streams, BridgeError, Setting, StreamKind};
use crate::pipeline::signals;
use crate::pipeline::stream_check::StreamCheck;
use crate::wire;

/// The instance names a role works on, checked, and its streams, each once,
/// corrected first.
pub(crate) struct Checked {
    /// The instance in the key expressions (the remote one for an importer).
    pub remote: String,
    /// The streams asked for ([`normalise_streams`]).
    pub streams: Vec<StreamKind>,
}

/// Check `instance` (and `remote`, `None`: the same) and that `streams` names at least
/// one stream; `direction` (`export`, `import`) names the flag in the refusal.
pub(crate) fn check(
    instance: &str,
    remote: Option<&str>,
    streams: &[StreamKind],
    direction: &str,
) -> Result<Checked, BridgeError> {
    wire::validate_instance(instance).map_err(|source| BridgeError::InvalidInstance {
        setting: Setting::Instance,
        name: instance.to_string(),
        source,
    })?;
    let remote = remote.unwrap_or(instance).to_string();
    if remote != instance {
        wire::validate_instance(&remote).map_err(|source| BridgeError::InvalidInstance {
            setting: Setting::RemoteInstance,
            name: remote.clone(),
            source,
        })?;
    }
    let streams = normalise_streams(streams);
    if streams.is_empty() {
        return Err(BridgeError::NoStreams {
            direction: direction.to_string(),
        });
    }
    Ok(Checked { remote, streams })
}

/// The report's header for a role whose session is open.
pub(crate) fn summary_header(
    direction: &str,
    instance: &str,
    remote: &str,
    zenoh: &ZenohOptions,
    session: &zenoh::Session,
    core: Option<usize>,
) -> BridgeSummary {
    BridgeSummary {
        direction: direction.into(),
        instance: instance.into(),
        remote_instance: remote.into(),
        zenoh: zenoh.describe(),
        zenoh_id: session.zid().to_string(),
        congestion_control: "block".into(),
        core,
        ..Default::default()
    }
}

/// A stream's report with its accounting.
pub(crate) fn closed(mut s: StreamSummary, check: &StreamCheck) -> StreamSummary {
    s.accounting = check.counts().clone();
    s
}

/// The report at the end: the streams' reports and whether a stop request ended it.
pub(crate) fn finish(
    mut summary: BridgeSummary,
    streams: impl IntoIterator<Item = StreamSummary>,
) -> BridgeSummary {
    summary.stopped_by_signal = signals::stop_requested();
    summary.streams = streams.into_iter().collect();
    summary
}

/// Names for a log line: `a and b`.
pub(crate) fn joined<'a>(names: impl Iterator<Item = &'a str>) -> String {
    names.collect::<Vec<_>>().join(" and ")
}

/// A publisher on `key` as every bridge sender declares it: congestion control
/// `Block` (the drop point stays in iceoryx2's queue, where it is counted), batched.
pub(crate) fn block_publisher(
    session: &zenoh::Session,
    key: &str,
) -> Result<zenoh::pubsub::Publisher<'static>, BridgeError> {
    use zenoh::Wait;
    session
        .declare_publisher(key.to_string())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(false)
        .wait()
        .map_err(|e| BridgeError::zenoh(format!("declare a publisher on {key}"), e))
}
