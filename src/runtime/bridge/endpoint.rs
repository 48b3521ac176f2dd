//! Where a bridge meets its other end: the Zenoh session's mode, endpoints, scouting
//! and (through Zenoh's own configuration file) TLS and authentication.
//!
//! Flags override the file: `--mode`, `--listen`, `--connect` and `--no-scouting`
//! replace the file's `mode`, `listen/endpoints`, `connect/endpoints` and
//! `scouting/multicast/enabled` when given; everything else (TLS certificates under
//! `transport/link/tls`, user and password under `transport/auth/usrpwd`, lease,
//! buffer sizes) comes from the file or Zenoh's defaults.

use super::{BridgeError, Setting};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;
use zenoh::config::EndPoint;
use zenoh::Wait;

/// The Zenoh session's role on the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Peer to peer: finds the other end by multicast scouting (on a LAN) or by
    /// `--connect`/`--listen`.
    Peer,
    /// Client of a Zenoh router (`--connect tcp/ROUTER:7447`, or one found by scouting).
    Client,
}

impl Mode {
    /// `peer` or `client`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
        }
    }
}

impl FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "peer" => Ok(Mode::Peer),
            "client" => Ok(Mode::Client),
            _ => Err(format!("unknown mode `{s}` (expected peer or client)")),
        }
    }
}

/// How to open the Zenoh session.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohOptions {
    /// Peer or client (`None`: the configuration file's, else peer).
    pub mode: Option<Mode>,
    /// Endpoints to listen on (`tcp/ADDR:PORT`, `tls/ADDR:PORT`); empty: the file's or
    /// Zenoh's default.
    pub listen: Vec<String>,
    /// Endpoints to connect to (a peer, or the router in client mode).
    pub connect: Vec<String>,
    /// Turn multicast scouting off (on by default in Zenoh).
    pub no_scouting: bool,
    /// Zenoh's own JSON5 configuration file, read first.
    pub config_file: Option<PathBuf>,
    /// Give up opening the session when no `--connect` endpoint has accepted this end
    /// within this time (Zenoh's `connect/timeout_ms` with `connect/exit_on_failure`);
    /// zero: one attempt. `None`: retry for ever (the file's or Zenoh's default), so
    /// the two ends can start in any order.
    pub connect_timeout: Option<Duration>,
}

/// Where the TLS and usrpwd configuration is explained.
const SEE_TLS: &str = "docs/pipeline.md, \"TLS and authentication\"";

/// The configuration keys that name a file Zenoh reads when it opens the session
/// (TLS certificates and keys, the usrpwd dictionary): checked first, so a missing one
/// is refused naming the key rather than as a failed link.
const FILE_KEYS: [&str; 6] = [
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/connect_certificate",
    "transport/link/tls/connect_private_key",
    "transport/auth/usrpwd/dictionary_file",
];

/// Check one endpoint as Zenoh parses it; the error names the setting and the value.
pub fn check_endpoint(setting: Setting, s: &str) -> Result<(), BridgeError> {
    let e = EndPoint::from_str(s).map_err(|e| BridgeError::NotAnEndpoint {
        setting,
        value: s.to_string(),
        detail: e.to_string(),
    })?;
    let proto = e.protocol();
    if !matches!(proto.as_str(), "tcp" | "tls") {
        return Err(BridgeError::ProtocolNotBuilt {
            setting,
            value: s.to_string(),
            protocol: proto.as_str().to_string(),
        });
    }
    Ok(())
}

impl ZenohOptions {
    /// The Zenoh configuration: the file (if any), then the flags over it.
    pub fn config(&self) -> Result<zenoh::Config, BridgeError> {
        let mut config = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| BridgeError::ZenohConfig {
                path: path.display().to_string(),
                detail: format!(
                    "{e} (Zenoh's JSON5 configuration; see docs/pipeline.md, \"Across hosts\")"
                ),
            })?,
            None => zenoh::Config::default(),
        };
        let set = |config: &mut zenoh::Config, key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| BridgeError::ZenohKey {
                    key: key.to_string(),
                    detail: e.to_string(),
                    value: Some(value),
                })
        };
        if let Some(mode) = self
            .mode
            .or(self.config_file.is_none().then_some(Mode::Peer))
        {
            set(&mut config, "mode", format!("{:?}", mode.as_str()))?;
        }
        for (setting, list, key) in [
            (Setting::Listen, &self.listen, "listen/endpoints"),
            (Setting::Connect, &self.connect, "connect/endpoints"),
        ] {
            for e in list {
                check_endpoint(setting, e)?;
            }
            if !list.is_empty() {
                let json = serde_json::to_string(list)?;
                set(&mut config, key, json)?;
            }
        }
        if self.no_scouting {
            set(&mut config, "scouting/multicast/enabled", "false".into())?;
        }
        if let Some(t) = self.connect_timeout {
            set(&mut config, "connect/timeout_ms", t.as_millis().to_string())?;
            set(&mut config, "connect/exit_on_failure", "true".into())?;
        }
        self.check_files(&config)?;
        if self.mode == Some(Mode::Client) && self.connect.is_empty() && self.no_scouting {
            let has_file_endpoints = config
                .get_json("connect/endpoints")
                .map(|j| j.trim() != "[]" && !j.trim().is_empty())
                .unwrap_or(false);
            if !has_file_endpoints {
                return Err(BridgeError::ClientNeedsRouter);
            }
        }
        Ok(config)
    }

    /// Every file the configuration names (TLS, usrpwd) must be readable now; the
    /// error names the key and the file.
    fn check_files(&self, config: &zenoh::Config) -> Result<(), BridgeError> {
        let source = self
            .config_file
            .as_ref()
            .map_or("the Zenoh configuration".to_string(), |p| {
                p.display().to_string()
            });
        for key in FILE_KEYS {
            let Ok(json) = config.get_json(key) else {
                continue;
            };
            let Ok(Some(file)) = serde_json::from_str::<Option<String>>(&json) else {
                continue;
            };
            if let Err(e) = std::fs::File::open(Path::new(&file)) {
                return Err(BridgeError::ZenohConfig {
                    path: source,
                    detail: format!(
                        "{key} = {file:?} cannot be read ({e}); give the path of an existing \
                         file ({SEE_TLS})"
                    ),
                });
            }
        }
        Ok(())
    }

    /// Open the session.
    pub fn open(&self) -> Result<zenoh::Session, BridgeError> {
        let config = self.config()?;
        zenoh::open(config)
            .wait()
            .map_err(|e| self.explain(BridgeError::zenoh("open the session", e)))
    }

    /// What to check when the session did not open: added to Zenoh's message (which
    /// names the endpoint, not why the other end refused this one).
    pub fn explain(&self, e: BridgeError) -> BridgeError {
        let BridgeError::Zenoh { what, detail } = e else {
            return e;
        };
        if what != "open the session" || detail.contains(SEE_TLS) {
            return BridgeError::Zenoh { what, detail };
        }
        let waited = self.connect_timeout.map_or(String::new(), |t| {
            format!(
                "no --connect endpoint accepted this end within --connect-timeout {} s; ",
                t.as_secs_f64()
            )
        });
        BridgeError::Zenoh {
            what,
            detail: format!(
                "{detail} ({waited}check --listen/--connect: an address of this host to \
                 listen on, the other host's address to connect to, in client mode a \
                 reachable router; then what both ends present: with tls/ endpoints the \
                 listener's certificate must be signed by this end's root_ca_certificate \
                 and name the host connected to, with enable_mtls this end's \
                 connect_certificate must be signed by the CA the listener trusts, with \
                 usrpwd this end's user and password must be a line of the listener's \
                 dictionary_file (the listener logs why it refused; here \
                 RUST_LOG=warn,zenoh::net::runtime::orchestrator=debug shows each attempt's \
                 reason); see {SEE_TLS})"
            ),
        }
    }

    /// One line for the report: mode, endpoints, scouting, file.
    pub fn describe(&self) -> String {
        let mut parts = vec![format!(
            "mode {}",
            self.mode.map_or("peer (or the file's)", Mode::as_str)
        )];
        if !self.listen.is_empty() {
            parts.push(format!("listen {}", self.listen.join(",")));
        }
        if !self.connect.is_empty() {
            parts.push(format!("connect {}", self.connect.join(",")));
        }
        parts.push(format!(
            "multicast scouting {}",
            if self.no_scouting { "off" } else { "on" }
        ));
        if let Some(f) = &self.config_file {
            parts.push(format!("config {}", f.display()));
        }
        if let Some(t) = self.connect_timeout {
            parts.push(format!("connect timeout {} s", t.as_secs_f64()));
        }
        parts.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_naming_the_setting() {
        assert!(check_endpoint(Setting::Listen, "tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint(Setting::Connect, "tls/host.lab:7447").is_ok());
        let e = check_endpoint(Setting::Connect, "127.0.0.1:7447").unwrap_err();
        assert!(
            matches!(&e, BridgeError::NotAnEndpoint { setting: Setting::Connect, value, .. }
                if value == "127.0.0.1:7447"),
            "{e}"
        );
        assert!(
            e.to_string()
                .starts_with("the connect endpoint \"127.0.0.1:7447\" is not a Zenoh endpoint"),
            "{e}"
        );
        let e = check_endpoint(Setting::Listen, "quic/127.0.0.1:7447").unwrap_err();
        assert!(
            matches!(&e, BridgeError::ProtocolNotBuilt { setting: Setting::Listen, protocol, .. }
                if protocol == "quic"),
            "{e}"
        );
    }

    #[test]
    fn flags_go_over_the_defaults() {
        let o = ZenohOptions {
            mode: Some(Mode::Client),
            connect: vec!["tcp/10.0.0.1:7447".into()],
            no_scouting: true,
            ..Default::default()
        };
        let c = o.config().unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"client\"");
        assert!(c
            .get_json("connect/endpoints")
            .unwrap()
            .contains("10.0.0.1:7447"));
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        let lonely = ZenohOptions {
            mode: Some(Mode::Client),
            no_scouting: true,
            ..Default::default()
        };
        assert!(matches!(
            lonely.config(),
            Err(BridgeError::ClientNeedsRouter)
        ));
    }

    #[test]
    fn a_connect_timeout_makes_zenoh_give_up() {
        let o = ZenohOptions {
            connect: vec!["tls/127.0.0.1:7447".into()],
            connect_timeout: Some(Duration::from_millis(2500)),
            ..Default::default()
        };
        let c = o.config().unwrap();
        assert_eq!(c.get_json("connect/timeout_ms").unwrap(), "2500");
        assert_eq!(c.get_json("connect/exit_on_failure").unwrap(), "true");
        assert!(o.describe().contains("connect timeout 2.5 s"));
        let e = o
            .explain(BridgeError::zenoh("open the session", "Timeout!"))
            .to_string();
        assert!(
            e.contains("Timeout!") && e.contains("--connect-timeout 2.5 s"),
            "{e}"
        );
        // Once only, and other failures as they were.
        let twice = o.explain(o.explain(BridgeError::zenoh("open the session", "Timeout!")));
        assert_eq!(twice.to_string(), e);
        let other = BridgeError::zenoh("declare a subscriber on k", "x");
        assert_eq!(
            o.explain(other).to_string(),
            "zenoh: declare a subscriber on k: x"
        );
    }

    #[test]
    fn a_missing_file_is_refused_naming_its_key() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("zenoh.json5");
        let gone = dir.path().join("gone.key");
        std::fs::write(
            &file,
            format!("{{ transport: {{ link: {{ tls: {{ connect_private_key: {gone:?} }} }} }} }}"),
        )
        .unwrap();
        let o = ZenohOptions {
            config_file: Some(file.clone()),
            ..Default::default()
        };
        let e = o.config().unwrap_err().to_string();
        assert!(
            e.contains("transport/link/tls/connect_private_key")
                && e.contains(&gone.display().to_string())
                && e.contains(&file.display().to_string()),
            "{e}"
        );
        std::fs::write(&gone, "").unwrap();
        assert!(o.config().is_ok());
    }
}
