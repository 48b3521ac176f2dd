//! The simulated sensor's truth: the traditional forward model of each triad plus the
//! imperfections a real MIMU has (white noise, output quantization, saturation).
//!
//! Raw outputs are in "nominal units": a perfect sensor would read °/s (gyros) and g
//! (accelerometers) directly, so `S ≈ I` and `c` is the bias in °/s or g.
//!
//! The gyros may be g-sensitive: their output is `S_g ω + H f + c_g` (+ noise), `H`
//! in raw gyro units per g of specific force ([`ImuTruth::gyro_g_sensitivity`]; zero on
//! the default unit). The direct model's counterpart is `G = −S_g⁻¹ H` (°/s per g).

use crate::coeffs::{Coefficients, GSensitivity};
use crate::model::{DirectModel, Imu, ModelError, TraditionalModel};
use crate::sensor::FullScale;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Truth of one sensor triad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadTruth {
    /// Forward model `N = S x + c` (raw units per input unit; bias in raw units).
    pub model: TraditionalModel,
    /// White-noise standard deviation per sample and axis, raw units.
    pub noise_sigma: Vector3<f64>,
    /// Output quantum (LSB) per axis, raw units; 0 means no quantization.
    pub quantum: Vector3<f64>,
    /// Full-scale range per axis in raw units: outputs clamp at ±range.
    pub range: Vector3<f64>,
}

impl TriadTruth {
    /// A triad without noise, quantization or saturation (for exact-recovery tests).
    pub fn exact(model: TraditionalModel) -> Self {
        Self {
            model,
            noise_sigma: Vector3::zeros(),
            quantum: Vector3::zeros(),
            range: Vector3::repeat(f64::INFINITY),
        }
    }

    /// The raw output for the true input `x` (input units), drawing noise from `rng`.
    pub fn measure<R: Rng + ?Sized>(&self, input: &Vector3<f64>, rng: &mut R) -> Vector3<f64> {
        self.measure_with(input, &Vector3::zeros(), rng)
    }

    /// The raw output for the true input `x` plus a further error `extra` in raw
    /// units (the gyros' `H f`), before noise, quantization and saturation.
    pub fn measure_with<R: Rng + ?Sized>(
        &self,
        input: &Vector3<f64>,
        extra: &Vector3<f64>,
        rng: &mut R,
    ) -> Vector3<f64> {
        let mut n = self.model.forward(input) + extra;
        for i in 0..3 {
            if self.noise_sigma[i] > 0.0 {
                let z: f64 = StandardNormal.sample(rng);
                n[i] += self.noise_sigma[i] * z;
            }
            if self.quantum[i] > 0.0 {
                n[i] = (n[i] / self.quantum[i]).round() * self.quantum[i];
            }
            n[i] = n[i].clamp(-self.range[i], self.range[i]);
        }
        n
    }

    /// Whether input `x` saturates any axis of this triad.
    pub fn saturates(&self, input: &Vector3<f64>) -> bool {
        let n = self.model.forward(input);
        (0..3).any(|i| n[i].abs() >= self.range[i])
    }
}

/// Truth of the whole MIMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuTruth {
    /// Gyro triad; input °/s.
    pub gyro: TriadTruth,
    /// Accelerometer triad; input g.
    pub accel: TriadTruth,
    /// Gyro g-sensitivity `H`, raw gyro units per g of specific force (row = gyro
    /// axis, column = force axis): the gyro output gets `H f`.
    pub gyro_g_sensitivity: Matrix3<f64>,
}

impl ImuTruth {
    /// The default simulated unit: realistic error magnitudes for this MIMU class.
    ///
    /// | error | gyro | accel |
    /// |---|---|---|
    /// | scale factor | +0.8 %, −1.1 %, +0.6 % | −0.7 %, +0.9 %, +1.2 % |
    /// | misalignment (off-diagonal) | 0.2°–0.6° (3–10 mrad) | 0.2°–0.5° |
    /// | bias | 0.5, −0.4, 0.6 °/s | 20, −15, 25 mg |
    /// | white noise per sample | 0.05, 0.05, 0.2 °/s | 1 mg |
    /// | quantum | 0.01, 0.01, 0.1 °/s | 0.1 mg |
    /// | range (clamp) | ±345, ±345, ±4140 °/s | ±57.5 g |
    ///
    /// The range is the paper's nominal range plus 15 % headroom
    /// ([`FullScale::simulated_unit`]), as real sensors have, so that the ±300 and
    /// ±3600 °/s test points are inside it.
    pub fn default_unit() -> Self {
        let range = FullScale::simulated_unit();
        let mrad = 1e-3;
        let gyro_s = Matrix3::new(
            1.008,
            6.0 * mrad,
            -9.0 * mrad,
            -5.0 * mrad,
            0.989,
            8.0 * mrad,
            7.0 * mrad,
            -4.0 * mrad,
            1.006,
        );
        let accel_s = Matrix3::new(
            0.993,
            4.0 * mrad,
            -7.0 * mrad,
            -6.0 * mrad,
            1.009,
            5.0 * mrad,
            3.5 * mrad,
            -8.0 * mrad,
            1.012,
        );
        Self {
            gyro: TriadTruth {
                model: TraditionalModel {
                    s: gyro_s,
                    c: Vector3::new(0.5, -0.4, 0.6),
                },
                noise_sigma: Vector3::new(0.05, 0.05, 0.2),
                quantum: Vector3::new(0.01, 0.01, 0.1),
                range: range.gyro,
            },
            accel: TriadTruth {
                model: TraditionalModel {
                    s: accel_s,
                    c: Vector3::new(0.020, -0.015, 0.025),
                },
                noise_sigma: Vector3::repeat(0.001),
                quantum: Vector3::repeat(0.0001),
                range: range.accel,
            },
            gyro_g_sensitivity: Matrix3::zeros(),
        }
    }

    /// The default unit with gyro g-sensitivity `H` (raw units per g), e.g.
    /// [`ImuTruth::typical_g_sensitivity`].
    pub fn with_g_sensitivity(&self, h: Matrix3<f64>) -> Self {
        Self {
            gyro_g_sensitivity: h,
            ..*self
        }
    }

    /// A full 3×3 g-sensitivity of a MEMS gyro of this class, 0.05–0.2 °/s per g.
    pub fn typical_g_sensitivity() -> Matrix3<f64> {
        Matrix3::new(0.12, -0.06, 0.08, 0.05, -0.15, 0.07, -0.09, 0.06, 0.2)
    }

    /// One sample of both triads for the true rate `rate_deg_s` and specific force
    /// `force_g` (gyro first, then accelerometer, from `rng`).
    pub fn measure<R: Rng + ?Sized>(
        &self,
        rate_deg_s: &Vector3<f64>,
        force_g: &Vector3<f64>,
        rng: &mut R,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let g = self
            .gyro
            .measure_with(rate_deg_s, &(self.gyro_g_sensitivity * force_g), rng);
        (g, self.accel.measure(force_g, rng))
    }

    /// The same unit without noise, quantization or saturation.
    pub fn without_imperfections(&self) -> Self {
        Self {
            gyro: TriadTruth::exact(self.gyro.model),
            accel: TriadTruth::exact(self.accel.model),
            gyro_g_sensitivity: self.gyro_g_sensitivity,
        }
    }

    /// The exact direct models of this unit (`K = S⁻¹`, `b = −S⁻¹ c`).
    pub fn direct(&self) -> Result<Imu<DirectModel>, ModelError> {
        Ok(Imu {
            gyro: self.gyro.model.to_direct()?,
            accel: self.accel.model.to_direct()?,
        })
    }

    /// The unit's full scale, when every axis saturates somewhere (finite ranges).
    pub fn full_scale(&self) -> Option<FullScale> {
        let fs = FullScale {
            gyro: self.gyro.range,
            accel: self.accel.range,
        };
        fs.is_finite().then_some(fs)
    }

    /// The exact coefficient file of this unit (what a perfect calibration would give).
    pub fn exact_coefficients(&self) -> Result<Coefficients, ModelError> {
        Ok(Coefficients {
            direct: self.direct()?,
            traditional: Imu {
                gyro: self.gyro.model,
                accel: self.accel.model,
            },
            sigma: None,
            full_scale: self.full_scale(),
            thermal: Imu::default(),
            g_sensitivity: self.g_sensitivity()?,
            extra: toml::Table::new(),
        })
    }

    /// The exact g-sensitivity of both models (`G = −S_g⁻¹ H`, `H`), `None` when zero.
    pub fn g_sensitivity(&self) -> Result<Option<GSensitivity>, ModelError> {
        let h = self.gyro_g_sensitivity;
        if h == Matrix3::zeros() {
            return Ok(None);
        }
        let k = self.gyro.model.to_direct()?.k;
        Ok(Some(GSensitivity {
            direct: -(k * h),
            traditional: h,
            direct_sigma: None,
            traditional_sigma: None,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn saturation_clamps_at_the_range() {
        let t = ImuTruth::default_unit();
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let n = t.gyro.measure(&Vector3::new(1000.0, 0.0, 5000.0), &mut rng);
        assert_eq!(n[0], 345.0);
        assert_eq!(n[2], 4140.0);
        assert!(t.gyro.saturates(&Vector3::new(1000.0, 0.0, 0.0)));
    }

    #[test]
    fn exact_triad_is_the_forward_model() {
        let t = ImuTruth::default_unit().without_imperfections();
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let x = Vector3::new(10.0, -20.0, 3000.0);
        assert_eq!(t.gyro.measure(&x, &mut rng), t.gyro.model.forward(&x));
    }
}
