//! A simulated unit whose coefficients move with temperature, and its temperature
//! sensor.
//!
//! The truth is the traditional forward model at the die temperature `T` (°C):
//! `N = S(T) x + c(T)`, with `S(T) = S + Σ_j S_j ΔT^j`, `c(T) = c + Σ_j c_j ΔT^j`,
//! `ΔT = T − t_ref_c` ([`TemperatureTerms`], the same polynomials as the coefficient
//! file's `[traditional.gyro.thermal]`). `S` and `c` are [`ThermalTruth::base`], the
//! unit at `t_ref_c`; noise, quantum and range do not depend on temperature.
//!
//! The direct form `K(T) = S(T)⁻¹`, `b(T) = −S(T)⁻¹ c(T)` is not a polynomial in `T`:
//! [`ThermalTruth::exact_coefficients`] fits one (least squares over the calibrated
//! range) and [`ThermalTruth::max_direct_error`] says how far it is off.

use super::truth::{ImuTruth, TriadTruth};
use crate::coeffs::Coefficients;
use crate::model::{DirectModel, Imu, ModelError, TraditionalModel};
use crate::thermal::{TemperatureTerms, TriadThermal, MAX_DEGREE};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// Reference temperature of the default thermal unit, °C (its `base` holds there).
pub const DEFAULT_T_REF_C: f64 = 25.0;

/// Temperatures at which [`ThermalTruth::exact_coefficients`] fits the direct terms
/// (evenly spaced over the range, ends included).
pub const FIT_NODES: usize = 201;

/// Temperatures at which [`ThermalTruth::max_direct_error`] compares (finer than the
/// fit's nodes, so the error between them is seen too).
pub const CHECK_NODES: usize = 1001;

/// The unit's built-in temperature sensor: what a record's `temp_c` column holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemperatureSensor {
    /// White noise of one reading, °C (1σ).
    pub noise_sigma_c: f64,
    /// Time constant of the first-order lag of the reading behind the die temperature,
    /// s (0: no lag).
    pub lag_s: f64,
    /// Output quantum (LSB) of the reading, °C (0: not quantized).
    pub quantum_c: f64,
}

impl Default for TemperatureSensor {
    /// 0.02 °C noise, 2 s lag, 0.01 °C quantum: the order of a MEMS IMU's on-die
    /// sensor (an ICM-20602's is 326.8 LSB/°C, i.e. 0.003 °C, with more noise than
    /// resolution); the lag stands for the sensor sitting beside, not in, the
    /// sensing elements.
    fn default() -> Self {
        Self {
            noise_sigma_c: 0.02,
            lag_s: 2.0,
            quantum_c: 0.01,
        }
    }
}

impl TemperatureSensor {
    /// A perfect sensor: reads the die temperature with no noise, lag or quantum.
    pub fn exact() -> Self {
        Self {
            noise_sigma_c: 0.0,
            lag_s: 0.0,
            quantum_c: 0.0,
        }
    }

    /// The reading for a lagged temperature `lagged_c` (°C) and a standard-normal
    /// draw `z`: noise added, then quantized.
    pub fn read(&self, lagged_c: f64, z: f64) -> f64 {
        let t = lagged_c + self.noise_sigma_c * z;
        if self.quantum_c > 0.0 {
            let steps = (t / self.quantum_c).round();
            // Divide by 1/quantum when it is a whole number (0.01 °C: 100), so that a
            // reading prints as 21.37, not 21.370000000000001.
            let per_c = (1.0 / self.quantum_c).round();
            if (per_c * self.quantum_c - 1.0).abs() < 1e-12 {
                steps / per_c
            } else {
                steps * self.quantum_c
            }
        } else {
            t
        }
    }
}

/// A simulated unit whose traditional model moves with temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalTruth {
    /// The unit at the terms' `t_ref_c` (noise, quantum and range hold at every
    /// temperature).
    pub base: ImuTruth,
    /// Temperature terms of the gyro's traditional `S(T)`, `c(T)` (raw units per °/s
    /// per °C^j; raw units per °C^j); `None`: independent of temperature.
    pub gyro: Option<TemperatureTerms>,
    /// Temperature terms of the accelerometer's `S(T)`, `c(T)` (per g per °C^j; raw
    /// units per °C^j); `None`: independent of temperature.
    pub accel: Option<TemperatureTerms>,
    /// The temperature sensor that writes `temp_c`.
    pub sensor: TemperatureSensor,
}

/// Largest error of a fitted direct polynomial against `S(T)⁻¹`, over a range.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DirectFitError {
    /// Largest |element| of `K_fit(T) − S(T)⁻¹`, input units per raw unit.
    pub k_max: f64,
    /// Largest |element| of `b_fit(T) + S(T)⁻¹ c(T)`, input units (°/s or g).
    pub bias_max: f64,
    /// Temperature where `k_max` occurs, °C.
    pub k_at_c: f64,
}

/// The default unit's terms of degree 1, 2 and 3 (index j − 1), per triad: diagonal
/// of `S_j` (scale), off-diagonal of `S_j` (misalignment, same value in all six, signs
/// alternating), `c_j` (bias).
struct DefaultTerms {
    scale: [[f64; 3]; 3],
    misalignment: [f64; 3],
    bias: [[f64; 3]; 3],
}

/// Gyro (°/s): scale 150 to 280 ppm/°C, misalignment 2 µrad/°C, bias 20 to 30
/// mdeg/s/°C; curvature 0.5 to 1.5 ppm/°C² and 0.15 to 0.3 mdeg/s/°C²; cubic
/// 10 ppb/°C³ and 3 to 5 µdeg/s/°C³.
const GYRO_TERMS: DefaultTerms = DefaultTerms {
    scale: [
        [150e-6, -220e-6, 280e-6],
        [1.0e-6, -0.5e-6, 1.5e-6],
        [10e-9, -10e-9, 10e-9],
    ],
    misalignment: [2e-6, 0.02e-6, 0.0],
    bias: [
        [0.020, -0.030, 0.025],
        [2.0e-4, -1.5e-4, 3.0e-4],
        [4e-6, -3e-6, 5e-6],
    ],
};

/// Accelerometer (g): scale 80 to 120 ppm/°C, misalignment 1 µrad/°C, bias 0.2 to
/// 0.4 mg/°C; curvature 0.3 to 0.5 ppm/°C² and 1 to 3 µg/°C²; cubic 5 ppb/°C³ and
/// 0.05 to 0.08 µg/°C³.
const ACCEL_TERMS: DefaultTerms = DefaultTerms {
    scale: [
        [100e-6, -80e-6, 120e-6],
        [0.5e-6, 0.3e-6, -0.4e-6],
        [5e-9, -5e-9, 5e-9],
    ],
    misalignment: [1e-6, 0.01e-6, 0.0],
    bias: [
        [2e-4, -3e-4, 4e-4],
        [2e-6, -1e-6, 3e-6],
        [5e-8, -6e-8, 8e-8],
    ],
};

impl DefaultTerms {
    fn terms(&self, degree: usize) -> TemperatureTerms {
        let matrix = (0..degree)
            .map(|j| {
                let m = self.misalignment[j];
                let d = self.scale[j];
                Matrix3::new(d[0], m, -m, -m, d[1], m, m, -m, d[2])
            })
            .collect();
        let vector = (0..degree).map(|j| Vector3::from(self.bias[j])).collect();
        TemperatureTerms {
            t_ref_c: DEFAULT_T_REF_C,
            matrix,
            vector,
            sigma: None,
            t_range_c: None,
        }
    }
}

impl ThermalTruth {
    /// The default thermal unit: [`ImuTruth::default_unit`] at 25 °C, degree 2 (some
    /// quadratic curvature), the [`TemperatureSensor::default`] sensor. Magnitudes of
    /// a tactical/consumer MEMS unit (datasheets of the class, e.g. ADIS1646x and
    /// BMI08x, and the "tens of mdeg/s and 100–300 ppm per °C"):
    ///
    /// | term | gyro | accel |
    /// |---|---|---|
    /// | bias tempco (c₁) | 20, −30, 25 mdeg/s/°C | 0.2, −0.3, 0.4 mg/°C |
    /// | scale tempco (diag S₁) | 150, −220, 280 ppm/°C | 100, −80, 120 ppm/°C |
    /// | misalignment drift (off-diag S₁) | 2 µrad/°C | 1 µrad/°C |
    /// | bias curvature (c₂) | 0.2, −0.15, 0.3 mdeg/s/°C² | 2, −1, 3 µg/°C² |
    /// | scale curvature (diag S₂) | 1, −0.5, 1.5 ppm/°C² | 0.5, 0.3, −0.4 ppm/°C² |
    ///
    /// Over −20 … 55 °C the gyro bias moves by ~1 °/s and the scale by ~1 %.
    pub fn default_unit() -> Self {
        Self::with_degree(2).unwrap_or_else(|| unreachable!("2 is a valid degree"))
    }

    /// The default unit with terms of degree 1 ..= `degree` (`None` unless `degree` is
    /// 1 to [`MAX_DEGREE`]): degree 1 is linear only, degree 3 adds cubic terms (gyro
    /// 4, −3, 5 µdeg/s/°C³ and 10 ppb/°C³; accel 0.05–0.08 µg/°C³ and 5 ppb/°C³).
    pub fn with_degree(degree: usize) -> Option<Self> {
        (1..=MAX_DEGREE).contains(&degree).then(|| Self {
            base: ImuTruth::default_unit(),
            gyro: Some(GYRO_TERMS.terms(degree)),
            accel: Some(ACCEL_TERMS.terms(degree)),
            sensor: TemperatureSensor::default(),
        })
    }

    /// The same unit without noise, quantization or saturation, and a perfect
    /// temperature sensor.
    pub fn without_imperfections(&self) -> Self {
        Self {
            base: self.base.without_imperfections(),
            sensor: TemperatureSensor::exact(),
            ..self.clone()
        }
    }

    /// The unit at the die temperature `temp_c`, °C.
    pub fn at(&self, temp_c: f64) -> ImuTruth {
        let triad = |t: &TriadTruth, terms: &Option<TemperatureTerms>| match terms {
            None => *t,
            Some(th) => TriadTruth {
                model: TraditionalModel {
                    s: th.matrix_at(&t.model.s, temp_c),
                    c: th.vector_at(&t.model.c, temp_c),
                },
                ..*t
            },
        };
        ImuTruth {
            gyro: triad(&self.base.gyro, &self.gyro),
            accel: triad(&self.base.accel, &self.accel),
            gyro_g_sensitivity: self.base.gyro_g_sensitivity,
        }
    }

    /// The reference temperature, °C: the gyro's terms', else the accelerometer's,
    /// else [`DEFAULT_T_REF_C`].
    pub fn t_ref_c(&self) -> f64 {
        self.gyro
            .as_ref()
            .or(self.accel.as_ref())
            .map_or(DEFAULT_T_REF_C, |t| t.t_ref_c)
    }

    /// The coefficient set (format /2) a perfect calibration over `t_range_c` (°C,
    /// `[lowest, highest]`) would give: the traditional terms are the truth's own
    /// (exact); the direct terms of degree `degree` (clamped to 1 ..= [`MAX_DEGREE`])
    /// are the least-squares polynomial in `ΔT` through `K(T) = S(T)⁻¹` and
    /// `b(T) = −S(T)⁻¹ c(T)` at [`FIT_NODES`] temperatures evenly spread over the range
    /// (its constant term is the `[gyro] k`, `bias`). `K(T)` is not a polynomial, so
    /// the fit is off by [`ThermalTruth::max_direct_error`]. For the default unit over
    /// −20 … 55 °C with the fit's degree equal to the truth's (1, 2, 3): K within
    /// 7.3e-5, 1.6e-5, 3.1e-6; gyro bias within 6.5, 2.4, 0.86 mdeg/s; accel bias
    /// within 44, 6, 5.6 µg — the order of `(S₁ ΔT)^(degree+1)` and of the product
    /// `S₁ ΔT · c₁ ΔT` in `b(T)`. One degree more cuts it by 10 to 100. Both terms
    /// carry `t_range_c`.
    ///
    /// Errors: `S(T)` singular at a fit temperature, or a range that is not two finite
    /// temperatures with lowest < highest (reported as an ill-conditioned fit).
    pub fn exact_coefficients(
        &self,
        t_range_c: [f64; 2],
        degree: usize,
    ) -> Result<Coefficients, ModelError> {
        let [lo, hi] = t_range_c;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(ModelError::IllConditioned {
                what: format!(
                    "the direct thermal fit over t_range_c = [{lo}, {hi}] °C (needs two finite temperatures, lowest < highest)"
                ),
                condition: f64::INFINITY,
            });
        }
        let degree = degree.clamp(1, MAX_DEGREE);
        let mut coeffs = self.base.exact_coefficients()?;
        let t_ref = self.t_ref_c();
        let fit = |truth: &TriadTruth, terms: &Option<TemperatureTerms>| {
            let Some(terms) = terms else {
                return Ok((truth.model.to_direct()?, TriadThermal::default()));
            };
            let traditional = TemperatureTerms {
                t_range_c: Some(t_range_c),
                sigma: None,
                ..terms.clone()
            };
            let (at_ref, direct) = fit_direct(truth, &traditional, t_ref, t_range_c, degree)?;
            Ok::<_, ModelError>((
                at_ref,
                TriadThermal {
                    direct: Some(direct),
                    traditional: Some(traditional),
                },
            ))
        };
        let (gyro, gyro_th) = fit(&self.base.gyro, &self.gyro)?;
        let (accel, accel_th) = fit(&self.base.accel, &self.accel)?;
        coeffs.direct = Imu { gyro, accel };
        coeffs.thermal = Imu {
            gyro: gyro_th,
            accel: accel_th,
        };
        Ok(coeffs)
    }

    /// The largest error of `coeffs`' direct model (at each temperature, through
    /// [`Coefficients::direct_at`]) against the exact `S(T)⁻¹`, `−S(T)⁻¹ c(T)` of this
    /// truth, over [`CHECK_NODES`] temperatures spread over `t_range_c` (°C).
    pub fn max_direct_error(
        &self,
        coeffs: &Coefficients,
        t_range_c: [f64; 2],
    ) -> Result<Imu<DirectFitError>, ModelError> {
        let mut err = Imu::<DirectFitError>::default();
        for t in nodes(t_range_c, CHECK_NODES) {
            let truth = self.at(t).direct()?;
            let fit = coeffs.direct_at(t);
            for (e, exact, got) in [
                (&mut err.gyro, &truth.gyro, &fit.gyro),
                (&mut err.accel, &truth.accel, &fit.accel),
            ] {
                let dk = (got.k - exact.k).abs().max();
                if dk > e.k_max {
                    e.k_max = dk;
                    e.k_at_c = t;
                }
                e.bias_max = e.bias_max.max((got.bias - exact.bias).abs().max());
            }
        }
        Ok(err)
    }
}

/// `count` temperatures evenly spaced over `[lo, hi]`, ends included.
fn nodes([lo, hi]: [f64; 2], count: usize) -> impl Iterator<Item = f64> {
    let step = (hi - lo) / (count.max(2) - 1) as f64;
    (0..count.max(2)).map(move |i| lo + step * i as f64)
}

/// Least-squares fit of the direct model of `truth` at temperature (terms
/// `traditional`) by a polynomial of `degree` in `ΔT = T − t_ref`: the value at
/// `t_ref` and the terms. The powers are of `ΔT / h` (`h` the largest |ΔT| of the
/// range) while solving, so the design matrix stays well conditioned, then scaled
/// back to per °C^j.
fn fit_direct(
    truth: &TriadTruth,
    traditional: &TemperatureTerms,
    t_ref: f64,
    t_range_c: [f64; 2],
    degree: usize,
) -> Result<(DirectModel, TemperatureTerms), ModelError> {
    let temps: Vec<f64> = nodes(t_range_c, FIT_NODES).collect();
    let h = temps
        .iter()
        .map(|t| (t - t_ref).abs())
        .fold(0.0, f64::max)
        .max(1.0);
    let unknowns = degree + 1;
    let mut a = DMatrix::<f64>::zeros(temps.len(), unknowns);
    let mut y = DMatrix::<f64>::zeros(temps.len(), 12);
    for (r, &t) in temps.iter().enumerate() {
        let u = (t - t_ref) / h;
        for j in 0..unknowns {
            a[(r, j)] = u.powi(j as i32);
        }
        let model = TraditionalModel {
            s: traditional.matrix_at(&truth.model.s, t),
            c: traditional.vector_at(&truth.model.c, t),
        };
        let d = model.to_direct()?;
        for i in 0..9 {
            y[(r, i)] = d.k[i];
        }
        for i in 0..3 {
            y[(r, 9 + i)] = d.bias[i];
        }
    }
    let x = a
        .svd(true, true)
        .solve(&y, 1e-12)
        .map_err(|_| ModelError::IllConditioned {
            what: "the direct thermal fit".into(),
            condition: f64::INFINITY,
        })?;
    let term = |j: usize| {
        let scale = h.powi(j as i32);
        let k = Matrix3::from_fn(|r, c| x[(j, r + 3 * c)] / scale);
        let b = Vector3::from_fn(|i, _| x[(j, 9 + i)] / scale);
        (k, b)
    };
    let (k0, b0) = term(0);
    let (matrix, vector) = (1..unknowns).map(term).unzip();
    Ok((
        DirectModel { k: k0, bias: b0 },
        TemperatureTerms {
            t_ref_c: t_ref,
            matrix,
            vector,
            sigma: None,
            t_range_c: Some(t_range_c),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_the_reference_temperature_the_unit_is_its_base() {
        let t = ThermalTruth::default_unit();
        assert_eq!(t.at(t.t_ref_c()), t.base);
        assert_ne!(t.at(t.t_ref_c() + 1.0), t.base);
    }

    #[test]
    fn degrees_outside_1_to_3_are_refused() {
        assert!(ThermalTruth::with_degree(0).is_none());
        assert!(ThermalTruth::with_degree(4).is_none());
        for d in 1..=3 {
            let t = ThermalTruth::with_degree(d).unwrap();
            assert_eq!(t.gyro.as_ref().unwrap().degree(), d);
            assert_eq!(t.accel.as_ref().unwrap().degree(), d);
        }
    }

    #[test]
    fn default_gyro_bias_moves_by_tens_of_mdeg_s_per_degree() {
        let t = ThermalTruth::default_unit();
        let slope = (t.at(26.0).gyro.model.c - t.at(24.0).gyro.model.c) / 2.0;
        assert!(
            slope.iter().all(|s| (0.01..0.05).contains(&s.abs())),
            "{slope}"
        );
        let ppm = (t.at(26.0).gyro.model.s[(0, 0)] - t.at(24.0).gyro.model.s[(0, 0)]) / 2.0;
        assert!((100e-6..300e-6).contains(&ppm), "{ppm}");
    }

    #[test]
    fn a_bad_fit_range_is_refused() {
        let t = ThermalTruth::default_unit();
        assert!(t.exact_coefficients([30.0, 30.0], 2).is_err());
        assert!(t.exact_coefficients([f64::NAN, 30.0], 2).is_err());
    }
}
