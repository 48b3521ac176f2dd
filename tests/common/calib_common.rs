//! What the calibration tests share: the estimate's options for a simulated unit
//! (the Earth rate's latitude and the output ranges; the rest as by default).

#![allow(dead_code)]

use mimu::estimate::EstimateOptions;
use mimu::sensor::FullScale;
use nalgebra::Vector3;

/// The estimate's options with the Earth rate at `latitude_deg` (°, `None`: not
/// corrected) and the output ranges `full_scale` (beyond them a sample is saturated);
/// the pair tolerance and the g-sensitivity mode are the defaults.
pub fn estimate_options(latitude_deg: Option<f64>, full_scale: FullScale) -> EstimateOptions {
    EstimateOptions {
        latitude_deg,
        full_scale,
        ..EstimateOptions::default()
    }
}

/// The full scale of a simulated unit's clamp ranges (`±range` per axis, raw units).
pub fn full_scale_of(gyro_raw: Vector3<f64>, accel_raw: Vector3<f64>) -> FullScale {
    FullScale {
        gyro: gyro_raw,
        accel: accel_raw,
    }
}
