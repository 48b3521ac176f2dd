//! Compensation kernels at batch sizes from 1 to far beyond the caches, next to a copy
//! of the same bytes in and out (the memory baseline). Seeded inputs.
//!
//! `cargo bench --bench kernels` — criterion reports time per batch and samples/s;
//! divide to get ns/sample. `mimu bench` reports the same ratios in one table.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::status::{flag_batch, RawLimits};
use mimu::kernel::{Kernel, Lane, Method};
use mimu::simulate::ImuTruth;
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
                        let (g, a) =
                            compensate_f64(method, &coeffs, input.gyro_at(i), input.accel_at(i));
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

fn kernels(c: &mut Criterion) {
    bench_status_flags(c);
    bench_lane::<f32>(c, "f32");
    bench_lane::<f64>(c, "f64");
    bench_reference(c);
}

criterion_group!(benches, kernels);
criterion_main!(benches);
