//! Exports: Kalibr's imu.yaml read back by a YAML parser with the expected keys and
//! values, its intrinsics reproducing the traditional model; the JSON export parsed
//! back; a hand-written Kalibr imu.yaml imported into the simulator changes its noise
//! as the file says; bad files refused naming the key and line.

use mimu::export::kalibr::yaml_float;
use mimu::export::{
    coefficients_json, KalibrError, KalibrExtras, KalibrImu, KalibrIntrinsics, KalibrStream,
};
use mimu::noise::{analyse_log, NoiseOptions};
use mimu::simulate::noise::{write_static_noise_log, StaticNoise};
use mimu::simulate::truth::ImuTruth;
use mimu::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use nalgebra::Matrix3;
use serde_norway::Value;
use std::process::Command;

/// As Kalibr's wiki shows an imu.yaml (values of an ADIS16448-class unit).
const KALIBR_DOC_YAML: &str = "\
#Accelerometers
accelerometer_noise_density: 1.86e-03   #Noise density (continuous-time)
accelerometer_random_walk:   4.33e-04   #Bias random walk

#Gyroscopes
gyroscope_noise_density:     1.87e-04   #Noise density (continuous-time)
gyroscope_random_walk:       2.66e-05   #Bias random walk

rostopic:                    /imu0      #the IMU ROS topic
update_rate:                 200.0      #Hz (for discretization of the values above)
";

fn matrix(v: &Value) -> Matrix3<f64> {
    let rows = v.as_sequence().expect("a matrix is a list of rows");
    Matrix3::from_fn(|r, c| rows[r].as_sequence().unwrap()[c].as_f64().unwrap())
}

#[test]
fn the_kalibr_export_reads_back_with_its_keys_values_and_intrinsics() {
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let imu = KalibrImu {
        accelerometer_noise_density: 1.2e-3,
        accelerometer_random_walk: 3.4e-5,
        gyroscope_noise_density: 8.7e-5,
        gyroscope_random_walk: 2.1e-6,
        update_rate: 400.0,
        rostopic: "/mimu/imu".into(),
    };
    let (sg, sa) = (RAD_PER_DEG, STANDARD_GRAVITY_M_S2);
    let intr = KalibrIntrinsics::from_coefficients(&coeffs, sg, sa).unwrap();
    let text = imu.to_yaml(&KalibrExtras {
        stream: KalibrStream::Raw,
        intrinsics: Some(&intr),
        unidentified: &[],
        comment: "test export\nsecond line",
    });
    let v: Value = serde_norway::from_str(&text).unwrap();
    for (key, want) in [
        ("accelerometer_noise_density", 1.2e-3),
        ("accelerometer_random_walk", 3.4e-5),
        ("gyroscope_noise_density", 8.7e-5),
        ("gyroscope_random_walk", 2.1e-6),
        ("update_rate", 400.0),
    ] {
        let got = v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing or not a number"));
        assert!((got / want - 1.0).abs() < 1e-9, "{key}: {got}");
    }
    assert_eq!(v["rostopic"].as_str(), Some("/mimu/imu"));
    // mimu's intrinsics under its own key, none under Kalibr's (which its result file
    // fills with Kalibr's estimates).
    for kalibr_key in ["model", "accelerometers", "gyroscopes", "R_i_b", "T_i_b"] {
        assert!(v.get(kalibr_key).is_none(), "{kalibr_key} at the top level");
    }
    assert!(text.contains("--imu-models scale-misalignment"), "{text}");
    let m = &v["mimu_intrinsics"];
    assert_eq!(m["model"].as_str(), Some("scale-misalignment"));
    // The numbers carry a dot and a signed exponent (PyYAML, Kalibr's parser, reads
    // `1e-3` as a string).
    for line in text.lines().filter(|l| l.contains("noise_density")) {
        assert!(
            line.contains(".") && (line.contains("e-") || line.contains("e+")),
            "{line}"
        );
    }
    // M lower triangular; the model reproduces the traditional one in SI.
    let ma = matrix(&m["accelerometers"]["M"]);
    let mg = matrix(&m["gyroscopes"]["M"]);
    let c = matrix(&m["gyroscopes"]["C_gyro_i"]);
    let r = matrix(&m["R_i_b"]);
    for m in [&ma, &mg] {
        assert!(
            m[(0, 1)] == 0.0 && m[(0, 2)] == 0.0 && m[(1, 2)] == 0.0,
            "{m}"
        );
    }
    let t_a = coeffs.traditional.accel.s * (sa / STANDARD_GRAVITY_M_S2);
    let t_g = coeffs.traditional.gyro.s * (sg / RAD_PER_DEG);
    assert!((ma * r - t_a).norm() < 1e-8, "accel");
    assert!((mg * c * r - t_g).norm() < 1e-8, "gyro");
    assert!((c.determinant() - 1.0).abs() < 1e-8 && (r.determinant() - 1.0).abs() < 1e-8);
    assert!(matrix(&m["gyroscopes"]["A"]).norm() == 0.0);
    // The corrected stream's file has no intrinsics (they are applied already).
    let corrected = imu.to_yaml(&KalibrExtras {
        stream: KalibrStream::Corrected,
        intrinsics: Some(&intr),
        unidentified: &[],
        comment: "",
    });
    assert!(!corrected.contains("mimu_intrinsics"), "{corrected}");
    assert!(corrected.contains("--imu-models calibrated"), "{corrected}");
    // The noise block reads back through mimu's own Kalibr reader.
    let back = KalibrImu::parse(&text).unwrap();
    assert_eq!(back.rostopic, "/mimu/imu");
    assert!((back.gyroscope_random_walk - 2.1e-6).abs() < 1e-18);
    assert_eq!(yaml_float(2.1e-6), "2.100000000e-06");
}

/// Equal to the last bit or two (serde_json's default float parser is not exactly
/// round-trip).
fn same(got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 4.0 * f64::EPSILON * want.abs(),
        "{got} vs {want}"
    );
}

#[test]
fn the_json_export_holds_every_coefficient_with_sigma_and_unit() {
    let cal = mimu::verify::calibrate_simulated(
        &ImuTruth::default_unit(),
        &mimu::procedure::Procedure::paper(),
        3,
    )
    .unwrap();
    let coeffs = cal.coefficients();
    let text = serde_json::to_string(&coefficients_json(&coeffs, None)).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["format"], "mimu-coefficients-json/1");
    let sigma = coeffs.sigma.as_ref().expect("a calibration has sigmas");
    for r in 0..3 {
        for c in 0..3 {
            let k = &v["direct"]["gyro"]["k"];
            same(
                k["value"][r][c].as_f64().unwrap(),
                coeffs.direct.gyro.k[(r, c)],
            );
            same(k["sigma"][r][c].as_f64().unwrap(), sigma.gyro.k[(r, c)]);
            let s = &v["traditional"]["accel"]["s"];
            same(
                s["value"][r][c].as_f64().unwrap(),
                coeffs.traditional.accel.s[(r, c)],
            );
            same(s["sigma"][r][c].as_f64().unwrap(), sigma.accel.s[(r, c)]);
        }
        let b = &v["direct"]["accel"]["bias"];
        same(b["value"][r].as_f64().unwrap(), coeffs.direct.accel.bias[r]);
        same(b["sigma"][r].as_f64().unwrap(), sigma.accel.bias[r]);
        let c = &v["traditional"]["gyro"]["c"];
        same(
            c["value"][r].as_f64().unwrap(),
            coeffs.traditional.gyro.c[r],
        );
    }
    assert_eq!(v["direct"]["gyro"]["k"]["unit"], "deg/s per raw gyro unit");
    assert_eq!(v["direct"]["accel"]["bias"]["unit"], "g");
    assert_eq!(v["traditional"]["gyro"]["c"]["unit"], "raw gyro unit");
    assert_eq!(v["coefficients_id"], format!("{:016x}", coeffs.id()));
    // Exact coefficients have no sigma: null, not a made-up zero.
    let exact = ImuTruth::default_unit().exact_coefficients().unwrap();
    let v = coefficients_json(&exact, None);
    assert!(v["direct"]["gyro"]["k"]["sigma"].is_null());
}

#[test]
fn a_kalibr_imu_yaml_sets_the_simulated_noise() {
    let k = KalibrImu::parse(KALIBR_DOC_YAML).unwrap();
    assert_eq!(k.rostopic, "/imu0");
    assert_eq!(k.update_rate, 200.0);
    let mut noise = StaticNoise {
        rate_hz: 200.0,
        duration_s: 600.0,
        ..StaticNoise::default()
    };
    let default_gyro = noise.gyro.white_density;
    k.apply_to(&mut noise);
    assert_eq!(noise.gyro.white_density, 1.87e-4);
    assert_eq!(noise.accel.rate_random_walk, 4.33e-4);
    assert_eq!(noise.gyro.bias_instability, 0.0);
    // The log's noise is the file's (the default unit compensated exactly).
    let unit = ImuTruth::default_unit().without_imperfections();
    let log = write_static_noise_log(&unit, &noise, 2, Vec::new(), &[]).unwrap();
    let options = NoiseOptions {
        units: mimu::noise::Units::Coefficients(Box::new(unit.exact_coefficients().unwrap())),
        ..NoiseOptions::default()
    };
    let r = analyse_log(log.as_slice(), &options).unwrap();
    for c in &r.channels {
        let want = if c.sensor == "gyro" { 1.87e-4 } else { 1.86e-3 };
        let got = c.figures.unwrap().white.value;
        assert!(
            (got / want - 1.0).abs() < 0.05,
            "{}: {got} vs {want}",
            c.name
        );
    }
    assert!((r.gyro.noise_density / default_gyro - 1.0).abs() > 0.5);
}

#[test]
fn bad_kalibr_files_are_refused_naming_key_and_line() {
    let negative = KALIBR_DOC_YAML.replace("1.87e-04", "-1.87e-04");
    match KalibrImu::parse(&negative) {
        Err(KalibrError::Value { key, line, .. }) => {
            assert_eq!((key, line), ("gyroscope_noise_density", 6));
        }
        other => panic!("{other:?}"),
    }
    let text_value = KALIBR_DOC_YAML.replace("2.66e-05", "fast");
    let e = KalibrImu::parse(&text_value).unwrap_err();
    assert!(matches!(e, KalibrError::Yaml { line: Some(7), .. }), "{e}");
    assert!(e.to_string().contains("gyroscope_random_walk"), "{e}");
    let missing: String = KALIBR_DOC_YAML
        .lines()
        .filter(|l| !l.starts_with("accelerometer_random_walk"))
        .map(|l| format!("{l}\n"))
        .collect();
    let e = KalibrImu::parse(&missing).unwrap_err();
    assert!(e.to_string().contains("accelerometer_random_walk"), "{e}");
    let e = KalibrImu::parse("update_rate: [1, 2\n").unwrap_err();
    assert!(matches!(e, KalibrError::Yaml { .. }), "{e}");
    let zero_rate = KALIBR_DOC_YAML.replace("200.0", "0.0");
    let e = KalibrImu::parse(&zero_rate).unwrap_err();
    assert!(
        e.to_string().contains("update_rate") && e.to_string().contains("line 10"),
        "{e}"
    );
}

fn mimu(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(args)
        .output()
        .expect("run mimu")
}

#[test]
fn the_command_line_exports_and_imports() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    coeffs.write(std::path::Path::new(&p("c.toml"))).unwrap();
    std::fs::write(p("kalibr.yaml"), KALIBR_DOC_YAML).unwrap();
    let o = mimu(&[
        "simulate",
        "--static-noise",
        "-o",
        &p("s.csv"),
        "--duration-s",
        "60",
        "--noise-from",
        &p("kalibr.yaml"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mimu(&[
        "noise",
        &p("s.csv"),
        "--coeffs",
        &p("c.toml"),
        "--out-dir",
        &p("n"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let noise_json = format!("{}/noise.json", p("n"));
    let o = mimu(&[
        "export",
        "--coeffs",
        &p("c.toml"),
        "--noise",
        &noise_json,
        "--kalibr",
        &p("imu.yaml"),
        "--json",
        &p("c.json"),
        // A 60 s log shows no bias random walk (export_kalibr.rs tests the refusal).
        "--allow-unidentified",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = KalibrImu::read(std::path::Path::new(&p("imu.yaml"))).unwrap();
    assert!(
        (back.gyroscope_noise_density / 1.87e-4 - 1.0).abs() < 0.1,
        "{back:?}"
    );
    assert_eq!(back.update_rate, 100.0); // the log's rate (simulate's default)
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("c.json")).unwrap()).unwrap();
    assert!(
        json["noise"]["gyro"]["noise_density"]["value"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // Refusals: nothing to write; --kalibr without --noise; a bad yaml names its line.
    assert_eq!(
        mimu(&["export", "--coeffs", &p("c.toml")]).status.code(),
        Some(1)
    );
    assert_eq!(
        mimu(&["export", "--coeffs", &p("c.toml"), "--kalibr", &p("x.yaml")])
            .status
            .code(),
        Some(2)
    );
    std::fs::write(p("bad.yaml"), KALIBR_DOC_YAML.replace("1.86e-03", "-1")).unwrap();
    let o = mimu(&[
        "simulate",
        "--static-noise",
        "-o",
        &p("t.csv"),
        "--noise-from",
        &p("bad.yaml"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("accelerometer_noise_density") && err.contains("line 2"),
        "{err}"
    );
}
