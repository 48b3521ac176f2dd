//! The calibration report: as text (what `mimu calibrate` prints) and as the
//! `[diagnostics]` table of the coefficient file.

use super::{Calibration, FitReport, GSensitivityEstimate, RepeatSpread, TriadEstimate};
use crate::coeffs::TriadSigma;
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write;
use toml::{Table, Value};

pub(super) fn vec_value(v: &Vector3<f64>) -> Value {
    Value::Array(v.iter().map(|x| Value::Float(*x)).collect())
}

fn mat_value(m: &Matrix3<f64>) -> Value {
    Value::Array((0..3).map(|r| vec_value(&m.row(r).transpose())).collect())
}

fn strings(v: &[String]) -> Value {
    Value::Array(v.iter().map(|s| Value::String(s.clone())).collect())
}

fn fit_table(f: &FitReport) -> Table {
    let mut t = Table::new();
    t.insert("equations".into(), Value::Integer(f.equations as i64));
    t.insert(
        "unknowns_per_axis".into(),
        Value::Integer(f.unknowns as i64),
    );
    t.insert("rank".into(), Value::Integer(f.rank as i64));
    t.insert("condition".into(), Value::Float(f.condition));
    t.insert("residual_rms".into(), vec_value(&f.residual_rms));
    t.insert(
        "residual_unit".into(),
        Value::String(f.residual_unit.into()),
    );
    t.insert("worst_point".into(), Value::String(f.worst_label.clone()));
    t.insert("worst_residual".into(), Value::Float(f.worst_residual));
    if let Some(e) = f.eiv_relative_bias {
        t.insert("eiv_relative_bias".into(), Value::Float(e));
    }
    t
}

fn triad_table(e: &TriadEstimate) -> Table {
    let mut t = Table::new();
    t.insert("points_used".into(), Value::Integer(e.points_used as i64));
    t.insert("saturated_points".into(), strings(&e.saturated));
    if !e.unpaired.is_empty() {
        t.insert("unpaired_points".into(), strings(&e.unpaired));
    }
    if let Some(s) = e.static_scatter_rms {
        t.insert("static_bias_scatter_rms".into(), vec_value(&s));
    }
    if let Some(s) = e.earth_rate_sigma {
        t.insert("bias_sigma_earth_rate".into(), vec_value(&s));
    }
    if let Some(g) = &e.g_sensitivity {
        t.insert("g_sensitivity".into(), Value::Table(g_table(g)));
    }
    t.insert("direct".into(), Value::Table(fit_table(&e.direct_fit)));
    t.insert(
        "traditional".into(),
        Value::Table(fit_table(&e.traditional_fit)),
    );
    t
}

/// `[diagnostics.gyro.g_sensitivity]`: the estimate and its test, applied or not.
fn g_table(g: &GSensitivityEstimate) -> Table {
    let mut t = Table::new();
    t.insert("g".into(), mat_value(&g.direct));
    t.insert("g_sigma".into(), mat_value(&g.direct_sigma));
    t.insert("h".into(), mat_value(&g.traditional));
    t.insert("h_sigma".into(), mat_value(&g.traditional_sigma));
    t.insert("wald_chi2".into(), Value::Float(g.chi2));
    t.insert("p_value".into(), Value::Float(g.p_value));
    t.insert("significant".into(), Value::Boolean(g.significant));
    t.insert("applied".into(), Value::Boolean(g.applied));
    t.insert("rest_points".into(), Value::Integer(g.rest_points as i64));
    t
}

fn write_g(out: &mut String, g: &GSensitivityEstimate) {
    let _ = writeln!(
        out,
        "  g-sensitivity  ω = K N + G f + b  (G °/s per g; H raw per g), from {} rest points:",
        g.rest_points
    );
    write_matrix(out, "G", &g.direct, &g.direct_sigma);
    write_matrix(out, "H", &g.traditional, &g.traditional_sigma);
    let verdict = if g.significant {
        "significant"
    } else {
        "not significant"
    };
    let action = if g.applied {
        "applied: K, b, S, c above are the fit with G, and the file carries it"
    } else {
        "not applied: the calibration above is without G (--g-sensitivity always applies it)"
    };
    let _ = writeln!(
        out,
        "    G = 0 test: Wald χ² = {:.1} (9 dof), p = {:.1e}: {verdict} at p < {:.0e}; {action}",
        g.chi2,
        g.p_value,
        super::gsens::SIGNIFICANCE_P
    );
}

fn std_table(s: &TriadSigma) -> Table {
    let mut t = Table::new();
    t.insert("k_std".into(), mat_value(&s.k));
    t.insert("bias_std".into(), vec_value(&s.bias));
    t.insert("s_std".into(), mat_value(&s.s));
    t.insert("c_std".into(), vec_value(&s.c));
    t
}

/// The `[diagnostics]` table (and nothing else) for the coefficient file's `extra`.
pub fn diagnostics_table(cal: &Calibration) -> Table {
    let mut d = Table::new();
    d.insert("points".into(), Value::Integer(cal.points as i64));
    d.insert("samples".into(), Value::Integer(cal.samples as i64));
    d.insert("repeats".into(), Value::Integer(cal.repeats as i64));
    match cal.options.latitude_deg {
        Some(l) => d.insert("earth_rate_latitude_deg".into(), Value::Float(l)),
        None => d.insert("earth_rate".into(), Value::String("neglected".into())),
    };
    let mut gyro = triad_table(&cal.gyro);
    super::rates_report::add_diagnostics(&mut gyro, cal);
    d.insert("gyro".into(), Value::Table(gyro));
    d.insert("accel".into(), Value::Table(triad_table(&cal.accel)));
    if let Some(sp) = &cal.spread {
        let mut r = Table::new();
        r.insert(
            "repeats_used".into(),
            Value::Array(sp.used.iter().map(|&u| Value::Integer(u as i64)).collect()),
        );
        r.insert("gyro".into(), Value::Table(std_table(&sp.std.gyro)));
        r.insert("accel".into(), Value::Table(std_table(&sp.std.accel)));
        d.insert("repeat_spread".into(), Value::Table(r));
    }
    let mut root = Table::new();
    root.insert("diagnostics".into(), Value::Table(d));
    root
}

fn fmt_pm(v: f64, s: f64) -> String {
    format!("{v:>+12.7} ± {s:<9.2e}")
}

pub(super) fn write_matrix(out: &mut String, name: &str, m: &Matrix3<f64>, s: &Matrix3<f64>) {
    for r in 0..3 {
        let lead = if r == 0 {
            format!("{name} =")
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "    {lead:<5}[{}  {}  {}]",
            fmt_pm(m[(r, 0)], s[(r, 0)]),
            fmt_pm(m[(r, 1)], s[(r, 1)]),
            fmt_pm(m[(r, 2)], s[(r, 2)])
        );
    }
}

pub(super) fn write_vector(
    out: &mut String,
    name: &str,
    v: &Vector3<f64>,
    s: &Vector3<f64>,
    unit: &str,
) {
    let _ = writeln!(
        out,
        "    {:<5}[{}  {}  {}] {unit}",
        format!("{name} ="),
        fmt_pm(v[0], s[0]),
        fmt_pm(v[1], s[1]),
        fmt_pm(v[2], s[2])
    );
}

fn write_fit(out: &mut String, name: &str, f: &FitReport) {
    let _ = writeln!(
        out,
        "    {name}: {} equations, rank {}/{}, condition {:.3e}, residual rms [{:.3e} {:.3e} {:.3e}] {}, worst {} ({:.3e})",
        f.equations,
        f.rank,
        f.unknowns,
        f.condition,
        f.residual_rms[0],
        f.residual_rms[1],
        f.residual_rms[2],
        f.residual_unit,
        f.worst_label,
        f.worst_residual
    );
    if let Some(e) = f.eiv_relative_bias {
        let _ = writeln!(
            out,
            "      errors-in-variables attenuation of the slopes ≤ {e:.1e} (relative)"
        );
    }
    for v in &f.variance_factors {
        let _ = writeln!(
            out,
            "      variance factor, {}: [{:.3e} {:.3e} {:.3e}] (redundancy [{:.1} {:.1} {:.1}])",
            v.group,
            v.factor[0],
            v.factor[1],
            v.factor[2],
            v.redundancy[0],
            v.redundancy[1],
            v.redundancy[2]
        );
    }
}

fn write_triad(out: &mut String, title: &str, unit: &str, e: &TriadEstimate) {
    let _ = writeln!(out, "{title}  ({} points used)", e.points_used);
    let _ = writeln!(out, "  direct  x = K N + b:");
    write_matrix(out, "K", &e.direct.k, &e.sigma.k);
    write_vector(out, "b", &e.direct.bias, &e.sigma.bias, unit);
    let _ = writeln!(out, "  traditional  N = S x + c:");
    write_matrix(out, "S", &e.traditional.s, &e.sigma.s);
    write_vector(out, "c", &e.traditional.c, &e.sigma.c, "raw");
    if let Some(g) = &e.g_sensitivity {
        write_g(out, g);
    }
    write_fit(out, "direct fit", &e.direct_fit);
    write_fit(out, "traditional fit", &e.traditional_fit);
    if let Some(s) = e.static_scatter_rms {
        let _ = writeln!(
            out,
            "    bias scatter across static points: [{:.3e} {:.3e} {:.3e}] {unit} rms",
            s[0], s[1], s[2]
        );
    }
    if let Some(s) = e.earth_rate_sigma {
        let _ = writeln!(
            out,
            "    bias 1σ includes [{:.1e} {:.1e} {:.1e}] {unit} for the Earth rate the record cannot give",
            s[0], s[1], s[2]
        );
    }
    if !e.saturated.is_empty() {
        let _ = writeln!(
            out,
            "    left out (a sample at full scale): {}",
            by_base(&e.saturated)
        );
    }
    if !e.unpaired.is_empty() {
        let _ = writeln!(out, "    unpaired rate points: {}", by_base(&e.unpaired));
    }
}

/// `a@1, a@2, b@1` → `a (2 repeats), b`: labels grouped by test point.
fn by_base(labels: &[String]) -> String {
    let mut groups: Vec<(&str, usize)> = Vec::new();
    for l in labels {
        let (base, _) = super::points::split_repeat(l);
        match groups.iter_mut().find(|(b, _)| *b == base) {
            Some(g) => g.1 += 1,
            None => groups.push((base, 1)),
        }
    }
    groups
        .iter()
        .map(|(b, n)| {
            if *n > 1 {
                format!("{b} (in {n} repeats)")
            } else {
                b.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn max_ratio(std: &Matrix3<f64>, sigma: &Matrix3<f64>, scale: f64) -> f64 {
    std.iter()
        .zip(sigma.iter())
        .filter(|(_, s)| **s > 0.0)
        .map(|(d, s)| d / (s * scale))
        .fold(0.0, f64::max)
}

impl Calibration {
    /// The human-readable report `mimu calibrate` prints.
    pub fn report(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "calibration from {} points ({} samples, {} repeat{})",
            self.points,
            self.samples,
            self.repeats,
            if self.repeats == 1 { "" } else { "s" }
        );
        match self.options.latitude_deg {
            Some(l) => {
                let _ = writeln!(
                    out,
                    "Earth rate: vertical component removed from the gyro bias at latitude {l}°; the horizontal one (heading unknown) stays in it"
                );
            }
            None => {
                let _ = writeln!(out, "Earth rate: neglected (bias absorbs ≤ 0.0042 °/s)");
            }
        }
        let _ = writeln!(out, "uncertainties: ± 1σ");
        write_triad(&mut out, "\ngyro [deg/s]", "deg/s", &self.gyro);
        super::rates_report::write_text(&mut out, self);
        write_triad(&mut out, "\naccel [g]", "g", &self.accel);
        if let Some(sp) = &self.spread {
            self.write_spread(&mut out, sp);
        }
        out
    }

    /// The spread across repeats: per triad the per-repeat estimates' std-dev against
    /// σ, and their mean against the all-data estimate.
    fn write_spread(&self, out: &mut String, sp: &RepeatSpread) {
        let scale = (sp.used.len() as f64).sqrt();
        let _ = writeln!(
            out,
            "\nspread across repeats {:?} (std-dev of the per-repeat estimates):",
            sp.used
        );
        for (name, std, mean, e) in [
            ("gyro", &sp.std.gyro, &sp.mean_direct.gyro, &self.gyro),
            ("accel", &sp.std.accel, &sp.mean_direct.accel, &self.accel),
        ] {
            let _ = writeln!(
                out,
                "  {name}: K std max {:.2e}, b std [{:.2e} {:.2e} {:.2e}]; largest K std / (σ·√repeats) = {:.2}",
                std.k.max(),
                std.bias[0],
                std.bias[1],
                std.bias[2],
                max_ratio(&std.k, &e.sigma.k, scale)
            );
            // The paper averages the per-repeat estimates; with equal repeats that is
            // close to the all-data estimate (written to the file).
            let dk = max_ratio(&(mean.k - e.direct.k).abs(), &e.sigma.k, 1.0);
            let db = (0..3)
                .filter(|&i| e.sigma.bias[i] > 0.0)
                .map(|i| (mean.bias[i] - e.direct.bias[i]).abs() / e.sigma.bias[i])
                .fold(0.0, f64::max);
            let _ = writeln!(
                out,
                "    mean of the per-repeat estimates (the paper's average) vs all data: K within {dk:.1e} σ, b within {db:.1e} σ"
            );
        }
        for (r, why) in &sp.skipped {
            let _ = writeln!(out, "  repeat {r} not estimated alone: {why}");
        }
    }
}
