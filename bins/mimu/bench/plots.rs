//! The benchmark's figures: kernel ns/sample against batch size (with the memcpy line),
//! and the latency CDFs of every chain on one chart.

use super::kernel_suite::KernelSuite;
use mimu::plot::{line_chart, Axes, PlotError, Series};
use std::path::Path;

/// Kernel cost per sample against batch size, one line per variant.
pub fn kernel_sweep(path: &Path, suite: &KernelSuite) -> Result<(), PlotError> {
    let mut names: Vec<&str> = Vec::new();
    for c in &suite.sweep {
        if !names.contains(&c.variant) {
            names.push(c.variant);
        }
    }
    let series: Vec<Series> = names
        .iter()
        .map(|name| Series {
            label: (*name).to_string(),
            points: suite
                .sweep
                .iter()
                .filter(|c| c.variant == *name)
                .map(|c| (c.batch as f64, c.median_ns))
                .collect(),
            markers_only: false,
        })
        .collect();
    line_chart(
        path,
        &Axes {
            title: "Compensation kernel cost (median of trials)".into(),
            x_label: "batch size (samples)".into(),
            y_label: "ns per sample (gyro + accel triad)".into(),
            x_log: true,
            y_log: true,
        },
        &series,
    )
}

/// Latency CDFs: for each chain, (latency ns, fraction of samples at or below it).
pub fn latency_cdfs(
    path: &Path,
    title: &str,
    cdfs: &[(String, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    let series: Vec<Series> = cdfs
        .iter()
        .map(|(label, points)| Series {
            label: label.clone(),
            points: points.iter().map(|&(ns, q)| (ns / 1000.0, q)).collect(),
            markers_only: false,
        })
        .collect();
    line_chart(
        path,
        &Axes {
            title: title.into(),
            x_label: "end-to-end latency, raw publish to corrected receipt (µs)".into(),
            y_label: "fraction of samples".into(),
            x_log: true,
            y_log: false,
        },
        &series,
    )
}
