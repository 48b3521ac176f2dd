//! The turntable procedure as data: a list of test points, each with its body-frame
//! reference angular rate (°/s) and specific force (g), the number of samples recorded
//! per point and the number of times the whole procedure is repeated.
//!
//! Conventions (the same everywhere in mimu):
//! * Body frame x, y, z of the MIMU, right-handed, z = projectile spin axis.
//! * A positive rate about an axis is counter-clockwise seen from the tip of that axis
//!   (right-hand rule).
//! * The reference specific force is the reaction to gravity: +1 g along the body
//!   direction that points up.
//!
//! [`Procedure::paper`] is the paper's schedule (multirate tests with x, y and z up,
//! multiposition tests with x, y and z down). A user procedure is a TOML file:
//!
//! ```toml
//! samples_per_point = 500
//! repeats = 5
//!
//! [[point]]
//! label = "xup/static"
//! kind = "static"          # static | rate | position
//! rate_deg_s = [0, 0, 0]   # body-frame reference rate, deg/s (Earth rate excluded)
//! force_g = [1, 0, 0]      # body-frame reference specific force, g
//! ```

use crate::toml_file::{self, vector, TomlError, Vec3};
use nalgebra::{Rotation3, Unit, Vector3};
use serde::Deserialize;
use std::path::Path;

/// What a test point is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointKind {
    /// The table at rest: gives the gyro bias.
    Static,
    /// The table turning at a constant rate: pairs of opposite rates give the gyro `K`.
    Rate,
    /// The unit at rest in a known orientation: gives the accelerometer model (and, as
    /// a zero-rate reference, the gyro bias and g-sensitivity).
    Position,
    /// A turn through a known angle at an unknown, possibly varying rate (a hand-held
    /// or Ferraris-style session): the gyro outputs integrated over the point's sample
    /// times give the gyro `K`. Only in records (it needs `t_ns` and `ref_rot_*`), not
    /// in turntable procedures.
    Rotation,
}

impl PointKind {
    /// The spelling used in records and procedure files.
    pub fn name(self) -> &'static str {
        match self {
            PointKind::Static => "static",
            PointKind::Rate => "rate",
            PointKind::Position => "position",
            PointKind::Rotation => "rotation",
        }
    }

    /// Parse the record/procedure spelling.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "static" => Some(PointKind::Static),
            "rate" => Some(PointKind::Rate),
            "position" => Some(PointKind::Position),
            "rotation" => Some(PointKind::Rotation),
            _ => None,
        }
    }
}

/// One test point of the procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct TestPoint {
    /// Label written in the record's `point` column (no `,`, `@` or control character).
    pub label: String,
    /// What the point is for.
    pub kind: PointKind,
    /// Reference angular rate of the table in the body frame, °/s (Earth rate excluded).
    pub rate_deg_s: Vector3<f64>,
    /// Reference specific force in the body frame, g (+1 g on the axis pointing up).
    pub force_g: Vector3<f64>,
}

/// A turntable procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct Procedure {
    /// The test points of one run, in the order they are recorded.
    pub points: Vec<TestPoint>,
    /// Raw samples recorded per point (≥ 2, so that each point has a sample variance).
    pub samples_per_point: usize,
    /// How many times the whole list is run (the paper runs it 5 times).
    pub repeats: usize,
}

/// The file's kind, as error messages name it.
const FILE: &str = "procedure file";

/// Errors loading or validating a procedure: the TOML files' shared error, which names
/// the key (`point[3].kind`) and the line where known.
pub type ProcedureError = TomlError;

/// A procedure file as written (module docs).
#[derive(Deserialize)]
struct File {
    #[serde(default = "default_samples_per_point")]
    samples_per_point: usize,
    #[serde(default = "default_repeats")]
    repeats: usize,
    point: Vec<PointTable>,
}

/// One `[[point]]` table.
#[derive(Deserialize)]
#[serde(expecting = "a table with `label`, `kind`, `rate_deg_s` and `force_g`")]
struct PointTable {
    label: String,
    kind: PointKind,
    rate_deg_s: Vec3,
    force_g: Vec3,
}

fn default_samples_per_point() -> usize {
    DEFAULT_SAMPLES_PER_POINT
}

fn default_repeats() -> usize {
    DEFAULT_REPEATS
}

/// Rates of the x-up and y-up multirate tests, °/s (each run as +Ω and −Ω).
pub const PAPER_XY_RATES_DEG_S: [f64; 9] =
    [6.0, 12.0, 24.0, 30.0, 60.0, 120.0, 180.0, 240.0, 300.0];
/// Rates of the z-up multirate test, °/s (each as +Ω and −Ω; plus one 0 °/s point).
pub const PAPER_Z_RATES_DEG_S: [f64; 11] = [
    10.0, 40.0, 100.0, 240.0, 400.0, 720.0, 1000.0, 1800.0, 2160.0, 2880.0, 3600.0,
];
/// Angles of the multiposition tests, degrees.
pub const PAPER_ANGLES_DEG: [f64; 11] = [
    0.0, 15.0, 30.0, 45.0, 60.0, 90.0, 120.0, 135.0, 150.0, 165.0, 180.0,
];
/// Largest reference rate component a procedure may ask for, °/s.
pub const MAX_RATE_DEG_S: f64 = 1e5;
/// Largest reference specific-force component a procedure may ask for, g.
pub const MAX_FORCE_G: f64 = 1e4;
/// Default samples per point (5 s at 100 Hz; the paper does not say).
pub const DEFAULT_SAMPLES_PER_POINT: usize = 500;
/// Default number of repeats (the paper's five).
pub const DEFAULT_REPEATS: usize = 5;

const AXES: [&str; 3] = ["x", "y", "z"];

/// Body unit vector of axis `i` (0 = x, 1 = y, 2 = z).
pub fn unit_axis(i: usize) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[i] = 1.0;
    v
}

/// The specific force (g) of a multiposition set-up: body axis `down` points down at
/// angle 0, then the unit turns by `angle_deg` (positive = right-hand rule) about body
/// axis `about`, which stays horizontal. The up direction, fixed in the Earth, turns
/// the other way in the body frame.
pub fn position_force_g(down: usize, about: usize, angle_deg: f64) -> Vector3<f64> {
    let up0 = -unit_axis(down);
    let rot = Rotation3::from_axis_angle(
        &Unit::new_unchecked(unit_axis(about)),
        -angle_deg.to_radians(),
    );
    let f = rot * up0;
    // Snap rounding dust (sin 180° = 1.2e-16) so the reference reads as written.
    f.map(|v| if v.abs() < 1e-15 { 0.0 } else { v })
}

/// Multiposition set-ups as (axis down, horizontal axis turned about): x down turning
/// about y (force in the x–z plane), y down about z (x–y plane), z down about x (y–z).
pub const POSITION_SETUPS: [(usize, usize); 3] = [(0, 1), (1, 2), (2, 0)];

impl Procedure {
    /// The paper's schedule: for x, y, z up in turn a static point and ±Ω for each rate
    /// (z up also a 0 °/s rate point), then for x, y, z down in turn the 11 angles.
    /// 95 points a run; [`DEFAULT_SAMPLES_PER_POINT`], [`DEFAULT_REPEATS`].
    pub fn paper() -> Self {
        let mut points = Vec::new();
        for (axis, name) in AXES.iter().enumerate() {
            let up = unit_axis(axis);
            points.push(TestPoint {
                label: format!("{name}up/static"),
                kind: PointKind::Static,
                rate_deg_s: Vector3::zeros(),
                force_g: up,
            });
            let rates: &[f64] = if axis == 2 {
                points.push(TestPoint {
                    label: "zup/0".into(),
                    kind: PointKind::Rate,
                    rate_deg_s: Vector3::zeros(),
                    force_g: up,
                });
                &PAPER_Z_RATES_DEG_S
            } else {
                &PAPER_XY_RATES_DEG_S
            };
            for &rate in rates {
                for sign in [1.0, -1.0] {
                    points.push(TestPoint {
                        label: format!("{name}up/{:+}", sign * rate),
                        kind: PointKind::Rate,
                        rate_deg_s: up * (sign * rate),
                        force_g: up,
                    });
                }
            }
        }
        for (down, about) in POSITION_SETUPS {
            for angle in PAPER_ANGLES_DEG {
                points.push(TestPoint {
                    label: format!("{}down/{:03}", AXES[down], angle),
                    kind: PointKind::Position,
                    rate_deg_s: Vector3::zeros(),
                    force_g: position_force_g(down, about, angle),
                });
            }
        }
        Self {
            points,
            samples_per_point: DEFAULT_SAMPLES_PER_POINT,
            repeats: DEFAULT_REPEATS,
        }
    }

    /// Total number of raw rows a simulation of this procedure writes.
    pub fn rows(&self) -> usize {
        self.points.len() * self.samples_per_point * self.repeats
    }

    /// The record label of `point` in repeat `repeat` (1-based): `label@repeat` when the
    /// procedure has several repeats, the bare label otherwise.
    pub fn record_label(&self, point: &TestPoint, repeat: usize) -> String {
        if self.repeats > 1 {
            format!("{}@{repeat}", point.label)
        } else {
            point.label.clone()
        }
    }

    /// Check labels, numbers and counts.
    pub fn validate(&self) -> Result<(), ProcedureError> {
        let bad = |key: String, problem: &str| TomlError::bad(FILE, key, problem);
        if self.samples_per_point < 2 {
            return Err(bad("samples_per_point".into(), "must be at least 2"));
        }
        if self.repeats < 1 {
            return Err(bad("repeats".into(), "must be at least 1"));
        }
        if self.points.is_empty() {
            return Err(TomlError::MissingKey {
                file: FILE,
                key: "point".into(),
                line: None,
            });
        }
        let mut seen = std::collections::HashSet::new();
        for (i, p) in self.points.iter().enumerate() {
            if let Some(problem) = label_problem(&p.label) {
                return Err(bad(format!("point[{i}].label"), problem));
            }
            if !seen.insert(p.label.as_str()) {
                return Err(bad(format!("point[{i}].label"), "duplicate label"));
            }
            if p.kind == PointKind::Rotation {
                return Err(bad(
                    format!("point[{i}].kind"),
                    "`rotation` is a record kind (a turn through a known angle, with t_ns and \
                     ref_rot_*); a turntable procedure has static, rate and position points",
                ));
            }
            for (key, v, limit) in [
                ("rate_deg_s", &p.rate_deg_s, MAX_RATE_DEG_S),
                ("force_g", &p.force_g, MAX_FORCE_G),
            ] {
                if v.iter().any(|x| !x.is_finite() || x.abs() > limit) {
                    return Err(TomlError::bad(
                        FILE,
                        format!("point[{i}].{key}"),
                        format!("each component must be finite and within ±{limit:e}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Parse a procedure file's text (format in the module docs).
    pub fn parse(text: &str) -> Result<Self, ProcedureError> {
        let file: File = toml_file::parse(FILE, text)?;
        let p = Self {
            points: file
                .point
                .into_iter()
                .map(|t| TestPoint {
                    label: t.label,
                    kind: t.kind,
                    rate_deg_s: vector(&t.rate_deg_s),
                    force_g: vector(&t.force_g),
                })
                .collect(),
            samples_per_point: file.samples_per_point,
            repeats: file.repeats,
        };
        p.validate()?;
        Ok(p)
    }

    /// Read a procedure file.
    pub fn load(path: &Path) -> Result<Self, ProcedureError> {
        Self::parse(&toml_file::read_text(path)?)
    }

    /// The procedure as a file's text (so the paper's schedule can be dumped and edited).
    pub fn to_toml(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# mimu turntable procedure; rates in deg/s, forces in g, body frame"
        );
        let _ = writeln!(s, "samples_per_point = {}", self.samples_per_point);
        let _ = writeln!(s, "repeats = {}", self.repeats);
        for p in &self.points {
            let v = |v: &Vector3<f64>| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
            // A TOML string, not Rust's `{:?}`: that writes `\u{301}`, which TOML refuses.
            let label = toml::Value::String(p.label.clone());
            let _ = write!(
                s,
                "\n[[point]]\nlabel = {label}\nkind = \"{}\"\nrate_deg_s = {}\nforce_g = {}\n",
                p.kind.name(),
                v(&p.rate_deg_s),
                v(&p.force_g)
            );
        }
        s
    }
}

impl Default for Procedure {
    fn default() -> Self {
        Self::paper()
    }
}

/// Why a label cannot be written to a record, if it cannot.
pub fn label_problem(label: &str) -> Option<&'static str> {
    if label.trim().is_empty() {
        Some("empty label")
    } else if label.contains([',', '@']) || label.chars().any(char::is_control) {
        Some("a label may not contain ',', '@', a line break or another control character")
    } else if label.starts_with('#') {
        Some("a label may not start with '#' (the line would be a comment)")
    } else if label != label.trim() {
        Some("a label may not start or end with white space")
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_schedule_has_the_papers_counts() {
        let p = Procedure::paper();
        let rate = p
            .points
            .iter()
            .filter(|q| q.kind == PointKind::Rate)
            .count();
        let stat = p
            .points
            .iter()
            .filter(|q| q.kind == PointKind::Static)
            .count();
        let pos = p
            .points
            .iter()
            .filter(|q| q.kind == PointKind::Position)
            .count();
        assert_eq!(rate, 2 * (9 + 9 + 11) + 1);
        assert_eq!(stat, 3);
        assert_eq!(pos, 33);
        p.validate().unwrap();
    }

    #[test]
    fn x_down_at_zero_reads_minus_one_g_on_x() {
        let f = position_force_g(0, 1, 0.0);
        assert_eq!(f, Vector3::new(-1.0, 0.0, 0.0));
        let f = position_force_g(0, 1, 180.0);
        assert_eq!(f, Vector3::new(1.0, 0.0, 0.0));
        // All positions of one set-up lie in the plane normal to the turning axis.
        for a in PAPER_ANGLES_DEG {
            assert!(position_force_g(0, 1, a).y.abs() < 1e-15);
            assert!((position_force_g(0, 1, a).norm() - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn procedure_file_round_trips() {
        let mut p = Procedure::paper();
        p.samples_per_point = 7;
        p.repeats = 2;
        let back = Procedure::parse(&p.to_toml()).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn bad_procedure_file_names_the_key() {
        let text =
            "[[point]]\nlabel = \"a\"\nkind = \"spin\"\nrate_deg_s = [0,0,0]\nforce_g = [0,0,1]\n";
        let e = Procedure::parse(text).unwrap_err().to_string();
        assert!(e.contains("point[0].kind"), "{e}");
        let text =
            "[[point]]\nlabel = \"a\"\nkind = \"rate\"\nrate_deg_s = [0,0]\nforce_g = [0,0,1]\n";
        let e = Procedure::parse(text).unwrap_err().to_string();
        assert!(e.contains("point[0].rate_deg_s"), "{e}");
        let text = "[[point]]\nlabel = \"a@2\"\nkind = \"rate\"\nrate_deg_s = [0,0,1]\nforce_g = [0,0,1]\n";
        let e = Procedure::parse(text).unwrap_err().to_string();
        assert!(e.contains("point[0].label"), "{e}");
    }
}
