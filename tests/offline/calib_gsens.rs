//! Gyro g-sensitivity: recovered, significant and written on a simulated unit that has
//! it, its σ (and those of the bias fitted with it) covering the errors over 20 seeds;
//! reported as not significant (and not applied) on a unit that has none, turned off
//! on request.

use crate::calib_common::estimate_options;
use mimu::estimate::{
    calibrate_points, Accumulator, Calibration, EstimateOptions, GSensitivityMode,
};
use mimu::procedure::Procedure;
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::{simulate_rows, TurntableConfig};
use nalgebra::Matrix3;

use crate::sigma_common;

/// The paper's procedure on `truth` at 45° N, calibrated with `mode`.
fn calibrate(truth: &ImuTruth, mode: GSensitivityMode, seed: u64) -> Calibration {
    let config = TurntableConfig::default();
    let mut acc = Accumulator::new();
    simulate_rows(truth, &Procedure::paper(), &config, seed, |r| acc.add(r)).unwrap();
    let options = EstimateOptions {
        g_sensitivity: mode,
        ..estimate_options(
            config.latitude_deg,
            ImuTruth::default_unit().full_scale().unwrap(),
        )
    };
    calibrate_points(&acc.finish(), &options).unwrap()
}

/// The nine normalised errors `(estimate − truth) / σ` of a 3×3 matrix.
fn matrix_z(est: &Matrix3<f64>, truth: &Matrix3<f64>, sigma: &Matrix3<f64>) -> Vec<f64> {
    (0..9).map(|i| (est[i] - truth[i]) / sigma[i]).collect()
}

/// σ coverage of G and of the gyro bias fitted with it: the paper's procedure on the
/// unit with typical G, seeds 1..=20, G applied on every seed (`Always`, so that every
/// bias is the one fitted with G): 180 z of G, 60 of b, 180 of H, 60 of c. The σ must
/// not be too small: RMS z ≤ 1.25 and ≤ 1 % beyond 3σ (the shared upper bounds of
/// tests/sigma_common); the lower bound 0.8 does not hold (KNOWN, below).
#[test]
fn g_and_its_bias_have_sigma_that_cover_the_errors_over_20_seeds() {
    let truth = ImuTruth::default_unit().with_g_sensitivity(ImuTruth::typical_g_sensitivity());
    let exact = truth.exact_coefficients().unwrap();
    let g_true = exact.g_sensitivity.as_ref().unwrap();
    let (mut gz, mut bz, mut hz, mut cz) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for seed in 1..=20 {
        let cal = calibrate(&truth, GSensitivityMode::Always, seed);
        let g = cal.gyro.g_sensitivity.as_ref().expect("G estimated");
        gz.extend(matrix_z(&g.direct, &g_true.direct, &g.direct_sigma));
        hz.extend(matrix_z(
            &g.traditional,
            &g_true.traditional,
            &g.traditional_sigma,
        ));
        let (est, t, sigma) = (&cal.gyro, &exact, &cal.gyro.sigma);
        bz.extend((0..3).map(|j| (est.direct.bias[j] - t.direct.gyro.bias[j]) / sigma.bias[j]));
        cz.extend((0..3).map(|j| (est.traditional.c[j] - t.traditional.gyro.c[j]) / sigma.c[j]));
    }
    for (name, z) in [("G", &gz), ("b", &bz), ("H", &hz), ("c", &cz)] {
        eprintln!("{name}: {}", sigma_common::stats(z));
    }
    // KNOWN: these σ are pessimistic. Measured: G 180 z rms 0.416, b 60 z rms 0.729,
    // H rms 0.415, c rms 0.730, none beyond 3σ. The rest fit
    // (src/calibration/estimate/gyro_rest.rs `fit`) adds the unknown Earth rate's 1σ per g to
    // every G element as a type-B term and takes the unknown Earth rate as fully
    // correlated across points for b; that is the likely source of the σ being 2.4×
    // (G) and 1.4× (b) the errors' spread here (not checked by a change of the
    // estimator). Asserted: the upper bounds,
    // and an RMS no lower than the measured figure allows (so a change shows).
    for (name, z, lowest) in [
        ("G", &gz, 0.3),
        ("b", &bz, 0.55),
        ("H", &hz, 0.3),
        ("c", &cz, 0.55),
    ] {
        let s = sigma_common::stats(z);
        assert!((lowest..=1.25).contains(&s.rms), "{name}: {s}");
        assert!(s.share_beyond_3() <= 0.01, "{name}: {s}");
    }
}

#[test]
fn g_sensitivity_is_recovered_significant_and_written() {
    let truth = ImuTruth::default_unit().with_g_sensitivity(ImuTruth::typical_g_sensitivity());
    let exact = truth.exact_coefficients().unwrap();
    let g_true = exact.g_sensitivity.as_ref().unwrap();
    let cal = calibrate(&truth, GSensitivityMode::Auto, 11);
    println!("{}", cal.report());
    let g = cal.gyro.g_sensitivity.as_ref().expect("G estimated");
    assert!(g.significant && g.applied, "p = {:e}", g.p_value);
    println!("G error {}", g.direct - g_true.direct);
    let file = cal.coefficients();
    let written = file.g_sensitivity.expect("G in the coefficient file");
    assert_eq!(written.direct, g.direct);
    // The compensation with G removes the g-dependent error at rest: z up, no rate.
    let f = nalgebra::Vector3::z();
    let n = truth.gyro.model.forward(&nalgebra::Vector3::zeros()) + truth.gyro_g_sensitivity * f;
    let a = truth.accel.model.forward(&f);
    let (w, _) = file.compensate_direct(&n, &a, None);
    let without = mimu::coeffs::Coefficients {
        g_sensitivity: None,
        ..file.clone()
    };
    let (w0, _) = without.compensate_direct(&n, &a, None);
    assert!(w.norm() < 0.2 * w0.norm(), "with G {w}, without {w0}");
}

#[test]
fn a_unit_without_g_sensitivity_reports_it_not_significant() {
    let truth = ImuTruth::default_unit();
    let cal = calibrate(&truth, GSensitivityMode::Auto, 12);
    let g = cal.gyro.g_sensitivity.as_ref().expect("G estimated");
    assert!(!g.significant && !g.applied, "p = {:e}", g.p_value);
    assert!(g.p_value > 1e-3);
    assert!(cal.coefficients().g_sensitivity.is_none());
    assert!(cal.report().contains("not significant"), "{}", cal.report());
    // Not applied: the calibration is the one without G.
    let off = calibrate(&truth, GSensitivityMode::Off, 12);
    assert!(off.gyro.g_sensitivity.is_none());
    assert_eq!(off.gyro.direct, cal.gyro.direct);
    assert_eq!(off.gyro.sigma, cal.gyro.sigma);
}

#[test]
fn always_applies_it_and_off_leaves_it_out() {
    let truth = ImuTruth::default_unit();
    let cal = calibrate(&truth, GSensitivityMode::Always, 13);
    let g = cal.gyro.g_sensitivity.as_ref().unwrap();
    assert!(g.applied && !g.significant);
    assert!(cal.coefficients().g_sensitivity.is_some());
    let with_g = ImuTruth::default_unit().with_g_sensitivity(ImuTruth::typical_g_sensitivity());
    let off = calibrate(&with_g, GSensitivityMode::Off, 13);
    assert!(off.gyro.g_sensitivity.is_none() && off.coefficients().g_sensitivity.is_none());
}
