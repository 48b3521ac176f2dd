//! The two calibration models of one sensor triad, and the conversion between them.
//!
//! * **Direct** (the paper's equations (1) and (2)): `x = K N + b`. The true input `x`
//!   (angular rate in °/s, or specific force in g) is written directly as an affine
//!   function of the raw outputs `N` (the sensor's own units). Run time is 9 multiply-adds
//!   and 3 adds per triad, no inverse.
//! * **Traditional**: `N = S x + c`. The sensor is described forward; run time needs
//!   `x = S⁻¹ (N − c)`.
//!
//! For exact data the two describe the same sensor: `K = S⁻¹`, `b = −S⁻¹ c`.
//! Everything here is f64 and frame-agnostic: vectors are in the sensor body frame
//! (x, y, z of the MIMU; z is the projectile's spin axis).

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

/// Which triad a model describes; used in messages and to pick units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sensor {
    /// Gyroscopes: input is angular rate in °/s.
    Gyro,
    /// Accelerometers: input is specific force in g.
    Accel,
}

impl Sensor {
    /// Lower-case name used in files and messages (`gyro`, `accel`).
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Gyro => "gyro",
            Sensor::Accel => "accel",
        }
    }

    /// Unit of the physical input in the calibration domain.
    pub fn input_unit(self) -> &'static str {
        match self {
            Sensor::Gyro => "deg/s",
            Sensor::Accel => "g",
        }
    }
}

/// Smallest |det| accepted as invertible, relative to the product of the matrix's row
/// norms or of its column norms, whichever gives more ([`relative_det`]): 1 for
/// orthogonal rows (columns), 0 for a singular matrix, and independent of the raw
/// units (°/s, g, counts of any LSB), which scale the rows of `S` and the columns of
/// `K`. An absolute bound on det would refuse a good `K` in counts (4096 LSB per g:
/// det ≈ 1.5e-11) and accept a singular `S` in counts (det of rounding noise × 4096³).
pub const MIN_RELATIVE_DET: f64 = 1e-9;

/// Largest condition number (σ_max / σ_min) of a direct `K` accepted: a real triad's
/// scale factors and misalignments keep it near 1; beyond this `K` is rank-deficient
/// relative to its own scale and amplifies any noise by as much.
pub const MAX_CONDITION: f64 = 1e6;

/// Largest input, in input units (°/s or g), a direct model may give at the raw full
/// scale: orders of magnitude beyond any gyro (a fast-spinning projectile stays below
/// 10⁵ °/s) or accelerometer (gun launch: ~10⁵ g).
pub const MAX_PLAUSIBLE_INPUT: f64 = 1e7;

/// Largest element of `K S − I` accepted between a triad's direct and traditional
/// models (each estimated on its own, they agree to ~10⁻⁴ for a real calibration).
pub const MAX_MODEL_DISAGREEMENT: f64 = 0.05;

/// Errors converting or applying a model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// The matrix to invert is singular (or numerically so), relative to its scale.
    #[error(
        "{what} is singular: |det| is {relative:.2e} of the product of its row or column \
         norms (at least {MIN_RELATIVE_DET:e}), it cannot be inverted"
    )]
    Singular {
        /// Which matrix (e.g. `traditional.gyro.s`).
        what: String,
        /// |det| relative to the product of its row or column norms ([`relative_det`]).
        relative: f64,
    },
    /// A direct `K` is rank-deficient or ill-conditioned relative to its scale.
    #[error(
        "{what} is ill-conditioned (condition number {condition:.2e} > {MAX_CONDITION:e}): \
         rank-deficient relative to its scale, not a sensor's coefficients"
    )]
    IllConditioned {
        /// Which matrix (e.g. `gyro.k`).
        what: String,
        /// σ_max / σ_min (∞ when singular).
        condition: f64,
    },
    /// A direct model maps the raw full scale far beyond any sensor's range.
    #[error(
        "{what} maps the raw full scale to {reach:.3e} {unit}, beyond any sensor's range \
         ({MAX_PLAUSIBLE_INPUT:e} {unit}); check the units of the coefficients",
        unit = sensor.input_unit()
    )]
    Implausible {
        /// Which model (e.g. `gyro.k`).
        what: String,
        /// Largest `Σ_j |K_ij| fs_j + |b_i|` over the rows, input units.
        reach: f64,
        /// The triad (its input unit).
        sensor: Sensor,
    },
    /// A triad's direct and traditional models describe different sensors.
    #[error(
        "{what} disagree: K S differs from the identity by {deviation:.2e} (at most \
         {MAX_MODEL_DISAGREEMENT} for one sensor); both must come from the same calibration"
    )]
    Inconsistent {
        /// Both matrices (e.g. `k and traditional.gyro.s`).
        what: String,
        /// Largest |element| of `K S − I`.
        deviation: f64,
    },
}

/// Direct model `x = K N + b` (the paper's form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectModel {
    /// 3×3 coefficients, input units per raw unit.
    pub k: Matrix3<f64>,
    /// Bias in input units (°/s or g).
    pub bias: Vector3<f64>,
}

/// Traditional model `N = S x + c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraditionalModel {
    /// 3×3 scale factors (diagonal) and misalignments (off-diagonal), raw units per
    /// input unit.
    pub s: Matrix3<f64>,
    /// Bias in raw units.
    pub c: Vector3<f64>,
}

impl DirectModel {
    /// The ideal sensor: `x = N`.
    pub fn identity() -> Self {
        Self {
            k: Matrix3::identity(),
            bias: Vector3::zeros(),
        }
    }

    /// Compensate one raw triad: `K N + b`.
    pub fn apply(&self, raw: &Vector3<f64>) -> Vector3<f64> {
        self.k * raw + self.bias
    }

    /// Refuse a `K` (named `what`) that no sensor has: ill-conditioned relative to its
    /// scale ([`MAX_CONDITION`]), or mapping the raw full scale `full_scale` (raw
    /// units per axis) beyond [`MAX_PLAUSIBLE_INPUT`].
    pub fn check_plausible(
        &self,
        sensor: Sensor,
        full_scale: &Vector3<f64>,
        what: &str,
    ) -> Result<(), ModelError> {
        let condition = condition_number(&self.k);
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(ModelError::IllConditioned {
                what: what.into(),
                condition,
            });
        }
        let reach = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| self.k[(i, j)].abs() * full_scale[j])
                    .sum::<f64>()
                    + self.bias[i].abs()
            })
            .fold(0.0, f64::max);
        if reach.is_nan() || reach > MAX_PLAUSIBLE_INPUT {
            return Err(ModelError::Implausible {
                what: what.into(),
                reach,
                sensor,
            });
        }
        Ok(())
    }

    /// Refuse a direct model (named `what`) and a traditional one (named `other`) of
    /// the same triad that describe different sensors: `K S` far from the identity
    /// ([`MAX_MODEL_DISAGREEMENT`]).
    pub fn check_consistent(
        &self,
        traditional: &TraditionalModel,
        what: &str,
        other: &str,
    ) -> Result<(), ModelError> {
        let deviation = (self.k * traditional.s - Matrix3::identity()).abs().max();
        if deviation.is_nan() || deviation > MAX_MODEL_DISAGREEMENT {
            return Err(ModelError::Inconsistent {
                what: format!("{what} and {other}"),
                deviation,
            });
        }
        Ok(())
    }

    /// The traditional model describing the same sensor: `S = K⁻¹`, `c = −K⁻¹ b`.
    pub fn to_traditional(&self) -> Result<TraditionalModel, ModelError> {
        let s = invert(&self.k, "direct k")?;
        Ok(TraditionalModel {
            s,
            c: -(s * self.bias),
        })
    }
}

impl TraditionalModel {
    /// The ideal sensor: `N = x`.
    pub fn identity() -> Self {
        Self {
            s: Matrix3::identity(),
            c: Vector3::zeros(),
        }
    }

    /// The raw output this sensor gives for the true input `x` (no noise): `S x + c`.
    pub fn forward(&self, input: &Vector3<f64>) -> Vector3<f64> {
        self.s * input + self.c
    }

    /// Compensate one raw triad the traditional way, solving `S x = N − c` (an LU
    /// solve: what a system pays every sample when it does not cache the inverse).
    pub fn compensate(&self, raw: &Vector3<f64>) -> Result<Vector3<f64>, ModelError> {
        check_invertible(&self.s, "traditional s")?;
        self.s
            .lu()
            .solve(&(raw - self.c))
            .ok_or_else(|| singular(&self.s, "traditional s"))
    }

    /// The direct model describing the same sensor: `K = S⁻¹`, `b = −S⁻¹ c`
    /// (the "inverse computed once" form of the traditional compensation).
    pub fn to_direct(&self) -> Result<DirectModel, ModelError> {
        let k = invert(&self.s, "traditional s")?;
        Ok(DirectModel {
            k,
            bias: -(k * self.c),
        })
    }
}

/// σ_max / σ_min of `m` (∞ when it is singular or its SVD is not finite).
fn condition_number(m: &Matrix3<f64>) -> f64 {
    let sv = m.svd(false, false).singular_values;
    let (max, min) = (sv.max(), sv.min());
    if !max.is_finite() || min.is_nan() || min <= 0.0 {
        return f64::INFINITY;
    }
    max / min
}

/// |det m| relative to the product of its row norms or of its column norms, whichever
/// is larger (Hadamard's ratio, in [0, 1]): invariant to scaling the rows (the output
/// units of a traditional `S`) or the columns (the raw units of a direct `K`). 0 for
/// a zero row or column; NaN when `m` is not finite.
pub fn relative_det(m: &Matrix3<f64>) -> f64 {
    let det = m.determinant().abs();
    let rows: f64 = m.row_iter().map(|r| r.norm()).product();
    let cols: f64 = m.column_iter().map(|c| c.norm()).product();
    let ratio = |p: f64| if p > 0.0 { det / p } else { 0.0 };
    ratio(rows).max(ratio(cols))
}

fn singular(m: &Matrix3<f64>, what: &str) -> ModelError {
    ModelError::Singular {
        what: what.into(),
        relative: relative_det(m),
    }
}

fn check_invertible(m: &Matrix3<f64>, what: &str) -> Result<(), ModelError> {
    let relative = relative_det(m);
    if !m.determinant().is_finite() || relative.is_nan() || relative < MIN_RELATIVE_DET {
        return Err(singular(m, what));
    }
    Ok(())
}

fn invert(m: &Matrix3<f64>, what: &str) -> Result<Matrix3<f64>, ModelError> {
    check_invertible(m, what)?;
    m.try_inverse().ok_or_else(|| singular(m, what))
}

/// Both triads of a MIMU under one model kind.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Imu<M> {
    /// Gyro triad (°/s domain).
    pub gyro: M,
    /// Accelerometer triad (g domain).
    pub accel: M,
}

impl<M> Imu<M> {
    /// The triad `sensor` names.
    pub fn of(&self, sensor: Sensor) -> &M {
        match sensor {
            Sensor::Gyro => &self.gyro,
            Sensor::Accel => &self.accel,
        }
    }
}

impl Imu<DirectModel> {
    /// Traditional models of both triads.
    pub fn to_traditional(&self) -> Result<Imu<TraditionalModel>, ModelError> {
        Ok(Imu {
            gyro: self.gyro.to_traditional()?,
            accel: self.accel.to_traditional()?,
        })
    }
}

impl Imu<TraditionalModel> {
    /// Direct models of both triads.
    pub fn to_direct(&self) -> Result<Imu<DirectModel>, ModelError> {
        Ok(Imu {
            gyro: self.gyro.to_direct()?,
            accel: self.accel.to_direct()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_sensor() -> TraditionalModel {
        TraditionalModel {
            s: Matrix3::new(
                1.01, 0.002, -0.008, -0.003, 0.99, 0.005, 0.004, -0.006, 1.005,
            ),
            c: Vector3::new(0.5, -0.3, 0.2),
        }
    }

    #[test]
    fn direct_and_traditional_round_trip() {
        let t = sample_sensor();
        let d = t.to_direct().unwrap();
        let back = d.to_traditional().unwrap();
        assert!((back.s - t.s).norm() < 1e-12);
        assert!((back.c - t.c).norm() < 1e-12);
    }

    #[test]
    fn both_compensations_invert_the_forward_model() {
        let t = sample_sensor();
        let d = t.to_direct().unwrap();
        let x = Vector3::new(250.0, -120.0, 3600.0);
        let n = t.forward(&x);
        assert!((d.apply(&n) - x).norm() < 1e-9);
        assert!((t.compensate(&n).unwrap() - x).norm() < 1e-9);
    }

    // Defect of issue 11: a direct k with k33 = 1e38 (or a singular one) was accepted.
    #[test]
    fn absurd_direct_k_is_refused() {
        let fs = Vector3::new(300.0, 300.0, 3600.0);
        let good = sample_sensor().to_direct().unwrap();
        good.check_plausible(Sensor::Gyro, &fs, "gyro.k").unwrap();
        let mut huge = good;
        huge.k[(2, 2)] = 1e38;
        assert!(matches!(
            huge.check_plausible(Sensor::Gyro, &fs, "gyro.k"),
            Err(ModelError::IllConditioned { .. })
        ));
        let mut big = good;
        big.k *= 1e6; // well conditioned, but 3.6e9 deg/s at full scale
        let e = big
            .check_plausible(Sensor::Gyro, &fs, "gyro.k")
            .unwrap_err();
        assert!(matches!(e, ModelError::Implausible { .. }), "{e}");
        assert!(e.to_string().contains("deg/s"), "{e}");
        let mut flat = good;
        flat.k.set_row(2, &(flat.k.row(0) * 2.0));
        assert!(matches!(
            flat.check_plausible(Sensor::Gyro, &fs, "gyro.k"),
            Err(ModelError::IllConditioned { .. })
        ));
    }

    #[test]
    fn direct_k_must_agree_with_traditional_s() {
        let t = sample_sensor();
        let d = t.to_direct().unwrap();
        d.check_consistent(&t, "gyro.k", "traditional.gyro.s")
            .unwrap();
        let mut other = d;
        other.k[(0, 1)] += 0.2;
        let e = other
            .check_consistent(&t, "gyro.k", "traditional.gyro.s")
            .unwrap_err();
        assert!(e.to_string().contains("traditional.gyro.s"), "{e}");
    }

    #[test]
    fn singular_scale_matrix_is_refused() {
        let t = TraditionalModel {
            s: Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0),
            c: Vector3::zeros(),
        };
        assert!(matches!(t.to_direct(), Err(ModelError::Singular { .. })));
    }

    // Issue 12: the singularity test is relative. A numerically singular S (third row
    // the sum of the others, to rounding) is refused at any scale, a good one accepted
    // at any scale; an absolute bound on det did the opposite at 1e-6 and 1e6.
    #[test]
    fn singularity_is_relative_to_the_scale() {
        let good = sample_sensor().s;
        let mut flat = good;
        let sum = good.row(0) + good.row(1);
        flat.set_row(2, &(sum * (1.0 + 1e-13)));
        for scale in [1e-6, 1.0, 1e6] {
            let s = TraditionalModel {
                s: flat * scale,
                c: Vector3::zeros(),
            };
            let e = s.to_direct().unwrap_err();
            assert!(
                matches!(e, ModelError::Singular { relative, .. } if relative < 1e-9),
                "{e}"
            );
            assert!(
                e.to_string()
                    .contains("of the product of its row or column"),
                "{e}"
            );
            let ok = TraditionalModel {
                s: good * scale,
                c: Vector3::repeat(scale),
            };
            let d = ok.to_direct().unwrap();
            // The inverse of the scaled sensor is the scaled inverse.
            let want = sample_sensor().to_direct().unwrap().k / scale;
            assert!(((d.k - want).abs().max() / want.abs().max()) < 1e-12);
            assert!((d.to_traditional().unwrap().s - ok.s).abs().max() < 1e-9 * scale);
        }
        // Counts: K of a 4096 LSB/g triad has det ~1e-11, far below the old 1e-9.
        let k = sample_sensor().to_direct().unwrap().k / 4096.0;
        assert!(k.determinant().abs() < 1e-9);
        assert!((relative_det(&k) - relative_det(&(k * 4096.0))).abs() < 1e-12);
        // Units of one axis only (a row of S, a column of K) do not matter either.
        let mut mixed = good;
        mixed.set_row(2, &(good.row(2) * 1e8));
        assert!(relative_det(&good) > 0.999 && relative_det(&mixed) > 0.999);
        assert_eq!(relative_det(&Matrix3::zeros()), 0.0);
    }
}
