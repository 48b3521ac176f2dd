//! Streaming estimator throughput: read and estimate a 10⁶-row turntable record held in
//! memory (so the disk is not measured), reported as rows per second. Also the parser
//! alone, to show where the time goes.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mimu::estimate::{calibrate_record, EstimateOptions};
use mimu::procedure::Procedure;
use mimu::record::RecordReader;
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::{write_record, TurntableConfig};
use std::hint::black_box;

/// 95 points × 5 repeats × 2106 samples = 1 000 350 rows.
fn record() -> (Vec<u8>, u64) {
    let mut proc = Procedure::paper();
    proc.samples_per_point = 2106;
    let bytes = write_record(
        &ImuTruth::default_unit(),
        &proc,
        &TurntableConfig::default(),
        42,
        Vec::new(),
        &[],
    )
    .expect("writing to memory cannot fail");
    (bytes, proc.rows() as u64)
}

fn bench(c: &mut Criterion) {
    let (bytes, rows) = record();
    let mut g = c.benchmark_group("calibrate_1e6_rows");
    g.throughput(Throughput::Elements(rows));
    g.sample_size(10);
    g.bench_function("read_and_estimate", |b| {
        b.iter(|| {
            let cal = calibrate_record(black_box(&bytes[..]), &EstimateOptions::default())
                .expect("the simulated record calibrates");
            black_box(cal.gyro.direct.k)
        })
    });
    g.bench_function("parse_only", |b| {
        b.iter(|| {
            let mut r = RecordReader::new(black_box(&bytes[..]));
            let mut sum = 0.0;
            while let Some(row) = r.next_row().expect("valid record") {
                sum += row.gyro_raw.x;
            }
            black_box(sum)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
