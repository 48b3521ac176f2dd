//! The free path's accelerometer half against the simulator's truth: a free hand-held
//! recording (36 holds at arbitrary orientations after a still start, hand turns of
//! unknown angle, 16-bit offset-binary counts) → still intervals by variance →
//! Levenberg–Marquardt on |K N + b| = g.
//!
//! Seeds: the fixed range 1..=20, chosen before looking (the σ model was changed after
//! its first run failed), and the held-out range 21..=40, fixed before its one run.

use crate::free_common::free_record;
use mimu::estimate::free_accel::{self, convention_rotation, in_convention, FreeAccelOptions};
use mimu::segment::still;
use mimu::segment::SegmentOptions;
use mimu::simulate::free_handheld::{
    recording_unit, CountsScale, FreeHandheldConfig, FreeHandheldLog, Orientations,
};
use mimu::simulate::thermal::ThermalTruth;
use mimu::simulate::truth::ImuTruth;
use nalgebra::Vector3;

/// A recording's samples in memory and its still intervals.
fn record(plan: &FreeHandheldLog, unit: &ThermalTruth, seed: u64) -> still::FreeLog {
    free_record(plan, unit, seed, &options())
}

fn options() -> SegmentOptions {
    let scale = CountsScale::default();
    SegmentOptions {
        gyro_raw_per_deg_s: scale.gyro_counts_per_deg_s,
        accel_raw_per_g: scale.accel_counts_per_g,
        ..SegmentOptions::default()
    }
}

fn unit() -> ThermalTruth {
    recording_unit(&ImuTruth::default_unit(), &CountsScale::default(), None)
}

#[test]
fn every_hold_is_found_by_variance_at_a_32768_count_offset() {
    let config = FreeHandheldConfig::default();
    let unit = unit();
    for seed in 1..=3 {
        let plan = FreeHandheldLog::plan(&config, seed).unwrap();
        let log = record(&plan, &unit, seed);
        let truth = plan.stills();
        assert_eq!(log.stills.len(), truth.len(), "seed {seed}");
        assert!(log.saturated.is_empty());
        for (s, (from_s, to_s, _)) in log.stills.iter().zip(&truth) {
            let a = log.samples.t_ns[s.start] as f64 * 1e-9;
            let b = log.samples.t_ns[s.end - 1] as f64 * 1e-9;
            assert!(
                a >= *from_s && b <= *to_s,
                "seed {seed}: {a}..{b} outside {from_s}..{to_s}"
            );
            // Most of the hold is used (0.25 s trimmed at each end, blocks of 25).
            assert!(
                b - a > to_s - from_s - 1.2,
                "seed {seed}: {a}..{b} of {from_s}..{to_s}"
            );
        }
    }
}

/// The accelerometer's direct model in the estimate's frame.
fn truth_in_convention(unit: &ThermalTruth) -> mimu::model::DirectModel {
    let s = unit.base.accel.model.s;
    in_convention(
        &unit.base.accel.model.to_direct().unwrap(),
        &convention_rotation(&s),
    )
}

#[test]
fn free_accel_k_and_b_are_within_their_sigma_over_seeds_1_to_20() {
    within_sigma_over(1..=20);
}

#[test]
fn free_accel_k_and_b_are_within_their_sigma_over_held_out_seeds_21_to_40() {
    within_sigma_over(21..=40);
}

/// RMS z 0.8–1.25 and at most 1 % beyond 3σ over the 9 unknowns of every seed, and
/// |f| − g at the holds within 0.5–2× of what the noise allows on each.
fn within_sigma_over(seeds: std::ops::RangeInclusive<u64>) {
    let config = FreeHandheldConfig::default();
    let unit = unit();
    let want = truth_in_convention(&unit);
    let mut z = Vec::new();
    let mut ratios = Vec::new();
    for seed in seeds {
        let plan = FreeHandheldLog::plan(&config, seed).unwrap();
        let log = record(&plan, &unit, seed);
        let e = free_accel::estimate(&log.stills, &FreeAccelOptions::default()).unwrap();
        let t = &e.triad;
        for (r, c) in [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)] {
            z.push((t.direct.k[(r, c)] - want.k[(r, c)]) / t.sigma.k[(r, c)]);
        }
        for i in 0..3 {
            z.push((t.direct.bias[i] - want.bias[i]) / t.sigma.bias[i]);
        }
        let zmax = z[z.len() - 9..].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        eprintln!(
            "seed {seed}: {} stills, variance factor {:.2}, largest |z| {zmax:.2}",
            log.stills.len(),
            e.variance_factor
        );
        ratios.push(residual_ratio(&e, &log, &unit));
    }
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let beyond = z.iter().filter(|v| v.abs() > 3.0).count() as f64 / z.len() as f64;
    eprintln!(
        "free accel: {} z, rms {rms:.3}, beyond 3σ {:.2} %",
        z.len(),
        100.0 * beyond
    );
    assert!((0.8..=1.25).contains(&rms), "rms z {rms:.3}");
    assert!(beyond <= 0.01, "{:.2} % beyond 3σ", 100.0 * beyond);
    let worst = ratios.iter().cloned().fold(0.0, f64::max);
    let best = ratios.iter().cloned().fold(f64::INFINITY, f64::min);
    eprintln!("|f| − g rms / noise-allowed rms: {best:.2} .. {worst:.2}");
    assert!(worst <= 2.0 && best >= 0.5, "{best:.2} .. {worst:.2}");
}

/// RMS of `|f| − g` at the holds over what the simulated noise allows: per hold
/// `σ_i² = Σ_j (u_iᵀ K)_j² (σ_j² + q²/12) / n_i` (the truth's white noise σ_j and
/// quantum q = 1 count, per sample, over the hold's n_i samples; `u_i` the force
/// direction, K the truth), and the least-squares residuals of m equations with 9
/// unknowns keep `(m − 9)/m` of that variance.
fn residual_ratio(
    e: &free_accel::FreeAccelEstimate,
    log: &still::FreeLog,
    unit: &ThermalTruth,
) -> f64 {
    let k = unit.base.accel.model.to_direct().unwrap();
    let noise = unit.base.accel.noise_sigma;
    let var = noise.component_mul(&noise) + Vector3::repeat(1.0 / 12.0);
    let m = log.stills.len() as f64;
    let allowed: f64 = log
        .stills
        .iter()
        .map(|s| {
            let f = k.apply(&s.accel_mean);
            let uk = k.k.transpose() * f.normalize();
            uk.component_mul(&uk).dot(&var) / s.samples() as f64
        })
        .sum::<f64>()
        / m
        * (m - 9.0)
        / m;
    let rms = (e.residuals_g.iter().map(|r| r * r).sum::<f64>() / m).sqrt();
    rms / allowed.sqrt()
}

#[test]
fn holds_near_the_faces_tilted_by_hand_also_calibrate() {
    // The recording: holds near a face, tilted up to 4°, two faces possibly
    // never held. Tilts of a few degrees still determine the 9 unknowns.
    let config = FreeHandheldConfig {
        orientations: Orientations::Faces { max_tilt_deg: 4.0 },
        ..FreeHandheldConfig::default()
    };
    let unit = unit();
    let want = truth_in_convention(&unit);
    let plan = FreeHandheldLog::plan(&config, 11).unwrap();
    let log = record(&plan, &unit, 11);
    let e = free_accel::estimate(&log.stills, &FreeAccelOptions::default()).unwrap();
    let t = &e.triad;
    let mut z: Vec<f64> = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)]
        .iter()
        .map(|&(r, c)| (t.direct.k[(r, c)] - want.k[(r, c)]) / t.sigma.k[(r, c)])
        .collect();
    z.extend((0..3).map(|i| (t.direct.bias[i] - want.bias[i]) / t.sigma.bias[i]));
    eprintln!("faces: z {z:.2?}, σ_b {:.2e} g", t.sigma.bias);
    assert!(z.iter().all(|v| v.abs() < 4.0), "{z:.2?}");
    // Tilts of ≤ 4° from the faces determine the biases far less well than arbitrary
    // orientations (seed 11: σ_b 0.07, 1.04, … mg against ~0.1–0.2 mg): the σ say so,
    // and the errors stay within them.
    assert!(t.sigma.bias.iter().all(|s| s.is_finite() && *s > 0.0));
}
