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
use crate::toml_file::{self, vector, Mat3, TomlError, Vec3};
use nalgebra::Vector3;
use serde::Deserialize;
use std::fmt::Write;
use std::path::Path;
use toml::Spanned;

/// The file's kind, as error messages name it.
const FILE: &str = "truth file";

/// Errors reading a truth file: the TOML files' shared error, which names the key and
/// the line where known.
pub type TruthFileError = TomlError;

/// A truth file as written (module docs).
#[derive(Deserialize)]
struct File {
    gyro: TriadTable,
    accel: TriadTable,
}

/// `[gyro]` or `[accel]`.
#[derive(Deserialize)]
#[serde(expecting = "a table with `s` and `c`")]
struct TriadTable {
    s: Spanned<Mat3>,
    c: Vec3,
    noise_sigma: Option<Vec3>,
    quantum: Option<Vec3>,
    /// Not [`Vec3`]: `inf` is a valid range (no saturation).
    range: Option<Spanned<Vec<f64>>>,
}

fn triad(text: &str, name: &str, t: &TriadTable) -> Result<TriadTruth, TruthFileError> {
    let key = |k: &str| format!("{name}.{k}");
    let model = toml_file::traditional(FILE, text, &key("s"), &t.s, &t.c)?;
    let not_negative = |k: &str, v: &Option<Vec3>| match v.as_ref().map(vector) {
        Some(v) if v.iter().any(|x| *x < 0.0) => Err(TomlError::bad(
            FILE,
            key(k),
            "must be finite and not negative",
        )),
        v => Ok(v.unwrap_or_else(Vector3::zeros)),
    };
    let range = match &t.range {
        None => Vector3::repeat(f64::INFINITY),
        // NaN is not positive either.
        Some(r)
            if r.get_ref().len() != 3 || r.get_ref().iter().any(|x| x.is_nan() || *x <= 0.0) =>
        {
            return Err(TomlError::BadValue {
                file: FILE,
                key: key("range"),
                line: Some(toml_file::line_of(text, r.span().start)),
                problem: "expected 3 positive numbers (inf: no saturation)".into(),
            })
        }
        Some(r) => Vector3::from_column_slice(r.get_ref()),
    };
    Ok(TriadTruth {
        model,
        noise_sigma: not_negative("noise_sigma", &t.noise_sigma)?,
        quantum: not_negative("quantum", &t.quantum)?,
        range,
    })
}

/// Parse a truth file's text.
pub fn parse(text: &str) -> Result<ImuTruth, TruthFileError> {
    let file: File = toml_file::parse(FILE, text)?;
    Ok(ImuTruth {
        gyro: triad(text, "gyro", &file.gyro)?,
        accel: triad(text, "accel", &file.accel)?,
    })
}

/// Read a truth file.
pub fn load(path: &Path) -> Result<ImuTruth, TruthFileError> {
    parse(&toml_file::read_text(path)?)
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
