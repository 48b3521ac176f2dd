//! The whole free path as `mimu calibrate --log L --free` runs it, against the
//! simulator's truth: `mimu simulate --free-handheld`'s recording (the default: 50 s
//! still start, 36 holds at arbitrary orientations, hand turns of unknown angle with
//! swing and hand acceleration, Earth rate at 45° N, 16-bit offset-binary counts) →
//! still intervals by variance → free accelerometer fit → free gyro fit through the
//! *estimated* accelerometers.
//!
//! Truth in the estimate's frame: the accelerometer convention's rotation `C` of the
//! true accelerometer model ([`convention_rotation`]) turns both true direct models,
//! `K' = C K`, `b' = C b`.
//!
//! Seeds: the fixed range 21..=40, decided before the first run (1..=20 are the
//! ranges the accel and gyro tests were developed on); after the still equations got
//! the Earth rate's variance (seen from 21..=40's gyro variance factors of 1.4–2.0),
//! the fresh range 41..=60 as well.

use crate::free_common::{free_record, transition_noise};
use mimu::estimate::free_accel::{self, convention_rotation, in_convention, FreeAccelOptions};
use mimu::estimate::free_gyro::{self, FreeGyroOptions};
use mimu::model::DirectModel;
use mimu::segment::still;
use mimu::segment::SegmentOptions;
use mimu::simulate::free_handheld::{
    recording_unit, CountsScale, FreeHandheldConfig, FreeHandheldLog,
};
use mimu::simulate::thermal::ThermalTruth;
use mimu::simulate::truth::ImuTruth;
use nalgebra::{Matrix3, Vector3};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// A recording read as the CLI reads it (`--raw-range 0:65535`, the nominal scales).
fn record(plan: &FreeHandheldLog, unit: &ThermalTruth, seed: u64) -> still::FreeLog {
    let scale = CountsScale::default();
    let o = SegmentOptions {
        gyro_raw_per_deg_s: scale.gyro_counts_per_deg_s,
        accel_raw_per_g: scale.accel_counts_per_g,
        raw_midpoint: scale.midpoint,
        ..SegmentOptions::default()
    };
    free_record(plan, unit, seed, &o)
}

/// What one seed gives: z of every estimated element, the accelerometers' |f| − g
/// against the noise, and each transition's (miss², noise-expected miss²), rad².
struct SeedResult {
    accel_z: Vec<f64>,
    gyro_z: Vec<f64>,
    accel_ratio: f64,
    misses: Vec<(f64, f64)>,
}

fn run_seed(seed: u64) -> SeedResult {
    let config = FreeHandheldConfig::default();
    let scale = CountsScale::default();
    let unit = recording_unit(&ImuTruth::default_unit(), &scale, None);
    let plan = FreeHandheldLog::plan(&config, seed).unwrap();
    let log = record(&plan, &unit, seed);
    let accel = free_accel::estimate(&log.stills, &FreeAccelOptions::default())
        .unwrap_or_else(|e| panic!("seed {seed}: accel: {e}"));
    let opts = FreeGyroOptions {
        gyro_raw_per_deg_s: scale.gyro_counts_per_deg_s,
        ..FreeGyroOptions::default()
    };
    let gyro = free_gyro::fit(&log.samples, &log.stills, &accel.triad.direct, &opts)
        .unwrap_or_else(|e| panic!("seed {seed}: gyro: {e}"));
    let c = convention_rotation(&unit.base.accel.model.s);
    let accel_truth = in_convention(&unit.base.accel.model.to_direct().unwrap(), &c);
    let gyro_truth = in_convention(&unit.base.gyro.model.to_direct().unwrap(), &c);
    let t = &accel.triad;
    let mut accel_z: Vec<f64> = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)]
        .iter()
        .map(|&(r, c)| (t.direct.k[(r, c)] - accel_truth.k[(r, c)]) / t.sigma.k[(r, c)])
        .collect();
    accel_z.extend((0..3).map(|i| (t.direct.bias[i] - accel_truth.bias[i]) / t.sigma.bias[i]));
    let gyro_z: Vec<f64> = (0..12)
        .map(|p| {
            let (est, tru) = if p < 9 {
                (gyro.direct.k[(p / 3, p % 3)], gyro_truth.k[(p / 3, p % 3)])
            } else {
                (gyro.direct.bias[p - 9], gyro_truth.bias[p - 9])
            };
            (est - tru) / gyro.covariance[(p, p)].sqrt()
        })
        .collect();
    let expected = expected_miss2(&log, &unit);
    let misses = gyro
        .transitions
        .iter()
        .map(|tr| {
            let e = expected
                .iter()
                .find(|(first, _)| *first == tr.first)
                .map(|(_, e)| *e)
                .expect("a transition starts at a still interval's last sample");
            ((tr.miss_deg * DEG).powi(2), e)
        })
        .collect();
    eprintln!(
        "seed {seed}: {} stills; accel factor {:.2}, largest |z| {:.2}; gyro factor {:.2}, largest |z| {:.2}",
        log.stills.len(),
        accel.variance_factor,
        largest(&accel_z),
        gyro.variance_factor,
        largest(&gyro_z)
    );
    SeedResult {
        accel_ratio: accel_residual_ratio(&accel, &log, &unit),
        accel_z,
        gyro_z,
        misses,
    }
}

fn largest(z: &[f64]) -> f64 {
    z.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// Per-sample output covariance of a triad through its true `K` (isotropic part kept
/// whole: the trace), noise σ and a quantum of one count (`q²/12`), output units².
fn trace_cov(k: &Matrix3<f64>, noise: &Vector3<f64>) -> f64 {
    let var = noise.component_mul(noise) + Vector3::repeat(1.0 / 12.0);
    (k * Matrix3::from_diagonal(&var) * k.transpose()).trace()
}

/// The squared gravity-direction miss after each transition that the simulated noise
/// alone gives, keyed by the transition's first sample, rad²: the tangent-plane (2 of
/// 3 dimensions) share of both holds' accelerometer-mean covariance over |f|² = 1 g²,
/// plus the gyro noise integrated over the transition's steps with trapezoid weights
/// `w_j` (`(2/3) tr(K Σ Kᵀ) Σ w_j²`, exact for isotropic noise; the gyro z noise is
/// 4× the others', so this is its orientation average). Truth `K`, noise and quantum.
fn expected_miss2(log: &still::FreeLog, unit: &ThermalTruth) -> Vec<(usize, f64)> {
    let a = &unit.base.accel;
    let g = &unit.base.gyro;
    let var_f = trace_cov(&a.model.to_direct().unwrap().k, &a.noise_sigma);
    let var_w = trace_cov(&g.model.to_direct().unwrap().k, &g.noise_sigma) * DEG * DEG;
    let t = &log.samples.t_ns;
    log.stills
        .windows(2)
        .map(|w| {
            let (first, accel, sum_w2) = transition_noise(t, &w[0], &w[1], var_f);
            (first, 2.0 / 3.0 * (accel + var_w * sum_w2))
        })
        .collect()
}

/// RMS of `|f| − g` at the holds over what the simulated noise allows: per hold
/// `σ_i² = Σ_j (u_iᵀ K)_j² (σ_j² + q²/12) / n_i` (truth K, noise σ_j and quantum q = 1
/// count, `u_i` the force direction, n_i samples), the m residuals of a fit of 9
/// unknowns keeping `(m − 9)/m` of that variance.
fn accel_residual_ratio(
    e: &free_accel::FreeAccelEstimate,
    log: &still::FreeLog,
    unit: &ThermalTruth,
) -> f64 {
    let k: DirectModel = unit.base.accel.model.to_direct().unwrap();
    let noise = unit.base.accel.noise_sigma;
    let var = noise.component_mul(&noise) + Vector3::repeat(1.0 / 12.0);
    let m = log.stills.len() as f64;
    let allowed: f64 = log
        .stills
        .iter()
        .map(|s| {
            let uk = k.k.transpose() * k.apply(&s.accel_mean).normalize();
            uk.component_mul(&uk).dot(&var) / s.samples() as f64
        })
        .sum::<f64>()
        / m
        * (m - 9.0)
        / m;
    let rms = (e.residuals_g.iter().map(|r| r * r).sum::<f64>() / m).sqrt();
    rms / allowed.sqrt()
}

/// RMS and the share beyond 3 of a set of z.
fn coverage(z: &[f64]) -> (f64, f64) {
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let beyond = z.iter().filter(|v| v.abs() > 3.0).count() as f64 / z.len() as f64;
    (rms, beyond)
}

#[test]
fn the_free_path_recovers_k_and_b_of_both_triads_over_seeds_21_to_40() {
    recovers_both_triads_over(21..=40);
}

#[test]
fn the_free_path_recovers_k_and_b_of_both_triads_over_fresh_seeds_41_to_60() {
    recovers_both_triads_over(41..=60);
}

/// RMS z 0.8–1.25 (all, and each triad's), at most 1 % beyond 3σ, `|f| − g` at the
/// holds 0.5–2× and the gravity miss at most 2× what the simulated noise allows.
fn recovers_both_triads_over(seeds: std::ops::RangeInclusive<u64>) {
    let results: Vec<SeedResult> = seeds.map(run_seed).collect();
    let accel_z: Vec<f64> = results.iter().flat_map(|r| r.accel_z.clone()).collect();
    let gyro_z: Vec<f64> = results.iter().flat_map(|r| r.gyro_z.clone()).collect();
    let all: Vec<f64> = accel_z.iter().chain(&gyro_z).copied().collect();
    for (name, z) in [("accel", &accel_z), ("gyro", &gyro_z), ("all", &all)] {
        let (rms, beyond) = coverage(z);
        eprintln!(
            "{name}: {} z, RMS {rms:.3}, beyond 3σ {:.2} %",
            z.len(),
            100.0 * beyond
        );
    }
    let ratios: Vec<f64> = results.iter().map(|r| r.accel_ratio).collect();
    let (best, worst) = ratios
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    let misses: Vec<(f64, f64)> = results.iter().flat_map(|r| r.misses.clone()).collect();
    let n = misses.len() as f64;
    let rms_miss = (misses.iter().map(|m| m.0).sum::<f64>() / n).sqrt();
    let rms_expected = (misses.iter().map(|m| m.1).sum::<f64>() / n).sqrt();
    eprintln!(
        "|f| − g rms / noise-allowed: {best:.2} .. {worst:.2}; gravity miss RMS {:.5}° against {:.5}° from the noise ({} transitions)",
        rms_miss / DEG,
        rms_expected / DEG,
        misses.len()
    );
    let (rms, beyond) = coverage(&all);
    assert!((0.8..=1.25).contains(&rms), "RMS z {rms:.3}");
    assert!(beyond <= 0.01, "{:.2} % beyond 3σ", 100.0 * beyond);
    for (name, z) in [("accel", &accel_z), ("gyro", &gyro_z)] {
        let (rms, _) = coverage(z);
        assert!((0.8..=1.25).contains(&rms), "{name}: RMS z {rms:.3}");
    }
    assert!(
        worst <= 2.0 && best >= 0.5,
        "|f| − g: {best:.2} .. {worst:.2}"
    );
    assert!(
        rms_miss <= 2.0 * rms_expected,
        "gravity miss {rms_miss:.3e} against {rms_expected:.3e} rad"
    );
}
