//! The Kalibr imu.yaml read as Kalibr reads it: `A` in Kalibr's frame (the gyro output
//! rebuilt through Kalibr's scale-misalignment equations from the exported file gives
//! mimu's g-sensitivity back, with a turned gyro triad and a non-zero G), the topic a
//! string whatever it spells, and no file Kalibr would refuse written with exit 0.

use crate::calib_common::estimate_options;
use mimu::estimate::{calibrate_points, Accumulator, EstimateOptions, GSensitivityMode};
use mimu::export::{KalibrExtras, KalibrImu, KalibrIntrinsics, KalibrStream};
use mimu::procedure::Procedure;
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::{simulate_rows, TurntableConfig};
use mimu::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use serde_norway::Value;
use std::process::Command;

/// The default unit with a typical G and its gyro triad turned 5° from the
/// accelerometers (about an axis off every body axis): `N_g = S_g R ω + H f + c`.
fn turned_unit() -> ImuTruth {
    let mut t = ImuTruth::default_unit().with_g_sensitivity(ImuTruth::typical_g_sensitivity());
    let axis = Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    let turn = Rotation3::from_axis_angle(&axis, 5.0 * RAD_PER_DEG);
    t.gyro.model.s *= turn.matrix();
    t
}

fn matrix(v: &Value) -> Matrix3<f64> {
    let rows = v.as_sequence().expect("a matrix is a list of rows");
    Matrix3::from_fn(|r, c| rows[r].as_sequence().unwrap()[c].as_f64().unwrap())
}

fn raw_yaml(i: &KalibrIntrinsics) -> String {
    let imu = KalibrImu {
        accelerometer_noise_density: 1e-3,
        accelerometer_random_walk: 1e-4,
        gyroscope_noise_density: 1e-4,
        gyroscope_random_walk: 1e-5,
        update_rate: 200.0,
        rostopic: "/mimu/mimu/imu_raw".into(),
    };
    imu.to_yaml(&KalibrExtras {
        stream: KalibrStream::Raw,
        intrinsics: Some(i),
        unidentified: &[],
        comment: "test",
    })
}

/// The exported intrinsics as Kalibr's model uses them, read back from the file:
/// (the map of ω_b onto the gyro output, the map of a_b onto it), both SI, from
/// `m_g = M_g (C_gyro_i R_i_b ω_b) + A (C_gyro_i R_i_b a_b)` (Kalibr's IccSensors.py,
/// its body frame mimu's turned by R_i_b), and the accelerometer's `M_a R_i_b`.
fn kalibr_maps(text: &str) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let v: Value = serde_norway::from_str(text).unwrap();
    let m = &v["mimu_intrinsics"];
    let r = matrix(&m["R_i_b"]);
    let ma = matrix(&m["accelerometers"]["M"]);
    let mg = matrix(&m["gyroscopes"]["M"]);
    let a = matrix(&m["gyroscopes"]["A"]);
    let c = matrix(&m["gyroscopes"]["C_gyro_i"]);
    (mg * c * r, a * c * r, ma * r)
}

/// G (°/s per g) that the Kalibr file's `A` stands for: its force map in raw gyro units
/// per g, `H = A C R · g₀ / (π/180)`, then `G = −K_g H`.
fn g_from_kalibr(force_map_si: &Matrix3<f64>, k_g: &Matrix3<f64>) -> Matrix3<f64> {
    let h = force_map_si * (STANDARD_GRAVITY_M_S2 / RAD_PER_DEG);
    -(k_g * h)
}

#[test]
fn a_is_in_kalibrs_gyro_frame_exact_unit() {
    let c = turned_unit().exact_coefficients().unwrap();
    let i = KalibrIntrinsics::from_coefficients(&c, RAD_PER_DEG, STANDARD_GRAVITY_M_S2).unwrap();
    let (rate_map, force_map, accel_map) = kalibr_maps(&raw_yaml(&i));
    // Nominal scale: T_g = S_g, T_a = S_a, H' = H (π/180)/g₀.
    assert!((rate_map - c.traditional.gyro.s).norm() < 1e-8);
    assert!((accel_map - c.traditional.accel.s).norm() < 1e-8);
    let g = c.g_sensitivity.unwrap().direct;
    let back = g_from_kalibr(&force_map, &c.direct.gyro.k);
    let rel = (back - g).norm() / g.norm();
    assert!(
        rel < 1e-8,
        "G rebuilt through Kalibr's model off by {:.3} %",
        rel * 100.0
    );
}

#[test]
fn a_is_in_kalibrs_gyro_frame_to_the_sigma_of_a_calibrated_g() {
    let truth = turned_unit();
    let config = TurntableConfig::default();
    for seed in 1..=3u64 {
        let mut acc = Accumulator::new();
        simulate_rows(&truth, &Procedure::paper(), &config, seed, |r| acc.add(r)).unwrap();
        let options = EstimateOptions {
            g_sensitivity: GSensitivityMode::Auto,
            ..estimate_options(
                config.latitude_deg,
                ImuTruth::default_unit().full_scale().unwrap(),
            )
        };
        let coeffs = calibrate_points(&acc.finish(), &options)
            .unwrap()
            .coefficients();
        let gs = coeffs.g_sensitivity.expect("G estimated and applied");
        let sigma = gs.direct_sigma.expect("G has a sigma");
        let i = KalibrIntrinsics::from_coefficients(&coeffs, RAD_PER_DEG, STANDARD_GRAVITY_M_S2)
            .unwrap();
        let (_, force_map, _) = kalibr_maps(&raw_yaml(&i));
        let back = g_from_kalibr(&force_map, &coeffs.direct.gyro.k);
        let worst = (0..9)
            .map(|e| (back[e] - gs.direct[e]).abs() / sigma[e])
            .fold(0.0, f64::max);
        println!("seed {seed}: G through Kalibr's model within {worst:.2e} sigma; sigma {sigma}");
        assert!(worst < 1.0, "seed {seed}: off by {worst:.2} sigma");
    }
}

/// Kalibr's checks of an IMU configuration (its ConfigReader's ImuParameters, restated):
/// PyYAML's safe_load, `rostopic` a string, `update_rate` positive, the four noise
/// figures positive floats. Prints the topic's repr. `None` when python3 with PyYAML
/// is not on this machine (the caller says so).
fn kalibr_reader(path: &std::path::Path) -> Option<Result<String, String>> {
    const SCRIPT: &str = r#"
import sys, yaml
d = yaml.safe_load(open(sys.argv[1]))
t = d["rostopic"]
if not isinstance(t, str):
    sys.exit("rostopic has to be a string, got %r" % (t,))
if not d["update_rate"] > 0.0:
    sys.exit("invalid update_rate")
for k in ("accelerometer_noise_density", "accelerometer_random_walk",
          "gyroscope_noise_density", "gyroscope_random_walk"):
    if not isinstance(d[k], float) or d[k] <= 0.0:
        sys.exit("invalid %s: %r" % (k, d[k]))
print(repr(t))
"#;
    let probe = Command::new("python3").args(["-c", "import yaml"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        return None;
    }
    let o = Command::new("python3")
        .args(["-c", SCRIPT])
        .arg(path)
        .output()
        .expect("run python3");
    Some(if o.status.success() {
        Ok(String::from_utf8_lossy(&o.stdout).trim().to_string())
    } else {
        Err(String::from_utf8_lossy(&o.stderr).to_string())
    })
}

#[test]
fn the_topic_stays_a_string_whatever_it_spells() {
    let dir = tempfile::tempdir().unwrap();
    for topic in [
        "on",
        "null",
        "123",
        "yes",
        "~",
        "1e3",
        "0x1f",
        "a: b",
        "x\"y",
        "/mimu/rig/imu",
    ] {
        let imu = KalibrImu {
            accelerometer_noise_density: 1e-3,
            accelerometer_random_walk: 1e-4,
            gyroscope_noise_density: 1e-4,
            gyroscope_random_walk: 1e-5,
            update_rate: 200.0,
            rostopic: topic.into(),
        };
        let text = imu.to_yaml(&KalibrExtras {
            stream: KalibrStream::Corrected,
            intrinsics: None,
            unidentified: &[],
            comment: "",
        });
        let line = text.lines().find(|l| l.starts_with("rostopic:")).unwrap();
        assert!(line.starts_with("rostopic: \""), "{line}");
        let v: Value = serde_norway::from_str(&text).unwrap();
        assert_eq!(v["rostopic"].as_str(), Some(topic), "{text}");
        assert_eq!(KalibrImu::parse(&text).unwrap().rostopic, topic);
        let path = dir.path().join("imu.yaml");
        std::fs::write(&path, &text).unwrap();
        match kalibr_reader(&path) {
            None => eprintln!("python3 with PyYAML not found: the YAML 1.1 reading not checked"),
            Some(r) => {
                let repr = r.unwrap_or_else(|e| panic!("{topic:?}: Kalibr's checks: {e}"));
                assert!(
                    repr.starts_with('\'') || repr.starts_with('"'),
                    "{topic:?}: {repr}"
                );
            }
        }
    }
}

fn mimu(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(args)
        .output()
        .expect("run mimu")
}

/// As Kalibr's wiki shows an imu.yaml (no bias instability: Kalibr's model has none).
const KALIBR_NOISE: &str = "\
accelerometer_noise_density: 1.86e-03
accelerometer_random_walk: 4.33e-04
gyroscope_noise_density: 1.87e-04
gyroscope_random_walk: 2.66e-05
rostopic: /imu0
update_rate: 200.0
";

/// `mimu noise` on a static log of `seconds` at 20 Hz simulated with Kalibr's noise,
/// default seed; returns the path of its noise.json.
fn noise_report(dir: &std::path::Path, coeffs: &str, seconds: u32) -> String {
    let p = |f: &str| dir.join(f).to_str().unwrap().to_string();
    std::fs::write(p("k.yaml"), KALIBR_NOISE).unwrap();
    let log = p(&format!("s{seconds}.csv"));
    let out = p(&format!("n{seconds}"));
    let secs = seconds.to_string();
    for args in [
        vec![
            "simulate",
            "--static-noise",
            "-o",
            &log,
            "--duration-s",
            &secs,
            "--rate-hz",
            "20",
            "--noise-from",
            &p("k.yaml"),
        ],
        vec!["noise", &log, "--coeffs", coeffs, "--out-dir", &out],
    ] {
        let o = mimu(&args);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    format!("{out}/noise.json")
}

#[test]
fn figures_kalibr_would_refuse_or_that_are_not_identified_are_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let coeffs = p("c.toml");
    ImuTruth::default_unit()
        .exact_coefficients()
        .unwrap()
        .write(std::path::Path::new(&coeffs))
        .unwrap();
    // 20 s: the random walks are not identified (the defect: written, exit 0).
    let short = noise_report(dir.path(), &coeffs, 20);
    let yaml = p("imu.yaml");
    let export = |noise: &str, extra: &[&str]| {
        let mut args = vec![
            "export", "--coeffs", &coeffs, "--noise", noise, "--kalibr", &yaml,
        ];
        args.extend_from_slice(extra);
        mimu(&args)
    };
    let o = export(&short, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("gyroscope_random_walk") && err.contains("not identified"),
        "{err}"
    );
    assert!(err.contains("longer static log"), "{err}");
    assert!(
        !std::path::Path::new(&yaml).exists(),
        "a refused export wrote a file"
    );
    // Allowed: written, marked, and taken by Kalibr's checks.
    let o = export(&short, &["--allow-unidentified"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&yaml).unwrap();
    let v: Value = serde_norway::from_str(&text).unwrap();
    let marked = v["mimu_unidentified"]
        .as_sequence()
        .expect("mimu_unidentified");
    assert!(
        marked
            .iter()
            .any(|k| k.as_str() == Some("gyroscope_random_walk")),
        "{text}"
    );
    let line = text
        .lines()
        .find(|l| l.starts_with("gyroscope_random_walk:"))
        .unwrap();
    assert!(line.contains("NOT IDENTIFIED"), "{line}");
    assert_eq!(v["rostopic"].as_str(), Some("/mimu/mimu/imu"));
    assert_eq!(v["update_rate"].as_f64(), Some(20.0));
    if let Some(r) = kalibr_reader(std::path::Path::new(&yaml)) {
        r.unwrap_or_else(|e| panic!("Kalibr's checks refuse it: {e}\n{text}"));
    }
    // A figure of 0 (no random-walk region on any axis) is refused even when allowed.
    let mut report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&short).unwrap()).unwrap();
    for c in report["channels"].as_array_mut().unwrap() {
        if c["sensor"] == "gyro" {
            c["figures"]["rate_random_walk"]["value"] = 0.0.into();
        }
    }
    let zero = p("zero.json");
    std::fs::write(&zero, report.to_string()).unwrap();
    std::fs::remove_file(&yaml).unwrap();
    let o = export(&zero, &["--allow-unidentified"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("gyroscope_random_walk = 0") && err.contains("<= 0"),
        "{err}"
    );
    assert!(!std::path::Path::new(&yaml).exists());
    // 1 h: every figure identified, written without a mark; the raw stream's file
    // carries mimu's intrinsics under their own key.
    let long = noise_report(dir.path(), &coeffs, 3600);
    let o = export(
        &long,
        &["--stream", "raw", "--rate-hz", "200", "--instance", "rig"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&yaml).unwrap();
    let v: Value = serde_norway::from_str(&text).unwrap();
    assert!(
        v.get("mimu_unidentified").is_none() && !text.contains("NOT IDENTIFIED"),
        "{text}"
    );
    assert_eq!(v["rostopic"].as_str(), Some("/mimu/rig/imu_raw"));
    assert_eq!(v["update_rate"].as_f64(), Some(200.0));
    assert!(
        v["mimu_intrinsics"]["gyroscopes"]["C_gyro_i"].is_sequence(),
        "{text}"
    );
    assert!(text.contains("--imu-models scale-misalignment"), "{text}");
    if let Some(r) = kalibr_reader(std::path::Path::new(&yaml)) {
        r.unwrap_or_else(|e| panic!("Kalibr's checks refuse it: {e}\n{text}"));
    }
}
