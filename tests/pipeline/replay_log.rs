//! `mimu publish --replay LOG` of a continuous raw log and of an EuRoC IMU CSV
//! (docs/formats.md §6) through a real `mimu compensate` process to a client: every
//! sample arrives with the file's own sample time, flagged as file time, its values
//! the f64 reference of the file's; a log with a non-increasing time is refused
//! naming the line.

use crate::pipeline_common;

use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::Method;
use mimu::model::DirectModel;
use mimu::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use mimu::wire::{FLAG_FILE_TIME, FLAG_SI_UNITS};
use nalgebra::Vector3;
use pipeline_common::{check_refusals, golden, refusal, Received, ERROR};
use std::fmt::Write;
use std::path::Path;
use std::time::Duration;

/// One row of a log: time, gyro and accel raw values (exact in f32, so the wire's f32
/// carries the file's values unchanged).
#[derive(Debug, Clone, Copy)]
struct LogRow {
    t_ns: u64,
    gyro: [f64; 3],
    accel: [f64; 3],
}

/// `n` rows at 1 kHz from `t0_ns`, with one extra 7 ms pause before row `gap_at`;
/// values of the default unit's range, on a 1/1024 grid.
fn log_rows(n: usize, t0_ns: u64, period_ns: u64, gap_at: usize) -> Vec<LogRow> {
    let mut t = t0_ns;
    (0..n)
        .map(|i| {
            if i > 0 {
                t += period_ns + if i == gap_at { 7 * period_ns } else { 0 };
            }
            let q = |x: f64| (x * 1024.0).round() / 1024.0;
            let phase = i as f64 * 0.01;
            LogRow {
                t_ns: t,
                gyro: [
                    q(100.0 * phase.sin()),
                    q(-50.0 + 3.0 * phase.cos()),
                    q(900.0 * (0.3 * phase).sin()),
                ],
                accel: [q(0.02 * phase.cos()), q(-0.01), q(1.0 + 0.5 * phase.sin())],
            }
        })
        .collect()
}

/// Write `rows` under `header` (a comment first and one in the middle).
fn write_log(path: &Path, header: &str, rows: &[LogRow]) {
    let mut text = String::from("# a raw log written by the test\n");
    text.push_str(header);
    text.push('\n');
    for (i, r) in rows.iter().enumerate() {
        if i == rows.len() / 2 {
            text.push_str("# halfway\n");
        }
        let _ = write!(text, "{}", r.t_ns);
        for v in r.gyro.iter().chain(&r.accel) {
            let _ = write!(text, ",{v}");
        }
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

const EUROC_HEADER: &str = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";

/// Every row arrived once, in order, with the file's time, the file-time flag and the
/// f64 reference of the file's values compensated with `coeffs` (to f32 rounding).
fn check_against_file(got: &[Received], rows: &[LogRow], coeffs: &Path) {
    let coeffs = Coefficients::read(coeffs).unwrap();
    assert_eq!(got.len(), rows.len(), "samples received");
    let eps = f32::EPSILON as f64;
    for (i, (g, r)) in got.iter().zip(rows).enumerate() {
        assert_eq!(g.seq, i as u64);
        assert_eq!(g.sample_ns, r.t_ns, "sample {i}: sample_ns");
        assert_ne!(g.flags & FLAG_FILE_TIME, 0, "sample {i}: FLAG_FILE_TIME");
        let (wg, wa) = compensate_f64(Method::Direct, &coeffs, r.gyro, r.accel, None);
        let (mg, ma) = (
            term_sizes(&coeffs.direct.gyro, &r.gyro, RAD_PER_DEG),
            term_sizes(&coeffs.direct.accel, &r.accel, STANDARD_GRAVITY_M_S2),
        );
        for k in 0..3 {
            for (got, want, size) in [(g.gyro[k], wg[k], mg[k]), (g.accel[k], wa[k], ma[k])] {
                // f32 arithmetic: a few ulps of the size of the terms summed.
                let tol = 8.0 * eps * size;
                assert!(
                    (got as f64 - want).abs() <= tol,
                    "sample {i} axis {k}: {got} vs reference {want} (tolerance {tol:e})"
                );
            }
        }
    }
}

/// `(|K| |N| + |b|) · scale` per axis, output units: the size f32 rounding scales with.
fn term_sizes(m: &DirectModel, raw: &[f64; 3], scale: f64) -> [f64; 3] {
    let n = Vector3::from(*raw).abs();
    let size = (m.k.abs() * n + m.bias.abs()) * scale;
    [size.x, size.y, size.z]
}

#[test]
fn a_raw_log_replays_at_20x_with_its_own_sample_times_and_values() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("imu.csv");
    let rows = log_rows(3000, 1_000_000_000, 1_000_000, 1234);
    write_log(&log, "t_ns,gx,gy,gz,ax,ay,az", &rows);
    let (got, summary, wall) =
        pipeline_common::replay_through_compensator(&log, &["--speed", "20", "--batch", "4"]);
    check_against_file(&got, &rows, &golden("coefficients.toml"));
    assert_eq!(
        got[0].flags & FLAG_SI_UNITS,
        0,
        "a raw log is in sensor units"
    );
    // 3.007 s of file time at 20×: about 150 ms of streaming; unpaced it takes a few
    // ms. A stall before the first publish shortens the span by the backlog caught up
    // after it (seen: 140 of 150 ms on a loaded machine), hence the margin.
    let span_ns = summary.last_publish_ns - summary.first_publish_ns;
    assert!(
        span_ns as f64 >= 0.5 * (3.007e9 - 4e6) / 20.0,
        "streamed in {span_ns} ns: not paced by the file's times"
    );
    assert!(wall < Duration::from_secs(60));
    assert_eq!(summary.rate_hz, 20_000.0);
    let log_report = summary.replay_log.expect("the summary reports the log");
    assert_eq!(log_report.samples, 3000);
    assert_eq!(log_report.gaps.median_period_ns, 1_000_000);
    assert_eq!(log_report.gaps.gaps, 1);
    // Row 1234 is on line 1237 (a comment and the header before row 0, on line 3).
    assert_eq!(log_report.gaps.first[0].line, 1237);
    assert_eq!(log_report.gaps.first[0].interval_ns, 8_000_000);
}

#[test]
fn an_euroc_csv_replays_as_fast_as_possible() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("data.csv");
    let rows = log_rows(2000, 1_403_636_579_758_555_392, 5_000_000, 0);
    write_log(&log, EUROC_HEADER, &rows);
    // SI values: compensated with the coefficients for SI input, they come out as
    // they went in.
    let si = pipeline_common::identity_si();
    let (got, summary, _) = pipeline_common::replay_through_compensator_with(
        &log,
        &si,
        &["--as-fast-as-possible", "--batch", "64"],
    );
    check_against_file(&got, &rows, &si);
    for (g, r) in got.iter().zip(&rows) {
        assert_ne!(g.flags & FLAG_SI_UNITS, 0, "the EuRoC CSV is SI");
        for k in 0..3 {
            let close =
                |x: f32, v: f64| (x as f64 - v).abs() <= 4.0 * f32::EPSILON as f64 * v.abs();
            assert!(
                close(g.gyro[k], r.gyro[k]) && close(g.accel[k], r.accel[k]),
                "{g:?} {r:?}"
            );
        }
    }
    assert_eq!(summary.pacing, "unpaced");
    let report = summary.replay_log.unwrap();
    assert_eq!(report.kind, mimu::raw_log::FileKind::Euroc);
    assert_eq!(report.gaps.gaps, 0);
}

#[test]
fn a_bad_log_or_a_rate_for_a_log_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let mut rows = log_rows(10, 1_000, 1_000, 0);
    write_log(Path::new(&p("good.csv")), "t_ns,gx,gy,gz,ax,ay,az", &rows);
    rows[6].t_ns = rows[5].t_ns;
    write_log(Path::new(&p("same.csv")), "t_ns,gx,gy,gz,ax,ay,az", &rows);
    rows[6].t_ns = rows[4].t_ns;
    write_log(Path::new(&p("back.csv")), "t_ns,gx,gy,gz,ax,ay,az", &rows);
    std::fs::write(p("num.csv"), "t_ns,gx,gy,gz,ax,ay,az\n1,0,0,0,0,x,0\n").unwrap();
    let (good, same, back, num) = (p("good.csv"), p("same.csv"), p("back.csv"), p("num.csv"));
    let record = golden("raw_record.csv");
    // Row 0 is on line 3 and a comment comes before row 5: row 6 is on line 10.
    check_refusals(&[
        refusal(
            &["publish", "--replay", &same, "--no-pin"],
            ERROR,
            "line 10, column 1",
        )
        .once(),
        refusal(
            &["publish", "--replay", &back, "--no-pin"],
            ERROR,
            "is not after",
        )
        .once(),
        refusal(
            &["publish", "--replay", &num, "--no-pin"],
            ERROR,
            "line 2, column 6 (ay): `x` is not a number",
        )
        .once(),
        refusal(
            &[
                "publish",
                "--replay",
                &good,
                "--rate-hz",
                "1000",
                "--no-pin",
            ],
            ERROR,
            "is a raw log: it is paced by its own sample times, so a rate (1000 Hz) does not \
             apply: set the replay speed instead (--speed)",
        ),
        refusal(
            &[
                "publish",
                "--replay",
                record.to_str().unwrap(),
                "--speed",
                "2",
                "--no-pin",
            ],
            ERROR,
            "applies to the replay of a raw log only; set the rate instead (--rate-hz)",
        ),
        refusal(
            &["publish", "--speed", "2"],
            pipeline_common::USAGE,
            "--replay",
        ),
        refusal(
            &["publish", "--replay", &good, "--speed", "-1", "--no-pin"],
            ERROR,
            "speed must be",
        ),
    ]);
}
