//! Per-sample status bits of the corrected stream: a raw value that is saturated or not
//! finite is flagged, never passed on as silent garbage.

use super::TriadsIn;

/// A gyro axis read at or beyond its full-scale range.
pub const SATURATED_GYRO: u8 = 1 << 0;
/// An accelerometer axis read at or beyond its full-scale range.
pub const SATURATED_ACCEL: u8 = 1 << 1;
/// A gyro axis was NaN or infinite.
pub const NON_FINITE_GYRO: u8 = 1 << 2;
/// An accelerometer axis was NaN or infinite.
pub const NON_FINITE_ACCEL: u8 = 1 << 3;

/// Full-scale ranges in raw units: `|N| >= limit` is saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawLimits {
    /// Gyro x, y, z.
    pub gyro: [f32; 3],
    /// Accel x, y, z.
    pub accel: [f32; 3],
}

impl RawLimits {
    /// The paper's unit in nominal raw units: gyros ±300, ±300, ±3600 (°/s), accels ±50 (g).
    pub fn default_unit() -> Self {
        let g = crate::simulate::truth::GYRO_RANGE_DEG_S;
        let a = crate::simulate::truth::ACCEL_RANGE_G as f32;
        Self {
            gyro: [g[0] as f32, g[1] as f32, g[2] as f32],
            accel: [a; 3],
        }
    }
}

#[inline(always)]
fn triad_bits(v: [f32; 3], limit: &[f32; 3], saturated: u8, non_finite: u8) -> u8 {
    let mut sat = false;
    let mut bad = false;
    for k in 0..3 {
        // NaN compares false against everything, so it is caught by !is_finite only.
        sat |= v[k].abs() >= limit[k] && v[k].is_finite();
        bad |= !v[k].is_finite();
    }
    ((sat as u8) * saturated) | ((bad as u8) * non_finite)
}

/// Write the status bits of every sample of the batch into `status`
/// (`min(input.len(), status.len())` samples).
pub fn flag_batch(limits: &RawLimits, input: &TriadsIn<'_, f32>, status: &mut [u8]) {
    let n = input.len().min(status.len());
    let g = input.gyro.map(|s| &s[..n]);
    let a = input.accel.map(|s| &s[..n]);
    for (i, st) in status[..n].iter_mut().enumerate() {
        *st = triad_bits(
            [g[0][i], g[1][i], g[2][i]],
            &limits.gyro,
            SATURATED_GYRO,
            NON_FINITE_GYRO,
        ) | triad_bits(
            [a[0][i], a[1][i], a[2][i]],
            &limits.accel,
            SATURATED_ACCEL,
            NON_FINITE_ACCEL,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_saturation_and_non_finite_per_triad() {
        let limits = RawLimits::default_unit();
        let gx = [0.0, 300.0, f32::NAN, 10.0, -3600.0];
        let gy = [0.0; 5];
        let gz = [0.0, 0.0, 0.0, 0.0, 0.0];
        let ax = [0.0, 0.0, 0.0, f32::INFINITY, -50.0];
        let zeros = [0.0f32; 5];
        let input = TriadsIn {
            gyro: [&gx, &gy, &gz],
            accel: [&ax, &zeros, &zeros],
        };
        let mut st = [0xffu8; 5];
        flag_batch(&limits, &input, &mut st);
        assert_eq!(
            st,
            [
                0,
                SATURATED_GYRO,
                NON_FINITE_GYRO,
                NON_FINITE_ACCEL,
                // −3600 on x is far beyond x's ±300 range; −50 g is accel full scale.
                SATURATED_GYRO | SATURATED_ACCEL
            ]
        );
        // 3600 is within z's range only up to full scale: at it, saturated.
        let gz2 = [0.0, 0.0, 0.0, 0.0, 3600.0];
        let input = TriadsIn {
            gyro: [&zeros, &zeros, &gz2],
            accel: [&zeros, &zeros, &zeros],
        };
        flag_batch(&limits, &input, &mut st);
        assert_eq!(st[4], SATURATED_GYRO);
        assert_eq!(st[..4], [0, 0, 0, 0]);
    }
}
