//! Shared plotting support: the font compiled into the binary (a fresh machine may have
//! no fonts at all) and a simple multi-series line chart written as PNG.

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;
use thiserror::Error;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// A plot could not be drawn or written.
#[derive(Debug, Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    /// The PNG being written.
    pub path: String,
    /// What the plotting backend reported.
    pub message: String,
}

impl PlotError {
    fn new(path: &Path, e: impl std::fmt::Display) -> Self {
        Self {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

/// Register the embedded DejaVu Sans as plotters' "sans-serif" (once per process).
pub fn ensure_font() {
    REGISTER.call_once(|| {
        // The font is compiled in and known to be valid; a failure would only mean
        // text is missing from the plots, which `line_chart` reports when drawing.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One line of a chart.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y); on a log axis non-positive values are skipped.
    pub points: Vec<(f64, f64)>,
    /// Draw dashed-looking (points only) instead of a line.
    pub markers_only: bool,
}

/// Axes of a chart.
pub struct Axes {
    /// Title over the plot.
    pub title: String,
    /// x-axis description, with unit.
    pub x_label: String,
    /// y-axis description, with unit.
    pub y_label: String,
    /// Logarithmic x axis.
    pub x_log: bool,
    /// Logarithmic y axis.
    pub y_log: bool,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(0, 0, 0),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

fn range_of(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1.0, 10.0);
    }
    if log {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-12);
        (lo - pad, hi + pad)
    }
}

/// Draw `series` on one chart and write it as a PNG at `path` (900×600).
pub fn line_chart(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), PlotError> {
    chart(
        path,
        axes,
        series,
        (None, None),
        SeriesLabelPosition::MiddleRight,
    )
}

/// Tick labels of the x and y axes (`None`: plotters' own).
type Formats<'a> = (
    Option<&'a dyn Fn(&f64) -> String>,
    Option<&'a dyn Fn(&f64) -> String>,
);

/// A chart of points on log–log axes labelled briefly (`3`, `20`; `4e-5`), the legend
/// at the upper right (where a cost-against-error chart has nothing: expensive and
/// inaccurate), PNG at `path` like [`line_chart`].
pub fn point_chart(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), PlotError> {
    chart(
        path,
        axes,
        series,
        (Some(&short_label), Some(&scientific_label)),
        SeriesLabelPosition::UpperRight,
    )
}

/// A tick value with at most three significant digits and no trailing zeros
/// (`2`, `0.5`, `35`).
fn short_label(v: &f64) -> String {
    let text = format!("{:.3}", v);
    let text = text.trim_end_matches('0').trim_end_matches('.');
    match v.abs() >= 1000.0 {
        true => format!("{v:.0e}"),
        false => text.to_string(),
    }
}

/// A tick value in one-digit scientific notation (`4e-5`; 3.9999996e-5 is `4e-5`).
fn scientific_label(v: &f64) -> String {
    format!("{v:.0e}")
}

/// A tail chart: as [`line_chart`], with each y value a fraction of samples above x
/// and labelled as the percentile it marks (0.01 → `p99`, 10⁻⁴ → `p99.99`); meant for
/// a logarithmic y axis, where the tail spreads out downwards.
pub fn tail_chart(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), PlotError> {
    // A tail falls from p0 at its smallest latency to the right: nothing is ever
    // below and left of it, where the legend goes.
    chart(
        path,
        axes,
        series,
        (None, Some(&percentile_label)),
        SeriesLabelPosition::LowerLeft,
    )
}

/// `p` and the percentile below which `1 − above` of the samples lie, without
/// trailing zeros.
fn percentile_label(above: &f64) -> String {
    let p = format!("{:.4}", 100.0 * (1.0 - above));
    let p = p.trim_end_matches('0').trim_end_matches('.');
    format!("p{p}")
}

/// Draw the mesh, every series and the legend on a built chart (one expansion per
/// axis-scale combination: plotters' coordinate types differ), `?` on its errors.
macro_rules! draw {
    ($chart:expr, $ctx:expr) => {{
        let (err, axes, series, (x_format, y_format), legend_at) = $ctx;
        let mut chart = $chart.map_err(|e| err(&e))?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(axes.x_label.as_str())
            .y_desc(axes.y_label.as_str())
            .label_style(("sans-serif", 14));
        if let Some(f) = x_format {
            mesh.x_label_formatter(f);
        }
        if let Some(f) = y_format {
            mesh.y_label_formatter(f);
        }
        mesh.draw().map_err(|e| err(&e))?;
        for (i, s) in series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts = plotted_points(s, &axes);
            let legend = move |(x, y): (i32, i32)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            };
            if s.markers_only {
                chart
                    .draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                    .map_err(|e| err(&e))?
                    .label(s.label.as_str())
                    .legend(legend);
            } else {
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(|e| err(&e))?
                    .label(s.label.as_str())
                    .legend(legend);
            }
        }
        chart
            .configure_series_labels()
            .position(legend_at.clone())
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }};
}

/// The points of `s` a chart can show: finite, and positive on a log axis.
fn plotted_points(s: &Series, axes: &Axes) -> Vec<(f64, f64)> {
    s.points
        .iter()
        .copied()
        .filter(|(x, y)| {
            x.is_finite() && y.is_finite() && (!axes.x_log || *x > 0.0) && (!axes.y_log || *y > 0.0)
        })
        .collect()
}

fn chart(
    path: &Path,
    axes: &Axes,
    series: &[Series],
    // `None`: plotters' own labels of an f64 axis.
    formats: Formats,
    legend_at: SeriesLabelPosition,
) -> Result<(), PlotError> {
    ensure_font();
    let err = |e: &dyn std::fmt::Display| PlotError::new(path, e);
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    let (x0, x1) = range_of(xs, axes.x_log);
    let (y0, y1) = range_of(ys, axes.y_log);
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(&axes.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70);
    // What the drawing needs besides the chart (all references: copied into each arm).
    let ctx = (err, axes, series, formats, &legend_at);
    match (axes.x_log, axes.y_log) {
        (true, true) => {
            draw!(
                builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()),
                ctx
            )
        }
        (true, false) => draw!(
            builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1),
            ctx
        ),
        (false, true) => draw!(
            builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()),
            ctx
        ),
        (false, false) => draw!(builder.build_cartesian_2d(x0..x1, y0..y1), ctx),
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_png_with_text_on_log_axes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("chart.png");
        let axes = Axes {
            title: "ns per sample".into(),
            x_label: "batch size (samples)".into(),
            y_label: "ns/sample".into(),
            x_log: true,
            y_log: true,
        };
        let series = [Series {
            label: "direct".into(),
            points: vec![(1.0, 30.0), (1024.0, 0.8), (0.0, 5.0)],
            markers_only: false,
        }];
        line_chart(&path, &axes, &series).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        tail_chart(&path, &axes, &series).unwrap();
        assert_eq!(&std::fs::read(&path).unwrap()[1..4], b"PNG");
    }

    #[test]
    fn tail_fractions_are_labelled_as_percentiles() {
        assert_eq!(percentile_label(&0.5), "p50");
        assert_eq!(percentile_label(&0.01), "p99");
        assert_eq!(percentile_label(&1e-4), "p99.99");
    }

    #[test]
    fn point_chart_ticks_are_short() {
        assert_eq!(scientific_label(&3.9999996e-5), "4e-5");
        assert_eq!(short_label(&10.0), "10");
        assert_eq!(short_label(&0.25), "0.25");
        assert_eq!(short_label(&2.0), "2");
        assert_eq!(percentile_label(&1.0), "p0");
    }
}
