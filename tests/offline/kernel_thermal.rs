//! The thermal kernels (coefficients with temperature terms) against the exact f64
//! models at each sample's temperature, in every method and instruction-set build; and
//! what a batch without temperatures, or with a non-finite one, gives.
//!
//! Before these kernels every method applied thermal coefficients at their reference
//! temperature whatever the sample's temperature (the reference did the same): the
//! property tests below fail on that code by the size of the temperature terms
//! (~10⁻² of the reading over 45 °C).

// Sample `i` is read from seven columns at once: an index is clearer than zips.
#![allow(clippy::needless_range_loop)]

use crate::kernel_common::{
    arb_batch, arb_sample, per_run_matches_per_sample, run_with, worst_error, Batch, F32_TOLERANCE,
    F64_TOLERANCE, ISAS,
};
use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::status::{RawLimits, NON_FINITE_ACCEL, NON_FINITE_GYRO, TEMPERATURE_UNKNOWN};
use mimu::kernel::thermal::TextbookInverse;
use mimu::kernel::{Kernel, Lane, Method, TriadsIn, TriadsOut};
use mimu::simulate::thermal_example;
use mimu::simulate::ImuTruth;
use proptest::prelude::*;

const EXACT: [Method; 2] = [Method::Direct, Method::InversePerSample];
fn run_on<T: Lane>(kernel: &Kernel<T>, input: &TriadsIn<'_, T>) -> [Vec<T>; 6] {
    run_with(input, |i, o| kernel.run(i, o))
}

/// The kernel's status bits of `input` compensated into `out`; how many are set.
fn flag_of(
    kernel: &Kernel<f32>,
    limits: &RawLimits,
    input: &TriadsIn<'_, f32>,
    out: &mut [Vec<f32>; 6],
    status: &mut [u8],
) -> usize {
    let [o0, o1, o2, o3, o4, o5] = out;
    let output = TriadsOut {
        gyro: [o0, o1, o2],
        accel: [o3, o4, o5],
    };
    kernel.flag(limits, input, &output, status)
}

/// The example unit with every temperature term multiplied by `factor[j]` (per
/// model and triad), so the property covers more units than one.
fn scaled_example(factors: [f64; 4]) -> Coefficients {
    let mut c = thermal_example().unwrap();
    let th = &mut c.thermal;
    let terms = [
        &mut th.gyro.direct,
        &mut th.gyro.traditional,
        &mut th.accel.direct,
        &mut th.accel.traditional,
    ];
    for (t, f) in terms.into_iter().zip(factors) {
        let t = t.as_mut().unwrap();
        t.matrix.iter_mut().for_each(|m| *m *= f);
        t.vector.iter_mut().for_each(|v| *v *= f);
    }
    c
}

/// A warm-up ramp read as a sensor gives it: `from_c` rising by `rate_c` per sample,
/// rounded to `step_c`, with NaN readings at a few positions (`nan_every`: every that
/// many samples, 0 for none). Runs of equal readings from 1 to thousands of samples.
fn arb_quantised() -> impl Strategy<Value = (Vec<[f64; 6]>, Vec<f64>)> {
    (
        0.0f64..70.0,
        prop::sample::select(vec![0.0, 1e-5, 1e-4, 1e-3, 1e-2]),
        prop::sample::select(vec![1.0 / 512.0, 1.0 / 128.0, 1.0 / 16.0]),
        prop::sample::select(vec![0usize, 97, 1500]),
        1usize..3000,
    )
        .prop_flat_map(|(from_c, rate_c, step_c, nan_every, n)| {
            let temps: Vec<f64> = (0..n)
                .map(|i| {
                    if nan_every > 0 && i % nan_every == nan_every - 1 {
                        f64::NAN
                    } else {
                        ((from_c + rate_c * i as f64) / step_c).round() * step_c
                    }
                })
                .collect();
            (prop::collection::vec(arb_sample(), n), Just(temps))
        })
}

/// Whether two outputs are the same bits (any NaN equals any NaN: a NaN's payload is
/// not part of the contract).
fn same_bits<T: Lane>(a: T, b: T) -> bool {
    let (x, y) = (a.to_f64(), b.to_f64());
    (x.is_nan() && y.is_nan()) || x.to_bits() == y.to_bits()
}

/// `kernel`'s output for every sample of `batch` on its own (a batch of one).
fn one_by_one<T: Lane>(kernel: &Kernel<T>, batch: &Batch<T>) -> [Vec<T>; 6] {
    let mut out: [Vec<T>; 6] = std::array::from_fn(|_| Vec::with_capacity(batch.len()));
    for i in 0..batch.len() {
        let one = Batch::<T> {
            raw: std::array::from_fn(|c| vec![batch.raw[c][i]]),
            temp_c: vec![batch.temp_c[i]],
        };
        let single = one.run(kernel);
        for c in 0..6 {
            out[c].push(single[c][0]);
        }
    }
    out
}

/// Largest `|ref(T') − ref(T)|` for `|T' − T| ≤ q` (sampled at 8 points), per output:
/// the most a cached inverse from within the quantum can be off.
fn quantum_bound(coeffs: &Coefficients, batch: &Batch<f32>, i: usize, q: f64) -> [f64; 6] {
    let at = batch.reference(Method::InverseCached, coeffs, i);
    let t = batch.temp_c[i] as f64;
    let g = [0, 1, 2].map(|k| batch.raw[k][i] as f64);
    let a = [3, 4, 5].map(|k| batch.raw[k][i] as f64);
    let mut bound = [0.0f64; 6];
    for s in [-1.0, -0.75, -0.5, -0.25, 0.25, 0.5, 0.75, 1.0] {
        let (rg, ra) = compensate_f64(Method::InverseCached, coeffs, g, a, Some(t + s * q));
        for k in 0..3 {
            bound[k] = bound[k].max((rg[k] - at[k]).abs());
            bound[k + 3] = bound[k + 3].max((ra[k] - at[k + 3]).abs());
        }
    }
    bound
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// `direct` and `inverse-per-sample` are the exact thermal models to f32 (f64)
    /// rounding, on every build.
    #[test]
    fn exact_methods_match_the_f64_model_at_each_temperature(
        factors in prop::array::uniform4(-3.0f64..3.0),
        (samples, temps) in arb_batch(),
    ) {
        let coeffs = scaled_example(factors);
        let b32 = Batch::<f32>::new(&samples, &temps);
        let b64 = Batch::<f64>::new(&samples, &temps);
        for method in EXACT {
            for isa in ISAS {
                let k = Kernel::<f32>::with_isa(method, &coeffs, isa).unwrap();
                prop_assert!(k.uses_temperature());
                let e = worst_error(method, &coeffs, &b32, &b32.run(&k));
                prop_assert!(e < F32_TOLERANCE, "{method} {isa:?} f32: {e:e}");
                let k = Kernel::<f64>::with_isa(method, &coeffs, isa).unwrap();
                let e = worst_error(method, &coeffs, &b64, &b64.run(&k));
                prop_assert!(e < F64_TOLERANCE, "{method} {isa:?} f64: {e:e}");
            }
        }
    }

    /// `inverse-cached` is off by at most what its quantum allows: the model's change
    /// over ±quantum, plus f32 rounding.
    #[test]
    fn inverse_cached_stays_within_its_quantum(
        factors in prop::array::uniform4(-3.0f64..3.0),
        (samples, temps) in arb_batch(),
        q in prop::sample::select(vec![0.0, 0.01, 0.1, 1.0, 5.0]),
    ) {
        let coeffs = scaled_example(factors);
        let batch = Batch::<f32>::new(&samples, &temps);
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(Method::InverseCached, &coeffs, isa)
                .unwrap()
                .with_temp_quantum_c(q)
                .unwrap();
            let out = batch.run(&k);
            for i in 0..batch.len() {
                let r = batch.reference(Method::InverseCached, &coeffs, i);
                let bound = quantum_bound(&coeffs, &batch, i, q);
                for c in 0..6 {
                    let e = (out[c][i] as f64 - r[c]).abs();
                    let allowed = 1.01 * bound[c] + F32_TOLERANCE * (1.0 + r[c].abs());
                    prop_assert!(e <= allowed, "{isa:?} q {q}: sample {i} output {c}: {e:e} > {allowed:e}");
                }
            }
        }
    }

    /// Per-run evaluation of `direct` (runs of equal temperature) gives the same bits
    /// as evaluating every sample on its own.
    #[test]
    fn direct_per_run_is_bit_identical_to_per_sample((samples, temps) in arb_batch()) {
        let coeffs = thermal_example().unwrap();
        let batch = Batch::<f32>::new(&samples, &temps);
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(Method::Direct, &coeffs, isa).unwrap();
            per_run_matches_per_sample(&k, &batch)?;
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// `direct` on a quantised ramp (long runs of equal readings, both triads through
    /// the per-run path, NaN readings inside runs) gives the same bits as every sample
    /// on its own, in f32 and f64, on every build.
    #[test]
    fn direct_per_run_on_a_quantised_ramp_is_bit_identical((samples, temps) in arb_quantised()) {
        let coeffs = thermal_example().unwrap();
        let b32 = Batch::<f32>::new(&samples, &temps);
        let b64 = Batch::<f64>::new(&samples, &temps);
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(Method::Direct, &coeffs, isa).unwrap();
            let (whole, single) = (b32.run(&k), one_by_one(&k, &b32));
            for c in 0..6 {
                for i in 0..b32.len() {
                    prop_assert!(same_bits(whole[c][i], single[c][i]), "{isa:?} f32 sample {i} output {c}");
                }
            }
            let k = Kernel::<f64>::with_isa(Method::Direct, &coeffs, isa).unwrap();
            let (whole, single) = (b64.run(&k), one_by_one(&k, &b64));
            for c in 0..6 {
                for i in 0..b64.len() {
                    prop_assert!(same_bits(whole[c][i], single[c][i]), "{isa:?} f64 sample {i} output {c}");
                }
            }
        }
    }

    /// The textbook reference of the benchmarks (scalar f64, nalgebra's inverse per
    /// sample) is the exact traditional model: it matches `compensate_f64` to f64
    /// rounding with f64 lanes and to f32 rounding with f32 lanes, at each sample's
    /// temperature.
    #[test]
    fn the_textbook_inverse_matches_the_f64_model(
        factors in prop::array::uniform4(-3.0f64..3.0),
        (samples, temps) in arb_batch(),
    ) {
        let coeffs = scaled_example(factors);
        let textbook = TextbookInverse::new(&coeffs).unwrap();
        let b64 = Batch::<f64>::new(&samples, &temps);
        let out = run_with(&b64.input(), |i, o| textbook.run(i, o));
        let e = worst_error(Method::InversePerSample, &coeffs, &b64, &out);
        prop_assert!(e < F64_TOLERANCE, "f64: {e:e}");
        let b32 = Batch::<f32>::new(&samples, &temps);
        let out = run_with(&b32.input(), |i, o| textbook.run(i, o));
        let e = worst_error(Method::InversePerSample, &coeffs, &b32, &out);
        prop_assert!(e < F32_TOLERANCE, "f32: {e:e}");
    }
}

/// The textbook reference without temperatures is the model at its reference
/// temperature, as the kernels are; a NaN temperature gives NaN there only.
#[test]
fn the_textbook_inverse_without_temperature_uses_the_reference() {
    let coeffs = thermal_example().unwrap();
    let textbook = TextbookInverse::new(&coeffs).unwrap();
    let mut batch = ramp_batch();
    let mut at_ref = coeffs.clone();
    at_ref.thermal = Default::default();
    let constant = Kernel::<f32>::new(Method::InversePerSample, &at_ref).unwrap();
    let empty = Batch::<f32> {
        raw: batch.raw.clone(),
        temp_c: Vec::new(),
    };
    let out = run_with(&empty.input(), |i, o| textbook.run(i, o));
    let e = worst_error(Method::InversePerSample, &at_ref, &empty, &out);
    assert!(e < F32_TOLERANCE, "{e:e}");
    let k = empty.run(&constant);
    assert!(worst_error(Method::InversePerSample, &at_ref, &empty, &k) < F32_TOLERANCE);
    batch.temp_c[10] = f32::NAN;
    let out = run_with(&batch.input(), |i, o| textbook.run(i, o));
    for c in 0..6 {
        assert!(out[c][10].is_nan());
        assert!(out[c]
            .iter()
            .enumerate()
            .all(|(i, x)| i == 10 || x.is_finite()));
    }
}

/// A warm-up ramp 20 → 60 °C over 4096 samples, raw values up to 99 % of full scale.
fn ramp_batch() -> Batch<f32> {
    let samples: Vec<[f64; 6]> = (0..4096)
        .map(|i| {
            let s = 0.99 * (i as f64 * 0.37).sin();
            [300.0 * s, -250.0 * s, 3600.0 * s, 50.0 * s, -40.0 * s, 30.0]
        })
        .collect();
    let temps: Vec<f64> = (0..4096).map(|i| 20.0 + 40.0 * i as f64 / 4095.0).collect();
    Batch::new(&samples, &temps)
}

#[test]
fn inverse_cached_recomputes_once_per_quantum_across_batches() {
    let coeffs = thermal_example().unwrap();
    let batch = ramp_batch();
    let step_c = 40.0 / 4095.0;
    for q in [1.0f64, 0.1] {
        // A new inverse at the first sample more than `q` past the last one's.
        let period = (q / step_c).floor() as u64 + 1;
        let expected = 2 * 4096u64.div_ceil(period);
        let k = Kernel::<f32>::new(Method::InverseCached, &coeffs)
            .unwrap()
            .with_temp_quantum_c(q)
            .unwrap();
        // The cache lives in the kernel, so batch boundaries do not matter.
        for start in (0..4096).step_by(256) {
            let r = start..start + 256;
            let input = TriadsIn {
                gyro: [0, 1, 2].map(|c| &batch.raw[c][r.clone()]),
                accel: [3, 4, 5].map(|c| &batch.raw[c][r.clone()]),
                temp_c: &batch.temp_c[r.clone()],
            };
            run_on(&k, &input);
        }
        let n = k.inverse_recomputations();
        // Both triads; f32 temperatures may shift a boundary by a sample.
        assert!(
            n.abs_diff(expected) <= 4,
            "q {q}: {n} recomputations, about {expected} expected"
        );
    }
    let k = Kernel::<f32>::new(Method::InverseCached, &coeffs).unwrap();
    assert_eq!(k.temp_quantum_c(), mimu::kernel::DEFAULT_TEMP_QUANTUM_C);
    assert!(k.clone().with_temp_quantum_c(-0.1).is_err());
    assert!(k.clone().with_temp_quantum_c(f64::NAN).is_err());
    assert!(k.with_temp_quantum_c(f64::INFINITY).is_err());
}

/// Constant coefficients: the loops of before, whatever `temp_c` holds.
#[test]
fn constant_coefficients_ignore_temperature_bit_for_bit() {
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let batch = ramp_batch();
    let without = Batch::<f32> {
        raw: batch.raw.clone(),
        temp_c: Vec::new(),
    };
    for method in [
        Method::Direct,
        Method::InversePerSample,
        Method::InverseCached,
        Method::Relay,
    ] {
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(method, &coeffs, isa).unwrap();
            assert!(!k.uses_temperature());
            let a = batch.run(&k);
            let b = without.run(&k);
            for c in 0..6 {
                assert!(
                    a[c].iter()
                        .zip(&b[c])
                        .all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{method} {isa:?}"
                );
            }
            // And equal to the reference of the models as stored.
            let e = worst_error(method, &coeffs, &without, &b);
            assert!(e < 2e-6, "{method} {isa:?}: {e:e}");
        }
    }
}

#[test]
fn a_batch_without_temperature_is_compensated_at_the_reference_and_flagged() {
    let coeffs = thermal_example().unwrap();
    let mut at_ref = coeffs.clone();
    at_ref.thermal = Default::default();
    let batch = ramp_batch();
    let limits = RawLimits::default_unit();
    for method in Method::ALL_COMPENSATING {
        let k = Kernel::<f32>::new(method, &coeffs).unwrap();
        let constant = Kernel::<f32>::new(method, &at_ref).unwrap();
        // Empty `temp_c`: every sample at the reference, every sample flagged.
        let empty = Batch::<f32> {
            raw: batch.raw.clone(),
            temp_c: Vec::new(),
        };
        let mut out = empty.run(&k);
        assert_eq!(out, empty.run(&constant), "{method}");
        let mut status = vec![0u8; empty.len()];
        assert_eq!(
            flag_of(&k, &limits, &empty.input(), &mut out, &mut status),
            empty.len()
        );
        assert!(status.iter().all(|&s| s == TEMPERATURE_UNKNOWN), "{method}");
        // A constant kernel flags nothing for the same batch.
        assert_eq!(
            flag_of(&constant, &limits, &empty.input(), &mut out, &mut status),
            0
        );
        // `temp_c` shorter than the batch: the samples past its end as if empty.
        let short = Batch::<f32> {
            raw: batch.raw.clone(),
            temp_c: batch.temp_c[..100].to_vec(),
        };
        let mut out = short.run(&k);
        let full = batch.run(&k);
        for c in 0..6 {
            assert_eq!(out[c][..100], full[c][..100], "{method}");
            assert_eq!(out[c][100..], empty.run(&constant)[c][100..], "{method}");
        }
        assert_eq!(
            flag_of(&k, &limits, &short.input(), &mut out, &mut status),
            short.len() - 100
        );
        assert!(status[..100].iter().all(|&s| s == 0));
        assert!(status[100..].iter().all(|&s| s == TEMPERATURE_UNKNOWN));
    }
}

#[test]
fn a_non_finite_temperature_is_flagged_and_leaves_its_neighbours_alone() {
    let coeffs = thermal_example().unwrap();
    let limits = RawLimits::default_unit();
    let mut batch = ramp_batch();
    let bad = [5usize, 6, 700, 2000];
    batch.temp_c[5] = f32::NAN;
    batch.temp_c[6] = f32::INFINITY;
    batch.temp_c[700] = f32::NEG_INFINITY;
    batch.temp_c[2000] = -f32::NAN;
    for method in Method::ALL_COMPENSATING {
        for isa in ISAS {
            let k = Kernel::<f32>::with_isa(method, &coeffs, isa)
                .unwrap()
                .with_temp_quantum_c(0.1)
                .unwrap();
            let mut out = batch.run(&k);
            let mut status = vec![0u8; batch.len()];
            assert_eq!(
                flag_of(&k, &limits, &batch.input(), &mut out, &mut status),
                bad.len()
            );
            for i in 0..batch.len() {
                if bad.contains(&i) {
                    assert_eq!(
                        status[i],
                        TEMPERATURE_UNKNOWN | NON_FINITE_GYRO | NON_FINITE_ACCEL
                    );
                    assert!(
                        out.iter().any(|c| !c[i].is_finite()),
                        "{method} {isa:?}: sample {i} looks valid"
                    );
                    continue;
                }
                assert_eq!(status[i], 0);
                let r = batch.reference(method, &coeffs, i);
                // inverse-cached at 0.1 °C: the bound of the property test, loosely.
                let tol = if method == Method::InverseCached {
                    1e-4
                } else {
                    F32_TOLERANCE
                };
                for c in 0..6 {
                    let e = (out[c][i] as f64 - r[c]).abs() / (1.0 + r[c].abs());
                    assert!(e < tol, "{method} {isa:?}: sample {i} output {c}: {e:e}");
                }
            }
        }
    }
}
