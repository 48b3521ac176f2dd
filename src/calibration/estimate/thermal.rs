//! Calibration over temperature: `K(T) = K + Σ_j K_j ΔT^j`, `b(T)`, and the
//! traditional `S(T)`, `c(T)`, from a record that repeats the procedure at several
//! temperature plateaus (`temp_c` column, docs/formats.md §1).
//!
//! **Plateaus.** Each point's temperature is the mean `temp_c` of its samples. The
//! points are sorted by it and a new plateau starts wherever two neighbours differ by
//! more than the tolerance ([`ThermalOptions::plateau_tolerance_c`], default
//! 2 °C): single-linkage clustering, so a plateau may drift slowly (the sensor's lag)
//! but two plateaus closer than the tolerance are one. A record with no `temp_c`, or
//! with one plateau, is an ordinary calibration (format /1).
//!
//! **Two stages, not a joint fit.** Each plateau is calibrated on its own by the
//! ordinary estimator (rate pairs formed only within the plateau), then every
//! coefficient of both models is fitted against `ΔT` by weighted least squares over
//! the plateaus, each plateau weighted by its own 1σ ([`super::PolyFit`]). Why: the
//! per-plateau estimate is the one whose σ is already validated (residual-based, with
//! the static-point noise and the Earth-rate term), its diagnostics (rank, condition,
//! saturation, unpaired points) stay per plateau, and the polynomial stage is a small
//! linear problem whose χ² tests the degree. The plateaus' errors are independent
//! (different samples), so the WLS covariance `(AᵀWA)⁻¹` is the covariance of the
//! terms; the exception is the Earth rate the record cannot give, which is the same at
//! every plateau: it is taken out of the plateaus' gyro bias σ before the fit and put
//! back on the constant term only. Cross-element covariances (within a row of `K`)
//! are not carried: every element is fitted and reported on its own, as in /1.
//!
//! **Reference temperature.** `t_ref_c` is the mean temperature of the plateau nearest
//! 25 °C (the room-temperature calibration one would otherwise have); the files'
//! `k`, `bias`, `s`, `c` are the polynomials' values there.
//!
//! **Degree.** Given (`--thermal-degree`, both models of both triads), or chosen per
//! model and triad by backward elimination from the highest degree the plateaus allow
//! (3, or plateaus − 1): degree `d` is dropped to `d − 1` while the likelihood-ratio
//! statistic `Δχ² = χ²(d−1) − χ²(d)`, summed over the model's 12 coefficients (`K`
//! and `b`, or `S` and `c`), is not significant against χ² with 12 degrees of freedom
//! at [`ThermalOptions::significance`] (default 0.001). The two models get their own
//! degree because they cannot both be polynomials of one degree: `K(T) = S(T)⁻¹`, so
//! a unit whose `S(T)` is quadratic has a `K(T)` that needs a higher term once the
//! data are precise enough (and the other way round). A degree needs at least
//! degree + 1 plateaus (one per term); fewer are refused naming the triad and the
//! degree.

use super::poly_fit::{self, PolyFit};
use super::{
    calibrate_points, Calibration, EstimateError, EstimateOptions, PointMean, TriadEstimate,
};
use crate::model::{DirectModel, Imu, TraditionalModel};
use crate::thermal::{TemperatureTerms, TermsSigma, TriadThermal, MAX_DEGREE};
use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// Default plateau tolerance, °C.
pub const DEFAULT_PLATEAU_TOLERANCE_C: f64 = 2.0;
/// Default significance of the degree test.
pub const DEFAULT_SIGNIFICANCE: f64 = 0.001;
/// The temperature the reference plateau is chosen nearest to, °C.
pub const ROOM_TEMPERATURE_C: f64 = 25.0;
/// Coefficients of one triad's direct model the degree test sums over (`K` and `b`).
const ELEMENTS: usize = 12;

/// Settings of a calibration over temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalOptions {
    /// Polynomial degree (1 ..= 3) of both triads; `None`: chosen by the degree test.
    pub degree: Option<usize>,
    /// Largest gap between the temperatures of neighbouring points of one plateau, °C.
    pub plateau_tolerance_c: f64,
    /// Significance level of the degree test (a higher term is kept when its p-value is
    /// below this).
    pub significance: f64,
}

impl Default for ThermalOptions {
    fn default() -> Self {
        Self {
            degree: None,
            plateau_tolerance_c: DEFAULT_PLATEAU_TOLERANCE_C,
            significance: DEFAULT_SIGNIFICANCE,
        }
    }
}

/// Errors of a calibration over temperature.
#[derive(Debug, Error)]
pub enum ThermalError {
    /// The ordinary estimate failed (a record without plateaus).
    #[error(transparent)]
    Estimate(#[from] EstimateError),
    /// One plateau could not be calibrated on its own.
    #[error("temperature plateau {index} ({temp_c:.2} °C, {points} points)")]
    Plateau {
        /// 1-based, in order of temperature.
        index: usize,
        /// Its mean temperature, °C.
        temp_c: f64,
        /// Its points.
        points: usize,
        /// Why.
        #[source]
        source: Box<EstimateError>,
    },
    /// Some points have a temperature and others do not.
    #[error("point `{label}` (first row on line {line}) has no temp_c on some of its rows, while other points have one: give every row a temperature, or none")]
    MissingTemperature {
        /// The point.
        label: String,
        /// Its first line.
        line: u64,
    },
    /// Fewer plateaus than the polynomial has terms.
    #[error("{sensor}: degree {degree} has {terms} terms per coefficient, but the record has {plateaus} temperature plateaus (at least {terms} are needed): give --thermal-degree {max} or less, or record more plateaus")]
    TooFewPlateaus {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// The degree asked for.
        degree: usize,
        /// Its terms, `degree + 1`.
        terms: usize,
        /// Plateaus in the record.
        plateaus: usize,
        /// The highest degree they determine.
        max: usize,
    },
    /// A degree outside 1 ..= 3.
    #[error("thermal degree {degree} is out of range: 1 to {MAX_DEGREE}")]
    DegreeOutOfRange {
        /// The degree asked for.
        degree: usize,
    },
    /// A plateau tolerance that is not a positive finite number.
    #[error("plateau tolerance {tolerance_c} °C must be a positive finite number")]
    BadTolerance {
        /// The tolerance given.
        tolerance_c: f64,
    },
    /// The polynomial fit of a coefficient failed (plateaus at equal temperatures).
    #[error("{sensor}: the polynomial fit over the plateaus' temperatures {temps_c:?} °C is singular (plateaus too close in temperature for degree {degree})")]
    SingularFit {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// The degree.
        degree: usize,
        /// The plateaus' temperatures, °C.
        temps_c: Vec<f64>,
    },
}

/// One temperature plateau and its own calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Plateau {
    /// Mean of its points' temperatures, °C.
    pub temp_c: f64,
    /// Lowest and highest point temperature, °C.
    pub temp_range_c: [f64; 2],
    /// The calibration of its points alone.
    pub calibration: Calibration,
}

/// One step of the degree test: is degree `to` better than `to − 1`?
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DegreeTest {
    /// The higher degree of the comparison.
    pub to: usize,
    /// `χ²(to − 1) − χ²(to)` over the direct model's 12 coefficients.
    pub delta_chi2: f64,
    /// Its degrees of freedom (12).
    pub dof: usize,
    /// `P(χ²_dof > delta_chi2)`.
    pub p_value: f64,
    /// Whether the higher term is significant (p-value below the significance).
    pub significant: bool,
}

/// How a triad's degree was set.
#[derive(Debug, Clone, PartialEq)]
pub enum DegreeChoice {
    /// `--thermal-degree`.
    Given,
    /// The degree test, its steps from the highest degree down.
    Tested(Vec<DegreeTest>),
}

/// A plateau's largest residual against the polynomial.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateauResidual {
    /// Largest |plateau estimate − polynomial| / plateau σ over the coefficients.
    pub max_abs_sigma: f64,
    /// The coefficient where it is (`k[1][2]`, `bias[0]`, …).
    pub element: String,
}

/// The polynomial fits of one model (direct or traditional) of one triad.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFit {
    /// Polynomial degree.
    pub degree: usize,
    /// How the degree was set.
    pub choice: DegreeChoice,
    /// Fits of the 9 matrix elements (row-major) then the 3 vector elements.
    pub elements: Vec<PolyFit>,
    /// Per plateau, its largest residual.
    pub residuals: Vec<PlateauResidual>,
    /// `Σ χ²` over the 12 coefficients.
    pub chi2: f64,
    /// Degrees of freedom of that χ², `12 × (plateaus − degree − 1)`.
    pub dof: usize,
}

impl ModelFit {
    /// Matrix and vector at `dt` (°C from the reference).
    pub fn at(&self, dt: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let m = Matrix3::from_fn(|r, c| self.elements[3 * r + c].value(dt));
        let v = Vector3::from_fn(|i, _| self.elements[9 + i].value(dt));
        (m, v)
    }

    /// 1σ of the matrix and vector at `dt`.
    pub fn sigma_at(&self, dt: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let m = Matrix3::from_fn(|r, c| self.elements[3 * r + c].sigma(dt));
        let v = Vector3::from_fn(|i, _| self.elements[9 + i].sigma(dt));
        (m, v)
    }

    /// The terms `j ≥ 1` with their σ, for the coefficient file.
    pub(crate) fn terms(&self, t_ref_c: f64, t_range_c: [f64; 2]) -> TemperatureTerms {
        let degree = self.degree;
        let coef = |e: usize, j: usize| self.elements[e].coef[j];
        let sig = |e: usize, j: usize| self.elements[e].cov[(j, j)].max(0.0).sqrt();
        let mats = |f: &dyn Fn(usize, usize) -> f64| {
            (1..=degree)
                .map(|j| Matrix3::from_fn(|r, c| f(3 * r + c, j)))
                .collect::<Vec<_>>()
        };
        let vecs = |f: &dyn Fn(usize, usize) -> f64| {
            (1..=degree)
                .map(|j| Vector3::from_fn(|i, _| f(9 + i, j)))
                .collect::<Vec<_>>()
        };
        TemperatureTerms {
            t_ref_c,
            matrix: mats(&coef),
            vector: vecs(&coef),
            sigma: Some(TermsSigma {
                matrix: mats(&sig),
                vector: vecs(&sig),
            }),
            t_range_c: Some(t_range_c),
        }
    }
}

/// Both models of one triad over temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct TriadThermalFit {
    /// `gyro` or `accel`.
    pub sensor: &'static str,
    /// `K(T)`, `b(T)`.
    pub direct: ModelFit,
    /// `S(T)`, `c(T)`.
    pub traditional: ModelFit,
}

/// A calibration over temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalCalibration {
    /// The plateaus in order of temperature, each with its own calibration.
    pub plateaus: Vec<Plateau>,
    /// Index (0-based) of the reference plateau, the one nearest 25 °C.
    pub reference: usize,
    /// Reference temperature, °C: the reference plateau's mean temperature.
    pub t_ref_c: f64,
    /// Gyro triad, °/s.
    pub gyro: TriadThermalFit,
    /// Accelerometer triad, g.
    pub accel: TriadThermalFit,
    /// Options used.
    pub options: ThermalOptions,
}

/// A calibration at one temperature (format /1) or over temperature (/2).
#[derive(Debug, Clone, PartialEq)]
pub enum AnyCalibration {
    /// No `temp_c`, or one plateau: exactly the ordinary calibration.
    Single(Box<Calibration>),
    /// Two plateaus or more.
    Thermal(Box<ThermalCalibration>),
}

/// The points grouped into plateaus (indices into `points`, plateaus in order of
/// temperature); `None` if no point has a temperature.
pub fn plateaus(
    points: &[PointMean],
    tolerance_c: f64,
) -> Result<Option<Vec<Vec<usize>>>, ThermalError> {
    if !(tolerance_c.is_finite() && tolerance_c > 0.0) {
        return Err(ThermalError::BadTolerance { tolerance_c });
    }
    if points.iter().all(|p| p.temp_c.is_none()) {
        return Ok(None);
    }
    if let Some(p) = points.iter().find(|p| p.temp_c.is_none()) {
        return Err(ThermalError::MissingTemperature {
            label: p.label.clone(),
            line: p.first_line,
        });
    }
    let temp = |i: usize| points[i].temp_c.unwrap_or(f64::NAN);
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| temp(a).total_cmp(&temp(b)));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut last = f64::NEG_INFINITY;
    for i in order {
        let t = temp(i);
        match groups.last_mut() {
            Some(g) if t - last <= tolerance_c => g.push(i),
            _ => groups.push(vec![i]),
        }
        last = t;
    }
    // Each plateau in record order, as the ordinary estimator sees a record.
    for g in &mut groups {
        g.sort_unstable();
    }
    Ok(Some(groups))
}

/// Calibrate from point averages: over temperature when they form two plateaus or
/// more, otherwise exactly [`calibrate_points`].
pub fn calibrate_any(
    points: &[PointMean],
    options: &EstimateOptions,
    thermal: &ThermalOptions,
) -> Result<AnyCalibration, ThermalError> {
    if let Some(d) = thermal.degree {
        if !(1..=MAX_DEGREE).contains(&d) {
            return Err(ThermalError::DegreeOutOfRange { degree: d });
        }
    }
    let groups = match plateaus(points, thermal.plateau_tolerance_c)? {
        Some(g) if g.len() >= 2 => g,
        _ => {
            let single = calibrate_points(points, options)?;
            return Ok(AnyCalibration::Single(Box::new(single)));
        }
    };
    // G is left out of thermal calibrations: the temperature terms are fitted to
    // plateaus estimated without it (the thermal coefficient file has no G).
    let options = &EstimateOptions {
        g_sensitivity: super::GSensitivityMode::Off,
        ..*options
    };
    let mut plats = Vec::with_capacity(groups.len());
    for (index, g) in groups.iter().enumerate() {
        let subset: Vec<PointMean> = g.iter().map(|&i| points[i].clone()).collect();
        let temps: Vec<f64> = subset.iter().filter_map(|p| p.temp_c).collect();
        let temp_c = temps.iter().sum::<f64>() / temps.len() as f64;
        let lo = temps.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = temps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let calibration =
            calibrate_points(&subset, options).map_err(|source| ThermalError::Plateau {
                index: index + 1,
                temp_c,
                points: subset.len(),
                source: Box::new(source),
            })?;
        plats.push(Plateau {
            temp_c,
            temp_range_c: [lo, hi],
            calibration,
        });
    }
    Ok(AnyCalibration::Thermal(Box::new(fit_plateaus(
        plats, thermal,
    )?)))
}

/// The polynomial stage over calibrated plateaus (in order of temperature, ≥ 2).
pub fn fit_plateaus(
    plateaus: Vec<Plateau>,
    thermal: &ThermalOptions,
) -> Result<ThermalCalibration, ThermalError> {
    let reference = (0..plateaus.len())
        .min_by(|&a, &b| {
            let d = |i: usize| (plateaus[i].temp_c - ROOM_TEMPERATURE_C).abs();
            d(a).total_cmp(&d(b))
        })
        .unwrap_or(0);
    let t_ref_c = plateaus[reference].temp_c;
    let dt: Vec<f64> = plateaus.iter().map(|p| p.temp_c - t_ref_c).collect();
    let triad = |sensor: &'static str, pick: fn(&Calibration) -> &TriadEstimate| {
        let estimates: Vec<&TriadEstimate> =
            plateaus.iter().map(|p| pick(&p.calibration)).collect();
        fit_triad(sensor, &estimates, &dt, thermal)
    };
    let gyro = triad("gyro", |c| &c.gyro)?;
    let accel = triad("accel", |c| &c.accel)?;
    Ok(ThermalCalibration {
        plateaus,
        reference,
        t_ref_c,
        gyro,
        accel,
        options: *thermal,
    })
}

/// The 12 coefficients (9 matrix row-major, 3 vector) of one model at each plateau,
/// with their σ; `common` is the part of the vector σ shared by all plateaus.
struct Series {
    values: Vec<[f64; ELEMENTS]>,
    sigmas: Vec<[f64; ELEMENTS]>,
    common: Vector3<f64>,
}

/// A model's matrix, vector and their 1σ.
type ModelValues = (Matrix3<f64>, Vector3<f64>, Matrix3<f64>, Vector3<f64>);

fn series(estimates: &[&TriadEstimate], pick: fn(&TriadEstimate) -> ModelValues) -> Series {
    let common = estimates
        .iter()
        .map(|e| e.earth_rate_sigma.unwrap_or_else(Vector3::zeros))
        .fold(Vector3::zeros(), |a: Vector3<f64>, s| a.sup(&s));
    let mut values = Vec::new();
    let mut sigmas = Vec::new();
    for e in estimates {
        let (m, v, ms, vs) = pick(e);
        let mut val = [0.0; ELEMENTS];
        let mut sig = [0.0; ELEMENTS];
        for r in 0..3 {
            for c in 0..3 {
                val[3 * r + c] = m[(r, c)];
                sig[3 * r + c] = ms[(r, c)];
            }
            val[9 + r] = v[r];
            // The Earth-rate part is common to all plateaus: out of the weights.
            let own = e.earth_rate_sigma.map_or(0.0, |s| s[r]);
            sig[9 + r] = (vs[r] * vs[r] - own * own).max(0.0).sqrt();
        }
        values.push(val);
        sigmas.push(sig);
    }
    Series {
        values,
        sigmas,
        common,
    }
}

fn element_name(e: usize, matrix: &str, vector: &str) -> String {
    if e < 9 {
        format!("{matrix}[{}][{}]", e / 3, e % 3)
    } else {
        format!("{vector}[{}]", e - 9)
    }
}

fn fit_model(
    sensor: &'static str,
    s: &Series,
    dt: &[f64],
    degree: usize,
    names: (&str, &str),
    choice: DegreeChoice,
) -> Result<ModelFit, ThermalError> {
    let singular = || ThermalError::SingularFit {
        sensor,
        degree,
        temps_c: dt.to_vec(),
    };
    let mut elements = Vec::with_capacity(ELEMENTS);
    for e in 0..ELEMENTS {
        let y: Vec<f64> = s.values.iter().map(|v| v[e]).collect();
        let sig: Vec<f64> = s.sigmas.iter().map(|v| v[e]).collect();
        let mut f = poly_fit::fit(dt, &y, &sig, degree).ok_or_else(singular)?;
        if e >= 9 {
            let c = s.common[e - 9];
            f.cov[(0, 0)] += c * c;
        }
        elements.push(f);
    }
    let residuals = (0..dt.len())
        .map(|p| {
            let (e, r) = elements
                .iter()
                .enumerate()
                .map(|(e, f)| (e, f.residual_sigma[p].abs()))
                .fold((0, -1.0), |a, b| if b.1 > a.1 { b } else { a });
            PlateauResidual {
                max_abs_sigma: r.max(0.0),
                element: element_name(e, names.0, names.1),
            }
        })
        .collect();
    Ok(ModelFit {
        degree,
        choice,
        chi2: elements.iter().map(|f| f.chi2).sum(),
        dof: ELEMENTS * dt.len().saturating_sub(degree + 1),
        elements,
        residuals,
    })
}

/// The degree of one model: given, or by backward elimination with the χ² test.
fn fit_selected(
    sensor: &'static str,
    s: &Series,
    dt: &[f64],
    thermal: &ThermalOptions,
    names: (&str, &str),
) -> Result<ModelFit, ThermalError> {
    let plateaus = dt.len();
    let max = MAX_DEGREE.min(plateaus.saturating_sub(1));
    match thermal.degree {
        Some(d) if d > max => Err(ThermalError::TooFewPlateaus {
            sensor,
            degree: d,
            terms: d + 1,
            plateaus,
            max,
        }),
        Some(d) => fit_model(sensor, s, dt, d, names, DegreeChoice::Given),
        None => {
            let mut d = max.max(1);
            let mut steps = Vec::new();
            let mut high = fit_model(sensor, s, dt, d, names, DegreeChoice::Given)?;
            while d > 1 {
                let low = fit_model(sensor, s, dt, d - 1, names, DegreeChoice::Given)?;
                let delta_chi2 = (low.chi2 - high.chi2).max(0.0);
                let p_value = poly_fit::chi2_upper_tail(delta_chi2, ELEMENTS);
                let significant = p_value < thermal.significance;
                steps.push(DegreeTest {
                    to: d,
                    delta_chi2,
                    dof: ELEMENTS,
                    p_value,
                    significant,
                });
                if significant {
                    break;
                }
                d -= 1;
                high = low;
            }
            high.choice = DegreeChoice::Tested(steps);
            Ok(high)
        }
    }
}

fn fit_triad(
    sensor: &'static str,
    estimates: &[&TriadEstimate],
    dt: &[f64],
    thermal: &ThermalOptions,
) -> Result<TriadThermalFit, ThermalError> {
    let direct = series(estimates, |e| {
        (e.direct.k, e.direct.bias, e.sigma.k, e.sigma.bias)
    });
    let traditional = series(estimates, |e| {
        (e.traditional.s, e.traditional.c, e.sigma.s, e.sigma.c)
    });
    Ok(TriadThermalFit {
        sensor,
        direct: fit_selected(sensor, &direct, dt, thermal, ("k", "bias"))?,
        traditional: fit_selected(sensor, &traditional, dt, thermal, ("s", "c"))?,
    })
}

impl ThermalCalibration {
    /// Lowest and highest plateau temperature, °C.
    pub fn t_range_c(&self) -> [f64; 2] {
        let first = self.plateaus.first().map_or(self.t_ref_c, |p| p.temp_c);
        let last = self.plateaus.last().map_or(self.t_ref_c, |p| p.temp_c);
        [first, last]
    }

    /// Both direct models at `temp_c` (°C).
    pub fn direct_at(&self, temp_c: f64) -> Imu<DirectModel> {
        let dt = temp_c - self.t_ref_c;
        let m = |t: &TriadThermalFit| {
            let (k, bias) = t.direct.at(dt);
            DirectModel { k, bias }
        };
        Imu {
            gyro: m(&self.gyro),
            accel: m(&self.accel),
        }
    }

    /// Both traditional models at `temp_c` (°C).
    pub fn traditional_at(&self, temp_c: f64) -> Imu<TraditionalModel> {
        let dt = temp_c - self.t_ref_c;
        let m = |t: &TriadThermalFit| {
            let (s, c) = t.traditional.at(dt);
            TraditionalModel { s, c }
        };
        Imu {
            gyro: m(&self.gyro),
            accel: m(&self.accel),
        }
    }

    /// 1σ of the direct `K(T)` and `b(T)` of both triads at `temp_c` (°C), propagated
    /// from the terms' covariance.
    pub fn direct_sigma_at(&self, temp_c: f64) -> Imu<(Matrix3<f64>, Vector3<f64>)> {
        let dt = temp_c - self.t_ref_c;
        Imu {
            gyro: self.gyro.direct.sigma_at(dt),
            accel: self.accel.direct.sigma_at(dt),
        }
    }

    /// The temperature terms of both triads, as the coefficient file carries them.
    pub fn thermal_terms(&self) -> Imu<TriadThermal> {
        let range = self.t_range_c();
        let t = |f: &TriadThermalFit| TriadThermal {
            direct: Some(f.direct.terms(self.t_ref_c, range)),
            traditional: Some(f.traditional.terms(self.t_ref_c, range)),
        };
        Imu {
            gyro: t(&self.gyro),
            accel: t(&self.accel),
        }
    }

    /// The reference plateau's own calibration (what a single-temperature calibration
    /// at `t_ref_c` gives).
    pub fn reference_calibration(&self) -> &Calibration {
        &self.plateaus[self.reference].calibration
    }
}

#[cfg(test)]
#[path = "thermal_tests.rs"]
mod tests;
