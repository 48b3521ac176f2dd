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
//! g_sensitivity = [[0.12, -0.06, 0.08], [0.05, -0.15, 0.07], [-0.09, 0.06, 0.2]]
//!                           # H: the gyro output gets H * f, raw units per g (gyro only)
//!
//! [accel]                   # N = s * f + c, raw units per g
//! # the same five keys (no g_sensitivity)
//! ```
//!
//! `s` and `c` are required; the other keys default to no noise, no quantization, no
//! saturation and no g-sensitivity. `mimu simulate --write-truth FILE` writes the default unit.
//!
//! A thermal unit ([`ThermalTruth`], `mimu simulate --thermal`) adds, optionally, the
//! temperature terms of each triad's traditional model and its temperature sensor:
//!
//! ```toml
//! [gyro.thermal]            # N = (s + sum_j s_j dT^j) x + (c + sum_j c_j dT^j)
//! t_ref_c = 25.0            # dT = T - t_ref_c, °C; [gyro] s and c hold at t_ref_c
//! s = [S1, S2]              # 3x3 row-major per °C^j, j = 1 ..= degree (1 to 3)
//! c = [c1, c2]              # 3-vectors, raw units per °C^j
//!
//! [temperature_sensor]      # what the record's temp_c reads
//! noise_sigma_c = 0.02      # white noise, °C
//! lag_s = 2.0               # first-order lag behind the die temperature, s
//! quantum_c = 0.01          # LSB, °C (0 = none)
//! ```
//!
//! [`parse`] (the unit at one temperature) ignores these tables and reads the unit at
//! `t_ref_c`; [`parse_thermal`] reads them (a file without them is a unit independent
//! of temperature with the default sensor's keys at 0: a perfect sensor).

use super::thermal::{TemperatureSensor, ThermalTruth};
use super::truth::{ImuTruth, TriadTruth};
use crate::thermal::{TemperatureTerms, MAX_DEGREE};
use crate::toml_file::{self, matrix, vector, Finite, Mat3, TomlError, Vec3};
use nalgebra::{Matrix3, Vector3};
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
    temperature_sensor: Option<SensorTable>,
}

/// `[gyro.thermal]` or `[accel.thermal]`.
#[derive(Deserialize)]
#[serde(expecting = "a table with `t_ref_c`, `s` and `c`")]
struct ThermalTable {
    t_ref_c: Finite,
    s: Spanned<Vec<Mat3>>,
    c: Spanned<Vec<Vec3>>,
}

/// `[temperature_sensor]`.
#[derive(Deserialize)]
#[serde(expecting = "a table with `noise_sigma_c`, `lag_s` and `quantum_c`")]
struct SensorTable {
    noise_sigma_c: Option<Finite>,
    lag_s: Option<Finite>,
    quantum_c: Option<Finite>,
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
    thermal: Option<ThermalTable>,
    /// Gyro only: `H`, raw units per g.
    g_sensitivity: Option<Mat3>,
}

/// `[gyro] g_sensitivity` (zero without it); refused on `[accel]`.
fn g_sensitivity(file: &File) -> Result<Matrix3<f64>, TruthFileError> {
    if file.accel.g_sensitivity.is_some() {
        return Err(TomlError::bad(
            FILE,
            "accel.g_sensitivity",
            "g-sensitivity belongs to the gyro: move it to [gyro]",
        ));
    }
    Ok(file
        .gyro
        .g_sensitivity
        .as_ref()
        .map_or_else(Matrix3::zeros, matrix))
}

/// The checked terms of `[name.thermal]`, if the file has the table.
fn thermal_terms(
    text: &str,
    name: &str,
    t: &Option<ThermalTable>,
) -> Result<Option<TemperatureTerms>, TruthFileError> {
    let Some(t) = t else { return Ok(None) };
    let bad = |k: &str, span: std::ops::Range<usize>, problem: String| TomlError::BadValue {
        file: FILE,
        key: format!("{name}.thermal.{k}"),
        line: Some(toml_file::line_of(text, span.start)),
        problem,
    };
    let degree = t.s.get_ref().len();
    if !(1..=MAX_DEGREE).contains(&degree) {
        return Err(bad(
            "s",
            t.s.span(),
            format!(
                "has {degree} terms; the degree (the number of terms) must be 1 to {MAX_DEGREE}"
            ),
        ));
    }
    if t.c.get_ref().len() != degree {
        return Err(bad(
            "c",
            t.c.span(),
            format!(
                "has {} terms but `s` has {degree}: both hold the terms of degree 1 ..= {degree}",
                t.c.get_ref().len()
            ),
        ));
    }
    Ok(Some(TemperatureTerms {
        t_ref_c: t.t_ref_c.0,
        matrix: t.s.get_ref().iter().map(matrix).collect(),
        vector: t.c.get_ref().iter().map(vector).collect(),
        sigma: None,
        t_range_c: None,
    }))
}

fn sensor(t: &Option<SensorTable>) -> Result<TemperatureSensor, TruthFileError> {
    let Some(t) = t else {
        return Ok(TemperatureSensor::exact());
    };
    let get = |k: &str, v: &Option<Finite>| match v {
        Some(x) if x.0 < 0.0 => Err(TomlError::bad(
            FILE,
            format!("temperature_sensor.{k}"),
            "must be finite and not negative",
        )),
        v => Ok(v.as_ref().map_or(0.0, |x| x.0)),
    };
    Ok(TemperatureSensor {
        noise_sigma_c: get("noise_sigma_c", &t.noise_sigma_c)?,
        lag_s: get("lag_s", &t.lag_s)?,
        quantum_c: get("quantum_c", &t.quantum_c)?,
    })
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
        gyro_g_sensitivity: g_sensitivity(&file)?,
    })
}

/// Read a truth file.
pub fn load(path: &Path) -> Result<ImuTruth, TruthFileError> {
    parse(&toml_file::read_text(path)?)
}

/// Parse a truth file's text with its temperature terms and sensor (module docs).
pub fn parse_thermal(text: &str) -> Result<ThermalTruth, TruthFileError> {
    let file: File = toml_file::parse(FILE, text)?;
    Ok(ThermalTruth {
        base: ImuTruth {
            gyro: triad(text, "gyro", &file.gyro)?,
            accel: triad(text, "accel", &file.accel)?,
            gyro_g_sensitivity: g_sensitivity(&file)?,
        },
        gyro: thermal_terms(text, "gyro", &file.gyro.thermal)?,
        accel: thermal_terms(text, "accel", &file.accel.thermal)?,
        sensor: sensor(&file.temperature_sensor)?,
    })
}

/// Read a thermal truth file.
pub fn load_thermal(path: &Path) -> Result<ThermalTruth, TruthFileError> {
    parse_thermal(&toml_file::read_text(path)?)
}

/// The thermal truth as a file's text: [`to_toml`] of the base, then the thermal
/// tables and the sensor.
pub fn thermal_to_toml(truth: &ThermalTruth) -> String {
    let mut out = to_toml(&truth.base);
    let v = |v: &Vector3<f64>| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
    for (name, terms) in [("gyro", &truth.gyro), ("accel", &truth.accel)] {
        let Some(t) = terms else { continue };
        let s: Vec<String> = t
            .matrix
            .iter()
            .map(|m| {
                let rows: Vec<String> = (0..3)
                    .map(|r| v(&m.row(r).transpose().into_owned()))
                    .collect();
                format!("[{}]", rows.join(", "))
            })
            .collect();
        let c: Vec<String> = t.vector.iter().map(v).collect();
        let _ = writeln!(
            out,
            "\n[{name}.thermal]   # N = (s + sum_j s_j dT^j) x + (c + sum_j c_j dT^j), dT = T - t_ref_c"
        );
        let _ = writeln!(out, "t_ref_c = {:?}", t.t_ref_c);
        let _ = writeln!(out, "s = [{}]", s.join(", "));
        let _ = writeln!(out, "c = [{}]", c.join(", "));
    }
    let sn = &truth.sensor;
    let _ = writeln!(out, "\n[temperature_sensor]   # what temp_c reads, °C");
    let _ = writeln!(out, "noise_sigma_c = {:?}", sn.noise_sigma_c);
    let _ = writeln!(out, "lag_s = {:?}", sn.lag_s);
    let _ = writeln!(out, "quantum_c = {:?}", sn.quantum_c);
    out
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
        let h = &truth.gyro_g_sensitivity;
        if name == "gyro" && *h != Matrix3::zeros() {
            let rows: Vec<String> = (0..3)
                .map(|r| v(&h.row(r).transpose().into_owned()))
                .collect();
            let _ = writeln!(
                out,
                "g_sensitivity = [{}]   # H: raw units per g",
                rows.join(", ")
            );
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
        let g = t.with_g_sensitivity(ImuTruth::typical_g_sensitivity());
        let text = to_toml(&g);
        assert!(text.contains("g_sensitivity = [[0.12"), "{text}");
        assert_eq!(parse(&text).unwrap(), g);
        let e = parse(&text.replace(
            "[accel]",
            "[accel]\ng_sensitivity = [[0,0,0],[0,0,0],[0,0,0]]",
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("accel.g_sensitivity"), "{e}");
    }

    #[test]
    fn thermal_unit_round_trips_and_the_plain_reader_takes_its_base() {
        for d in 1..=3 {
            let t = ThermalTruth::with_degree(d).unwrap();
            let text = thermal_to_toml(&t);
            assert_eq!(parse_thermal(&text).unwrap(), t);
            assert_eq!(parse(&text).unwrap(), t.base);
        }
        let plain = to_toml(&ImuTruth::default_unit());
        let t = parse_thermal(&plain).unwrap();
        assert_eq!((t.gyro, t.accel), (None, None));
        assert_eq!(t.sensor, TemperatureSensor::exact());
    }

    #[test]
    fn bad_thermal_tables_name_the_key() {
        let text = thermal_to_toml(&ThermalTruth::default_unit());
        let cut = text.find("c = [[").unwrap();
        let end = cut + text[cut..].find('\n').unwrap();
        let one = text[..end].rsplit_once(", [").unwrap().0.to_string() + "]" + &text[end..];
        let e = parse_thermal(&one).unwrap_err().to_string();
        assert!(e.contains("gyro.thermal.c"), "{e}");
        let e = parse_thermal(&text.replace("lag_s = 2.0", "lag_s = -2.0"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("temperature_sensor.lag_s"), "{e}");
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
