//! The coefficient file (TOML, `mimu-coefficients/1` and `/2`, docs/formats.md §2):
//! read, validate, write. Format /2 adds temperature terms (`[gyro.thermal]`, …); a file
//! without them is written as /1, so tools that know only /1 keep reading it.
//!
//! Units are those of the calibration domain: the direct gyro model gives °/s, the
//! direct accelerometer model gives g; raw outputs `N` are the sensor's own units.
//! Matrices are row-major `[[r1], [r2], [r3]]`.

use crate::model::{DirectModel, Imu, ModelError, Sensor, TraditionalModel};
use crate::sensor::FullScale;
use crate::thermal::{TemperatureTerms, TermsSigma, TriadThermal, MAX_DEGREE};
use crate::toml_file::{self, mat3, matrix, vec3, vector, Finite, Mat3, TomlError, Vec3};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;
use toml::{Spanned, Table};

/// The `format` of a file without temperature terms.
pub const FORMAT_1: &str = "mimu-coefficients/1";

/// The `format` of a file with temperature terms (`thermal` sub-tables).
pub const FORMAT_2: &str = "mimu-coefficients/2";

/// Smallest `det S(T) / det S(t_ref)` accepted inside the calibrated range: a real
/// unit's scale factors move by well under 1 % over it, so a determinant that shrinks a
/// thousandfold (or changes sign) means terms no sensor has.
const MIN_DET_RATIO: f64 = 1e-3;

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

/// Gyro g-sensitivity: the part of the gyro error proportional to specific force.
///
/// Direct model with it: `ω = K N + G f + b` (°/s), `f` the compensated specific force
/// in g of the same sample (`[accel]` applied first), so run time still needs no
/// inverse. Traditional counterpart: `N = S ω + H f + c`, compensated as
/// `ω = S⁻¹ (N − c − H f)`. Keys `[gyro] g_sensitivity` (°/s per g) and
/// `[traditional.gyro] g_sensitivity` (raw units per g), present together; a file
/// without them means `G = H = 0`. Independent of temperature (a thermal file's `G`
/// holds at every temperature).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GSensitivity {
    /// Direct `G`, °/s per g, row-major: row = gyro axis, column = force axis.
    pub direct: Matrix3<f64>,
    /// Traditional `H`, raw gyro units per g.
    pub traditional: Matrix3<f64>,
    /// 1σ of each element of `G` (`g_sensitivity_sigma`), if known.
    pub direct_sigma: Option<Matrix3<f64>>,
    /// 1σ of each element of `H`, if known.
    pub traditional_sigma: Option<Matrix3<f64>>,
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
    /// Temperature terms of each triad's models (format /2); empty for coefficients
    /// that do not depend on temperature.
    pub thermal: Imu<TriadThermal>,
    /// Gyro g-sensitivity (`g_sensitivity` keys); `None` means zero.
    pub g_sensitivity: Option<GSensitivity>,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    g_sensitivity: Option<Spanned<Mat3>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    g_sensitivity_sigma: Option<Mat3>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    thermal: Option<Spanned<DirectThermal>>,
}

/// `[gyro.thermal]`, `[accel.thermal]`: `k = [K1, …]`, `bias = [b1, …]`.
#[derive(Serialize, Deserialize)]
#[serde(expecting = "a table with `t_ref_c`, `k` and `bias`")]
struct DirectThermal {
    t_ref_c: Finite,
    k: Vec<Mat3>,
    bias: Vec<Vec3>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k_sigma: Option<Vec<Mat3>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    bias_sigma: Option<Vec<Vec3>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    t_range_c: Option<Vec<Finite>>,
}

/// `[traditional.gyro.thermal]`, …: `s = [S1, …]`, `c = [c1, …]`.
#[derive(Serialize, Deserialize)]
#[serde(expecting = "a table with `t_ref_c`, `s` and `c`")]
struct TraditionalThermal {
    t_ref_c: Finite,
    s: Vec<Mat3>,
    c: Vec<Vec3>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    s_sigma: Option<Vec<Mat3>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    c_sigma: Option<Vec<Vec3>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    t_range_c: Option<Vec<Finite>>,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    g_sensitivity: Option<Spanned<Mat3>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    g_sensitivity_sigma: Option<Mat3>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    thermal: Option<Spanned<TraditionalThermal>>,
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
        // Only present terms are hashed, so a /1 file keeps its id.
        for terms in self.all_terms() {
            eat(terms.t_ref_c);
            for (m, v) in terms.matrix.iter().zip(&terms.vector) {
                m.transpose().iter().chain(v.iter()).for_each(|&x| eat(x));
            }
        }
        if let Some(g) = &self.g_sensitivity {
            g.direct
                .transpose()
                .iter()
                .chain(g.traditional.transpose().iter())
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
            thermal: Imu::default(),
            g_sensitivity: None,
            extra: Table::new(),
        })
    }

    /// Whether any model depends on temperature (the file is format /2).
    pub fn is_thermal(&self) -> bool {
        self.all_terms().next().is_some()
    }

    /// Every set of temperature terms present, in file order (gyro direct and
    /// traditional, then accel).
    fn all_terms(&self) -> impl Iterator<Item = &TemperatureTerms> {
        let th = &self.thermal;
        [&th.gyro, &th.accel]
            .into_iter()
            .flat_map(|t| [&t.direct, &t.traditional])
            .flatten()
    }

    /// The direct models at `temp_c` (°C): `K(T)`, `b(T)`; the models as they are
    /// for coefficients without temperature terms.
    pub fn direct_at(&self, temp_c: f64) -> Imu<DirectModel> {
        Imu {
            gyro: self.thermal.gyro.direct_at(&self.direct.gyro, temp_c),
            accel: self.thermal.accel.direct_at(&self.direct.accel, temp_c),
        }
    }

    /// The traditional models at `temp_c` (°C): `S(T)`, `c(T)`.
    pub fn traditional_at(&self, temp_c: f64) -> Imu<TraditionalModel> {
        Imu {
            gyro: self
                .thermal
                .gyro
                .traditional_at(&self.traditional.gyro, temp_c),
            accel: self
                .thermal
                .accel
                .traditional_at(&self.traditional.accel, temp_c),
        }
    }

    /// Both triads compensated by the direct models, in the calibration units: the
    /// specific force first, `f = K_a N_a + b_a` (g), then the rate with the
    /// g-sensitivity, `ω = K_g N_g + G f + b_g` (°/s). `temp_c` (°C) selects `K(T)`,
    /// `b(T)`; `None` uses the models at `t_ref_c`. The f64 definition every kernel
    /// is checked against.
    pub fn compensate_direct(
        &self,
        gyro_raw: &Vector3<f64>,
        accel_raw: &Vector3<f64>,
        temp_c: Option<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let d = temp_c.map_or(self.direct, |t| self.direct_at(t));
        let force_g = d.accel.apply(accel_raw);
        let mut rate_deg_s = d.gyro.apply(gyro_raw);
        if let Some(g) = &self.g_sensitivity {
            rate_deg_s += g.direct * force_g;
        }
        (rate_deg_s, force_g)
    }

    /// Both triads compensated by the traditional models (°/s, g): `f = S_a⁻¹ (N_a −
    /// c_a)`, then `ω = S_g⁻¹ (N_g − c_g − H f)`. Fails where an `S` cannot be inverted.
    pub fn compensate_traditional(
        &self,
        gyro_raw: &Vector3<f64>,
        accel_raw: &Vector3<f64>,
        temp_c: Option<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>), ModelError> {
        let t = temp_c.map_or(self.traditional, |t| self.traditional_at(t));
        let force_g = t.accel.compensate(accel_raw)?;
        let gyro_raw = match &self.g_sensitivity {
            Some(g) => gyro_raw - g.traditional * force_g,
            None => *gyro_raw,
        };
        Ok((t.gyro.compensate(&gyro_raw)?, force_g))
    }

    /// The temperature range every present set of terms was calibrated over, °C (the
    /// intersection), if the file states one.
    pub fn calibrated_range_c(&self) -> Option<[f64; 2]> {
        self.all_terms()
            .filter_map(|t| t.t_range_c)
            .reduce(|[a, b], [c, d]| [a.max(c), b.min(d)])
    }

    /// The temperatures the direct models (`traditional = false`) or the traditional
    /// ones are evaluated at, °C: the intersection of both triads' valid ranges
    /// ([`TemperatureTerms::valid_range_c`]: `t_range_c` widened by
    /// [`crate::thermal::RANGE_MARGIN_C`], or −40 … 85 °C without one); `None` when
    /// neither triad's model of that kind has temperature terms. The reader refuses a
    /// file whose triads' ranges do not overlap, so `lowest <= highest`.
    pub fn valid_range_c(&self, traditional: bool) -> Option<[f64; 2]> {
        let th = &self.thermal;
        [&th.gyro, &th.accel]
            .into_iter()
            .filter_map(|t| {
                if traditional {
                    t.traditional.as_ref()
                } else {
                    t.direct.as_ref()
                }
            })
            .map(TemperatureTerms::valid_range_c)
            .reduce(|[a, b], [c, d]| [a.max(c), b.min(d)])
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
        let format_line = Some(toml_file::line_of(text, file.format.span().start));
        let version_2 = match file.format.get_ref().as_str() {
            FORMAT_1 => false,
            FORMAT_2 => true,
            other => {
                return Err(TomlError::BadValue {
                    file: FILE,
                    key: "format".into(),
                    line: format_line,
                    problem: format!("expected \"{FORMAT_1}\" or \"{FORMAT_2}\", found {other:?}"),
                })
            }
        };
        let thermal = read_thermal(text, &file)?;
        if !version_2 && (thermal.gyro.is_thermal() || thermal.accel.is_thermal()) {
            return Err(TomlError::BadValue {
                file: FILE,
                key: "format".into(),
                line: format_line,
                problem: format!("the file has `thermal` tables, which need format \"{FORMAT_2}\""),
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
            thermal,
            g_sensitivity: read_g_sensitivity(text, &file)?,
            extra,
        };
        coeffs.check_direct(Sensor::Gyro, text, &file.gyro)?;
        coeffs.check_direct(Sensor::Accel, text, &file.accel)?;
        coeffs.check_thermal_range(text, &file)?;
        coeffs.check_ranges_overlap(text, &file)?;
        coeffs.check_g_sensitivity(text, &file)?;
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
        let direct = self.direct.of(sensor);
        let traditional = self.traditional.of(sensor);
        let full_scale = self.full_scale_or_default().of(sensor);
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

    /// Refuse a g-sensitivity no gyro has, naming the key and its line: a `G` whose
    /// rate at the accelerometer's full-scale force exceeds the gyro's own full-scale
    /// rate (`max_i Σ_j |G_ij| f_fs,j` against `max_i Σ_j |K_g,ij| fs_j + |b_i|`;
    /// real units are below 1 °/s per g), or a traditional `H` that is not the direct
    /// `G`'s counterpart, `H = −S_g G` (an element of `G + K_g H` beyond 5 % of the
    /// largest `|G|` plus 0.01 °/s per g: the two describe different gyros, or one has
    /// the other's sign).
    fn check_g_sensitivity(&self, text: &str, file: &File) -> Result<(), CoeffsError> {
        let Some(g) = &self.g_sensitivity else {
            return Ok(());
        };
        let line = |s: Option<&Spanned<Mat3>>| s.map(|s| toml_file::line_of(text, s.span().start));
        let fs = self.full_scale_or_default();
        let reach = |k: &Matrix3<f64>, b: &Vector3<f64>, x: &Vector3<f64>| {
            (0..3)
                .map(|i| (0..3).map(|j| k[(i, j)].abs() * x[j]).sum::<f64>() + b[i].abs())
                .fold(0.0, f64::max)
        };
        let (dg, da) = (&self.direct.gyro, &self.direct.accel);
        let force_fs_g = Vector3::from_fn(|r, _| {
            (0..3)
                .map(|j| da.k[(r, j)].abs() * fs.accel[j])
                .sum::<f64>()
                + da.bias[r].abs()
        });
        let g_reach = reach(&g.direct, &Vector3::zeros(), &force_fs_g);
        let gyro_reach = reach(&dg.k, &dg.bias, &fs.gyro);
        if g_reach.is_nan() || g_reach > gyro_reach {
            return Err(TomlError::BadValue {
                file: FILE,
                key: "gyro.g_sensitivity".into(),
                line: line(file.gyro.g_sensitivity.as_ref()),
                problem: format!(
                    "gives {g_reach:.4e} °/s at the accelerometer's full scale, beyond the                      gyro's own full scale of {gyro_reach:.4e} °/s: no gyro is that sensitive                      to force (real units: under 1 °/s per g); check the units (°/s per g)"
                ),
            });
        }
        const RELATIVE: f64 = 0.05;
        const ABSOLUTE_DEG_S_PER_G: f64 = 0.01;
        let deviation = (g.direct + dg.k * g.traditional).abs().max();
        let allowed = RELATIVE * g.direct.abs().max() + ABSOLUTE_DEG_S_PER_G;
        if deviation.is_nan() || deviation > allowed {
            return Err(TomlError::BadValue {
                file: FILE,
                key: "traditional.gyro.g_sensitivity".into(),
                line: line(file.traditional.gyro.g_sensitivity.as_ref()),
                problem: format!(
                    "is not the counterpart of `gyro.g_sensitivity`: an element of G + k H \
                     is {deviation:.3e} °/s per g, more than {allowed:.3e} (the traditional \
                     H is −s G, raw gyro units per g, with the opposite sign of G)"
                ),
            });
        }
        Ok(())
    }

    /// Refuse triads whose terms of one model kind have valid ranges that do not
    /// overlap: the kernels evaluate both triads at one temperature, clamped to the
    /// intersection ([`Self::valid_range_c`]). Named at the accelerometer's table.
    fn check_ranges_overlap(&self, text: &str, file: &File) -> Result<(), CoeffsError> {
        let th = &self.thermal;
        let t = &file.traditional;
        let kinds = [
            (
                false,
                th.gyro.direct.as_ref(),
                th.accel.direct.as_ref(),
                file.accel.thermal.as_ref().map(|x| x.span()),
                "accel.thermal.t_range_c",
            ),
            (
                true,
                th.gyro.traditional.as_ref(),
                th.accel.traditional.as_ref(),
                t.accel.thermal.as_ref().map(|x| x.span()),
                "traditional.accel.thermal.t_range_c",
            ),
        ];
        for (traditional, gyro, accel, span, key) in kinds {
            let (Some(g), Some(a)) = (gyro, accel) else {
                continue;
            };
            let [lo, hi] = self.valid_range_c(traditional).unwrap_or([0.0, 0.0]);
            if lo > hi {
                let [glo, ghi] = g.valid_range_c();
                let [alo, ahi] = a.valid_range_c();
                return Err(TomlError::BadValue {
                    file: FILE,
                    key: key.into(),
                    line: span.map(|s| toml_file::line_of(text, s.start)),
                    problem: format!(
                        "the accelerometer's terms are valid over {alo} … {ahi} °C and the \
                         gyro's over {glo} … {ghi} °C (each `t_range_c` widened by \
                         {margin} °C, or −40 … 85 °C without one): the ranges do not \
                         overlap, and both triads are compensated at one temperature",
                        margin = crate::thermal::RANGE_MARGIN_C
                    ),
                });
            }
        }
        Ok(())
    }

    /// Refuse temperature terms that make a model unusable inside the range it is used
    /// over: a direct `K(T)` no sensor has, or a traditional `S(T)` that cannot be
    /// inverted, checked at 17 temperatures spanning the terms' valid range
    /// ([`TemperatureTerms::valid_range_c`]: `t_range_c` widened by
    /// [`crate::thermal::RANGE_MARGIN_C`], or −40 … 85 °C, the industrial range, for terms
    /// without a `t_range_c`).
    fn check_thermal_range(&self, text: &str, file: &File) -> Result<(), CoeffsError> {
        let line =
            |span: Option<std::ops::Range<usize>>| span.map(|s| toml_file::line_of(text, s.start));
        let t = &file.traditional;
        let spans = |d: &DirectTable, t: &TraditionalTable| {
            (
                d.thermal.as_ref().map(|x| x.span()),
                t.thermal.as_ref().map(|x| x.span()),
            )
        };
        for (sensor, (d_span, t_span)) in [
            (Sensor::Gyro, spans(&file.gyro, &t.gyro)),
            (Sensor::Accel, spans(&file.accel, &t.accel)),
        ] {
            let th = self.thermal.of(sensor);
            let direct = self.direct.of(sensor);
            let traditional = self.traditional.of(sensor);
            let full_scale = self.full_scale_or_default().of(sensor);
            check_direct_terms(sensor, th, direct, &full_scale, line(d_span))?;
            check_traditional_terms(sensor, th, traditional, line(t_span))?;
        }
        Ok(())
    }

    /// The file's text. Non-finite numbers are refused: they never reach a file.
    pub fn to_toml(&self) -> Result<String, CoeffsError> {
        let sigma = |f: fn(&Imu<TriadSigma>) -> &TriadSigma| self.sigma.as_ref().map(f);
        let format = if self.is_thermal() {
            FORMAT_2
        } else {
            FORMAT_1
        };
        let th = &self.thermal;
        let mut file = File {
            format: Spanned::new(0..0, format.into()),
            gyro: direct_table(&self.direct.gyro, sigma(|s| &s.gyro), &th.gyro),
            accel: direct_table(&self.direct.accel, sigma(|s| &s.accel), &th.accel),
            traditional: TraditionalTables {
                gyro: traditional_table(&self.traditional.gyro, sigma(|s| &s.gyro), &th.gyro),
                accel: traditional_table(&self.traditional.accel, sigma(|s| &s.accel), &th.accel),
            },
            sensor: self.full_scale.map(|fs| SensorTable {
                gyro_full_scale: vec3(&fs.gyro),
                accel_full_scale: vec3(&fs.accel),
            }),
        };
        if let Some(g) = &self.g_sensitivity {
            file.gyro.g_sensitivity = Some(Spanned::new(0..0, mat3(&g.direct)));
            file.gyro.g_sensitivity_sigma = g.direct_sigma.as_ref().map(mat3);
            let t = &mut file.traditional.gyro;
            t.g_sensitivity = Some(Spanned::new(0..0, mat3(&g.traditional)));
            t.g_sensitivity_sigma = g.traditional_sigma.as_ref().map(mat3);
        }
        let mut root =
            Table::try_from(&file).map_err(|e| TomlError::bad(FILE, "<root>", e.to_string()))?;
        root.extend(self.extra.iter().map(|(k, v)| (k.clone(), v.clone())));
        Ok(format!(
            "# mimu coefficient file. Direct model: omega[deg/s] = gyro.k * N + gyro.bias,\n\
             # f[g] = accel.k * N + accel.bias. Traditional: N = s * x + c. Row-major.\n{}{}",
            if self.is_thermal() {
                "# Thermal tables: k(T) = k + sum_j k[j-1] dT^j, dT = T - t_ref_c (deg C);\n\
                 # the same for bias, s and c.\n"
            } else {
                ""
            },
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

/// The `g_sensitivity` keys: both of the gyro's or none, never the accelerometer's.
fn read_g_sensitivity(text: &str, file: &File) -> Result<Option<GSensitivity>, CoeffsError> {
    let bad =
        |key: &str, span: Option<std::ops::Range<usize>>, problem: String| TomlError::BadValue {
            file: FILE,
            key: key.into(),
            line: span.map(|s| toml_file::line_of(text, s.start)),
            problem,
        };
    let accel = [
        ("accel.g_sensitivity", file.accel.g_sensitivity.as_ref()),
        (
            "traditional.accel.g_sensitivity",
            file.traditional.accel.g_sensitivity.as_ref(),
        ),
    ];
    for (key, g) in accel {
        if let Some(g) = g {
            return Err(bad(
                key,
                Some(g.span()),
                "g-sensitivity belongs to the gyro (`[gyro]` and `[traditional.gyro]`); \
                 remove it from the accelerometer's table"
                    .into(),
            ));
        }
    }
    let direct = file.gyro.g_sensitivity.as_ref();
    let traditional = file.traditional.gyro.g_sensitivity.as_ref();
    match (direct, traditional) {
        (None, None) => Ok(None),
        (Some(d), None) => Err(bad(
            "traditional.gyro.g_sensitivity",
            Some(d.span()),
            "missing: `gyro.g_sensitivity` is given, so the traditional model needs its \
             counterpart (both or neither)"
                .into(),
        )),
        (None, Some(t)) => Err(bad(
            "gyro.g_sensitivity",
            Some(t.span()),
            "missing: `traditional.gyro.g_sensitivity` is given, so the direct model \
             needs its counterpart (both or neither)"
                .into(),
        )),
        (Some(d), Some(t)) => Ok(Some(GSensitivity {
            direct: matrix(d.get_ref()),
            traditional: matrix(t.get_ref()),
            direct_sigma: file.gyro.g_sensitivity_sigma.as_ref().map(matrix),
            traditional_sigma: file
                .traditional
                .gyro
                .g_sensitivity_sigma
                .as_ref()
                .map(matrix),
        })),
    }
}

/// One `thermal` sub-table as read, before its checks.
struct TermsText<'a> {
    /// Key path of the table (`gyro.thermal`, `traditional.accel.thermal`).
    key: String,
    /// Its line.
    line: usize,
    t_ref_c: f64,
    /// (key, terms) of the matrix list (`k` or `s`) and the vector list (`bias`, `c`).
    matrix: (&'static str, &'a [Mat3]),
    vector: (&'static str, &'a [Vec3]),
    sigma: (Option<&'a [Mat3]>, Option<&'a [Vec3]>),
    t_range_c: Option<&'a [Finite]>,
}

impl TermsText<'_> {
    fn bad(&self, key: &str, problem: String) -> CoeffsError {
        TomlError::BadValue {
            file: FILE,
            key: format!("{}.{key}", self.key),
            line: Some(self.line),
            problem,
        }
    }

    /// Check the lengths (the degree), the uncertainties and the range.
    fn check(self) -> Result<TemperatureTerms, CoeffsError> {
        let ((mk, m), (vk, v)) = (self.matrix, self.vector);
        let degree = m.len();
        if !(1..=MAX_DEGREE).contains(&degree) {
            return Err(self.bad(
                mk,
                format!(
                    "has {degree} terms; the degree (the number of terms) must be 1 to {MAX_DEGREE} — remove the `thermal` table for coefficients that do not depend on temperature"
                ),
            ));
        }
        if v.len() != degree {
            return Err(self.bad(
                vk,
                format!(
                    "has {} terms but `{mk}` has {degree}: both lists hold the terms of degree 1 ..= {degree}",
                    v.len()
                ),
            ));
        }
        let sigma = match self.sigma {
            (None, None) => None,
            (Some(ms), Some(vs)) if ms.len() == degree && vs.len() == degree => {
                Some(TermsSigma {
                    matrix: ms.iter().map(matrix).collect(),
                    vector: vs.iter().map(vector).collect(),
                })
            }
            _ => {
                return Err(self.bad(
                    &format!("{mk}_sigma"),
                    format!(
                        "`{mk}_sigma` and `{vk}_sigma` go together, each with {degree} terms like `{mk}`: give both or neither"
                    ),
                ))
            }
        };
        let t_range_c = match self.t_range_c {
            None => None,
            Some([lo, hi]) if lo.0 < hi.0 => Some([lo.0, hi.0]),
            Some(r) => {
                return Err(self.bad(
                    "t_range_c",
                    format!(
                        "must be [lowest, highest] °C with lowest < highest, found {:?}",
                        r.iter().map(|x| x.0).collect::<Vec<_>>()
                    ),
                ))
            }
        };
        Ok(TemperatureTerms {
            t_ref_c: self.t_ref_c,
            matrix: m.iter().map(matrix).collect(),
            vector: v.iter().map(vector).collect(),
            sigma,
            t_range_c,
        })
    }
}

/// The `thermal` sub-tables of the four model tables.
fn read_thermal(text: &str, file: &File) -> Result<Imu<TriadThermal>, CoeffsError> {
    let line = |span: std::ops::Range<usize>| toml_file::line_of(text, span.start);
    let triad = |name: &str, d: &DirectTable, t: &TraditionalTable| {
        let direct = d.thermal.as_ref().map(|th| {
            let v = th.get_ref();
            TermsText {
                key: format!("{name}.thermal"),
                line: line(th.span()),
                t_ref_c: v.t_ref_c.0,
                matrix: ("k", &v.k),
                vector: ("bias", &v.bias),
                sigma: (v.k_sigma.as_deref(), v.bias_sigma.as_deref()),
                t_range_c: v.t_range_c.as_deref(),
            }
            .check()
        });
        let traditional = t.thermal.as_ref().map(|th| {
            let v = th.get_ref();
            TermsText {
                key: format!("traditional.{name}.thermal"),
                line: line(th.span()),
                t_ref_c: v.t_ref_c.0,
                matrix: ("s", &v.s),
                vector: ("c", &v.c),
                sigma: (v.s_sigma.as_deref(), v.c_sigma.as_deref()),
                t_range_c: v.t_range_c.as_deref(),
            }
            .check()
        });
        Ok::<_, CoeffsError>(TriadThermal {
            direct: direct.transpose()?,
            traditional: traditional.transpose()?,
        })
    };
    let t = &file.traditional;
    Ok(Imu {
        gyro: triad("gyro", &file.gyro, &t.gyro)?,
        accel: triad("accel", &file.accel, &t.accel)?,
    })
}

/// The temperature terms as the file writes them.
fn direct_thermal(t: &TemperatureTerms) -> DirectThermal {
    DirectThermal {
        t_ref_c: Finite(t.t_ref_c),
        k: t.matrix.iter().map(mat3).collect(),
        bias: t.vector.iter().map(vec3).collect(),
        k_sigma: t
            .sigma
            .as_ref()
            .map(|s| s.matrix.iter().map(mat3).collect()),
        bias_sigma: t
            .sigma
            .as_ref()
            .map(|s| s.vector.iter().map(vec3).collect()),
        t_range_c: t.t_range_c.map(|r| r.map(Finite).to_vec()),
    }
}

/// See [`direct_thermal`].
fn traditional_thermal(t: &TemperatureTerms) -> TraditionalThermal {
    let d = direct_thermal(t);
    TraditionalThermal {
        t_ref_c: d.t_ref_c,
        s: d.k,
        c: d.bias,
        s_sigma: d.k_sigma,
        c_sigma: d.bias_sigma,
        t_range_c: d.t_range_c,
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
/// A triad's direct table of the file (sigma and thermal terms when given; `g` is
/// added by the caller).
fn direct_table(m: &DirectModel, s: Option<&TriadSigma>, th: &TriadThermal) -> DirectTable {
    DirectTable {
        k: Spanned::new(0..0, mat3(&m.k)),
        bias: vec3(&m.bias),
        k_sigma: s.map(|s| mat3(&s.k)),
        bias_sigma: s.map(|s| vec3(&s.bias)),
        g_sensitivity: None,
        g_sensitivity_sigma: None,
        thermal: th
            .direct
            .as_ref()
            .map(|t| Spanned::new(0..0, direct_thermal(t))),
    }
}

/// A triad's traditional table of the file (as [`direct_table`]).
fn traditional_table(
    m: &TraditionalModel,
    s: Option<&TriadSigma>,
    th: &TriadThermal,
) -> TraditionalTable {
    TraditionalTable {
        s: Spanned::new(0..0, mat3(&m.s)),
        c: vec3(&m.c),
        s_sigma: s.map(|s| mat3(&s.s)),
        c_sigma: s.map(|s| vec3(&s.c)),
        g_sensitivity: None,
        g_sensitivity_sigma: None,
        thermal: th
            .traditional
            .as_ref()
            .map(|t| Spanned::new(0..0, traditional_thermal(t))),
    }
}

/// The 17 temperatures (°C) the thermal checks visit: the terms' valid range in 16
/// equal steps.
fn thermal_check_temps(terms: &TemperatureTerms) -> impl Iterator<Item = f64> {
    const STEPS: usize = 16;
    let [lo, hi] = terms.valid_range_c();
    (0..=STEPS).map(move |i| lo + (hi - lo) * i as f64 / STEPS as f64)
}

/// Refuse direct temperature terms giving a `K(T)` no sensor has; `line`: the terms'
/// table's line in the file.
fn check_direct_terms(
    sensor: Sensor,
    th: &TriadThermal,
    direct: &DirectModel,
    full_scale: &Vector3<f64>,
    line: Option<usize>,
) -> Result<(), CoeffsError> {
    if let Some(terms) = &th.direct {
        for temp in thermal_check_temps(terms) {
            th.direct_at(direct, temp)
                .check_plausible(sensor, full_scale, "k")
                .map_err(|e| TomlError::BadValue {
                    file: FILE,
                    key: format!("{}.thermal.k", sensor.name()),
                    line,
                    problem: format!("at {temp:.1} °C: {e}"),
                })?;
        }
    }
    Ok(())
}

/// Refuse traditional temperature terms giving an `S(T)` that cannot be inverted or
/// is (nearly) singular against `S` at the reference temperature.
fn check_traditional_terms(
    sensor: Sensor,
    th: &TriadThermal,
    traditional: &TraditionalModel,
    line: Option<usize>,
) -> Result<(), CoeffsError> {
    if let Some(terms) = &th.traditional {
        let det_ref = traditional.s.determinant();
        for temp in thermal_check_temps(terms) {
            let at = th.traditional_at(traditional, temp);
            let det = at.s.determinant();
            let problem = match at.to_direct() {
                Err(e) => Some(e.to_string()),
                // A sign change means S(T) passed through a singular matrix
                // between two checked temperatures.
                Ok(_) if det / det_ref < MIN_DET_RATIO => Some(format!(
                    "det s(T) = {det:.3e} against {det_ref:.3e} at t_ref_c: the \
                     terms make s(T) (nearly) singular, no sensor's scale \
                     factors change so much"
                )),
                Ok(_) => None,
            };
            if let Some(problem) = problem {
                return Err(TomlError::BadValue {
                    file: FILE,
                    key: format!("traditional.{}.thermal.s", sensor.name()),
                    line,
                    problem: format!("at {temp:.1} °C: {problem}"),
                });
            }
        }
    }
    Ok(())
}
