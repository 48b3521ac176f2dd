//! The kernels with the gyro's g-sensitivity (`G`, `H`) against the f64 definition
//! (`Coefficients::compensate_direct` / `compensate_traditional`, through
//! `kernel::reference::compensate_f64`): every method, every instruction-set build,
//! f32 and f64 lanes, constant and thermal coefficients; and a check that a kernel
//! which ignored `G` would fail by the size of `G f`.

// Sample `i` is read from seven columns at once: an index is clearer than zips.
#![allow(clippy::needless_range_loop)]

use crate::kernel_common::{
    arb_batch, arb_sample, arb_triad, coefficients_from, per_run_matches_per_sample, with_g,
    worst_error, Batch, F32_TOLERANCE, F64_TOLERANCE, ISAS,
};
use crate::pipeline_common;

use mimu::coeffs::Coefficients;
use mimu::kernel::{Kernel, Method, WIRE_SCALE};
use mimu::simulate::thermal_example;
use mimu::simulate::ImuTruth;
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

/// A g-sensitivity up to 0.2 °/s per g per element (MEMS datasheets: 0.01–0.1).
fn arb_g() -> impl Strategy<Value = Matrix3<f64>> {
    prop::array::uniform9(-0.2f64..0.2).prop_map(|e| Matrix3::from_row_slice(&e))
}

/// Every method on every build, f32 and f64 lanes, within tolerance of the reference.
fn check_all(coeffs: &Coefficients, b32: &Batch<f32>, b64: &Batch<f64>, quantum_c: f64) {
    for method in Method::ALL_COMPENSATING {
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(method, coeffs, isa)
                .unwrap()
                .with_temp_quantum_c(quantum_c)
                .unwrap();
            let e = worst_error(method, coeffs, b32, &b32.run(&k));
            assert!(e < F32_TOLERANCE, "{method} {isa:?} f32: {e:e}");
            let k = Kernel::<f64>::with_isa(method, coeffs, isa)
                .unwrap()
                .with_temp_quantum_c(quantum_c)
                .unwrap();
            let e = worst_error(method, coeffs, b64, &b64.run(&k));
            assert!(e < F64_TOLERANCE, "{method} {isa:?} f64: {e:e}");
        }
    }
}

/// The example thermal unit with each of its four sets of terms kept whole (2),
/// cut to degree 1 (1) or removed (0): triads without terms, and polynomials of
/// different degrees, next to each other.
fn thermal_with(keep: [usize; 4]) -> Coefficients {
    let mut c = thermal_example().unwrap();
    let th = &mut c.thermal;
    let sets = [
        &mut th.gyro.direct,
        &mut th.gyro.traditional,
        &mut th.accel.direct,
        &mut th.accel.traditional,
    ];
    for (t, keep) in sets.into_iter().zip(keep) {
        match keep {
            0 => *t = None,
            1 => {
                let t = t.as_mut().unwrap();
                t.matrix.truncate(1);
                t.vector.truncate(1);
            }
            _ => {}
        }
    }
    c
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn every_kernel_with_g_matches_the_f64_reference(
        gyro in arb_triad(0.05, 0.02, 2.0),
        accel in arb_triad(0.05, 0.02, 0.05),
        g in arb_g(),
        // Odd lengths and more than one scratch chunk (64).
        samples in prop::collection::vec(arb_sample(), 0..200),
    ) {
        // CPU-bound: never beside a chain of another test (its probes would see it).
        let _serial = crate::pipeline_common::serial();
        let coeffs = with_g(coefficients_from(gyro, accel), g);
        let b32 = Batch::<f32>::new(&samples, &[]);
        let b64 = Batch::<f64>::new(&samples, &[]);
        check_all(&coeffs, &b32, &b64, 0.0);
    }

    /// Thermal coefficients with G: `direct` and `inverse-per-sample` exact at each
    /// sample's temperature, `inverse-cached` too with a quantum of 0 (an inverse per
    /// new reading).
    #[test]
    fn thermal_kernels_with_g_match_the_f64_model_at_each_temperature(
        keep in prop::array::uniform4(0usize..3),
        g in arb_g(),
        (samples, temps) in arb_batch(),
    ) {
        // CPU-bound: never beside a chain of another test (its probes would see it).
        let _serial = crate::pipeline_common::serial();
        let coeffs = with_g(thermal_with(keep), g);
        let b32 = Batch::<f32>::new(&samples, &temps);
        let b64 = Batch::<f64>::new(&samples, &temps);
        check_all(&coeffs, &b32, &b64, 0.0);
    }

    /// `direct` with G over temperature folds `G` once per run of equal readings or
    /// per sample, with the same operations: a batch gives the bits of every sample
    /// on its own.
    #[test]
    fn thermal_direct_with_g_per_run_is_bit_identical_to_per_sample(
        keep in prop::array::uniform4(1usize..3),
        g in arb_g(),
        (samples, temps) in arb_batch(),
    ) {
        let _serial = crate::pipeline_common::serial();
        let coeffs = with_g(thermal_with(keep), g);
        let batch = Batch::<f32>::new(&samples, &temps);
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(Method::Direct, &coeffs, isa).unwrap();
            per_run_matches_per_sample(&k, &batch)?;
        }
    }
}

/// 0.1 °/s per g on the diagonal at 50 g is 5 °/s on each gyro axis: a kernel that
/// dropped `G` (or applied it to the wrong force, or with the wrong sign) is off by
/// that much, far beyond the tolerance.
#[test]
fn a_kernel_that_ignored_g_would_be_off_by_g_times_the_force() {
    let plain = ImuTruth::default_unit().exact_coefficients().unwrap();
    let coeffs = with_g(plain.clone(), Matrix3::identity() * 0.1);
    // Raw accelerometer outputs giving about +50 g, −50 g, +50 g.
    let accel_raw = plain
        .traditional
        .accel
        .forward(&Vector3::new(50.0, -50.0, 50.0));
    let samples: Vec<[f64; 6]> = (0..130)
        .map(|i| {
            let r = 10.0 * i as f64;
            [r, -r, 2.0 * r, accel_raw[0], accel_raw[1], accel_raw[2]]
        })
        .collect();
    let temps = vec![40.0; samples.len()];
    let rad = WIRE_SCALE.0;
    for (coeffs, plain, temps) in [
        (coeffs.clone(), plain.clone(), &[][..]),
        (
            with_g(thermal_example().unwrap(), Matrix3::identity() * 0.1),
            thermal_example().unwrap(),
            &temps[..],
        ),
    ] {
        let batch = Batch::<f32>::new(&samples, temps);
        for method in Method::ALL_COMPENSATING {
            for isa in ISAS {
                let out = batch.run(&Kernel::<f32>::with_isa(method, &coeffs, isa).unwrap());
                let without = batch.run(&Kernel::<f32>::with_isa(method, &plain, isa).unwrap());
                for i in 0..batch.len() {
                    let r = batch.reference(method, &coeffs, i);
                    for k in 0..3 {
                        // The force axis k is ±50 g: G f = ±5 °/s.
                        let want = 5.0 * rad * if k == 1 { -1.0 } else { 1.0 };
                        let shift = (out[k][i] - without[k][i]) as f64;
                        assert!(
                            // 1 %: S_g(T) at 40 °C is not S_g at 25 °C.
                            (shift - want).abs() < 0.05 * rad,
                            "{method} {isa:?} sample {i} axis {k}: G f = {} °/s, want ±5",
                            shift / rad
                        );
                        let e = (out[k][i] as f64 - r[k]).abs() / (1.0 + r[k].abs());
                        assert!(e < F32_TOLERANCE, "{method} {isa:?}: {e:e}");
                    }
                    // The accelerometer is not touched by G.
                    for k in 3..6 {
                        assert_eq!(out[k][i].to_bits(), without[k][i].to_bits());
                    }
                }
            }
        }
    }
}

/// Thermal coefficients with G and a batch without temperatures (or with fewer than
/// its samples): the samples without one are compensated at the reference
/// temperature, G included, exactly as by the constant kernel.
#[test]
fn a_batch_without_temperature_gets_g_at_the_reference() {
    let g = Matrix3::new(0.05, -0.02, 0.01, 0.03, 0.08, -0.04, -0.01, 0.02, 0.1);
    let coeffs = with_g(thermal_example().unwrap(), g);
    let mut at_ref = coeffs.clone();
    at_ref.thermal = Default::default();
    let samples: Vec<[f64; 6]> = (0..300)
        .map(|i| {
            let s = (i as f64 * 0.37).sin();
            [300.0 * s, -250.0 * s, 3600.0 * s, 50.0 * s, -40.0 * s, 30.0]
        })
        .collect();
    let temps: Vec<f64> = (0..100).map(|i| 20.0 + 0.3 * i as f64).collect();
    let short = Batch::<f32>::new(&samples, &temps);
    let empty = Batch::<f32>::new(&samples, &[]);
    for method in Method::ALL_COMPENSATING {
        let k = Kernel::<f32>::new(method, &coeffs).unwrap();
        let constant = Kernel::<f32>::new(method, &at_ref).unwrap();
        assert!(k.uses_temperature() && !constant.uses_temperature());
        let (a, b) = (empty.run(&k), empty.run(&constant));
        assert_eq!(a, b, "{method}");
        let out = short.run(&k);
        for c in 0..6 {
            assert_eq!(out[c][100..], b[c][100..], "{method}");
        }
        // inverse-cached too: at the default quantum of 0.01 °C every sample of a
        // 0.3 °C-per-sample ramp gets a new inverse, so it is exact here.
        let e = worst_error(method, &coeffs, &short, &out);
        assert!(e < F32_TOLERANCE, "{method}: {e:e}");
    }
}

/// A NaN temperature with G gives non-finite outputs on its own sample only.
#[test]
fn a_non_finite_temperature_with_g_leaves_its_neighbours_alone() {
    let coeffs = with_g(thermal_example().unwrap(), Matrix3::identity() * 0.1);
    let samples: Vec<[f64; 6]> = (0..200)
        .map(|i| [i as f64, 1.0, -2.0, 0.5, -0.5, 1.0])
        .collect();
    let mut temps: Vec<f64> = (0..200).map(|i| 30.0 + (i / 40) as f64).collect();
    temps[77] = f64::NAN;
    temps[150] = f64::INFINITY;
    let batch = Batch::<f32>::new(&samples, &temps);
    for method in Method::ALL_COMPENSATING {
        for isa in ISAS {
            let out = batch.run(&Kernel::<f32>::with_isa(method, &coeffs, isa).unwrap());
            for i in 0..batch.len() {
                let finite = (0..3).all(|c| out[c][i].is_finite());
                assert_eq!(finite, i != 77 && i != 150, "{method} {isa:?} sample {i}");
            }
        }
    }
}

/// The pipeline end to end with a coefficient file that has G (and temperature
/// terms): `mimu run` streams the simulated unit through every method, and the
/// monitor checks each corrected sample against the f64 definition with G. A
/// compensator that dropped G would be off by `G f` (0.1 °/s per g at ~1 g, 1.7·10⁻³
/// rad/s), far beyond the f32 bound the monitor allows, and be counted as mismatched.
#[test]
fn mimu_run_with_g_matches_the_reference_in_its_report() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let coeffs_path = dir.path().join("g.toml");
    let g = Matrix3::new(0.1, 0.02, -0.01, -0.03, 0.1, 0.02, 0.01, -0.02, 0.1);
    let coeffs = with_g(thermal_example().unwrap(), g);
    coeffs.write(&coeffs_path).unwrap();
    // What was written is what is read (the run reads the file).
    assert_eq!(
        Coefficients::read(&coeffs_path).unwrap().g_sensitivity,
        coeffs.g_sensitivity
    );
    let (out_dir, report) = (dir.path().join("files"), dir.path().join("report.json"));
    std::fs::create_dir(&out_dir).unwrap();
    let out = std::process::Command::new(pipeline_common::exe())
        .args([
            "run",
            "--instance",
            &pipeline_common::instance("g"),
            "--allow-loss",
        ])
        .args(["--coeffs", coeffs_path.to_str().unwrap()])
        .args(["--out-dir", out_dir.to_str().unwrap()])
        .args(["--report", report.to_str().unwrap()])
        .args(["--duration", "5", "--no-baseline", "--no-plot"])
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "mimu run failed: {stderr}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    for m in Method::ALL_COMPENSATING {
        let r = &json["methods"][m.as_str()];
        assert!(r["verified_samples"].as_u64().unwrap_or(0) > 0, "{m}: {r}");
        assert_eq!(r["mismatched_samples"].as_u64(), Some(0), "{m}: {r}");
        let err = r["max_abs_error_vs_reference"]["gyro_rad_s"]
            .as_f64()
            .unwrap();
        // inverse-cached: its quantum's price (as without G), still far below G f.
        assert!(err < 1e-4, "{m}: max |err| {err:e} rad/s");
    }
}
