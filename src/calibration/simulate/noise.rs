//! Noise processes of a static unit and the static raw log they make (docs/formats.md
//! §6), for the noise characterisation (`mimu noise`) and its tests.
//!
//! Each axis gets three independent processes, figures in IEEE 952 terms and in SI
//! (`u` = rad/s for the gyro, m/s² for the accelerometer), two-sided densities as
//! Kalibr gives them:
//!
//! - white rate noise of density `N` (u/√Hz): per sample `N √f_s`, so `σ²(τ) = N²/τ`;
//! - bias instability `B` (u): flicker noise `S(f) = B²/(2π f)` approximated by a sum of
//!   first-order Gauss–Markov processes with correlation times spaced by `√10` over
//!   [`StaticNoise::flicker_band_s`], each of variance `B² ln √10 / π` (the sum of their
//!   Lorentzian spectra is then `B²/(2πf)` inside the band), so
//!   `σ²(τ) = (2 ln 2/π) B²` (the 0.664 B floor) for τ well inside the band;
//! - rate random walk `K` (u/s/√Hz): a bias whose increments are `K √dt`, so
//!   `σ²(τ) = K² τ / 3`.
//!
//! The noise is added to the true input (°/s, g) before the truth's forward model
//! `N = S x + c`, so compensating with `K = S⁻¹` gives it back exactly; the truth's own
//! white noise and quantum are not applied (the processes replace them), its range is.

use super::truth::ImuTruth;
use super::turntable::earth_rate_body_deg_s;
use crate::atomic_file::AtomicFile;
use crate::raw_log::{RawLogWriter, RawSample};
use crate::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::io::{self, Write};
use std::path::Path;
use thiserror::Error;

/// Gauss–Markov correlation times per decade of the flicker approximation.
const GM_PER_DECADE: f64 = 2.0;

/// The noise of one triad (the same on its three axes), SI.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TriadNoise {
    /// White noise density `N`, u/√Hz (Kalibr's `*_noise_density`).
    pub white_density: f64,
    /// Bias instability `B`, u (the Allan floor is 0.664 B).
    pub bias_instability: f64,
    /// Rate random walk `K`, u/s/√Hz (Kalibr's `*_random_walk`).
    pub rate_random_walk: f64,
}

/// A static noise log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticNoise {
    /// Gyro noise, rad/s based.
    pub gyro: TriadNoise,
    /// Accelerometer noise, m/s² based.
    pub accel: TriadNoise,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Length, s.
    pub duration_s: f64,
    /// The shortest and longest Gauss–Markov correlation time of the flicker noise, s
    /// (`None`: 2 sample periods to the log's length).
    pub flicker_band_s: Option<[f64; 2]>,
    /// Specific force of the position, body frame, g (+1 g on the axis up).
    pub force_g: Vector3<f64>,
    /// Latitude, degrees north, for Earth rate in the gyro input; `None`: none.
    pub latitude_deg: Option<f64>,
}

impl Default for StaticNoise {
    /// A MEMS-grade unit, one hour at 200 Hz, z up, no Earth rate: gyro 0.3 °/√h ARW,
    /// 5 °/h bias instability, 3 °/h/√h RRW; accel 60 µg/√Hz, 50 µg, 10 µg/s/√Hz (SI
    /// below).
    fn default() -> Self {
        let g = STANDARD_GRAVITY_M_S2;
        Self {
            gyro: TriadNoise {
                white_density: 0.3 * RAD_PER_DEG / 60.0,
                bias_instability: 5.0 * RAD_PER_DEG / 3600.0,
                rate_random_walk: 3.0 * RAD_PER_DEG / 3600.0 / 60.0,
            },
            accel: TriadNoise {
                white_density: 60e-6 * g,
                bias_instability: 50e-6 * g,
                rate_random_walk: 10e-6 * g,
            },
            rate_hz: 200.0,
            duration_s: 3600.0,
            flicker_band_s: None,
            force_g: Vector3::z(),
            latitude_deg: None,
        }
    }
}

/// A parameter of a static noise log that is out of range; the field named.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("static noise: {field} = {value}: {problem}")]
pub struct StaticNoiseError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is wrong.
    pub problem: &'static str,
}

impl StaticNoise {
    /// Check the parameters.
    pub fn validate(&self) -> Result<(), StaticNoiseError> {
        let bad = |field, value, problem| {
            Err(StaticNoiseError {
                field,
                value,
                problem,
            })
        };
        for (field, value) in [("rate_hz", self.rate_hz), ("duration_s", self.duration_s)] {
            if !(value.is_finite() && value > 0.0) {
                return bad(field, value, "must be a positive finite number");
            }
        }
        let n = self.rate_hz * self.duration_s;
        if !(30.0..=1e10).contains(&n) {
            return bad(
                "duration_s",
                self.duration_s,
                "must give 30 to 1e10 samples",
            );
        }
        for (field, t) in [
            ("gyro.white_density", self.gyro.white_density),
            ("gyro.bias_instability", self.gyro.bias_instability),
            ("gyro.rate_random_walk", self.gyro.rate_random_walk),
            ("accel.white_density", self.accel.white_density),
            ("accel.bias_instability", self.accel.bias_instability),
            ("accel.rate_random_walk", self.accel.rate_random_walk),
        ] {
            if !(t.is_finite() && t >= 0.0) {
                return bad(field, t, "must be a finite number >= 0");
            }
        }
        if let Some([lo, hi]) = self.flicker_band_s {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
                return bad(
                    "flicker_band_s",
                    lo,
                    "must be [shortest, longest] s, 0 < shortest < longest",
                );
            }
        }
        Ok(())
    }

    /// Number of samples.
    pub fn samples(&self) -> u64 {
        (self.rate_hz * self.duration_s).round() as u64
    }

    /// The flicker band used, s.
    pub fn band_s(&self) -> [f64; 2] {
        self.flicker_band_s
            .unwrap_or([2.0 / self.rate_hz, self.duration_s])
    }
}

/// The Gauss–Markov correlation times of a band, s: from the shortest up by
/// `10^(1/GM_PER_DECADE)` until the longest is passed.
pub fn gauss_markov_times(band_s: [f64; 2]) -> Vec<f64> {
    let step = 10f64.powf(1.0 / GM_PER_DECADE);
    let mut t = band_s[0];
    let mut out = Vec::new();
    while t <= band_s[1] * step.sqrt() {
        out.push(t);
        t *= step;
    }
    out
}

/// The variance of each Gauss–Markov process for bias instability `b` (u²).
pub fn gauss_markov_variance(b: f64) -> f64 {
    b * b * (10f64.powf(1.0 / GM_PER_DECADE)).ln() / std::f64::consts::PI
}

/// The Allan variance of the flicker approximation at `tau_s` (exact for the sum of
/// Gauss–Markov processes: `q T²/τ² (2τ/T − 3 + 4e^{−τ/T} − e^{−2τ/T})` each).
pub fn flicker_avar(b: f64, band_s: [f64; 2], tau_s: f64) -> f64 {
    let q = gauss_markov_variance(b);
    gauss_markov_times(band_s)
        .into_iter()
        .map(|t| {
            let x = tau_s / t;
            q / (x * x) * (2.0 * x - 3.0 + 4.0 * (-x).exp() - (-2.0 * x).exp())
        })
        .sum()
}

/// The noise of one axis, one sample at a time.
#[derive(Debug, Clone)]
pub struct NoiseProcess {
    white_sigma: f64,
    /// (decay per sample, drive σ per sample, state) of each Gauss–Markov process.
    gm: Vec<(f64, f64, f64)>,
    rrw_step: f64,
    rrw: f64,
}

impl NoiseProcess {
    /// The processes of `noise` at sample period `dt_s` with the flicker band `band_s`.
    pub fn new<R: Rng + ?Sized>(
        noise: &TriadNoise,
        dt_s: f64,
        band_s: [f64; 2],
        rng: &mut R,
    ) -> Self {
        let q = gauss_markov_variance(noise.bias_instability);
        let gm = if noise.bias_instability > 0.0 {
            gauss_markov_times(band_s)
                .into_iter()
                .map(|t| {
                    let a = (-dt_s / t).exp();
                    // Started in its stationary distribution.
                    let z: f64 = StandardNormal.sample(rng);
                    (a, (q * (1.0 - a * a)).sqrt(), q.sqrt() * z)
                })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            white_sigma: noise.white_density / dt_s.sqrt(),
            gm,
            rrw_step: noise.rate_random_walk * dt_s.sqrt(),
            rrw: 0.0,
        }
    }

    /// The next sample's noise, u.
    #[inline]
    pub fn next<R: Rng + ?Sized>(&mut self, rng: &mut R) -> f64 {
        let mut z = || -> f64 { StandardNormal.sample(rng) };
        let mut x = self.white_sigma * z() + self.rrw;
        for (a, drive, state) in &mut self.gm {
            *state = *a * *state + *drive * z();
            x += *state;
        }
        if self.rrw_step > 0.0 {
            self.rrw += self.rrw_step * z();
        }
        x
    }
}

/// Simulate the static log, handing each sample to `sink` in order.
pub fn simulate_static_noise<E>(
    truth: &ImuTruth,
    noise: &StaticNoise,
    seed: u64,
    mut sink: impl FnMut(&RawSample) -> Result<(), E>,
) -> Result<(), E> {
    let mut rng = StdRng::seed_from_u64(seed);
    let dt = 1.0 / noise.rate_hz;
    let band = noise.band_s();
    let mut gyro: Vec<NoiseProcess> = (0..3)
        .map(|_| NoiseProcess::new(&noise.gyro, dt, band, &mut rng))
        .collect();
    let mut accel: Vec<NoiseProcess> = (0..3)
        .map(|_| NoiseProcess::new(&noise.accel, dt, band, &mut rng))
        .collect();
    let rate_deg_s = noise
        .latitude_deg
        .map(|lat| earth_rate_body_deg_s(&noise.force_g, lat))
        .unwrap_or_else(Vector3::zeros);
    let (g_model, a_model) = (truth.gyro.model, truth.accel.model);
    let clamp =
        |n: Vector3<f64>, r: &Vector3<f64>| Vector3::from_fn(|i, _| n[i].clamp(-r[i], r[i]));
    for i in 0..noise.samples() {
        let w = Vector3::from_fn(|k, _| rate_deg_s[k] + gyro[k].next(&mut rng) / RAD_PER_DEG);
        let f = Vector3::from_fn(|k, _| {
            noise.force_g[k] + accel[k].next(&mut rng) / STANDARD_GRAVITY_M_S2
        });
        sink(&RawSample {
            line: 0,
            t_ns: (i as f64 * dt * 1e9).round() as u64,
            gyro_raw: clamp(g_model.forward(&w), &truth.gyro.range).into(),
            accel_raw: clamp(a_model.forward(&f), &truth.accel.range).into(),
            temp_c: None,
        })?;
    }
    Ok(())
}

/// Simulate the static log and write it as a raw log (`comments` as `#` lines).
/// Invalid parameters are refused (`InvalidInput`, the field named).
pub fn write_static_noise_log<W: Write>(
    truth: &ImuTruth,
    noise: &StaticNoise,
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    noise
        .validate()
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
    let mut w = RawLogWriter::new(out, comments, false)?;
    simulate_static_noise(truth, noise, seed, |s| w.write_sample(s))?;
    Ok(w.into_inner())
}

/// [`write_static_noise_log`] into the file `path`, atomically.
pub fn write_static_noise_file(
    path: &Path,
    truth: &ImuTruth,
    noise: &StaticNoise,
    seed: u64,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_static_noise_log(truth, noise, seed, file.writer(), comments)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flicker_sum_is_flat_at_0_664_b_inside_its_band() {
        let band = [0.01, 1e4];
        let floor = (0.664_282 * 2.0f64).powi(2);
        let mut worst: f64 = 0.0;
        let mut tau = 1.0;
        while tau < 100.0 {
            let r = flicker_avar(2.0, band, tau) / floor;
            worst = worst.max((r - 1.0).abs());
            tau *= 1.19;
        }
        // Within 1 % in variance (0.5 % in deviation) two decades inside the band; the
        // edges fade over about a decade.
        assert!(worst < 0.01, "worst ratio error {worst}");
        assert!(flicker_avar(2.0, band, 0.03) < 0.8 * floor);
    }

    #[test]
    fn white_noise_per_sample_is_density_times_root_rate() {
        let n = TriadNoise {
            white_density: 0.01,
            ..TriadNoise::default()
        };
        let mut rng = StdRng::seed_from_u64(3);
        let mut p = NoiseProcess::new(&n, 0.01, [0.02, 1.0], &mut rng);
        let m = 200_000;
        let var = (0..m).map(|_| p.next(&mut rng).powi(2)).sum::<f64>() / m as f64;
        assert!((var.sqrt() / 0.1 - 1.0).abs() < 0.01, "{}", var.sqrt());
    }
}
