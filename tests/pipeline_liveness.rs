//! A publisher killed with SIGKILL sends no end marker: the compensator finds it dead
//! (iceoryx2's dead-node detection), ends the stream with an end marker flagged
//! `FLAG_SOURCE_LOST`, and compensator and monitor finish with the loss reported and
//! exit 3 instead of waiting forever. The same when the compensator dies with it: the
//! monitor finds both gone.

mod pipeline_common;

use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, CompensatorSummary, MonitorSummary, StreamFaults};
use mimu::simulate::ImuTruth;
use pipeline_common::{
    assert_no_leftovers, instance, serial, spawn_role, wait_for_sequence, Cleanup, Kid, LOSS,
};
use std::path::Path;
use std::time::Duration;

/// Monitor, compensator and a long paced publisher on a fresh instance, started and
/// streaming (past sequence 1000).
fn running_chain(d: &Path, inst: &str) -> (Kid, Kid, Kid) {
    let coeffs = d.join("c.toml");
    ImuTruth::default_unit()
        .exact_coefficients()
        .unwrap()
        .write(&coeffs)
        .unwrap();
    let c = coeffs.to_str().unwrap();
    let summary = |n: &str| d.join(n).to_str().unwrap().to_string();
    let (mon, comp) = (summary("mon.json"), summary("comp.json"));
    let monitor = spawn_role(
        d,
        "monitor",
        "monitor",
        inst,
        &["--coeffs", c, "--quiet", "--summary", &mon],
    );
    let compensator = spawn_role(
        d,
        "compensator",
        "compensate",
        inst,
        &["--coeffs", c, "--quiet", "--summary", &comp],
    );
    let publisher = spawn_role(
        d,
        "publisher",
        "publish",
        inst,
        &[
            "--rate-hz",
            "2000",
            "--duration",
            "120",
            "--batch",
            "4",
            "--wait-subscribers",
            "2",
            "--wait-timeout",
            "30",
            "--quiet",
        ],
    );
    let services = Services::open(inst, "test").unwrap();
    wait_for_sequence(&services, 1000);
    (monitor, compensator, publisher)
}

// Defect: a publisher killed with SIGKILL left the compensator and the monitor
// spinning forever (no end marker).
#[test]
fn a_killed_publisher_ends_the_stream_with_the_loss_reported() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("deadpub");
    let _cleanup = Cleanup(inst.clone());
    let (mut monitor, mut compensator, mut publisher) = running_chain(d, &inst);
    publisher.kill();
    compensator.wait_exit(Duration::from_secs(30), LOSS);
    monitor.wait_exit(Duration::from_secs(30), LOSS);
    let c: CompensatorSummary = summary::read(&d.join("comp.json")).unwrap();
    let m: MonitorSummary = summary::read(&d.join("mon.json")).unwrap();
    assert_eq!(c.stream_faults.publishers_lost, 1, "{c:?}");
    assert!(c.end_of_stream_seen, "{c:?}");
    assert!(
        c.faults().iter().any(|f| f.contains("publisher died")),
        "{:?}",
        c.faults()
    );
    assert_eq!(m.stream_faults.publishers_lost, 1, "{m:?}");
    assert!(m.end_of_stream_seen, "{m:?}");
    // The monitor accounts up to what the compensator had received from the stream.
    let total = c.samples_received + c.raw_samples_lost;
    assert!(total >= 1000, "{c:?}");
    assert_eq!(m.stream_samples, Some(total), "{m:?}");
    assert_eq!(m.samples_received + m.samples_lost, total, "{m:?}");
    assert!(
        m.faults().iter().any(|f| f.contains("publisher died")),
        "{:?}",
        m.faults()
    );
    assert_no_leftovers(&inst);
}

// Defect (the same, one stage further): publisher and compensator killed together
// left the monitor waiting forever.
#[test]
fn a_killed_publisher_and_compensator_end_the_monitor_with_the_loss_reported() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("deadboth");
    let _cleanup = Cleanup(inst.clone());
    let (mut monitor, mut compensator, mut publisher) = running_chain(d, &inst);
    publisher.kill();
    compensator.kill();
    monitor.wait_exit(Duration::from_secs(30), LOSS);
    let m: MonitorSummary = summary::read(&d.join("mon.json")).unwrap();
    assert_eq!(m.stream_faults.publishers_lost, 1, "{m:?}");
    assert!(m.end_of_stream_seen, "{m:?}");
    assert!(m.samples_received >= 1000, "{m:?}");
    assert!(
        m.faults().iter().any(|f| f.contains("publisher died")),
        "{:?}",
        m.faults()
    );
    assert_no_leftovers(&inst);
}

// Defect (the same, with a successor): a new publisher started right after the old
// one was killed must not be mistaken for an interleaving second publisher forever:
// the old stream is ended as cut short and reported.
#[test]
fn a_killed_publisher_replaced_at_once_still_ends_its_stream() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("successor");
    let _cleanup = Cleanup(inst.clone());
    let (mut monitor, mut compensator, mut publisher) = running_chain(d, &inst);
    publisher.kill();
    let _successor = spawn_role(
        d,
        "successor",
        "publish",
        &inst,
        &[
            "--rate-hz",
            "2000",
            "--samples",
            "4000",
            "--batch",
            "4",
            "--quiet",
        ],
    );
    compensator.wait_exit(Duration::from_secs(30), LOSS);
    monitor.wait_exit(Duration::from_secs(30), LOSS);
    let c: CompensatorSummary = summary::read(&d.join("comp.json")).unwrap();
    let m: MonitorSummary = summary::read(&d.join("mon.json")).unwrap();
    assert_eq!(c.stream_faults.publishers_lost, 1, "{c:?}");
    assert_eq!(m.stream_faults.publishers_lost, 1, "{m:?}");
    let total = c.samples_received + c.raw_samples_lost;
    assert_eq!(m.samples_received + m.samples_lost, total, "{m:?}");
}
