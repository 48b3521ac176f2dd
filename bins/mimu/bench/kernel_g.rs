//! The kernels with the gyro's g-sensitivity (`G`, `H`) next to the same kernels
//! without it and memcpy, at batch 1024 (in cache), side by side in one measurement:
//! what folding `G` into the direct map costs, and what the traditional methods pay
//! on top of it.

use super::inputs::raw_batch;
use super::kernel_cost::{measure_kernels, Cost, CostPlan, Subject};
use super::kernel_suite::IN_CACHE_BATCH;
use crate::progress::Progress;
use mimu::coeffs::{Coefficients, GSensitivity};
use mimu::kernel::{Kernel, Method};
use mimu::model::ModelError;
use mimu::simulate::ImuTruth;
use nalgebra::Matrix3;
use serde::Serialize;
use std::collections::BTreeMap;

/// Name of a method's row with g-sensitivity.
fn with_g_name(m: Method) -> &'static str {
    match m {
        Method::Direct => "direct+G",
        Method::InversePerSample => "inverse-per-sample+G",
        Method::InverseCached => "inverse-cached+G",
        Method::InverseTextbook => "inverse-textbook+G",
        Method::Relay => "relay",
    }
}

/// Results of the g-sensitivity rows.
#[derive(Debug, Clone, Serialize)]
pub struct GSuite {
    /// Samples per batch.
    pub batch: usize,
    /// The g-sensitivity of the measured unit, °/s per g (row-major).
    pub g_deg_s_per_g: [[f64; 3]; 3],
    /// memcpy, every method without and with G.
    pub costs: Vec<Cost>,
}

impl GSuite {
    /// Median ns/sample of `variant`.
    pub fn median(&self, variant: &str) -> Option<f64> {
        self.costs
            .iter()
            .find(|c| c.variant == variant)
            .map(|c| c.median_ns)
    }

    /// direct with G over direct without, each traditional method with G over direct
    /// with G, and each with G over memcpy.
    pub fn ratios(&self) -> BTreeMap<String, f64> {
        let k = |v: &str| self.median(v);
        let mut out = BTreeMap::new();
        for (name, a, b) in [
            ("g_direct_over_direct", k("direct+G"), k("direct")),
            (
                "g_inverse_per_sample_over_direct_g",
                k("inverse-per-sample+G"),
                k("direct+G"),
            ),
            (
                "g_inverse_cached_over_direct_g",
                k("inverse-cached+G"),
                k("direct+G"),
            ),
            (
                "g_inverse_per_sample_over_inverse_per_sample",
                k("inverse-per-sample+G"),
                k("inverse-per-sample"),
            ),
            ("g_direct_over_memcpy", k("direct+G"), k("memcpy")),
            (
                "g_inverse_per_sample_over_memcpy",
                k("inverse-per-sample+G"),
                k("memcpy"),
            ),
            (
                "g_inverse_cached_over_memcpy",
                k("inverse-cached+G"),
                k("memcpy"),
            ),
        ] {
            if let (Some(a), Some(b)) = (a, b) {
                if b > 0.0 {
                    out.insert(name.to_string(), a / b);
                }
            }
        }
        out
    }
}

/// The default unit with a g-sensitivity of a few hundredths of °/s per g (a MEMS
/// datasheet's figure), `H = −S_g G`.
pub fn coefficients_with_g() -> Result<(Coefficients, Coefficients), ModelError> {
    let plain = ImuTruth::default_unit().exact_coefficients()?;
    let g = Matrix3::new(0.05, -0.02, 0.01, 0.03, 0.08, -0.04, -0.01, 0.02, 0.1);
    let mut with = plain.clone();
    with.g_sensitivity = Some(GSensitivity {
        direct: g,
        traditional: -(plain.traditional.gyro.s * g),
        direct_sigma: None,
        traditional_sigma: None,
    });
    Ok((plain, with))
}

/// Measure the rows. `quick` cuts trials and samples.
pub fn run(quick: bool, progress: &Progress) -> Result<GSuite, ModelError> {
    let (plain, with) = coefficients_with_g()?;
    let plan = CostPlan {
        trials: if quick { 9 } else { 31 },
        samples_per_trial: if quick { 1 << 20 } else { 1 << 22 },
    };
    let mut kernels: Vec<(&'static str, Subject)> = vec![("memcpy", Subject::Memcpy)];
    for m in Method::ALL_COMPENSATING {
        kernels.push((m.as_str(), Subject::Kernel(Kernel::new(m, &plain)?)));
        kernels.push((with_g_name(m), Subject::Kernel(Kernel::new(m, &with)?)));
    }
    let input = raw_batch::<f32>(IN_CACHE_BATCH, 7);
    let costs = measure_kernels(&kernels, &input, plan);
    progress.stage(format_args!(
        "kernels with g-sensitivity at batch {IN_CACHE_BATCH}: {}",
        costs
            .iter()
            .map(|c| format!("{} {:.3} ns", c.variant, c.median_ns))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    let g = with.g_sensitivity.map(|g| g.direct).unwrap_or_default();
    Ok(GSuite {
        batch: IN_CACHE_BATCH,
        g_deg_s_per_g: std::array::from_fn(|r| std::array::from_fn(|c| g[(r, c)])),
        costs,
    })
}
