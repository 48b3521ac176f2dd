//! `mimu record` in a real chain (monitor, recorder, compensator, publisher as four
//! processes over iceoryx2): the MCAP file it writes is read back with the `mcap`
//! crate's reader and the library's CDR decoder (`mimu::io::cdr::decode_imu`, tested
//! against the hand-computed layout in its unit tests), and holds one `sensor_msgs/msg/Imu`
//! message per sample the monitor received.

use crate::pipeline_common;

use mimu::io::cdr::{decode_imu, imu_encoded_len};
use mimu::pipeline::service::Services;
use pipeline_common::{serial, spawn_role, strs, wait_until, Cleanup, Kid};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(120);

/// The `compression` of every chunk of a finished file (from its chunk indexes), and
/// how many chunks it has.
fn chunk_compressions(summary: &mcap::Summary) -> (std::collections::BTreeSet<String>, usize) {
    let c = &summary.chunk_indexes;
    (c.iter().map(|i| i.compression.clone()).collect(), c.len())
}
const SAMPLES: u64 = 5000;

#[test]
fn record_writes_one_imu_message_per_sample_the_monitor_received() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = pipeline_common::instance("record");
    let _cleanup = Cleanup(inst.clone());
    let (mj, rj, out) = (d.join("m.json"), d.join("r.json"), d.join("run.mcap"));
    let mut monitor = spawn_role(
        d,
        "monitor",
        "monitor",
        &inst,
        &["--summary", mj.to_str().unwrap()],
    );
    let record_args = [
        "record",
        "--instance",
        &inst,
        "--wait",
        "event",
        "-o",
        out.to_str().unwrap(),
        "--summary",
        rj.to_str().unwrap(),
    ];
    let mut recorder = Kid::spawn(d, "record", &record_args);
    // Both corrected subscribers must be there before the compensator sends.
    let services = Services::open(&inst, "test").unwrap();
    wait_until(WATCHDOG, "monitor and recorder subscribed", || {
        services.corrected_subscribers() >= 2
    });
    drop(services);
    let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &[]);
    let samples = SAMPLES.to_string();
    let publish = pipeline_common::role_args(
        "publish",
        &inst,
        &[
            "--samples",
            &samples,
            "--rate-hz",
            "5000",
            "--batch",
            "10",
            "--wait-subscribers",
            "2",
        ],
    );
    let mut publisher = Kid::spawn(d, "publisher", &strs(&publish));
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    monitor.wait_ok(WATCHDOG);
    recorder.wait_ok(WATCHDOG);

    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&mj).unwrap()).unwrap();
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&rj).unwrap()).unwrap();
    let received = m["samples_received"].as_u64().unwrap();
    assert_eq!(received, SAMPLES, "the chain lost samples: {m}");
    assert_eq!(r["messages_written"].as_u64(), Some(received), "{r}");
    assert_eq!(r["samples_lost"].as_u64(), Some(0), "{r}");
    assert_eq!(r["end_of_stream_seen"].as_bool(), Some(true), "{r}");
    assert!(recorder
        .stdout_text()
        .contains(&format!("recorded {received} messages")));

    // The file, read back with the mcap crate.
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(r["file_bytes"].as_u64(), Some(bytes.len() as u64));
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.channels.len(), 1);
    let channel = summary.channels.values().next().unwrap();
    assert_eq!(channel.topic, format!("/mimu/{inst}/imu"));
    assert_eq!(channel.message_encoding, "cdr");
    let schema = channel.schema.as_ref().expect("a schema");
    assert_eq!(schema.name, "sensor_msgs/msg/Imu");
    assert_eq!(schema.encoding, "ros2msg");
    assert!(std::str::from_utf8(&schema.data)
        .unwrap()
        .contains("MSG: std_msgs/msg/Header"));
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, received);
    // The default is zstd, as rosbag2 writes.
    let (kinds, chunks) = chunk_compressions(&summary);
    assert!(
        chunks > 0 && kinds == ["zstd".to_string()].into(),
        "{kinds:?}"
    );
    assert_eq!(r["compression"].as_str(), Some("zstd"), "{r}");

    let mut count = 0u64;
    let mut last_ns = 0u64;
    for (i, message) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
        let message = message.unwrap();
        let imu = decode_imu(&message.data).unwrap();
        let stamp_ns = imu.stamp_ns;
        assert_eq!(message.log_time, stamp_ns, "log time = header.stamp");
        assert_eq!(
            message.sequence, i as u32,
            "one message per sample, in order"
        );
        assert!(i == 0 || stamp_ns > last_ns, "stamps increase: message {i}");
        last_ns = stamp_ns;
        assert_eq!(imu.frame_id, "mimu_body");
        // A clean simulated stream: no sample flagged.
        assert!(!imu.angular_velocity_invalid && !imu.linear_acceleration_invalid);
        // No trailing bytes, and the orientation marked unavailable: -1 right after
        // the quaternion, 33 float64 before the end.
        let len = message.data.len();
        assert_eq!(len, imu_encoded_len(imu.frame_id.len()));
        assert_eq!(
            message.data[len - 33 * 8..len - 32 * 8],
            (-1.0f64).to_le_bytes()
        );
        let values = imu
            .angular_velocity_rad_s
            .iter()
            .chain(&imu.linear_acceleration_m_s2);
        assert!(values.clone().all(|v| v.is_finite()), "{imu:?}");
        // f32 on the wire, widened exactly.
        assert!(values.clone().all(|&v| v as f32 as f64 == v), "{imu:?}");
        // Specific force magnitude: ~1 g at rest, a few g at most on the simulated
        // turntable trajectory.
        let f = imu
            .linear_acceleration_m_s2
            .iter()
            .map(|a| a * a)
            .sum::<f64>()
            .sqrt();
        assert!((0.5..100.0).contains(&f), "|f| = {f} m/s²: {imu:?}");
        count += 1;
    }
    assert_eq!(count, received);
}

#[test]
fn a_stopped_recording_is_a_valid_empty_file() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = pipeline_common::instance("record-stop");
    let _cleanup = Cleanup(inst.clone());
    let out = dir.path().join("empty.mcap");
    let mut recorder = Kid::spawn(
        dir.path(),
        "record",
        &["record", "--instance", &inst, "-o", out.to_str().unwrap()],
    );
    let services = Services::open(&inst, "test").unwrap();
    wait_until(WATCHDOG, "recorder subscribed", || {
        services.corrected_subscribers() >= 1
    });
    drop(services);
    recorder.signal(libc::SIGINT);
    // Nothing arrived: nothing lost, exit 0, and the file is finished.
    recorder.wait_ok(WATCHDOG);
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.stats.unwrap().message_count, 0);
    assert_eq!(summary.channels.len(), 1);
    assert!(recorder
        .stdout_text()
        .contains("stopped before the end of the stream"));
}

#[test]
fn a_recorder_that_joins_late_counts_what_it_missed_and_exits_3_unless_allowed() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = pipeline_common::instance("record-late");
    let _cleanup = Cleanup(inst.clone());
    let mut monitor = spawn_role(d, "monitor", "monitor", &inst, &[]);
    let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &[]);
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &inst,
        &["--rate-hz", "2000", "--batch", "10", "--duration", "3"],
    );
    let services = Services::open(&inst, "test").unwrap();
    pipeline_common::wait_for_sequence(&services, 1000);
    drop(services);
    let (strict_json, lenient_json) = (d.join("strict.json"), d.join("lenient.json"));
    let (strict_out, lenient_out) = (d.join("strict.mcap"), d.join("lenient.mcap"));
    let mut strict = Kid::spawn(
        d,
        "strict",
        &[
            "record",
            "--instance",
            &inst,
            "-o",
            strict_out.to_str().unwrap(),
            "--compression",
            "none",
            "--summary",
            strict_json.to_str().unwrap(),
        ],
    );
    let mut lenient = Kid::spawn(
        d,
        "lenient",
        &[
            "record",
            "--instance",
            &inst,
            "-o",
            lenient_out.to_str().unwrap(),
            "--summary",
            lenient_json.to_str().unwrap(),
            "--allow-loss",
        ],
    );
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    monitor.wait_ok(WATCHDOG);
    strict.wait_exit(WATCHDOG, pipeline_common::LOSS);
    lenient.wait_ok(WATCHDOG);
    assert!(
        strict.stderr_text().contains("sample(s) lost"),
        "{}",
        strict.stderr_text()
    );
    for (json, out) in [(&strict_json, &strict_out), (&lenient_json, &lenient_out)] {
        let r: serde_json::Value = serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap();
        let first = r["first_seq"].as_u64().expect("something recorded");
        let written = r["messages_written"].as_u64().unwrap();
        assert!(first >= 1000, "{r}");
        // Everything before the first sample seen is counted lost, the rest is in the
        // file: together, the whole stream.
        assert_eq!(r["samples_lost"].as_u64(), Some(first), "{r}");
        assert_eq!(r["stream_samples"].as_u64(), Some(first + written), "{r}");
        let bytes = std::fs::read(out).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let (kinds, _) = chunk_compressions(&summary);
        let want = if json == &strict_json { "" } else { "zstd" };
        assert_eq!(kinds, [want.to_string()].into(), "{}", out.display());
        assert_eq!(summary.stats.unwrap().message_count, written);
        let seq0 = mcap::MessageStream::new(&bytes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .sequence;
        assert_eq!(
            seq0 as u64, first,
            "the first message is the first sample seen"
        );
    }
}

#[test]
fn record_raw_writes_the_raw_stream_beside_the_corrected_one_sample_for_sample() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = pipeline_common::instance("record-raw");
    let _cleanup = Cleanup(inst.clone());
    let (rj, out) = (d.join("r.json"), d.join("raw.mcap"));
    let (o, r) = (out.to_str().unwrap(), rj.to_str().unwrap());
    let record_args = [
        "record",
        "--instance",
        &inst,
        "--raw",
        "--compression",
        "lz4",
        "-o",
        o,
        "--summary",
        r,
    ];
    let mut recorder = Kid::spawn(d, "record", &record_args);
    let services = Services::open(&inst, "test").unwrap();
    wait_until(WATCHDOG, "recorder subscribed to both streams", || {
        services.corrected_subscribers() >= 1 && services.raw_subscribers() >= 1
    });
    drop(services);
    let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &[]);
    let args = [
        "--samples",
        "3000",
        "--rate-hz",
        "5000",
        "--batch",
        "10",
        "--wait-subscribers",
        "2",
    ];
    let mut publisher = spawn_role(d, "publisher", "publish", &inst, &args);
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    recorder.wait_ok(WATCHDOG);

    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&rj).unwrap()).unwrap();
    assert_eq!(r["messages_written"].as_u64(), Some(3000), "{r}");
    assert_eq!(r["raw"]["messages_written"].as_u64(), Some(3000), "{r}");
    assert_eq!(r["raw"]["samples_lost"].as_u64(), Some(0), "{r}");
    assert_eq!(r["raw"]["end_of_stream_seen"].as_bool(), Some(true), "{r}");

    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let (kinds, chunks) = chunk_compressions(&summary);
    assert!(
        chunks > 0 && kinds == ["lz4".to_string()].into(),
        "{kinds:?}"
    );
    let topic_of = |id: u16| summary.channels[&id].topic.clone();
    let raw_topic = format!("/mimu/{inst}/imu_raw");
    let raw_channel = summary.channels.values().find(|c| c.topic == raw_topic);
    let scale = &raw_channel.expect("a raw channel").metadata;
    assert!(
        scale.contains_key("mimu.gyro_scale_rad_s_per_raw"),
        "{scale:?}"
    );
    // Sample by sample: the corrected value is the f64 compensation of the raw one
    // (raw outputs = recorded raw / nominal scale), to f32 precision.
    let coeffs = mimu::pipeline::coeffs_source::CoeffsSource::SimulatedDefault
        .load()
        .unwrap();
    let (gs, as_) = mimu::kernel::WIRE_SCALE;
    let (mut raw, mut corrected) = (Vec::new(), Vec::new());
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let imu = decode_imu(&message.data).unwrap();
        let values = (
            imu.stamp_ns,
            imu.angular_velocity_rad_s,
            imu.linear_acceleration_m_s2,
        );
        if topic_of(message.channel.id) == raw_topic {
            raw.push(values);
        } else {
            corrected.push(values);
        }
    }
    assert_eq!((raw.len(), corrected.len()), (3000, 3000));
    for (i, (n, x)) in raw.iter().zip(&corrected).enumerate() {
        assert_eq!(n.0, x.0, "sample {i}: same sample time");
        let g = n.1.map(|v| v / gs);
        let a = n.2.map(|v| v / as_);
        let (rg, ra) = mimu::kernel::reference::compensate_f64(
            mimu::kernel::Method::Direct,
            &coeffs,
            g,
            a,
            None,
        );
        for k in 0..3 {
            // compensate_f64 answers in rad/s and m/s² already.
            let (eg, ea) = ((x.1[k] - rg[k]).abs(), (x.2[k] - ra[k]).abs());
            let tol = |v: f64| 1e-5 * (1.0 + v.abs());
            assert!(
                eg <= tol(rg[k]) && ea <= tol(ra[k]),
                "sample {i} axis {k}: {eg} {ea}"
            );
        }
    }
}
