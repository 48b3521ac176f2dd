//! A publisher killed with SIGKILL sends no end marker: the compensator finds it dead
//! (iceoryx2's dead-node detection), ends the stream with an end marker flagged
//! `FLAG_SOURCE_LOST`, and compensator and monitor finish with the loss reported and
//! exit 3 instead of waiting forever. The same when the compensator dies with it: the
//! monitor finds both gone.

use crate::pipeline_common;

use mimu::pipeline::fault::{Fault, Reader, StreamFault};
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, CompensatorSummary, MonitorSummary};
use pipeline_common::{
    assert_no_leftovers, golden, instance, serial, spawn_role, wait_for_sequence, Cleanup, Kid,
    LOSS,
};
use std::path::Path;
use std::time::Duration;

/// What is done to the running chain.
enum Crash {
    /// SIGKILL the publisher.
    Publisher,
    /// SIGKILL the publisher and the compensator.
    PublisherAndCompensator,
    /// SIGKILL the publisher and start another one at once.
    PublisherReplaced,
}

/// Run monitor, compensator and a long paced publisher on a fresh instance until
/// sequence 1000, crash it as `crash` says, and wait for the roles still alive to
/// exit 3; their summaries (`None` for a killed compensator).
fn crash_chain(tag: &str, crash: Crash) -> (Option<CompensatorSummary>, MonitorSummary) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance(tag);
    let _cleanup = Cleanup(inst.clone());
    let coeffs = golden("coefficients.toml");
    let c = coeffs.to_str().unwrap();
    let file = |n: &str| d.join(n).to_str().unwrap().to_string();
    let (mon, comp) = (file("mon.json"), file("comp.json"));
    let mut monitor = spawn_role(
        d,
        "monitor",
        "monitor",
        &inst,
        &["--coeffs", c, "--quiet", "--summary", &mon],
    );
    let mut compensator = spawn_role(
        d,
        "compensator",
        "compensate",
        &inst,
        &["--coeffs", c, "--quiet", "--summary", &comp],
    );
    let mut first = publisher(
        d,
        "publisher",
        &inst,
        &[
            "--duration",
            "120",
            "--wait-subscribers",
            "2",
            "--wait-timeout",
            "30",
        ],
    );
    let services = Services::open(&inst, "test").unwrap();
    wait_for_sequence(&services, 1000);
    drop(services);
    first.kill();
    let mut successor = None;
    match crash {
        Crash::Publisher => {}
        Crash::PublisherAndCompensator => compensator.kill(),
        Crash::PublisherReplaced => {
            successor = Some(publisher(d, "successor", &inst, &["--samples", "4000"]));
        }
    }
    let c = compensator.status.is_none().then(|| {
        compensator.wait_exit(Duration::from_secs(30), LOSS);
        summary::read::<CompensatorSummary>(Path::new(&comp)).unwrap()
    });
    monitor.wait_exit(Duration::from_secs(30), LOSS);
    let m: MonitorSummary = summary::read(Path::new(&mon)).unwrap();
    if successor.is_none() {
        assert_no_leftovers(&inst);
    }
    drop(successor);
    (c, m)
}

/// A paced `mimu publish` (2 kHz, batch 4) with `extra` arguments.
fn publisher(d: &Path, name: &str, inst: &str, extra: &[&str]) -> Kid {
    let mut args = vec!["--rate-hz", "2000", "--batch", "4", "--quiet"];
    args.extend(extra);
    spawn_role(d, name, "publish", inst, &args)
}

/// The monitor ended the stream as cut short by a dead publisher, and says so.
fn assert_cut_short(m: &MonitorSummary) {
    assert_eq!(m.stream_faults.publishers_lost, 1, "{m:?}");
    assert!(m.end_of_stream_seen, "{m:?}");
    assert!(m.samples_received >= 1000, "{m:?}");
    pipeline_common::assert_fault(m, "a lost publisher at the monitor", |f| {
        f == &Fault::Stream {
            reader: Reader::Monitor,
            fault: StreamFault::PublishersLost { streams: 1 },
        }
    });
}

/// The compensator did the same, and the monitor accounts up to what the compensator
/// had received of the stream.
fn assert_compensator_cut_short(c: &CompensatorSummary, m: &MonitorSummary) {
    assert_eq!(c.stream_faults.publishers_lost, 1, "{c:?}");
    assert!(c.end_of_stream_seen, "{c:?}");
    pipeline_common::assert_fault(c, "a lost publisher at the compensator", |f| {
        f == &Fault::Stream {
            reader: Reader::Compensator,
            fault: StreamFault::PublishersLost { streams: 1 },
        }
    });
    let total = c.samples_received + c.raw_samples_lost;
    assert_eq!(m.stream_samples, Some(total), "{m:?}");
    assert_eq!(m.samples_received + m.samples_lost, total, "{m:?}");
}

// Defect: a publisher killed with SIGKILL left the compensator and the monitor
// spinning forever (no end marker).
#[test]
fn a_killed_publisher_ends_the_stream_with_the_loss_reported() {
    let (c, m) = crash_chain("deadpub", Crash::Publisher);
    assert_cut_short(&m);
    assert_compensator_cut_short(&c.unwrap(), &m);
}

// Defect (the same, one stage further): publisher and compensator killed together
// left the monitor waiting forever.
#[test]
fn a_killed_publisher_and_compensator_end_the_monitor_with_the_loss_reported() {
    let (_, m) = crash_chain("deadboth", Crash::PublisherAndCompensator);
    assert_cut_short(&m);
}

// Defect (the same, with a successor): a new publisher started right after the old
// one was killed must not be taken for a second publisher forever: the old stream is
// ended as cut short and reported.
#[test]
fn a_killed_publisher_replaced_at_once_still_ends_its_stream() {
    let (c, m) = crash_chain("successor", Crash::PublisherReplaced);
    assert_cut_short(&m);
    let c = c.unwrap();
    assert_compensator_cut_short(&c, &m);
    // The successor was a restart, not a second publisher.
    assert_eq!(c.stream_faults.interleaved_messages, 0, "{c:?}");
}
