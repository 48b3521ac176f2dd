//! `mimu bridge --export` when the local publisher of an exported stream dies
//! (SIGKILL, no end marker), over TCP on the loopback interface, instance `a` carried
//! into instance `b`: the exporter finds it gone (iceoryx2's dead-node detection) and
//! ends the stream on Zenoh as cut short, so the far side ends too, with
//! `received + lost = total` of what the exporter had accounted, and every process
//! that saw the stream cut short exits 3.
//!
//! - `--export raw` with `mimu publish` killed: the far compensator (on `b`, the
//!   remote-compensator case) finds the importer's raw publisher gone and ends the
//!   corrected stream for the far monitor.
//! - `--export corrected` with the compensator killed.
//! - `--export corrected,raw` with `mimu publish` killed: the compensator ends
//!   corrected itself, the exporter ends raw.

#![cfg(feature = "bridge")]

use crate::bridge_common;
use crate::pipeline_common;

use bridge_common::{read_json, spawn_exporter, spawn_importer, stream, Across};
use mimu::pipeline::service::Services;
use pipeline_common::{assert_no_leftovers, spawn_role, Kid, LOSS};
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

/// Against hangs only: a stream that is never ended runs for minutes.
const WATCHDOG: Duration = Duration::from_secs(90);

/// How long the publisher would stream if nobody killed it, s: far beyond the test.
const STREAM_S: &str = "300";

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// Whether this process may lock its memory (`mimu::pipeline::memory::lock_all`'s
/// rule: root, or an unlimited RLIMIT_MEMLOCK).
fn may_lock_memory() -> bool {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit and geteuid only read process state.
    let (got, euid) = unsafe {
        (
            libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit),
            libc::geteuid(),
        )
    };
    euid == 0 || (got == 0 && limit.rlim_cur == libc::RLIM_INFINITY)
}

/// The exporter of `streams` on instance `a`, listening on `endpoint`.
fn exporter(d: &Path, a: &str, streams: &str, endpoint: &str) -> Kid {
    let report = d.join("export.json").display().to_string();
    spawn_exporter(d, a, streams, endpoint, &["--report", &report])
}

/// The importer of `streams` from `a` into `b`, waiting for `readers` local
/// subscribers per stream.
fn importer(d: &Path, a: &str, b: &str, streams: &str, endpoint: &str, readers: &str) -> Kid {
    let report = d.join("import.json").display().to_string();
    let extra = ["--wait-subscribers", readers, "--report", &report];
    spawn_importer(d, a, b, streams, endpoint, &extra)
}

/// `mimu publish` on `a`, 2 kHz in batches of 10, until killed, once `subscribers`
/// raw subscribers are there.
fn publisher(d: &Path, a: &str, subscribers: &str) -> Kid {
    spawn_role(
        d,
        "publisher",
        "publish",
        a,
        &[
            "--rate-hz",
            "2000",
            "--batch",
            "10",
            "--duration",
            STREAM_S,
            "--wait-subscribers",
            subscribers,
        ],
    )
}

/// Wait until the exporter forwards (its local subscriptions exist).
fn wait_forwarding(exporter: &mut Kid) {
    pipeline_common::wait_until(WATCHDOG, "the exporter forwarding", || {
        assert!(
            exporter.running(),
            "the exporter died: {}",
            exporter.stderr_text()
        );
        exporter.stderr_text().contains("forwarding")
    });
}

/// Wait until corrected samples arrive on `b`, seen by a reader of this test's (then
/// dropped, so no full queue of ours holds anything up).
fn wait_for_samples_on(b: &str) {
    let services = Services::open(b, "dead-publisher-test").unwrap();
    let reader = services.corrected_subscriber().unwrap();
    let mut seen = 0u64;
    pipeline_common::wait_until(WATCHDOG, "samples across the bridge", || {
        while let Ok(Some(s)) = reader.receive() {
            seen += s.payload().header.count as u64;
        }
        seen >= 300
    });
}

/// The exporter's report on the stream whose local publisher died: ended once as
/// cut short, with an end marker, at the total it accounted (returned).
fn check_exporter_ended_lost(e: &Value, kind: &str) -> u64 {
    assert_eq!(e["local_publishers_lost"], 1, "{e}");
    assert_eq!(e["memory_locked"], may_lock_memory(), "{e}");
    let s = stream(e, kind);
    let a = &s["accounting"];
    assert_eq!(a["faults"]["publishers_lost"], 1, "{e}");
    assert_eq!(a["end_of_stream_seen"], true, "{e}");
    assert_eq!(s["end_markers_forwarded"], 1, "{e}");
    assert_eq!(s["put_errors"], 0, "{e}");
    assert_eq!(s["puts_without_subscriber"], 0, "{e}");
    let total = u(&a["next_seq"]);
    assert!(total > 0, "{e}");
    assert_eq!(
        u(&a["samples_received"]) + u(&a["samples_lost"]) + u(&a["first_seq_seen"]),
        total,
        "{e}"
    );
    assert_eq!(u(&s["samples_forwarded"]), u(&a["samples_received"]), "{e}");
    total
}

/// The importer's report on that stream: everything the exporter put arrived and was
/// published, the accounting closed at the exporter's `total`, the publisher lost.
fn check_importer_ended_lost(i: &Value, e: &Value, kind: &str, total: u64) {
    assert_eq!(i["exporters_lost"], 0, "{i}");
    assert_eq!(i["memory_locked"], may_lock_memory(), "{i}");
    let (is, es) = (stream(i, kind), stream(e, kind));
    let a = &is["accounting"];
    assert_eq!(a["faults"]["publishers_lost"], 1, "{i}");
    assert_eq!(a["stream_samples"], total, "{i}");
    assert_eq!(
        is["messages_arrived"],
        u(&es["messages_forwarded"]) + 1,
        "{i}\n{e}"
    );
    assert_eq!(is["samples_published"], es["samples_forwarded"], "{i}\n{e}");
    assert_eq!(a["samples_lost"], 0, "{i}");
}

/// The far monitor's report: the stream ended cut short, every sample of `total`
/// received or counted lost.
fn check_monitor_ended_lost(m: &Value, total: u64) {
    assert_eq!(m["publishers_lost"], 1, "{m}");
    assert_eq!(m["stream_samples"], total, "{m}");
    assert_eq!(
        u(&m["samples_received"]) + u(&m["samples_lost"]),
        total,
        "{m}"
    );
    assert!(u(&m["samples_received"]) > 0, "{m}");
}

#[test]
fn a_killed_raw_publisher_ends_the_exported_raw_stream_as_cut_short() {
    let _one_at_a_time = pipeline_common::serial();
    let x = Across::new("dr");
    let (d, a, b) = (x.d(), x.a.clone(), x.b.clone());
    let (endpoint, p) = (x.endpoint.clone(), |name: &str| x.file(name));
    // Host b: the raw stream's readers are a compensator and the monitor (which
    // checks against the f64 reference from the raw stream).
    let mut monitor = x.far_monitor(&[]);
    let mut compensator = spawn_role(
        d,
        "compensator",
        "compensate",
        &b,
        &["--summary", &p("compensator.json")],
    );
    let mut importer = importer(d, &a, &b, "raw", &endpoint, "2");
    // Host a: the publisher and the exporter, its one raw subscriber.
    let mut exporter = exporter(d, &a, "raw", &endpoint);
    let mut publisher = publisher(d, &a, "1");
    wait_for_samples_on(&b);
    publisher.kill();
    exporter.wait_exit(WATCHDOG, LOSS);
    importer.wait_exit(WATCHDOG, LOSS);
    compensator.wait_exit(WATCHDOG, LOSS);
    monitor.wait_exit(WATCHDOG, LOSS);

    let e = read_json(&d.join("export.json"));
    let total = check_exporter_ended_lost(&e, "raw");
    let i = read_json(&d.join("import.json"));
    check_importer_ended_lost(&i, &e, "raw", total);
    // No raw end marker can say "cut short": none was published on b.
    assert_eq!(stream(&i, "raw")["end_of_stream_delivered"], false, "{i}");
    assert!(
        importer.stdout_text().contains("cut short"),
        "{}",
        importer.stdout_text()
    );
    let c = read_json(&d.join("compensator.json"));
    assert_eq!(c["publishers_lost"], 1, "{c}");
    assert_eq!(
        c["samples_received"],
        stream(&i, "raw")["samples_published"]
    );
    let m = read_json(&d.join("monitor.json"));
    check_monitor_ended_lost(&m, total);
    assert!(
        exporter
            .stderr_text()
            .contains("died without an end marker"),
        "{}",
        exporter.stderr_text()
    );
    drop((monitor, compensator, importer, exporter, publisher));
    assert_no_leftovers(&a);
    assert_no_leftovers(&b);
}

#[test]
fn a_killed_compensator_ends_the_exported_corrected_stream_as_cut_short() {
    let _one_at_a_time = pipeline_common::serial();
    let x = Across::new("dc");
    let (d, a, b) = (x.d(), x.a.clone(), x.b.clone());
    let endpoint = x.endpoint.clone();
    let mut monitor = x.far_monitor(&["--verify-every", "0"]);
    let mut importer = importer(d, &a, &b, "corrected", &endpoint, "1");
    let mut exporter = exporter(d, &a, "corrected", &endpoint);
    let mut compensator = spawn_role(d, "compensator", "compensate", &a, &[]);
    // The exporter takes corrected alone (no raw subscriber): start the publisher
    // once it forwards, so the far side sees the stream from sequence 0.
    wait_forwarding(&mut exporter);
    let mut publisher = publisher(d, &a, "1");
    wait_for_samples_on(&b);
    compensator.kill();
    exporter.wait_exit(WATCHDOG, LOSS);
    importer.wait_exit(WATCHDOG, LOSS);
    monitor.wait_exit(WATCHDOG, LOSS);
    assert!(publisher.running(), "{}", publisher.stderr_text());
    publisher.kill();

    let e = read_json(&d.join("export.json"));
    let total = check_exporter_ended_lost(&e, "corrected");
    let i = read_json(&d.join("import.json"));
    check_importer_ended_lost(&i, &e, "corrected", total);
    // The corrected end marker says it: flagged FLAG_SOURCE_LOST, delivered on b.
    assert_eq!(
        stream(&i, "corrected")["end_of_stream_delivered"],
        true,
        "{i}"
    );
    let m = read_json(&d.join("monitor.json"));
    check_monitor_ended_lost(&m, total);
    drop((monitor, importer, exporter, compensator, publisher));
    assert_no_leftovers(&a);
    assert_no_leftovers(&b);
}

#[test]
fn a_killed_publisher_ends_both_exported_streams() {
    let _one_at_a_time = pipeline_common::serial();
    let x = Across::new("db");
    let (d, a, b) = (x.d(), x.a.clone(), x.b.clone());
    let endpoint = x.endpoint.clone();
    let mut monitor = x.far_monitor(&[]);
    let mut importer = importer(d, &a, &b, "corrected,raw", &endpoint, "1");
    let mut exporter = exporter(d, &a, "corrected,raw", &endpoint);
    let mut compensator = spawn_role(d, "compensator", "compensate", &a, &[]);
    // Two raw subscribers: the compensator and the exporter.
    let mut publisher = publisher(d, &a, "2");
    wait_for_samples_on(&b);
    publisher.kill();
    compensator.wait_exit(WATCHDOG, LOSS);
    exporter.wait_exit(WATCHDOG, LOSS);
    importer.wait_exit(WATCHDOG, LOSS);
    monitor.wait_exit(WATCHDOG, LOSS);

    let e = read_json(&d.join("export.json"));
    // The raw stream's publisher was found dead by the exporter; the corrected one
    // was ended by the compensator's own marker (flagged FLAG_SOURCE_LOST), forwarded.
    let total = check_exporter_ended_lost(&e, "raw");
    let ec = stream(&e, "corrected");
    assert_eq!(ec["accounting"]["faults"]["publishers_lost"], 1, "{e}");
    assert_eq!(ec["accounting"]["stream_samples"], total, "{e}");
    let i = read_json(&d.join("import.json"));
    check_importer_ended_lost(&i, &e, "raw", total);
    let ic = stream(&i, "corrected");
    assert_eq!(ic["accounting"]["stream_samples"], total, "{i}");
    assert_eq!(ic["end_of_stream_delivered"], true, "{i}");
    let m = read_json(&d.join("monitor.json"));
    check_monitor_ended_lost(&m, total);
    assert_eq!(m["mismatched_samples"], 0, "{m}");
    drop((monitor, importer, exporter, compensator, publisher));
    assert_no_leftovers(&a);
    assert_no_leftovers(&b);
}
