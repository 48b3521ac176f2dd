//! The thermal half of `mimu bench`'s kernels: the cost per sample of every method on
//! a unit with temperature terms (`mimu::simulate::thermal_example`) at batch 1024, next
//! to memcpy, the constant direct kernel and the textbook traditional model (scalar
//! f64, nalgebra's inverse per sample: a reference, not a kernel of the product)
//! measured in the same trials, on four temperature inputs; and each variant's largest
//! error against the exact f64 model over a warm-up ramp — for `inverse-cached` the
//! price of its quantum.

use super::inputs::{raw_batch, SoaBatch};
use super::kernel_cost::{measure_kernels, Cost, CostPlan, Subject};
use super::kernel_suite::IN_CACHE_BATCH;
use crate::progress::Progress;
use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::thermal::TextbookInverse;
use mimu::kernel::{Kernel, Method, TriadsIn, TriadsOut};
use mimu::model::ModelError;
use mimu::simulate::thermal_example;
use mimu::simulate::ImuTruth;
use serde::Serialize;
use std::collections::BTreeMap;

/// Name of the textbook reference row.
pub const TEXTBOOK: &str = "textbook inverse (f64 scalar)";

/// Quanta of `inverse-cached`, °C, with the variant names that carry them.
pub const QUANTA: [(f64, &str); 3] = [
    (0.01, "inverse-cached q=0.01"),
    (0.1, "inverse-cached q=0.1"),
    (1.0, "inverse-cached q=1"),
];

/// A temperature input of the speed comparison.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TempInput {
    /// Name in reports.
    pub name: &'static str,
    /// First sample's temperature, °C.
    pub from_c: f64,
    /// Last sample's temperature, °C.
    pub to_c: f64,
    /// Resolution of the reading, °C (0: none).
    pub resolution_c: f64,
    /// What it stands for.
    pub describes: &'static str,
}

/// The temperature inputs, each across one batch of 1024 samples. `fast` and `slow`
/// give every sample a new temperature (`direct` evaluates `K(T)`, `b(T)` per
/// sample); `sensor` and `steady` are read in the unit's steps of 1/128 °C, as a
/// sensor's register gives them (`direct` evaluates once per run of equal readings).
pub const INPUTS: [TempInput; 4] = [
    TempInput {
        name: "fast",
        from_c: 20.0,
        to_c: 60.0,
        resolution_c: 0.0,
        describes: "20 -> 60 C across the batch, unquantised: every sample a new \
                    temperature (worst case; direct per sample)",
    },
    TempInput {
        name: "slow",
        from_c: 40.0,
        to_c: 40.068,
        resolution_c: 0.0,
        describes: "0.068 C across the batch (40 C in 10 min at 1 kHz), unquantised: \
                    every sample a new temperature (direct per sample)",
    },
    TempInput {
        name: "sensor",
        from_c: 40.0,
        to_c: 40.068,
        resolution_c: 1.0 / 128.0,
        describes: "the slow ramp read at 1/128 C: 9 readings, runs of ~120 samples \
                    (1 kHz warm-up; direct per run)",
    },
    TempInput {
        name: "steady",
        from_c: 40.0,
        to_c: 40.0078,
        resolution_c: 1.0 / 128.0,
        describes: "one 1/128 C step mid-batch: 2 readings (the same warm-up at 1 MHz, \
                    where a reading lasts ~115000 samples; direct per run)",
    },
];

/// The warm-up ramp of the error measurement, °C, over this many samples.
const ERROR_RAMP_C: [f64; 2] = [20.0, 60.0];

/// One variant's largest error against the exact f64 model over the warm-up ramp.
#[derive(Debug, Clone, Serialize)]
pub struct ThermalError {
    /// Variant name.
    pub variant: &'static str,
    /// `inverse-cached`'s quantum, °C.
    pub quantum_c: Option<f64>,
    /// Largest |error| of an angular rate axis, rad/s.
    pub gyro_rad_s: f64,
    /// Largest |error| of a specific force axis, m/s².
    pub accel_m_s2: f64,
    /// Inverses computed over the ramp (`inverse-cached`).
    pub inverse_recomputations: u64,
}

/// Costs on one temperature input.
#[derive(Debug, Clone, Serialize)]
pub struct ThermalCosts {
    /// The input.
    pub input: TempInput,
    /// Every variant, side by side.
    pub costs: Vec<Cost>,
}

/// Results of the thermal half.
#[derive(Debug, Clone, Serialize)]
pub struct ThermalSuite {
    /// Samples per batch of the speed comparison.
    pub batch: usize,
    /// The warm-up ramp of the error table: first and last °C.
    pub error_ramp_c: [f64; 2],
    /// Samples of the warm-up ramp (compensated in batches of 1024).
    pub error_ramp_samples: usize,
    /// Costs per temperature input.
    pub speed: Vec<ThermalCosts>,
    /// Errors against the exact model over the warm-up ramp.
    pub error: Vec<ThermalError>,
}

impl ThermalSuite {
    /// The ratios of the reference rows, per input (suffix `_{input}`): the textbook
    /// inverse over thermal direct and over mimu's thermal inverse-per-sample.
    pub fn reference_ratios(&self) -> BTreeMap<String, f64> {
        let mut ratios = BTreeMap::new();
        for input in INPUTS.iter().map(|i| i.name) {
            let k = |v: &str| self.median(v, input);
            for (name, a, b) in [
                (
                    "textbook_inverse_over_thermal_direct",
                    k(TEXTBOOK),
                    k("thermal direct"),
                ),
                (
                    "textbook_inverse_over_thermal_inverse_per_sample",
                    k(TEXTBOOK),
                    k("thermal inverse-per-sample"),
                ),
            ] {
                if let (Some(a), Some(b)) = (a, b) {
                    if b > 0.0 {
                        ratios.insert(format!("{name}_{input}"), a / b);
                    }
                }
            }
        }
        ratios
    }

    /// Median ns/sample of `variant` on input `input`.
    pub fn median(&self, variant: &str, input: &str) -> Option<f64> {
        self.speed
            .iter()
            .find(|s| s.input.name == input)?
            .costs
            .iter()
            .find(|c| c.variant == variant)
            .map(|c| c.median_ns)
    }
}

/// The thermal kernels: `(name, method, quantum)`.
fn thermal_variants() -> Vec<(&'static str, Method, Option<f64>)> {
    let mut v = vec![
        ("thermal direct", Method::Direct, None),
        ("thermal inverse-per-sample", Method::InversePerSample, None),
    ];
    v.extend(
        QUANTA
            .iter()
            .map(|&(q, name)| (name, Method::InverseCached, Some(q))),
    );
    v
}

fn thermal_kernel(
    coeffs: &Coefficients,
    method: Method,
    quantum_c: Option<f64>,
) -> Result<Kernel<f32>, ModelError> {
    let k = Kernel::<f32>::new(method, coeffs)?;
    // The quanta are constants above, finite and positive.
    Ok(match quantum_c {
        Some(q) => k.with_temp_quantum_c(q).unwrap_or_else(|_| unreachable!()),
        None => k,
    })
}

/// `kernel` run over `ramp` in batches of 1024 (with or without its temperatures).
fn run_over_ramp(kernel: &Subject, ramp: &SoaBatch<f32>, temperature: bool) -> SoaBatch<f32> {
    let n = ramp.len();
    let mut out = SoaBatch::<f32>::zeroed(n);
    let full = ramp.as_in();
    {
        let TriadsOut {
            gyro: [g0, g1, g2],
            accel: [a0, a1, a2],
        } = out.as_out();
        for start in (0..n).step_by(IN_CACHE_BATCH) {
            let r = start..(start + IN_CACHE_BATCH).min(n);
            let input = TriadsIn {
                gyro: full.gyro.map(|s| &s[r.clone()]),
                accel: full.accel.map(|s| &s[r.clone()]),
                temp_c: if temperature {
                    &full.temp_c[r.clone()]
                } else {
                    &[]
                },
            };
            let mut output = TriadsOut {
                gyro: [&mut g0[r.clone()], &mut g1[r.clone()], &mut g2[r.clone()]],
                accel: [&mut a0[r.clone()], &mut a1[r.clone()], &mut a2[r.clone()]],
            };
            match kernel {
                Subject::Kernel(k) => k.run(&input, &mut output),
                Subject::Textbook(t) => t.run(&input, &mut output),
                Subject::Memcpy => {}
            }
        }
    }
    out
}

/// Largest errors of `kernel` over `ramp` (in batches of 1024) against the f64 model
/// of `method` at each sample's temperature (`temperature: false` runs the kernel
/// without the temperatures, as a compensator without a temperature input would).
fn ramp_error(
    coeffs: &Coefficients,
    method: Method,
    kernel: &Subject,
    ramp: &SoaBatch<f32>,
    temperature: bool,
) -> (f64, f64) {
    let n = ramp.len();
    let out = run_over_ramp(kernel, ramp, temperature);
    let (mut eg, mut ea) = (0.0f64, 0.0f64);
    for i in 0..n {
        let (rg, ra) = compensate_f64(
            method,
            coeffs,
            ramp.gyro_at(i),
            ramp.accel_at(i),
            ramp.temp_at(i),
        );
        let (og, oa) = (out.gyro_at(i), out.accel_at(i));
        for k in 0..3 {
            // NaN would be an unbounded error.
            let (dg, da) = ((og[k] - rg[k]).abs(), (oa[k] - ra[k]).abs());
            eg = if dg.is_nan() {
                f64::INFINITY
            } else {
                eg.max(dg)
            };
            ea = if da.is_nan() {
                f64::INFINITY
            } else {
                ea.max(da)
            };
        }
    }
    (eg, ea)
}

/// The cost of every thermal variant (and memcpy, the constant direct kernel, the
/// textbook inverse) on each temperature input.
fn speeds(
    thermal: &Coefficients,
    constant: &Coefficients,
    plan: CostPlan,
    progress: &Progress,
) -> Result<Vec<ThermalCosts>, ModelError> {
    let mut speed = Vec::new();
    for input in INPUTS {
        let batch = raw_batch::<f32>(IN_CACHE_BATCH, 7).with_temp_ramp(
            input.from_c,
            input.to_c,
            input.resolution_c,
        );
        let mut kernels: Vec<(&'static str, Subject)> = vec![
            ("memcpy", Subject::Memcpy),
            (
                "direct (constant)",
                Subject::Kernel(Kernel::new(Method::Direct, constant)?),
            ),
        ];
        for (name, method, q) in thermal_variants() {
            kernels.push((name, Subject::Kernel(thermal_kernel(thermal, method, q)?)));
        }
        kernels.push((TEXTBOOK, Subject::Textbook(TextbookInverse::new(thermal)?)));
        let costs = measure_kernels(&kernels, &batch, plan);
        progress.stage(format_args!(
            "thermal kernels, {} input: {}",
            input.name,
            costs
                .iter()
                .map(|c| format!("{} {:.3} ns", c.variant, c.median_ns))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        speed.push(ThermalCosts { input, costs });
    }

    Ok(speed)
}

/// The largest error of every thermal variant over a ramp of `samples` across
/// [`ERROR_RAMP_C`], against the f64 model (and of the direct kernel ignoring the
/// temperature).
fn errors(
    thermal: &Coefficients,
    samples: usize,
    progress: &Progress,
) -> Result<Vec<ThermalError>, ModelError> {
    let ramp = raw_batch::<f32>(samples, 11).with_temp_ramp(ERROR_RAMP_C[0], ERROR_RAMP_C[1], 0.0);
    let mut error = Vec::new();
    for (name, method, q) in thermal_variants() {
        let k = Subject::Kernel(thermal_kernel(thermal, method, q)?);
        let (gyro_rad_s, accel_m_s2) = ramp_error(thermal, method, &k, &ramp, true);
        let inverse_recomputations = match &k {
            Subject::Kernel(k) => k.inverse_recomputations(),
            _ => 0,
        };
        error.push(ThermalError {
            variant: name,
            quantum_c: q,
            gyro_rad_s,
            accel_m_s2,
            inverse_recomputations,
        });
    }
    let textbook = Subject::Textbook(TextbookInverse::new(thermal)?);
    let (gyro_rad_s, accel_m_s2) =
        ramp_error(thermal, Method::InversePerSample, &textbook, &ramp, true);
    error.push(ThermalError {
        variant: TEXTBOOK,
        quantum_c: None,
        gyro_rad_s,
        accel_m_s2,
        inverse_recomputations: 0,
    });
    // What the temperature terms are worth: the same unit compensated at its reference
    // temperature whatever the temperature is.
    let k = Subject::Kernel(thermal_kernel(thermal, Method::Direct, None)?);
    let (gyro_rad_s, accel_m_s2) = ramp_error(thermal, Method::Direct, &k, &ramp, false);
    error.push(ThermalError {
        variant: "direct, temperature ignored",
        quantum_c: None,
        gyro_rad_s,
        accel_m_s2,
        inverse_recomputations: 0,
    });
    progress.stage(format_args!(
        "thermal errors over {:.0} -> {:.0} C: {}",
        ERROR_RAMP_C[0],
        ERROR_RAMP_C[1],
        error
            .iter()
            .map(|e| format!(
                "{} {:.2e} rad/s {:.2e} m/s2",
                e.variant, e.gyro_rad_s, e.accel_m_s2
            ))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    Ok(error)
}

/// Measure the thermal kernels. `quick` cuts trials, samples and the ramp.
pub fn run(quick: bool, progress: &Progress) -> Result<ThermalSuite, ModelError> {
    let thermal = thermal_example()?;
    let constant = ImuTruth::default_unit().exact_coefficients()?;
    let plan = CostPlan {
        trials: if quick { 7 } else { 21 },
        samples_per_trial: if quick { 1 << 17 } else { 1 << 19 },
    };
    let speed = speeds(&thermal, &constant, plan, progress)?;
    let samples = if quick { 1 << 16 } else { 1 << 19 };
    let error = errors(&thermal, samples, progress)?;
    Ok(ThermalSuite {
        batch: IN_CACHE_BATCH,
        error_ramp_c: ERROR_RAMP_C,
        error_ramp_samples: samples,
        speed,
        error,
    })
}
