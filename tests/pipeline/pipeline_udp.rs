//! A live sensor over UDP: `mimu send-udp` → `mimu publish --udp` → compensator →
//! monitor on loopback, with datagrams left out on purpose: the loss is reported
//! exactly, by the datagram sequence numbers at the ingest and as sample gaps at the
//! monitor. And a foreign sender written from docs/formats.md §8 alone (a plain
//! `UdpSocket` in the test, its own encoder): a second address cannot end or take the
//! stream, an end datagram's samples are published, an implausible end and samples
//! going back in time are refused and counted, and the exit codes are as documented.

use crate::pipeline_common;

use mimu::pipeline::summary::{self, MonitorSummary};
use mimu::pipeline::udp_ingest::UdpIngestSummary;
use pipeline_common::{
    check_refusals, instance, refusal, spawn_role, wait_until, Cleanup, Kid, LOSS, USAGE,
};
use std::net::UdpSocket;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(90);

#[test]
fn induced_datagram_loss_is_reported_exactly_at_the_ingest_and_at_the_monitor() {
    let _serial = pipeline_common::serial();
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

/// A datagram as docs/formats.md §8 lays it out: `MIMU`, version 1, flags, count (u16),
/// datagram_seq (u64), first_sample (u64), then per sample t_ns (u64) and six f32,
/// little-endian.
fn datagram(flags: u8, seq: u64, first: u64, samples: &[(u64, [f32; 6])]) -> Vec<u8> {
    let mut b = b"MIMU".to_vec();
    b.push(1);
    b.push(flags);
    b.extend((samples.len() as u16).to_le_bytes());
    b.extend(seq.to_le_bytes());
    b.extend(first.to_le_bytes());
    for (t, v) in samples {
        b.extend(t.to_le_bytes());
        v.iter().for_each(|x| b.extend(x.to_le_bytes()));
    }
    b
}

/// Sample `i` of the foreign sender's stream: 1 kHz from t = 1 s, values in sensor
/// units (°/s, g) well inside the default unit's range.
fn sample(i: u64) -> (u64, [f32; 6]) {
    let x = (i % 100) as f32 * 0.01;
    (1_000_000_000 + i * 1_000_000, [x, -x, 0.5, 0.01, 0.02, 1.0])
}

fn samples(from: u64, n: u64) -> Vec<(u64, [f32; 6])> {
    (from..from + n).map(sample).collect()
}

/// A free loopback address (taken and released; nothing else here uses it).
fn free_addr() -> String {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.local_addr().unwrap().to_string()
}

/// Monitor, compensator and `publish --udp` on `addr`, listening; their summaries
/// (ingest, monitor) go to `dir`.
fn udp_chain(dir: &std::path::Path, inst: &str, addr: &str) -> [Kid; 3] {
    let (pj, mj) = (dir.join("p.json"), dir.join("m.json"));
    let monitor = spawn_role(
        dir,
        "monitor",
        "monitor",
        inst,
        &["--summary", mj.to_str().unwrap()],
    );
    let compensator = spawn_role(dir, "compensator", "compensate", inst, &[]);
    let pj = pj.to_str().unwrap();
    let args = ["--udp", addr, "--idle-timeout", "20", "--summary", pj];
    let ingest = spawn_role(dir, "ingest", "publish", inst, &args);
    wait_until(WATCHDOG, "the ingest to listen", || {
        ingest.stderr_text().contains("receiving datagrams on")
    });
    [monitor, compensator, ingest]
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Defect: any datagram from any address was taken on its numbers alone (a 24-byte
/// end datagram from another port ended a 1 000-sample stream at 500, every role exit
/// 0; one numbered ahead took the stream over), and the samples of an end datagram
/// were never published though §8 allows them (the ingest said `lost 0`, the monitor
/// lost them).
#[test]
fn a_second_sender_is_refused_and_an_end_datagrams_samples_are_published() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("udp-foreign");
    let _cleanup = Cleanup(inst.clone());
    let addr = free_addr();
    let [mut monitor, mut compensator, mut ingest] = udp_chain(d, &inst, &addr);
    let (sensor, intruder) = (
        UdpSocket::bind("127.0.0.1:0").unwrap(),
        UdpSocket::bind("127.0.0.1:0").unwrap(),
    );
    let pause = || std::thread::sleep(Duration::from_millis(2));
    // 1 000 samples in 20 datagrams of 50; the last one is the end, with its samples.
    for seq in 0..20u64 {
        if seq == 10 {
            // An end at 500 and a datagram numbered far ahead, from another port.
            intruder.send_to(&datagram(1, 10, 500, &[]), &addr).unwrap();
            intruder
                .send_to(&datagram(0, 100, 9_000, &samples(9_000, 50)), &addr)
                .unwrap();
            pause();
        }
        let flags = u8::from(seq == 19);
        let bytes = datagram(flags, seq, seq * 50, &samples(seq * 50, 50));
        sensor.send_to(&bytes, &addr).unwrap();
        pause();
    }
    // The stream is clean downstream; the ingest refused input: exit 3.
    monitor.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    ingest.wait_exit(WATCHDOG, LOSS);
    let (p, m) = (json(&d.join("p.json")), json(&d.join("m.json")));
    assert_eq!(p["samples_published"], 1000, "{p}");
    assert_eq!(p["stream_samples"], 1000, "{p}");
    assert_eq!(p["end_received"], true, "{p}");
    assert_eq!(p["datagrams"]["foreign"], 2, "{p}");
    assert_eq!(p["datagrams"]["lost"], 0, "{p}");
    assert_eq!(p["sender"], sensor.local_addr().unwrap().to_string(), "{p}");
    assert_eq!(
        (m["samples_received"].as_u64(), m["samples_lost"].as_u64()),
        (Some(1000), Some(0)),
        "{m}"
    );
    let err = ingest.stderr_text();
    assert!(
        err.contains("2 UDP datagram(s) from another address"),
        "{err}"
    );
    pipeline_common::assert_no_leftovers(&inst);
}

/// Defect: an end whose total is behind what arrived ended the stream, and sample
/// times going backwards were accepted (and recorded, so that `mimu publish --replay`
/// refused mimu's own recording). Both are refused and counted now; the refused
/// samples are the monitor's only loss.
#[test]
fn an_implausible_end_and_times_going_back_are_refused_and_counted() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("udp-order");
    let _cleanup = Cleanup(inst.clone());
    let addr = free_addr();
    let [mut monitor, mut compensator, mut ingest] = udp_chain(d, &inst, &addr);
    let sensor = UdpSocket::bind("127.0.0.1:0").unwrap();
    let send = |b: Vec<u8>| {
        sensor.send_to(&b, &addr).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    };
    for seq in 0..10u64 {
        let mut s = samples(seq * 20, 20);
        if seq == 4 {
            s[7].0 = s[3].0; // sample 87 goes back to sample 83's time
            s[8].0 -= 5_000_000; // and 88 to before it
        }
        // Datagram number 6 is the implausible end, sent after the sixth.
        let number = if seq > 5 { seq + 1 } else { seq };
        send(datagram(0, number, seq * 20, &s));
        if seq == 5 {
            send(datagram(1, 6, 40, &[])); // an end at 40 after 120 samples: ignored
            send(b"MIMU\x01\x00".to_vec()); // malformed: 6 bytes
        }
    }
    send(datagram(1, 11, 200, &[]));
    monitor.wait_exit(WATCHDOG, LOSS);
    compensator.wait_exit(WATCHDOG, LOSS);
    ingest.wait_exit(WATCHDOG, LOSS);
    let (p, m) = (json(&d.join("p.json")), json(&d.join("m.json")));
    assert_eq!(p["implausible_ends"], 1, "{p}");
    assert_eq!(p["samples_time_not_increasing"], 2, "{p}");
    assert_eq!(p["datagrams"]["malformed"], 1, "{p}");
    // Datagram 6 was the implausible end (its number used), so none is lost.
    assert_eq!(
        (p["datagrams"]["lost"].as_u64(), p["end_received"].as_bool()),
        (Some(0), Some(true)),
        "{p}"
    );
    assert_eq!(p["samples_published"], 198, "{p}");
    assert_eq!(
        (m["samples_received"].as_u64(), m["samples_lost"].as_u64()),
        (Some(198), Some(2)),
        "{m}"
    );
    pipeline_common::assert_no_leftovers(&inst);
}

/// Defect: port 99999 exited 1 (an error opening the socket), not 2; `--batch` was
/// ignored with `--udp` without a word.
#[test]
fn a_bad_udp_address_and_batch_with_udp_are_usage_errors() {
    check_refusals(&[
        refusal(
            &["publish", "--udp", "127.0.0.1:99999"],
            USAGE,
            "port `99999`",
        ),
        refusal(&["publish", "--udp", "127.0.0.1"], USAGE, "not ADDR:PORT"),
        refusal(
            &["publish", "--udp", "127.0.0.1:5600", "--batch", "8"],
            USAGE,
            "--batch",
        ),
        refusal(
            &["send-udp", "--to", "localhost:70000"],
            USAGE,
            "port `70000`",
        ),
    ]);
}
