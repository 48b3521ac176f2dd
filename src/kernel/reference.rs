//! The plain f64 reference every fast kernel is checked against: one triad at a time,
//! straight from the models of `crate::model`, in wire units (rad/s, m/s²).

use super::{Method, WIRE_SCALE};
use crate::coeffs::Coefficients;
use nalgebra::Vector3;

/// Compensate one sample (raw gyro and accel triads, sensor units) at temperature
/// `temp_c` (°C) with `method`, returning (angular rate rad/s, specific force m/s²).
///
/// The models are the exact ones at `temp_c`, as [`Coefficients::compensate_direct`]
/// and [`Coefficients::compensate_traditional`] define them, g-sensitivity included:
/// direct `f = K_a(T) N_a + b_a(T)`, `ω = K_g(T) N_g + G f + b_g(T)`; the traditional
/// methods (both: the exact model, whatever a kernel caches) `f = S_a(T)⁻¹ (N_a −
/// c_a(T))`, `ω = S_g(T)⁻¹ (N_g − c_g(T) − H f)`, solved with an LU decomposition.
/// `None` (no temperature), or coefficients without temperature terms, use the models
/// as stored, i.e. at their reference temperature. A finite temperature outside the
/// method's valid range ([`super::valid_temperature_range_c`]) is clamped to its
/// nearest edge, as the kernels do. `Relay` returns the raw values. A singular `s`
/// gives NaN in both triads, a non-finite temperature with temperature terms NaN where
/// the terms apply.
pub fn compensate_f64(
    method: Method,
    coeffs: &Coefficients,
    gyro_raw: [f64; 3],
    accel_raw: [f64; 3],
    temp_c: Option<f64>,
) -> ([f64; 3], [f64; 3]) {
    let (gs, as_) = WIRE_SCALE;
    let g = Vector3::from(gyro_raw);
    let a = Vector3::from(accel_raw);
    let temp_c = match (temp_c, super::valid_temperature_range_c(method, coeffs)) {
        (Some(t), Some([lo, hi])) if t.is_finite() => Some(t.max(lo).min(hi)),
        (t, _) => t,
    };
    let (rate_deg_s, force_g) = match method {
        Method::Direct => coeffs.compensate_direct(&g, &a, temp_c),
        Method::InversePerSample | Method::InverseCached | Method::InverseTextbook => coeffs
            .compensate_traditional(&g, &a, temp_c)
            .unwrap_or((Vector3::repeat(f64::NAN), Vector3::repeat(f64::NAN))),
        Method::Relay => return (gyro_raw, accel_raw),
    };
    ((rate_deg_s * gs).into(), (force_g * as_).into())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Before the temperature argument the reference applied thermal coefficients at
    /// their reference temperature, so the monitor's check could not see a kernel that
    /// ignored the temperature.
    #[test]
    fn the_reference_uses_the_exact_model_at_the_temperature() {
        let coeffs = super::super::thermal_example().unwrap();
        let (g, a) = ([100.0, -50.0, 1000.0], [1.0, -0.5, 0.2]);
        let (gs, as_) = WIRE_SCALE;
        for t in [0.0, 25.0, 47.3, 70.0] {
            let d = coeffs.direct_at(t);
            let (rg, ra) = compensate_f64(Method::Direct, &coeffs, g, a, Some(t));
            let want_g = d.gyro.apply(&Vector3::from(g)) * gs;
            let want_a = d.accel.apply(&Vector3::from(a)) * as_;
            assert!((Vector3::from(rg) - want_g).abs().max() < 1e-12);
            assert!((Vector3::from(ra) - want_a).abs().max() < 1e-12);
            // The traditional answer solves S(T) x = N − c(T).
            let tr = coeffs.traditional_at(t);
            for m in [Method::InversePerSample, Method::InverseCached] {
                let (xg, xa) = compensate_f64(m, &coeffs, g, a, Some(t));
                let back = tr.gyro.s * (Vector3::from(xg) / gs) + tr.gyro.c;
                assert!((back - Vector3::from(g)).abs().max() < 1e-9);
                let back = tr.accel.s * (Vector3::from(xa) / as_) + tr.accel.c;
                assert!((back - Vector3::from(a)).abs().max() < 1e-12);
            }
        }
        // No temperature: the models as stored (at t_ref_c = 25 °C).
        assert_eq!(
            compensate_f64(Method::Direct, &coeffs, g, a, None),
            compensate_f64(Method::Direct, &coeffs, g, a, Some(25.0))
        );
        assert_ne!(
            compensate_f64(Method::Direct, &coeffs, g, a, None),
            compensate_f64(Method::Direct, &coeffs, g, a, Some(60.0))
        );
        let (ng, na) = compensate_f64(Method::Direct, &coeffs, g, a, Some(f64::NAN));
        assert!(ng.iter().chain(&na).all(|x| x.is_nan()));
    }
}
