//! The coefficient file (TOML, `mimu-coefficients/1`, docs/formats.md §2): read, validate,
//! write.
//!
//! Units are those of the calibration domain: the direct gyro model gives °/s, the
//! direct accelerometer model gives g; raw outputs `N` are the sensor's own units.
//! Matrices are row-major `[[r1], [r2], [r3]]`.

use crate::model::{DirectModel, Imu, ModelError, Sensor, TraditionalModel};
use crate::sensor::FullScale;
use crate::toml_file::{self, mat3, matrix, vec3, vector, Mat3, TomlError, Vec3};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;
use toml::{Spanned, Table};

/// The value of the `format` key this version writes and reads.
pub const FORMAT: &str = "mimu-coefficients/1";

/// The file's kind, as error messages name it.
const FILE: &str = "coefficient file";

/// Errors reading or writing a coefficient file: the TOML files' shared error, which
/// names the key (and the line where known).
pub type CoeffsError = TomlError;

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

/// The file as written (docs/formats.md §2); unknown keys are ignored by serde and the
/// unknown top-level tables kept from a second, untyped parse.
#[derive(Serialize, Deserialize)]
struct File {
    format: Spanned<String>,
    gyro: DirectTable,
    accel: DirectTable,
    traditional: TraditionalTables,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    sensor: Option<SensorTable>,
}

/// The top-level keys [`File`] reads; every other one goes to [`Coefficients::extra`].
const KNOWN: [&str; 5] = ["format", "gyro", "accel", "traditional", "sensor"];

#[derive(Serialize, Deserialize)]
#[serde(expecting = "a table with `k` and `bias`")]
struct DirectTable {
    k: Spanned<Mat3>,
    bias: Vec3,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k_sigma: Option<Mat3>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    bias_sigma: Option<Vec3>,
}

#[derive(Serialize, Deserialize)]
#[serde(expecting = "the tables `gyro` and `accel`")]
struct TraditionalTables {
    gyro: TraditionalTable,
    accel: TraditionalTable,
}

#[derive(Serialize, Deserialize)]
#[serde(expecting = "a table with `s` and `c`")]
struct TraditionalTable {
    s: Spanned<Mat3>,
    c: Vec3,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    s_sigma: Option<Mat3>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    c_sigma: Option<Vec3>,
}

#[derive(Serialize, Deserialize)]
#[serde(expecting = "a table with `gyro_full_scale` and `accel_full_scale`")]
struct SensorTable {
    gyro_full_scale: Vec3,
    accel_full_scale: Vec3,
}

impl Coefficients {
    /// An identifier of the coefficient values (64-bit FNV-1a over the bits of every
    /// `k`, `bias`, `s` and `c`, in file order): the same values give the same id
    /// whatever the file's formatting, uncertainties or comments. Never 0 (0 on the
    /// wire means "no coefficients", a relay).
    pub fn id(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |x: f64| {
            for b in x.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        for d in [&self.direct.gyro, &self.direct.accel] {
            d.k.transpose()
                .iter()
                .chain(d.bias.iter())
                .for_each(|&x| eat(x));
        }
        for t in [&self.traditional.gyro, &self.traditional.accel] {
            t.s.transpose()
                .iter()
                .chain(t.c.iter())
                .for_each(|&x| eat(x));
        }
        h.max(1)
    }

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
        Self::parse(&toml_file::read_text(path)?)
    }

    /// Parse and validate the text of a file.
    pub fn parse(text: &str) -> Result<Self, CoeffsError> {
        let file: File = toml_file::parse(FILE, text)?;
        if file.format.get_ref() != FORMAT {
            return Err(TomlError::BadValue {
                file: FILE,
                key: "format".into(),
                line: Some(toml_file::line_of(text, file.format.span().start)),
                problem: format!("expected \"{FORMAT}\", found {:?}", file.format.get_ref()),
            });
        }
        let t = &file.traditional;
        let direct_model = |d: &DirectTable| DirectModel {
            k: matrix(d.k.get_ref()),
            bias: vector(&d.bias),
        };
        let traditional =
            |key: &str, t: &TraditionalTable| toml_file::traditional(FILE, text, key, &t.s, &t.c);
        let mut extra: Table = text
            .parse()
            .map_err(|e: toml::de::Error| TomlError::bad(FILE, "<root>", e.message()))?;
        extra.retain(|k, _| !KNOWN.contains(&k));
        let coeffs = Self {
            direct: Imu {
                gyro: direct_model(&file.gyro),
                accel: direct_model(&file.accel),
            },
            traditional: Imu {
                gyro: traditional("traditional.gyro.s", &t.gyro)?,
                accel: traditional("traditional.accel.s", &t.accel)?,
            },
            sigma: read_sigma(&file)?,
            full_scale: file.sensor.as_ref().map(|s| FullScale {
                gyro: vector(&s.gyro_full_scale),
                accel: vector(&s.accel_full_scale),
            }),
            extra,
        };
        coeffs.check_direct(Sensor::Gyro, text, &file.gyro)?;
        coeffs.check_direct(Sensor::Accel, text, &file.accel)?;
        Ok(coeffs)
    }

    /// Refuse a direct `k` no sensor has (ill-conditioned, mapping the full scale
    /// beyond any sensor's range) or one that disagrees with the triad's traditional
    /// `s`, naming the key and its line.
    fn check_direct(
        &self,
        sensor: Sensor,
        text: &str,
        table: &DirectTable,
    ) -> Result<(), CoeffsError> {
        let (direct, traditional, full_scale) = match sensor {
            Sensor::Gyro => (
                &self.direct.gyro,
                &self.traditional.gyro,
                self.full_scale_or_default().gyro,
            ),
            Sensor::Accel => (
                &self.direct.accel,
                &self.traditional.accel,
                self.full_scale_or_default().accel,
            ),
        };
        let key = format!("{}.k", sensor.name());
        let other = format!("traditional.{}.s", sensor.name());
        direct
            .check_plausible(sensor, &full_scale, "k")
            .and_then(|()| direct.check_consistent(traditional, "k", &other))
            .map_err(|e| TomlError::BadValue {
                file: FILE,
                line: Some(toml_file::line_of(text, table.k.span().start)),
                key,
                problem: e.to_string(),
            })
    }

    /// The file's text. Non-finite numbers are refused: they never reach a file.
    pub fn to_toml(&self) -> Result<String, CoeffsError> {
        let sigma = |f: fn(&Imu<TriadSigma>) -> &TriadSigma| self.sigma.as_ref().map(f);
        let direct = |m: &DirectModel, s: Option<&TriadSigma>| DirectTable {
            k: Spanned::new(0..0, mat3(&m.k)),
            bias: vec3(&m.bias),
            k_sigma: s.map(|s| mat3(&s.k)),
            bias_sigma: s.map(|s| vec3(&s.bias)),
        };
        let traditional = |m: &TraditionalModel, s: Option<&TriadSigma>| TraditionalTable {
            s: Spanned::new(0..0, mat3(&m.s)),
            c: vec3(&m.c),
            s_sigma: s.map(|s| mat3(&s.s)),
            c_sigma: s.map(|s| vec3(&s.c)),
        };
        let file = File {
            format: Spanned::new(0..0, FORMAT.into()),
            gyro: direct(&self.direct.gyro, sigma(|s| &s.gyro)),
            accel: direct(&self.direct.accel, sigma(|s| &s.accel)),
            traditional: TraditionalTables {
                gyro: traditional(&self.traditional.gyro, sigma(|s| &s.gyro)),
                accel: traditional(&self.traditional.accel, sigma(|s| &s.accel)),
            },
            sensor: self.full_scale.map(|fs| SensorTable {
                gyro_full_scale: vec3(&fs.gyro),
                accel_full_scale: vec3(&fs.accel),
            }),
        };
        let mut root =
            Table::try_from(&file).map_err(|e| TomlError::bad(FILE, "<root>", e.to_string()))?;
        root.extend(self.extra.iter().map(|(k, v)| (k.clone(), v.clone())));
        Ok(format!(
            "# mimu coefficient file. Direct model: omega[deg/s] = gyro.k * N + gyro.bias,\n\
             # f[g] = accel.k * N + accel.bias. Traditional: N = s * x + c. Row-major.\n{}",
            toml_file::to_text(FILE, &root)?
        ))
    }

    /// Write the file atomically (an existing file survives a failed write).
    pub fn write(&self, path: &Path) -> Result<(), CoeffsError> {
        let text = self.to_toml()?;
        crate::atomic_file::write_atomic(path, text.as_bytes()).map_err(|source| TomlError::Write {
            path: path.display().to_string(),
            source,
        })
    }
}

/// Uncertainties are all-or-nothing: a file either has all eight arrays or none.
fn read_sigma(file: &File) -> Result<Option<Imu<TriadSigma>>, CoeffsError> {
    let triad = |name: &str, d: &DirectTable, t: &TraditionalTable| match (
        &d.k_sigma,
        &d.bias_sigma,
        &t.s_sigma,
        &t.c_sigma,
    ) {
        (Some(k), Some(bias), Some(s), Some(c)) => Ok(Some(TriadSigma {
            k: matrix(k),
            bias: vector(bias),
            s: matrix(s),
            c: vector(c),
        })),
        (None, None, None, None) => Ok(None),
        _ => Err(TomlError::bad(
            FILE,
            format!("{name}.k_sigma"),
            format!(
                "{name}.k_sigma, {name}.bias_sigma, traditional.{name}.s_sigma and \
                     traditional.{name}.c_sigma go together: give all four or none"
            ),
        )),
    };
    let t = &file.traditional;
    match (
        triad("gyro", &file.gyro, &t.gyro)?,
        triad("accel", &file.accel, &t.accel)?,
    ) {
        (Some(gyro), Some(accel)) => Ok(Some(Imu { gyro, accel })),
        (None, None) => Ok(None),
        (None, Some(_)) => Err(TomlError::bad(
            FILE,
            "gyro.k_sigma",
            "uncertainties are given for accel but not for gyro",
        )),
        (Some(_), None) => Err(TomlError::bad(
            FILE,
            "accel.k_sigma",
            "uncertainties are given for gyro but not for accel",
        )),
    }
}
