//! Noise characterisation against simulated static logs of known noise: each of white
//! noise, bias instability and rate random walk read back within 10 % at the τ where it
//! dominates; the log path (CSV, units, rate) end to end; the command line.

use mimu::model::TraditionalModel;
use mimu::noise::allan::AllanAccumulator;
use mimu::noise::figures::{curve, read_off, ReadOff};
use mimu::noise::{analyse_log, NoiseOptions, NoiseReport, Units};
use mimu::simulate::noise::{
    simulate_static_noise, write_static_noise_log, StaticNoise, TriadNoise,
};
use mimu::simulate::truth::{ImuTruth, TriadTruth};
use nalgebra::{Matrix3, Vector3};
use std::process::Command;

/// A unit whose raw outputs are its inputs (S = I, c = 0): the noise is read as made.
fn identity_unit() -> ImuTruth {
    let t = TriadTruth::exact(TraditionalModel {
        s: Matrix3::identity(),
        c: Vector3::zeros(),
    });
    ImuTruth {
        gyro: t,
        accel: t,
        gyro_g_sensitivity: nalgebra::Matrix3::zeros(),
    }
}

fn within(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got / want - 1.0).abs() <= tol,
        "{what}: {got:.4e} against {want:.4e} ({:+.1} %)",
        100.0 * (got / want - 1.0)
    );
}

/// Two hours at 200 Hz; the three terms placed so that each dominates somewhere: white
/// at the shortest τ, the flicker floor around 1 s, the random walk past 8 s (in
/// dimensionless form N = 0.5, B' = 0.664 B = 1, K = 0.95 per unit of the triad).
#[test]
fn white_noise_bias_instability_and_rate_random_walk_are_read_back_within_10_percent() {
    let scale = |s: f64| TriadNoise {
        white_density: 0.5 * s,
        bias_instability: s / 0.664_282,
        rate_random_walk: 0.95 * s,
    };
    let noise = StaticNoise {
        gyro: scale(1e-3),
        accel: scale(4e-2),
        rate_hz: 200.0,
        duration_s: 7200.0,
        latitude_deg: None,
        ..StaticNoise::default()
    };
    let unit = identity_unit();
    let mut acc: Vec<AllanAccumulator> = (0..6).map(|_| AllanAccumulator::new(4)).collect();
    simulate_static_noise(&unit, &noise, 11, |s| {
        // Raw outputs are °/s and g: the noise is rad/s and m/s² (SI) times these.
        let si = [
            s.gyro_raw[0] * mimu::units::RAD_PER_DEG,
            s.gyro_raw[1] * mimu::units::RAD_PER_DEG,
            s.gyro_raw[2] * mimu::units::RAD_PER_DEG,
            s.accel_raw[0] * mimu::units::STANDARD_GRAVITY_M_S2,
            s.accel_raw[1] * mimu::units::STANDARD_GRAVITY_M_S2,
            s.accel_raw[2] * mimu::units::STANDARD_GRAVITY_M_S2,
        ];
        for (a, x) in acc.iter_mut().zip(si) {
            a.push(x);
        }
        Ok::<(), ()>(())
    })
    .unwrap();
    let samples = noise.samples();
    for (i, a) in acc.iter().enumerate() {
        let truth = if i < 3 { noise.gyro } else { noise.accel };
        let c = curve(&a.points(), samples, 1.0 / noise.rate_hz);
        let r: ReadOff = read_off(&c, samples).unwrap();
        let name = mimu::noise::CHANNELS[i];
        for (f, want, what) in [
            (r.white, truth.white_density, "white noise N"),
            (
                r.bias_instability,
                truth.bias_instability,
                "bias instability B",
            ),
            (
                r.rate_random_walk,
                truth.rate_random_walk,
                "rate random walk K",
            ),
        ] {
            eprintln!(
                "{name} {what}: {:.4e} vs {want:.4e} ({:+.2} %), classic {:+.2} %, tau {} s",
                f.value,
                100.0 * (f.value / want - 1.0),
                100.0 * (f.classic / want - 1.0),
                f.tau_s
            );
            within(
                f.value,
                want,
                0.10,
                &format!("{name} {what} at tau {} s", f.tau_s),
            );
            assert!(f.identified, "{name} {what}: {f:?}");
            assert!(f.lo <= f.value && f.value <= f.hi, "{name} {what}: {f:?}");
        }
        // Each figure was read where its term dominates.
        assert!(r.white.tau_s < 0.05, "{name}: {:?}", r.white);
        assert!(
            (0.2..4.0).contains(&r.bias_instability.tau_s),
            "{name}: {:?}",
            r.bias_instability
        );
        assert!(
            r.rate_random_walk.tau_s > 5.0,
            "{name}: {:?}",
            r.rate_random_walk
        );
    }
}

/// A simulated log written as CSV and read back: the units (nominal °/s, g → SI), the
/// rate and the white noise of each axis; the curve's intervals bracket it.
#[test]
fn a_written_log_is_read_in_si_with_its_rate() {
    let noise = StaticNoise {
        gyro: TriadNoise {
            white_density: 2e-3,
            ..TriadNoise::default()
        },
        accel: TriadNoise {
            white_density: 5e-3,
            ..TriadNoise::default()
        },
        rate_hz: 500.0,
        duration_s: 120.0,
        latitude_deg: Some(45.0),
        ..StaticNoise::default()
    };
    let bytes =
        write_static_noise_log(&identity_unit(), &noise, 5, Vec::new(), &["c".into()]).unwrap();
    let r = analyse_log(bytes.as_slice(), &NoiseOptions::default()).unwrap();
    assert_eq!(r.samples, 60_000);
    assert!((r.rate_hz - 500.0).abs() < 1e-9);
    assert_eq!(r.gaps, 0);
    for c in &r.channels {
        let want = if c.sensor == "gyro" { 2e-3 } else { 5e-3 };
        let f = c.figures.unwrap();
        within(f.white.value, want, 0.03, &c.name);
        assert!(
            !f.rate_random_walk.identified,
            "{}: {:?}",
            c.name, f.rate_random_walk
        );
        let first = c.curve[0];
        assert!(first.adev_lo < first.adev && first.adev < first.adev_hi);
    }
    // Usual units: deg/sqrt(h) = rad/s/sqrt(Hz) · 180/π · 60.
    let u = r.channels[0].usual.clone().unwrap();
    let f = r.channels[0].figures.unwrap();
    assert!((u.random_walk - f.white.value * 60.0 / mimu::units::RAD_PER_DEG).abs() < 1e-12);
    // The JSON report reads back.
    let back = NoiseReport::from_json(&r.to_json()).unwrap();
    assert_eq!((back.samples, back.channels.len()), (r.samples, 6));
    for (b, c) in back.channels.iter().zip(&r.channels) {
        assert_eq!((b.curve.len(), &b.name), (c.curve.len(), &c.name));
        let (fb, fc) = (
            b.figures.unwrap().white.value,
            c.figures.unwrap().white.value,
        );
        assert!((fb - fc).abs() <= 1e-15 * fc, "{fb} vs {fc}");
    }
    assert!(r.curve_csv().lines().count() > 6 * 10);
    // The same log with a gyro scale twice as large reads twice the gyro noise.
    let scaled = analyse_log(
        bytes.as_slice(),
        &NoiseOptions {
            units: Units::Scale {
                gyro_rad_s_per_raw: 2.0 * mimu::units::RAD_PER_DEG,
                accel_m_s2_per_raw: mimu::units::STANDARD_GRAVITY_M_S2,
            },
            ..NoiseOptions::default()
        },
    )
    .unwrap();
    let ratio = scaled.channels[0].figures.unwrap().white.value / f.white.value;
    assert!((ratio - 2.0).abs() < 1e-9, "{ratio}");
}

#[test]
fn bad_logs_are_refused_naming_the_line() {
    let e = analyse_log(
        &b"t_ns,gx,gy,gz,ax,ay,az\n1,0,0,0,0,0,0\n2,0,x,0,0,0,0\n"[..],
        &NoiseOptions::default(),
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(text.contains("line 3") && text.contains("gy"), "{text}");
    let mut short = String::from("t_ns,gx,gy,gz,ax,ay,az\n");
    for i in 1..10 {
        short.push_str(&format!("{i},0,0,0,0,0,1\n"));
    }
    let e = analyse_log(short.as_bytes(), &NoiseOptions::default()).unwrap_err();
    assert!(e.to_string().contains("9 samples"), "{e}");
    let e = analyse_log(
        short.as_bytes(),
        &NoiseOptions {
            units: Units::Scale {
                gyro_rad_s_per_raw: -1.0,
                accel_m_s2_per_raw: 1.0,
            },
            ..NoiseOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("gyro_rad_s_per_raw"), "{e}");
}

fn mimu(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(args)
        .output()
        .expect("run mimu")
}

#[test]
fn the_command_line_simulates_analyses_and_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("static.csv");
    let out = dir.path().join("out");
    let (log_s, out_s) = (log.to_str().unwrap(), out.to_str().unwrap());
    let o = mimu(&[
        "simulate",
        "--static-noise",
        "-o",
        log_s,
        "--duration-s",
        "60",
        "--rate-hz",
        "200",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mimu(&["noise", log_s, "--out-dir", out_s]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("deg/sqrt(h)") && stdout.contains("gyroscope_noise_density"),
        "{stdout}"
    );
    for f in [
        "noise.json",
        "noise_curve.csv",
        "noise_gyro.png",
        "noise_accel.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let png = std::fs::read(out.join("noise_gyro.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // A bad line is refused with exit code 1 and the line named.
    std::fs::write(
        &log,
        "t_ns,gx,gy,gz,ax,ay,az\n1,0,0,0,0,0,0\n2,0,0,0,0,nan,0\n",
    )
    .unwrap();
    let o = mimu(&["noise", log_s, "--no-files"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("line 3") && err.contains("ay"), "{err}");
    // A bad scale is a usage error.
    let o = mimu(&["noise", log_s, "--gyro-rad-s-per-raw", "0"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A log in the EuRoC CSV's form of a unit that moves (a MAV's slow swings: 0.5 rad/s
/// and 1 m/s² at 0.3 Hz on x, noise from seed 1), 60 s at 200 Hz.
fn moving_euroc_log(path: &std::path::Path) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let noise = Normal::new(0.0, 0.003).unwrap();
    let mut text = String::from(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],\
         a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n",
    );
    for i in 0..12_000u64 {
        let t = i as f64 / 200.0;
        let swing = (2.0 * std::f64::consts::PI * 0.3 * t).sin();
        let mut n = || noise.sample(&mut rng);
        let v = [0.5 * swing + n(), n(), n(), swing + n(), n(), 9.81 + n()];
        text.push_str(&format!("{}", 1_403_715_273_262_142_976 + i * 5_000_000));
        v.iter().for_each(|x| text.push_str(&format!(",{x}")));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// Defect: `mimu noise` on a moving log (EuRoC V1_01_easy) neither refused nor warned,
/// and printed a gyro noise density 3 400× the dataset's own, marked identified. Now a
/// log that is not still is refused (exit 1) saying what to record instead; with
/// `--allow-motion` it is analysed with every figure marked unidentified.
#[test]
fn a_moving_log_is_refused_unless_allowed_and_then_nothing_is_identified() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("flight.csv");
    moving_euroc_log(&log);
    let out = dir.path().join("out");
    let (log_s, out_s) = (log.to_str().unwrap(), out.to_str().unwrap());
    let o = mimu(&["noise", log_s, "--out-dir", out_s]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("the sensor moved")
            && err.contains("record the sensor at rest")
            && err.contains("gx:"),
        "{err}"
    );
    assert!(
        !out.join("noise.json").exists(),
        "a refused log writes no report"
    );
    let o = mimu(&["noise", log_s, "--out-dir", out_s, "--allow-motion"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not still"));
    let r =
        NoiseReport::from_json(&std::fs::read_to_string(out.join("noise.json")).unwrap()).unwrap();
    let st = r
        .stillness
        .expect("the report says whether the log was still");
    assert!(!st.still && st.windows == 60, "{st:?}");
    for c in &r.channels {
        let f = c.figures.unwrap();
        assert!(
            !f.white.identified && !f.bias_instability.identified && !f.rate_random_walk.identified,
            "{}",
            c.name
        );
    }
}

#[test]
fn a_simulated_static_log_is_still() {
    let noise = StaticNoise {
        duration_s: 600.0,
        latitude_deg: Some(45.0),
        ..StaticNoise::default()
    };
    let unit = ImuTruth::default_unit();
    let bytes = write_static_noise_log(&unit, &noise, 3, Vec::new(), &["c".into()]).unwrap();
    let r = analyse_log(bytes.as_slice(), &NoiseOptions::default()).unwrap();
    let st = r.stillness.unwrap();
    assert!(st.still && st.windows == 600, "{st:?}");
}
