//! Compensation kernels at batch sizes from 1 to far beyond the caches, next to a copy
//! of the same bytes in and out (the memory baseline). Seeded inputs.
//!
//! `cargo bench --bench kernels` — criterion reports time per batch and samples/s;
//! divide to get ns/sample. `mimu bench` reports the same ratios in one table.
//!
//! `kernel_thermal_f32` runs the kernels of a thermal unit
//! (`mimu::simulate::thermal_example`) next to memcpy, the constant direct kernel and the
//! textbook traditional model (`textbook-inverse-f64`: per sample, scalar f64, `S(T)`,
//! `c(T)` by Horner, nalgebra's `Matrix3::try_inverse`, `S⁻¹ (N − c)`; a reference,
//! not a kernel of the product), on four temperature inputs per batch of 1024: `fast`
//! ramps 20 → 60 °C across the batch (0.039 °C per sample, every sample a different
//! temperature: the worst case of any per-run evaluation; `direct` per sample), `slow`
//! moves 0.068 °C across it (a 40 °C warm-up over 10 minutes at 1 kHz) unquantised
//! (also every sample new), `sensor` is the same read at 1/128 °C as the unit's
//! temperature register gives it (9 readings, runs of ~120), `steady` holds one
//! 1/128 °C step mid-batch (the same warm-up at 1 MHz, where a reading lasts ~115 000
//! samples: 2 readings; `direct` per run); `inverse-cached` at quanta 0.01, 0.1, 1 °C.
//! The same inputs as `mimu bench`'s thermal table.
//!
//! `kernel_g_f32` runs every method on the default unit without and with a gyro
//! g-sensitivity (`+G`: a few hundredths of °/s per g, `H = −S_g G`) next to memcpy,
//! at batch 1024 and far beyond the caches, and the thermal kernels with G on the
//! `sensor` and `fast` inputs next to the same without G.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mimu::coeffs::{Coefficients, GSensitivity};
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::status::{flag_batch, RawLimits};
use mimu::kernel::thermal::TextbookInverse;
use mimu::kernel::{Kernel, Lane, Method};
use mimu::simulate::thermal_example;
use mimu::simulate::ImuTruth;
use nalgebra::Matrix3;
use std::time::Duration;

// The seeded inputs of `mimu bench`, shared with it (a module of the binary).
#[path = "../bins/mimu/bench/inputs.rs"]
mod inputs;
use inputs::{raw_batch, SoaBatch};

/// 4 Mi samples: 96 MiB of f32 input and as much output, far beyond any cache here.
const LARGE: usize = 4 << 20;
const SIZES: [usize; 5] = [1, 64, 1024, 65536, LARGE];
const METHODS: [Method; 3] = [
    Method::Direct,
    Method::InversePerSample,
    Method::InverseCached,
];

/// A group with short warm-up and measurement: many sizes × variants, each stable
/// within a second.
fn short_group(
    c: &mut Criterion,
    name: impl Into<String>,
) -> criterion::BenchmarkGroup<'_, criterion::measurement::WallTime> {
    let mut group = c.benchmark_group(name);
    group
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(20);
    group
}

fn bench_lane<T: Lane>(c: &mut Criterion, lane: &str) {
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let mut group = short_group(c, format!("kernel_{lane}"));
    for &n in &SIZES {
        let input: SoaBatch<T> = raw_batch(n, 7);
        let mut output = SoaBatch::<T>::zeroed(n);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("memcpy", n), &n, |b, _| {
            b.iter(|| {
                output.copy_from(black_box(&input));
            })
        });
        for method in METHODS {
            let kernel = Kernel::<T>::new(method, &coeffs).unwrap();
            group.bench_with_input(BenchmarkId::new(method.as_str(), n), &n, |b, _| {
                b.iter(|| {
                    kernel.run(&black_box(&input).as_in(), &mut output.as_out());
                })
            });
        }
    }
    group.finish();
}

fn bench_reference(c: &mut Criterion) {
    let coeffs = ImuTruth::default_unit().exact_coefficients().unwrap();
    let mut group = short_group(c, "kernel_reference_f64");
    for &n in &SIZES[..4] {
        let input: SoaBatch<f64> = raw_batch(n, 7);
        let mut output = SoaBatch::<f64>::zeroed(n);
        group.throughput(Throughput::Elements(n as u64));
        for method in METHODS {
            group.bench_with_input(BenchmarkId::new(method.as_str(), n), &n, |b, _| {
                b.iter(|| {
                    for i in 0..n {
                        let (g, a) = compensate_f64(
                            method,
                            &coeffs,
                            input.gyro_at(i),
                            input.accel_at(i),
                            None,
                        );
                        output.set(i, g, a);
                    }
                    black_box(&output);
                })
            });
        }
    }
    group.finish();
}

/// The compensator's second pass over each batch: the status bits (saturation,
/// non-finite) of every sample.
fn bench_status_flags(c: &mut Criterion) {
    let limits = RawLimits::default_unit();
    let mut group = short_group(c, "status_flags_f32");
    for &n in &SIZES[..4] {
        let input: SoaBatch<f32> = raw_batch(n, 7);
        let mut status = vec![0u8; n];
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("flag_batch", n), &n, |b, _| {
            b.iter(|| flag_batch(&limits, &black_box(&input).as_in(), &mut status))
        });
    }
    group.finish();
}

/// Quanta of `inverse-cached` measured, °C.
const QUANTA_C: [f64; 3] = [0.01, 0.1, 1.0];
/// Temperature inputs of the thermal group: name, first and last °C of the batch,
/// resolution °C.
const RAMPS: [(&str, f64, f64, f64); 4] = [
    ("fast", 20.0, 60.0, 0.0),
    ("slow", 40.0, 40.068, 0.0),
    ("sensor", 40.0, 40.068, 1.0 / 128.0),
    ("steady", 40.0, 40.0078, 1.0 / 128.0),
];

/// The thermal kernels at batch 1024 (in cache), with memcpy and the constant direct
/// kernel measured in the same group as the baselines of their ratios.
fn bench_thermal(c: &mut Criterion) {
    let constant = ImuTruth::default_unit().exact_coefficients().unwrap();
    let thermal = thermal_example().unwrap();
    let n = 1024;
    let mut group = short_group(c, "kernel_thermal_f32");
    group.throughput(Throughput::Elements(n as u64));
    let mut output = SoaBatch::<f32>::zeroed(n);
    let plain: SoaBatch<f32> = raw_batch(n, 7);
    group.bench_function("memcpy", |b| b.iter(|| output.copy_from(black_box(&plain))));
    let direct = Kernel::<f32>::new(Method::Direct, &constant).unwrap();
    group.bench_function("direct-constant", |b| {
        b.iter(|| direct.run(&black_box(&plain).as_in(), &mut output.as_out()))
    });
    for (ramp, from, to, resolution) in RAMPS {
        let input = raw_batch::<f32>(n, 7).with_temp_ramp(from, to, resolution);
        let mut kernels: Vec<(String, Kernel<f32>)> = [Method::Direct, Method::InversePerSample]
            .into_iter()
            .map(|m| (m.as_str().to_string(), Kernel::new(m, &thermal).unwrap()))
            .collect();
        for q in QUANTA_C {
            let k = Kernel::new(Method::InverseCached, &thermal).unwrap();
            kernels.push((
                format!("inverse-cached-q{q}"),
                k.with_temp_quantum_c(q).unwrap(),
            ));
        }
        for (name, kernel) in &kernels {
            group.bench_function(format!("{name}/{ramp}"), |b| {
                b.iter(|| kernel.run(&black_box(&input).as_in(), &mut output.as_out()))
            });
        }
        let textbook = TextbookInverse::new(&thermal).unwrap();
        group.bench_function(format!("textbook-inverse-f64/{ramp}"), |b| {
            b.iter(|| textbook.run(&black_box(&input).as_in(), &mut output.as_out()))
        });
    }
    group.finish();
}

/// `coeffs` with a g-sensitivity of a few hundredths of °/s per g, `H = −S_g G`.
fn with_g(coeffs: &Coefficients) -> Coefficients {
    let g = Matrix3::new(0.05, -0.02, 0.01, 0.03, 0.08, -0.04, -0.01, 0.02, 0.1);
    let mut c = coeffs.clone();
    c.g_sensitivity = Some(GSensitivity {
        direct: g,
        traditional: -(coeffs.traditional.gyro.s * g),
        direct_sigma: None,
        traditional_sigma: None,
    });
    c
}

/// Every method without and with G, memcpy in the same group.
fn bench_g(c: &mut Criterion) {
    let plain = ImuTruth::default_unit().exact_coefficients().unwrap();
    let with = with_g(&plain);
    let mut group = short_group(c, "kernel_g_f32");
    for n in [1024, LARGE] {
        let input: SoaBatch<f32> = raw_batch(n, 7);
        let mut output = SoaBatch::<f32>::zeroed(n);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("memcpy", n), &n, |b, _| {
            b.iter(|| output.copy_from(black_box(&input)))
        });
        for method in METHODS {
            for (suffix, coeffs) in [("", &plain), ("+G", &with)] {
                let kernel = Kernel::<f32>::new(method, coeffs).unwrap();
                let name = format!("{}{suffix}", method.as_str());
                group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                    b.iter(|| kernel.run(&black_box(&input).as_in(), &mut output.as_out()))
                });
            }
        }
    }
    let thermal = thermal_example().unwrap();
    let thermal_g = with_g(&thermal);
    for (ramp, from, to, resolution) in [RAMPS[0], RAMPS[2]] {
        let input = raw_batch::<f32>(1024, 7).with_temp_ramp(from, to, resolution);
        let mut output = SoaBatch::<f32>::zeroed(1024);
        group.throughput(Throughput::Elements(1024));
        for method in METHODS {
            for (suffix, coeffs) in [("", &thermal), ("+G", &thermal_g)] {
                let kernel = Kernel::<f32>::new(method, coeffs).unwrap();
                let name = format!("thermal-{}{suffix}/{ramp}", method.as_str());
                group.bench_function(name, |b| {
                    b.iter(|| kernel.run(&black_box(&input).as_in(), &mut output.as_out()))
                });
            }
        }
    }
    group.finish();
}

fn kernels(c: &mut Criterion) {
    bench_g(c);
    bench_thermal(c);
    bench_status_flags(c);
    bench_lane::<f32>(c, "f32");
    bench_lane::<f64>(c, "f64");
    bench_reference(c);
}

criterion_group!(benches, kernels);
criterion_main!(benches);
