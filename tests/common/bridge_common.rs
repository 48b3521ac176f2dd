//! What the `mimu bridge` tests on the loopback interface share (beside
//! `pipeline_common`): a free port, the exporter and importer of a chain across the
//! link, the bridges' JSON reports and their streams.

#![allow(dead_code)]

use crate::pipeline_common::{instance, spawn_role, Cleanup, Kid};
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

/// Two instances of one chain across the bridge on this host: `a` (publisher,
/// compensator, exporter), `b` (importer, the far readers), a temporary directory for
/// the children's files and a free TCP endpoint on the loopback interface. Both
/// instances are tidied up when this is dropped, whatever the test did.
pub struct Across {
    /// The children's working directory and reports.
    pub dir: tempfile::TempDir,
    /// The sending instance.
    pub a: String,
    /// The receiving instance.
    pub b: String,
    /// `tcp/127.0.0.1:<free port>`.
    pub endpoint: String,
    _clean: (Cleanup, Cleanup),
}

impl Across {
    /// Instances `<tag>a` and `<tag>b` (unique per test process and call).
    pub fn new(tag: &str) -> Self {
        let (a, b) = (instance(&format!("{tag}a")), instance(&format!("{tag}b")));
        Self {
            dir: tempfile::tempdir().unwrap(),
            _clean: (Cleanup(a.clone()), Cleanup(b.clone())),
            a,
            b,
            endpoint: format!("tcp/127.0.0.1:{}", free_port()),
        }
    }

    /// The working directory.
    pub fn d(&self) -> &Path {
        self.dir.path()
    }

    /// File `name` in the working directory, as an argument.
    pub fn file(&self, name: &str) -> String {
        self.d().join(name).display().to_string()
    }

    /// The monitor on `b`, its summary in `monitor.json`; `extra` arguments after.
    pub fn far_monitor(&self, extra: &[&str]) -> Kid {
        far_monitor(self.d(), &self.b, extra)
    }
}

/// The monitor on instance `b`, its summary in `monitor.json` of `d`; `extra`
/// arguments after (`--verify-every 0` where the test kills a process mid-stream).
pub fn far_monitor(d: &Path, b: &str, extra: &[&str]) -> Kid {
    let summary = d.join("monitor.json").display().to_string();
    let mut args = vec!["--summary", summary.as_str()];
    args.extend_from_slice(extra);
    spawn_role(d, "monitor", "monitor", b, &args)
}

/// A chain across the bridge that must carry every sample: the far monitor on `b`,
/// the importer of corrected and raw, the exporter of `streams` on `a` (`exporter_extra`
/// after, e.g. a second `--export`), a compensator and a publisher of `samples` at
/// 3 kHz in batches of `batch`; each process must exit 0.
pub struct Crossing<'a> {
    /// The working directory, its instances and endpoint.
    pub across: &'a Across,
    /// The exporter's `--export` value.
    pub streams: &'a str,
    /// Further exporter arguments.
    pub exporter_extra: &'a [&'a str],
    /// Further importer arguments.
    pub importer_extra: &'a [&'a str],
    /// Samples published.
    pub samples: u64,
    /// Samples per message.
    pub batch: &'a str,
}

/// The reports of a [`Crossing`]: the far monitor's, the bridges' and the publisher's.
pub struct Crossed {
    /// `monitor.json`.
    pub monitor: Value,
    /// The exporter's `export.json`.
    pub export: Value,
    /// The importer's `import.json`.
    pub import: Value,
    /// `publisher.json`.
    pub publisher: Value,
}

impl Crossing<'_> {
    /// Start the chain (readers first), wait for every process to exit 0, read the
    /// reports.
    pub fn run(&self, watchdog: std::time::Duration) -> Crossed {
        let x = self.across;
        let (d, p) = (x.d(), |name: &str| x.file(name));
        let mut monitor = x.far_monitor(&[]);
        let import_report = p("import.json");
        let mut args = self.importer_extra.to_vec();
        args.extend(["--report", import_report.as_str()]);
        let mut importer = spawn_importer(d, &x.a, &x.b, "corrected,raw", &x.endpoint, &args);
        let export_report = p("export.json");
        let mut args = self.exporter_extra.to_vec();
        args.extend(["--report", export_report.as_str()]);
        let mut exporter = spawn_exporter(d, &x.a, self.streams, &x.endpoint, &args);
        let mut compensator = spawn_role(d, "compensator", "compensate", &x.a, &[]);
        let (samples, summary) = (self.samples.to_string(), p("publisher.json"));
        let publish = [
            "--rate-hz",
            "3000",
            "--batch",
            self.batch,
            "--samples",
            &samples,
            "--summary",
            &summary,
        ];
        let mut publisher = spawn_role(d, "publisher", "publish", &x.a, &publish);
        for kid in [
            &mut publisher,
            &mut compensator,
            &mut exporter,
            &mut importer,
            &mut monitor,
        ] {
            kid.wait_ok(watchdog);
        }
        Crossed {
            monitor: read_json(&d.join("monitor.json")),
            export: read_json(&d.join("export.json")),
            import: read_json(&d.join("import.json")),
            publisher: read_json(&d.join("publisher.json")),
        }
    }
}
