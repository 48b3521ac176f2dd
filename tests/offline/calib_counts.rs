//! Raw outputs in counts (issue 12): a unit whose raw outputs are LSB counts (16.4 LSB
//! per °/s, 4096 LSB per g) calibrates, writes and reads its coefficient file and
//! verifies exactly as well as the same unit in nominal units, with the same condition
//! numbers; `mimu calibrate` and `mimu verify` take it end to end; and the default
//! simulated unit's headroom keeps the paper's ±300 / ±3600 °/s points in the estimate.

use mimu::coeffs::Coefficients;
use mimu::estimate::{Calibration, TriadEstimate};
use mimu::procedure::Procedure;
use mimu::sensor::FullScale;
use mimu::simulate::truth::{ImuTruth, TriadTruth};
use mimu::verify::{
    calibrate_simulated, verification_procedure, verify_simulated_with, NominalScale, Verification,
};
use nalgebra::Vector3;
use std::path::Path;
use std::process::{Command, Output};

use crate::sigma_common;

/// LSB per °/s of the counts unit (a ±2000 °/s MEMS gyro's setting).
const GYRO_LSB_PER_DEG_S: f64 = 16.4;
/// LSB per g of the counts unit (a ±8 g MEMS accelerometer's setting).
const ACCEL_LSB_PER_G: f64 = 4096.0;

/// `t` with its raw outputs `scale` times larger: forward model, noise, quantum and
/// range all scaled, so that with the same seed every raw sample is `scale` times the
/// original one (the same noise draws, the same quantization steps).
fn scaled_triad(t: &TriadTruth, scale: f64) -> TriadTruth {
    let mut s = *t;
    s.model.s *= scale;
    s.model.c *= scale;
    s.noise_sigma *= scale;
    s.quantum *= scale;
    s.range *= scale;
    s
}

fn scaled(t: &ImuTruth, gyro: f64, accel: f64) -> ImuTruth {
    ImuTruth {
        gyro: scaled_triad(&t.gyro, gyro),
        accel: scaled_triad(&t.accel, accel),
        gyro_g_sensitivity: t.gyro_g_sensitivity * gyro,
    }
}

fn quick_paper() -> Procedure {
    let mut p = Procedure::paper();
    p.samples_per_point = 100;
    p.repeats = 2;
    p
}

fn triads(c: &Calibration) -> [(&'static str, &TriadEstimate); 2] {
    [("gyro", &c.gyro), ("accel", &c.accel)]
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

#[test]
fn counts_calibrate_like_nominal_units_with_equal_condition_numbers() {
    let nominal = ImuTruth::default_unit();
    let counts = scaled(&nominal, GYRO_LSB_PER_DEG_S, ACCEL_LSB_PER_G);
    let proc = quick_paper();
    let cal_n = calibrate_simulated(&nominal, &proc, 21).unwrap();
    let cal_c = calibrate_simulated(&counts, &proc, 21).unwrap();
    for ((name, n), (_, c)) in triads(&cal_n).into_iter().zip(triads(&cal_c)) {
        // The condition numbers of the column-scaled designs do not see the units
        // (before issue 12: 2.8e3 for the direct accel fit in counts against 1.7).
        for (fit_n, fit_c) in [
            (&n.direct_fit, &c.direct_fit),
            (&n.traditional_fit, &c.traditional_fit),
        ] {
            assert!(
                close(fit_n.condition, fit_c.condition, 1e-6),
                "{name}: condition {} in nominal units, {} in counts",
                fit_n.condition,
                fit_c.condition
            );
            assert_eq!(fit_n.rank, fit_c.rank);
        }
        assert_eq!(n.points_used, c.points_used, "{name}");
        assert_eq!(n.saturated, c.saturated, "{name}");
    }
    // K in °/s (g) per count is K in °/s (g) per nominal unit over the LSB per unit;
    // the biases, in °/s and g, are the same.
    for (kn, kc, bn, bc, lsb) in [
        (
            cal_n.gyro.direct.k,
            cal_c.gyro.direct.k,
            cal_n.gyro.direct.bias,
            cal_c.gyro.direct.bias,
            GYRO_LSB_PER_DEG_S,
        ),
        (
            cal_n.accel.direct.k,
            cal_c.accel.direct.k,
            cal_n.accel.direct.bias,
            cal_c.accel.direct.bias,
            ACCEL_LSB_PER_G,
        ),
    ] {
        assert!((kc * lsb - kn).abs().max() < 1e-9, "{kc} vs {kn}");
        assert!((bc - bn).abs().max() < 1e-9, "{bc} vs {bn}");
    }

    // The coefficient file of the counts unit is written and read back (K of a
    // 4096 LSB/g triad has det ~1e-11: an absolute singularity bound refused it).
    let coeffs = cal_c.coefficients();
    let text = coeffs.to_toml().unwrap();
    let back = Coefficients::parse(&text).unwrap();
    assert_eq!(back.full_scale, counts.full_scale());
    assert!((back.direct.accel.k - coeffs.direct.accel.k).abs().max() < 1e-15);
    assert!(Coefficients::from_direct(back.direct).is_ok());

    // Compensated with its own coefficients, the counts unit's errors in °/s and g are
    // those of the nominal unit; so are the errors before compensation when the
    // nominal scale (16.4, 4096 LSB per unit) is given.
    let v_n = verify_simulated_with(
        &nominal,
        &cal_n.coefficients(),
        100,
        22,
        &NominalScale::unit(),
    )
    .unwrap();
    let lsb = NominalScale {
        gyro: Some(Vector3::repeat(GYRO_LSB_PER_DEG_S)),
        accel: Some(Vector3::repeat(ACCEL_LSB_PER_G)),
    };
    let v_c = verify_simulated_with(&counts, &back, 100, 22, &lsb).unwrap();
    let (sn, sc) = (v_n.summary(), v_c.summary());
    assert_eq!(sn.len(), 18);
    for (rn, rc) in sn.iter().zip(&sc) {
        let what = format!("{} axis {}", rn.sweep, rn.output_axis);
        for (a, b) in [
            (rn.direct.max_abs, rc.direct.max_abs),
            (rn.traditional.max_abs, rc.traditional.max_abs),
            (rn.raw.max_abs, rc.raw.max_abs),
            (rn.direct.rms, rc.direct.rms),
        ] {
            assert!(
                (a - b).abs() <= 1e-9 + 1e-6 * a.abs(),
                "{what}: {a:e} vs {b:e}"
            );
        }
        assert_eq!(rn.points, rc.points, "{what}");
    }
}

#[test]
fn the_default_nominal_scale_is_the_traditional_diagonal() {
    let counts = scaled(
        &ImuTruth::default_unit(),
        GYRO_LSB_PER_DEG_S,
        ACCEL_LSB_PER_G,
    );
    let coeffs = counts.exact_coefficients().unwrap();
    let v = verify_simulated_with(&counts, &coeffs, 20, 3, &NominalScale::default()).unwrap();
    let s_diag = |v: &Verification, gyro: bool| {
        v.sweeps
            .iter()
            .find(|s| (s.sensor == mimu::model::Sensor::Gyro) == gyro)
            .unwrap()
            .nominal_scale
    };
    assert_eq!(s_diag(&v, true), counts.gyro.model.s.diagonal());
    assert_eq!(s_diag(&v, false), counts.accel.model.s.diagonal());
    // Errors before compensation in °/s: the on-axis scale factor is divided out, the
    // z-into-x coupling (7 mrad × 3600 °/s ≈ 25 °/s) stays; nothing like counts.
    let gz = v.sweeps.iter().find(|s| s.name == "gyro_z").unwrap();
    let worst_x = gz
        .points
        .iter()
        .map(|p| p.raw_error.x.abs())
        .fold(0.0, f64::max);
    assert!(worst_x > 10.0 && worst_x < 60.0, "{worst_x}");
    // A zero nominal scale is refused, naming the axis.
    let bad = NominalScale {
        gyro: Some(Vector3::new(16.4, 0.0, 16.4)),
        accel: None,
    };
    let e = verify_simulated_with(&counts, &coeffs, 20, 3, &bad).unwrap_err();
    assert!(e.to_string().contains("axis y"), "{e}");
}

// A unit whose raw units are a millionth of the nominal ones (S ≈ 1e-6 I, det ~1e-18)
// and one a million times larger: both convert between models; the old absolute
// bound on det refused the first.
#[test]
fn exact_coefficients_exist_at_any_raw_scale() {
    for scale in [1e-6, 1e6] {
        let t = scaled(&ImuTruth::default_unit(), scale, scale);
        let c = t.exact_coefficients().unwrap();
        let text = c.to_toml().unwrap();
        let back = Coefficients::parse(&text).unwrap();
        let d = back.direct.gyro.k * scale - ImuTruth::default_unit().direct().unwrap().gyro.k;
        assert!(d.abs().max() < 1e-12, "{scale}: {d}");
    }
}

/// The paper's unit as it was before issue 12: output range equal to the nominal range.
fn without_headroom() -> ImuTruth {
    let mut t = ImuTruth::default_unit();
    let fs = FullScale::paper_unit();
    t.gyro.range = fs.gyro;
    t.accel.range = fs.accel;
    t
}

fn is_top_rate(label: &str) -> bool {
    let base = label.split('@').next().unwrap_or(label);
    ["/+300", "/-300", "/+3600", "/-3600"]
        .iter()
        .any(|s| base.ends_with(s))
}

#[test]
fn headroom_keeps_the_top_rates_in_the_estimate() {
    let proc = quick_paper();
    let cal = calibrate_simulated(&ImuTruth::default_unit(), &proc, 4).unwrap();
    assert!(cal.gyro.saturated.is_empty(), "{:?}", cal.gyro.saturated);
    // Every gyro point of the schedule is used (2 repeats of 9 + 9 + 11 pairs and the
    // static points).
    let gyro_points = proc
        .points
        .iter()
        .filter(|p| p.kind != mimu::procedure::PointKind::Position)
        .count();
    assert_eq!(cal.gyro.points_used, 2 * gyro_points);
    assert_eq!(cal.gyro.direct_fit.equations, 2 * (9 + 9 + 11));
    let v = verify_simulated_with(
        &ImuTruth::default_unit(),
        &cal.coefficients(),
        50,
        5,
        &NominalScale::unit(),
    )
    .unwrap();
    for s in &v.sweeps {
        assert!(s.points.iter().all(|p| !p.saturated), "{}", s.name);
    }
}

// Saturation handling, on the unit without headroom: the ±300 and ±3600 °/s points
// clamp, are left out and named, and the verification flags them. That the rest
// calibrates within its σ is the 20-seed coverage test below.
#[test]
fn a_unit_without_headroom_leaves_its_top_rates_out_and_says_so() {
    let truth = without_headroom();
    let cal = calibrate_simulated(&truth, &quick_paper(), 4).unwrap();
    let sat = &cal.gyro.saturated;
    assert!(!sat.is_empty());
    assert!(sat.iter().all(|l| is_top_rate(l)), "{sat:?}");
    // x ±300 (1.008 × 300 ± 0.5 ≥ 300) and z ±3600 (1.006 × 3600 + 0.6); y's
    // 0.989 × 300 stays inside.
    for top in ["xup/+300@", "xup/-300@", "zup/+3600@", "zup/-3600@"] {
        assert!(sat.iter().any(|l| l.starts_with(top)), "{top}: {sat:?}");
    }
    assert_eq!(cal.gyro.direct_fit.equations, 2 * (9 + 9 + 11 - 2));
    let v =
        verify_simulated_with(&truth, &cal.coefficients(), 20, 5, &NominalScale::unit()).unwrap();
    let flagged: usize = v
        .summary()
        .iter()
        .filter(|r| r.output_axis == 0)
        .map(|r| r.saturated)
        .sum();
    assert!(flagged >= 2, "{flagged}");
}

/// σ coverage of the unit without headroom, its top rates left out: seeds 1..=20 of the
/// quick procedure (100 samples per point, 2 repeats), 480 z over K and b of both
/// triads, against the shared bounds (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 % beyond
/// 3σ).
#[test]
fn without_headroom_the_sigma_of_what_is_left_cover_the_errors_over_20_seeds() {
    let truth = without_headroom();
    let exact = truth.direct().unwrap();
    let mut z = Vec::new();
    for seed in 1..=20 {
        let cal = calibrate_simulated(&truth, &quick_paper(), seed).unwrap();
        assert!(
            !cal.gyro.saturated.is_empty(),
            "seed {seed}: nothing saturated"
        );
        z.extend(sigma_common::direct_z(&cal, &exact));
    }
    eprintln!("without headroom: {}", sigma_common::stats(&z));
    sigma_common::assert_covers("without headroom, seeds 1..=20", &z);
}

/// The default unit in counts with a 1-LSB quantum (0.061 °/s, 0.24 mg: below the
/// noise of 0.05–0.2 °/s and 1 mg, so the quantization is dithered): the unit of the
/// command-line test's truth file.
fn counts_unit_with_1_lsb_quantum() -> ImuTruth {
    let mut t = scaled(
        &ImuTruth::default_unit(),
        GYRO_LSB_PER_DEG_S,
        ACCEL_LSB_PER_G,
    );
    t.gyro.quantum = Vector3::repeat(1.0);
    t.accel.quantum = Vector3::repeat(1.0);
    t
}

/// σ coverage in counts, the 1-LSB quantum included: seeds 1..=20 of the quick
/// procedure, 480 z over K (°/s or g per count) and b of both triads, against the
/// shared bounds (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 % beyond 3σ).
#[test]
fn the_counts_units_sigma_cover_the_errors_over_20_seeds() {
    let truth = counts_unit_with_1_lsb_quantum();
    let exact = truth.direct().unwrap();
    let mut z = Vec::new();
    for seed in 1..=20 {
        let cal = calibrate_simulated(&truth, &quick_paper(), seed).unwrap();
        z.extend(sigma_common::direct_z(&cal, &exact));
    }
    eprintln!("counts, 1-LSB quantum: {}", sigma_common::stats(&z));
    sigma_common::assert_covers("counts with a 1-LSB quantum, seeds 1..=20", &z);
}

// ---- the command line, end to end ----

fn mimu(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = mimu(dir, args);
    assert!(
        o.status.success(),
        "mimu {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn toml_vec(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The default unit in counts with a 1-LSB quantum, as a truth file.
fn counts_truth_toml() -> String {
    let t = ImuTruth::default_unit();
    let mut out = String::new();
    for (name, tr, lsb) in [
        ("gyro", &t.gyro, GYRO_LSB_PER_DEG_S),
        ("accel", &t.accel, ACCEL_LSB_PER_G),
    ] {
        let s = tr.model.s * lsb;
        let rows: Vec<String> = (0..3)
            .map(|r| toml_vec(&[s[(r, 0)], s[(r, 1)], s[(r, 2)]]))
            .collect();
        out += &format!(
            "[{name}]\ns = [{}]\nc = {}\nnoise_sigma = {}\nquantum = [1.0, 1.0, 1.0]\nrange = {}\n\n",
            rows.join(", "),
            toml_vec((tr.model.c * lsb).as_slice()),
            toml_vec((tr.noise_sigma * lsb).as_slice()),
            toml_vec((tr.range * lsb).as_slice()),
        );
    }
    out
}

fn table_rows(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("table3.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// A gross check that a coefficient file in counts holds the default unit's
/// calibration: |z| < 5 (6e-7 per value for honest σ). That these σ cover the errors,
/// the 1-LSB quantum included, is
/// `the_counts_units_sigma_cover_the_errors_over_20_seeds`.
fn assert_the_units_calibration(c: &Coefficients) {
    let sigma = c.sigma.unwrap();
    let exact = ImuTruth::default_unit().direct().unwrap();
    for (got, want, s, lsb) in [
        (&c.direct.gyro, &exact.gyro, &sigma.gyro, GYRO_LSB_PER_DEG_S),
        (&c.direct.accel, &exact.accel, &sigma.accel, ACCEL_LSB_PER_G),
    ] {
        for i in 0..9 {
            let z = (got.k[i] * lsb - want.k[i]).abs() / (s.k[i] * lsb);
            assert!(z < 5.0, "k[{i}] {z:.1} σ");
        }
        for i in 0..3 {
            let z = (got.bias[i] - want.bias[i]).abs() / s.bias[i];
            assert!(z < 5.0, "bias[{i}] {z:.1} σ");
        }
    }
}

/// The verification table of the counts unit: 18 rows, every point used, errors in
/// °/s and g before and after compensation.
fn assert_the_verification_table(rows: &[Vec<String>]) {
    assert_eq!(rows.len(), 18);
    let procedure = verification_procedure(1);
    assert_eq!(
        rows.iter()
            .filter(|r| r[2] == "x")
            .map(|r| r[4].parse::<usize>().unwrap())
            .sum::<usize>(),
        procedure.points.len(),
        "every point used"
    );
    for r in rows {
        let f = |i: usize| r[i].parse::<f64>().unwrap();
        let (raw, direct, trad) = (f(6), f(8), f(10));
        let (before_max, after_max) = if r[1] == "gyro" {
            (60.0, 0.1)
        } else {
            (0.05, 1e-3)
        };
        // Before: in °/s and g at the nominal scale (scale factor, coupling and
        // bias: at most ~30 °/s and 40 mg), not raw counts minus °/s.
        assert!(raw < before_max, "{r:?}");
        assert!(direct < after_max && trad < after_max, "{r:?}");
        assert!(direct < raw / 10.0, "{r:?}");
    }
}

/// The default full scale is the nominal-unit range: every accelerometer position
/// (4096 counts at 1 g) is beyond 57.5; the error says to give it in counts.
fn assert_the_nominal_full_scale_is_refused(d: &Path) {
    let o = mimu(d, &["calibrate", "cal.csv", "-o", "c.toml"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--accel-full-scale") && err.contains("counts"),
        "{err}"
    );
    assert!(!d.join("c.toml").exists());
}

/// `mimu verify` of the calibration `c.toml` in `d` on a counts verification record,
/// with the nominal scale in LSB per unit.
fn verify_counts_on_the_command_line(d: &Path, spp: &[&str], fs: &[&str]) {
    ok(
        d,
        &[
            &[
                "simulate",
                "-o",
                "ver.csv",
                "--verification",
                "--truth",
                "counts.toml",
                "--seed",
                "2",
            ][..],
            spp,
        ]
        .concat(),
    );
    let out = ok(
        d,
        &[
            &[
                "verify",
                "--coeffs",
                "c.toml",
                "--record",
                "ver.csv",
                "--out-dir",
                "v",
                "--gyro-nominal-scale",
                "16.4",
                "--accel-nominal-scale",
                "4096",
            ][..],
            fs,
        ]
        .concat(),
    );
    assert!(out.contains("after direct"), "{out}");
    assert_the_verification_table(&table_rows(&d.join("v")));
}

#[test]
fn counts_through_calibrate_and_verify_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("counts.toml"), counts_truth_toml()).unwrap();
    let spp = ["--samples-per-point", "100"];
    ok(
        d,
        &[
            &["simulate", "-o", "cal.csv", "--truth", "counts.toml"][..],
            &spp,
            &["--repeats", "2"],
        ]
        .concat(),
    );
    assert_the_nominal_full_scale_is_refused(d);
    let fs = [
        "--gyro-full-scale",
        "5658,5658,67896",
        "--accel-full-scale",
        "235520",
    ];
    let report = ok(
        d,
        &[&["calibrate", "cal.csv", "-o", "c.toml"][..], &fs].concat(),
    );
    assert!(report.contains("condition"), "{report}");
    assert_the_units_calibration(&Coefficients::read(&d.join("c.toml")).unwrap());
    verify_counts_on_the_command_line(d, &spp, &fs);
}
