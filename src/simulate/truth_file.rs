//! A simulated unit's truth as a TOML file (`mimu simulate --truth FILE`), so that the
//! simulator's error model is configurable without code:
//!
//! ```toml
//! [gyro]                    # N = s * omega + c, raw units per deg/s
//! s = [[1.008, 0.006, -0.009], [-0.005, 0.989, 0.008], [0.007, -0.004, 1.006]]
//! c = [0.5, -0.4, 0.6]      # bias, raw units
//! noise_sigma = [0.05, 0.05, 0.2]   # white noise per sample, raw units
//! quantum = [0.01, 0.01, 0.1]       # output LSB, raw units (0 = none)
//! range = [300, 300, 3600]          # outputs clamp at ±range, raw units
//!
//! [accel]                   # N = s * f + c, raw units per g
//! # the same five keys
//! ```
//!
//! `s` and `c` are required; the other keys default to no noise, no quantization and
//! no saturation. `mimu simulate --write-truth FILE` writes the default unit.

use super::truth::{ImuTruth, TriadTruth};
use crate::model::TraditionalModel;
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write;
use std::path::Path;
use thiserror::Error;
use toml::{Table, Value};

/// Errors reading a truth file; each names the key.
#[derive(Debug, Error)]
pub enum TruthFileError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not valid TOML.
    #[error("truth file is not valid TOML: {0}")]
    Syntax(String),
    /// A required key is missing.
    #[error("truth file: missing key `{0}`")]
    MissingKey(String),
    /// A key has a wrong value.
    #[error("truth file: key `{key}`: {problem}")]
    BadValue {
        /// The key, e.g. `gyro.s[1][2]`.
        key: String,
        /// What is wrong.
        problem: String,
    },
}

fn bad(key: &str, problem: impl Into<String>) -> TruthFileError {
    TruthFileError::BadValue {
        key: key.into(),
        problem: problem.into(),
    }
}

fn number(v: &Value, key: &str) -> Result<f64, TruthFileError> {
    let x = match v {
        Value::Float(f) => *f,
        Value::Integer(i) => *i as f64,
        other => return Err(bad(key, format!("expected a number, found {other}"))),
    };
    if x.is_nan() {
        return Err(bad(key, "NaN"));
    }
    Ok(x)
}

fn vector(v: &Value, key: &str) -> Result<Vector3<f64>, TruthFileError> {
    match v {
        Value::Array(a) if a.len() == 3 => {
            let mut out = Vector3::zeros();
            for (i, e) in a.iter().enumerate() {
                out[i] = number(e, &format!("{key}[{i}]"))?;
            }
            Ok(out)
        }
        _ => Err(bad(key, "expected an array of 3 numbers")),
    }
}

fn matrix(v: &Value, key: &str) -> Result<Matrix3<f64>, TruthFileError> {
    match v {
        Value::Array(rows) if rows.len() == 3 => {
            let mut out = Matrix3::zeros();
            for (r, row) in rows.iter().enumerate() {
                let row = vector(row, &format!("{key}[{r}]"))?;
                out.set_row(r, &row.transpose());
            }
            Ok(out)
        }
        _ => Err(bad(key, "expected 3 rows of 3 numbers")),
    }
}

fn triad(root: &Table, name: &str) -> Result<TriadTruth, TruthFileError> {
    let t = match root.get(name) {
        Some(Value::Table(t)) => t,
        Some(_) => return Err(bad(name, "expected a table")),
        None => return Err(TruthFileError::MissingKey(name.into())),
    };
    let key = |k: &str| format!("{name}.{k}");
    let get = |k: &str| t.get(k).ok_or_else(|| TruthFileError::MissingKey(key(k)));
    let s = matrix(get("s")?, &key("s"))?;
    let c = vector(get("c")?, &key("c"))?;
    if s.iter().chain(c.iter()).any(|x| !x.is_finite()) {
        return Err(bad(&key("s"), "s and c must be finite"));
    }
    let model = TraditionalModel { s, c };
    model
        .to_direct()
        .map_err(|e| bad(&key("s"), e.to_string()))?;
    let optional = |k: &str, default: f64| -> Result<Vector3<f64>, TruthFileError> {
        let v = match t.get(k) {
            Some(v) => vector(v, &key(k))?,
            None => Vector3::repeat(default),
        };
        if v.iter()
            .any(|x| *x < 0.0 || (k != "range" && !x.is_finite()))
        {
            return Err(bad(&key(k), "must be finite and not negative"));
        }
        Ok(v)
    };
    let truth = TriadTruth {
        model,
        noise_sigma: optional("noise_sigma", 0.0)?,
        quantum: optional("quantum", 0.0)?,
        range: optional("range", f64::INFINITY)?,
    };
    if truth.range.iter().any(|r| *r <= 0.0) {
        return Err(bad(&key("range"), "must be positive"));
    }
    Ok(truth)
}

/// Parse a truth file's text.
pub fn parse(text: &str) -> Result<ImuTruth, TruthFileError> {
    let root: Table = text
        .parse()
        .map_err(|e: toml::de::Error| TruthFileError::Syntax(e.to_string()))?;
    Ok(ImuTruth {
        gyro: triad(&root, "gyro")?,
        accel: triad(&root, "accel")?,
    })
}

/// Read a truth file.
pub fn load(path: &Path) -> Result<ImuTruth, TruthFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| TruthFileError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse(&text)
}

/// The truth as a file's text (`range` is left out when every axis is unlimited).
pub fn to_toml(truth: &ImuTruth) -> String {
    let mut out =
        String::from("# mimu simulated unit: N = s * x + c (x in deg/s or g), raw units\n");
    let v = |v: &Vector3<f64>| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
    for (name, t) in [("gyro", &truth.gyro), ("accel", &truth.accel)] {
        let m = &t.model.s;
        let rows: Vec<String> = (0..3)
            .map(|r| v(&m.row(r).transpose().into_owned()))
            .collect();
        let _ = writeln!(out, "\n[{name}]");
        let _ = writeln!(out, "s = [{}]", rows.join(", "));
        let _ = writeln!(out, "c = {}", v(&t.model.c));
        let _ = writeln!(out, "noise_sigma = {}", v(&t.noise_sigma));
        let _ = writeln!(out, "quantum = {}", v(&t.quantum));
        if t.range.iter().any(|r| r.is_finite()) {
            let _ = writeln!(out, "range = {}", v(&t.range));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_unit_round_trips() {
        let t = ImuTruth::default_unit();
        assert_eq!(parse(&to_toml(&t)).unwrap(), t);
        let exact = t.without_imperfections();
        assert_eq!(parse(&to_toml(&exact)).unwrap(), exact);
    }

    #[test]
    fn bad_truth_file_names_the_key() {
        let text = to_toml(&ImuTruth::default_unit());
        let e = parse(&text.replace("noise_sigma = [0.001", "noise_sigma = [-0.001"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("accel.noise_sigma"), "{e}");
        let cut = text.find("[accel]").unwrap();
        let e = parse(&text[..cut]).unwrap_err().to_string();
        assert!(e.contains("`accel`"), "{e}");
    }
}
