//! The Table 3 summary of a verification, as text and CSV, and the per-point CSV.

use super::{Sweep, Verification, VerifyError};
use crate::atomic_file::write_atomic;
use crate::model::Sensor;
use nalgebra::Vector3;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Largest and RMS |error| of one output axis over the unsaturated points of a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    /// Largest |error|.
    pub max_abs: f64,
    /// RMS error.
    pub rms: f64,
}

/// One row of Table 3: a sweep and one output axis.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// Sweep name.
    pub sweep: String,
    /// Gyro or accelerometer.
    pub sensor: Sensor,
    /// Output axis, 0 = x.
    pub output_axis: usize,
    /// Unit of the errors: `deg/s`, `deg` (a sweep of turned angles) or `g`.
    pub unit: &'static str,
    /// Before compensation (raw in nominal units).
    pub raw: ErrorStats,
    /// After the direct compensation.
    pub direct: ErrorStats,
    /// After the traditional compensation.
    pub traditional: ErrorStats,
    /// Largest |direct − traditional| compensated output over the sweep.
    pub max_abs_difference: f64,
    /// Points used (unsaturated).
    pub points: usize,
    /// Points left out as saturated.
    pub saturated: usize,
}

fn stats(errors: impl Iterator<Item = f64>) -> ErrorStats {
    let (mut max, mut sq, mut n) = (0.0f64, 0.0, 0usize);
    for e in errors {
        max = max.max(e.abs());
        sq += e * e;
        n += 1;
    }
    ErrorStats {
        max_abs: max,
        rms: if n > 0 { (sq / n as f64).sqrt() } else { 0.0 },
    }
}

fn summarise(s: &Sweep) -> Vec<SummaryRow> {
    let ok: Vec<_> = s.points.iter().filter(|p| !p.saturated).collect();
    (0..3)
        .map(|axis| {
            let pick =
                |f: fn(&super::VerifyPoint) -> Vector3<f64>| stats(ok.iter().map(|p| f(p)[axis]));
            SummaryRow {
                sweep: s.name.clone(),
                sensor: s.sensor,
                output_axis: axis,
                unit: s.unit(),
                raw: pick(|p| p.raw_error),
                direct: pick(|p| p.direct_error),
                traditional: pick(|p| p.traditional_error),
                max_abs_difference: ok
                    .iter()
                    .map(|p| (p.direct_error[axis] - p.traditional_error[axis]).abs())
                    .fold(0.0, f64::max),
                points: ok.len(),
                saturated: s.points.len() - ok.len(),
            }
        })
        .collect()
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Scientific notation with a two-digit signed exponent (`2.666e+00`), so columns align.
fn sci(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$e}");
    match s.split_once('e') {
        Some((m, e)) => {
            let (sign, d) = e.strip_prefix('-').map_or(("+", e), |d| ("-", d));
            format!("{m}e{sign}{d:0>2}")
        }
        None => s,
    }
}

impl Verification {
    /// Table 3: per sweep and output axis, max and RMS error before/after.
    pub fn summary(&self) -> Vec<SummaryRow> {
        self.sweeps.iter().flat_map(summarise).collect()
    }

    /// Table 3 as text.
    pub fn table_text(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "Output error over each sweep: max |error| (rms), saturated points left out"
        );
        let _ = writeln!(
            out,
            "{:<10} {:<8} {:>22} {:>22} {:>22} {:>12}  points",
            "sweep",
            "output",
            "before compensation",
            "after direct",
            "after traditional",
            "|dir - trad|"
        );
        let cell = |s: &ErrorStats| format!("{:>9} ({:>8})", sci(s.max_abs, 3), sci(s.rms, 2));
        for r in self.summary() {
            let unit = r.unit;
            let sat = if r.saturated > 0 {
                format!(", {} saturated", r.saturated)
            } else {
                String::new()
            };
            let _ = writeln!(
                out,
                "{:<10} {:<8} {:>22} {:>22} {:>22} {:>12}  {}{sat}",
                if r.output_axis == 0 {
                    r.sweep.as_str()
                } else {
                    ""
                },
                format!("{} {unit}", AXES[r.output_axis]),
                cell(&r.raw),
                cell(&r.direct),
                cell(&r.traditional),
                sci(r.max_abs_difference, 2),
                r.points
            );
        }
        out
    }

    /// Table 3 as CSV.
    pub fn summary_csv(&self) -> String {
        let mut out = String::from(
            "sweep,sensor,output_axis,unit,points,saturated,raw_max_abs,raw_rms,direct_max_abs,direct_rms,traditional_max_abs,traditional_rms,max_abs_direct_minus_traditional\n",
        );
        for r in self.summary() {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                r.sweep,
                r.sensor.name(),
                AXES[r.output_axis],
                r.unit,
                r.points,
                r.saturated,
                r.raw.max_abs,
                r.raw.rms,
                r.direct.max_abs,
                r.direct.rms,
                r.traditional.max_abs,
                r.traditional.rms,
                r.max_abs_difference
            );
        }
        out
    }

    /// Every point's errors as CSV (the figures' data).
    pub fn points_csv(&self) -> String {
        let mut out = String::from("sweep,sensor,label,input,ref_x,ref_y,ref_z,raw_err_x,raw_err_y,raw_err_z,direct_err_x,direct_err_y,direct_err_z,traditional_err_x,traditional_err_y,traditional_err_z,saturated\n");
        for s in &self.sweeps {
            for p in &s.points {
                let _ = write!(
                    out,
                    "{},{},{},{}",
                    s.name,
                    s.sensor.name(),
                    p.label,
                    p.input
                );
                for v in [
                    &p.reference,
                    &p.raw_error,
                    &p.direct_error,
                    &p.traditional_error,
                ] {
                    let _ = write!(out, ",{:e},{:e},{:e}", v.x, v.y, v.z);
                }
                let _ = writeln!(out, ",{}", p.saturated);
            }
        }
        out
    }

    /// Write `table3.csv`, `points.csv` and one PNG per sweep into `dir` (created if
    /// needed); every file is replaced atomically. Returns the paths written.
    pub fn write_outputs(&self, dir: &Path) -> Result<Vec<PathBuf>, VerifyError> {
        std::fs::create_dir_all(dir).map_err(|source| VerifyError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut written = Vec::new();
        for (name, text) in [
            ("table3.csv", self.summary_csv()),
            ("points.csv", self.points_csv()),
        ] {
            let path = dir.join(name);
            write_atomic(&path, text.as_bytes()).map_err(|source| VerifyError::Io {
                path: path.clone(),
                source,
            })?;
            written.push(path);
        }
        for s in &self.sweeps {
            let file: String = s
                .name
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            let path = dir.join(format!("{file}.png"));
            super::plot::draw_sweep(s, &path)?;
            written.push(path);
        }
        Ok(written)
    }
}
