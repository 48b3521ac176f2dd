//! Property tests: random truths and seeds → simulated record → estimate.
//!
//! * Every traditional coefficient lies within 4.5 a-priori σ of the truth, where the
//!   a-priori σ comes from the truth's noise alone: the traditional regressors are the
//!   exact reference inputs, so `σ(S_ji) = σ_noise,j · √(2/n) · √[(ΔωᵀΔω)⁻¹]_ii` (gyro,
//!   a pair is two points) and `σ_noise,j / √n · √[(FᵀF)⁻¹]_ii` with `F = [f 1]`
//!   (accelerometer).
//! * The reported 1σ agree with those a-priori values (ratio within 0.6…1.6).
//! * No coefficient of either model lies beyond 6 reported σ of the truth.
//! * Over the fixed cases 1..=20 (random truths drawn from a generator seeded with the
//!   case number), the reported σ cover the errors of all 48 coefficients per case
//!   (both models, both triads): RMS z 0.8–1.25, at most 1 % beyond 3σ.
//!
//! No Earth rate, quantization or saturation here, so that the noise is the only error.

use crate::calib_common::estimate_options;
use mimu::estimate::{calibrate_points, Accumulator, Calibration, EstimateOptions};
use mimu::model::TraditionalModel;
use mimu::procedure::{PointKind, Procedure};
use mimu::sensor::FullScale;
use mimu::simulate::truth::{ImuTruth, TriadTruth};
use mimu::simulate::turntable::{simulate_rows, TurntableConfig};
use nalgebra::{DMatrix, Matrix3, Vector3};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{RngAlgorithm, TestRng, TestRunner};

use crate::sigma_common;

const SAMPLES: usize = 40;
const REPEATS: usize = 2;

fn triad(s: Matrix3<f64>, c: Vector3<f64>, noise: Vector3<f64>) -> TriadTruth {
    TriadTruth {
        model: TraditionalModel { s, c },
        noise_sigma: noise,
        quantum: Vector3::zeros(),
        range: Vector3::repeat(f64::INFINITY),
    }
}

fn matrix(scale: [f64; 3], mis: [f64; 6]) -> Matrix3<f64> {
    Matrix3::new(
        1.0 + scale[0],
        mis[0],
        mis[1],
        mis[2],
        1.0 + scale[1],
        mis[3],
        mis[4],
        mis[5],
        1.0 + scale[2],
    )
}

prop_compose! {
    fn truths()(
        gs in prop::array::uniform3(-0.03f64..0.03),
        gm in prop::array::uniform6(-0.015f64..0.015),
        gb in prop::array::uniform3(-2.0f64..2.0),
        gn in prop::array::uniform3(0.01f64..0.3),
        as_ in prop::array::uniform3(-0.03f64..0.03),
        am in prop::array::uniform6(-0.015f64..0.015),
        ab in prop::array::uniform3(-0.05f64..0.05),
        an in prop::array::uniform3(0.0002f64..0.005),
    ) -> ImuTruth {
        ImuTruth {
            gyro: triad(matrix(gs, gm), Vector3::from(gb), Vector3::from(gn)),
            accel: triad(matrix(as_, am), Vector3::from(ab), Vector3::from(an)),
            gyro_g_sensitivity: Matrix3::zeros(),
        }
    }
}

fn calibrate(truth: &ImuTruth, seed: u64) -> (Procedure, Calibration) {
    let mut proc = Procedure::paper();
    proc.samples_per_point = SAMPLES;
    proc.repeats = REPEATS;
    let config = TurntableConfig {
        latitude_deg: None,
        ..TurntableConfig::default()
    };
    let mut acc = Accumulator::new();
    simulate_rows(truth, &proc, &config, seed, |r| acc.add(r)).unwrap();
    let options = estimate_options(None, FullScale::unlimited());
    let cal = calibrate_points(&acc.finish(), &options).unwrap();
    (proc, cal)
}

/// `√diag((AᵀA)⁻¹)` of the traditional designs: reference rate differences of the
/// pairs (gyro) and `[f 1]` of the positions (accelerometer), over all repeats.
fn design_factors(proc: &Procedure) -> (Vec<f64>, Vec<f64>) {
    let mut dw = Vec::new();
    let mut f = Vec::new();
    for _ in 0..proc.repeats {
        for p in &proc.points {
            match p.kind {
                PointKind::Rate if p.rate_deg_s.iter().any(|&v| v > 0.0) => {
                    dw.extend((p.rate_deg_s * 2.0).iter().copied());
                }
                PointKind::Position => {
                    f.extend(p.force_g.iter().copied());
                    f.push(1.0);
                }
                _ => {}
            }
        }
    }
    let diag = |rows: Vec<f64>, n: usize| {
        let a = DMatrix::from_row_slice(rows.len() / n, n, &rows);
        let inv = (a.transpose() * &a).try_inverse().unwrap();
        (0..n).map(|i| inv[(i, i)].sqrt()).collect::<Vec<_>>()
    };
    (diag(dw, 3), diag(f, 4))
}

fn count(err: f64, sigma: f64) -> Result<(), TestCaseError> {
    let z = err.abs() / sigma;
    prop_assert!(
        z.is_finite() && z < 6.0,
        "error {err:e} is {z:.1} σ (σ = {sigma:e})"
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn estimates_lie_within_the_noise_and_the_reported_sigma_is_honest(
        truth in truths(),
        seed in any::<u64>(),
    ) {
        let (proc, cal) = calibrate(&truth, seed);
        let (gyro_f, accel_f) = design_factors(&proc);
        let n = SAMPLES as f64;
        // Traditional S against the a-priori σ.
        for j in 0..3 {
            for i in 0..3 {
                let g_prior = truth.gyro.noise_sigma[j] * (2.0 / n).sqrt() * gyro_f[i];
                let a_prior = truth.accel.noise_sigma[j] / n.sqrt() * accel_f[i];
                let g_err = cal.gyro.traditional.s[(j, i)] - truth.gyro.model.s[(j, i)];
                let a_err = cal.accel.traditional.s[(j, i)] - truth.accel.model.s[(j, i)];
                prop_assert!(g_err.abs() < 4.5 * g_prior, "gyro s[{j}][{i}] off by {g_err:e}, prior σ {g_prior:e}");
                prop_assert!(a_err.abs() < 4.5 * a_prior, "accel s[{j}][{i}] off by {a_err:e}, prior σ {a_prior:e}");
                let gr = cal.gyro.sigma.s[(j, i)] / g_prior;
                let ar = cal.accel.sigma.s[(j, i)] / a_prior;
                prop_assert!((0.6..1.6).contains(&gr), "gyro σ(s[{j}][{i}]) / prior = {gr}");
                prop_assert!((0.6..1.6).contains(&ar), "accel σ(s[{j}][{i}]) / prior = {ar}");
            }
            let a_prior = truth.accel.noise_sigma[j] / n.sqrt() * accel_f[3];
            let a_err = cal.accel.traditional.c[j] - truth.accel.model.c[j];
            prop_assert!(a_err.abs() < 4.5 * a_prior, "accel c[{j}] off by {a_err:e}, prior σ {a_prior:e}");
        }
        // Every coefficient of both models against its reported σ.
        let exact = truth.direct().unwrap();
        for (est, d, t) in [
            (&cal.gyro, &exact.gyro, &truth.gyro.model),
            (&cal.accel, &exact.accel, &truth.accel.model),
        ] {
            for i in 0..9 {
                count(est.direct.k[i] - d.k[i], est.sigma.k[i])?;
                count(est.traditional.s[i] - t.s[i], est.sigma.s[i])?;
            }
            for i in 0..3 {
                count(est.direct.bias[i] - d.bias[i], est.sigma.bias[i])?;
                count(est.traditional.c[i] - t.c[i], est.sigma.c[i])?;
            }
        }
    }
}

/// The truth of case `case`: drawn from [`truths`] by a ChaCha generator seeded with
/// the case number, so that the cases are a fixed range, not a run's random draw.
fn case_truth(case: u64) -> ImuTruth {
    let mut seed = [0u8; 32];
    seed[..8].copy_from_slice(&case.to_le_bytes());
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &seed);
    let mut runner = TestRunner::new_with_rng(ProptestConfig::default(), rng);
    truths().new_tree(&mut runner).unwrap().current()
}

/// σ coverage over random truths: cases 1..=20, each a truth drawn by [`case_truth`]
/// and a record simulated with seed = the case number; the 960 normalised errors (48
/// per case, both models, both triads) against the shared bounds (tests/sigma_common:
/// RMS z 0.8–1.25, ≤ 1 % beyond 3σ).
#[test]
fn random_truths_of_cases_1_to_20_have_sigma_that_cover_the_errors() {
    let mut z = Vec::new();
    for case in 1..=20 {
        let truth = case_truth(case);
        let (_, cal) = calibrate(&truth, case);
        z.extend(sigma_common::both_models_z(&cal, &truth));
    }
    eprintln!("random truths: {}", sigma_common::stats(&z));
    assert_eq!(z.len(), 20 * 48);
    sigma_common::assert_covers("random truths, cases 1..=20", &z);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Arbitrary text after a valid header never panics, and a refusal names a line
    /// that exists.
    #[test]
    fn arbitrary_records_are_refused_with_a_line_never_a_panic(
        lines in prop::collection::vec("[a-z0-9@#,.eE+\\- ]{0,60}", 0..8),
    ) {
        let mut text = format!("{}\n", mimu::record::HEADER);
        for l in &lines {
            text.push_str(l);
            text.push('\n');
        }
        match mimu::estimate::calibrate_record(text.as_bytes(), &EstimateOptions::default()) {
            Ok(cal) => prop_assert!(cal.coefficients().to_toml().is_ok()),
            Err(mimu::estimate::EstimateError::Record(e)) => {
                prop_assert!(e.line() >= 1 && e.line() as usize <= lines.len() + 1, "{e}");
            }
            Err(_) => {}
        }
    }
}
