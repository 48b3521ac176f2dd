//! What the three TOML files (coefficients, procedure, simulated truth) share: reading
//! through serde so that every refusal names its key path (`gyro.k[1][2]`,
//! `point[3].kind`) and, where the parser knows it, its line; finite numbers, 3-vectors
//! and row-major 3×3 matrices; and the one error type of the three.

use crate::model::{ModelError, TraditionalModel};
use nalgebra::{Matrix3, Vector3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;
use toml::{Spanned, Table, Value};

/// Errors reading, checking or writing one of the TOML files. The file's kind
/// (`coefficient file`, `procedure file`, `truth file`) starts every message, since
/// callers pass the error on as it is.
#[derive(Debug, Error)]
pub enum TomlError {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("cannot write {path}")]
    Write {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("{file}{}: not valid TOML: {problem}", at_line(*line))]
    Syntax {
        /// Which file (`coefficient file`, …).
        file: &'static str,
        /// 1-based line of the fault, where the parser gives one.
        line: Option<usize>,
        /// The parser's message.
        problem: String,
    },
    /// A required key is absent.
    #[error("{file}: missing key `{key}`{}", at_line(*line))]
    MissingKey {
        /// Which file.
        file: &'static str,
        /// Key path (`traditional.accel.c`).
        key: String,
        /// 1-based line of the table that lacks the key, where known.
        line: Option<usize>,
    },
    /// A key has the wrong type, shape or value.
    #[error("{file}: key `{key}`{}: {problem}", at_line(*line))]
    BadValue {
        /// Which file.
        file: &'static str,
        /// Key path, with indices (`gyro.k[1][2]`, `point[3].kind`).
        key: String,
        /// 1-based line of the value, where known.
        line: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// A traditional `s` matrix cannot be inverted.
    #[error("{file}: key `{key}`{}: the matrix cannot be inverted", at_line(*line))]
    Singular {
        /// Which file.
        file: &'static str,
        /// Key path of the matrix (`traditional.gyro.s`).
        key: String,
        /// 1-based line of the matrix.
        line: Option<usize>,
        /// The determinant check that failed.
        #[source]
        source: ModelError,
    },
}

impl TomlError {
    /// A value refused by a check after parsing.
    pub(crate) fn bad(
        file: &'static str,
        key: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        TomlError::BadValue {
            file,
            key: key.into(),
            line: None,
            problem: problem.into(),
        }
    }

    /// The key path at fault, if the error is about one key.
    pub fn key(&self) -> Option<&str> {
        match self {
            TomlError::MissingKey { key, .. }
            | TomlError::BadValue { key, .. }
            | TomlError::Singular { key, .. } => Some(key),
            _ => None,
        }
    }

    /// The 1-based line at fault, where known.
    pub fn line(&self) -> Option<usize> {
        match self {
            TomlError::Syntax { line, .. }
            | TomlError::MissingKey { line, .. }
            | TomlError::BadValue { line, .. }
            | TomlError::Singular { line, .. } => *line,
            _ => None,
        }
    }
}

fn at_line(line: Option<usize>) -> String {
    line.map(|l| format!(" (line {l})")).unwrap_or_default()
}

/// 1-based line of byte `offset` of `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The file's text.
pub(crate) fn read_text(path: &Path) -> Result<String, TomlError> {
    std::fs::read_to_string(path).map_err(|source| TomlError::Read {
        path: path.display().to_string(),
        source,
    })
}

/// Deserialize `text`, naming the key path and line of any refusal.
pub(crate) fn parse<T: DeserializeOwned>(file: &'static str, text: &str) -> Result<T, TomlError> {
    serde_path_to_error::deserialize(toml::Deserializer::new(text)).map_err(|e| {
        // `Spanned` values add a private segment to the path; the file has no such key.
        let path = e
            .path()
            .to_string()
            .replace(".$__serde_spanned_private_value", "");
        let inner = e.into_inner();
        let line = inner.span().map(|s| line_of(text, s.start));
        let problem = inner.message().trim_end().replace('\n', "; ");
        // serde reports an absent field as "missing field `name`" at the table's path.
        let missing = problem
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'));
        match (missing, path.as_str()) {
            (Some(field), table) => TomlError::MissingKey {
                file,
                key: match table {
                    "." => field.into(),
                    _ => format!("{table}.{field}"),
                },
                line,
            },
            (None, ".") => TomlError::Syntax {
                file,
                line,
                problem,
            },
            (None, _) => TomlError::BadValue {
                file,
                key: path,
                line,
                problem,
            },
        }
    })
}

/// `table` as a file's text, refusing any non-finite number (it never reaches a file).
pub(crate) fn to_text(file: &'static str, table: &Table) -> Result<String, TomlError> {
    check_finite(file, table)?;
    toml::to_string(table).map_err(|e| TomlError::bad(file, "<root>", e.to_string()))
}

/// Refuse a table holding NaN or an infinity anywhere, naming its key path.
fn check_finite(file: &'static str, table: &Table) -> Result<(), TomlError> {
    fn walk(file: &'static str, v: &Value, key: &str) -> Result<(), TomlError> {
        match v {
            Value::Float(f) if !f.is_finite() => Err(TomlError::bad(
                file,
                key,
                format!("refusing to write a non-finite number ({f})"),
            )),
            Value::Array(a) => a
                .iter()
                .enumerate()
                .try_for_each(|(i, e)| walk(file, e, &format!("{key}[{i}]"))),
            Value::Table(t) => t
                .iter()
                .try_for_each(|(k, e)| walk(file, e, &format!("{key}.{k}"))),
            _ => Ok(()),
        }
    }
    table.iter().try_for_each(|(k, v)| walk(file, v, k))
}

/// A number that reads only if finite (NaN and ±inf are refused with their key).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub(crate) struct Finite(pub f64);

impl TryFrom<f64> for Finite {
    type Error = String;
    fn try_from(x: f64) -> Result<Self, String> {
        if x.is_finite() {
            Ok(Finite(x))
        } else {
            Err(format!("not a finite number ({x})"))
        }
    }
}

impl From<Finite> for f64 {
    fn from(x: Finite) -> f64 {
        x.0
    }
}

/// A 3-vector as written: `[x, y, z]` (exactly three numbers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Finite>")]
pub(crate) struct Vec3(pub [Finite; 3]);

/// A 3×3 matrix as written, row-major: `[[r1], [r2], [r3]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Vec3>")]
pub(crate) struct Mat3(pub [Vec3; 3]);

/// Serde reads a fixed-size array from a longer TOML array without a word, hence the
/// length check through a `Vec`.
fn three<T: Copy>(items: Vec<T>) -> Result<[T; 3], String> {
    <[T; 3]>::try_from(items.as_slice())
        .map_err(|_| format!("expected 3 elements, found {}", items.len()))
}

impl TryFrom<Vec<Finite>> for Vec3 {
    type Error = String;
    fn try_from(items: Vec<Finite>) -> Result<Self, String> {
        three(items).map(Vec3)
    }
}

impl TryFrom<Vec<Vec3>> for Mat3 {
    type Error = String;
    fn try_from(rows: Vec<Vec3>) -> Result<Self, String> {
        three(rows).map(Mat3)
    }
}

/// The vector of a file's `[x, y, z]`.
pub(crate) fn vector(v: &Vec3) -> Vector3<f64> {
    Vector3::from_fn(|i, _| v.0[i].0)
}

/// The matrix of a file's rows.
pub(crate) fn matrix(m: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m.0[r].0[c].0)
}

/// A vector as a file writes it.
pub(crate) fn vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3(std::array::from_fn(|i| Finite(v[i])))
}

/// A matrix as a file writes it (row-major).
pub(crate) fn mat3(m: &Matrix3<f64>) -> Mat3 {
    Mat3(std::array::from_fn(|r| vec3(&m.row(r).transpose())))
}

/// The traditional model `N = s x + c` of a file's `s` and `c`, refused with the key
/// and line of `s` when `s` cannot be inverted.
pub(crate) fn traditional(
    file: &'static str,
    text: &str,
    key: &str,
    s: &Spanned<Mat3>,
    c: &Vec3,
) -> Result<TraditionalModel, TomlError> {
    let model = TraditionalModel {
        s: matrix(s.get_ref()),
        c: vector(c),
    };
    model.to_direct().map_err(|source| TomlError::Singular {
        file,
        key: key.into(),
        line: Some(line_of(text, s.span().start)),
        source,
    })?;
    Ok(model)
}
