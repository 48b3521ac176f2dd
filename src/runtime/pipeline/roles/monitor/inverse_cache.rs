//! The f64 reference of the cached inverse, with `S(T)⁻¹` computed once per
//! temperature reading.
//!
//! The check of `inverse-cached` evaluates the exact traditional model at three
//! temperatures a sample (the reading and ± one cache quantum, for the allowance of
//! caching). Solving `S(T) x = N − c(T)` anew for each cost the monitor more than a
//! batch period at 10⁶ samples/s, so its chain fell behind by milliseconds; a reading
//! lasts ~10³ samples of the default thermal stream, and the inverse per reading is the
//! same f64 model (it differs from the LU solve by rounding, ~1e-16 relative, far below
//! the check's f32 bound).

use crate::coeffs::Coefficients;
use crate::kernel::WIRE_SCALE;
use crate::model::{DirectModel, Imu};
use nalgebra::Vector3;

/// Readings kept: the reading and its two neighbours a quantum away.
const KEPT: usize = 4;

/// The traditional model inverted at the last few temperatures seen.
#[derive(Debug, Default)]
pub(crate) struct InverseAtTemperature {
    /// (temperature bits, `S(T)⁻¹` and `−S(T)⁻¹ c(T)` per triad; `None`: singular).
    kept: Vec<(u64, Option<Imu<DirectModel>>)>,
    /// The entry replaced next when all are taken.
    next: usize,
}

impl InverseAtTemperature {
    /// `(ω rad/s, f m/s²)` of the traditional model at `temp_c` (°C, already clamped
    /// to the valid range): `f = S_a⁻¹ (N_a − c_a)`, `ω = S_g⁻¹ (N_g − c_g − H f)`;
    /// NaN where an `S` is singular.
    pub fn compensate(
        &mut self,
        coeffs: &Coefficients,
        gyro_raw: [f64; 3],
        accel_raw: [f64; 3],
        temp_c: f64,
    ) -> ([f64; 3], [f64; 3]) {
        let Some(m) = self.model_at(coeffs, temp_c) else {
            return ([f64::NAN; 3], [f64::NAN; 3]);
        };
        let force_g = m.accel.apply(&Vector3::from(accel_raw));
        let gyro = Vector3::from(gyro_raw);
        let gyro = match &coeffs.g_sensitivity {
            Some(g) => gyro - g.traditional * force_g,
            None => gyro,
        };
        let rate_deg_s = m.gyro.apply(&gyro);
        let (gs, as_) = WIRE_SCALE;
        ((rate_deg_s * gs).into(), (force_g * as_).into())
    }

    fn model_at(&mut self, coeffs: &Coefficients, temp_c: f64) -> Option<Imu<DirectModel>> {
        let bits = temp_c.to_bits();
        if let Some((_, m)) = self.kept.iter().find(|(b, _)| *b == bits) {
            return *m;
        }
        let t = coeffs.traditional_at(temp_c);
        let m = match (t.gyro.to_direct(), t.accel.to_direct()) {
            (Ok(gyro), Ok(accel)) => Some(Imu { gyro, accel }),
            _ => None,
        };
        if self.kept.len() < KEPT {
            self.kept.push((bits, m));
        } else {
            self.kept[self.next] = (bits, m);
            self.next = (self.next + 1) % KEPT;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::reference::compensate_f64;
    use crate::kernel::Method;
    use crate::simulate::thermal_example;

    #[test]
    fn the_inverse_per_reading_is_the_exact_traditional_model() {
        let coeffs = thermal_example().unwrap();
        let mut cache = InverseAtTemperature::default();
        let (g, a) = ([100.0, -50.0, 1000.0], [1.0, -0.5, 0.2]);
        // Repeats and more readings than are kept: hits and replacements.
        for t in [25.0, 25.0, 30.1, 30.2, 30.3, 31.0, 25.0, 30.1] {
            let (cg, ca) = cache.compensate(&coeffs, g, a, t);
            let (rg, ra) = compensate_f64(Method::InverseCached, &coeffs, g, a, Some(t));
            for k in 0..3 {
                assert!(
                    (cg[k] - rg[k]).abs() <= 1e-12 * rg[k].abs().max(1.0),
                    "{t} °C"
                );
                assert!(
                    (ca[k] - ra[k]).abs() <= 1e-12 * ra[k].abs().max(1.0),
                    "{t} °C"
                );
            }
        }
        assert_eq!(cache.kept.len(), KEPT);
    }
}
