//! Kernel cost per sample, measured side by side: every variant runs once per trial in
//! a rotating order, so drift on a shared machine hits all of them alike; the median
//! over trials is reported.

use super::inputs::{raw_batch, SoaBatch};
use mimu::coeffs::Coefficients;
use mimu::kernel::thermal::TextbookInverse;
use mimu::kernel::{Isa, Kernel, Method};
use mimu::model::ModelError;
use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

/// What one variant does per batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// A compensation kernel (f32 SoA, runtime-dispatched).
    Kernel(Method),
    /// The direct kernel built for AVX2 + FMA, next to the dispatched one when the CPU
    /// has a wider build (what the wider vectors buy).
    DirectAvx2,
    /// Copy the same bytes in and out: the memory baseline.
    Memcpy,
}

impl Variant {
    /// Name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Kernel(m) => m.as_str(),
            Variant::DirectAvx2 => "direct (avx2+fma)",
            Variant::Memcpy => "memcpy",
        }
    }
}

/// Median and spread of one variant's cost at one batch size.
#[derive(Debug, Clone, Serialize)]
pub struct Cost {
    /// Variant name.
    pub variant: &'static str,
    /// Samples per batch.
    pub batch: usize,
    /// Median over trials, ns per sample.
    pub median_ns: f64,
    /// Fastest trial, ns per sample.
    pub min_ns: f64,
    /// Slowest trial, ns per sample.
    pub max_ns: f64,
    /// Trials run.
    pub trials: usize,
}

/// How long to measure.
#[derive(Debug, Clone, Copy)]
pub struct CostPlan {
    /// Trials per batch size.
    pub trials: usize,
    /// Samples processed per variant per trial (at least one whole batch).
    pub samples_per_trial: usize,
}

/// What a measured row runs per batch.
// A handful per table, built once: the size difference between variants costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Subject {
    /// Copy the same bytes in and out (the memory baseline).
    Memcpy,
    /// A compensation kernel of the product.
    Kernel(Kernel<f32>),
    /// The textbook traditional model, scalar f64 per sample (a reference, not a
    /// kernel of the product).
    Textbook(TextbookInverse),
}

/// Measure every variant at `batch` samples (f32 lanes), side by side.
pub fn measure(
    coeffs: &Coefficients,
    variants: &[Variant],
    batch: usize,
    plan: CostPlan,
) -> Result<Vec<Cost>, ModelError> {
    let input: SoaBatch<f32> = raw_batch(batch, 7);
    let kernels = variants
        .iter()
        .map(|v| {
            let k = match v {
                Variant::Kernel(m) => Subject::Kernel(Kernel::<f32>::new(*m, coeffs)?),
                Variant::DirectAvx2 => Subject::Kernel(Kernel::<f32>::with_isa(
                    Method::Direct,
                    coeffs,
                    Isa::Avx2Fma,
                )?),
                Variant::Memcpy => Subject::Memcpy,
            };
            Ok((v.name(), k))
        })
        .collect::<Result<Vec<_>, ModelError>>()?;
    Ok(measure_kernels(&kernels, &input, plan))
}

/// Measure named subjects on `input`, side by side.
pub fn measure_kernels(
    kernels: &[(&'static str, Subject)],
    input: &SoaBatch<f32>,
    plan: CostPlan,
) -> Vec<Cost> {
    let batch = input.len();
    let mut output = SoaBatch::<f32>::zeroed(batch);
    let reps = (plan.samples_per_trial / batch.max(1)).max(1);
    let mut ns: Vec<Vec<f64>> = vec![Vec::with_capacity(plan.trials); kernels.len()];
    let run_once = |k: &Subject, output: &mut SoaBatch<f32>| match k {
        Subject::Kernel(k) => k.run(&black_box(input).as_in(), &mut output.as_out()),
        Subject::Textbook(t) => t.run(&black_box(input).as_in(), &mut output.as_out()),
        Subject::Memcpy => output.copy_from(black_box(input)),
    };
    // Warm caches, page in the output, settle the clock.
    for (_, k) in kernels {
        run_once(k, &mut output);
    }
    for trial in 0..plan.trials {
        for j in 0..kernels.len() {
            let v = (j + trial) % kernels.len();
            let start = Instant::now();
            for _ in 0..reps {
                run_once(&kernels[v].1, &mut output);
                black_box(&mut output);
            }
            let elapsed = start.elapsed().as_nanos() as f64;
            ns[v].push(elapsed / (reps * batch) as f64);
        }
    }
    kernels
        .iter()
        .zip(ns)
        .map(|((name, _), mut t)| {
            t.sort_by(f64::total_cmp);
            Cost {
                variant: name,
                batch,
                median_ns: t[t.len() / 2],
                min_ns: t[0],
                max_ns: t[t.len() - 1],
                trials: t.len(),
            }
        })
        .collect()
}
