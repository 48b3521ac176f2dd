//! The page's plots as SVG text (plotters' SVG backend into a string): residual per
//! rate point about each input axis, and the ±Ω odd and even parts against |Ω|.

use crate::estimate::residuals::RateResiduals;
use crate::estimate::AXIS_NAMES;
use crate::verify::plot::range;
use plotters::prelude::*;

const COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

const LIGHT: [RGBColor; 3] = [
    RGBColor(150, 195, 228),
    RGBColor(238, 150, 150),
    RGBColor(150, 212, 150),
];

/// One series of points with optional vertical 1σ bars.
struct Points {
    label: String,
    color: RGBColor,
    xy: Vec<(f64, f64, f64)>,
    line: bool,
}

fn chart(title: &str, x_desc: &str, y_desc: &str, series: &[Points]) -> Result<String, String> {
    crate::plot::ensure_font();
    let (x0, x1) = range(series.iter().flat_map(|s| s.xy.iter().map(|p| p.0)));
    let (y0, y1) = range(
        series
            .iter()
            .flat_map(|s| s.xy.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2])),
    );
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (900, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        c.configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 12))
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .draw()
            .map_err(|e| e.to_string())?;
        c.draw_series(LineSeries::new([(x0, 0.0), (x1, 0.0)], BLACK.mix(0.4)))
            .map_err(|e| e.to_string())?;
        for s in series {
            let color = s.color;
            let bars = s.xy.iter().filter(|p| p.2 > 0.0).map(|&(x, y, e)| {
                PathElement::new(vec![(x, y - e), (x, y + e)], color.mix(0.6).stroke_width(1))
            });
            c.draw_series(bars).map_err(|e| e.to_string())?;
            if s.line {
                c.draw_series(LineSeries::new(
                    s.xy.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
            }
            c.draw_series(
                s.xy.iter()
                    .map(|&(x, y, _)| Circle::new((x, y), 3, color.filled())),
            )
            .map_err(|e| e.to_string())?
            .label(s.label.as_str())
            .legend(move |(x, y)| Circle::new((x + 8, y), 3, color.filled()));
        }
        c.configure_series_labels()
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(text)
}

/// One plot per input axis that has rate points: the residual of each output axis
/// against the reference rate (1σ bars on all). Returns (input axis, SVG).
pub fn residual_plots(r: &RateResiduals) -> Result<Vec<(usize, String)>, String> {
    let mut out = Vec::new();
    for (axis, name) in AXIS_NAMES.iter().enumerate() {
        let mut pts: Vec<_> = r.points.iter().filter(|p| p.input_axis == axis).collect();
        if pts.is_empty() {
            continue;
        }
        pts.sort_by(|a, b| a.input_rate_deg_s().total_cmp(&b.input_rate_deg_s()));
        let series: Vec<Points> = (0..3)
            .map(|j| Points {
                label: format!("{} output", AXIS_NAMES[j]),
                color: COLORS[j],
                xy: pts
                    .iter()
                    .map(|p| (p.input_rate_deg_s(), p.residual_deg_s[j], p.sigma_deg_s[j]))
                    .collect(),
                line: j == axis,
            })
            .collect();
        let svg = chart(
            &format!("rate points about {name}: residual ω_ref − (K N̄ + b), ±1σ"),
            &format!("reference rate about {name} [deg/s]"),
            "residual [deg/s]",
            &series,
        )?;
        out.push((axis, svg));
    }
    Ok(out)
}

/// The odd and even parts of the ±Ω residuals on the input axis against |Ω|, as a
/// fraction of |Ω| (ppm): a cubic scale error is an odd part growing with |Ω|².
pub fn symmetry_plot(r: &RateResiduals) -> Result<Option<String>, String> {
    if r.symmetry.is_empty() {
        return Ok(None);
    }
    let mut series = Vec::new();
    for axis in 0..3 {
        let s: Vec<_> = r.symmetry.iter().filter(|s| s.input_axis == axis).collect();
        if s.is_empty() {
            continue;
        }
        // Rates are shown as a fraction of the axis's largest, so x/y (300 °/s) and
        // z (3600 °/s) share the plot.
        let top = s.iter().map(|s| s.rate_deg_s).fold(0.0, f64::max);
        let ppm = |v: f64, rate: f64| 1e6 * v / rate;
        series.push(Points {
            label: format!("about {}: odd part (r₊ − r₋)/2", AXIS_NAMES[axis]),
            color: COLORS[axis],
            xy: s
                .iter()
                .map(|s| {
                    (
                        s.rate_deg_s / top,
                        ppm(s.odd_deg_s, s.rate_deg_s),
                        ppm(s.odd_sigma_deg_s, s.rate_deg_s),
                    )
                })
                .collect(),
            line: true,
        });
        series.push(Points {
            label: format!("about {}: even part (r₊ + r₋)/2", AXIS_NAMES[axis]),
            color: LIGHT[axis],
            xy: s
                .iter()
                .map(|s| {
                    (
                        s.rate_deg_s / top,
                        ppm(s.even_deg_s, s.rate_deg_s),
                        ppm(s.even_sigma_deg_s, s.rate_deg_s),
                    )
                })
                .collect(),
            line: false,
        });
    }
    chart(
        "±Ω residuals on the input axis, relative to |Ω|",
        "|Ω| / largest |Ω| of the axis",
        "residual / |Ω| [ppm]",
        &series,
    )
    .map(Some)
}
