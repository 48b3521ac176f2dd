//! The page's content as sections of paragraphs, tables and plots, and its two
//! renderings (HTML, Markdown).

use super::{svg, PageError, PageInput};
use crate::estimate::nonlinearity::SIGNIFICANCE;
use crate::estimate::residuals::RateResiduals;
use crate::estimate::{FitReport, TriadEstimate, AXIS_NAMES};
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write;

/// One block of a section.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A paragraph of plain text.
    Text(String),
    /// A table: header and rows of plain-text cells.
    Table {
        /// Column titles.
        header: Vec<String>,
        /// Rows.
        rows: Vec<Vec<String>>,
    },
    /// A plot: short name (for a file), caption, SVG text.
    Plot {
        /// File-name part, e.g. `residuals-x`.
        name: String,
        /// Caption.
        caption: String,
        /// The SVG document.
        svg: String,
    },
}

/// A titled section.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Heading.
    pub title: String,
    /// Content.
    pub blocks: Vec<Block>,
}

fn text(s: impl Into<String>) -> Block {
    Block::Text(s.into())
}

fn table(header: &[&str], rows: Vec<Vec<String>>) -> Block {
    Block::Table {
        header: header.iter().map(|h| h.to_string()).collect(),
        rows,
    }
}

fn pm(v: f64, s: f64) -> String {
    format!("{v:+.7} ± {s:.2e}")
}

fn pm_short(v: f64, s: f64) -> String {
    format!("{v:+.2e} ± {s:.1e}")
}

fn matrix_rows(name: &str, m: &Matrix3<f64>, s: &Matrix3<f64>) -> Vec<Vec<String>> {
    (0..3)
        .map(|r| {
            let mut row = vec![format!("{name}[{}]", AXIS_NAMES[r])];
            row.extend((0..3).map(|c| pm(m[(r, c)], s[(r, c)])));
            row
        })
        .collect()
}

fn vector_row(name: &str, v: &Vector3<f64>, s: &Vector3<f64>) -> Vec<String> {
    let mut row = vec![name.to_string()];
    row.extend((0..3).map(|i| pm(v[i], s[i])));
    row
}

fn coefficients(title: &str, unit: &str, e: &TriadEstimate) -> Section {
    let mut direct = matrix_rows("K", &e.direct.k, &e.sigma.k);
    direct.push(vector_row(
        &format!("b [{unit}]"),
        &e.direct.bias,
        &e.sigma.bias,
    ));
    let mut trad = matrix_rows("S", &e.traditional.s, &e.sigma.s);
    trad.push(vector_row("c [raw]", &e.traditional.c, &e.sigma.c));
    let cols = ["", "x", "y", "z"];
    Section {
        title: format!("{title}: coefficients ± 1σ ({} points used)", e.points_used),
        blocks: vec![
            text(format!(
                "Direct model (the paper's, applied at run time): {unit} = K N + b."
            )),
            table(&cols, direct),
            text("Traditional model: N = S x + c (run time needs S⁻¹)."),
            table(&cols, trad),
        ],
    }
}

fn fit_row(triad: &str, model: &str, f: &FitReport) -> Vec<String> {
    vec![
        triad.into(),
        model.into(),
        f.equations.to_string(),
        format!("{}/{}", f.rank, f.unknowns),
        format!("{:.3e}", f.condition),
        format!(
            "{:.3e} {:.3e} {:.3e} {}",
            f.residual_rms[0], f.residual_rms[1], f.residual_rms[2], f.residual_unit
        ),
        format!("{} ({:.3e})", f.worst_label, f.worst_residual),
        f.eiv_relative_bias
            .map_or("—".into(), |e| format!("{e:.1e}")),
    ]
}

fn diagnostics(input: &PageInput<'_>) -> Section {
    let cal = input.calibration;
    let rows = vec![
        fit_row("gyro", "direct", &cal.gyro.direct_fit),
        fit_row("gyro", "traditional", &cal.gyro.traditional_fit),
        fit_row("accel", "direct", &cal.accel.direct_fit),
        fit_row("accel", "traditional", &cal.accel.traditional_fit),
    ];
    let mut blocks = vec![table(
        &[
            "triad",
            "model",
            "equations",
            "rank",
            "condition",
            "residual rms (x y z)",
            "worst point",
            "errors-in-variables",
        ],
        rows,
    )];
    if let Some(s) = cal.gyro.static_scatter_rms {
        blocks.push(text(format!(
            "Gyro bias scatter across static points: [{:.3e} {:.3e} {:.3e}] deg/s rms.",
            s[0], s[1], s[2]
        )));
    }
    if let Some(s) = cal.gyro.earth_rate_sigma {
        blocks.push(text(format!(
            "The gyro bias 1σ includes [{:.1e} {:.1e} {:.1e}] deg/s for the Earth rate the record cannot give ({}).",
            s[0],
            s[1],
            s[2],
            match cal.options.latitude_deg {
                Some(l) => format!("vertical component removed at latitude {l}°"),
                None => "Earth rate neglected".into(),
            }
        )));
    }
    Section {
        title: "Fit diagnostics".into(),
        blocks,
    }
}

fn spread(input: &PageInput<'_>) -> Option<Section> {
    let cal = input.calibration;
    let sp = cal.spread.as_ref()?;
    let scale = (sp.used.len() as f64).sqrt();
    let rows = [
        ("gyro", &sp.std.gyro, &cal.gyro, "deg/s"),
        ("accel", &sp.std.accel, &cal.accel, "g"),
    ]
    .iter()
    .map(|(name, std, e, unit)| {
        let ratio = std
            .k
            .iter()
            .zip(e.sigma.k.iter())
            .filter(|(_, s)| **s > 0.0)
            .map(|(d, s)| d / (s * scale))
            .fold(0.0, f64::max);
        vec![
            name.to_string(),
            format!("{:.2e}", std.k.max()),
            format!(
                "{:.2e} {:.2e} {:.2e} {unit}",
                std.bias[0], std.bias[1], std.bias[2]
            ),
            format!("{ratio:.2}"),
        ]
    })
    .collect();
    let mut blocks = vec![
        text(format!(
            "Each of the repeats {:?} estimated alone: the standard deviation of the per-repeat estimates. For independent repeats K std ≈ σ·√repeats (ratio ≈ 1).",
            sp.used
        )),
        table(
            &["triad", "K std (largest)", "b std (x y z)", "largest K std / (σ·√repeats)"],
            rows,
        ),
    ];
    for (r, why) in &sp.skipped {
        blocks.push(text(format!("Repeat {r} not estimated alone: {why}")));
    }
    Some(Section {
        title: "Repeat spread".into(),
        blocks,
    })
}

fn plot_error(what: &str) -> impl Fn(String) -> PageError + '_ {
    move |message| PageError::Plot {
        what: what.to_string(),
        message,
    }
}

fn residuals(input: &PageInput<'_>) -> Result<Option<Section>, PageError> {
    let r = &input.calibration.rate_residuals;
    if r.points.is_empty() {
        return Ok(None);
    }
    let mut blocks = vec![text(
        "Residual of the direct model at every rate point, averaged over its repeats: ω_ref − (K N̄ + b) in deg/s, ± 1σ from the noise of the point means, the 1σ of K (times N̄) and of b. A linear sensor leaves residuals within about 2σ; a scale-factor nonlinearity shows as a trend with the rate on the input axis.",
    )];
    for (axis, svg) in svg::residual_plots(r).map_err(plot_error("residuals per rate"))? {
        blocks.push(Block::Plot {
            name: format!("residuals-{}", AXIS_NAMES[axis]),
            caption: format!("Residuals of the rate points about {}", AXIS_NAMES[axis]),
            svg,
        });
    }
    blocks.push(residual_table(r));
    if let Some(svg) = svg::symmetry_plot(r).map_err(plot_error("±Ω"))? {
        blocks.push(text(
            "+Ω and −Ω on the input axis: the odd part (r₊ − r₋)/2 is an odd scale-factor nonlinearity (the ±Ω pairs of the fit see it, K absorbs its best straight line); the even part (r₊ + r₋)/2 is a scale-factor asymmetry or an even term (it cancels in the pairs, only this table shows it), or a bias error when constant.",
        ));
        blocks.push(Block::Plot {
            name: "plus-minus".into(),
            caption: "Odd and even parts of the ±Ω residuals".into(),
            svg,
        });
    }
    blocks.push(symmetry_table(r));
    Ok(Some(Section {
        title: "Residuals per rate (gyro)".into(),
        blocks,
    }))
}

/// The rate points' residual per axis, ± 1σ (deg/s).
fn residual_table(r: &RateResiduals) -> Block {
    let rows = r
        .points
        .iter()
        .map(|p| {
            let mut row = vec![
                p.label.clone(),
                p.repeats.to_string(),
                format!("{:+.3}", p.input_rate_deg_s()),
            ];
            row.extend((0..3).map(|j| pm_short(p.residual_deg_s[j], p.sigma_deg_s[j])));
            row
        })
        .collect();
    table(
        &[
            "point",
            "repeats",
            "rate [deg/s]",
            "x residual",
            "y residual",
            "z residual",
        ],
        rows,
    )
}

/// The ±Ω residuals' odd and even parts per input axis and rate (deg/s, ppm).
fn symmetry_table(r: &RateResiduals) -> Block {
    let rows = r
        .symmetry
        .iter()
        .map(|s| {
            vec![
                AXIS_NAMES[s.input_axis].to_string(),
                format!("{:.3}", s.rate_deg_s),
                pm_short(s.odd_deg_s, s.odd_sigma_deg_s),
                pm_short(s.even_deg_s, s.even_sigma_deg_s),
                format!("{:+.1}", 1e6 * s.odd_deg_s / s.rate_deg_s),
            ]
        })
        .collect();
    table(
        &[
            "about",
            "|Ω| [deg/s]",
            "odd [deg/s]",
            "even [deg/s]",
            "odd / |Ω| [ppm]",
        ],
        rows,
    )
}

fn nonlinearity(input: &PageInput<'_>) -> Option<Section> {
    let t = input.calibration.nonlinearity.as_ref()?;
    let rows = t
        .axes
        .iter()
        .enumerate()
        .map(|(j, a)| match a {
            Ok(a) => {
                let (ppm, ppm_s) = a.ppm_of_rate();
                vec![
                    AXIS_NAMES[j].to_string(),
                    pm_short(a.cubic_deg_s, a.cubic_sigma_deg_s),
                    format!("{:.1}", a.raw_max),
                    format!("{ppm:+.1} ± {ppm_s:.1} of {:.0} deg/s", a.rate_max_deg_s),
                    format!("{:.2}", a.f_statistic),
                    format!("{:.2e}", a.p_value),
                    if a.significant() { "yes" } else { "no" }.into(),
                ]
            }
            Err(why) => vec![
                AXIS_NAMES[j].to_string(),
                format!("not tested: {why}"),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ],
        })
        .collect();
    Some(Section {
        title: "Scale-factor nonlinearity test (gyro)".into(),
        blocks: vec![
            text(format!(
                "Model: ω_j = K_j N + b_j + q_j (N_j / N_max,j)³, fitted on the same ±Ω pair equations as K. Test: F-test of the pair residuals without and with the term (extra sum of squares, 1 and m − 4 degrees of freedom), significant at p < {SIGNIFICANCE}. q_j is the term at the largest calibrated output N_max,j. The term is a diagnostic, NOT applied at run time: the compensation kernels and the coefficient file's K and b are those of the linear fit; the file carries q only under [diagnostics.gyro.nonlinearity]."
            )),
            table(
                &[
                    "axis",
                    "q [deg/s] ± 1σ",
                    "N_max [raw]",
                    "q / largest rate [ppm]",
                    "F",
                    "p",
                    "significant",
                ],
                rows,
            ),
        ],
    })
}

fn left_out(input: &PageInput<'_>) -> Section {
    let cal = input.calibration;
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    Section {
        title: "Points left out".into(),
        blocks: vec![table(
            &["what", "points"],
            vec![
                vec![
                    "gyro: saturated (a sample at full scale)".into(),
                    list(&cal.gyro.saturated),
                ],
                vec![
                    "gyro: rate points without an opposite partner".into(),
                    list(&cal.gyro.unpaired),
                ],
                vec!["accel: saturated".into(), list(&cal.accel.saturated)],
            ],
        )],
    }
}

fn verification(input: &PageInput<'_>) -> Option<Section> {
    let v = input.verification?;
    let cell = |s: &crate::verify::table::ErrorStats| format!("{:.3e} ({:.2e})", s.max_abs, s.rms);
    let rows = v
        .summary()
        .iter()
        .map(|r| {
            vec![
                r.sweep.clone(),
                format!("{} {}", AXIS_NAMES[r.output_axis], r.unit),
                cell(&r.raw),
                cell(&r.direct),
                cell(&r.traditional),
                format!("{:.2e}", r.max_abs_difference),
                format!("{} ({} saturated)", r.points, r.saturated),
            ]
        })
        .collect();
    Some(Section {
        title: "Verification (Table 3)".into(),
        blocks: vec![
            text("Output error over each sweep of the verification record: max |error| (rms), saturated points left out."),
            table(
                &[
                    "sweep",
                    "output",
                    "before compensation",
                    "after direct",
                    "after traditional",
                    "|direct − traditional|",
                    "points",
                ],
                rows,
            ),
        ],
    })
}

fn provenance(input: &PageInput<'_>) -> Section {
    let p = input.provenance;
    let cal = input.calibration;
    let mut rows = vec![
        vec!["record".into(), p.record_name.clone()],
        vec!["record path".into(), p.record_path.clone()],
        vec![
            "record modified (UTC)".into(),
            p.record_modified_utc
                .clone()
                .unwrap_or_else(|| "unknown".into()),
        ],
        vec!["rows read".into(), p.rows.to_string()],
        vec![
            "test points / samples / repeats".into(),
            format!("{} / {} / {}", cal.points, cal.samples, cal.repeats),
        ],
        vec!["report made (UTC)".into(), p.created_utc.clone()],
        vec![
            "made by".into(),
            format!("mimu {}", env!("CARGO_PKG_VERSION")),
        ],
        vec![
            "Earth rate".into(),
            match cal.options.latitude_deg {
                Some(l) => format!("vertical component removed at latitude {l}°"),
                None => "neglected".into(),
            },
        ],
        vec![
            "full scale (raw)".into(),
            format!(
                "gyro {:?}, accel {:?}",
                cal.options.full_scale.gyro.as_slice(),
                cal.options.full_scale.accel.as_slice()
            ),
        ],
        vec!["unit serial number".into(), "________________".into()],
    ];
    if let Some(c) = &p.coefficients_path {
        rows.insert(5, vec!["coefficient file".into(), c.clone()]);
    }
    let mut blocks = vec![table(&["", ""], rows)];
    if let Some(n) = &p.note {
        blocks.push(text(n.clone()));
    }
    Section {
        title: "Provenance".into(),
        blocks,
    }
}

/// All sections, in page order.
pub(super) fn sections(input: &PageInput<'_>) -> Result<Vec<Section>, PageError> {
    let cal = input.calibration;
    let mut s = vec![
        provenance(input),
        coefficients("Gyro [deg/s]", "deg/s", &cal.gyro),
        coefficients("Accelerometer [g]", "g", &cal.accel),
        diagnostics(input),
    ];
    s.extend(spread(input));
    s.extend(residuals(input)?);
    s.extend(nonlinearity(input));
    s.push(left_out(input));
    s.extend(verification(input));
    Ok(s)
}

fn title(input: &PageInput<'_>) -> String {
    format!("mimu calibration report: {}", input.provenance.record_name)
}

/// Escape text for HTML.
pub fn escape_html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// An SVG document without its XML declaration, for inlining.
fn inline_svg(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    }
}

const STYLE: &str =
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#111}\
table{border-collapse:collapse;margin:0.6em 0;font-size:13px}\
td,th{border:1px solid #bbb;padding:2px 6px;text-align:right;font-family:monospace}\
th{background:#eee}td:first-child{text-align:left}\
figure{margin:1em 0}figcaption{font-size:13px;color:#444}\
svg{max-width:100%;height:auto}";

pub(super) fn to_html(input: &PageInput<'_>, sections: &[Section]) -> String {
    let e = escape_html;
    let mut out = String::new();
    let t = e(&title(input));
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n"
    );
    for s in sections {
        let _ = writeln!(out, "<h2>{}</h2>", e(&s.title));
        for b in &s.blocks {
            match b {
                Block::Text(p) => {
                    let _ = writeln!(out, "<p>{}</p>", e(p));
                }
                Block::Table { header, rows } => {
                    out.push_str("<table>\n<tr>");
                    for h in header {
                        let _ = write!(out, "<th>{}</th>", e(h));
                    }
                    out.push_str("</tr>\n");
                    for r in rows {
                        out.push_str("<tr>");
                        for c in r {
                            let _ = write!(out, "<td>{}</td>", e(c));
                        }
                        out.push_str("</tr>\n");
                    }
                    out.push_str("</table>\n");
                }
                Block::Plot { caption, svg, .. } => {
                    let _ = writeln!(
                        out,
                        "<figure>\n{}\n<figcaption>{}</figcaption>\n</figure>",
                        inline_svg(svg),
                        e(caption)
                    );
                }
            }
        }
    }
    out.push_str("</body>\n</html>\n");
    out
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|")
}

pub(super) fn to_markdown(
    input: &PageInput<'_>,
    sections: &[Section],
    stem: &str,
) -> (String, Vec<(String, String)>) {
    let mut out = format!("# {}\n\n", title(input));
    let mut files = Vec::new();
    for s in sections {
        let _ = writeln!(out, "## {}\n", s.title);
        for b in &s.blocks {
            match b {
                Block::Text(p) => {
                    let _ = writeln!(out, "{p}\n");
                }
                Block::Table { header, rows } => {
                    let line = |cells: &[String]| {
                        format!(
                            "| {} |",
                            cells
                                .iter()
                                .map(|c| md_cell(c))
                                .collect::<Vec<_>>()
                                .join(" | ")
                        )
                    };
                    let _ = writeln!(out, "{}", line(header));
                    let _ = writeln!(
                        out,
                        "|{}",
                        header.iter().map(|_| "---|").collect::<String>()
                    );
                    for r in rows {
                        let _ = writeln!(out, "{}", line(r));
                    }
                    out.push('\n');
                }
                Block::Plot { name, caption, svg } => {
                    let file = format!("{stem}-{name}.svg");
                    let _ = writeln!(out, "![{caption}]({file})\n");
                    files.push((file, svg.clone()));
                }
            }
        }
    }
    (out, files)
}
