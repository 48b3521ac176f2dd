//! The sensor's description, independent of how it is calibrated or simulated: the
//! full-scale range of each axis, in the sensor's raw units. The simulator, the
//! estimators (saturation checks) and the compensator's status flags all read it from
//! here, so the lower layers never import the simulator.

use nalgebra::Vector3;

/// Full-scale ranges of the paper's unit: x/y gyros ±300, z (spin axis) ±3600, in
/// nominal raw units (°/s).
pub const PAPER_GYRO_FULL_SCALE: [f64; 3] = [300.0, 300.0, 3600.0];
/// Full-scale range of the paper's MSA6000D-50 accelerometers, nominal raw units (g).
pub const PAPER_ACCEL_FULL_SCALE: [f64; 3] = [50.0, 50.0, 50.0];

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
