//! A simulated unit with a gyro scale-factor nonlinearity, wrapping [`ImuTruth`].
//!
//! Each gyro axis's linear output `L_j = (S ω)_j` (before bias) becomes
//! `L_j (1 + e_j (L_j / R_j)² + a_j sign(L_j))`: a cubic scale error that is `e_j`
//! (relative) at the reference output `R_j` (the nominal full scale), and a
//! scale-factor asymmetry `a_j` (the scale for positive rates `1 + a_j`, for negative
//! ones `1 − a_j`, relative). The wrapped truth's noise,
//! quantization and clamping are applied after it, unchanged: the sample is
//! `measure(S⁻¹ (g(S ω)))`, whose forward model gives exactly `g(S ω) + c`.

use super::truth::ImuTruth;
use super::turntable::{run_procedure, Measured, TurntableConfig};
use crate::procedure::Procedure;
use crate::record::Row;
use crate::sensor::PAPER_GYRO_FULL_SCALE;
use nalgebra::{Matrix3, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;

/// A unit whose gyros have a cubic scale-factor error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonlinearTruth {
    /// The linear unit (its model, noise, quantization, ranges).
    pub base: ImuTruth,
    /// Relative scale error `e_j` at `reference_deg_s` per axis (5e-4 = 500 ppm).
    pub gyro_cubic_error: Vector3<f64>,
    /// Output at which the error is `e_j`, raw units (nominal full scale).
    pub reference_raw: Vector3<f64>,
    /// Scale-factor asymmetry `a_j` per axis, relative (0 by default).
    pub gyro_asymmetry: Vector3<f64>,
    /// `S⁻¹` of the gyro model, cached.
    s_inv: Matrix3<f64>,
}

impl NonlinearTruth {
    /// `base` with a cubic gyro scale error of `error` (relative) at `reference_raw`;
    /// `None` if the gyro `S` is singular.
    pub fn new(base: ImuTruth, error: Vector3<f64>, reference_raw: Vector3<f64>) -> Option<Self> {
        let s_inv = base.gyro.model.s.try_inverse()?;
        Some(Self {
            base,
            gyro_cubic_error: error,
            reference_raw,
            gyro_asymmetry: Vector3::zeros(),
            s_inv,
        })
    }

    /// The same unit with a scale-factor asymmetry `a_j` (relative) per gyro axis.
    pub fn with_asymmetry(self, asymmetry: Vector3<f64>) -> Self {
        Self {
            gyro_asymmetry: asymmetry,
            ..self
        }
    }

    /// The default unit with `ppm` of cubic scale error at the paper's full scale
    /// (±300, ±300, ±3600 °/s) on every gyro axis, and 20 % headroom on the gyro
    /// range so that the top of the schedule is not saturated.
    pub fn default_unit_with_ppm(ppm: f64) -> Self {
        let mut base = ImuTruth::default_unit();
        base.gyro.range *= 1.2;
        let fs = Vector3::from(PAPER_GYRO_FULL_SCALE);
        Self::new(base, Vector3::repeat(ppm * 1e-6), fs).expect("the default unit's S is regular")
    }

    /// The linear gyro output with the cubic error and the asymmetry, raw units
    /// without the bias.
    pub fn gyro_linear_output(&self, rate_deg_s: &Vector3<f64>) -> Vector3<f64> {
        let l = self.base.gyro.model.s * rate_deg_s;
        Vector3::from_fn(|j, _| {
            let u = l[j] / self.reference_raw[j];
            let sign = if l[j] > 0.0 {
                1.0
            } else if l[j] < 0.0 {
                -1.0
            } else {
                0.0
            };
            l[j] * (1.0 + self.gyro_cubic_error[j] * u * u + self.gyro_asymmetry[j] * sign)
        })
    }

    /// One raw gyro sample for the true rate (°/s).
    pub fn measure_gyro(&self, rate_deg_s: &Vector3<f64>, rng: &mut StdRng) -> Vector3<f64> {
        let x = self.s_inv * self.gyro_linear_output(rate_deg_s);
        self.base.gyro.measure(&x, rng)
    }

    /// The exact coefficient of `N_j³` in the direct model, °/s per raw unit³, to
    /// first order in `e`: `ω ≈ K (N − c) − K_jj e_j N_j³ / R_j²` on axis j.
    pub fn direct_cubic_coefficient(&self) -> Option<Vector3<f64>> {
        let k = self.base.gyro.model.to_direct().ok()?.k;
        Some(Vector3::from_fn(|j, _| {
            -k[(j, j)] * self.gyro_cubic_error[j] / self.reference_raw[j].powi(2)
        }))
    }
}

/// Simulate `procedure` on the nonlinear unit, handing each row to `sink` (as
/// [`super::turntable::simulate_rows`]).
pub fn simulate_rows<E>(
    truth: &NonlinearTruth,
    procedure: &Procedure,
    config: &TurntableConfig,
    seed: u64,
    sink: impl FnMut(&Row<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let mut rng = StdRng::seed_from_u64(seed);
    run_procedure(
        procedure,
        config,
        &mut rng,
        |point, repeat| procedure.record_label(point, repeat),
        |rng, rate, force| Measured {
            gyro_raw: truth.measure_gyro(rate, rng),
            accel_raw: truth.base.accel.measure(force, rng),
            t_ns: None,
            temp_c: None,
        },
        sink,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_is_e_at_the_reference_and_cubic_below() {
        let t = NonlinearTruth::default_unit_with_ppm(500.0);
        let s = t.base.gyro.model.s;
        let w = s.try_inverse().unwrap() * Vector3::new(300.0, 150.0, 0.0);
        let l = t.gyro_linear_output(&w);
        assert!((l[0] / 300.0 - 1.0 - 5e-4).abs() < 1e-12);
        assert!((l[1] / 150.0 - 1.0 - 5e-4 / 4.0).abs() < 1e-12);
        assert!(l[2].abs() < 1e-12);
        // Without noise the sample is the forward model of the distorted output.
        let exact = NonlinearTruth::new(
            t.base.without_imperfections(),
            t.gyro_cubic_error,
            t.reference_raw,
        )
        .unwrap();
        let mut rng = StdRng::seed_from_u64(1);
        let n = exact.measure_gyro(&w, &mut rng);
        assert!((n - (l + t.base.gyro.model.c)).norm() < 1e-9);
    }
}
