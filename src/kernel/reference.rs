//! The plain f64 reference every fast kernel is checked against: one triad at a time,
//! straight from the models of `crate::model`, in wire units (rad/s, m/s²).

use super::{Method, WIRE_SCALE};
use crate::coeffs::Coefficients;
use nalgebra::Vector3;

/// Compensate one sample (raw gyro and accel triads, sensor units) with `method`,
/// returning (angular rate rad/s, specific force m/s²). The traditional methods solve
/// `S x = N − c` with an LU decomposition; `Relay` returns the raw values. A singular
/// `s` gives NaN (the kernels refuse it at construction).
pub fn compensate_f64(
    method: Method,
    coeffs: &Coefficients,
    gyro_raw: [f64; 3],
    accel_raw: [f64; 3],
) -> ([f64; 3], [f64; 3]) {
    let (gs, as_) = WIRE_SCALE;
    let g = Vector3::from(gyro_raw);
    let a = Vector3::from(accel_raw);
    let (gyro, accel) = match method {
        Method::Direct => (
            coeffs.direct.gyro.apply(&g) * gs,
            coeffs.direct.accel.apply(&a) * as_,
        ),
        Method::InversePerSample | Method::InverseCached => {
            let nan = Vector3::repeat(f64::NAN);
            (
                coeffs.traditional.gyro.compensate(&g).unwrap_or(nan) * gs,
                coeffs.traditional.accel.compensate(&a).unwrap_or(nan) * as_,
            )
        }
        Method::Relay => (g, a),
    };
    (gyro.into(), accel.into())
}
