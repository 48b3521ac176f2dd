//! The command-line flags behind the settings a library error names. The library
//! words its errors by the setting ("use another instance name"), since a caller of
//! the library sets fields, not flags; `main` adds the flag that sets it on this
//! command line, so the user reads what to type. Only the library's typed errors are
//! matched: a variant that names a setting maps to the flag of that setting.

use mimu::estimate::warm_up::WarmUpError;
use mimu::pipeline::compensator::CompensateError;
use mimu::pipeline::publisher::PublishError;
use mimu::pipeline::run::RunError;
use mimu::pipeline::udp_ingest::UdpIngestError;
use mimu::pipeline::NoSubscribers;
use std::error::Error;

/// The flag of the instance name.
const INSTANCE: &str = "--instance";
/// The flag of the number of subscribers a publisher waits for.
const WAIT_SUBSCRIBERS: &str = "--wait-subscribers";

/// The flags that set the settings `e`'s own message names, as ` (--a, --b)` to
/// follow that message; empty when it names none.
pub fn hint(e: &(dyn Error + 'static)) -> String {
    let flags = flags_of(e);
    if flags.is_empty() {
        String::new()
    } else {
        format!(" ({})", flags.join(", "))
    }
}

/// The flags of the settings `e` names, in the order its message names them.
fn flags_of(e: &(dyn Error + 'static)) -> &'static [&'static str] {
    if let Some(e) = e.downcast_ref::<PublishError>() {
        return publisher(e);
    }
    if let Some(e) = e.downcast_ref::<UdpIngestError>() {
        return match e {
            UdpIngestError::AlreadyPublishing { .. } => &[INSTANCE],
            UdpIngestError::NoSubscribers(_) => &[INSTANCE, WAIT_SUBSCRIBERS],
            _ => &[],
        };
    }
    if let Some(mimu::workflow::WorkflowError::TruthDegree { .. }) = e.downcast_ref() {
        return &["--truth-degree"];
    }
    match e.downcast_ref::<RunError>() {
        Some(RunError::TooShort { .. }) => return &["--duration"],
        Some(RunError::Instance(_)) => return &[INSTANCE],
        Some(RunError::Publisher(p)) => return publisher(p),
        _ => {}
    }
    if let Some(CompensateError::AlreadyRunning { .. }) = e.downcast_ref() {
        return &[INSTANCE];
    }
    if e.downcast_ref::<NoSubscribers>().is_some() {
        return &[INSTANCE, WAIT_SUBSCRIBERS];
    }
    if let Some(WarmUpError::Singular { .. } | WarmUpError::TooFewBins { .. }) = e.downcast_ref() {
        return &["--thermal-degree"];
    }
    bridge::flags_of(e)
}

/// The flags of `mimu publish` behind a [`PublishError`].
fn publisher(e: &PublishError) -> &'static [&'static str] {
    match e {
        PublishError::AlreadyPublishing { .. } => &[INSTANCE],
        PublishError::NoSubscribers(_) => &[INSTANCE, WAIT_SUBSCRIBERS],
        PublishError::RateOnRawLog { .. } => &["--speed"],
        PublishError::SpeedWithoutLog { .. } => &["--rate-hz"],
        _ => &[],
    }
}

/// The flags of `mimu bridge` (and its probe) behind a bridge error.
#[cfg(feature = "bridge")]
mod bridge {
    use super::{INSTANCE, WAIT_SUBSCRIBERS};
    use mimu::bridge::{BridgeError, Setting};
    use std::error::Error;

    pub fn flags_of(e: &(dyn Error + 'static)) -> &'static [&'static str] {
        let Some(e) = e.downcast_ref::<BridgeError>() else {
            return &[];
        };
        match e {
            BridgeError::InvalidInstance { setting, .. }
            | BridgeError::NotAnEndpoint { setting, .. }
            | BridgeError::ProtocolNotBuilt { setting, .. } => setting_flag(*setting),
            BridgeError::NoStreams { direction } if direction == "import" => &["--import"],
            BridgeError::NoStreams { .. } => &["--export"],
            BridgeError::ClientNeedsRouter => &["--connect"],
            BridgeError::NoSubscribers(_) => &[INSTANCE, WAIT_SUBSCRIBERS],
            BridgeError::BatchOutOfRange { .. } => &["--batch"],
            BridgeError::RateOutOfRange { .. } => &["--rate-hz"],
            BridgeError::AlreadyPublishing { .. } => &[INSTANCE],
            _ => &[],
        }
    }

    /// The flag of a setting of the bridge.
    fn setting_flag(s: Setting) -> &'static [&'static str] {
        match s {
            Setting::Instance => &[INSTANCE],
            Setting::RemoteInstance => &["--remote-instance"],
            Setting::Listen => &["--listen"],
            Setting::Connect => &["--connect"],
        }
    }
}

/// Without the bridge there are no bridge errors.
#[cfg(not(feature = "bridge"))]
mod bridge {
    use std::error::Error;

    pub fn flags_of(_e: &(dyn Error + 'static)) -> &'static [&'static str] {
        &[]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_naming_the_instance_gets_its_flag_and_others_none() {
        let e = PublishError::AlreadyPublishing {
            service: "mimu/a/raw".into(),
        };
        assert_eq!(hint(&e), " (--instance)");
        let e = NoSubscribers {
            waiting_for: "1 raw subscriber (0 present)".into(),
            waited_s: 1.0,
        };
        assert_eq!(hint(&e), " (--instance, --wait-subscribers)");
        assert_eq!(hint(&PublishError::Batch { batch: 0 }), "");
        let e = WarmUpError::Singular {
            channel: "gx",
            degree: 3,
        };
        assert_eq!(hint(&e), " (--thermal-degree)");
        assert_eq!(hint(&std::io::Error::other("x")), "");
    }

    #[test]
    fn a_run_too_short_names_the_duration_and_a_bad_degree_its_flag() {
        let e = RunError::TooShort {
            duration_s: 3.0,
            chains: 5,
            methods: 4,
            baseline: true,
            least_s: 4.3,
        };
        assert_eq!(
            format!("{e}{}", hint(&e)),
            "the run's duration 3.0 s is too short for 5 chains (4 methods and the relay \
             baseline): give at least 4.3 s (--duration)"
        );
        let e = RunError::Publisher(Box::new(PublishError::AlreadyPublishing {
            service: "mimu/a/raw".into(),
        }));
        assert_eq!(hint(&e), " (--instance)");
        let e = mimu::workflow::WorkflowError::TruthDegree { degree: 4 };
        assert_eq!(hint(&e), " (--truth-degree)");
        assert_eq!(hint(&RunError::NoMethod), "");
    }

    #[cfg(feature = "bridge")]
    #[test]
    fn a_bridge_error_naming_a_setting_gets_the_flag_of_that_setting() {
        use mimu::bridge::{BridgeError, Setting};
        let e = BridgeError::InvalidInstance {
            setting: Setting::RemoteInstance,
            name: "a/b".into(),
            source: mimu::wire::validate_instance("a/b").unwrap_err(),
        };
        assert_eq!(hint(&e), " (--remote-instance)");
        let e = BridgeError::NoStreams {
            direction: "import".into(),
        };
        assert_eq!(hint(&e), " (--import)");
        assert_eq!(hint(&BridgeError::ClientNeedsRouter), " (--connect)");
    }
}
