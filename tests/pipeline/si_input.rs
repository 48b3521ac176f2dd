//! SI input end to end: a replayed EuRoC CSV carries `FLAG_SI_UNITS` on the wire; a
//! compensator refuses its samples with coefficients for the sensor's units (and a
//! stream in sensor units with the coefficients for SI input), so nothing wrong is
//! marked good; with `assets/identity-si.toml` the stream comes out as it went in, and
//! `mimu record --raw` writes the SI values unscaled, its metadata saying so.

use crate::pipeline_common;

use mimu::io::cdr::decode_imu;
use mimu::pipeline::service::Services;
use pipeline_common::{identity_si, instance, spawn_role, wait_until, Cleanup, Kid, LOSS};
use std::fmt::Write;
use std::path::Path;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(90);
const ROWS: usize = 500;

const EUROC_HEADER: &str = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";

/// Row `i` of the test's logs: 200 Hz, values on a 1/1024 grid (exact in f32) inside
/// the ADIS16448's range in SI (and the default unit's in °/s and g).
fn row(i: usize) -> (u64, [f64; 6]) {
    let q = |x: f64| (x * 1024.0).round() / 1024.0;
    let p = i as f64 * 0.02;
    let v = [
        q(0.3 * p.sin()),
        q(-0.2),
        q(0.1 * p.cos()),
        q(0.4),
        q(-0.3 * p.sin()),
        q(9.7),
    ];
    (1_403_715_273_262_142_976 + 5_000_000 * i as u64, v)
}

fn write_log(path: &Path, header: &str) {
    let mut text = format!("{header}\n");
    for i in 0..ROWS {
        let (t, v) = row(i);
        let _ = write!(text, "{t}");
        v.iter().for_each(|x| {
            let _ = write!(text, ",{x}");
        });
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Defect: an EuRoC CSV ran "clean" (exit 0, nothing flagged) through the default
/// calibration, its accelerometer values multiplied by 9.81 (m/s² taken as g). Now
/// the compensator refuses every sample, says what to use, and the monitor counts
/// them lost; the reverse mismatch is refused the same way.
#[test]
fn a_units_mismatch_between_stream_and_coefficients_is_refused() {
    let _serial = pipeline_common::serial();
    let si = identity_si();
    let cases = [
        ("euroc", EUROC_HEADER, None, "assets/identity-si.toml"),
        (
            "raw",
            "t_ns,gx,gy,gz,ax,ay,az",
            Some(si.as_path()),
            "the sensor's own units",
        ),
    ];
    for (tag, header, coeffs, says) in cases {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let inst = instance(&format!("si-{tag}"));
        let _cleanup = Cleanup(inst.clone());
        let log = d.join("log.csv");
        write_log(&log, header);
        let (mj, cj) = (d.join("m.json"), d.join("c.json"));
        let mut c_args = vec!["--summary", cj.to_str().unwrap()];
        let mut m_args = vec!["--summary", mj.to_str().unwrap()];
        if let Some(c) = coeffs {
            c_args.extend(["--coeffs", c.to_str().unwrap()]);
            m_args.extend(["--coeffs", c.to_str().unwrap()]);
        }
        let mut monitor = spawn_role(d, "monitor", "monitor", &inst, &m_args);
        let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &c_args);
        let p_args = [
            "--replay",
            log.to_str().unwrap(),
            "--as-fast-as-possible",
            "--batch",
            "50",
        ];
        let mut publisher = spawn_role(d, "publisher", "publish", &inst, &p_args);
        publisher.wait_ok(WATCHDOG);
        compensator.wait_exit(WATCHDOG, LOSS);
        monitor.wait_exit(WATCHDOG, LOSS);
        let (c, m) = (json(&cj), json(&mj));
        assert_eq!(c["units_refused_samples"], ROWS as u64, "{tag}: {c}");
        assert_eq!(c["samples_published"], 0, "{tag}: {c}");
        assert_eq!(
            (m["samples_received"].as_u64(), m["samples_lost"].as_u64()),
            (Some(0), Some(ROWS as u64)),
            "{tag}: {m}"
        );
        let err = compensator.stderr_text();
        assert!(
            err.contains(says) && err.contains("refused"),
            "{tag}: {err}"
        );
        pipeline_common::assert_no_leftovers(&inst);
    }
}

/// Defect: `mimu record --raw` scaled SI input a second time (°/s → rad/s on values in
/// rad/s) and its metadata claimed nominal units. Now the raw channel holds the file's
/// values exactly, says `mimu.raw_units = si`, and the corrected channel (identity in
/// SI) the same values to f32 rounding.
#[test]
fn record_raw_of_si_input_writes_the_values_unscaled() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("si-record");
    let _cleanup = Cleanup(inst.clone());
    let log = d.join("data.csv");
    write_log(&log, EUROC_HEADER);
    let out = d.join("si.mcap");
    let record = [
        "record",
        "--instance",
        &inst,
        "--raw",
        "-o",
        out.to_str().unwrap(),
    ];
    let mut recorder = Kid::spawn(d, "record", &record);
    let services = Services::open(&inst, "test").unwrap();
    wait_until(WATCHDOG, "recorder subscribed to both streams", || {
        services.corrected_subscribers() >= 1 && services.raw_subscribers() >= 1
    });
    drop(services);
    let si = identity_si();
    let mut compensator = spawn_role(
        d,
        "compensator",
        "compensate",
        &inst,
        &["--coeffs", si.to_str().unwrap()],
    );
    let p_args = [
        "--replay",
        log.to_str().unwrap(),
        "--speed",
        "20",
        "--batch",
        "10",
    ];
    let mut publisher = spawn_role(d, "publisher", "publish", &inst, &p_args);
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    recorder.wait_ok(WATCHDOG);

    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let raw_topic = format!("/mimu/{inst}/imu_raw");
    let raw = summary
        .channels
        .values()
        .find(|c| c.topic == raw_topic)
        .expect("a raw channel");
    assert_eq!(raw.metadata["mimu.raw_units"], "si", "{:?}", raw.metadata);
    assert_eq!(raw.metadata["mimu.gyro_scale_rad_s_per_raw"], "1");
    let (mut n_raw, mut n_corrected) = (0, 0);
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let imu = decode_imu(&message.data).unwrap();
        let (_, v) = row(message.sequence as usize);
        let got: Vec<f64> = imu
            .angular_velocity_rad_s
            .iter()
            .chain(&imu.linear_acceleration_m_s2)
            .copied()
            .collect();
        if message.channel.topic == raw_topic {
            assert_eq!(got, v, "raw message {}", message.sequence);
            n_raw += 1;
        } else {
            for (g, w) in got.iter().zip(&v) {
                assert!(
                    (g - w).abs() <= 4.0 * f32::EPSILON as f64 * w.abs(),
                    "{got:?} vs {v:?}"
                );
            }
            n_corrected += 1;
        }
    }
    assert_eq!((n_raw, n_corrected), (ROWS, ROWS));
    pipeline_common::assert_no_leftovers(&inst);
}
