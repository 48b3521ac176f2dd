//! The Allan deviation curves of one triad on a log-log chart (PNG), with the 1σ
//! interval of each point drawn as markers above and below it.

use super::NoiseReport;
use crate::plot::{line_chart, Axes, PlotError, Series};
use std::path::{Path, PathBuf};

/// Draw `noise_gyro.png` and `noise_accel.png` in `dir`; the paths written.
pub fn draw_noise(report: &NoiseReport, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let mut written = Vec::new();
    for (sensor, unit) in [("gyro", "rad/s"), ("accel", "m/s^2")] {
        let mut series = Vec::new();
        for c in report.channels.iter().filter(|c| c.sensor == sensor) {
            series.push(Series {
                label: format!("{} Allan deviation", c.name),
                points: c.curve.iter().map(|p| (p.tau_s, p.adev)).collect(),
                markers_only: false,
            });
        }
        for c in report.channels.iter().filter(|c| c.sensor == sensor) {
            series.push(Series {
                label: format!("{} 1-sigma interval", c.name),
                points: c
                    .curve
                    .iter()
                    .flat_map(|p| [(p.tau_s, p.adev_lo), (p.tau_s, p.adev_hi)])
                    .collect(),
                markers_only: true,
            });
        }
        let axes = Axes {
            title: format!(
                "{sensor}: overlapping Allan deviation ({} samples at {:.1} Hz)",
                report.samples, report.rate_hz
            ),
            x_label: "cluster time tau [s]".into(),
            y_label: format!("Allan deviation [{unit}]"),
            x_log: true,
            y_log: true,
        };
        let path = dir.join(format!("noise_{sensor}.png"));
        line_chart(&path, &axes, &series)?;
        written.push(path);
    }
    Ok(written)
}
