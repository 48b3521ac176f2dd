//! `inverse-textbook` (the traditional model as usually written, a general inverse per
//! sample) against the plain f64 reference, as every method is: thermal coefficients
//! along a temperature sweep, with and without the gyro's g-sensitivity, f32 and f64
//! lanes; and the run-time details of a method: its name and wire code, the
//! temperature-unknown flag, and a singular `S(T)` coming out NaN.

use crate::kernel_common::{run_with, Batch};
use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::{Kernel, Lane, Method, TriadsIn};
use mimu::simulate::thermal_example;
use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};

fn batch<T: Lane>(seed: u64, n: usize) -> Batch<T> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let raw = std::array::from_fn(|k| {
        let span = if k < 3 { 2.0e4 } else { 3.0e3 };
        (0..n)
            .map(|_| T::from_f64(rng.random_range(-span..span)))
            .collect()
    });
    let temp_c = (0..n)
        .map(|i| T::from_f64(-10.0 + 80.0 * i as f64 / n as f64))
        .collect();
    Batch { raw, temp_c }
}

fn run<T: Lane>(kernel: &Kernel<T>, b: &Batch<T>, with_temp: bool) -> [Vec<T>; 6] {
    let input = TriadsIn {
        temp_c: if with_temp { &b.temp_c } else { &[] },
        ..b.input()
    };
    run_with(&input, |i, o| kernel.run(i, o))
}

/// Largest |kernel − reference| / (1 + |reference|) over the batch.
// One index runs over the raw columns, the temperatures and the outputs together.
#[allow(clippy::needless_range_loop)]
fn worst<T: Lane>(coeffs: &Coefficients, b: &Batch<T>, out: &[Vec<T>; 6], with_temp: bool) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..b.raw[0].len() {
        let g = [0, 1, 2].map(|k| b.raw[k][i].to_f64());
        let a = [3, 4, 5].map(|k| b.raw[k][i].to_f64());
        let t = with_temp.then(|| b.temp_c[i].to_f64());
        let (rg, ra) = compensate_f64(Method::InverseTextbook, coeffs, g, a, t);
        for k in 0..3 {
            for (got, want) in [(out[k][i], rg[k]), (out[3 + k][i], ra[k])] {
                worst = worst.max((got.to_f64() - want).abs() / (1.0 + want.abs()));
            }
        }
    }
    worst
}

/// `coeffs` with a g-sensitivity of a few hundredths of °/s per g per element.
fn with_g(coeffs: Coefficients) -> Coefficients {
    let g = Matrix3::new(0.02, -0.01, 0.005, 0.003, 0.015, -0.02, -0.004, 0.01, 0.03);
    crate::kernel_common::with_g(coeffs, g)
}

#[test]
fn the_textbook_inverse_matches_the_f64_reference_over_temperature() {
    let plain = thermal_example().unwrap();
    for coeffs in [plain.clone(), with_g(plain)] {
        for seed in 1..=3 {
            for with_temp in [true, false] {
                let b64 = batch::<f64>(seed, 1000);
                let k64 = Kernel::<f64>::new(Method::InverseTextbook, &coeffs).unwrap();
                let e64 = worst(&coeffs, &b64, &run(&k64, &b64, with_temp), with_temp);
                assert!(e64 < 1e-12, "f64 lanes, seed {seed}: {e64:e}");
                let b32 = batch::<f32>(seed, 1000);
                let k32 = Kernel::<f32>::new(Method::InverseTextbook, &coeffs).unwrap();
                let e32 = worst(&coeffs, &b32, &run(&k32, &b32, with_temp), with_temp);
                // f32 inputs are exact in f64; only the output's rounding remains.
                assert!(e32 < 1e-6, "f32 lanes, seed {seed}: {e32:e}");
            }
        }
    }
}

#[test]
fn the_textbook_inverse_is_a_method_with_a_name_a_code_and_the_status_path() {
    assert_eq!(
        "inverse-textbook".parse::<Method>(),
        Ok(Method::InverseTextbook)
    );
    assert_eq!(Method::from_code(5), Some(Method::InverseTextbook));
    let thermal = Kernel::<f32>::new(Method::InverseTextbook, &thermal_example().unwrap());
    assert!(thermal.unwrap().uses_temperature());
    let mut constant = thermal_example().unwrap();
    constant.thermal = Default::default();
    let k = Kernel::<f32>::new(Method::InverseTextbook, &constant).unwrap();
    assert!(!k.uses_temperature());
}

#[test]
fn a_singular_s_is_refused_and_a_non_finite_temperature_gives_nan() {
    let mut singular = thermal_example().unwrap();
    singular.traditional.accel.s = Matrix3::zeros();
    assert!(Kernel::<f32>::new(Method::InverseTextbook, &singular).is_err());
    let coeffs = thermal_example().unwrap();
    let k = Kernel::<f32>::new(Method::InverseTextbook, &coeffs).unwrap();
    let mut b = batch::<f32>(1, 4);
    b.temp_c[2] = f32::NAN;
    let out = run(&k, &b, true);
    assert!(out.iter().all(|c| c[2].is_nan()));
    assert!(out.iter().all(|c| c[1].is_finite() && c[3].is_finite()));
}
