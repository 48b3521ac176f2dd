//! Recovery of the simulated truth: exact data to 1e-9, noisy data within the reported
//! uncertainties.

use crate::calib_common::estimate_options;
use mimu::estimate::{calibrate_points, Accumulator, EstimateOptions};
use mimu::procedure::Procedure;
use mimu::sensor::FullScale;
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::{simulate_rows, TurntableConfig};
use mimu::verify::calibrate_simulated;
use nalgebra::{Matrix3, Vector3};

use crate::sigma_common;

fn max_abs(m: &Matrix3<f64>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}
fn max_abs_v(v: &Vector3<f64>) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

#[test]
fn noise_free_simulation_recovers_both_models_to_1e_9() {
    let truth = ImuTruth::default_unit().without_imperfections();
    let mut proc = Procedure::paper();
    proc.samples_per_point = 3;
    proc.repeats = 2;
    let config = TurntableConfig {
        latitude_deg: None,
        ..TurntableConfig::default()
    };
    let mut acc = Accumulator::new();
    simulate_rows(&truth, &proc, &config, 7, |r| acc.add(r)).unwrap();
    let options = estimate_options(None, FullScale::unlimited());
    let cal = calibrate_points(&acc.finish(), &options).unwrap();
    let exact = truth.direct().unwrap();
    for (name, est, d, t) in [
        ("gyro", &cal.gyro, &exact.gyro, &truth.gyro.model),
        ("accel", &cal.accel, &exact.accel, &truth.accel.model),
    ] {
        let ek = max_abs(&(est.direct.k - d.k));
        let eb = max_abs_v(&(est.direct.bias - d.bias));
        let es = max_abs(&(est.traditional.s - t.s));
        let ec = max_abs_v(&(est.traditional.c - t.c));
        assert!(
            ek < 1e-9 && eb < 1e-9 && es < 1e-9 && ec < 1e-9,
            "{name}: {ek:e} {eb:e} {es:e} {ec:e}"
        );
        assert!(est.saturated.is_empty());
    }
}

/// The paper's procedure on the default unit, seeds 1..=20 (fixed before the first
/// run): 960 z over K, b, S and c of both triads, against the shared bounds
/// (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 % beyond 3σ).
#[test]
fn default_unit_is_recovered_within_the_reported_uncertainty() {
    let truth = ImuTruth::default_unit();
    let mut z = Vec::new();
    for seed in 1..=20 {
        let cal = calibrate_simulated(&truth, &Procedure::paper(), seed).unwrap();
        z.extend(sigma_common::both_models_z(&cal, &truth));
    }
    eprintln!("{}", sigma_common::stats(&z));
    sigma_common::assert_covers("paper procedure, seeds 1..=20", &z);
}

#[test]
fn rows_from_an_iterator_give_the_same_calibration_as_the_accumulator() {
    use mimu::estimate::calibrate_rows;
    use mimu::record::Row;
    let truth = ImuTruth::default_unit();
    let mut proc = Procedure::paper();
    proc.samples_per_point = 5;
    proc.repeats = 2;
    let config = TurntableConfig::default();
    let mut owned = Vec::new();
    let mut acc = Accumulator::new();
    simulate_rows(&truth, &proc, &config, 11, |r| {
        let values = (
            r.kind,
            r.ref_rate_deg_s,
            r.ref_force_g,
            r.gyro_raw,
            r.accel_raw,
        );
        owned.push((r.point.to_string(), values));
        acc.add(r)
    })
    .unwrap();
    let options = EstimateOptions::default();
    let rows = owned.iter().map(|(label, v)| Row {
        line: 0,
        point: label,
        kind: v.0,
        ref_rate_deg_s: v.1,
        ref_force_g: v.2,
        gyro_raw: v.3,
        accel_raw: v.4,
        t_ns: None,
        temp_c: None,
        ref_rot_deg: nalgebra::Vector3::zeros(),
    });
    let a = calibrate_rows(rows, &options).unwrap();
    let b = calibrate_points(&acc.finish(), &options).unwrap();
    assert_eq!(a, b);
}
