//! Refusals that name their real cause (issue 21, item 5): points left out as
//! saturated named (sample, value, full scale in raw units) before what their absence
//! caused; raw outputs that look like counts under the default full scale; condition
//! numbers that a constant raw offset does not change.

use mimu::estimate::saturation::SaturatedPoint;
use mimu::estimate::{calibrate_record, EstimateError, EstimateOptions};
use mimu::sensor::FullScale;
use mimu::simulate::handheld::{self, HandheldConfig};
use mimu::simulate::truth::ImuTruth;
use nalgebra::Vector3;

/// The hand-held session (six holds, three 360° turns) of `truth`, as record text.
fn handheld_record(truth: &ImuTruth, seed: u64) -> Vec<u8> {
    let config = HandheldConfig {
        latitude_deg: None,
        ..HandheldConfig::default()
    };
    handheld::write_record(truth, &config, seed, Vec::new(), &[]).unwrap()
}

/// The default unit with its gyro outputs in raw a.u. of `1/scale` °/s on the axes
/// `axes` (and no clamp of its own): the default full scale (±345 °/s as raw units)
/// no longer fits those axes.
fn unit_in_raw_au(scale: f64, axes: &[usize]) -> ImuTruth {
    let mut t = ImuTruth::default_unit();
    for &i in axes {
        let row = t.gyro.model.s.row(i) * scale;
        t.gyro.model.s.set_row(i, &row);
        t.gyro.model.c[i] *= scale;
        t.gyro.noise_sigma[i] *= scale;
        t.gyro.quantum[i] *= scale;
    }
    t.gyro.range = Vector3::repeat(f64::INFINITY);
    t
}

fn saturated_refusal(text: &[u8]) -> (EstimateError, Vec<SaturatedPoint>) {
    match calibrate_record(text, &EstimateOptions::default()) {
        Err(e @ EstimateError::Saturated { sensor: "gyro", .. }) => {
            let EstimateError::Saturated { points, .. } = &e else {
                unreachable!()
            };
            let points = points.clone();
            (e, points)
        }
        other => panic!("expected the saturated points named, got {other:?}"),
    }
}

// Before: "gyro: the rotations and rate pairs do not excite the x axis (no rotation or
// rate pair about x: add a rotation about x ...)" — while the turn about x was in the
// record, left out because its x samples reach 570 a.u. against the default 345.
#[test]
fn a_turn_left_out_as_saturated_is_named_before_the_axis_it_leaves_unexcited() {
    let text = handheld_record(&unit_in_raw_au(3.0, &[0]), 1);
    let (e, points) = saturated_refusal(&text);
    let labels: Vec<&str> = points.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(labels, ["turn/x"], "{e}");
    let p = &points[0];
    assert_eq!((p.axis, p.kind, p.full_scale), ("x", "rotation", 345.0));
    assert!(p.sample.value.abs() >= 345.0, "{e}");
    // The sample is the record's own: its line holds that value.
    let text = String::from_utf8(text).unwrap();
    let line = text.lines().nth(p.sample.line as usize - 1).unwrap();
    assert!(line.starts_with("turn/x,rotation"), "{line}");
    assert!(p.sample.t_ns.is_some_and(|t| line.contains(&t.to_string())));
    let m = e.to_string();
    eprintln!("{m}");
    let named = m.find("turn/x (rotation, line").expect(&m);
    let unexcited = m.find("do not excite the x axis").expect(&m);
    assert!(named < unexcited, "{m}");
    assert!(
        m.contains("at or beyond the full scale 345 raw units"),
        "{m}"
    );
    assert!(m.contains("--gyro-full-scale"), "{m}");
    // What the estimate said before, now after the saturated points.
    let EstimateError::Saturated { without, .. } = e else {
        unreachable!()
    };
    assert!(
        matches!(*without, EstimateError::NotExcited { axis: "x", .. }),
        "{without}"
    );
}

// Before: "gyro: 0 rate pairs, at least 4 are needed ...; 3 points were left out as
// saturated: check the full scale" — a count, no point, sample or value.
#[test]
fn every_turn_left_out_as_saturated_is_named_with_its_sample() {
    let text = handheld_record(&unit_in_raw_au(25.0, &[0, 1, 2]), 2);
    let (e, points) = saturated_refusal(&text);
    let labels: Vec<&str> = points.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(labels, ["turn/x", "turn/y", "turn/z"], "{e}");
    for (p, axis) in points.iter().zip(["x", "y", "z"]) {
        assert_eq!(p.axis, axis, "{e}");
        assert!(p.sample.value.abs() >= p.full_scale, "{e}");
    }
    let m = e.to_string();
    assert!(
        m.starts_with("gyro: 3 of 9 points were left out as saturated"),
        "{m}"
    );
    // The inner refusal (what was said before) does not count them a second time.
    assert_eq!(m.matches("left out as saturated").count(), 1, "{m}");
    assert!(
        m.contains("without them: gyro: 0 rate pairs, at least 4"),
        "{m}"
    );
}

/// The default unit in 16-bit offset-binary counts (81.92 per °/s, 8192 per g,
/// zero at 32768, clamped to ±65535 as the symmetric check sees them).
fn unit_in_counts() -> ImuTruth {
    let mut t = ImuTruth::default_unit();
    for (triad, per_unit) in [(&mut t.gyro, 81.92), (&mut t.accel, 8192.0)] {
        triad.model.s *= per_unit;
        triad.model.c = triad.model.c * per_unit + Vector3::repeat(32768.0);
        triad.noise_sigma *= per_unit;
        triad.quantum = Vector3::repeat(1.0);
        triad.range = Vector3::repeat(65535.0);
    }
    t
}

// Before: "gyro: 0 rate pairs, at least 4 are needed; 9 points were left out as
// saturated: check the full scale ..." — nothing said of what the data look like.
#[test]
fn counts_under_the_default_full_scale_are_refused_naming_the_option() {
    let text = handheld_record(&unit_in_counts(), 3);
    match calibrate_record(&text[..], &EstimateOptions::default()) {
        Err(
            e @ EstimateError::Saturated {
                sensor: "gyro",
                counts_level: Some(level),
                ..
            },
        ) => {
            assert!((level - 32768.0).abs() < 100.0, "{e}");
            let m = e.to_string();
            assert!(m.contains("look like counts"), "{m}");
            assert!(m.contains("16-bit offset-binary"), "{m}");
            assert!(m.contains("--gyro-full-scale"), "{m}");
        }
        other => panic!("expected counts named, got {other:?}"),
    }
    // With the full scale in counts the same record calibrates.
    let options = EstimateOptions {
        full_scale: FullScale {
            gyro: Vector3::repeat(65535.0),
            accel: Vector3::repeat(65535.0),
        },
        ..EstimateOptions::default()
    };
    let cal = calibrate_record(&text[..], &options).unwrap();
    assert!((cal.gyro.direct.k[(0, 0)] * 81.92 - 1.0 / 1.008).abs() < 1e-2);
}

/// Calibrate the hand-held session of the default unit (no clamp, no full scale) as
/// simulated, and with `offset` added to every raw gyro and accelerometer output.
fn calibrate_with_offset(seed: u64, offset: f64) -> [mimu::estimate::Calibration; 2] {
    let mut truth = ImuTruth::default_unit();
    truth.gyro.range = Vector3::repeat(f64::INFINITY);
    truth.accel.range = Vector3::repeat(f64::INFINITY);
    let config = HandheldConfig {
        latitude_deg: None,
        ..HandheldConfig::default()
    };
    let (mut plain, mut moved) = (
        mimu::estimate::Accumulator::new(),
        mimu::estimate::Accumulator::new(),
    );
    let o = Vector3::repeat(offset);
    handheld::simulate_rows(&truth, &config, seed, |row| {
        plain.add(row)?;
        let shifted = mimu::record::Row {
            gyro_raw: row.gyro_raw + o,
            accel_raw: row.accel_raw + o,
            ..*row
        };
        moved.add(&shifted)
    })
    .unwrap();
    let options = EstimateOptions {
        full_scale: FullScale {
            gyro: Vector3::repeat(f64::INFINITY),
            accel: Vector3::repeat(f64::INFINITY),
        },
        ..EstimateOptions::default()
    };
    [plain, moved].map(|acc| mimu::estimate::calibrate_points(&acc.finish(), &options).unwrap())
}

// Before: the gyro fit's condition number 5.07 without the offset and 447 with it
// (the bias column against raw columns that all carry 32768).
#[test]
fn a_constant_raw_offset_changes_no_condition_number_and_moves_only_the_bias() {
    let offset = 32768.0;
    let [a, b] = calibrate_with_offset(4, offset);
    for (name, ta, tb) in [("gyro", &a.gyro, &b.gyro), ("accel", &a.accel, &b.accel)] {
        for (fa, fb) in [
            (&ta.direct_fit, &tb.direct_fit),
            (&ta.traditional_fit, &tb.traditional_fit),
        ] {
            eprintln!("{name}: condition {} vs {}", fa.condition, fb.condition);
            assert!(
                (fb.condition / fa.condition - 1.0).abs() < 1e-6,
                "{name}: {} vs {}",
                fa.condition,
                fb.condition
            );
        }
        let (ka, kb) = (&ta.direct.k, &tb.direct.k);
        assert!((kb - ka).amax() < 1e-9 * ka.amax(), "{name}: {ka} vs {kb}");
        // b absorbs −K·offset; the traditional c moves by +offset, S stays.
        let expected_b = ta.direct.bias - ka * Vector3::repeat(offset);
        let tol = 1e-9 * (ka * Vector3::repeat(offset)).amax();
        assert!((tb.direct.bias - expected_b).amax() < tol, "{name}");
        let (sa, sb) = (&ta.traditional.s, &tb.traditional.s);
        assert!((sb - sa).amax() < 1e-9 * sa.amax(), "{name}");
        let expected_c = ta.traditional.c + Vector3::repeat(offset);
        assert!(
            (tb.traditional.c - expected_c).amax() < 1e-9 * offset,
            "{name}"
        );
    }
}

fn points_of(text: &[u8]) -> Vec<mimu::estimate::PointMean> {
    let mut rows = mimu::record::RecordReader::new(text);
    let mut acc = mimu::estimate::Accumulator::new();
    while let Some(row) = rows.next_row().unwrap() {
        acc.add(&row).unwrap();
    }
    acc.finish()
}

fn counts_full_scale() -> EstimateOptions {
    EstimateOptions {
        full_scale: FullScale {
            gyro: Vector3::repeat(65535.0),
            accel: Vector3::repeat(65535.0),
        },
        ..EstimateOptions::default()
    }
}

// Before: a turn's compensated *mean rate* (about 90 °/s) was reported as its error.
#[test]
fn verify_compares_a_rotation_by_its_angle() {
    let truth = ImuTruth::default_unit();
    let cal =
        calibrate_record(&handheld_record(&truth, 5)[..], &EstimateOptions::default()).unwrap();
    let v = mimu::verify::verify_record_with(
        &handheld_record(&truth, 6)[..],
        &cal.coefficients(),
        &EstimateOptions::default(),
        &mimu::verify::NominalScale::unit(),
    )
    .unwrap();
    let turns = v.sweeps.iter().find(|s| s.name == "turn").unwrap();
    assert!(turns.angles && turns.unit() == "deg");
    assert_eq!(turns.points.len(), 3);
    let coeffs = cal.coefficients();
    for p in &turns.points {
        assert_eq!(p.reference.norm(), 360.0, "{}", p.label);
        // The old comparison: the compensated mean rate against a zero reference.
        let record_points = points_of(&handheld_record(&truth, 6));
        let q = record_points.iter().find(|q| q.label == p.label).unwrap();
        assert!(coeffs.direct.gyro.apply(&q.gyro_mean).norm() > 50.0);
        // Hand-held turns of 360° through K, b: within a few hundredths of a degree;
        // before compensation the unit's scale errors (about 1 %) show.
        assert!(
            p.direct_error.amax() < 0.2,
            "{}: {}",
            p.label,
            p.direct_error
        );
        assert!(p.traditional_error.amax() < 0.2, "{}", p.label);
        assert!(p.raw_error.amax() > 1.0, "{}: {}", p.label, p.raw_error);
    }
    let text = v.table_text();
    assert!(text.contains("x deg "), "{text}");
}

// Before: `mimu verify --record` checked saturation against the default 345 °/s and
// 57.5 g whatever the coefficient file said, so a record in counts was all saturated.
#[test]
fn verify_takes_the_full_scale_from_the_coefficient_file() {
    let dir = std::env::temp_dir().join(format!("mimu-verify-fs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unit = unit_in_counts();
    let cal = calibrate_record(&handheld_record(&unit, 7)[..], &counts_full_scale()).unwrap();
    let coeffs = dir.join("c.toml");
    cal.coefficients().write(&coeffs).unwrap();
    let record = dir.join("v.csv");
    std::fs::write(&record, handheld_record(&unit, 8)).unwrap();
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mimu"))
            .args(["verify", "--no-files", "--coeffs"])
            .arg(&coeffs)
            .arg("--record")
            .arg(&record)
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        String::from_utf8(out.stdout).unwrap()
    };
    // Below the heading, a sweep with points left out says "N saturated".
    let flagged = |text: &str| text.lines().skip(2).any(|l| l.contains("saturated"));
    let text = run(&[]);
    assert!(!flagged(&text), "{text}");
    // The old default (a flag still overrides the file): every turn saturated.
    let text = run(&["--gyro-full-scale", "345,345,4140"]);
    assert!(text.contains("3 saturated"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn mimu(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(args)
        .output()
        .unwrap()
}

// Before: "gyro: 0 rate pairs, at least 4 are needed (the unknowns plus one, for the
// residual variance)" — true, but neither the cause (the file places holds only) nor
// the fix.
#[test]
fn a_segments_file_of_holds_alone_says_what_to_add() {
    let dir = std::env::temp_dir().join(format!("mimu-holds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, segs, holds) = (dir.join("l.csv"), dir.join("s.csv"), dir.join("h.csv"));
    let out = mimu(&[
        "simulate".as_ref(),
        "--log".as_ref(),
        log.as_os_str(),
        "--segments-out".as_ref(),
        segs.as_os_str(),
        "--log-rate-hz".as_ref(),
        "100".as_ref(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let text = std::fs::read_to_string(&segs).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| !l.contains(",rate,") || l.contains(",rate,0,0,0,"))
        .collect();
    std::fs::write(&holds, kept.join("\n") + "\n").unwrap();
    let coeffs = dir.join("c.toml");
    let out = mimu(&[
        "calibrate".as_ref(),
        "--log".as_ref(),
        log.as_os_str(),
        "--segments".as_ref(),
        holds.as_os_str(),
        "-o".as_ref(),
        coeffs.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("0 rate pairs"), "{err}");
    assert!(err.contains("places no rate pair and no turn"), "{err}");
    assert!(
        err.contains("`rotation` lines") && err.contains("--free"),
        "{err}"
    );
    assert!(!coeffs.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
