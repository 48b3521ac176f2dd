//! Units and conversions. The calibration domain (turntable records, coefficient files)
//! works in °/s and g, as the paper does; the wire follows ROS REP 145: angular rate in
//! rad/s and specific force in m/s².

/// Standard gravity, m/s² per g (the conventional value, ISO 80000-3).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

/// Radians per degree.
pub const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;

/// Earth's rotation rate (WGS-84), °/s.
pub const EARTH_RATE_DEG_S: f64 = 7.292_115e-5 / RAD_PER_DEG;
