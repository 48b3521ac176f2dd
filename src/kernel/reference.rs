//! The plain f64 reference every fast kernel is checked against: one triad at a time,
//! straight from the models of `crate::model`, in wire units (rad/s, m/s²).

use super::{Method, WIRE_SCALE};
use crate::coeffs::Coefficients;
use nalgebra::Vector3;

/// Compensate one sample (raw gyro and accel triads, sensor units) at temperature
/// `temp_c` (°C) with `method`, returning (angular rate rad/s, specific force m/s²).
///
/// The models are the exact ones at `temp_c`: direct `K(T) N + b(T)`; the traditional
/// methods (both: the exact model, whatever a kernel caches) solve
/// `S(T) x = N − c(T)` with an LU decomposition. `None` (no temperature), or
/// coefficients without temperature terms, use the models as stored, i.e. at their
/// reference temperature. `Relay` returns the raw values. A singular `s`, or a
/// non-finite temperature with temperature terms, gives NaN.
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
    let (gyro, accel) = match method {
        Method::Direct => {
            let d = match temp_c {
                Some(t) => coeffs.direct_at(t),
                None => coeffs.direct,
            };
            (d.gyro.apply(&g) * gs, d.accel.apply(&a) * as_)
        }
        Method::InversePerSample | Method::InverseCached => {
            let nan = Vector3::repeat(f64::NAN);
            let t = match temp_c {
                Some(t) => coeffs.traditional_at(t),
                None => coeffs.traditional,
            };
            (
                t.gyro.compensate(&g).unwrap_or(nan) * gs,
                t.accel.compensate(&a).unwrap_or(nan) * as_,
            )
        }
        Method::Relay => (g, a),
    };
    (gyro.into(), accel.into())
}
