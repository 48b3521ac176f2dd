//! The start-up hand-over (`mimu::pipeline::ready`): a raw publisher streams only after
//! every mimu reader present has mapped its shared memory (with memory locked, mapping
//! a segment took ~130 ms, and a stream that did not wait queued its first batches
//! behind it); readers that are not mimu roles are not waited for, and a reader that
//! never says ready is named, the stream starting after the bound.

use crate::pipeline_common::{assert_no_leftovers, exe, instance, serial, spawn_role};
use mimu::kernel::Method;
use mimu::pipeline::publisher::READY_TIMEOUT;
use mimu::pipeline::run::{run_chain, ChainConfig, Cores};
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::PublisherSummary;
use mimu::pipeline::WaitMode;
use mimu::simulate::ImuTruth;
use mimu::wire::FLAG_END_OF_STREAM;
use std::time::{Duration, Instant};

/// Publish 64 samples to whatever subscribes as `role` in this process; the summary.
fn publish_to_a_reader_named(tag: &str, role: &str) -> (PublisherSummary, String) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = instance(tag);
    let summary_path = dir.path().join("publisher.json");
    let services = Services::open(&inst, role).unwrap();
    let sub = services.raw_subscriber().unwrap();
    let summary_arg = summary_path.to_str().unwrap().to_string();
    let args = [
        "--wait-subscribers",
        "1",
        "--samples",
        "64",
        "--summary",
        &summary_arg,
    ];
    let mut publisher = spawn_role(dir.path(), "publish", "publish", &inst, &args);
    // Read until the end marker, so the publisher's linger ends at once.
    let deadline = Instant::now() + Duration::from_secs(60);
    'end: loop {
        while let Ok(Some(s)) = sub.receive() {
            if s.payload().header.flags & FLAG_END_OF_STREAM != 0 {
                break 'end;
            }
        }
        assert!(Instant::now() < deadline, "no end marker");
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(sub);
    publisher.wait_ok(Duration::from_secs(60));
    let stderr = publisher.stderr_text();
    drop(services);
    assert_no_leftovers(&inst);
    let text = std::fs::read_to_string(&summary_path).unwrap();
    (serde_json::from_str(&text).unwrap(), stderr)
}

#[test]
fn a_mimu_reader_that_never_says_ready_is_waited_for_up_to_the_bound_and_named() {
    // This process subscribes as "compensate (pid N)" but never maps and signals.
    let (s, stderr) = publish_to_a_reader_named("never-ready", "compensate");
    assert_eq!(s.ready.not_ready, ["compensate"]);
    assert!(
        s.ready.waited_ms >= READY_TIMEOUT.as_secs_f64() * 1e3,
        "{:?}",
        s.ready
    );
    assert!(
        stderr.contains("streaming without the ready of compensate"),
        "{stderr}"
    );
    assert_eq!(s.samples_published, 64);
}

#[test]
fn a_reader_that_is_not_a_mimu_role_is_not_waited_for() {
    let (s, stderr) = publish_to_a_reader_named("client", "a-client");
    assert!(s.ready.not_ready.is_empty(), "{:?}", s.ready);
    assert!(
        s.ready.waited_ms < READY_TIMEOUT.as_secs_f64() * 1e3,
        "{:?}",
        s.ready
    );
    assert!(!stderr.contains("streaming without"), "{stderr}");
    assert_eq!(s.samples_published, 64);
}

#[test]
fn every_reader_of_a_chain_says_ready_before_the_first_batch_spinning_or_waiting_on_events() {
    let _serial = serial();
    for wait in [WaitMode::Spin, WaitMode::Event] {
        let dir = tempfile::tempdir().unwrap();
        let coeffs = dir.path().join("coefficients.toml");
        ImuTruth::default_unit()
            .exact_coefficients()
            .unwrap()
            .write(&coeffs)
            .unwrap();
        let inst = instance("chain");
        let mut c = ChainConfig::new(&exe(), &inst, Method::Direct, &coeffs, dir.path());
        c.duration = None;
        c.samples = Some(2_000);
        // 40 messages: far below any queue's depth, so a reader descheduled on a busy
        // machine (both spin unpinned here) delays the stream but cannot lose it.
        c.batch = 50;
        c.compensator_wait = wait;
        c.monitor_wait = Some(wait);
        c.cores = Cores {
            publisher: None,
            compensator: None,
            monitor: None,
        };
        let s = run_chain(&c).unwrap();
        assert!(
            s.publisher.ready.not_ready.is_empty(),
            "{wait}: {:?}",
            s.publisher.ready
        );
        assert_eq!(s.samples_received(), 2_000, "{wait}");
        assert_eq!(s.samples_lost(), 0, "{wait}");
        assert_no_leftovers(&inst);
    }
}
