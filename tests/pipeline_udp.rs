//! A live sensor over UDP: `mimu send-udp` → `mimu publish --udp` → compensator →
//! monitor on loopback, with datagrams left out on purpose: the loss is reported
//! exactly, by the datagram sequence numbers at the ingest and as sample gaps at the
//! monitor.

mod pipeline_common;

use mimu::pipeline::summary::{self, MonitorSummary};
use mimu::pipeline::udp_ingest::UdpIngestSummary;
use pipeline_common::{instance, spawn_role, wait_until, Cleanup, Kid, LOSS};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(90);

#[test]
fn induced_datagram_loss_is_reported_exactly_at_the_ingest_and_at_the_monitor() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("udp");
    let _cleanup = Cleanup(inst.clone());
    // A free loopback port (taken and released; nothing else here uses it).
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let (pj, mj) = (d.join("p.json"), d.join("m.json"));
    let mut monitor = spawn_role(
        d,
        "monitor",
        "monitor",
        &inst,
        &["--summary", mj.to_str().unwrap()],
    );
    let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &[]);
    let mut ingest = spawn_role(
        d,
        "ingest",
        "publish",
        &inst,
        &[
            "--udp",
            &addr,
            "--idle-timeout",
            "20",
            "--summary",
            pj.to_str().unwrap(),
        ],
    );
    wait_until(WATCHDOG, "the ingest to listen", || {
        ingest.stderr_text().contains("receiving datagrams on")
    });
    // 9 000 samples in 900 datagrams of 10; every 10th datagram left out: 90 datagrams,
    // 900 samples, the last datagram among them.
    let mut sender = Kid::spawn(
        d,
        "sender",
        &[
            "send-udp",
            "--to",
            &addr,
            "--rate-hz",
            "5000",
            "--samples",
            "9000",
            "--per-datagram",
            "10",
            "--drop-every",
            "10",
        ],
    );
    sender.wait_ok(WATCHDOG);
    // Lost datagrams are a fault of the stream: both report them and exit 3.
    ingest.wait_exit(WATCHDOG, LOSS);
    compensator.wait_exit(WATCHDOG, LOSS);
    monitor.wait_exit(WATCHDOG, LOSS);
    let p: UdpIngestSummary = summary::read(&pj).unwrap();
    let m: MonitorSummary = summary::read(&mj).unwrap();
    assert!(p.end_received, "{p:?}");
    assert_eq!(p.datagrams.lost, 90, "{p:?}");
    assert_eq!(p.datagrams.gaps, 90, "{p:?}");
    assert_eq!(
        p.datagrams.received, 811,
        "810 with samples and the end datagram"
    );
    assert_eq!((p.datagrams.late, p.datagrams.malformed), (0, 0));
    assert_eq!(p.samples_published, 8_100);
    assert_eq!(p.stream_samples, 9_000);
    assert_eq!(m.samples_received, 8_100, "{m:?}");
    assert_eq!(m.samples_lost, 900, "{m:?}");
    assert_eq!(m.gaps, 90);
    assert_eq!(m.largest_gap, 10);
    assert_eq!(m.mismatched_samples, 0);
    assert_eq!(m.verified_samples, 8_100);
    assert!(ingest.stderr_text().contains("90 UDP datagram(s) lost"));
    pipeline_common::assert_no_leftovers(&inst);
}
