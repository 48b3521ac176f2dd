//! Kalibr's `imu.yaml`: the noise figures Kalibr reads (continuous-time, SI), its
//! update rate and topic, and mimu's own intrinsics of the raw stream in the terms of
//! Kalibr's `scale-misalignment` IMU model, under the mimu-named key `mimu_intrinsics`
//! (docs/formats.md "Kalibr imu.yaml").
//!
//! Kalibr's models, as its `IccSensors.py` builds the error terms (IMU frame `i`, its
//! body frame `b` turned into it by `C_i_b`, the identity for the reference IMU):
//!
//! ```text
//! accelerometer:  m_a = M_a (C_i_b a_b) + b_a                       M_a lower triangular
//! gyroscope:      m_g = M_g (C_gyro_i C_i_b ω_b) + A (C_gyro_i C_i_b a_b) + b_g
//! ```
//!
//! with `M_g` lower triangular and `C_gyro_i` a rotation: `A` acts on the specific force
//! in the *gyro* frame. mimu's traditional model in SI (the driver's nominal scale
//! applied to the raw outputs) is `m_a = T_a f_b + …`, `m_g = T_g ω_b + H' f_b + …` with
//! full 3×3 `T` in mimu's body frame `b`. The LQ factorisation `T_a = M_a R_i_b` gives
//! `M_a` and the rotation `R_i_b` from body to IMU frame (Kalibr's IMU frame is the
//! accelerometer's own, so any `T_a` is expressible once the frame turns with it); then
//! `T_g R_i_bᵀ = M_g C_gyro_i` (LQ again) and, from `A C_gyro_i R_i_b = H'`,
//! `A = H' R_i_bᵀ C_gyro_iᵀ`. Not expressible: the biases (Kalibr estimates them as
//! random-walk states, from `*_random_walk`), the temperature terms, and mimu's
//! direct-model fit itself (only the forward model is).
//!
//! Kalibr never reads intrinsics from its input (it starts its own at the identity) but
//! copies the whole input dictionary into its result file: under its own keys
//! (`accelerometers`, `gyroscopes`, `model`) mimu's figures would stand there as if
//! Kalibr had estimated them, so they go under `mimu_intrinsics`.

use crate::coeffs::Coefficients;
use crate::simulate::noise::{StaticNoise, TriadNoise};
use crate::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use nalgebra::Matrix3;
use serde::Deserialize;
use thiserror::Error;

pub use super::kalibr_yaml::{yaml_float, yaml_string, KalibrExtras, KalibrStream};

/// The noise block of a Kalibr `imu.yaml`.
#[derive(Debug, Clone, PartialEq)]
pub struct KalibrImu {
    /// Accelerometer white noise density, m/s²/√Hz.
    pub accelerometer_noise_density: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accelerometer_random_walk: f64,
    /// Gyro white noise density, rad/s/√Hz.
    pub gyroscope_noise_density: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyroscope_random_walk: f64,
    /// The IMU's rate, Hz.
    pub update_rate: f64,
    /// The IMU's ROS topic.
    pub rostopic: String,
}

/// A Kalibr `imu.yaml` that cannot be taken; the key (and line) named.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KalibrError {
    /// Not YAML, or a key of the wrong type, or a required key missing.
    #[error("imu.yaml{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Yaml {
        /// 1-based line, if known.
        line: Option<usize>,
        /// The parser's message (names the key).
        message: String,
    },
    /// A value out of range.
    #[error("imu.yaml, line {line}, key `{key}`: {value} {problem}")]
    Value {
        /// The key.
        key: &'static str,
        /// 1-based line of the key.
        line: usize,
        /// Its value.
        value: f64,
        /// What is wrong.
        problem: &'static str,
    },
}

#[derive(Deserialize)]
struct File {
    accelerometer_noise_density: f64,
    accelerometer_random_walk: f64,
    gyroscope_noise_density: f64,
    gyroscope_random_walk: f64,
    #[serde(default)]
    update_rate: Option<f64>,
    #[serde(default)]
    rostopic: Option<String>,
}

/// The line of `key:` in `text` (1-based; 1 if not found).
fn line_of(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with(':'))
        })
        .map_or(1, |i| i + 1)
}

impl KalibrImu {
    /// Parse the text of an `imu.yaml`. Unknown keys are ignored (Kalibr's files carry
    /// more); the four noise figures are required, finite and ≥ 0; `update_rate` (> 0)
    /// defaults to 200 Hz and `rostopic` to `/imu0` when missing.
    pub fn parse(text: &str) -> Result<Self, KalibrError> {
        let f: File = serde_norway::from_str(text).map_err(|e| KalibrError::Yaml {
            line: e.location().map(|l| l.line()),
            message: e.to_string(),
        })?;
        let check = |key: &'static str, value: f64, positive: bool| {
            let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
            if ok {
                Ok(value)
            } else {
                Err(KalibrError::Value {
                    key,
                    line: line_of(text, key),
                    value,
                    problem: if positive {
                        "must be a positive finite number"
                    } else {
                        "must be a finite number >= 0"
                    },
                })
            }
        };
        Ok(Self {
            accelerometer_noise_density: check(
                "accelerometer_noise_density",
                f.accelerometer_noise_density,
                false,
            )?,
            accelerometer_random_walk: check(
                "accelerometer_random_walk",
                f.accelerometer_random_walk,
                false,
            )?,
            gyroscope_noise_density: check(
                "gyroscope_noise_density",
                f.gyroscope_noise_density,
                false,
            )?,
            gyroscope_random_walk: check("gyroscope_random_walk", f.gyroscope_random_walk, false)?,
            update_rate: check("update_rate", f.update_rate.unwrap_or(200.0), true)?,
            rostopic: f.rostopic.unwrap_or_else(|| "/imu0".into()),
        })
    }

    /// Put these noise figures into a static-noise simulation: white noise densities and
    /// random walks from the file, no bias instability (Kalibr's model has none), the
    /// rest of `noise` (rate, length, position) kept.
    pub fn apply_to(&self, noise: &mut StaticNoise) {
        noise.gyro = TriadNoise {
            white_density: self.gyroscope_noise_density,
            bias_instability: 0.0,
            rate_random_walk: self.gyroscope_random_walk,
        };
        noise.accel = TriadNoise {
            white_density: self.accelerometer_noise_density,
            bias_instability: 0.0,
            rate_random_walk: self.accelerometer_random_walk,
        };
    }

    /// Read and parse a file (its path in the error).
    pub fn read(path: &std::path::Path) -> Result<Self, KalibrError> {
        let text = std::fs::read_to_string(path).map_err(|e| KalibrError::Yaml {
            line: None,
            message: format!("cannot read {}: {e}", path.display()),
        })?;
        Self::parse(&text)
    }
}

/// The intrinsics of Kalibr's scale-misalignment model (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalibrIntrinsics {
    /// Rotation from mimu's body frame to the model's IMU frame.
    pub r_i_b: Matrix3<f64>,
    /// Accelerometer `M` (lower triangular), dimensionless.
    pub accel_m: Matrix3<f64>,
    /// Gyro `M` (lower triangular), dimensionless.
    pub gyro_m: Matrix3<f64>,
    /// Gyro g-sensitivity `A`, rad/s per m/s².
    pub gyro_a: Matrix3<f64>,
    /// Rotation from the IMU frame to the gyro frame.
    pub c_gyro_i: Matrix3<f64>,
}

/// `t = L Q` with `L` lower triangular of positive diagonal and `Q` orthogonal (`None`
/// for a singular `t`).
pub fn lq(t: &Matrix3<f64>) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    let qr = t.transpose().qr();
    let (mut q, mut r) = (qr.q(), qr.r());
    for i in 0..3 {
        if r[(i, i)] == 0.0 {
            return None;
        }
        if r[(i, i)] < 0.0 {
            r.row_mut(i).neg_mut();
            q.column_mut(i).neg_mut();
        }
    }
    Some((r.transpose(), q.transpose()))
}

impl KalibrIntrinsics {
    /// The intrinsics of `c`'s traditional models, with the driver's nominal scale
    /// (`gyro_rad_s_per_raw`, `accel_m_s2_per_raw`) making its raw outputs SI. `None`
    /// if a scale matrix is singular or turns the frame over (det < 0: no rotation
    /// makes it lower triangular with a positive diagonal).
    pub fn from_coefficients(
        c: &Coefficients,
        gyro_rad_s_per_raw: f64,
        accel_m_s2_per_raw: f64,
    ) -> Option<Self> {
        // N_a = S_a f_g + c, f_g in g: m_a = s_a S_a / g0 · a.
        let t_a = c.traditional.accel.s * (accel_m_s2_per_raw / STANDARD_GRAVITY_M_S2);
        // N_g = S_g ω_deg + H f_g + c: m_g = s_g S_g / (rad/deg) · ω + s_g H / g0 · a.
        let t_g = c.traditional.gyro.s * (gyro_rad_s_per_raw / RAD_PER_DEG);
        let h = c
            .g_sensitivity
            .map(|g| g.traditional * (gyro_rad_s_per_raw / STANDARD_GRAVITY_M_S2))
            .unwrap_or_else(Matrix3::zeros);
        if t_a.determinant() <= 0.0 || t_g.determinant() <= 0.0 {
            return None;
        }
        let (accel_m, r_i_b) = lq(&t_a)?;
        let (gyro_m, c_gyro_i) = lq(&(t_g * r_i_b.transpose()))?;
        // Kalibr applies A to the force in the gyro frame: A C_gyro_i R_i_b = H'.
        Some(Self {
            r_i_b,
            accel_m,
            gyro_m,
            gyro_a: h * r_i_b.transpose() * c_gyro_i.transpose(),
            c_gyro_i,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lq_factors_are_lower_triangular_and_a_rotation() {
        let t = Matrix3::new(
            1.01, 0.006, -0.009, -0.005, 0.989, 0.008, 0.007, -0.004, 1.006,
        );
        let (l, q) = lq(&t).unwrap();
        assert!((l * q - t).norm() < 1e-12);
        assert!(l[(0, 1)].abs() < 1e-15 && l[(0, 2)].abs() < 1e-15 && l[(1, 2)].abs() < 1e-15);
        assert!((q * q.transpose() - Matrix3::identity()).norm() < 1e-12);
        assert!((q.determinant() - 1.0).abs() < 1e-12);
        assert!((0..3).all(|i| l[(i, i)] > 0.0));
    }
}
