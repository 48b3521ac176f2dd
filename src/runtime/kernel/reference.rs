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
