//! The report of a calibration over temperature: the coefficient file's content
//! (format /2 with `thermal` tables, `[diagnostics.thermal]`) and the text
//! `mimu calibrate` prints (per-plateau table, degree test, terms with 1σ).

use super::report::{diagnostics_table, write_matrix, write_vector};
use super::thermal::{AnyCalibration, DegreeChoice, ModelFit, ThermalCalibration, TriadThermalFit};
use crate::coeffs::{Coefficients, TriadSigma};
use crate::model::Imu;
use crate::sensor::FullScale;
use std::fmt::Write;
use toml::{Table, Value};

fn floats(v: impl Iterator<Item = f64>) -> Value {
    Value::Array(v.map(Value::Float).collect())
}

fn model_table(m: &ModelFit, significance: f64) -> Table {
    let mut t = Table::new();
    t.insert("degree".into(), Value::Integer(m.degree as i64));
    match &m.choice {
        DegreeChoice::Given => {
            t.insert("degree_choice".into(), Value::String("given".into()));
        }
        DegreeChoice::Tested(steps) => {
            t.insert("degree_choice".into(), Value::String("chi2 test".into()));
            t.insert("significance".into(), Value::Float(significance));
            let rows = steps
                .iter()
                .map(|s| {
                    let mut r = Table::new();
                    r.insert("degree".into(), Value::Integer(s.to as i64));
                    r.insert("delta_chi2".into(), Value::Float(s.delta_chi2));
                    r.insert("dof".into(), Value::Integer(s.dof as i64));
                    r.insert("p_value".into(), Value::Float(s.p_value));
                    r.insert("significant".into(), Value::Boolean(s.significant));
                    Value::Table(r)
                })
                .collect();
            t.insert("degree_tests".into(), Value::Array(rows));
        }
    }
    t.insert("chi2".into(), Value::Float(m.chi2));
    t.insert("chi2_dof".into(), Value::Integer(m.dof as i64));
    t.insert(
        "plateau_residual_max_sigma".into(),
        floats(m.residuals.iter().map(|r| r.max_abs_sigma)),
    );
    t.insert(
        "plateau_residual_element".into(),
        Value::Array(
            m.residuals
                .iter()
                .map(|r| Value::String(r.element.clone()))
                .collect(),
        ),
    );
    t
}

fn triad_table(f: &TriadThermalFit, significance: f64) -> Table {
    let mut t = Table::new();
    t.insert(
        "direct".into(),
        Value::Table(model_table(&f.direct, significance)),
    );
    t.insert(
        "traditional".into(),
        Value::Table(model_table(&f.traditional, significance)),
    );
    t
}

impl ThermalCalibration {
    /// `[diagnostics]`: the reference plateau's diagnostics plus a `thermal` table
    /// (plateaus, degree test, residuals per plateau in σ).
    fn diagnostics(&self) -> Table {
        let mut root = diagnostics_table(self.reference_calibration());
        let mut th = Table::new();
        th.insert("t_ref_c".into(), Value::Float(self.t_ref_c));
        th.insert(
            "plateau_rule".into(),
            Value::String(
                "points sorted by mean temp_c; a new plateau where neighbours differ by more than the tolerance"
                    .into(),
            ),
        );
        th.insert(
            "plateau_tolerance_c".into(),
            Value::Float(self.options.plateau_tolerance_c),
        );
        th.insert(
            "plateau_temp_c".into(),
            floats(self.plateaus.iter().map(|p| p.temp_c)),
        );
        th.insert(
            "plateau_points".into(),
            Value::Array(
                self.plateaus
                    .iter()
                    .map(|p| Value::Integer(p.calibration.points as i64))
                    .collect(),
            ),
        );
        th.insert(
            "plateau_temp_spread_c".into(),
            floats(
                self.plateaus
                    .iter()
                    .map(|p| p.temp_range_c[1] - p.temp_range_c[0]),
            ),
        );
        let sig = self.options.significance;
        th.insert("gyro".into(), Value::Table(triad_table(&self.gyro, sig)));
        th.insert("accel".into(), Value::Table(triad_table(&self.accel, sig)));
        if let Some(Value::Table(d)) = root.get_mut("diagnostics") {
            d.insert("thermal".into(), Value::Table(th));
        }
        root
    }

    /// The coefficient file (format /2): the models at `t_ref_c`, their 1σ there, the
    /// `thermal` tables of both models of both triads, and the diagnostics.
    pub fn coefficients(&self) -> Coefficients {
        let sigma = |f: &TriadThermalFit| {
            let (k, bias) = f.direct.sigma_at(0.0);
            let (s, c) = f.traditional.sigma_at(0.0);
            TriadSigma { k, bias, s, c }
        };
        let full_scale = self.reference_calibration().options.full_scale;
        Coefficients {
            direct: self.direct_at(self.t_ref_c),
            traditional: self.traditional_at(self.t_ref_c),
            sigma: Some(Imu {
                gyro: sigma(&self.gyro),
                accel: sigma(&self.accel),
            }),
            full_scale: Some(full_scale).filter(FullScale::is_finite),
            thermal: self.thermal_terms(),
            g_sensitivity: None,
            extra: self.diagnostics(),
        }
    }

    /// The human-readable report.
    pub fn report(&self) -> String {
        let mut out = String::new();
        let [lo, hi] = self.t_range_c();
        let _ = writeln!(
            out,
            "calibration over temperature: {} plateaus, {lo:.2} to {hi:.2} °C (tolerance {} °C between neighbouring points), t_ref = {:.2} °C (the plateau nearest 25 °C)",
            self.plateaus.len(),
            self.options.plateau_tolerance_c,
            self.t_ref_c
        );
        let _ = writeln!(
            out,
            "each plateau calibrated alone, then every coefficient fitted by a polynomial in ΔT = T − t_ref, weighted by the plateaus' 1σ"
        );
        let _ = writeln!(
            out,
            "\nplateau   T [°C]  spread   points  samples   residual vs polynomial, max |Δ|/σ (coefficient)"
        );
        let _ = writeln!(
            out,
            "                                               gyro direct     gyro trad.     accel direct    accel trad."
        );
        for (i, p) in self.plateaus.iter().enumerate() {
            let cell = |m: &ModelFit| {
                let r = &m.residuals[i];
                format!("{:>5.2} {:<9}", r.max_abs_sigma, r.element)
            };
            let _ = writeln!(
                out,
                "{:>4}{} {:>9.3} {:>7.3} {:>7} {:>9}    {} {} {} {}",
                i + 1,
                if i == self.reference { "*" } else { " " },
                p.temp_c,
                p.temp_range_c[1] - p.temp_range_c[0],
                p.calibration.points,
                p.calibration.samples,
                cell(&self.gyro.direct),
                cell(&self.gyro.traditional),
                cell(&self.accel.direct),
                cell(&self.accel.traditional),
            );
        }
        let _ = writeln!(out, "  (* reference plateau)");
        for (title, unit, f) in [
            ("gyro [deg/s]", "deg/s", &self.gyro),
            ("accel [g]", "g", &self.accel),
        ] {
            self.write_triad(&mut out, title, unit, f);
        }
        out
    }

    fn write_degree(&self, out: &mut String, model: &str, m: &ModelFit) {
        let _ = writeln!(
            out,
            "  {model}: degree {}, χ² of the polynomial vs the plateaus {:.2} on {} dof",
            m.degree, m.chi2, m.dof
        );
        match &m.choice {
            DegreeChoice::Given => {
                let _ = writeln!(out, "    degree given (--thermal-degree)");
            }
            DegreeChoice::Tested(steps) => {
                for s in steps {
                    let _ = writeln!(
                        out,
                        "    degree {} vs {}: Δχ² = {:.2} on {} dof, p = {:.3e} → {} (kept when p < {})",
                        s.to,
                        s.to - 1,
                        s.delta_chi2,
                        s.dof,
                        s.p_value,
                        if s.significant { "kept" } else { "dropped" },
                        self.options.significance
                    );
                }
                if steps.is_empty() {
                    let _ = writeln!(
                        out,
                        "    (two plateaus: degree 1 is the only one they determine)"
                    );
                }
            }
        }
    }

    fn write_triad(&self, out: &mut String, title: &str, unit: &str, f: &TriadThermalFit) {
        let _ = writeln!(out, "\n{title}");
        self.write_degree(out, "direct K(T), b(T)", &f.direct);
        self.write_degree(out, "traditional S(T), c(T)", &f.traditional);
        let (k, b) = f.direct.at(0.0);
        let (ks, bs) = f.direct.sigma_at(0.0);
        let _ = writeln!(out, "  direct  x = K(T) N + b(T), at t_ref:");
        write_matrix(out, "K", &k, &ks);
        write_vector(out, "b", &b, &bs, unit);
        let terms = f.direct.terms(self.t_ref_c, self.t_range_c());
        if let Some(sig) = &terms.sigma {
            for j in 0..f.direct.degree {
                let _ = writeln!(out, "  per °C^{}:", j + 1);
                write_matrix(
                    out,
                    &format!("K{}", j + 1),
                    &terms.matrix[j],
                    &sig.matrix[j],
                );
                let u = format!("{unit}/°C^{}", j + 1);
                write_vector(
                    out,
                    &format!("b{}", j + 1),
                    &terms.vector[j],
                    &sig.vector[j],
                    &u,
                );
            }
        }
        let (s, c) = f.traditional.at(0.0);
        let (ss, cs) = f.traditional.sigma_at(0.0);
        let _ = writeln!(out, "  traditional  N = S(T) x + c(T), at t_ref:");
        write_matrix(out, "S", &s, &ss);
        write_vector(out, "c", &c, &cs, "raw");
    }
}

impl AnyCalibration {
    /// The coefficient file: /1 for a single temperature, /2 over temperature.
    pub fn coefficients(&self) -> Coefficients {
        match self {
            AnyCalibration::Single(c) => c.coefficients(),
            AnyCalibration::Thermal(t) => t.coefficients(),
        }
    }

    /// The text report.
    pub fn report(&self) -> String {
        match self {
            AnyCalibration::Single(c) => c.report(),
            AnyCalibration::Thermal(t) => t.report(),
        }
    }
}
