//! What the benchmark ran on: CPU model, the features the kernels care about, cores.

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
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Self {
            cpu_model,
            logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            features: detected_features(),
            kernel_isa: crate::kernel::Isa::detect().as_str(),
        }
    }
}

fn detected_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut f = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! probe {
            ($($name:tt),*) => {$(
                if is_x86_feature_detected!($name) { f.push($name); }
            )*};
        }
        probe!("sse2", "sse4.2", "avx", "avx2", "fma", "avx512f");
    }
    f
}
