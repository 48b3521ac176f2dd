//! `--verify-every 1` verifies every batch, or the monitor says why not and exits 3:
//! an unpaced replay that goes by while the compensator is held off its core (the
//! monitor started well before it) reaches the monitor whole and verified, and
//! corrected batches without raw twins are counted by reason and fail the run unless
//! `--allow-unverified`. Each test names the defect of issue 22 it reproduces.

use crate::pipeline_common;

use mimu::pipeline::fault::{Fault, ValueFault};
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, CompensatorSummary, MonitorSummary, PublisherSummary};
use mimu::wire::{CorrectedBatch, CorrectedHeader, FLAG_END_OF_STREAM};
use pipeline_common::{
    assert_no_leftovers, golden, instance, serial, spawn_role, wait_until, Cleanup, LOSS,
};
use std::path::Path;
use std::time::{Duration, Instant};

/// Rows of the replayed log (a queue's worth of batches fits: 500 of 8).
const ROWS: usize = 4_000;
/// Samples per replayed message.
const BATCH: &str = "8";

/// A raw log (formats.md §6) of `rows` rows at 1 kHz with varying values.
fn write_log(path: &Path, rows: usize) {
    let mut text = String::from("t_ns,gx,gy,gz,ax,ay,az\n");
    for i in 0..rows {
        let x = i as f64;
        text += &format!(
            "{},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4}\n",
            1_000_000_000 + i as u64 * 1_000_000,
            10.0 + (x * 0.01).sin(),
            -5.0 + (x * 0.02).cos(),
            3.0 + 0.001 * x,
            0.1 + 0.01 * (x * 0.03).sin(),
            0.2,
            1.0 - 0.001 * (x * 0.05).cos(),
        );
    }
    std::fs::write(path, text).unwrap();
}

// Defect (issue 22, "once in about 50 runs the monitor received none of the corrected
// samples while the compensator reported 0 undelivered", and "on unpaced replays the
// monitor verified only the last 32 batches"): a monitor started more than 2 s before
// the stream took the raw end marker, arriving before any corrected batch from a
// compensator held off its core, for a dead compensator's, and ended with every sample
// lost; and while the corrected stream was silent it read the raw stream ahead,
// keeping only the last 32 batches for the f64 check. The compensator is stopped
// (SIGSTOP) from before the first raw batch until after the raw end marker.
#[test]
fn an_unpaced_replay_past_a_held_off_compensator_reaches_the_monitor_whole_and_verified() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("heldoff");
    let _cleanup = Cleanup(inst.clone());
    let log = d.join("log.csv");
    write_log(&log, ROWS);
    let coeffs = golden("coefficients.toml");
    let c = coeffs.to_str().unwrap();
    let file = |n: &str| d.join(n).to_str().unwrap().to_string();
    let (mon, comp, publ) = (file("mon.json"), file("comp.json"), file("pub.json"));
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
    let services = Services::open(&inst, "test").unwrap();
    wait_until(Duration::from_secs(30), "compensator and monitor", || {
        services.raw_subscribers() >= 2
            && services.corrected_publishers() >= 1
            && services.corrected_subscribers() >= 1
    });
    // The test's own raw subscriber tells when the raw end marker went out.
    let watch = services.raw_subscriber().unwrap();
    // The monitor has waited longer than its 2 s end grace before the stream starts.
    std::thread::sleep(Duration::from_millis(2_500));
    compensator.signal(libc::SIGSTOP);
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &inst,
        &[
            "--replay",
            log.to_str().unwrap(),
            "--as-fast-as-possible",
            "--batch",
            BATCH,
            "--wait-subscribers",
            "3",
            "--wait-timeout",
            "30",
            "--quiet",
            "--summary",
            &publ,
        ],
    );
    wait_for_raw_end(&watch);
    drop(watch);
    // Long enough for a monitor that takes the raw marker for a dead compensator's to
    // act on it; short of the publisher's 2 s linger, which keeps the queued batches.
    std::thread::sleep(Duration::from_millis(500));
    compensator.signal(libc::SIGCONT);
    let limit = Duration::from_secs(60);
    publisher.wait_ok(limit);
    compensator.wait_ok(limit);
    monitor.wait_ok(limit);
    drop(services);
    let p: PublisherSummary = summary::read(Path::new(&publ)).unwrap();
    let c: CompensatorSummary = summary::read(Path::new(&comp)).unwrap();
    let m: MonitorSummary = summary::read(Path::new(&mon)).unwrap();
    let total = ROWS as u64;
    assert_eq!(p.samples_published, total, "{p:?}");
    assert_eq!(
        (c.samples_received, c.undelivered_messages),
        (total, 0),
        "{c:?}"
    );
    assert_eq!((m.samples_received, m.samples_lost), (total, 0), "{m:?}");
    assert_eq!(m.verified_samples, total, "{m:?}");
    assert_eq!((m.unverified_samples, m.skipped_samples), (0, 0), "{m:?}");
    assert_eq!(m.mismatched_samples, 0, "{m:?}");
    assert_no_leftovers(&inst);
}

/// Receive on `sub` until a raw end marker (watchdog 60 s).
fn wait_for_raw_end(sub: &mimu::pipeline::service::RawSubscriberPort) {
    let watchdog = Instant::now() + Duration::from_secs(60);
    loop {
        if let Ok(Some(r)) = sub.receive() {
            if r.payload().header.flags & FLAG_END_OF_STREAM != 0 {
                return;
            }
            continue;
        }
        assert!(Instant::now() < watchdog, "no raw end marker came");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Send corrected batches of `n` samples from 0 (`batches` of them, relay method, no
/// raw twin anywhere), then the end marker; as a compensator would.
fn send_corrected_without_twins(services: &Services, batches: u64, n: u32) {
    let p = services.corrected_publisher().unwrap();
    let notifier = services.corrected_notifier().unwrap();
    let send = |h: CorrectedHeader| {
        let mut s = p.loan_uninit().unwrap();
        let b: *mut CorrectedBatch = s.payload_mut().as_mut_ptr();
        // SAFETY: `b` is the loaned, exclusively owned batch; all-zero bytes are a
        // valid CorrectedBatch (integers and floats only), then the header is
        // written over them.
        let s = unsafe {
            std::ptr::write_bytes(b, 0, 1);
            (*b).header = h;
            s.assume_init()
        };
        s.send().unwrap();
        let _ = notifier.notify();
    };
    let header = |first_seq: u64, count: u32| CorrectedHeader {
        first_seq,
        count,
        stream_id: 0x005e_ed22,
        method: mimu::kernel::Method::Relay.code(),
        ..Default::default()
    };
    for i in 0..batches {
        send(header(i * n as u64, n));
    }
    let mut end = header(batches * n as u64, 0);
    end.flags = FLAG_END_OF_STREAM;
    send(end);
    // Stay (the batches live in this publisher's memory) until the monitor has left.
    wait_until(Duration::from_secs(30), "the monitor to leave", || {
        services.corrected_subscribers() == 0
    });
}

/// A monitor with `extra` flags reading a corrected stream of 10 × 10 samples whose
/// raw twins never exist; its exit code is checked against `code`.
fn monitor_without_twins(tag: &str, extra: &[&str], code: i32) -> MonitorSummary {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance(tag);
    let _cleanup = Cleanup(inst.clone());
    let coeffs = golden("coefficients.toml");
    let mon = d.join("mon.json");
    let mut args = vec![
        "--coeffs",
        coeffs.to_str().unwrap(),
        "--quiet",
        "--summary",
        mon.to_str().unwrap(),
    ];
    args.extend(extra);
    let mut monitor = spawn_role(d, "monitor", "monitor", &inst, &args);
    let services = Services::open(&inst, "fake-compensator").unwrap();
    wait_until(Duration::from_secs(30), "the monitor", || {
        services.corrected_subscribers() >= 1 && services.raw_subscribers() >= 1
    });
    send_corrected_without_twins(&services, 10, 10);
    monitor.wait_exit(Duration::from_secs(30), code);
    drop(services);
    assert_no_leftovers(&inst);
    summary::read(&mon).unwrap()
}

// Defect (issue 22, "`--verify-every 1` does not verify every batch ... and exits 0"):
// samples the monitor was asked to verify and could not were one number with no
// reason, and the monitor exited 0, `--allow-loss` or not.
#[test]
fn samples_asked_for_and_not_verified_are_counted_by_reason_and_exit_3() {
    let m = monitor_without_twins("notwins", &["--allow-loss"], LOSS);
    assert_eq!((m.samples_received, m.samples_lost), (100, 0), "{m:?}");
    assert_eq!(
        (m.verified_samples, m.unverified_samples),
        (0, 100),
        "{m:?}"
    );
    assert_eq!(m.unverified.raw_twin_not_received, 100, "{m:?}");
    assert_eq!(m.verify_every, 1);
    pipeline_common::assert_fault(&m, "100 of 100 unverified, no raw twin", |f| {
        matches!(f, Fault::Value(ValueFault::Unverified { samples: 100, received: 100, reasons, .. })
            if reasons.raw_twin_not_received == 100)
    });
}

#[test]
fn allow_unverified_accepts_them_still_counted() {
    let m = monitor_without_twins("allowed", &["--allow-unverified"], 0);
    assert_eq!(m.unverified.raw_twin_not_received, 100, "{m:?}");
    assert!(m.unverified_allowed);
}

// With `--verify-every 3` only every third batch is asked for: the others are
// skipped, not unverified, and the count adds up.
#[test]
fn batches_left_out_by_verify_every_are_skipped_not_unverified() {
    let m = monitor_without_twins("every3", &["--verify-every", "3"], LOSS);
    // Batches 0, 3, 6 and 9 of 10 were asked for.
    assert_eq!((m.unverified_samples, m.skipped_samples), (40, 60), "{m:?}");
    assert_eq!(m.unverified.raw_twin_not_received, 40, "{m:?}");
}
