//! `mimu publish --replay FILE.mcap` of `sensor_msgs/msg/Imu` messages (CDR, as
//! rosbag2 and `mimu record` write them) through a real `mimu compensate` process to
//! a client: every message arrives once as a sample with its `header.stamp` as sample
//! time, flagged as file time, its values the f64 reference of the message's; files
//! without an IMU channel, with several, or with a stamp going back are refused.

use crate::pipeline_common;

use mimu::coeffs::Coefficients;
use mimu::io::cdr::{encode_imu, ImuMessage, IMU_SCHEMA_NAME, IMU_SCHEMA_TEXT, MESSAGE_ENCODING};
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::Method;
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::PublisherSummary;
use mimu::raw_log::FileKind;
use mimu::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use mimu::wire::{FLAG_FILE_TIME, FLAG_SI_UNITS};
use pipeline_common::{
    check_refusals, golden, instance, refusal, serial, spawn_role, Cleanup, Received, ERROR,
};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// One IMU message: stamp and values (on a 1/4096 grid, exact in f32).
#[derive(Debug, Clone, Copy)]
struct Msg {
    stamp_ns: u64,
    gyro: [f64; 3],
    accel: [f64; 3],
}

/// `n` messages at 1 kHz from a rosbag-like epoch stamp, one 5 ms pause before
/// message `gap_at`; every value distinct from its neighbours'.
fn messages(n: usize, gap_at: usize) -> Vec<Msg> {
    let mut t = 1_700_000_000_123_456_789u64;
    (0..n)
        .map(|i| {
            if i > 0 {
                t += 1_000_000 + if i == gap_at { 4_000_000 } else { 0 };
            }
            let q = |x: f64| (x * 4096.0).round() / 4096.0;
            let x = i as f64;
            Msg {
                stamp_ns: t,
                gyro: [q(0.01 * x), q(-2.0 + 0.003 * x), q(5.0 * (0.01 * x).sin())],
                accel: [
                    q(0.5 * (0.02 * x).cos()),
                    q(-0.1 - 1e-4 * x),
                    q(9.8 + 0.002 * x),
                ],
            }
        })
        .collect()
}

/// Write an MCAP file: `imu` on each topic of `imu_topics`, and a `std_msgs/msg/String`
/// message on `/chatter` after every tenth IMU message (a channel to skip).
fn write_mcap(path: &Path, imu_topics: &[&str], imu: &[Msg]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .create(file)
        .unwrap();
    let schema = w
        .add_schema(IMU_SCHEMA_NAME, "ros2msg", IMU_SCHEMA_TEXT.as_bytes())
        .unwrap();
    let text = w
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
        .unwrap();
    let chatter = w
        .add_channel(text, "/chatter", MESSAGE_ENCODING, &BTreeMap::new())
        .unwrap();
    let channels: Vec<u16> = imu_topics
        .iter()
        .map(|t| {
            w.add_channel(schema, t, MESSAGE_ENCODING, &BTreeMap::new())
                .unwrap()
        })
        .collect();
    let mut buf = Vec::new();
    for (i, m) in imu.iter().enumerate() {
        let msg = ImuMessage {
            stamp_ns: m.stamp_ns,
            frame_id: "imu_link",
            angular_velocity_rad_s: m.gyro,
            linear_acceleration_m_s2: m.accel,
            angular_velocity_invalid: false,
            linear_acceleration_invalid: false,
        };
        encode_imu(&msg, &mut buf);
        // The bag's receive time, later than the stamp: the stamp is what plays.
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: i as u32,
            log_time: m.stamp_ns + 250_000,
            publish_time: m.stamp_ns + 250_000,
        };
        for &c in &channels {
            w.write_to_known_channel(&header(c), &buf).unwrap();
        }
        if i % 10 == 0 {
            let string = [4, 0, 0, 0, 3, 0, 0, 0, b'h', b'i', 0];
            w.write_to_known_channel(&header(chatter), &string).unwrap();
        }
    }
    w.finish().unwrap();
}

/// Replay `file` as fast as possible into a compensator with the coefficients for SI
/// input (an MCAP file's values are SI) and a test-side client.
fn replay(file: &Path) -> (Vec<Received>, PublisherSummary) {
    let (got, summary, _) = pipeline_common::replay_through_compensator_with(
        file,
        &pipeline_common::identity_si(),
        &["--as-fast-as-possible", "--batch", "64"],
    );
    (got, summary)
}

/// The largest absolute value of a 3×3 matrix or vector's entries.
fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Each message arrived once, in order, stamped with its `header.stamp`, flagged as
/// file time, and compensated as the f64 reference does to f32 rounding: 16 ε of
/// `(max|K| · 3 max|N| + max|b|) · scale`, the largest term sizes summed.
fn check(got: &[Received], sent: &[Msg]) {
    let coeffs = Coefficients::read(&pipeline_common::identity_si()).unwrap();
    assert_eq!(got.len(), sent.len(), "one sample per IMU message");
    let d = &coeffs.direct;
    let bound = |k: &nalgebra::Matrix3<f64>, b: &nalgebra::Vector3<f64>, n: &[f64; 3], s| {
        16.0 * f32::EPSILON as f64 * (max_abs(k.iter()) * 3.0 * max_abs(n) + max_abs(b.iter())) * s
    };
    for (i, (g, m)) in got.iter().zip(sent).enumerate() {
        assert_eq!((g.seq, g.sample_ns), (i as u64, m.stamp_ns), "message {i}");
        assert_ne!(g.flags & FLAG_FILE_TIME, 0, "message {i}: FLAG_FILE_TIME");
        assert_ne!(g.flags & FLAG_SI_UNITS, 0, "message {i}: FLAG_SI_UNITS");
        let (wg, wa) = compensate_f64(Method::Direct, &coeffs, m.gyro, m.accel, None);
        let tol_g = bound(&d.gyro.k, &d.gyro.bias, &m.gyro, RAD_PER_DEG);
        let tol_a = bound(&d.accel.k, &d.accel.bias, &m.accel, STANDARD_GRAVITY_M_S2);
        for k in 0..3 {
            assert!(
                (g.gyro[k] as f64 - wg[k]).abs() <= tol_g
                    && (g.accel[k] as f64 - wa[k]).abs() <= tol_a,
                "message {i} axis {k}: got {:?} {:?}, reference {wg:?} {wa:?}",
                g.gyro,
                g.accel
            );
        }
    }
}

#[test]
fn an_mcap_file_replays_every_imu_message_with_its_stamp_and_values() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bag.mcap");
    let sent = messages(2000, 777);
    write_mcap(&file, &["/imu/data"], &sent);
    let (got, summary) = replay(&file);
    check(&got, &sent);
    assert_eq!(summary.pacing, "unpaced");
    let report = summary.replay_log.expect("the summary reports the file");
    assert_eq!((report.kind, report.samples), (FileKind::Mcap, 2000));
    assert_eq!(report.first_t_ns, sent[0].stamp_ns);
    assert_eq!(report.last_t_ns, sent[1999].stamp_ns);
    assert_eq!(report.gaps.median_period_ns, 1_000_000);
    assert_eq!(report.gaps.gaps, 1);
    // IMU message 777 is file message 777 + 78 (a chatter message after IMU messages
    // 0, 10, …, 770).
    assert_eq!(report.gaps.first[0].line, 777 + 78);
    assert_eq!(report.gaps.first[0].interval_ns, 5_000_000);
    let span_s = (summary.last_publish_ns - summary.first_publish_ns) as f64 / 1e9;
    eprintln!(
        "replayed 2000 MCAP samples as fast as possible in {:.3} ms: {:.0} samples/s",
        span_s * 1e3,
        2000.0 / span_s
    );
}

/// The messages of the Python-written fixtures (tests/golden/make_compressed_mcap.py).
fn python_fixture_messages() -> Vec<Msg> {
    let q = |n: i64| n as f64 / 1024.0;
    (0..600i64)
        .map(|k| Msg {
            stamp_ns: 1_403_715_273_262_142_976 + 5_000_000 * k as u64,
            gyro: [q(k % 61 - 30), q(k % 37 - 18), q(k % 23 - 11)],
            accel: [q(k % 11 - 5), q(k % 13 - 6), q(10042 + k % 17)],
        })
        .collect()
}

/// Defect: `mimu publish --replay` refused zstd and lz4 chunks ("Unsupported
/// compression format"), the defaults of rosbag2 and of the MCAP libraries. Files
/// written by the Python `mcap-ros2-support` writer, 51 chunks each, replay whole.
#[test]
fn zstd_and_lz4_files_of_an_independent_writer_replay_every_message() {
    let sent = python_fixture_messages();
    for name in ["imu_zstd.mcap", "imu_lz4.mcap"] {
        let (got, summary) = replay(&golden(name));
        check(&got, &sent);
        let report = summary.replay_log.expect("the summary reports the file");
        assert_eq!(
            (report.kind, report.samples),
            (FileKind::Mcap, 600),
            "{name}"
        );
        assert_eq!(report.gaps.gaps, 0, "{name}");
    }
}

#[test]
fn a_recording_of_mimu_record_replays() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("replay-rec");
    let _cleanup = Cleanup(inst.clone());
    let out = d.join("run.mcap");
    let record = ["--wait", "event", "-o", out.to_str().unwrap()];
    let mut recorder = pipeline_common::Kid::spawn(
        d,
        "record",
        &[&["record", "--instance", inst.as_str()][..], &record[..]].concat(),
    );
    let services = Services::open(&inst, "test").unwrap();
    pipeline_common::wait_until(Duration::from_secs(60), "recorder subscribed", || {
        services.corrected_subscribers() >= 1
    });
    drop(services);
    let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &["--quiet"]);
    let publish = [
        "--samples",
        "1500",
        "--rate-hz",
        "2000",
        "--batch",
        "10",
        "--wait-subscribers",
        "1",
        "--quiet",
    ];
    let mut publisher = spawn_role(d, "publisher", "publish", &inst, &publish);
    publisher.wait_ok(Duration::from_secs(60));
    compensator.wait_ok(Duration::from_secs(60));
    recorder.wait_ok(Duration::from_secs(60));
    drop(_cleanup);
    drop(_serial); // replay() takes it again

    // What the file holds, by the library's own reader; then the replay of it.
    let log = mimu::io::mcap_replay::read_imu_file(&out, None, false).unwrap();
    assert_eq!(log.time_ns.len(), 1500);
    assert_eq!(log.topic, format!("/mimu/{inst}/imu"));
    let sent: Vec<Msg> = (0..1500)
        .map(|i| Msg {
            stamp_ns: log.time_ns[i],
            gyro: [0, 1, 2].map(|k| log.gyro_rad_s[k][i]),
            accel: [0, 1, 2].map(|k| log.accel_m_s2[k][i]),
        })
        .collect();
    let (got, summary) = replay(&out);
    check(&got, &sent);
    assert_eq!(summary.replay_log.unwrap().samples, 1500);
}

#[test]
fn mcap_files_without_one_imu_channel_or_with_a_stamp_going_back_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let sent = messages(30, 0);
    write_mcap(Path::new(&p("none.mcap")), &[], &sent);
    write_mcap(Path::new(&p("two.mcap")), &["/imu/a", "/imu/b"], &sent);
    let mut back = sent.clone();
    back[12].stamp_ns = back[11].stamp_ns;
    write_mcap(Path::new(&p("back.mcap")), &["/imu"], &back);
    let csv = p("log.csv");
    std::fs::write(
        &csv,
        "t_ns,gx,gy,gz,ax,ay,az\n1,0,0,0,0,0,0\n2,0,0,0,0,0,0\n",
    )
    .unwrap();
    std::fs::write(p("cut.mcap"), b"\x89MCAP0\r\n\x01\x00").unwrap();
    let (none, two, back, cut) = (p("none.mcap"), p("two.mcap"), p("back.mcap"), p("cut.mcap"));
    check_refusals(&[
        refusal(
            &["publish", "--replay", &none, "--no-pin"],
            ERROR,
            "no channel of sensor_msgs/msg/Imu in cdr messages; the file has: /chatter (std_msgs/msg/String, cdr, 3 messages)",
        )
        .once(),
        refusal(
            &["publish", "--replay", &two, "--no-pin"],
            ERROR,
            "several channels hold sensor_msgs/msg/Imu messages: /imu/a, /imu/b",
        ),
        // IMU message 12 is file message 14 (chatter after IMU messages 0 and 10).
        refusal(
            &["publish", "--replay", &back, "--no-pin"],
            ERROR,
            "message 14 (log_time ",
        )
        .once(),
        refusal(
            &["publish", "--replay", &cut, "--no-pin"],
            ERROR,
            "not a readable MCAP file",
        ),
        refusal(
            &["publish", "--replay", &two, "--topic", "/imu/c", "--no-pin"],
            ERROR,
            "no sensor_msgs/msg/Imu channel on topic `/imu/c`; the IMU topics are: /imu/a, /imu/b",
        ),
        refusal(
            &["publish", "--replay", &csv, "--topic", "/imu", "--no-pin"],
            ERROR,
            "a topic (`/imu`) chooses an MCAP file's IMU channel only",
        ),
        refusal(
            &["publish", "--replay", &back, "--rate-hz", "100", "--no-pin"],
            ERROR,
            "is a raw log",
        ),
    ]);
}
