//! A moving input for the streaming pipeline: a spinning, coning projectile.
//!
//! Body frame: z is the spin (roll) axis, x and y are the cross axes. The spin rate
//! sweeps between `−spin_amplitude` and `+spin_amplitude` (a sine of period
//! `spin_period_s`), so the z gyro sees up to ±3400 °/s and the misalignment terms that
//! couple z into x and y carry tens of °/s. The cross axes see coning (nutation): a
//! rate vector of amplitude `coning_amplitude` rotating in the x-y plane at
//! `coning_hz`, its amplitude beating slowly. The specific force is the reaction to
//! gravity of a body whose spin angle turns it about z, plus an axial deceleration
//! (drag) that varies and a lateral acceleration from the coning. Every input axis is
//! excited all the time, so every coefficient of `K` matters in the output.

use nalgebra::Vector3;
use std::f64::consts::TAU;

/// Parameters of the projectile motion. Rates in °/s, forces in g, times in s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectileTrajectory {
    /// Peak spin rate about z, °/s.
    pub spin_amplitude_deg_s: f64,
    /// Period of the spin-rate sweep, s.
    pub spin_period_s: f64,
    /// Peak coning rate in the x-y plane, °/s.
    pub coning_amplitude_deg_s: f64,
    /// Coning (nutation) frequency, Hz.
    pub coning_hz: f64,
    /// Frequency of the slow beat of the coning amplitude, Hz.
    pub coning_beat_hz: f64,
    /// Mean axial deceleration (drag), g.
    pub drag_g: f64,
    /// Amplitude of the drag variation, g.
    pub drag_variation_g: f64,
    /// Peak lateral acceleration from the coning, g.
    pub lateral_g: f64,
    /// Elevation of the body's z axis above the horizon, degrees (how gravity splits
    /// between the axial and the cross axes).
    pub elevation_deg: f64,
}

impl Default for ProjectileTrajectory {
    /// Within the ranges of the paper's unit (±300, ±300, ±3600 °/s; ±50 g) with margin:
    /// spin ±3400 °/s with a 6 s sweep, coning 150 °/s at 7 Hz beating at 0.3 Hz, drag
    /// 3 ± 2 g, lateral 4 g, elevation 30°.
    fn default() -> Self {
        Self {
            spin_amplitude_deg_s: 3400.0,
            spin_period_s: 6.0,
            coning_amplitude_deg_s: 150.0,
            coning_hz: 7.0,
            coning_beat_hz: 0.3,
            drag_g: 3.0,
            drag_variation_g: 2.0,
            lateral_g: 4.0,
            elevation_deg: 30.0,
        }
    }
}

impl ProjectileTrajectory {
    /// Spin rate about z at time `t_s`, °/s.
    pub fn spin_rate_deg_s(&self, t_s: f64) -> f64 {
        self.spin_amplitude_deg_s * (TAU * t_s / self.spin_period_s).sin()
    }

    /// Spin angle at `t_s` (the integral of the spin rate from 0), radians.
    pub fn spin_angle_rad(&self, t_s: f64) -> f64 {
        let w = TAU / self.spin_period_s;
        (self.spin_amplitude_deg_s * crate::units::RAD_PER_DEG) / w * (1.0 - (w * t_s).cos())
    }

    /// Body angular rate (°/s) and specific force (g) at time `t_s`.
    pub fn at(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let beat = 0.6 + 0.4 * (TAU * self.coning_beat_hz * t_s).cos();
        let phase = TAU * self.coning_hz * t_s;
        let cone = self.coning_amplitude_deg_s * beat;
        let rate = Vector3::new(
            cone * phase.cos(),
            cone * phase.sin(),
            self.spin_rate_deg_s(t_s),
        );
        let el = self.elevation_deg * crate::units::RAD_PER_DEG;
        let phi = self.spin_angle_rad(t_s);
        let g_cross = el.cos();
        let drag = self.drag_g + self.drag_variation_g * (TAU * t_s / 2.5).sin();
        let lateral = self.lateral_g * beat;
        let force = Vector3::new(
            g_cross * phi.cos() + lateral * (phase + 0.5).sin(),
            -g_cross * phi.sin() + lateral * (phase + 0.5).cos(),
            el.sin() - drag,
        );
        (rate, force)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::{PAPER_ACCEL_FULL_SCALE, PAPER_GYRO_FULL_SCALE};

    fn sweep() -> impl Iterator<Item = (Vector3<f64>, Vector3<f64>)> {
        let t = ProjectileTrajectory::default();
        (0..60_000).map(move |i| t.at(i as f64 * 1e-4))
    }

    #[test]
    fn default_trajectory_stays_inside_the_sensor_ranges() {
        for (w, f) in sweep() {
            for i in 0..3 {
                assert!(
                    w[i].abs() < 0.97 * PAPER_GYRO_FULL_SCALE[i],
                    "axis {i}: {w:?}"
                );
                assert!(f[i].abs() < PAPER_ACCEL_FULL_SCALE[i]);
            }
        }
    }

    #[test]
    fn z_spin_reaches_3400_deg_s_both_ways_and_cross_axes_move() {
        let (mut zmax, mut zmin, mut xmax, mut ymax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut fmin = [f64::MAX; 3];
        let mut fmax = [f64::MIN; 3];
        for (w, f) in sweep() {
            zmax = zmax.max(w.z);
            zmin = zmin.min(w.z);
            xmax = xmax.max(w.x.abs());
            ymax = ymax.max(w.y.abs());
            for i in 0..3 {
                fmin[i] = fmin[i].min(f[i]);
                fmax[i] = fmax[i].max(f[i]);
            }
        }
        assert!(zmax > 3390.0 && zmin < -3390.0);
        assert!(xmax > 100.0 && ymax > 100.0);
        for i in 0..3 {
            assert!(fmax[i] - fmin[i] > 1.0, "force axis {i} hardly changes");
        }
    }

    #[test]
    fn spin_angle_is_the_integral_of_the_spin_rate() {
        let t = ProjectileTrajectory::default();
        let dt = 1e-4;
        let mut angle = 0.0;
        for i in 0..20_000 {
            let tm = (i as f64 + 0.5) * dt;
            angle += t.spin_rate_deg_s(tm) * crate::units::RAD_PER_DEG * dt;
        }
        assert!((angle - t.spin_angle_rad(2.0)).abs() < 1e-6);
    }
}
