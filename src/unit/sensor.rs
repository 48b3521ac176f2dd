//! The sensor's description, independent of how it is calibrated or simulated: the
//! full-scale range of each axis, in the sensor's raw units. The simulator, the
//! estimators (saturation checks) and the compensator's status flags all read it from
//! here, so the lower layers never import the simulator.

use nalgebra::Vector3;

/// Full-scale ranges of the paper's unit: x/y gyros ±300, z (spin axis) ±3600, in
/// nominal raw units (°/s). These are the datasheets' nominal measuring ranges; the
/// compensator flags saturation at them for a coefficient file without `[sensor]`.
pub const PAPER_GYRO_FULL_SCALE: [f64; 3] = [300.0, 300.0, 3600.0];
/// Full-scale range of the paper's MSA6000D-50 accelerometers, nominal raw units (g).
pub const PAPER_ACCEL_FULL_SCALE: [f64; 3] = [50.0, 50.0, 50.0];

/// Margin of the default simulated unit's output range over its nominal range, in
/// percent. A real sensor's output clamps somewhat beyond the range its datasheet
/// guarantees (typically +10 to +20 %); with none, the paper's ±300 and ±3600 °/s test
/// points (scale factor above 1 plus bias) clamp and are never calibrated. A whole
/// percentage keeps the ranges exact (300 → 345, 3600 → 4140, 50 → 57.5).
pub const SIMULATED_HEADROOM_PERCENT: f64 = 15.0;

/// Full-scale range of every axis in raw units: a raw output with `|N| >= range`
/// is saturated. Written as the `[sensor]` table of a coefficient file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullScale {
    /// Gyro x, y, z, raw units.
    pub gyro: Vector3<f64>,
    /// Accelerometer x, y, z, raw units.
    pub accel: Vector3<f64>,
}

impl FullScale {
    /// The full scale of the triad `sensor` names, raw units.
    pub fn of(&self, sensor: crate::model::Sensor) -> Vector3<f64> {
        match sensor {
            crate::model::Sensor::Gyro => self.gyro,
            crate::model::Sensor::Accel => self.accel,
        }
    }

    /// The paper's unit (the default simulated unit).
    pub fn paper_unit() -> Self {
        Self {
            gyro: Vector3::from(PAPER_GYRO_FULL_SCALE),
            accel: Vector3::from(PAPER_ACCEL_FULL_SCALE),
        }
    }

    /// The default simulated unit's output range: the paper's nominal ranges plus
    /// [`SIMULATED_HEADROOM_PERCENT`] (±345, ±345, ±4140 °/s; ±57.5 g, nominal raw
    /// units). The default full scale of the estimator and of `mimu calibrate`.
    pub fn simulated_unit() -> Self {
        Self::paper_unit().with_headroom_percent(SIMULATED_HEADROOM_PERCENT)
    }

    /// Every axis's range widened by `percent` (e.g. 15: ×1.15).
    pub fn with_headroom_percent(&self, percent: f64) -> Self {
        let widen = |r: &Vector3<f64>| r.map(|v| v * (100.0 + percent) / 100.0);
        Self {
            gyro: widen(&self.gyro),
            accel: widen(&self.accel),
        }
    }

    /// No range at all (every axis infinite): nothing is ever saturated. For exact,
    /// noise-free units and records whose full scale is unknown.
    pub fn unlimited() -> Self {
        Self {
            gyro: Vector3::repeat(f64::INFINITY),
            accel: Vector3::repeat(f64::INFINITY),
        }
    }

    /// Whether every axis has a finite range (only such a full scale can be written to
    /// a coefficient file, which holds finite numbers only).
    pub fn is_finite(&self) -> bool {
        self.gyro
            .iter()
            .chain(self.accel.iter())
            .all(|r| r.is_finite())
    }
}

impl Default for FullScale {
    fn default() -> Self {
        Self::paper_unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_simulated_unit_has_15_percent_headroom_exactly() {
        let fs = FullScale::simulated_unit();
        assert_eq!(fs.gyro, Vector3::new(345.0, 345.0, 4140.0));
        assert_eq!(fs.accel, Vector3::repeat(57.5));
    }
}
