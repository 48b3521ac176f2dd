//! `mimu bridge` on one host, over TCP on the loopback interface: instance `a`
//! (publisher, compensator, exporter) carried into instance `b` (importer, monitor)
//! with `--remote-instance`, every sample accounted for; and the importer facing
//! hostile messages put straight on its keys with Zenoh: refused, counted, never
//! published, and it keeps running.

#![cfg(feature = "bridge")]

use crate::bridge_common;
use crate::pipeline_common;

use bridge_common::{
    free_port, read_json, spawn_exporter, spawn_importer, stream, Across, Crossed, Crossing,
};
use mimu::pipeline::service::Services;
use mimu::wire::FLAG_END_OF_STREAM;
use pipeline_common::{assert_no_leftovers, instance, spawn_role, Cleanup, Kid, LOSS};
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

const WATCHDOG: Duration = Duration::from_secs(90);

#[test]
fn every_sample_crosses_the_bridge_and_is_accounted_for() {
    let _one_at_a_time = pipeline_common::serial();
    let x = Across::new("br");
    let (a, b) = (x.a.clone(), x.b.clone());
    const SAMPLES: u64 = 6_000;
    // Two raw subscribers: the compensator and the exporter (which subscribes once the
    // importer, which waits for the monitor, is there).
    let Crossed {
        monitor: m,
        export: e,
        import: i,
        publisher: pubs,
    } = Crossing {
        across: &x,
        streams: "corrected",
        exporter_extra: &["--export", "raw"],
        importer_extra: &[],
        samples: SAMPLES,
        batch: "7",
    }
    .run(WATCHDOG);
    assert_eq!(m["samples_received"], SAMPLES, "{m}");
    assert_eq!(m["samples_lost"], 0, "{m}");
    assert_eq!(m["stream_samples"], SAMPLES, "{m}");
    assert_eq!(m["out_of_order_messages"], 0, "{m}");
    // The raw stream crossed too, ahead of its corrected twins: every batch checked
    // against the f64 reference.
    assert_eq!(m["verified_samples"], SAMPLES, "{m}");
    assert_eq!(m["mismatched_samples"], 0, "{m}");
    assert_eq!(m["concurrent_corrected_publishers"], 1, "{m}");

    for kind in ["corrected", "raw"] {
        let (es, is) = (stream(&e, kind), stream(&i, kind));
        assert_eq!(es["samples_forwarded"], SAMPLES, "{e}");
        assert_eq!(es["end_markers_forwarded"], 1, "{e}");
        assert_eq!(es["put_errors"], 0, "{e}");
        assert_eq!(es["accounting"]["samples_lost"], 0, "{e}");
        assert_eq!(is["samples_published"], SAMPLES, "{i}");
        assert_eq!(
            is["messages_arrived"],
            es["messages_forwarded"].as_u64().unwrap() + 1
        );
        assert_eq!(is["accounting"]["samples_lost"], 0, "{i}");
        assert_eq!(is["undelivered_messages"], 0, "{i}");
        assert_eq!(is["end_of_stream_delivered"], true, "{i}");
        assert_eq!(is["key_expr"], format!("mimu/{a}/{kind}"));
        assert_eq!(is["service"], format!("mimu/{b}/{kind}"));
    }
    assert_eq!(pubs["undelivered_messages"], 0, "{pubs}");
    assert_no_leftovers(&a);
    assert_no_leftovers(&b);
}

/// A corrected batch with this header, packed as the exporter puts it.
fn corrected(first_seq: u64, count: u32, flags: u32) -> Vec<u8> {
    let mut batch = mimu::bridge::payload::zeroed_corrected();
    batch.header.first_seq = first_seq;
    batch.header.count = count;
    batch.header.flags = flags;
    batch.header.stream_id = 0x5eed;
    mimu::bridge::payload::packed_corrected(&batch)
}

fn raw_end(total: u64) -> Vec<u8> {
    let mut batch = mimu::bridge::payload::zeroed_raw();
    batch.header.first_seq = total;
    batch.header.flags = FLAG_END_OF_STREAM;
    batch.header.stream_id = 0x5eed;
    mimu::bridge::payload::packed_raw(&batch)
}

#[test]
fn hostile_messages_are_refused_counted_and_never_published() {
    let _one_at_a_time = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let b = instance("brh");
    let _clean = Cleanup(b.clone());
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let report = d.join("import.json");
    // A local reader of what the importer publishes.
    let services = Services::open(&b, "hostile-test").unwrap();
    let reader = services.corrected_subscriber().unwrap();
    let mut importer = Kid::spawn(
        d,
        "importer",
        &[
            "bridge",
            "--instance",
            &b,
            "--import",
            "corrected,raw",
            "--listen",
            &endpoint,
            "--no-scouting",
            "--wait-subscribers",
            "0",
            "--report",
            &report.display().to_string(),
        ],
    );

    let mut config = zenoh::Config::default();
    config.insert_json5("mode", r#""peer""#).unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    config
        .insert_json5("connect/endpoints", &format!(r#"["{endpoint}"]"#))
        .unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let key = format!("mimu/{b}/corrected");
    // Block, as the exporter: with Zenoh's default (Drop) a loaded machine may drop
    // these back-to-back puts before they leave this process.
    let put = session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Block)
        .wait()
        .unwrap();
    let deadline = Instant::now() + WATCHDOG;
    while !put.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < deadline, "the importer never subscribed");
        assert!(
            importer.running(),
            "the importer died: {}",
            importer.stderr_text()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let good = corrected(0, 3, 0);
    put.put(vec![0u8; 100]).wait().unwrap(); // too short
    assert_eq!(good.len(), 128 + 3 * 33, "a packed corrected batch of 3");
    put.put(good[..good.len() - 1].to_vec()).wait().unwrap(); // one byte short
    let mut long = good.clone();
    long.push(0);
    put.put(long).wait().unwrap(); // one byte too many
    let mut lying = good.clone();
    lying[16..20].copy_from_slice(&1024u32.to_ne_bytes());
    put.put(lying).wait().unwrap(); // a valid count of 1024 on 3 samples' bytes
    put.put(corrected(0, 5000, 0)).wait().unwrap(); // count beyond a batch (full length)
    put.put(corrected(0, 1, 1 << 30)).wait().unwrap(); // unknown flag
    put.put(corrected(u64::MAX, 4, 0)).wait().unwrap(); // sequence overflows
    put.delete().wait().unwrap(); // not a put
    session
        .put(format!("mimu/{b}/bogus"), good.clone())
        .congestion_control(CongestionControl::Block)
        .wait()
        .unwrap(); // not a stream
                   // Still running: a valid batch and the end markers go through.
    put.put(good.clone()).wait().unwrap();
    put.put(corrected(3, 0, FLAG_END_OF_STREAM)).wait().unwrap();
    let raw = session
        .declare_publisher(format!("mimu/{b}/raw"))
        .congestion_control(CongestionControl::Block)
        .wait()
        .unwrap();
    raw.put(raw_end(0)).wait().unwrap();

    let mut seen = Vec::new();
    let deadline = Instant::now() + WATCHDOG;
    while !seen.iter().any(|&(_, _, f)| f & FLAG_END_OF_STREAM != 0) {
        assert!(Instant::now() < deadline, "nothing published: {seen:?}");
        while let Ok(Some(s)) = reader.receive() {
            let h = s.payload().header;
            seen.push((h.first_seq, h.count, h.flags));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(reader);
    // Refused messages make the stream untrusted: exit 3.
    importer.wait_exit(WATCHDOG, LOSS);
    // Only the valid batch and the end marker were published.
    seen.dedup();
    assert_eq!(seen, vec![(0, 3, 0), (3, 0, FLAG_END_OF_STREAM)]);

    let r = read_json(&report);
    let c = stream(&r, "corrected");
    assert_eq!(c["wrong_size_messages"], 4, "{r}");
    assert_eq!(c["accounting"]["faults"]["malformed_messages"], 3, "{r}");
    assert_eq!(c["messages_published"], 1, "{r}");
    assert_eq!(c["samples_published"], 3, "{r}");
    assert_eq!(c["accounting"]["samples_received"], 3, "{r}");
    assert_eq!(c["accounting"]["end_of_stream_seen"], true, "{r}");
    // Every put arrived and was classified once (the deletion counted apart).
    assert_eq!(c["messages_arrived"], 10, "{r}");
    assert_eq!(r["not_put_messages"], 1, "{r}");
    assert_eq!(r["unknown_key_messages"], 1, "{r}");
    let stderr = importer.stderr_text();
    assert!(
        stderr.contains("100 bytes, shorter than the 128-byte header"),
        "{stderr}"
    );
    assert!(stderr.contains("refused"), "{stderr}");
    drop((put, raw, session, importer, services));
    assert_no_leftovers(&b);
}

#[test]
fn a_killed_exporter_ends_the_far_stream_as_cut_short() {
    let _one_at_a_time = pipeline_common::serial();
    let x = Across::new("bk");
    let (d, a, b) = (x.d(), x.a.clone(), x.b.clone());
    let (endpoint, p) = (x.endpoint.clone(), |name: &str| x.file(name));
    let mut monitor = x.far_monitor(&["--verify-every", "0"]);
    // Two local readers: the monitor and this test's.
    let mut importer = spawn_importer(
        d,
        &a,
        &b,
        "corrected",
        &endpoint,
        &["--wait-subscribers", "2", "--report", &p("import.json")],
    );
    let mut exporter = spawn_exporter(d, &a, "corrected", &endpoint, &[]);
    let mut compensator = spawn_role(d, "compensator", "compensate", &a, &[]);
    // The compensator and the exporter's corrected subscription make the publisher start:
    // it waits for one raw subscriber only (the exporter takes corrected alone).
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &a,
        &[
            "--rate-hz",
            "2000",
            "--batch",
            "10",
            "--duration",
            "120",
            "--wait-subscribers",
            "1",
        ],
    );
    // Samples are flowing on b once a reader of our own sees some.
    let services = Services::open(&b, "kill-test").unwrap();
    let reader = services.corrected_subscriber().unwrap();
    let mut seen = 0u64;
    pipeline_common::wait_until(WATCHDOG, "samples across the bridge", || {
        while let Ok(Some(s)) = reader.receive() {
            seen += s.payload().header.count as u64;
        }
        seen >= 200
    });
    exporter.kill();
    importer.wait_exit(WATCHDOG, LOSS);
    monitor.wait_exit(WATCHDOG, LOSS);
    drop((reader, services));
    publisher.kill();
    compensator.kill();

    let i = read_json(&d.join("import.json"));
    assert_eq!(i["exporters_lost"], 1, "{i}");
    let c = stream(&i, "corrected");
    assert_eq!(c["accounting"]["faults"]["publishers_lost"], 1, "{i}");
    assert_eq!(c["end_of_stream_delivered"], true, "{i}");
    let m = read_json(&d.join("monitor.json"));
    assert_eq!(m["publishers_lost"], 1, "{m}");
    let total = m["stream_samples"].as_u64().expect("an end marker's total");
    assert_eq!(
        m["samples_received"].as_u64().unwrap() + m["samples_lost"].as_u64().unwrap(),
        total,
        "{m}"
    );
    assert_eq!(
        c["samples_published"].as_u64(),
        m["samples_received"].as_u64(),
        "{m}"
    );
    drop((monitor, importer, exporter, compensator, publisher));
    assert_no_leftovers(&a);
    assert_no_leftovers(&b);
}

#[test]
fn bad_command_lines_are_refused_naming_what_is_wrong() {
    use pipeline_common::{check_refusals, refusal, ERROR, USAGE};
    let x = instance("brr");
    let _clean = Cleanup(x.clone());
    let zenoh_file = std::env::temp_dir().join(format!("{x}-missing.json5"));
    let zenoh_file = zenoh_file.display().to_string();
    let e = |extra: &[&str]| {
        let mut a = vec![
            "bridge",
            "--instance",
            &x,
            "--export",
            "corrected",
            "--no-scouting",
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let rows = [
        refusal(
            &pipeline_common::strs(&e(&["--connect", "127.0.0.1:7447"])),
            ERROR,
            "e.g. tcp/192.168.1.20:7447 or tls/host.lab:7447 (--connect)",
        ),
        refusal(
            &pipeline_common::strs(&e(&["--listen", "quic/127.0.0.1:7447"])),
            ERROR,
            "quic",
        ),
        refusal(
            &pipeline_common::strs(&e(&["--zenoh-config", &zenoh_file])),
            ERROR,
            "Zenoh configuration",
        ),
        refusal(
            &[
                "bridge",
                "--instance",
                &x,
                "--import",
                "corrected",
                "--mode",
                "client",
                "--no-scouting",
            ],
            ERROR,
            "e.g. tcp/ROUTER:7447, or leave scouting on to find one (--connect)",
        ),
        refusal(
            &[
                "bridge",
                "--instance",
                "a/b",
                "--export",
                "corrected",
                "--no-scouting",
            ],
            ERROR,
            "--instance",
        ),
        refusal(
            &["bridge", "--export", "everything"],
            USAGE,
            "unknown stream `everything`",
        ),
        refusal(
            &["bridge", "--export", "corrected", "--import", "raw"],
            USAGE,
            "cannot be used with",
        ),
        refusal(
            &["bridge", "--export", "corrected", "--remote-instance", "a"],
            USAGE,
            "--import",
        ),
        refusal(
            &["bridge", "--mode", "router", "--export", "corrected"],
            USAGE,
            "expected peer or client",
        ),
        refusal(&["bridge", "--instance", &x], USAGE, "--export"),
        refusal(&["bridge", "probe", "--instance", &x], USAGE, "--send"),
        refusal(
            &["bridge", "probe", "--send", "--batch", "2000"],
            USAGE,
            "1 ..= 1024",
        ),
    ];
    check_refusals(&rows);
    assert_no_leftovers(&x);
}
