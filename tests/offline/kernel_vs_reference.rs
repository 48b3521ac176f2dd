//! Every fast kernel (each method, each instruction-set build, f32 and f64 lanes)
//! against the plain f64 reference, on random and edge-case inputs.

use crate::kernel_common::{arb_sample, arb_triad, coefficients_from};
use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::{enable_flush_to_zero, Isa, Kernel, Lane, Method, TriadsIn, TriadsOut};
use mimu::simulate::ImuTruth;
use nalgebra::Matrix3;
use proptest::prelude::*;

const ALL: [Method; 4] = [
    Method::Direct,
    Method::InversePerSample,
    Method::InverseCached,
    Method::Relay,
];

/// Run `method` through the kernel on `raw` (six axis columns) and return the outputs.
fn run_kernel<T: Lane>(kernel: &Kernel<T>, raw: &[Vec<T>; 6]) -> [Vec<T>; 6] {
    let n = raw[0].len();
    let mut out: [Vec<T>; 6] = std::array::from_fn(|_| vec![T::default(); n]);
    let [o0, o1, o2, o3, o4, o5] = &mut out;
    let input = TriadsIn {
        gyro: [&raw[0], &raw[1], &raw[2]],
        accel: [&raw[3], &raw[4], &raw[5]],
        temp_c: &[],
    };
    let mut output = TriadsOut {
        gyro: [o0, o1, o2],
        accel: [o3, o4, o5],
    };
    kernel.run(&input, &mut output);
    out
}

/// Largest |kernel − reference| relative to (1 + |reference|) over all samples and axes.
fn worst_relative_error<T: Lane>(
    method: Method,
    coeffs: &Coefficients,
    raw: &[Vec<T>; 6],
    out: &[Vec<T>; 6],
) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..raw[0].len() {
        let g = [0, 1, 2].map(|k| raw[k][i].to_f64());
        let a = [3, 4, 5].map(|k| raw[k][i].to_f64());
        let (rg, ra) = compensate_f64(method, coeffs, g, a, None);
        for k in 0..3 {
            worst = worst.max((out[k][i].to_f64() - rg[k]).abs() / (1.0 + rg[k].abs()));
            worst = worst.max((out[k + 3][i].to_f64() - ra[k]).abs() / (1.0 + ra[k].abs()));
        }
    }
    worst
}

fn columns<T: Lane>(samples: &[[f64; 6]]) -> [Vec<T>; 6] {
    std::array::from_fn(|k| samples.iter().map(|s| T::from_f64(s[k])).collect())
}

fn check_all_builds(coeffs: &Coefficients, samples: &[[f64; 6]]) -> Result<(), TestCaseError> {
    let raw32 = columns::<f32>(samples);
    let raw64 = columns::<f64>(samples);
    for method in ALL {
        for isa in [Isa::Portable, Isa::Avx2Fma, Isa::Avx512] {
            let k32 = Kernel::<f32>::with_isa(method, coeffs, isa).unwrap();
            let e32 = worst_relative_error(method, coeffs, &raw32, &run_kernel(&k32, &raw32));
            // f32 lanes: a few roundings of 2^-24 each, relative to the output size.
            prop_assert!(e32 < 2e-6, "{method} {isa:?} f32: relative error {e32:e}");
            let k64 = Kernel::<f64>::with_isa(method, coeffs, isa).unwrap();
            let e64 = worst_relative_error(method, coeffs, &raw64, &run_kernel(&k64, &raw64));
            prop_assert!(e64 < 1e-12, "{method} {isa:?} f64: relative error {e64:e}");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn every_kernel_matches_the_f64_reference_on_random_input(
        gyro in arb_triad(0.05, 0.02, 2.0),
        accel in arb_triad(0.05, 0.02, 0.05),
        // Odd lengths exercise the vector loops' scalar tails.
        samples in prop::collection::vec(arb_sample(), 0..67),
    ) {
        check_all_builds(&coefficients_from(gyro, accel), &samples)?;
    }
}

#[test]
fn every_kernel_matches_the_reference_on_edge_cases() {
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let tiny = f32::MIN_POSITIVE as f64 / 8.0; // a subnormal f32
    let samples = vec![
        [0.0; 6],
        [-0.0; 6],
        [300.0, -300.0, 3600.0, 50.0, -50.0, 50.0],
        [-300.0, 300.0, -3600.0, -50.0, 50.0, -50.0],
        [tiny, -tiny, tiny, tiny, -tiny, tiny],
        [1e-3, 2e-3, -1e-3, 1e-4, -1e-4, 1e-4],
    ];
    check_all_builds(&coeffs, &samples).unwrap();
}

#[test]
fn subnormal_inputs_with_flush_to_zero_still_match() {
    // The compensator thread runs with FTZ/DAZ: subnormal raw values become zero, which
    // is far inside the tolerance of any output.
    assert_eq!(enable_flush_to_zero(), cfg!(target_arch = "x86_64"));
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let tiny = f32::MIN_POSITIVE as f64 / 1024.0;
    check_all_builds(&coeffs, &[[tiny; 6], [-tiny; 6]]).unwrap();
}

#[test]
fn a_non_finite_sample_does_not_leak_into_its_neighbours() {
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let mut raw = columns::<f32>(&[[1.0; 6], [2.0; 6], [3.0; 6]]);
    raw[0][1] = f32::NAN;
    raw[4][1] = f32::INFINITY;
    for method in ALL {
        let out = run_kernel(&Kernel::<f32>::new(method, &coeffs).unwrap(), &raw);
        for col in &out {
            assert!(col[0].is_finite() && col[2].is_finite(), "{method}");
        }
        assert!(
            !out[0][1].is_finite(),
            "{method}: NaN gyro x must stay visible"
        );
    }
}

#[test]
fn inverse_methods_refuse_a_singular_scale_matrix() {
    let mut coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    coeffs.traditional.gyro.s = Matrix3::new(1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0);
    assert!(Kernel::<f32>::new(Method::InversePerSample, &coeffs).is_err());
    assert!(Kernel::<f32>::new(Method::InverseCached, &coeffs).is_err());
    assert!(Kernel::<f32>::new(Method::Direct, &coeffs).is_ok());
}
