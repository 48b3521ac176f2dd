//! A hostile (or faulty) peer writes raw or corrected batches with arbitrary headers
//! into a running compensator and monitor: every sample of the legitimate stream is
//! still accounted for exactly, the bad messages are counted as what they are
//! (malformed, interleaved, implausible), never as loss, and the roles that saw them
//! exit 3. Each test names the defect of issue 11 it reproduces.

use crate::pipeline_common;

use mimu::pipeline::fault::{Fault, Reader, StreamFault, ValueFault};
use mimu::pipeline::service::{CorrectedPublisherPort, RawPublisherPort, Services};
use mimu::pipeline::summary::{self, CompensatorSummary, MonitorSummary};
use mimu::wire::{CorrectedBatch, CorrectedHeader, RawBatch, RawHeader, FLAG_END_OF_STREAM};
use pipeline_common::{
    assert_fault, assert_no_leftovers, instance, serial, spawn_role, Cleanup, Kid, LOSS,
};
use std::path::PathBuf;
use std::time::Duration;

/// The legitimate stream's id.
const S: u64 = 0x1e9_1717;
/// A second stream's id.
const F: u64 = 0xf0e_1911;

/// A compensator and a monitor on a fresh instance, and the test's own node on it.
/// Fields drop in order: the roles first, the instance's clean-up last.
struct Chain {
    compensator: Kid,
    monitor: Kid,
    services: Services,
    inst: String,
    comp_json: PathBuf,
    mon_json: PathBuf,
    _cleanup: Cleanup,
    _dir: tempfile::TempDir,
}

impl Chain {
    fn start(tag: &str) -> Chain {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let inst = instance(tag);
        let cleanup = Cleanup(inst.clone());
        let c = pipeline_common::golden("coefficients.toml");
        let c = c.to_str().unwrap().to_string();
        let (comp_json, mon_json) = (d.join("comp.json"), d.join("mon.json"));
        // `--allow-loss` excuses loss, never a stream that was not what its publisher
        // sent: every hostile case below still exits 3.
        let monitor = spawn_role(
            d,
            "monitor",
            "monitor",
            &inst,
            &[
                "--coeffs",
                &c,
                "--quiet",
                "--allow-loss",
                "--summary",
                mon_json.to_str().unwrap(),
            ],
        );
        let compensator = spawn_role(
            d,
            "compensator",
            "compensate",
            &inst,
            &[
                "--coeffs",
                &c,
                "--quiet",
                "--allow-loss",
                "--summary",
                comp_json.to_str().unwrap(),
            ],
        );
        let services = Services::open(&inst, "hostile").unwrap();
        pipeline_common::wait_until(Duration::from_secs(30), "compensator and monitor", || {
            services.raw_subscribers() >= 2
                && services.corrected_publishers() >= 1
                && services.corrected_subscribers() >= 1
        });
        NOTIFIER.with(|n| *n.borrow_mut() = Some(services.raw_notifier().unwrap()));
        Chain {
            compensator,
            monitor,
            services,
            inst,
            comp_json,
            mon_json,
            _cleanup: cleanup,
            _dir: dir,
        }
    }

    /// Wait for both roles to exit with their codes; their summaries.
    fn finish(&mut self, comp_code: i32, mon_code: i32) -> (CompensatorSummary, MonitorSummary) {
        let limit = Duration::from_secs(30);
        let comp = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.compensator.wait_exit(limit, comp_code)
        }));
        let mon = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.monitor.wait_exit(limit, mon_code)
        }));
        let c: CompensatorSummary = summary::read(&self.comp_json).unwrap();
        let m: MonitorSummary = summary::read(&self.mon_json).unwrap();
        assert!(
            comp.is_ok() && mon.is_ok(),
            "exit codes wrong:\n{c:?}\n{m:?}"
        );
        (c, m)
    }

    /// Leave the instance (after the test's ports are dropped) and check nothing of
    /// it is left.
    fn close(self) {
        NOTIFIER.with(|n| *n.borrow_mut() = None);
        let inst = self.inst.clone();
        drop(self);
        assert_no_leftovers(&inst);
    }
}

fn batch(stream_id: u64, first_seq: u64, count: u32) -> RawHeader {
    RawHeader {
        first_seq,
        count,
        stream_id,
        rate_hz: 1000.0,
        ..Default::default()
    }
}

fn end(stream_id: u64, total: u64) -> RawHeader {
    RawHeader {
        flags: FLAG_END_OF_STREAM,
        ..batch(stream_id, total, 0)
    }
}

/// Send one raw batch with header `h` exactly as given (arrays zero), and wake the
/// compensator as a publisher does.
fn send(p: &RawPublisherPort, h: RawHeader) {
    let mut s = p.loan_uninit().unwrap();
    let b: *mut RawBatch = s.payload_mut().as_mut_ptr();
    // SAFETY: `b` is the loaned, exclusively owned batch; all-zero bytes are a valid
    // RawBatch (integers and floats only), then the header is written over them.
    let s = unsafe {
        std::ptr::write_bytes(b, 0, 1);
        (*b).header = h;
        s.assume_init()
    };
    s.send().unwrap();
    NOTIFIER.with(|n| {
        if let Some(n) = n.borrow().as_ref() {
            let _ = n.notify();
        }
    });
}

thread_local! {
    /// The raw event's notifier of the test's instance (set by `Chain::start`).
    static NOTIFIER: std::cell::RefCell<Option<iceoryx2::port::notifier::Notifier<mimu::pipeline::service::Ipc>>> =
        const { std::cell::RefCell::new(None) };
}

/// Send one corrected batch with header `h` (arrays zero), as a second compensator.
fn send_corrected(p: &CorrectedPublisherPort, h: CorrectedHeader) {
    let mut s = p.loan_uninit().unwrap();
    let b: *mut CorrectedBatch = s.payload_mut().as_mut_ptr();
    // SAFETY: as in `send`.
    let s = unsafe {
        std::ptr::write_bytes(b, 0, 1);
        (*b).header = h;
        s.assume_init()
    };
    s.send().unwrap();
}

/// A legitimate stream of `batches` batches of `n` from 0, with `between(i)` sent
/// after batch `i`, then its end marker; the publisher stays until the roles exit.
fn stream(
    mut chain: Chain,
    batches: u64,
    n: u32,
    mut between: impl FnMut(&RawPublisherPort, u64),
) -> (CompensatorSummary, MonitorSummary, u64) {
    let p = chain.services.raw_publisher().unwrap();
    for i in 0..batches {
        send(&p, batch(S, i * n as u64, n));
        between(&p, i);
        std::thread::sleep(Duration::from_millis(1));
    }
    let total = batches * n as u64;
    send(&p, end(S, total));
    let (c, m) = chain.finish(LOSS, LOSS);
    drop(p);
    chain.close();
    (c, m, total)
}

/// `fault` as the compensator reports it of the raw stream.
fn compensator_saw(fault: StreamFault) -> Fault {
    Fault::Stream {
        reader: Reader::Compensator,
        fault,
    }
}

/// The legitimate stream arrived whole at both roles.
fn assert_intact(c: &CompensatorSummary, m: &MonitorSummary, total: u64) {
    assert_eq!(
        (c.samples_received, c.raw_samples_lost, c.raw_gaps),
        (total, 0, 0),
        "{c:?}"
    );
    assert!(c.end_of_stream_seen);
    assert_eq!(
        (m.samples_received, m.samples_lost, m.gaps),
        (total, 0, 0),
        "{m:?}"
    );
    assert_eq!(
        (m.stream_samples, m.stream_restarts),
        (Some(total), 0),
        "{m:?}"
    );
    assert_eq!(m.mismatched_samples, 0);
}

// Defect: a raw batch with count > 1024 was cut to 1024 silently (the compensator
// reported 0 raw loss while dropping the rest) and the monitor added the unclamped
// count to raw_samples_received (count = u32::MAX: 4 294 966 271 "lost").
#[test]
fn a_batch_claiming_more_than_its_capacity_is_malformed_not_loss() {
    let _serial = serial();
    let chain = Chain::start("count");
    let (c, m, total) = stream(chain, 20, 10, |p, i| match i {
        3 => send(p, batch(S, 40, u32::MAX)),
        7 => send(p, batch(S, 80, 1025)),
        9 => send(p, batch(S, 100, 0)),
        _ => {}
    });
    assert_intact(&c, &m, total);
    assert_eq!(c.stream_faults.malformed_messages, 3, "{c:?}");
    assert_eq!(m.raw_stream_faults.malformed_messages, 3, "{m:?}");
    assert_eq!(m.raw_samples_received, total);
    assert_fault(&c, "3 malformed messages", |f| {
        f == &compensator_saw(StreamFault::Malformed { messages: 3 })
    });
}

// Defect: the loss counters wrapped: two 2^63 gaps gave samples_lost 0 with 2 gaps.
#[test]
fn two_enormous_jumps_are_implausible_not_wrapped_loss() {
    let _serial = serial();
    let chain = Chain::start("wrap");
    let (c, m, total) = stream(chain, 20, 10, |p, i| match i {
        4 => send(p, batch(S, 1 << 63, 10)),
        12 => send(p, batch(S, (1 << 63) + 200, 10)),
        _ => {}
    });
    assert_intact(&c, &m, total);
    assert_eq!(c.stream_faults.implausible_jumps, 2, "{c:?}");
    assert_fault(&c, "2 implausible jumps", |f| {
        f == &compensator_saw(StreamFault::ImplausibleJumps { messages: 2 })
    });
}

// Defect: one message with a foreign stream_id made the monitor restart its sequence
// (210 lost of 210), and an end marker with a garbage first_seq was trusted (1.8e19
// lost).
#[test]
fn a_foreign_message_and_a_garbage_end_marker_leave_the_stream_intact() {
    let _serial = serial();
    let chain = Chain::start("foreign");
    let (c, m, total) = stream(chain, 21, 10, |p, i| match i {
        5 => send(p, batch(F, 0, 10)),
        15 => send(p, end(S, u64::MAX - 7)),
        _ => {}
    });
    assert_intact(&c, &m, total);
    assert_eq!(c.stream_faults.interleaved_messages, 1, "{c:?}");
    assert_eq!(c.stream_faults.interleaved_stream_id, Some(F));
    assert_eq!(c.stream_faults.implausible_end_markers, 1, "{c:?}");
    assert_eq!(m.raw_stream_faults.interleaved_messages, 1, "{m:?}");
    assert_fault(&c, "the foreign message", |f| {
        f == &compensator_saw(StreamFault::Interleaved {
            messages: 1,
            samples: 10,
            stream_id: F,
        })
    });
    assert_fault(&c, "the garbage end marker", |f| {
        f == &compensator_saw(StreamFault::ImplausibleEndMarkers { markers: 1 })
    });
}

// Defect: two publishers on one instance interleaving made the monitor report absurd
// loss (797 716 340 lost for 60 000 published) and every process exit 0. Here a real
// `mimu publish` runs and a second publisher writes its own stream in between.
#[test]
fn a_second_publisher_interleaving_is_reported_and_the_roles_exit_3() {
    let _serial = serial();
    let mut chain = Chain::start("twopub");
    let d = chain._dir.path().to_path_buf();
    let pub_json = d.join("pub.json");
    let mut publisher = spawn_role(
        &d,
        "publisher",
        "publish",
        &chain.inst,
        &[
            "--rate-hz",
            "2000",
            "--samples",
            "4000",
            "--batch",
            "10",
            "--wait-subscribers",
            "2",
            "--wait-timeout",
            "30",
            "--quiet",
            "--summary",
            pub_json.to_str().unwrap(),
        ],
    );
    pipeline_common::wait_for_sequence(&chain.services, 500);
    let second = chain.services.raw_publisher().unwrap();
    for i in 0..50u64 {
        send(&second, batch(F, 600 + i * 10, 10));
        std::thread::sleep(Duration::from_millis(2));
    }
    publisher.wait_ok(Duration::from_secs(60));
    let (c, m) = chain.finish(LOSS, LOSS);
    drop(second);
    chain.close();
    assert_eq!(
        (
            c.stream_faults.interleaved_messages,
            c.stream_faults.interleaved_samples
        ),
        (50, 500),
        "{c:?}"
    );
    assert_eq!(c.stream_faults.interleaved_stream_id, Some(F));
    assert_eq!((c.samples_received, c.raw_samples_lost), (4000, 0), "{c:?}");
    assert_eq!((m.samples_received, m.samples_lost), (4000, 0), "{m:?}");
    assert_eq!(m.stream_samples, Some(4000));
    assert_eq!(m.concurrent_raw_publishers, 2, "{m:?}");
    assert_fault(&m, "two raw publishers", |f| {
        f == &Fault::Value(ValueFault::ConcurrentRawPublishers { alive: 2 })
    });
}

// Defect: two compensators on one instance made the monitor double samples_received
// or report absurd loss, and exit 0. Here a second corrected publisher writes its own
// stream into the monitor's corrected stream.
#[test]
fn a_second_compensator_interleaving_is_reported_by_the_monitor() {
    let _serial = serial();
    let mut chain = Chain::start("twocomp");
    let second = chain.services.corrected_publisher().unwrap();
    let p = chain.services.raw_publisher().unwrap();
    let total = 30 * 10;
    for i in 0..30u64 {
        send(&p, batch(S, i * 10, 10));
        if i == 2 {
            // The monitor follows the stream it sees first: let it be the real one.
            pipeline_common::wait_for_sequence(&chain.services, 20);
        }
        if i % 3 == 0 && i > 0 {
            send_corrected(
                &second,
                CorrectedHeader {
                    first_seq: i * 10,
                    count: 10,
                    stream_id: F,
                    method: 1,
                    ..Default::default()
                },
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    send(&p, end(S, total));
    // The compensator's stream was clean; the monitor saw the second one.
    let (c, m) = chain.finish(0, LOSS);
    drop((p, second));
    chain.close();
    assert_intact(&c, &m, total);
    // iceoryx2 may hand the second publisher's batches out only after the first's
    // end marker, so the monitor may stop before it reads them; it saw both
    // compensators alive, and what it read of the second is refused.
    assert_eq!(m.concurrent_corrected_publishers, 2, "{m:?}");
    let interleaved = m.stream_faults.interleaved_messages;
    assert!(interleaved <= 9, "{m:?}");
    assert!(interleaved == 0 || m.stream_faults.interleaved_stream_id == Some(F));
    assert_fault(&m, "two compensators", |f| {
        f == &Fault::Value(ValueFault::ConcurrentCompensators { alive: 2 })
    });
}

/// Send raw sample `seq` of stream [`S`] alone in a batch, with values that vary by
/// sample (a clean stream, as a foreign publisher written from the docs sends it).
fn send_sample(p: &RawPublisherPort, seq: u64) {
    let mut s = p.loan_uninit().unwrap();
    let b: *mut RawBatch = s.payload_mut().as_mut_ptr();
    let x = seq as f32;
    // SAFETY: as in `send`; then the first element of each array is written.
    let s = unsafe {
        std::ptr::write_bytes(b, 0, 1);
        (*b).header = batch(S, seq, 1);
        (*b).sample_ns[0] = 1_000_000_000 + seq * 1_000_000;
        for k in 0..3 {
            (*b).gyro_raw[k][0] = 10.0 * (k as f32 + 1.0) + (x * 0.01).sin();
            (*b).accel_raw[k][0] = 0.1 * (k as f32 + 1.0) + 0.01 * (x * 0.02).cos();
        }
        s.assume_init()
    };
    s.send().unwrap();
    NOTIFIER.with(|n| {
        if let Some(n) = n.borrow().as_ref() {
            let _ = n.notify();
        }
    });
}

// Defect (issue 22: "a steady 680 of 1 000 unverified behind a foreign publisher's
// clean stream, and exit 0"): while the corrected stream was silent (the compensator
// held off its core: SIGSTOP here), the monitor read the raw stream ahead and let all
// but the last 32 batches go before their twins came; they were then unverified,
// and the monitor exited 0.
#[test]
fn a_foreign_clean_stream_past_a_held_off_compensator_is_verified_whole() {
    let _serial = serial();
    let chain = Chain::start("foreignclean");
    // Longer than the monitor's wait before it reads the raw stream ahead.
    std::thread::sleep(Duration::from_millis(1_000));
    chain.compensator.signal(libc::SIGSTOP);
    let p = chain.services.raw_publisher().unwrap();
    let total = 1_000;
    for seq in 0..total {
        send_sample(&p, seq);
    }
    send(&p, end(S, total));
    // The whole stream is in the roles' queues; give the monitor time to read ahead.
    std::thread::sleep(Duration::from_millis(500));
    chain.compensator.signal(libc::SIGCONT);
    let mut chain = chain;
    let (c, m) = chain.finish(0, 0);
    drop(p);
    chain.close();
    assert_intact(&c, &m, total);
    assert_eq!(
        (m.verified_samples, m.unverified_samples),
        (total, 0),
        "{m:?}"
    );
}
