//! The benchmark's report: the JSON of docs/formats.md §5 (plus the details behind each
//! figure) and the table `mimu bench` prints.

use super::kernel_suite::{KernelSuite, IN_CACHE_BATCH, LARGE_BATCH};
use super::kernel_thermal::{ThermalSuite, INPUTS, QUANTA};
use super::machine::Machine;
use super::pipeline_suite::{ChainLatency, Throughput};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Everything `mimu bench` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Schema of this report.
    pub format: &'static str,
    /// `--quick` or full.
    pub quick: bool,
    /// The machine.
    pub machine: Machine,
    /// Placement of the three processes.
    pub pinning: String,
    /// ns/sample at batch 1024 (in cache): direct, inverse-per-sample, inverse-cached,
    /// memcpy (medians over trials).
    pub kernel_ns_per_sample: BTreeMap<String, f64>,
    /// ns/sample at a batch far beyond the caches: direct, memcpy.
    pub kernel_ns_per_sample_large: BTreeMap<String, f64>,
    /// Samples of the out-of-cache batch.
    pub large_batch_samples: usize,
    /// ns/sample at batch 1024 of the kernels of a unit with temperature terms, per
    /// temperature input (`fast`, `slow`, `sensor`; `kernel_sweep.thermal.speed` says
    /// what each is): memcpy, the constant direct kernel, thermal direct,
    /// inverse-per-sample and inverse-cached at each quantum.
    pub kernel_thermal_ns_per_sample: BTreeMap<String, BTreeMap<String, f64>>,
    /// Largest error against the exact f64 thermal model over a 20 → 60 °C warm-up
    /// ramp, per variant: `{ "gyro_rad_s", "accel_m_s2" }` (inverse-cached: the price
    /// of its quantum; "direct, temperature ignored": what the terms are worth).
    pub thermal_error_vs_reference: BTreeMap<String, BTreeMap<String, f64>>,
    /// End-to-end p50, ns: relay, direct (and the other methods).
    pub latency_ns_p50: BTreeMap<String, u64>,
    /// End-to-end p99, ns.
    pub latency_ns_p99: BTreeMap<String, u64>,
    /// Rate and batch of the latency comparison.
    pub latency_rate_hz: f64,
    /// Samples per message of the latency comparison.
    pub latency_batch: usize,
    /// `direct`: the highest rate that held a whole confirmation trial at batch 1024
    /// (`lost` samples lost; `confirmed` 1 if it held, 0 in a quick run or if none
    /// held).
    pub throughput_samples_per_s: BTreeMap<String, f64>,
    /// The ratios mimu claims (absolute times drift on a shared machine).
    pub ratios: BTreeMap<String, f64>,
    /// Every kernel measurement.
    pub kernel_sweep: KernelSuite,
    /// Every latency chain.
    pub latency: Vec<ChainLatency>,
    /// Every throughput search.
    pub throughput: Vec<Throughput>,
    /// Figures written.
    pub plots: Vec<String>,
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    }
}

impl BenchReport {
    /// Assemble the report from the measurements.
    pub fn new(
        quick: bool,
        pinning: String,
        kernels: KernelSuite,
        latency: Vec<ChainLatency>,
        latency_rate_hz: f64,
        latency_batch: usize,
        throughput: Vec<Throughput>,
    ) -> Self {
        let (in_cache, large) = kernel_costs(&kernels);
        let p50: BTreeMap<String, u64> = latency
            .iter()
            .map(|c| (c.chain.to_string(), c.latency_ns.p50))
            .collect();
        let p99: BTreeMap<String, u64> = latency
            .iter()
            .map(|c| (c.chain.to_string(), c.latency_ns.p99))
            .collect();
        let tp = throughput_figures(&throughput);
        let (kernel_thermal_ns_per_sample, thermal_error_vs_reference) =
            thermal_figures(&kernels.thermal);
        let ratios = all_ratios(&kernels, &p50);
        Self {
            format: "mimu-bench/1",
            quick,
            machine: Machine::detect(),
            pinning,
            kernel_ns_per_sample: in_cache,
            kernel_ns_per_sample_large: large,
            large_batch_samples: LARGE_BATCH,
            kernel_thermal_ns_per_sample,
            thermal_error_vs_reference,
            latency_ns_p50: p50,
            latency_ns_p99: p99,
            latency_rate_hz,
            latency_batch,
            throughput_samples_per_s: tp,
            ratios,
            kernel_sweep: kernels,
            latency,
            throughput,
            plots: Vec::new(),
        }
    }

    /// The table printed by `mimu bench`.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let m = &self.machine;
        let _ = writeln!(
            s,
            "machine: {} — {} logical CPUs — features {} — kernels built for {}",
            m.cpu_model,
            m.logical_cpus,
            m.features.join(" "),
            m.kernel_isa
        );
        let _ = writeln!(s, "pinning: {}", self.pinning);
        let _ = writeln!(
            s,
            "\nkernel cost, ns per sample (gyro + accel triad), median of trials"
        );
        let _ = writeln!(
            s,
            "{:<20} {:>12} {:>12} {:>14}",
            "variant",
            "batch 1",
            "batch 1024",
            format!("batch {} Mi", LARGE_BATCH >> 20)
        );
        let mut names: Vec<&str> = Vec::new();
        for c in &self.kernel_sweep.sweep {
            if !names.contains(&c.variant) {
                names.push(c.variant);
            }
        }
        for v in names {
            let cell = |b: usize| {
                self.kernel_sweep
                    .median(v, b)
                    .map_or("-".to_string(), |x| format!("{x:.3}"))
            };
            let _ = writeln!(
                s,
                "{:<20} {:>12} {:>12} {:>14}",
                v,
                cell(1),
                cell(IN_CACHE_BATCH),
                cell(LARGE_BATCH)
            );
        }
        thermal_table(&mut s, &self.kernel_sweep.thermal);
        g_table(&mut s, &self.kernel_sweep.g_sensitivity);
        self.latency_table(&mut s);
        self.throughput_table(&mut s);
        let _ = writeln!(s, "\nratios");
        for (k, v) in &self.ratios {
            let _ = writeln!(s, "  {k:<44} {v:>8.3}");
        }
        s
    }

    /// The chains' end-to-end latency, ns.
    fn latency_table(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\nend-to-end latency through three processes, {} Hz, batch {} (ns)",
            self.latency_rate_hz, self.latency_batch
        );
        let _ = writeln!(
            s,
            "{:<20} {:>9} {:>9} {:>9} {:>10} {:>11} {:>10} {:>6} {:>7}",
            "chain", "p50", "p99", "p99.9", "max", "kernel p50", "received", "lost", "monitor"
        );
        for c in &self.latency {
            let p = &c.latency_ns;
            let _ = writeln!(
                s,
                "{:<20} {:>9} {:>9} {:>9} {:>10} {:>11.2} {:>10} {:>6} {:>7}",
                c.chain,
                p.p50,
                p.p99,
                p.p999,
                p.max,
                c.kernel_ns_per_sample_p50,
                c.samples_received,
                c.samples_lost,
                c.monitor_wait
            );
        }
    }

    /// The highest rate held per batch, with its confirmation trials.
    fn throughput_table(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\nthroughput, direct: the highest rate that held a whole confirmation trial"
        );
        let _ = writeln!(
            s,
            "{:<8} {:>16} {:>6} {:>16}   confirmations (rate over length: lost)",
            "batch", "held samples/s", "lost", "search samples/s"
        );
        for t in &self.throughput {
            let held = match (t.confirmed, t.confirmations.is_empty()) {
                (true, _) => format!("{:.0}", t.sustained_hz),
                (false, true) => format!("{:.0}?", t.sustained_hz),
                (false, false) => "none held".to_string(),
            };
            let confirmations: Vec<String> = t
                .confirmations
                .iter()
                .map(|c| {
                    format!(
                        "{:.3e} over {:.0} s: {}",
                        c.achieved_hz,
                        c.published as f64 / c.achieved_hz.max(1.0),
                        c.lost
                    )
                })
                .collect();
            let confirmations = if confirmations.is_empty() {
                "- (--quick: unconfirmed, marked ?)".to_string()
            } else {
                confirmations.join("; ")
            };
            let _ = writeln!(
                s,
                "{:<8} {:>16} {:>6} {:>16.0}   {}",
                t.batch, held, t.lost, t.search_hz, confirmations
            );
        }
    }
}

/// The kernels' medians in cache (batch 1024) and out of cache, ns per sample.
fn kernel_costs(kernels: &KernelSuite) -> (BTreeMap<String, f64>, BTreeMap<String, f64>) {
    let k = |v: &str, b: usize| kernels.median(v, b);
    let mut in_cache = BTreeMap::new();
    for v in ["direct", "inverse-per-sample", "inverse-cached", "memcpy"] {
        if let Some(x) = k(v, IN_CACHE_BATCH) {
            in_cache.insert(v.to_string(), x);
        }
    }
    let mut large = BTreeMap::new();
    for v in ["direct", "memcpy"] {
        if let Some(x) = k(v, LARGE_BATCH) {
            large.insert(v.to_string(), x);
        }
    }
    (in_cache, large)
}

/// The throughput figures of batch 1024 (else the last batch measured).
fn throughput_figures(throughput: &[Throughput]) -> BTreeMap<String, f64> {
    let mut tp = BTreeMap::new();
    if let Some(t) = throughput
        .iter()
        .find(|t| t.batch == 1024)
        .or(throughput.last())
    {
        tp.insert("direct".to_string(), t.sustained_hz);
        tp.insert("lost".to_string(), t.lost as f64);
        tp.insert("confirmed".to_string(), f64::from(u8::from(t.confirmed)));
        tp.insert("batch".to_string(), t.batch as f64);
    }
    tp
}

/// Per temperature input, each thermal variant's cost (ns per sample); per variant,
/// its largest error against the f64 reference (rad/s, m/s²).
type ThermalFigures = (
    BTreeMap<String, BTreeMap<String, f64>>,
    BTreeMap<String, BTreeMap<String, f64>>,
);

fn thermal_figures(thermal: &ThermalSuite) -> ThermalFigures {
    let costs = INPUTS
        .iter()
        .filter_map(|i| {
            let s = thermal.speed.iter().find(|s| s.input.name == i.name)?;
            let costs = s
                .costs
                .iter()
                .map(|c| (c.variant.to_string(), c.median_ns))
                .collect();
            Some((i.name.to_string(), costs))
        })
        .collect();
    let errors = thermal
        .error
        .iter()
        .map(|e| {
            let v = BTreeMap::from([
                ("gyro_rad_s".to_string(), e.gyro_rad_s),
                ("accel_m_s2".to_string(), e.accel_m_s2),
            ]);
            (e.variant.to_string(), v)
        })
        .collect();
    (costs, errors)
}

/// Every ratio of the report: the thermal and g-sensitivity kernels', the kernels'
/// against each other and memcpy, the chains' p50 against the relay's.
fn all_ratios(kernels: &KernelSuite, p50: &BTreeMap<String, u64>) -> BTreeMap<String, f64> {
    let k = |v: &str, b: usize| kernels.median(v, b);
    let thermal = &kernels.thermal;
    let mut ratios = thermal_ratios(thermal);
    ratios.extend(thermal.reference_ratios());
    ratios.extend(kernels.g_sensitivity.ratios());
    let lat = |m: &str| p50.get(m).map(|&v| v as f64);
    let in_cache = |a: &str, b: &str| ratio(k(a, IN_CACHE_BATCH), k(b, IN_CACHE_BATCH));
    for (name, value) in [
        (
            "inverse_per_sample_over_direct",
            in_cache("inverse-per-sample", "direct"),
        ),
        (
            "inverse_cached_over_direct",
            in_cache("inverse-cached", "direct"),
        ),
        (
            "direct_avx2_over_direct",
            in_cache("direct (avx2+fma)", "direct"),
        ),
        ("direct_over_memcpy_in_cache", in_cache("direct", "memcpy")),
        (
            "direct_over_memcpy_out_of_cache",
            ratio(k("direct", LARGE_BATCH), k("memcpy", LARGE_BATCH)),
        ),
        (
            "pipeline_p50_direct_over_relay",
            ratio(lat("direct"), lat("relay")),
        ),
        (
            "pipeline_p50_inverse_per_sample_over_relay",
            ratio(lat("inverse-per-sample"), lat("relay")),
        ),
    ] {
        if let Some(v) = value {
            ratios.insert(name.to_string(), v);
        }
    }
    ratios
}

/// The thermal ratios per temperature input: thermal direct over memcpy and over the
/// constant direct kernel, inverse-per-sample and inverse-cached over thermal direct.
fn thermal_ratios(t: &ThermalSuite) -> BTreeMap<String, f64> {
    let mut ratios = BTreeMap::new();
    for input in INPUTS.iter().map(|i| i.name) {
        let k = |v: &str| t.median(v, input);
        let mut pairs = vec![
            (
                "thermal_direct_over_memcpy_in_cache",
                k("thermal direct"),
                k("memcpy"),
            ),
            (
                "thermal_direct_over_constant_direct",
                k("thermal direct"),
                k("direct (constant)"),
            ),
            (
                "thermal_inverse_per_sample_over_thermal_direct",
                k("thermal inverse-per-sample"),
                k("thermal direct"),
            ),
        ];
        let cached: Vec<(String, Option<f64>)> = QUANTA
            .iter()
            .map(|(q, name)| {
                (
                    format!("thermal_inverse_cached_q{q}_over_thermal_direct"),
                    k(name),
                )
            })
            .collect();
        for (name, value) in &cached {
            pairs.push((name.as_str(), *value, k("thermal direct")));
        }
        for (name, a, b) in pairs {
            if let Some(v) = ratio(a, b) {
                ratios.insert(format!("{name}_{input}"), v);
            }
        }
    }
    ratios
}

/// The thermal section of the printed table: ns/sample per input, and the error over
/// the warm-up ramp next to it.
fn thermal_table(s: &mut String, t: &ThermalSuite) {
    let _ = writeln!(
        s,
        "\nthermal unit (simulate::thermal_example), batch {}: ns per sample, median of trials; \
         max |error| vs the exact f64 model over a {:.0} -> {:.0} C ramp of {} samples",
        t.batch, t.error_ramp_c[0], t.error_ramp_c[1], t.error_ramp_samples
    );
    for i in INPUTS {
        let _ = writeln!(s, "  {:<7} {}", i.name, i.describes);
    }
    let _ = write!(s, "{:<28}", "variant");
    for i in INPUTS {
        let _ = write!(s, " {:>9}", i.name);
    }
    let _ = writeln!(
        s,
        " {:>13} {:>13} {:>9}",
        "gyro rad/s", "accel m/s2", "inverses"
    );
    let mut names: Vec<&str> = Vec::new();
    for c in t.speed.iter().flat_map(|s| &s.costs) {
        if !names.contains(&c.variant) {
            names.push(c.variant);
        }
    }
    for e in &t.error {
        if !names.contains(&e.variant) {
            names.push(e.variant);
        }
    }
    for v in names {
        let _ = write!(s, "{v:<28}");
        for i in INPUTS {
            let cell = t
                .median(v, i.name)
                .map_or("-".to_string(), |x| format!("{x:.3}"));
            let _ = write!(s, " {cell:>9}");
        }
        match t.error.iter().find(|e| e.variant == v) {
            Some(e) => {
                let _ = writeln!(
                    s,
                    " {:>13.3e} {:>13.3e} {:>9}",
                    e.gyro_rad_s, e.accel_m_s2, e.inverse_recomputations
                );
            }
            None => {
                let _ = writeln!(s, " {:>13} {:>13} {:>9}", "-", "-", "-");
            }
        }
    }
}

/// The g-sensitivity rows: each method without and with `G`, ns/sample.
fn g_table(s: &mut String, g: &super::kernel_g::GSuite) {
    let _ = writeln!(
        s,
        "\nkernels with gyro g-sensitivity, batch {} (ns/sample, median)",
        g.batch
    );
    let _ = writeln!(s, "{:<22} {:>10} {:>10}", "variant", "median", "min");
    for c in &g.costs {
        let _ = writeln!(
            s,
            "{:<22} {:>10.3} {:>10.3}",
            c.variant, c.median_ns, c.min_ns
        );
    }
}
