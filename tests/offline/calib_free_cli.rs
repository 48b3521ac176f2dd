//! `mimu calibrate --log L --free` end to end through the binary: a simulated free
//! hand-held recording (`mimu simulate --free-handheld`, 16-bit offset-binary counts)
//! calibrates, its coefficient file reads back through the validating reader, and
//! with it every hold reads |f| = g and zero rate within what the samples' noise
//! allows; and the free mode's refusals and left-out transitions are named through
//! the CLI (too few still intervals, an axis the turns never excite, a turn beyond
//! the gyro's raw range).

use mimu::coeffs::Coefficients;
use mimu::segment::still::{read_free_log, RawLimits};
use mimu::segment::SegmentOptions;
use mimu::simulate::free_handheld::{
    recording_unit, write_log_file, CountsScale, FreeHandheldConfig, FreeHandheldLog, Phase,
};
use mimu::simulate::truth::ImuTruth;
use mimu::units::EARTH_RATE_DEG_S;
use nalgebra::{Rotation3, Unit, Vector3};
use std::fs::File;
use std::io::BufReader;
use std::path::Path;
use std::process::{Command, Output};

/// The flags of a recording in the simulator's counts.
const COUNTS_FLAGS: [&str; 6] = [
    "--raw-range",
    "0:65535",
    "--gyro-raw-per-deg-s",
    "81.92",
    "--accel-raw-per-g",
    "8192",
];

fn mimu(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(args)
        .output()
        .expect("mimu runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `mimu calibrate --log log --free` with the counts flags, writing `out`.
fn calibrate_free(log: &Path, out: &Path) -> Output {
    let mut args = vec![
        "calibrate",
        "--log",
        log.to_str().unwrap(),
        "--free",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend(COUNTS_FLAGS);
    mimu(&args)
}

#[test]
fn a_free_recording_calibrates_and_its_holds_then_read_g_and_zero_rate() {
    let dir = tempfile::tempdir().unwrap();
    let (log, out) = (dir.path().join("free.csv"), dir.path().join("free.toml"));
    let sim = mimu(&[
        "simulate",
        "--free-handheld",
        "-o",
        log.to_str().unwrap(),
        "--seed",
        "3",
    ]);
    assert!(sim.status.success(), "{:?}", text(&sim));
    let run = calibrate_free(&log, &out);
    let (stdout, stderr) = text(&run);
    assert!(run.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("37 still intervals"), "{stdout}");
    assert!(
        stdout.contains("gyros (free: gravity's rotation over 36 transitions"),
        "{stdout}"
    );
    let coeffs = Coefficients::read(&out).expect("the reader validates the written file");
    let scale = CountsScale::default();
    let o = SegmentOptions {
        gyro_raw_per_deg_s: scale.gyro_counts_per_deg_s,
        accel_raw_per_g: scale.accel_counts_per_g,
        ..SegmentOptions::default()
    };
    let limits = RawLimits::Interval {
        min: 0.0,
        max: 65535.0,
    };
    let held = read_free_log(BufReader::new(File::open(&log).unwrap()), &o, limits).unwrap();
    let (mut miss2, mut allowed2) = (0.0, 0.0);
    for s in &held.stills {
        let n = s.samples() as f64;
        // |f| − g at the hold against its own samples' noise through K:
        // σ² = Σ_j (uᵀK)_j² var(N_j) / n.
        let f = coeffs.direct.accel.apply(&s.accel_mean);
        let uk = coeffs.direct.accel.k.transpose() * f.normalize();
        miss2 += (f.norm() - 1.0).powi(2);
        allowed2 += uk.component_mul(&uk).dot(&s.accel_var) / n;
        // The rate at the hold: the mean's noise (4σ) plus the Earth rate, neglected
        // by the fit (the hold's body component less the holds' mean one the bias
        // took up: at most twice its magnitude).
        let w = coeffs.direct.gyro.apply(&s.gyro_mean);
        let k = coeffs.direct.gyro.k;
        for j in 0..3 {
            let sigma = (0..3)
                .map(|i| k[(j, i)].powi(2) * s.gyro_var[i] / n)
                .sum::<f64>()
                .sqrt();
            assert!(
                w[j].abs() <= 4.0 * sigma + 2.0 * EARTH_RATE_DEG_S,
                "hold at sample {}: rate {w:?} deg/s, axis {j} allows {:.4}",
                s.start,
                4.0 * sigma + 2.0 * EARTH_RATE_DEG_S
            );
        }
    }
    let ratio = (miss2 / allowed2).sqrt();
    eprintln!("|f| − g rms over the noise-allowed rms: {ratio:.2}");
    assert!(ratio <= 2.0, "|f| − g {ratio:.2}× the noise");
}

#[test]
fn six_still_intervals_are_refused_with_the_count_needed() {
    let dir = tempfile::tempdir().unwrap();
    let (log, out) = (dir.path().join("few.csv"), dir.path().join("few.toml"));
    let sim = mimu(&[
        "simulate",
        "--free-handheld",
        "-o",
        log.to_str().unwrap(),
        "--holds",
        "5",
    ]);
    assert!(sim.status.success(), "{:?}", text(&sim));
    let run = calibrate_free(&log, &out);
    let (_, stderr) = text(&run);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("accel (free): 6 still intervals, at least 10 are needed"),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// The default plan of `seed` with every turn replaced by one about body x or body y
/// alone (alternately, the same angle, no swing): gravity still visits many
/// directions, but the body rate never has a z component.
fn turns_about_x_and_y_only(seed: u64) -> FreeHandheldLog {
    let mut plan = FreeHandheldLog::plan(&FreeHandheldConfig::default(), seed).unwrap();
    let Phase::Still { attitude, .. } = plan.phases[0] else {
        panic!("a plan starts still")
    };
    let mut r = attitude;
    for (i, phase) in plan.phases.iter_mut().enumerate().skip(1) {
        match phase {
            Phase::Turn(t) => {
                let axis = if i % 4 == 1 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                t.from = r;
                t.axis = axis;
                // At most 100 deg per second of the turn's length: its peak rate (about
                // 2.3× the mean) stays inside the 400 deg/s of the counts.
                t.angle_deg = (60.0 + 90.0 * ((i * 37) % 11) as f64 / 10.0).min(100.0 * t.length_s);
                t.swing_deg = 0.0;
                r *= Rotation3::from_axis_angle(
                    &Unit::new_unchecked(axis),
                    t.angle_deg.to_radians(),
                );
            }
            Phase::Still { attitude, .. } => *attitude = r,
        }
    }
    plan
}

fn write(plan: &FreeHandheldLog, path: &Path) {
    let scale = CountsScale::default();
    let unit = recording_unit(&ImuTruth::default_unit(), &scale, None);
    write_log_file(path, plan, &unit, scale.raw_range, 5, &[]).unwrap();
}

#[test]
fn turns_that_never_move_about_z_are_refused_naming_the_z_axis() {
    let dir = tempfile::tempdir().unwrap();
    let (log, out) = (dir.path().join("xy.csv"), dir.path().join("xy.toml"));
    write(&turns_about_x_and_y_only(4), &log);
    let run = calibrate_free(&log, &out);
    let (stdout, stderr) = text(&run);
    assert_eq!(run.status.code(), Some(1), "{stdout}\n{stderr}");
    // The accelerometers calibrate (gravity visited many directions) ...
    assert!(stdout.contains("accelerometers (free:"), "{stdout}");
    // ... the gyros are refused by the axis the turns never moved about.
    assert!(
        stderr.contains("gyro: the turns between still intervals do not excite the z axis"),
        "{stderr}"
    );
    assert!(!out.exists());
}

#[test]
fn a_turn_beyond_the_raw_range_is_left_out_and_named_by_its_log_time() {
    let dir = tempfile::tempdir().unwrap();
    let (log, out) = (dir.path().join("fast.csv"), dir.path().join("fast.toml"));
    let mut plan = FreeHandheldLog::plan(&FreeHandheldConfig::default(), 6).unwrap();
    // Turn 5 goes five more whole turns about its own axis in the same time: the
    // same end attitude, at a mean rate beyond the 400 deg/s of 16-bit counts.
    let Phase::Turn(fast) = &mut plan.phases[2 * 5 + 1] else {
        panic!("odd phases are turns")
    };
    fast.angle_deg += 1800.0;
    let (start_s, end_s) = (fast.start_s, fast.start_s + fast.length_s);
    assert!(1800.0 / fast.length_s > 400.0);
    write(&plan, &log);
    let run = calibrate_free(&log, &out);
    let (stdout, stderr) = text(&run);
    assert!(run.status.success(), "{stdout}\n{stderr}");
    let named: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("left out as saturated: transition at log time"))
        .collect();
    assert_eq!(named.len(), 1, "{stdout}");
    let times = named[0]
        .split("log time ")
        .nth(1)
        .and_then(|t| t.split(" s:").next())
        .and_then(|t| t.split_once('-'))
        .map(|(a, b)| (a.parse::<f64>().unwrap(), b.parse::<f64>().unwrap()))
        .expect("a log-time range");
    assert!(
        times.0 <= start_s && times.1 >= end_s && times.1 - times.0 < end_s - start_s + 1.0,
        "{times:?} against the turn's {start_s}-{end_s} s"
    );
    assert!(
        named[0].contains("65535") || named[0].contains("= 0 "),
        "{}",
        named[0]
    );
    assert!(stdout.contains("over 35 transitions"), "{stdout}");
    Coefficients::read(&out).expect("the reader validates the written file");
}
