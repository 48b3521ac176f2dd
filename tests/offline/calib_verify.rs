//! End to end: `mimu simulate` → `mimu calibrate` → coefficient file, and verification
//! (Table 3): both compensations agree within the noise, the files and plots exist.

use mimu::coeffs::Coefficients;
use mimu::kernel::status::RawLimits;
use mimu::procedure::Procedure;
use mimu::sensor::FullScale;
use mimu::simulate::truth::ImuTruth;
use mimu::verify::{calibrate_simulated, verify_record, verify_simulated};
use nalgebra::Vector3;
use std::path::Path;
use std::process::Command;

fn mimu(dir: &Path, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_mimu"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "mimu {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn simulate_then_calibrate_recovers_the_truth_within_the_reported_uncertainty() {
    let dir = tempfile::tempdir().unwrap();
    mimu(
        dir.path(),
        &[
            "simulate",
            "-o",
            "rec.csv",
            "--samples-per-point",
            "100",
            "--repeats",
            "2",
            "--seed",
            "9",
        ],
    );
    let report = mimu(dir.path(), &["calibrate", "rec.csv", "-o", "c.toml"]);
    assert!(report.contains("± "), "{report}");
    assert!(report.contains("condition"), "{report}");
    let c = Coefficients::read(&dir.path().join("c.toml")).unwrap();
    let sigma = c.sigma.expect("calibrate writes uncertainties");
    let truth = ImuTruth::default_unit();
    let exact = truth.direct().unwrap();
    let mut worst: f64 = 0.0;
    for (d, e, s) in [
        (&c.direct.gyro, &exact.gyro, &sigma.gyro),
        (&c.direct.accel, &exact.accel, &sigma.accel),
    ] {
        for i in 0..9 {
            worst = worst.max((d.k[i] - e.k[i]).abs() / s.k[i]);
        }
        for i in 0..3 {
            worst = worst.max((d.bias[i] - e.bias[i]).abs() / s.bias[i]);
        }
    }
    assert!(worst < 4.5, "worst error {worst:.2} σ");
    assert!(c.extra.contains_key("diagnostics"));
}

#[test]
fn exact_record_through_files_recovers_both_models_to_1e_9() {
    let dir = tempfile::tempdir().unwrap();
    mimu(
        dir.path(),
        &[
            "simulate",
            "-o",
            "rec.csv",
            "--exact",
            "--samples-per-point",
            "2",
            "--repeats",
            "1",
        ],
    );
    mimu(dir.path(), &["calibrate", "rec.csv", "-o", "c.toml"]);
    let c = Coefficients::read(&dir.path().join("c.toml")).unwrap();
    let truth = ImuTruth::default_unit();
    let exact = truth.direct().unwrap();
    let err = [
        (c.direct.gyro.k - exact.gyro.k).abs().max(),
        (c.direct.gyro.bias - exact.gyro.bias).abs().max(),
        (c.direct.accel.k - exact.accel.k).abs().max(),
        (c.direct.accel.bias - exact.accel.bias).abs().max(),
        (c.traditional.gyro.s - truth.gyro.model.s).abs().max(),
        (c.traditional.gyro.c - truth.gyro.model.c).abs().max(),
        (c.traditional.accel.s - truth.accel.model.s).abs().max(),
        (c.traditional.accel.c - truth.accel.model.c).abs().max(),
    ];
    assert!(err.iter().all(|e| *e < 1e-9), "{err:?}");
}

#[test]
fn direct_and_traditional_compensations_agree_within_the_noise() {
    let truth = ImuTruth::default_unit();
    let mut proc = Procedure::paper();
    proc.samples_per_point = 200;
    let cal = calibrate_simulated(&truth, &proc, 5).unwrap();
    let coeffs = cal.coefficients();
    let v = verify_simulated(&truth, &coeffs, 200, 6).unwrap();
    let mut compared = 0;
    for sweep in &v.sweeps {
        let (sig_k, sig_b) = match sweep.sensor {
            mimu::model::Sensor::Gyro => (cal.gyro.sigma.k, cal.gyro.sigma.bias),
            mimu::model::Sensor::Accel => (cal.accel.sigma.k, cal.accel.sigma.bias),
        };
        for p in sweep.points.iter().filter(|p| !p.saturated) {
            // Raw output ≈ reference + raw error; the two estimates differ by far less
            // than their own uncertainty propagated to this output.
            let raw = p.reference + p.raw_error;
            for j in 0..3 {
                let bound: f64 =
                    3.0 * ((0..3).map(|i| sig_k[(j, i)] * raw[i].abs()).sum::<f64>() + sig_b[j]);
                let d = (p.direct_error[j] - p.traditional_error[j]).abs();
                assert!(
                    d <= bound,
                    "{} axis {j}: direct and traditional differ by {d:e} > {bound:e}",
                    p.label
                );
                // And both remove the error: far below the raw error on the input axis.
                compared += 1;
            }
        }
        // Compensation removes the growth of the error with the input.
        let worst_raw = sweep
            .points
            .iter()
            .filter(|p| !p.saturated)
            .map(|p| p.raw_error.abs().max())
            .fold(0.0, f64::max);
        let worst_direct = sweep
            .points
            .iter()
            .filter(|p| !p.saturated)
            .map(|p| p.direct_error.abs().max())
            .fold(0.0, f64::max);
        assert!(
            worst_direct < worst_raw / 20.0,
            "{}: {worst_direct:e} vs raw {worst_raw:e}",
            sweep.name
        );
    }
    assert!(compared > 100);
    assert_eq!(v.sweeps.len(), 6);
}

#[test]
fn verify_from_a_record_file_and_from_the_simulator_give_the_same_table() {
    let dir = tempfile::tempdir().unwrap();
    mimu(
        dir.path(),
        &[
            "simulate",
            "-o",
            "ver.csv",
            "--verification",
            "--samples-per-point",
            "50",
            "--seed",
            "3",
        ],
    );
    let truth = ImuTruth::default_unit();
    let coeffs = truth.exact_coefficients().unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(dir.path().join("ver.csv")).unwrap());
    let from_file =
        verify_record(file, &coeffs, &mimu::estimate::EstimateOptions::default()).unwrap();
    let from_memory = verify_simulated(&truth, &coeffs, 50, 3).unwrap();
    assert_eq!(from_file.summary(), from_memory.summary());
}

#[test]
fn verify_with_no_arguments_prints_table_3_and_writes_csv_and_one_png_per_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = mimu(dir.path(), &["verify"]);
    assert!(
        out.contains("after direct") && out.contains("after traditional"),
        "{out}"
    );
    let vdir = dir.path().join("out/verify");
    for name in ["table3.csv", "points.csv"] {
        let text = std::fs::read_to_string(vdir.join(name)).unwrap();
        assert!(!text.to_lowercase().contains("nan"), "{name} has NaN");
    }
    for name in [
        "gyro_x", "gyro_y", "gyro_z", "accel_xz", "accel_xy", "accel_yz",
    ] {
        let bytes = std::fs::read(vdir.join(format!("{name}.png"))).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{name}");
    }
    let entries: Vec<_> = std::fs::read_dir(&vdir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(entries.len(), 8, "no temporary files left: {entries:?}");
}

#[test]
fn a_truth_file_configures_the_simulated_unit() {
    let dir = tempfile::tempdir().unwrap();
    mimu(
        dir.path(),
        &[
            "simulate",
            "-o",
            "a.csv",
            "--samples-per-point",
            "2",
            "--repeats",
            "1",
            "--write-truth",
            "t.toml",
        ],
    );
    let text = std::fs::read_to_string(dir.path().join("t.toml")).unwrap();
    // A 5 % scale-factor error on the x gyro and a 2 g accelerometer z bias.
    let edited = text.replacen("s = [[1.008,", "s = [[1.05,", 1).replacen(
        "c = [0.02, -0.015, 0.025]",
        "c = [0.02, -0.015, 2.0]",
        1,
    );
    assert_ne!(edited, text);
    std::fs::write(dir.path().join("t.toml"), edited).unwrap();
    mimu(
        dir.path(),
        &[
            "simulate",
            "-o",
            "b.csv",
            "--exact",
            "--samples-per-point",
            "2",
            "--repeats",
            "1",
            "--truth",
            "t.toml",
        ],
    );
    mimu(
        dir.path(),
        &[
            "calibrate",
            "b.csv",
            "-o",
            "c.toml",
            "--gyro-full-scale",
            "inf",
        ],
    );
    let c = Coefficients::read(&dir.path().join("c.toml")).unwrap();
    assert!((c.traditional.gyro.s[(0, 0)] - 1.05).abs() < 1e-9);
    assert!((c.traditional.accel.c[2] - 2.0).abs() < 1e-9);
}

/// The unit's full scale goes from the calibration to the coefficient file's
/// `[sensor]` table, so that a compensator flags saturation against that unit's range.
#[test]
fn the_coefficient_file_carries_the_full_scale_the_calibration_used() {
    let dir = tempfile::tempdir().unwrap();
    let mut proc = Procedure::paper();
    proc.samples_per_point = 20;
    proc.repeats = 1;
    let cfg = mimu::simulate::turntable::TurntableConfig::default();
    let truth = ImuTruth::default_unit();
    let rec = mimu::simulate::turntable::write_record(&truth, &proc, &cfg, 4, Vec::new(), &[]);
    std::fs::write(dir.path().join("rec.csv"), rec.unwrap()).unwrap();
    mimu(
        dir.path(),
        &[
            "calibrate",
            "rec.csv",
            "-o",
            "c.toml",
            "--gyro-full-scale",
            "450,500,4000",
            "--accel-full-scale",
            "60",
        ],
    );
    let text = std::fs::read_to_string(dir.path().join("c.toml")).unwrap();
    assert!(text.contains("[sensor]"), "{text}");
    let c = Coefficients::parse(&text).unwrap();
    let want = FullScale {
        gyro: Vector3::new(450.0, 500.0, 4000.0),
        accel: Vector3::repeat(60.0),
    };
    assert_eq!(c.full_scale, Some(want));
    assert_eq!(
        RawLimits::from_full_scale(&c.full_scale_or_default()),
        RawLimits {
            gyro: [450.0, 500.0, 4000.0],
            accel: [60.0; 3],
        }
    );
    // The default is the simulated default unit's range (the paper's nominal ranges
    // + 15 % headroom since issue 12), written as such.
    mimu(dir.path(), &["calibrate", "rec.csv", "-o", "d.toml"]);
    let d = Coefficients::read(&dir.path().join("d.toml")).unwrap();
    assert_eq!(d.full_scale, Some(FullScale::simulated_unit()));
    assert_eq!(d.full_scale, truth.full_scale());
}

#[test]
fn a_simulated_calibration_carries_the_units_ranges_and_an_unlimited_one_none() {
    let mut truth = ImuTruth::default_unit();
    truth.gyro.range = Vector3::new(350.0, 320.0, 3700.0);
    truth.accel.range = Vector3::new(40.0, 45.0, 30.0);
    let mut proc = Procedure::paper();
    proc.samples_per_point = 20;
    proc.repeats = 1;
    let cal = calibrate_simulated(&truth, &proc, 3).unwrap();
    let c = Coefficients::parse(&cal.coefficients().to_toml().unwrap()).unwrap();
    assert_eq!(
        c.full_scale,
        Some(FullScale {
            gyro: truth.gyro.range,
            accel: truth.accel.range,
        })
    );
    // An exact unit has no range: the file has no `[sensor]` table (it holds finite
    // numbers only), and a compensator falls back to the default unit.
    let exact = ImuTruth::default_unit().without_imperfections();
    let cal = calibrate_simulated(&exact, &proc, 3).unwrap();
    assert_eq!(cal.options.full_scale, FullScale::unlimited());
    let text = cal.coefficients().to_toml().unwrap();
    assert!(!text.contains("[sensor]"), "{text}");
    assert_eq!(Coefficients::parse(&text).unwrap().full_scale, None);
}
