//! The run report: the JSON of contracts.md §4 (`mimu run --report PATH`) and the
//! side-by-side table `mimu run` prints. Formatting only; nothing here prints.

use super::run::{ChainSummary, RunOutcome};
use serde_json::{json, Map, Value};
use std::fmt::Write;

/// The JSON of one chain: the keys of contracts.md §4 and further detail.
pub fn chain_json(c: &ChainSummary) -> Value {
    let lat = c.latency_ns();
    let (k50, k99, kmax) = c.kernel_ns_per_sample();
    let m = &c.monitor;
    let stage = |tag: &str| {
        let p = c.percentiles(tag);
        json!({ "p50": p.p50, "p99": p.p99, "p999": p.p999, "max": p.max })
    };
    json!({
        "samples_published": c.samples_published(),
        "samples_received": c.samples_received(),
        "samples_lost": c.samples_lost(),
        "kernel_ns_per_sample": { "p50": k50, "p99": k99, "max": kmax },
        "latency_ns": { "p50": lat.p50, "p99": lat.p99, "p999": lat.p999, "max": lat.max },
        "max_abs_error_vs_reference": {
            "gyro_rad_s": m.max_abs_error_vs_reference.gyro_rad_s,
            "accel_m_s2": m.max_abs_error_vs_reference.accel_m_s2,
        },
        "max_error_f32_eps": m.max_error_f32_eps,
        "verified_samples": m.verified_samples,
        "mismatched_samples": m.mismatched_samples,
        "unverified_samples": m.unverified_samples,
        "gaps": m.gaps,
        "undelivered_messages": {
            "raw": c.publisher.undelivered_messages,
            "corrected": c.compensator.undelivered_messages,
        },
        "flagged_samples": c.compensator.flagged_samples,
        "stages_ns": {
            "publish_to_compensator": stage("publish_to_compensator_ns"),
            "in_compensator": stage("compensator_ns"),
            "compensator_to_monitor": stage("compensator_to_monitor_ns"),
        },
        "timer_overhead_ns": c.compensator.timer_overhead_ns,
        "timer": c.compensator.timer_source,
        "isa": c.compensator.isa,
        "rate_hz": c.config.rate_hz,
        "batch": c.config.batch,
        "pacing": c.publisher.pacing,
        "late_batches": c.publisher.late_batches,
        "cores": {
            "publisher": c.config.cores.publisher,
            "compensator": c.config.cores.compensator,
            "monitor": c.config.cores.monitor,
        },
        "wait": {
            "compensator": c.compensator.wait,
            "monitor": c.monitor_wait.as_str(),
        },
        "interrupted": c.interrupted,
        "leftover_shm_files": c.leftover_files,
        "wall_s": c.wall_s,
    })
}

/// The report of a run (contracts.md §4).
pub fn run_json(outcome: &RunOutcome, duration_s: f64) -> Value {
    let mut methods = Map::new();
    for c in &outcome.chains {
        methods.insert(c.config.method.as_str().to_string(), chain_json(c));
    }
    let first = outcome.chains.first();
    json!({
        "methods": methods,
        "duration_s": duration_s,
        "stream_s_per_method": outcome.stream_s,
        "wall_s": outcome.wall_s,
        "coefficients": outcome.coeffs_origin,
        "rate_hz": first.map(|c| c.config.rate_hz),
        "batch": first.map(|c| c.config.batch),
        "isa": first.map(|c| c.compensator.isa.clone()),
        "cpus": super::clock::core_count(),
    })
}

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1e3)
}

/// The side-by-side table of a run: one column per method.
pub fn run_table(outcome: &RunOutcome) -> String {
    let chains = &outcome.chains;
    let mut rows: Vec<(String, Vec<String>)> = Vec::new();
    let mut row = |name: &str, f: &dyn Fn(&ChainSummary) -> String| {
        rows.push((name.to_string(), chains.iter().map(f).collect()));
    };
    row("kernel ns/sample p50", &|c| {
        format!("{:.2}", c.kernel_ns_per_sample().0)
    });
    row("kernel ns/sample p99", &|c| {
        format!("{:.2}", c.kernel_ns_per_sample().1)
    });
    row("latency p50 µs", &|c| us(c.latency_ns().p50));
    row("latency p99 µs", &|c| us(c.latency_ns().p99));
    row("latency p99.9 µs", &|c| us(c.latency_ns().p999));
    row("latency max µs", &|c| us(c.latency_ns().max));
    row("published", &|c| c.samples_published().to_string());
    row("received", &|c| c.samples_received().to_string());
    row("lost", &|c| c.samples_lost().to_string());
    row("max |err| gyro rad/s", &|c| {
        format!("{:.2e}", c.monitor.max_abs_error_vs_reference.gyro_rad_s)
    });
    row("max |err| accel m/s²", &|c| {
        format!("{:.2e}", c.monitor.max_abs_error_vs_reference.accel_m_s2)
    });
    row("max err / f32 ε·|terms|", &|c| {
        format!("{:.1}", c.monitor.max_error_f32_eps)
    });
    let name_w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    let heads: Vec<&str> = chains.iter().map(|c| c.config.method.as_str()).collect();
    let col_w: Vec<usize> = (0..chains.len())
        .map(|i| {
            rows.iter()
                .map(|r| r.1[i].chars().count())
                .chain([heads[i].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let _ = write!(out, "{:name_w$}", "");
    for (h, w) in heads.iter().zip(&col_w) {
        let _ = write!(out, "  {h:>w$}");
    }
    out.push('\n');
    for (name, cells) in &rows {
        let pad = name_w - name.chars().count();
        let _ = write!(out, "{name}{:pad$}", "");
        for (cell, w) in cells.iter().zip(&col_w) {
            let _ = write!(out, "  {cell:>w$}");
        }
        out.push('\n');
    }
    if let Some(c) = chains.first() {
        let _ = writeln!(
            out,
            "{} Hz, batch {}, {:.1} s per method; kernel {} timed by {} (overhead {} ns subtracted); \
             cores: publisher {}, compensator {}, monitor {}; wait: compensator {}, monitor {}; \
             coefficients: {}",
            c.config.rate_hz,
            c.config.batch,
            outcome.stream_s,
            c.compensator.isa,
            c.compensator.timer_source,
            c.compensator.timer_overhead_ns,
            core_name(c.config.cores.publisher),
            core_name(c.config.cores.compensator),
            core_name(c.config.cores.monitor),
            c.compensator.wait,
            c.monitor_wait,
            outcome.coeffs_origin,
        );
    }
    out
}

fn core_name(c: Option<usize>) -> String {
    c.map(|c| c.to_string()).unwrap_or_else(|| "any".into())
}
