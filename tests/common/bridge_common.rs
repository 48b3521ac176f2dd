//! What the `mimu bridge` tests on the loopback interface share (beside
//! `pipeline_common`): a free port, the exporter and importer of a chain across the
//! link, the bridges' JSON reports and their streams.

#![allow(dead_code)]

use crate::pipeline_common::Kid;
use serde_json::Value;
use std::path::Path;

/// A TCP port free on the loopback interface now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A JSON report written by a role or a bridge (`--report`).
pub fn read_json(path: &Path) -> Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The entry of stream `name` (`corrected`, `raw`) in a bridge's report.
pub fn stream<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["streams"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["stream"] == name)
        .unwrap_or_else(|| panic!("no stream {name} in {report}"))
}

/// `mimu bridge` exporting `streams` (`corrected`, `raw`, or both joined by a comma) of
/// instance `a`, listening on `endpoint` without scouting; `extra` arguments after
/// (`--report`, `--zenoh-config`, a further `--export`).
pub fn spawn_exporter(d: &Path, a: &str, streams: &str, endpoint: &str, extra: &[&str]) -> Kid {
    let mut args = vec![
        "bridge",
        "--instance",
        a,
        "--export",
        streams,
        "--listen",
        endpoint,
        "--no-scouting",
    ];
    args.extend_from_slice(extra);
    Kid::spawn(d, "exporter", &args)
}

/// `mimu bridge` importing `streams` of the remote instance `a` into instance `b`,
/// connecting to `endpoint` without scouting; `extra` arguments after
/// (`--report`, `--zenoh-config`, `--wait-subscribers`, `--connect-timeout`).
pub fn spawn_importer(
    d: &Path,
    a: &str,
    b: &str,
    streams: &str,
    endpoint: &str,
    extra: &[&str],
) -> Kid {
    let mut args = vec![
        "bridge",
        "--instance",
        b,
        "--remote-instance",
        a,
        "--import",
        streams,
        "--connect",
        endpoint,
        "--no-scouting",
    ];
    args.extend_from_slice(extra);
    Kid::spawn(d, "importer", &args)
}
