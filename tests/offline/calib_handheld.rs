//! Hand-held sessions (holds and known-angle rotations, no rate pairs), tolerant rate
//! pairing with encoder-like measured rates, and the rotation kind's refusals.

use crate::calib_common::estimate_options;
use mimu::estimate::{calibrate_points, calibrate_record, Accumulator, EstimateOptions};
use mimu::procedure::{PointKind, Procedure};
use mimu::record::HEADER;
use mimu::simulate::handheld::{self, HandheldConfig};
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::{simulate_rows, TurntableConfig};

use crate::sigma_common;

fn options(latitude_deg: Option<f64>) -> EstimateOptions {
    estimate_options(latitude_deg, ImuTruth::default_unit().full_scale().unwrap())
}

#[test]
fn a_handheld_session_calibrates_the_gyros_without_rate_pairs() {
    let truth = ImuTruth::default_unit();
    let config = HandheldConfig {
        repeats: 2,
        ..HandheldConfig::default()
    };
    // Through the file format: written, then read back as any record is.
    let text = handheld::write_record(&truth, &config, 5, Vec::new(), &["test".into()]).unwrap();
    let text = String::from_utf8(text).unwrap();
    assert!(text.contains(&format!("{HEADER},t_ns,ref_rot_x,ref_rot_y,ref_rot_z")));
    let cal = calibrate_record(text.as_bytes(), &options(config.latitude_deg)).unwrap();
    println!("{}", cal.report());
    let g = &cal.gyro;
    // No pairs: every equation is a hold or a turn (6 + 3 per session).
    assert_eq!(g.direct_fit.equations, 9 * config.repeats);
    // The σ are those of a useful calibration (scale factors to ~1e-3).
    assert!(g.sigma.k.max() < 5e-3, "{}", g.sigma.k);
}

/// σ coverage of hand-held sessions (2 per seed, as above, in memory): seeds 1..=20,
/// 180 z of the gyros' K with 60 of b, and 180 of the traditional S, each set against
/// the shared bounds (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 % beyond 3σ).
#[test]
fn handheld_sessions_of_20_seeds_have_sigma_that_cover_the_errors() {
    let truth = ImuTruth::default_unit();
    let config = HandheldConfig {
        repeats: 2,
        ..HandheldConfig::default()
    };
    let exact = truth.direct().unwrap().gyro;
    let (mut kb, mut s) = (Vec::new(), Vec::new());
    for seed in 1..=20 {
        let mut acc = Accumulator::new();
        handheld::simulate_rows(&truth, &config, seed, |r| acc.add(r)).unwrap();
        let cal = calibrate_points(&acc.finish(), &options(config.latitude_deg)).unwrap();
        let g = &cal.gyro;
        kb.extend((0..9).map(|i| (g.direct.k[i] - exact.k[i]) / g.sigma.k[i]));
        kb.extend((0..3).map(|j| (g.direct.bias[j] - exact.bias[j]) / g.sigma.bias[j]));
        s.extend((0..9).map(|i| (g.traditional.s[i] - truth.gyro.model.s[i]) / g.sigma.s[i]));
    }
    eprintln!("hand-held K, b: {}", sigma_common::stats(&kb));
    eprintln!("hand-held S: {}", sigma_common::stats(&s));
    sigma_common::assert_covers("hand-held K and b, seeds 1..=20", &kb);
    sigma_common::assert_covers("hand-held S, seeds 1..=20", &s);
}

#[test]
fn a_session_without_a_turn_about_z_names_the_axis() {
    let truth = ImuTruth::default_unit();
    let mut acc = Accumulator::new();
    handheld::simulate_rows(&truth, &HandheldConfig::default(), 3, |r| {
        if r.point == "turn/z" {
            Ok(())
        } else {
            acc.add(r)
        }
    })
    .unwrap();
    let e = calibrate_points(&acc.finish(), &options(None))
        .unwrap_err()
        .to_string();
    assert!(e.contains("about z"), "{e}");
}

/// The paper's procedure with every rate point's true (and recorded) rate off its
/// commanded value by a few 1e-4, as a table's encoder reads it.
fn encoder_procedure() -> Procedure {
    let mut p = Procedure::paper();
    p.samples_per_point = 100;
    p.repeats = 2;
    for (i, pt) in p.points.iter_mut().enumerate() {
        if pt.kind == PointKind::Rate {
            let e = 1e-4 * ((i * 7919 % 13) as f64 - 6.0) / 3.0;
            pt.rate_deg_s *= 1.0 + e;
        }
    }
    p
}

#[test]
fn measured_rates_pair_within_the_tolerance_and_calibrate() {
    let truth = ImuTruth::default_unit();
    let proc = encoder_procedure();
    let mut acc = Accumulator::new();
    let config = TurntableConfig::default();
    simulate_rows(&truth, &proc, &config, 9, |r| acc.add(r)).unwrap();
    let points = acc.finish();
    let cal = calibrate_points(&points, &options(config.latitude_deg)).unwrap();
    assert!(cal.gyro.unpaired.is_empty(), "{:?}", cal.gyro.unpaired);
    // Every rate point is in a pair, or left out as saturated (±300 on x, ±3600 on z).
    let rate_points = points
        .iter()
        .filter(|p| p.kind == PointKind::Rate && p.ref_rate_deg_s.norm() > 0.0)
        .count();
    assert_eq!(
        2 * cal.gyro.direct_fit.equations + cal.gyro.saturated.len(),
        rate_points
    );
    assert!(cal.gyro.direct_fit.equations >= 25 * proc.repeats);
    // A tolerance tighter than the encoder's errors leaves the pairs out, each
    // reported, never dropped silently.
    let tight = EstimateOptions {
        pair_tolerance: 1e-6,
        ..options(config.latitude_deg)
    };
    let refs: Vec<&_> = points.iter().collect();
    let (pairs, unpaired) = mimu::estimate::gyro::pair_within(
        &refs
            .iter()
            .copied()
            .filter(|p| p.kind == PointKind::Rate && p.ref_rate_deg_s.norm() > 0.0)
            .collect::<Vec<_>>(),
        tight.pair_tolerance,
    );
    let rates = points
        .iter()
        .filter(|p| p.kind == PointKind::Rate && p.ref_rate_deg_s.norm() > 0.0)
        .count();
    assert_eq!(2 * pairs.len() + unpaired.len(), rates);
    assert!(unpaired.len() > rates / 2, "{} of {rates}", unpaired.len());
}

/// σ coverage with encoder-measured rates paired within the tolerance: the encoder
/// procedure (100 samples per point, 2 repeats), seeds 1..=20, 180 z of the gyros' K
/// and 60 of b against the shared bounds (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 %
/// beyond 3σ).
#[test]
fn measured_rates_of_20_seeds_have_sigma_that_cover_the_errors() {
    let truth = ImuTruth::default_unit();
    let proc = encoder_procedure();
    let config = TurntableConfig::default();
    let exact = truth.direct().unwrap().gyro;
    let mut z = Vec::new();
    for seed in 1..=20 {
        let mut acc = Accumulator::new();
        simulate_rows(&truth, &proc, &config, seed, |r| acc.add(r)).unwrap();
        let cal = calibrate_points(&acc.finish(), &options(config.latitude_deg)).unwrap();
        let g = &cal.gyro;
        assert!(g.unpaired.is_empty(), "seed {seed}: {:?}", g.unpaired);
        z.extend((0..9).map(|i| (g.direct.k[i] - exact.k[i]) / g.sigma.k[i]));
        z.extend((0..3).map(|j| (g.direct.bias[j] - exact.bias[j]) / g.sigma.bias[j]));
    }
    eprintln!("measured rates K, b: {}", sigma_common::stats(&z));
    sigma_common::assert_covers("measured rates K and b, seeds 1..=20", &z);
}

#[test]
fn an_unpaired_rate_point_is_reported() {
    let truth = ImuTruth::default_unit();
    let mut proc = encoder_procedure();
    proc.repeats = 1;
    proc.points.retain(|p| p.label != "zup/-100");
    let mut acc = Accumulator::new();
    simulate_rows(&truth, &proc, &TurntableConfig::default(), 2, |r| {
        acc.add(r)
    })
    .unwrap();
    let cal = calibrate_points(&acc.finish(), &options(Some(45.0))).unwrap();
    assert_eq!(cal.gyro.unpaired, vec!["zup/+100".to_string()]);
    assert!(
        cal.report().contains("unpaired rate points: zup/+100"),
        "{}",
        cal.report()
    );
}

#[test]
fn rotation_refusals_name_the_line_and_column() {
    let row = "r,rotation,0,0,0,0,0,1,0,0,0,0,0,1";
    // No t_ns.
    let text = format!("{HEADER},ref_rot_x,ref_rot_y,ref_rot_z\n{row},90,0,0\n");
    let e = calibrate_record(text.as_bytes(), &options(None))
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2, column 2") && e.contains("t_ns"), "{e}");
    // Partial rotation columns.
    let text = format!("{HEADER},t_ns,ref_rot_x,ref_rot_z\n{row},1,90,0\n");
    let e = calibrate_record(text.as_bytes(), &options(None))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 1, column 16") && e.contains("ref_rot_y"),
        "{e}"
    );
    // No rotation columns at all.
    let text = format!("{HEADER},t_ns\n{row},1\n");
    let e = calibrate_record(text.as_bytes(), &options(None))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 2, column 2") && e.contains("ref_rot_x"),
        "{e}"
    );
    // A rotation vector that changes within a point.
    let text =
        format!("{HEADER},t_ns,ref_rot_x,ref_rot_y,ref_rot_z\n{row},1,90,0,0\n{row},2,91,0,0\n");
    let e = calibrate_record(text.as_bytes(), &options(None))
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 3") && e.contains("ref_rot_x"), "{e}");
}

/// A uniform error of 1° standard deviation (±√3°) for turn `k` of seed `seed`
/// (splitmix64 of both: fixed, not drawn from the test's noise).
fn angle_error_deg(seed: u64, k: u64) -> f64 {
    let mut z = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k.wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let u = (z >> 11) as f64 / (1u64 << 53) as f64;
    3f64.sqrt() * (2.0 * u - 1.0)
}

/// Twelve hand-held sessions at 100 Hz, no Earth rate, whose turns were not the
/// stated 360°: each turn's stated angle is off by [`angle_error_deg`].
fn sessions_with_angle_errors(seed: u64) -> mimu::estimate::Calibration {
    let truth = ImuTruth::default_unit();
    let config = HandheldConfig {
        sample_rate_hz: 100.0,
        latitude_deg: None,
        repeats: 12,
        ..HandheldConfig::default()
    };
    let mut acc = Accumulator::new();
    let (mut turn, mut last) = (0u64, String::new());
    handheld::simulate_rows(&truth, &config, seed, |r| {
        if r.kind != PointKind::Rotation {
            return acc.add(r);
        }
        if r.point != last {
            turn += 1;
            last = r.point.to_string();
        }
        let stated = r.ref_rot_deg * (1.0 + angle_error_deg(seed, turn) / 360.0);
        acc.add(&mimu::record::Row {
            ref_rot_deg: stated,
            ..*r
        })
    })
    .unwrap();
    calibrate_points(&acc.finish(), &options(None)).unwrap()
}

/// Variance components (issue 21 item 4): turns whose stated angles are off by 1° rms,
/// holds exact, seeds 1..=20 (12 sessions each: 36 turns, 72 holds of 1000 samples).
///
/// * The rotations' angle component comes out near the true 1 °² and the rest points'
///   factor near 1.
/// * The σ of K cover its errors (180 z): RMS z 0.8–1.25. Beyond 3σ: at most 5 of 180.
///   The shared 1 % (1.8 of 180) is too tight for this count: the 60 diagonal K_jj
///   take their σ from the angle component, estimated from the 12 turns about axis j
///   (about 11 residual degrees of freedom), so their z follow Student's t₁₁, 1.2 %
///   beyond 3; with 0.27 % for the other 120, 1.04 are expected beyond 3σ and 5 or more
///   has Poisson probability 0.0035.
/// * The bias is not pulled by the turns beyond its σ: |b − truth| ≤ 4σ on every axis
///   of every seed (60 values). Its σ holds the holds' noise and what `K`'s error
///   brings through the raw offset (`δK_jj N̄_j`); the type-B Earth-rate term of a
///   record without latitude makes the bias z small, so only the 4σ ceiling is checked.
#[test]
fn hand_turns_with_angle_errors_get_their_own_variance_and_leave_the_bias_alone() {
    let exact = ImuTruth::default_unit().direct().unwrap().gyro;
    let (mut zk, mut worst_b) = (Vec::new(), 0.0f64);
    for seed in 1..=20 {
        let cal = sessions_with_angle_errors(seed);
        let g = &cal.gyro;
        let factor = |name: &str| {
            g.direct_fit
                .variance_factors
                .iter()
                .find(|v| v.group == name)
                .unwrap_or_else(|| panic!("no {name} factor: {:?}", g.direct_fit.variance_factors))
                .factor
        };
        let (angle, rest) = (factor("rotation angle (deg^2)"), factor("rest points"));
        assert!(
            angle.iter().all(|a| (0.2..5.0).contains(a)),
            "seed {seed}: angle {angle}"
        );
        assert!(
            rest.iter().all(|r| *r < 2.0),
            "seed {seed}: rest points {rest}"
        );
        for i in 0..9 {
            zk.push((g.direct.k[i] - exact.k[i]) / g.sigma.k[i]);
        }
        for j in 0..3 {
            let z = (g.direct.bias[j] - exact.bias[j]) / g.sigma.bias[j];
            assert!(z.abs() <= 4.0, "seed {seed}: bias {j} off by {z:.2} σ");
            worst_b = worst_b.max(z.abs());
        }
    }
    let s = sigma_common::stats(&zk);
    eprintln!("K: {s}; bias: worst |z| {worst_b:.2}");
    assert!((0.8..=1.25).contains(&s.rms), "K: {s}");
    assert!(s.beyond_3 <= 5, "K: {s}");
}
