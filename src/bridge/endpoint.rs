//! Where a bridge meets its other end: the Zenoh session's mode, endpoints, scouting
//! and (through Zenoh's own configuration file) TLS and authentication.
//!
//! Flags override the file: `--mode`, `--listen`, `--connect` and `--no-scouting`
//! replace the file's `mode`, `listen/endpoints`, `connect/endpoints` and
//! `scouting/multicast/enabled` when given; everything else (TLS certificates under
//! `transport/link/tls`, user and password under `transport/auth/usrpwd`, lease,
//! buffer sizes) comes from the file or Zenoh's defaults.

use super::BridgeError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::str::FromStr;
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
}

/// Check one endpoint as Zenoh parses it; the error names the flag and the value.
pub fn check_endpoint(flag: &str, s: &str) -> Result<(), BridgeError> {
    let e = EndPoint::from_str(s).map_err(|e| {
        BridgeError::Config(format!(
            "{flag} {s:?} is not a Zenoh endpoint ({e}); give PROTOCOL/ADDRESS:PORT, e.g. \
             tcp/192.168.1.20:7447 or tls/host.lab:7447"
        ))
    })?;
    let proto = e.protocol();
    if !matches!(proto.as_str(), "tcp" | "tls") {
        return Err(BridgeError::Config(format!(
            "{flag} {s:?}: protocol {:?} is not built into this mimu (tcp and tls are)",
            proto.as_str()
        )));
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
            config.insert_json5(key, &value).map_err(|e| {
                BridgeError::Config(format!("Zenoh configuration key {key} = {value}: {e}"))
            })
        };
        if let Some(mode) = self
            .mode
            .or(self.config_file.is_none().then_some(Mode::Peer))
        {
            set(&mut config, "mode", format!("{:?}", mode.as_str()))?;
        }
        for (flag, list, key) in [
            ("--listen", &self.listen, "listen/endpoints"),
            ("--connect", &self.connect, "connect/endpoints"),
        ] {
            for e in list {
                check_endpoint(flag, e)?;
            }
            if !list.is_empty() {
                let json =
                    serde_json::to_string(list).map_err(|e| BridgeError::Config(e.to_string()))?;
                set(&mut config, key, json)?;
            }
        }
        if self.no_scouting {
            set(&mut config, "scouting/multicast/enabled", "false".into())?;
        }
        if self.mode == Some(Mode::Client) && self.connect.is_empty() && self.no_scouting {
            let has_file_endpoints = config
                .get_json("connect/endpoints")
                .map(|j| j.trim() != "[]" && !j.trim().is_empty())
                .unwrap_or(false);
            if !has_file_endpoints {
                return Err(BridgeError::Config(
                    "--mode client needs a router: give --connect tcp/ROUTER:7447 (or leave \
                     scouting on to find one)"
                        .into(),
                ));
            }
        }
        Ok(config)
    }

    /// Open the session.
    pub fn open(&self) -> Result<zenoh::Session, BridgeError> {
        let config = self.config()?;
        zenoh::open(config).wait().map_err(|e| {
            BridgeError::zenoh(
                "open the session",
                format!(
                    "{e} (check --listen/--connect: an address of this host to listen on, \
                     the other host's address to connect to; in client mode a reachable router)"
                ),
            )
        })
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
        parts.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_naming_the_flag() {
        assert!(check_endpoint("--listen", "tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint("--connect", "tls/host.lab:7447").is_ok());
        let e = check_endpoint("--connect", "127.0.0.1:7447")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--connect") && e.contains("127.0.0.1:7447"),
            "{e}"
        );
        let e = check_endpoint("--listen", "quic/127.0.0.1:7447")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quic"), "{e}");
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
        assert!(lonely
            .config()
            .unwrap_err()
            .to_string()
            .contains("--connect"));
    }
}
