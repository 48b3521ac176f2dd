//! The charts of a run: every chain's end-to-end latency tail (the monitor's full
//! histograms, read back from its interval log) on one PNG, the relay baseline in
//! black; and each method's paired kernel cost against its error on a second one.

use super::{verdict, ChainSummary, RunOutcome};
use crate::plot::{point_chart, tail_chart, Axes, PlotError, Series};
use std::path::Path;

/// Deepest tail drawn: the fraction 10⁻⁴ of samples slower, p99.99.
pub const MIN_TAIL: f64 = 1e-4;

fn series(c: &ChainSummary, label: String) -> Series {
    Series {
        label,
        points: c
            .latency_tail(MIN_TAIL)
            .into_iter()
            .map(|(ns, above)| (ns as f64 / 1e3, above))
            .collect(),
        markers_only: false,
    }
}

/// Draw the run's latency tails as a PNG at `path` (900×600): x the latency in µs
/// (log), y the fraction of samples slower, labelled as percentiles (log, p0 at the
/// top down to p99.99).
pub fn latency_chart(path: &Path, outcome: &RunOutcome) -> Result<(), PlotError> {
    let mut lines: Vec<Series> = outcome
        .chains
        .iter()
        .map(|c| {
            let p = c.latency_ns();
            let label = format!(
                "{} (p50 {:.1} µs, p99 {:.1} µs)",
                c.config.method.as_str(),
                p.p50 as f64 / 1e3,
                p.p99 as f64 / 1e3
            );
            series(c, label)
        })
        .collect();
    // Black, the palette's fourth colour, for the relay after three methods.
    if let Some(b) = &outcome.baseline {
        let p = b.latency_ns();
        let label = format!(
            "relay baseline (p50 {:.1} µs, p99 {:.1} µs)",
            p.p50 as f64 / 1e3,
            p.p99 as f64 / 1e3
        );
        lines.push(series(b, label));
    }
    let (rate, batch) = outcome
        .chains
        .first()
        .or(outcome.baseline.as_ref())
        .map_or((0.0, 0), |c| (c.config.rate_hz, c.config.batch));
    tail_chart(
        path,
        &Axes {
            title: format!(
                "End-to-end latency, {rate} samples/s in {batch}-sample messages, {:.1} s per chain",
                outcome.stream_s
            ),
            x_label: "raw publish to corrected receipt (µs, log)".into(),
            y_label: "percentile (samples slower, log)".into(),
            x_log: true,
            y_log: true,
        },
        &lines,
    )
}

/// Draw each compensating method as a point of cost against accuracy, PNG at `path`:
/// x its paired kernel cost ÷ `direct`'s on the same messages (log; the three dots of
/// a method are the 95 % interval's ends and the median), y its largest gyro error
/// against the f64 reference, rad/s (log). Down and left is better; the frontier is
/// the methods nothing beats on both. Methods without a chain of their own (no
/// error measured) are left out.
pub fn cost_accuracy_chart(path: &Path, outcome: &RunOutcome) -> Result<(), PlotError> {
    let series: Vec<Series> = verdict::points(outcome)
        .into_iter()
        .filter_map(|p| {
            let r = p.vs_direct?;
            let (gyro, accel) = p.max_error?;
            // A zero error would vanish from a log axis; the f32 floor is far above.
            let y = gyro.max(1e-12);
            Some(Series {
                label: format!(
                    "{}: {} direct's cost, max err gyro {gyro:.1e} rad/s, accel {accel:.1e} m/s²",
                    p.method,
                    verdict::ratio_text(&r)
                ),
                points: vec![(r.lo, y), (r.median, y), (r.hi, y)],
                markers_only: true,
            })
        })
        .collect();
    point_chart(
        path,
        &Axes {
            title: "Kernel cost (paired, same messages) against accuracy".into(),
            x_label: "kernel time ÷ direct's on the same message (median, 95 % interval; log)"
                .into(),
            y_label: "max |error| vs f64 reference, gyro rad/s (log)".into(),
            x_log: true,
            y_log: true,
        },
        &series,
    )
}
