//! A compensator killed mid-stream (SIGKILL, no clean-up) is restarted: the stream
//! resumes, the monitor reports the gap, the counts still add up, and the killed
//! process's shared memory is cleaned up.

use crate::pipeline_common;

use mimu::pipeline::fault::{DeliveryFault, Fault};
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, CompensatorSummary, MonitorSummary, PublisherSummary};
use mimu::simulate::ImuTruth;
use pipeline_common::{assert_no_leftovers, instance, wait_for_sequence, Cleanup, Kid};
use std::time::{Duration, Instant};

#[test]
fn a_killed_and_restarted_compensator_resumes_the_stream_and_the_monitor_reports_the_gap() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("restart");
    let _cleanup = Cleanup(inst.clone());
    let coeffs = d.join("c.toml");
    ImuTruth::default_unit()
        .exact_coefficients()
        .unwrap()
        .write(&coeffs)
        .unwrap();
    let coeffs = coeffs.to_str().unwrap();
    let file = |n: &str| d.join(n).to_str().unwrap().to_string();
    let (mon_json, comp1_json, comp2_json, pub_json) = (
        file("monitor.json"),
        file("comp1.json"),
        file("comp2.json"),
        file("pub.json"),
    );
    let common = ["--instance", inst.as_str(), "--no-pin", "--quiet"];
    let mut monitor = Kid::spawn(
        d,
        "monitor",
        &[
            &["monitor", "--coeffs", coeffs, "--wait", "event"][..],
            &common,
            &["--summary", &mon_json],
        ]
        .concat(),
    );
    let compensator_args = |summary: &str| {
        [
            &["compensate", "--coeffs", coeffs, "--wait", "event"][..],
            &common,
            &["--summary", summary],
        ]
        .concat()
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
    };
    let a1 = compensator_args(&comp1_json);
    let mut comp1 = Kid::spawn(
        d,
        "compensator-1",
        &a1.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    // The test watches the corrected stream as one more client.
    let services = Services::open(&inst, "test").unwrap();
    let mut publisher = Kid::spawn(
        d,
        "publisher",
        &[
            &[
                "publish",
                "--rate-hz",
                "4000",
                "--samples",
                "16000",
                "--batch",
                "4",
                "--wait-subscribers",
                "2",
                "--wait-timeout",
                "30",
            ][..],
            &common,
            &["--summary", &pub_json],
        ]
        .concat(),
    );
    wait_for_sequence(&services, 2_000);
    comp1.kill();
    // Let the stream run on without a compensator, then restart it.
    std::thread::sleep(Duration::from_millis(300));
    let a2 = compensator_args(&comp2_json);
    let mut comp2 = Kid::spawn(
        d,
        "compensator-2",
        &a2.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    publisher.wait_ok(Duration::from_secs(60));
    comp2.wait_ok(Duration::from_secs(30));
    // It reports the gap and exits 3 (samples lost).
    monitor.wait_exit(Duration::from_secs(30), 3);
    drop(services);

    let p: PublisherSummary = summary::read(std::path::Path::new(&pub_json)).unwrap();
    let c2: CompensatorSummary = summary::read(std::path::Path::new(&comp2_json)).unwrap();
    let m: MonitorSummary = summary::read(std::path::Path::new(&mon_json)).unwrap();
    assert_eq!(p.samples_published, 16_000);
    assert!(
        c2.samples_published > 0,
        "the restarted compensator did nothing"
    );
    assert!(c2.end_of_stream_seen);
    assert!(m.end_of_stream_seen, "{m:?}");
    assert!(m.gaps >= 1, "no gap reported: {m:?}");
    assert!(m.samples_lost > 0);
    assert_eq!(m.samples_received + m.samples_lost, p.samples_published);
    assert_eq!(m.out_of_order_messages, 0);
    assert_eq!(m.mismatched_samples, 0);
    assert!(m.verified_samples > 0);
    assert_no_leftovers(&inst);
}

/// `mimu publish` of `samples` simulated samples at `rate_hz` (0: unpaced), one sample
/// a message, to the one subscriber the test opens itself.
fn single_subscriber_publisher(
    dir: &std::path::Path,
    inst: &str,
    rate_hz: u32,
    samples: u32,
    summary: &std::path::Path,
) -> Kid {
    let (rate, samples) = (rate_hz.to_string(), samples.to_string());
    Kid::spawn(
        dir,
        "publisher",
        &[
            "publish",
            "--instance",
            inst,
            "--rate-hz",
            &rate,
            "--samples",
            &samples,
            "--wait-subscribers",
            "1",
            "--wait-timeout",
            "30",
            "--no-pin",
            "--quiet",
            "--summary",
            summary.to_str().unwrap(),
        ],
    )
}

#[test]
fn a_subscriber_that_stops_reading_never_blocks_the_publisher_and_its_drops_are_counted() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = instance("stalled");
    let _cleanup = Cleanup(inst.clone());
    let summary_path = dir.path().join("pub.json");
    let services = Services::open(&inst, "test").unwrap();
    // Subscribed, never read: its queue fills after SUBSCRIBER_BUFFER messages.
    let stalled = services.raw_subscriber().unwrap();
    let mut publisher = single_subscriber_publisher(dir.path(), &inst, 0, 5000, &summary_path);
    // Undelivered messages are a fault of the stream: exit 3.
    publisher.wait_exit(Duration::from_secs(60), 3);
    let p: PublisherSummary = summary::read(&summary_path).unwrap();
    assert_eq!(p.samples_published, 5000);
    let queue = mimu::pipeline::service::SUBSCRIBER_BUFFER as u64;
    // Every message beyond the queue (and the end marker) was refused and counted.
    assert!(p.undelivered_messages >= 5000 - queue, "{p:?}");
    // A subscriber that never read has not taken its side of the connection, so
    // iceoryx2 cannot name it: the total counts it as unattributed.
    assert!(p.undelivered_by_subscriber.is_empty(), "{p:?}");
    let unattributed = p.undelivered_messages;
    pipeline_common::assert_fault(&p, "unattributed raw messages", |f| {
        matches!(f, Fault::Delivery(DeliveryFault::UndeliveredUnattributed { stream, messages })
            if stream == "raw" && *messages == unattributed)
    });
    assert!(!p.end_of_stream_delivered);
    drop(stalled);
    drop(services);
    assert_no_leftovers(&inst);
}

#[test]
fn a_publisher_held_up_catches_up_in_paced_bursts_and_accounts_for_every_sample() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = instance("held");
    let _cleanup = Cleanup(inst.clone());
    let summary_path = dir.path().join("pub.json");
    let services = Services::open(&inst, "test").unwrap();
    let reader = services.raw_subscriber().unwrap();
    let mut publisher = single_subscriber_publisher(dir.path(), &inst, 10000, 12000, &summary_path);
    let watchdog = Instant::now() + Duration::from_secs(60);
    let (mut received, mut held) = (0u64, false);
    'stream: loop {
        while let Ok(Some(s)) = reader.receive() {
            let h = s.payload().header;
            if h.flags & mimu::wire::FLAG_END_OF_STREAM != 0 {
                break 'stream;
            }
            received += h.count as u64;
            if received >= 2_000 && !held {
                // Hold the publisher up for 3 000 sample periods (3× a queue).
                held = true;
                publisher.signal(libc::SIGSTOP);
                std::thread::sleep(Duration::from_millis(300));
                publisher.signal(libc::SIGCONT);
            }
        }
        assert!(Instant::now() < watchdog, "the stream never ended");
        std::thread::sleep(Duration::from_micros(50));
    }
    publisher.wait_ok(Duration::from_secs(30));
    drop(reader);
    drop(services);
    let p: PublisherSummary = summary::read(&summary_path).unwrap();
    assert_eq!(p.samples_published, 12_000);
    // The backlog went out in bursts of CATCH_UP_BURST messages with pauses between.
    let backlog = 3_000 / mimu::pipeline::pacing::CATCH_UP_BURST as u64;
    assert!(p.catch_up_pauses >= backlog / 2, "{p:?}");
    assert!(p.max_late_ns >= 250_000_000, "{p:?}");
    // Every sample is either received or counted as undelivered (batch 1).
    assert_eq!(received + p.undelivered_messages, 12_000, "{p:?}");
    assert_no_leftovers(&inst);
}

#[test]
fn the_shared_memory_of_a_crashed_run_is_cleaned_up_by_the_next_run() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("crash");
    let _cleanup = Cleanup(inst.clone());
    let coeffs = d.join("c.toml");
    ImuTruth::default_unit()
        .exact_coefficients()
        .unwrap()
        .write(&coeffs)
        .unwrap();
    let c = coeffs.to_str().unwrap();
    let common = ["--instance", inst.as_str(), "--no-pin", "--quiet"];
    let mut kids = vec![
        Kid::spawn(
            d,
            "monitor",
            &[&["monitor", "--coeffs", c, "--wait", "event"][..], &common].concat(),
        ),
        Kid::spawn(
            d,
            "compensator",
            &[
                &["compensate", "--coeffs", c, "--wait", "event"][..],
                &common,
            ]
            .concat(),
        ),
    ];
    let services = Services::open(&inst, "test").unwrap();
    kids.push(Kid::spawn(
        d,
        "publisher",
        &[
            &["publish", "--rate-hz", "2000", "--duration", "60"][..],
            &common,
        ]
        .concat(),
    ));
    wait_for_sequence(&services, 500);
    drop(services);
    // A crash: every process dies at once, nobody cleans up.
    for k in kids.iter_mut() {
        k.kill();
    }
    assert!(
        !mimu::pipeline::service::leftover_files(&inst).is_empty(),
        "a crash should leave files behind"
    );
    // The next run on the same instance starts cleanly and leaves nothing.
    let mut chain = mimu::pipeline::run::ChainConfig::new(
        &pipeline_common::exe(),
        &inst,
        mimu::kernel::Method::Direct,
        &coeffs,
        d,
    );
    chain.duration = None;
    chain.samples = Some(1000);
    chain.rate_hz = 2000.0;
    chain.cores = mimu::pipeline::run::Cores {
        publisher: None,
        compensator: None,
        monitor: None,
    };
    chain.compensator_wait = mimu::pipeline::WaitMode::Event;
    chain.monitor_wait = Some(mimu::pipeline::WaitMode::Event);
    let s = mimu::pipeline::run::run_chain(&chain).unwrap();
    assert_eq!(s.samples_received(), 1000);
    assert_eq!(s.samples_lost(), 0);
    assert_eq!(s.leftover_files, 0);
    assert_no_leftovers(&inst);
}
