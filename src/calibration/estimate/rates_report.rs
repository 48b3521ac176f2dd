//! The residuals per rate and the nonlinearity test in the text report and in the
//! coefficient file's `[diagnostics.gyro]`.

use super::nonlinearity::{AxisCubic, NonlinearityTest, SIGNIFICANCE};
use super::residuals::RateResiduals;
use super::{Calibration, AXIS_NAMES};
use std::fmt::Write;
use toml::{Table, Value};

fn floats(v: impl Iterator<Item = f64>) -> Value {
    Value::Array(v.map(Value::Float).collect())
}

fn triples<'a>(v: impl Iterator<Item = &'a nalgebra::Vector3<f64>>) -> Value {
    Value::Array(v.map(super::report::vec_value).collect())
}

/// `± 1σ` cell: value and σ in scientific notation.
fn pm(v: f64, s: f64) -> String {
    format!("{v:+.2e} ± {s:.1e}")
}

/// The sentence saying the cubic term is not applied.
pub const NOT_APPLIED: &str = "a diagnostic, NOT applied at run time: the kernels and the coefficient file's K, b are the linear fit's";

pub(super) fn write_residuals(out: &mut String, r: &RateResiduals) {
    if r.points.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "  residuals per rate point, direct model: ω_ref − (K N̄ + b) [deg/s] ± 1σ (noise, K, b), mean over repeats:"
    );
    let _ = writeln!(
        out,
        "    {:<16} {:>3} {:>10}   {:<20} {:<20} {:<20}",
        "point", "rep", "rate", "x", "y", "z"
    );
    for p in &r.points {
        let _ = writeln!(
            out,
            "    {:<16} {:>3} {:>+10.3}   {:<20} {:<20} {:<20}",
            p.label,
            p.repeats,
            p.input_rate_deg_s(),
            pm(p.residual_deg_s[0], p.sigma_deg_s[0]),
            pm(p.residual_deg_s[1], p.sigma_deg_s[1]),
            pm(p.residual_deg_s[2], p.sigma_deg_s[2]),
        );
    }
    if r.symmetry.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "  ±Ω on the input axis [deg/s]: odd part (r₊ − r₋)/2 (odd scale-factor nonlinearity), even part (r₊ + r₋)/2 (asymmetry, even terms, bias error):"
    );
    let _ = writeln!(
        out,
        "    {:<6} {:>10}   {:<20} {:<20} odd/|Ω| [ppm]",
        "about", "|Ω|", "odd", "even"
    );
    for s in &r.symmetry {
        let _ = writeln!(
            out,
            "    {:<6} {:>10.3}   {:<20} {:<20} {:+.1}",
            AXIS_NAMES[s.input_axis],
            s.rate_deg_s,
            pm(s.odd_deg_s, s.odd_sigma_deg_s),
            pm(s.even_deg_s, s.even_sigma_deg_s),
            1e6 * s.odd_deg_s / s.rate_deg_s
        );
    }
}

/// One line of the test, e.g. `x: q = … ± … deg/s …: significant`.
pub fn axis_line(a: &AxisCubic) -> String {
    let (ppm, ppm_s) = a.ppm_of_rate();
    format!(
        "{}: q = {} deg/s at |N| = {:.1} ({:+.1} ± {:.1} ppm of {:.0} deg/s), F = {:.2}, p = {:.2e}: {}",
        AXIS_NAMES[a.axis],
        pm(a.cubic_deg_s, a.cubic_sigma_deg_s),
        a.raw_max,
        ppm,
        ppm_s,
        a.rate_max_deg_s,
        a.f_statistic,
        a.p_value,
        if a.significant() {
            "significant"
        } else {
            "not significant"
        }
    )
}

pub(super) fn write_nonlinearity(out: &mut String, t: &NonlinearityTest) {
    let _ = writeln!(
        out,
        "  scale-factor nonlinearity, ω_j += q_j (N_j / N_max,j)³, F-test of the pair residuals with/without it at p < {SIGNIFICANCE}\n    ({NOT_APPLIED}):"
    );
    for (j, a) in t.axes.iter().enumerate() {
        match a {
            Ok(a) => {
                let _ = writeln!(out, "    {}", axis_line(a));
            }
            Err(why) => {
                let _ = writeln!(out, "    {}: not tested: {why}", AXIS_NAMES[j]);
            }
        }
    }
}

/// The text sections, after the gyro triad.
pub(super) fn write_text(out: &mut String, cal: &Calibration) {
    write_residuals(out, &cal.rate_residuals);
    if let Some(t) = &cal.nonlinearity {
        write_nonlinearity(out, t);
    }
}

/// `rate_residuals` and `nonlinearity` keys of `[diagnostics.gyro]`.
pub(super) fn add_diagnostics(gyro: &mut Table, cal: &Calibration) {
    let r = &cal.rate_residuals;
    if !r.points.is_empty() {
        gyro.insert(
            "rate_residuals".into(),
            Value::Table(rate_residuals_table(r)),
        );
    }
    if let Some(n) = &cal.nonlinearity {
        gyro.insert("nonlinearity".into(), Value::Table(nonlinearity_table(n)));
    }
}

/// The `rate_residuals` table: per rate point its label, repeats, reference rate,
/// residual and σ (deg/s).
fn rate_residuals_table(r: &RateResiduals) -> Table {
    let mut t = Table::new();
    t.insert(
        "definition".into(),
        Value::String("residual = ref_rate - (k * N + bias), deg/s, mean over repeats; sigma: noise, k and bias".into()),
    );
    t.insert(
        "points".into(),
        Value::Array(
            r.points
                .iter()
                .map(|p| Value::String(p.label.clone()))
                .collect(),
        ),
    );
    t.insert(
        "repeats".into(),
        Value::Array(
            r.points
                .iter()
                .map(|p| Value::Integer(p.repeats as i64))
                .collect(),
        ),
    );
    t.insert(
        "ref_rate_deg_s".into(),
        triples(r.points.iter().map(|p| &p.ref_rate_deg_s)),
    );
    t.insert(
        "residual_deg_s".into(),
        triples(r.points.iter().map(|p| &p.residual_deg_s)),
    );
    t.insert(
        "sigma_deg_s".into(),
        triples(r.points.iter().map(|p| &p.sigma_deg_s)),
    );
    t
}

/// The `nonlinearity` table: the cubic term and its F-test per axis.
fn nonlinearity_table(n: &NonlinearityTest) -> Table {
    let mut t = Table::new();
    t.insert(
        "model".into(),
        Value::String("omega_j += q_j * (N_j / raw_max_j)^3".into()),
    );
    t.insert("applied".into(), Value::Boolean(false));
    t.insert(
        "test".into(),
        Value::String(
            "F-test, extra sum of squares of the rate-pair residuals, 1 and m-4 degrees of freedom"
                .into(),
        ),
    );
    t.insert("significance".into(), Value::Float(SIGNIFICANCE));
    let ok: Vec<Option<&AxisCubic>> = n.axes.iter().map(|a| a.as_ref().ok()).collect();
    let col = |f: fn(&AxisCubic) -> f64| floats(ok.iter().map(|a| a.map_or(0.0, f)));
    t.insert("q_deg_s".into(), col(|a| a.cubic_deg_s));
    t.insert("q_std_deg_s".into(), col(|a| a.cubic_sigma_deg_s));
    t.insert("raw_max".into(), col(|a| a.raw_max));
    t.insert("ppm_of_rate_max".into(), col(|a| a.ppm_of_rate().0));
    t.insert("rate_max_deg_s".into(), col(|a| a.rate_max_deg_s));
    // A saturated (infinite) F is written as the largest finite float.
    t.insert("f_statistic".into(), col(|a| a.f_statistic.min(f64::MAX)));
    t.insert("p_value".into(), col(|a| a.p_value));
    t.insert(
        "significant".into(),
        Value::Array(
            ok.iter()
                .map(|a| Value::Boolean(a.is_some_and(AxisCubic::significant)))
                .collect(),
        ),
    );
    t.insert(
        "tested".into(),
        Value::Array(ok.iter().map(|a| Value::Boolean(a.is_some())).collect()),
    );
    t
}
