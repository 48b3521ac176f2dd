//! One PNG per sweep, after the paper's Figures 4–6: for each output axis (rows), the
//! error against the input before and after compensation (left) and, zoomed, after
//! the direct and after the traditional compensation (right). Text uses the font
//! compiled into the binary ([`crate::plot::ensure_font`]).

use super::{Sweep, VerifyError, VerifyPoint};
use nalgebra::Vector3;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

const RAW: RGBColor = RGBColor(127, 127, 127);
const DIRECT: RGBColor = RGBColor(31, 119, 180);
const TRADITIONAL: RGBColor = RGBColor(214, 39, 40);

type Pick = fn(&VerifyPoint) -> Vector3<f64>;

/// The axis range of `values` (finite ones), padded by 8 % (at least 1e-3 of the
/// largest magnitude); (−1, 1) when none is finite. Shared by every plot.
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-9);
    (lo - pad, hi + pad)
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    points: &[&VerifyPoint],
    axis: usize,
    series: &[(&str, RGBColor, Pick)],
) -> Result<(), String> {
    let xs = || points.iter().map(|p| p.input);
    let (x0, x1) = range(xs());
    let (y0, y1) = range(
        series
            .iter()
            .flat_map(|(_, _, f)| points.iter().map(move |p| f(p)[axis])),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 12))
        .y_label_formatter(&|v| {
            if v.abs() < (y1 - y0) * 1e-9 {
                "0".to_string()
            } else {
                format!("{v:.2e}")
            }
        })
        .draw()
        .map_err(|e| e.to_string())?;
    draw_sweeps(&mut chart, points, axis, series)?;
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// Each series of `series` over `points` (output `axis`) on `chart`: a line with
/// markers, labelled for the legend.
fn draw_sweeps<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    points: &[&VerifyPoint],
    axis: usize,
    series: &[(&str, RGBColor, Pick)],
) -> Result<(), String> {
    for &(label, color, pick) in series {
        // The direct line is drawn wider under the traditional one, so that the two
        // stay visible where they coincide.
        let width = if label.starts_with("direct") { 5 } else { 2 };
        let pts: Vec<(f64, f64)> = points.iter().map(|p| (p.input, pick(p)[axis])).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(width)))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(width))
            });
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn draw(s: &Sweep, path: &Path) -> Result<(), String> {
    let mut pts: Vec<&VerifyPoint> = s.points.iter().filter(|p| !p.saturated).collect();
    pts.sort_by(|a, b| a.input.total_cmp(&b.input));
    let saturated = s.points.len() - pts.len();
    let unit = s.unit();
    let root = BitMapBackend::new(path, (1400, 1050)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut title = format!("{}: output error of each axis, {}", s.name, s.input_label());
    if saturated > 0 {
        title.push_str(&format!(" ({saturated} saturated points left out)"));
    }
    let root = root
        .titled(&title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let panels = root.split_evenly((3, 2));
    let all: [(&str, RGBColor, Pick); 3] = [
        ("before compensation", RAW, |p| p.raw_error),
        ("direct K N + b", DIRECT, |p| p.direct_error),
        ("traditional S^-1 (N - c)", TRADITIONAL, |p| {
            p.traditional_error
        }),
    ];
    for axis in 0..3 {
        let a = ["x", "y", "z"][axis];
        let y_desc = format!("{a} error [{unit}]");
        panel(
            &panels[2 * axis],
            &format!("{a} output: before and after compensation"),
            &s.input_label(),
            &y_desc,
            &pts,
            axis,
            &all,
        )?;
        panel(
            &panels[2 * axis + 1],
            &format!("{a} output: after compensation (zoom)"),
            &s.input_label(),
            &y_desc,
            &pts,
            axis,
            &all[1..],
        )?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// Draw one sweep's figure to `path` (PNG). The image is drawn to a temporary file
/// beside it and renamed over `path` only when complete.
pub fn draw_sweep(s: &Sweep, path: &Path) -> Result<(), VerifyError> {
    crate::plot::ensure_font();
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plot.png".into());
    let tmp = path.with_file_name(format!(".{name}.tmp{}.png", std::process::id()));
    let result = draw(s, &tmp);
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|source| VerifyError::Io {
            path: path.to_path_buf(),
            source,
        }),
        Err(message) => {
            let _ = std::fs::remove_file(&tmp);
            Err(VerifyError::Plot {
                path: path.to_path_buf(),
                message,
            })
        }
    }
}

/// The residual against temperature (`thermal_gyro.png`, `thermal_accel.png` in `dir`):
/// the largest |error| over all sweeps after each compensation, single-temperature
/// calibration vs calibration over temperature, on a log axis.
pub fn draw_over_temperature(
    v: &super::thermal::ThermalVerification,
    dir: &Path,
) -> Result<Vec<std::path::PathBuf>, VerifyError> {
    use super::thermal::{SensorErrors, WorstErrors};
    use crate::plot::{line_chart, Axes, Series};
    type PickSensor = fn(&SensorErrors) -> WorstErrors;
    let mut written = Vec::new();
    let sensors: [(&str, &str, PickSensor); 2] =
        [("gyro", "deg/s", |s| s.gyro), ("accel", "g", |s| s.accel)];
    for (name, unit, pick) in sensors {
        let series = |label: &str, f: &dyn Fn(&super::thermal::TemperatureRow) -> f64| Series {
            label: label.to_string(),
            points: v.rows.iter().map(|r| (r.temp_c, f(r))).collect(),
            markers_only: false,
        };
        let all = [
            series("single-temperature, direct K N + b", &|r| {
                pick(&r.single).direct
            }),
            series("single-temperature, traditional", &|r| {
                pick(&r.single).traditional
            }),
            series("over temperature, direct K(T) N + b(T)", &|r| {
                pick(&r.thermal).direct
            }),
            series("over temperature, traditional S(T), c(T)", &|r| {
                pick(&r.thermal).traditional
            }),
        ];
        let axes = Axes {
            title: format!(
                "{name}: largest |error| after compensation (t_ref {:.1} °C)",
                v.calibration.t_ref_c
            ),
            x_label: "temperature [°C]".into(),
            y_label: format!("max |error| [{unit}]"),
            x_log: false,
            y_log: true,
        };
        let path = dir.join(format!("thermal_{name}.png"));
        line_chart(&path, &axes, &all).map_err(|e| VerifyError::Plot {
            path: path.clone(),
            message: e.message,
        })?;
        written.push(path);
    }
    Ok(written)
}
