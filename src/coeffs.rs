//! The coefficient file (TOML, `mimu-coefficients/1`, contracts.md §2): read, validate,
//! write.
//!
//! Units are those of the calibration domain: the direct gyro model gives °/s, the
//! direct accelerometer model gives g; raw outputs `N` are the sensor's own units.
//! Matrices are row-major `[[r1], [r2], [r3]]`.

use crate::model::{DirectModel, Imu, ModelError, TraditionalModel};
use crate::sensor::FullScale;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;
use thiserror::Error;
use toml::{Table, Value};

/// The value of the `format` key this version writes and reads.
pub const FORMAT: &str = "mimu-coefficients/1";

/// Errors reading a coefficient file. Every variant names the key at fault.
#[derive(Debug, Error)]
pub enum CoeffsError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("not valid TOML: {0}")]
    Syntax(String),
    /// A required key is absent.
    #[error("missing key `{0}`")]
    MissingKey(String),
    /// A key has the wrong type or shape.
    #[error("key `{key}`: {problem}")]
    BadValue {
        /// Dotted path of the key, with an index where it applies (`gyro.k[1][2]`).
        key: String,
        /// What is wrong.
        problem: String,
    },
    /// A traditional `s` matrix cannot be inverted.
    #[error("key `{key}`: {source}")]
    Singular {
        /// Dotted path of the matrix.
        key: String,
        /// The determinant check that failed.
        source: ModelError,
    },
}

/// 1σ uncertainties of one triad's direct and traditional estimates, in the units of
/// the coefficients they belong to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadSigma {
    /// σ of each element of the direct `k`.
    pub k: Matrix3<f64>,
    /// σ of the direct bias.
    pub bias: Vector3<f64>,
    /// σ of each element of the traditional `s`.
    pub s: Matrix3<f64>,
    /// σ of the traditional `c`.
    pub c: Vector3<f64>,
}

/// The content of a coefficient file.
#[derive(Debug, Clone, PartialEq)]
pub struct Coefficients {
    /// Direct models (`[gyro]`, `[accel]`).
    pub direct: Imu<DirectModel>,
    /// Traditional models (`[traditional.gyro]`, `[traditional.accel]`).
    pub traditional: Imu<TraditionalModel>,
    /// 1σ uncertainties, written as `k_sigma`, `bias_sigma`, `s_sigma`, `c_sigma` next
    /// to the values; optional on reading.
    pub sigma: Option<Imu<TriadSigma>>,
    /// Full-scale range of the unit the coefficients belong to (`[sensor]`, raw
    /// units): the compensator flags saturation against it. Optional on reading.
    pub full_scale: Option<FullScale>,
    /// Further top-level tables (diagnostics, provenance), kept as they are.
    pub extra: Table,
}

impl Coefficients {
    /// Coefficients whose traditional part is derived from the direct part (for exact,
    /// simulated units).
    pub fn from_direct(direct: Imu<DirectModel>) -> Result<Self, ModelError> {
        Ok(Self {
            traditional: direct.to_traditional()?,
            direct,
            sigma: None,
            full_scale: None,
            extra: Table::new(),
        })
    }

    /// The full scale of the unit: the file's `[sensor]` table, or the paper's unit.
    pub fn full_scale_or_default(&self) -> FullScale {
        self.full_scale.unwrap_or_default()
    }

    /// Read and validate a file.
    pub fn read(path: &Path) -> Result<Self, CoeffsError> {
        let text = std::fs::read_to_string(path).map_err(|source| CoeffsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text)
    }

    /// Parse and validate the text of a file.
    pub fn parse(text: &str) -> Result<Self, CoeffsError> {
        let mut root: Table = text
            .parse()
            .map_err(|e: toml::de::Error| CoeffsError::Syntax(e.to_string()))?;
        match root.get("format") {
            None => return Err(CoeffsError::MissingKey("format".into())),
            Some(Value::String(s)) if s == FORMAT => {}
            Some(other) => {
                return Err(CoeffsError::BadValue {
                    key: "format".into(),
                    problem: format!("expected \"{FORMAT}\", found {other}"),
                })
            }
        }
        let gyro = table(&root, "gyro")?;
        let accel = table(&root, "accel")?;
        let trad = table(&root, "traditional")?;
        let tgyro = table(trad, "traditional.gyro")?;
        let taccel = table(trad, "traditional.accel")?;

        let direct = Imu {
            gyro: DirectModel {
                k: matrix(gyro, "gyro", "k")?,
                bias: vector(gyro, "gyro", "bias")?,
            },
            accel: DirectModel {
                k: matrix(accel, "accel", "k")?,
                bias: vector(accel, "accel", "bias")?,
            },
        };
        let traditional = Imu {
            gyro: TraditionalModel {
                s: matrix(tgyro, "traditional.gyro", "s")?,
                c: vector(tgyro, "traditional.gyro", "c")?,
            },
            accel: TraditionalModel {
                s: matrix(taccel, "traditional.accel", "s")?,
                c: vector(taccel, "traditional.accel", "c")?,
            },
        };
        for (key, model) in [
            ("traditional.gyro.s", &traditional.gyro),
            ("traditional.accel.s", &traditional.accel),
        ] {
            model.to_direct().map_err(|source| CoeffsError::Singular {
                key: key.into(),
                source,
            })?;
        }
        let sigma = read_sigma(gyro, accel, tgyro, taccel)?;
        let full_scale = match root.get("sensor") {
            None => None,
            Some(_) => {
                let sensor = table(&root, "sensor")?;
                Some(FullScale {
                    gyro: vector(sensor, "sensor", "gyro_full_scale")?,
                    accel: vector(sensor, "sensor", "accel_full_scale")?,
                })
            }
        };
        for key in ["format", "gyro", "accel", "traditional", "sensor"] {
            root.remove(key);
        }
        Ok(Self {
            direct,
            traditional,
            sigma,
            full_scale,
            extra: root,
        })
    }

    /// The file's text. Non-finite numbers are refused: they never reach a file.
    pub fn to_toml(&self) -> Result<String, CoeffsError> {
        let mut root = Table::new();
        root.insert("format".into(), Value::String(FORMAT.into()));
        let sig = self.sigma.as_ref();
        let mut gyro = direct_table(&self.direct.gyro, "gyro")?;
        let mut accel = direct_table(&self.direct.accel, "accel")?;
        let mut tgyro = traditional_table(&self.traditional.gyro, "traditional.gyro")?;
        let mut taccel = traditional_table(&self.traditional.accel, "traditional.accel")?;
        if let Some(s) = sig {
            add_sigma(&mut gyro, &mut tgyro, &s.gyro, "gyro")?;
            add_sigma(&mut accel, &mut taccel, &s.accel, "accel")?;
        }
        root.insert("gyro".into(), Value::Table(gyro));
        root.insert("accel".into(), Value::Table(accel));
        let mut trad = Table::new();
        trad.insert("gyro".into(), Value::Table(tgyro));
        trad.insert("accel".into(), Value::Table(taccel));
        root.insert("traditional".into(), Value::Table(trad));
        if let Some(fs) = &self.full_scale {
            let mut sensor = Table::new();
            sensor.insert(
                "gyro_full_scale".into(),
                vector_value(&fs.gyro, "sensor.gyro_full_scale")?,
            );
            sensor.insert(
                "accel_full_scale".into(),
                vector_value(&fs.accel, "sensor.accel_full_scale")?,
            );
            root.insert("sensor".into(), Value::Table(sensor));
        }
        for (k, v) in &self.extra {
            check_finite_value(v, k)?;
            root.insert(k.clone(), v.clone());
        }
        let body = toml::to_string(&root).map_err(|e| CoeffsError::BadValue {
            key: "<root>".into(),
            problem: e.to_string(),
        })?;
        Ok(format!(
            "# mimu coefficient file. Direct model: omega[deg/s] = gyro.k * N + gyro.bias,\n\
             # f[g] = accel.k * N + accel.bias. Traditional: N = s * x + c. Row-major.\n{body}"
        ))
    }

    /// Write the file atomically (an existing file survives a failed write).
    pub fn write(&self, path: &Path) -> Result<(), CoeffsError> {
        let text = self.to_toml()?;
        crate::atomic_file::write_atomic(path, text.as_bytes()).map_err(|source| CoeffsError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

fn table<'a>(parent: &'a Table, key: &str) -> Result<&'a Table, CoeffsError> {
    let short = key.rsplit('.').next().unwrap_or(key);
    match parent.get(short) {
        None => Err(CoeffsError::MissingKey(key.into())),
        Some(Value::Table(t)) => Ok(t),
        Some(_) => Err(CoeffsError::BadValue {
            key: key.into(),
            problem: "expected a table".into(),
        }),
    }
}

fn number(v: &Value, key: &str) -> Result<f64, CoeffsError> {
    let x = match v {
        Value::Float(f) => *f,
        Value::Integer(i) => *i as f64,
        _ => {
            return Err(CoeffsError::BadValue {
                key: key.into(),
                problem: format!("expected a number, found {v}"),
            })
        }
    };
    if !x.is_finite() {
        return Err(CoeffsError::BadValue {
            key: key.into(),
            problem: format!("not a finite number ({x})"),
        });
    }
    Ok(x)
}

fn array3<'a>(v: &'a Value, key: &str) -> Result<&'a [Value], CoeffsError> {
    match v {
        Value::Array(a) if a.len() == 3 => Ok(a),
        Value::Array(a) => Err(CoeffsError::BadValue {
            key: key.into(),
            problem: format!("expected 3 elements, found {}", a.len()),
        }),
        _ => Err(CoeffsError::BadValue {
            key: key.into(),
            problem: "expected an array of 3".into(),
        }),
    }
}

fn required<'a>(t: &'a Table, prefix: &str, key: &str) -> Result<&'a Value, CoeffsError> {
    t.get(key)
        .ok_or_else(|| CoeffsError::MissingKey(format!("{prefix}.{key}")))
}

fn parse_vector(v: &Value, full: &str) -> Result<Vector3<f64>, CoeffsError> {
    let a = array3(v, full)?;
    let mut out = Vector3::zeros();
    for (i, e) in a.iter().enumerate() {
        out[i] = number(e, &format!("{full}[{i}]"))?;
    }
    Ok(out)
}

fn parse_matrix(v: &Value, full: &str) -> Result<Matrix3<f64>, CoeffsError> {
    let rows = array3(v, full)?;
    let mut out = Matrix3::zeros();
    for (r, row) in rows.iter().enumerate() {
        let row_key = format!("{full}[{r}]");
        let cols = array3(row, &row_key)?;
        for (c, e) in cols.iter().enumerate() {
            out[(r, c)] = number(e, &format!("{row_key}[{c}]"))?;
        }
    }
    Ok(out)
}

fn vector(t: &Table, prefix: &str, key: &str) -> Result<Vector3<f64>, CoeffsError> {
    parse_vector(required(t, prefix, key)?, &format!("{prefix}.{key}"))
}

fn matrix(t: &Table, prefix: &str, key: &str) -> Result<Matrix3<f64>, CoeffsError> {
    parse_matrix(required(t, prefix, key)?, &format!("{prefix}.{key}"))
}

fn optional_matrix(
    t: &Table,
    prefix: &str,
    key: &str,
) -> Result<Option<Matrix3<f64>>, CoeffsError> {
    t.get(key)
        .map(|v| parse_matrix(v, &format!("{prefix}.{key}")))
        .transpose()
}

fn optional_vector(
    t: &Table,
    prefix: &str,
    key: &str,
) -> Result<Option<Vector3<f64>>, CoeffsError> {
    t.get(key)
        .map(|v| parse_vector(v, &format!("{prefix}.{key}")))
        .transpose()
}

/// Uncertainties are all-or-nothing: a file either has all eight arrays or none.
fn read_sigma(
    gyro: &Table,
    accel: &Table,
    tgyro: &Table,
    taccel: &Table,
) -> Result<Option<Imu<TriadSigma>>, CoeffsError> {
    let triad =
        |d: &Table, t: &Table, dn: &str, tn: &str| -> Result<Option<TriadSigma>, CoeffsError> {
            let parts = (
                optional_matrix(d, dn, "k_sigma")?,
                optional_vector(d, dn, "bias_sigma")?,
                optional_matrix(t, tn, "s_sigma")?,
                optional_vector(t, tn, "c_sigma")?,
            );
            match parts {
                (Some(k), Some(bias), Some(s), Some(c)) => Ok(Some(TriadSigma { k, bias, s, c })),
                (None, None, None, None) => Ok(None),
                _ => Err(CoeffsError::MissingKey(format!(
                    "{dn}.k_sigma, {dn}.bias_sigma, {tn}.s_sigma and {tn}.c_sigma go together"
                ))),
            }
        };
    match (
        triad(gyro, tgyro, "gyro", "traditional.gyro")?,
        triad(accel, taccel, "accel", "traditional.accel")?,
    ) {
        (Some(gyro), Some(accel)) => Ok(Some(Imu { gyro, accel })),
        (None, None) => Ok(None),
        _ => Err(CoeffsError::MissingKey(
            "uncertainties are given for one triad but not the other".into(),
        )),
    }
}

fn finite(x: f64, key: &str) -> Result<Value, CoeffsError> {
    if x.is_finite() {
        Ok(Value::Float(x))
    } else {
        Err(CoeffsError::BadValue {
            key: key.into(),
            problem: format!("refusing to write a non-finite number ({x})"),
        })
    }
}

fn vector_value(v: &Vector3<f64>, key: &str) -> Result<Value, CoeffsError> {
    let items = (0..3)
        .map(|i| finite(v[i], &format!("{key}[{i}]")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Value::Array(items))
}

fn matrix_value(m: &Matrix3<f64>, key: &str) -> Result<Value, CoeffsError> {
    let rows = (0..3)
        .map(|r| vector_value(&m.row(r).transpose(), &format!("{key}[{r}]")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Value::Array(rows))
}

fn direct_table(m: &DirectModel, name: &str) -> Result<Table, CoeffsError> {
    let mut t = Table::new();
    t.insert("k".into(), matrix_value(&m.k, &format!("{name}.k"))?);
    t.insert(
        "bias".into(),
        vector_value(&m.bias, &format!("{name}.bias"))?,
    );
    Ok(t)
}

fn traditional_table(m: &TraditionalModel, name: &str) -> Result<Table, CoeffsError> {
    let mut t = Table::new();
    t.insert("s".into(), matrix_value(&m.s, &format!("{name}.s"))?);
    t.insert("c".into(), vector_value(&m.c, &format!("{name}.c"))?);
    Ok(t)
}

fn add_sigma(d: &mut Table, t: &mut Table, s: &TriadSigma, name: &str) -> Result<(), CoeffsError> {
    d.insert(
        "k_sigma".into(),
        matrix_value(&s.k, &format!("{name}.k_sigma"))?,
    );
    d.insert(
        "bias_sigma".into(),
        vector_value(&s.bias, &format!("{name}.bias_sigma"))?,
    );
    let tn = format!("traditional.{name}");
    t.insert(
        "s_sigma".into(),
        matrix_value(&s.s, &format!("{tn}.s_sigma"))?,
    );
    t.insert(
        "c_sigma".into(),
        vector_value(&s.c, &format!("{tn}.c_sigma"))?,
    );
    Ok(())
}

fn check_finite_value(v: &Value, key: &str) -> Result<(), CoeffsError> {
    match v {
        Value::Float(f) if !f.is_finite() => Err(CoeffsError::BadValue {
            key: key.into(),
            problem: format!("refusing to write a non-finite number ({f})"),
        }),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, e)| check_finite_value(e, &format!("{key}[{i}]"))),
        Value::Table(t) => t
            .iter()
            .try_for_each(|(k, e)| check_finite_value(e, &format!("{key}.{k}"))),
        _ => Ok(()),
    }
}
