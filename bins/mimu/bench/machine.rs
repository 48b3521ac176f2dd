//! What the benchmark ran on: CPU model, the features the kernels care about, cores.

use mimu::host;
use serde::Serialize;

/// The machine, as reported next to every result.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// `model name` of /proc/cpuinfo (or "unknown").
    pub cpu_model: String,
    /// Logical CPUs the process may use.
    pub logical_cpus: usize,
    /// SIMD features detected at run time that the kernels can use.
    pub features: Vec<&'static str>,
    /// The kernel build chosen by runtime detection.
    pub kernel_isa: &'static str,
}

impl Machine {
    /// Read this machine.
    pub fn detect() -> Self {
        Self {
            cpu_model: host::cpu_model().unwrap_or_else(|| "unknown".into()),
            logical_cpus: host::logical_cpus(),
            features: host::cpu_features(),
            kernel_isa: mimu::kernel::Isa::detect().as_str(),
        }
    }
}
