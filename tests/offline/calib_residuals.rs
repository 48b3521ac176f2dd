//! Residuals per rate and the cubic scale-factor test: within noise and not
//! significant on a linear unit, a trend with |Ω| and a significant cubic term
//! (within 3σ of the truth) on a simulated unit with 500 ppm at full scale.

use crate::calib_common::{estimate_options, full_scale_of};
use mimu::coeffs::Coefficients;
use mimu::estimate::{calibrate_points, Accumulator, Calibration};
use mimu::procedure::Procedure;
use mimu::simulate::nonlinear::{self, NonlinearTruth};
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::TurntableConfig;
use mimu::verify::calibrate_simulated;
use nalgebra::Vector3;

use crate::sigma_common;

/// The paper's procedure on the unit, calibrated with its ranges as full scale and the
/// turntable's latitude.
fn calibrate_nonlinear(truth: &NonlinearTruth, seed: u64) -> Calibration {
    let config = TurntableConfig::default();
    let mut acc = Accumulator::new();
    nonlinear::simulate_rows(truth, &Procedure::paper(), &config, seed, |r| acc.add(r)).unwrap();
    let options = estimate_options(
        config.latitude_deg,
        full_scale_of(truth.base.gyro.range, truth.base.accel.range),
    );
    calibrate_points(&acc.finish(), &options).unwrap()
}

/// The default unit with 20 % gyro headroom and no nonlinearity, so that the
/// schedule's ±300 and ±3600 °/s are calibrated too.
fn linear() -> NonlinearTruth {
    NonlinearTruth::default_unit_with_ppm(0.0)
}

/// One seed of the linear unit: the residual tables' shape and χ² checked; returns the
/// normalised residuals of every point and axis, the normalised odd parts, and how
/// many axes call the cubic term significant.
fn linear_seed(seed: u64) -> (Vec<f64>, Vec<f64>, usize) {
    let cal = calibrate_nonlinear(&linear(), seed);
    let r = &cal.rate_residuals;
    // Every rate point of the schedule, ±Ω for 9 + 9 + 11 rates, with 5 repeats.
    assert_eq!(r.points.len(), 58);
    assert!(r.points.iter().all(|p| p.repeats == 5));
    assert_eq!(r.symmetry.len(), 29);
    let residual_z = r
        .points
        .iter()
        .flat_map(|p| (0..3).map(|j| p.residual_deg_s[j] / p.sigma_deg_s[j]))
        .collect();
    let (chi2, n) = r.input_axis_chi2();
    // χ²/n < 2 at n = 58: P(χ²₅₈ > 116) ≈ 1e-5 per seed.
    assert!(
        chi2 / (n as f64) < 2.0,
        "seed {seed}: χ²/n = {}",
        chi2 / n as f64
    );
    let odd_z = r
        .symmetry
        .iter()
        .map(|s| s.odd_deg_s / s.odd_sigma_deg_s)
        .collect();
    let t = cal.nonlinearity.as_ref().unwrap();
    let mut significant = 0;
    for a in &t.axes {
        let a = a.as_ref().unwrap();
        assert!(a.pairs_about >= 9 * 5);
        significant += usize::from(a.significant());
    }
    (residual_z, odd_z, significant)
}

/// A linear unit over seeds 1..=20: the normalised residuals (20 × 58 points × 3 axes
/// = 3480 z) and odd parts (20 × 29 = 580 z) against the shared bounds
/// (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 % beyond 3σ); the cubic term significant
/// (p < 1e-3) on at most 1 of the 60 axis tests: with no cubic term, 0.06 are
/// expected and 2 or more has binomial probability 1.7e-3.
#[test]
fn a_linear_unit_leaves_residuals_within_noise_and_no_cubic_term() {
    let (mut residual_z, mut odd_z, mut significant) = (Vec::new(), Vec::new(), 0);
    for seed in 1..=20 {
        let (r, o, s) = linear_seed(seed);
        residual_z.extend(r);
        odd_z.extend(o);
        significant += s;
    }
    eprintln!("residuals: {}", sigma_common::stats(&residual_z));
    eprintln!("odd parts: {}", sigma_common::stats(&odd_z));
    eprintln!("cubic term significant on {significant} of 60 axes");
    sigma_common::assert_covers("residuals of a linear unit, seeds 1..=20", &residual_z);
    sigma_common::assert_covers("odd parts of a linear unit, seeds 1..=20", &odd_z);
    assert!(significant <= 1, "significant on {significant} of 60 axes");
}

#[test]
fn the_default_unit_without_headroom_is_not_significant_either() {
    // The paper's default unit saturates at ±300 / ±3600 °/s: those points are left
    // out of the residuals too.
    let mut truth = ImuTruth::default_unit();
    truth.gyro.range = Vector3::from(mimu::sensor::PAPER_GYRO_FULL_SCALE);
    truth.accel.range = Vector3::from(mimu::sensor::PAPER_ACCEL_FULL_SCALE);
    let cal = calibrate_simulated(&truth, &Procedure::paper(), 3).unwrap();
    let r = &cal.rate_residuals;
    let mut left_out: Vec<&str> = cal
        .gyro
        .saturated
        .iter()
        .map(|l| l.split('@').next().unwrap())
        .collect();
    left_out.sort_unstable();
    left_out.dedup();
    // x reads 302.4 at 300 °/s and z 3622 at 3600 °/s: four points, all repeats.
    assert_eq!(left_out, ["xup/+300", "xup/-300", "zup/+3600", "zup/-3600"]);
    assert_eq!(r.points.len(), 58 - left_out.len());
    assert!(r
        .points
        .iter()
        .all(|p| !left_out.contains(&p.label.as_str())));
    let t = cal.nonlinearity.unwrap();
    assert!(!t.any_significant(), "{t:?}");
}

#[test]
fn a_cubic_scale_error_is_a_trend_with_rate_and_significant() {
    let truth = NonlinearTruth::default_unit_with_ppm(500.0);
    let cal = calibrate_nonlinear(&truth, 1);
    let r = &cal.rate_residuals;
    // The odd part of the input-axis residual: the best straight line through a cubic
    // leaves +, then − at the top (a positive scale error makes the output too large,
    // the compensated rate too large at the top: residual ω_ref − ω̂ negative).
    for axis in 0..3 {
        let s: Vec<_> = r.symmetry.iter().filter(|s| s.input_axis == axis).collect();
        let top = s.last().unwrap();
        assert!(
            top.odd_deg_s < -5.0 * top.odd_sigma_deg_s,
            "axis {axis}: odd part at the top {:e} ± {:e}",
            top.odd_deg_s,
            top.odd_sigma_deg_s
        );
        let mid = s
            .iter()
            .max_by(|a, b| a.odd_deg_s.total_cmp(&b.odd_deg_s))
            .unwrap();
        assert!(mid.odd_deg_s > 5.0 * mid.odd_sigma_deg_s, "axis {axis}");
        assert!(mid.rate_deg_s < top.rate_deg_s);
        // The even part (asymmetry) is not what a cubic error makes.
        for e in &s {
            assert!(
                (e.even_deg_s / e.even_sigma_deg_s).abs() < 4.0,
                "axis {axis} even part at {}",
                e.rate_deg_s
            );
        }
    }
    let t = cal.nonlinearity.as_ref().unwrap();
    let truth_q = truth.direct_cubic_coefficient().unwrap();
    for (j, a) in t.axes.iter().enumerate() {
        let a = a.as_ref().unwrap();
        assert!(a.significant() && a.p_value < 1e-20, "axis {j}: {a:?}");
        // q at N_max against the truth's cubic coefficient times N_max³.
        let expected = truth_q[j] * a.raw_max.powi(3);
        let z = (a.cubic_deg_s - expected) / a.cubic_sigma_deg_s;
        assert!(
            z.abs() < 3.0,
            "axis {j}: q {} vs {expected}: {z:.2}σ",
            a.cubic_deg_s
        );
        let (ppm, _) = a.ppm_of_rate();
        assert!((-560.0..-440.0).contains(&ppm), "axis {j}: {ppm} ppm");
    }
}

#[test]
fn a_small_cubic_error_is_found_on_the_spin_axis() {
    // 20 ppm at 3600 °/s is 0.07 °/s: far above the z gyro's noise of the pairs.
    let cal = calibrate_nonlinear(&NonlinearTruth::default_unit_with_ppm(20.0), 4);
    let t = cal.nonlinearity.unwrap();
    assert!(t.axes[2].as_ref().unwrap().significant(), "{:?}", t.axes[2]);
}

#[test]
fn the_report_and_the_file_say_what_is_applied() {
    let cal = calibrate_nonlinear(&NonlinearTruth::default_unit_with_ppm(500.0), 1);
    let text = cal.report();
    assert!(text.contains("residuals per rate point"), "{text}");
    assert!(text.contains("xup/+300"));
    assert!(text.contains("NOT applied at run time"));
    assert_eq!(text.matches(": significant").count(), 3, "{text}");
    // The coefficient file carries the residuals and the term as diagnostics only.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    cal.coefficients().write(&path).unwrap();
    let back = Coefficients::read(&path).unwrap();
    assert_eq!(back.direct.gyro.k, cal.gyro.direct.k);
    let d = back.extra["diagnostics"]["gyro"].as_table().unwrap();
    let n = d["nonlinearity"].as_table().unwrap();
    assert_eq!(n["applied"].as_bool(), Some(false));
    let sig = n["significant"].as_array().unwrap();
    assert!(sig.iter().all(|v| v.as_bool() == Some(true)));
    let q = n["q_deg_s"].as_array().unwrap();
    let expected = cal.nonlinearity.as_ref().unwrap().axes[2]
        .as_ref()
        .unwrap()
        .cubic_deg_s;
    assert_eq!(q[2].as_float(), Some(expected));
    let r = d["rate_residuals"].as_table().unwrap();
    assert_eq!(r["points"].as_array().unwrap().len(), 58);
    assert_eq!(r["residual_deg_s"].as_array().unwrap().len(), 58);
}

#[test]
fn a_scale_factor_asymmetry_is_the_even_part_and_no_cubic_term() {
    // 200 ppm: the scale for +Ω is 1.0002 × that for −Ω's 0.9998. The ±Ω pairs
    // cancel it (K is unchanged); the even part of the residuals shows it, ≈ −a |Ω|.
    let a = 200e-6;
    let truth =
        NonlinearTruth::default_unit_with_ppm(0.0).with_asymmetry(nalgebra::Vector3::repeat(a));
    let cal = calibrate_nonlinear(&truth, 6);
    for axis in 0..3 {
        let s: Vec<_> = cal
            .rate_residuals
            .symmetry
            .iter()
            .filter(|s| s.input_axis == axis)
            .collect();
        let top = s.last().unwrap();
        assert!(
            top.even_deg_s < -10.0 * top.even_sigma_deg_s,
            "axis {axis}: even part {:e} ± {:e}",
            top.even_deg_s,
            top.even_sigma_deg_s
        );
        let relative = top.even_deg_s / top.rate_deg_s;
        assert!((relative + a).abs() < 0.2 * a, "axis {axis}: {relative:e}");
        for e in &s {
            assert!(
                (e.odd_deg_s / e.odd_sigma_deg_s).abs() < 4.0,
                "axis {axis} odd part at {}",
                e.rate_deg_s
            );
        }
    }
    assert!(!cal.nonlinearity.unwrap().any_significant());
}
