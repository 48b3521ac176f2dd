//! A free hand-held recording as people make one (docs/calibration.md, "A free
//! recording"): a still start, then `holds` holds at arbitrary orientations (seeded
//! random; fully arbitrary, or a face up tilted by up to a few degrees), joined by
//! hand turns of unknown angle about arbitrary axes, written as one continuous raw log
//! (docs/formats.md §6) in 16-bit offset-binary counts.
//!
//! **Motion.** The attitude `R` maps body to navigation (ENU) vectors. A turn from
//! hold attitude `R₀` to `R₁` lasts `T` and follows
//! `R(τ) = R₀ · Rot(e, φ(τ)) · Rot(w, ψ(τ))`: `e, θ` the axis and angle of
//! `R₀ᵀ R₁` (body frame), `φ(τ)` the hand-held session's smooth profile (starts and
//! ends at rest, wobbles, reaches θ exactly at `T`), and an off-axis swing about a
//! random body axis `w ⊥ e`, `ψ(τ) = ψ_max sin²(πτ/T)` (0 and at rest at both ends).
//! The body rate is exact: `ω = Rot(w, ψ)ᵀ e φ' + w ψ'`. The hand also moves the unit:
//! a linear acceleration `a(τ) = A d sin(2πτ/T)` along a random navigation direction
//! `d` (velocity back to zero at `T`). Specific force, body frame, g:
//! `f = Rᵀ (ẑ + a)`; Earth rate `Rᵀ Ω_E (0, cos φ, sin φ)` when a latitude is given.
//!
//! **Counts.** The unit ([`offset_binary_unit`]) is the default unit's error model in
//! counts: `S_counts = scale · S`, `c = midpoint + scale · c` (the gyro's `c` being its
//! zero-rate output, several °/s for this class), noise `scale · σ`, a quantum of one
//! count; every output is clamped to the raw full-scale interval `[0, 65535]` (not by
//! the truth's symmetric range: offset-binary counts saturate at 0 and 65535).
//!
//! **Temperature.** Optionally the die warms linearly over the recording and both
//! biases drift with it (degree-1 terms of a [`ThermalTruth`], `temp_c` written).

use super::handheld::profile;
use super::thermal::{TemperatureSensor, ThermalTruth};
use super::truth::{ImuTruth, TriadTruth};
use crate::atomic_file::AtomicFile;
use crate::model::TraditionalModel;
use crate::raw_log::{RawLogWriter, RawSample};
use crate::thermal::TemperatureTerms;
use crate::units::EARTH_RATE_DEG_S;
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;
use std::io::{self, Write};
use std::path::Path;

/// How the holds are oriented.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Orientations {
    /// Uniformly random attitudes (every orientation equally likely).
    Arbitrary,
    /// A random face up (never the same face twice in a row), tilted by up to
    /// `max_tilt_deg` about a random horizontal axis, at a random heading.
    Faces {
        /// Largest tilt from the face, degrees.
        max_tilt_deg: f64,
    },
}

/// The die warming linearly over the recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemperatureDrift {
    /// Die temperature at the first sample, °C (the truth's reference temperature).
    pub start_c: f64,
    /// At the last sample, °C.
    pub end_c: f64,
    /// Gyro bias drift, °/s per °C.
    pub gyro_bias_deg_s_per_c: Vector3<f64>,
    /// Accelerometer bias drift, g per °C.
    pub accel_bias_g_per_c: Vector3<f64>,
}

impl Default for TemperatureDrift {
    /// 25 → 35 °C; 20, −30, 25 mdeg/s/°C and 0.2, −0.3, 0.4 mg/°C (the thermal
    /// unit's linear bias terms).
    fn default() -> Self {
        Self {
            start_c: 25.0,
            end_c: 35.0,
            gyro_bias_deg_s_per_c: Vector3::new(0.020, -0.030, 0.025),
            accel_bias_g_per_c: Vector3::new(2e-4, -3e-4, 4e-4),
        }
    }
}

/// How the recording is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeHandheldConfig {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// The still start, s.
    pub start_still_s: f64,
    /// Holds after the start (each joined to the one before by a turn).
    pub holds: usize,
    /// Shortest hold, s; each lasts `hold_s` to `1.5 hold_s` (random).
    pub hold_s: f64,
    /// Orientations of the start and the holds.
    pub orientations: Orientations,
    /// Largest off-axis swing of a turn, degrees.
    pub wobble_deg: f64,
    /// Largest linear acceleration of the hand during a turn, g.
    pub hand_accel_g: f64,
    /// Latitude in degrees north; `None` = no Earth rate.
    pub latitude_deg: Option<f64>,
    /// Temperature drift; `None` = constant temperature, no `temp_c` column.
    pub temperature: Option<TemperatureDrift>,
}

impl Default for FreeHandheldConfig {
    /// 100 Hz, 50 s still start, 36 holds of 5–7.5 s at arbitrary orientations,
    /// 10° wobble, 0.05 g hand acceleration, 45° N, constant temperature.
    fn default() -> Self {
        Self {
            sample_rate_hz: 100.0,
            start_still_s: 50.0,
            holds: 36,
            hold_s: 5.0,
            orientations: Orientations::Arbitrary,
            wobble_deg: 10.0,
            hand_accel_g: 0.05,
            latitude_deg: Some(45.0),
            temperature: None,
        }
    }
}

impl FreeHandheldConfig {
    /// Refuse settings that cannot work, naming the setting.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(self.sample_rate_hz) {
            return Err("sample_rate_hz must be a positive number".into());
        }
        if !positive(self.start_still_s) || !positive(self.hold_s) {
            return Err("start_still_s and hold_s must be positive numbers".into());
        }
        if self.holds == 0 {
            return Err("holds must be at least 1".into());
        }
        if let Orientations::Faces { max_tilt_deg } = self.orientations {
            if !(max_tilt_deg.is_finite() && (0.0..=45.0).contains(&max_tilt_deg)) {
                return Err("max_tilt_deg must be within 0 ..= 45".into());
            }
        }
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !ok(self.wobble_deg) || !ok(self.hand_accel_g) {
            return Err("wobble_deg and hand_accel_g must be numbers ≥ 0".into());
        }
        Ok(())
    }
}

/// A 16-bit offset-binary unit's nominal scale and zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountsScale {
    /// Gyro counts per °/s (81.92: ±400 °/s over 16 bits).
    pub gyro_counts_per_deg_s: f64,
    /// Accelerometer counts per g (8192: ±4 g over 16 bits).
    pub accel_counts_per_g: f64,
    /// Raw full-scale interval, counts: `[0, 65535]`.
    pub raw_range: (f64, f64),
    /// The raw zero (an input of 0 reads this before the bias), counts: 32768.
    pub midpoint: f64,
    /// The gyro's zero-rate output, °/s (this class: several °/s).
    pub gyro_zero_rate_deg_s: Vector3<f64>,
}

impl Default for CountsScale {
    /// ±400 °/s and ±4 g over 16 bits, midpoint 32768, zero-rate output
    /// (4.8, −3.7, −3.1) °/s (the size the unit has).
    fn default() -> Self {
        Self {
            gyro_counts_per_deg_s: 81.92,
            accel_counts_per_g: 8192.0,
            raw_range: (0.0, 65535.0),
            midpoint: 32768.0,
            gyro_zero_rate_deg_s: Vector3::new(4.8, -3.7, -3.1),
        }
    }
}

/// `base`'s error model (nominal units) in offset-binary counts (module docs); the
/// truth's range is left unlimited (the simulator clamps to `scale.raw_range`).
pub fn offset_binary_unit(base: &ImuTruth, scale: &CountsScale) -> ImuTruth {
    let triad = |t: &TriadTruth, k: f64, c: Vector3<f64>| TriadTruth {
        model: TraditionalModel {
            s: t.model.s * k,
            c: Vector3::repeat(scale.midpoint) + c * k,
        },
        noise_sigma: t.noise_sigma * k,
        quantum: Vector3::repeat(1.0),
        range: Vector3::repeat(f64::INFINITY),
    };
    ImuTruth {
        gyro: triad(
            &base.gyro,
            scale.gyro_counts_per_deg_s,
            scale.gyro_zero_rate_deg_s,
        ),
        accel: triad(&base.accel, scale.accel_counts_per_g, base.accel.model.c),
        gyro_g_sensitivity: base.gyro_g_sensitivity * scale.gyro_counts_per_deg_s,
    }
}

/// The unit of a recording: `base` in counts, with the drift's degree-1 bias terms
/// (referred to its start temperature) when the die warms.
pub fn recording_unit(
    base: &ImuTruth,
    scale: &CountsScale,
    drift: Option<&TemperatureDrift>,
) -> ThermalTruth {
    let terms = |t_ref_c: f64, c1: Vector3<f64>| TemperatureTerms {
        t_ref_c,
        matrix: vec![Matrix3::zeros()],
        vector: vec![c1],
        sigma: None,
        t_range_c: None,
    };
    ThermalTruth {
        base: offset_binary_unit(base, scale),
        gyro: drift.map(|d| {
            terms(
                d.start_c,
                d.gyro_bias_deg_s_per_c * scale.gyro_counts_per_deg_s,
            )
        }),
        accel: drift.map(|d| terms(d.start_c, d.accel_bias_g_per_c * scale.accel_counts_per_g)),
        sensor: TemperatureSensor::exact(),
    }
}

/// One phase of the recording.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// At rest at attitude `attitude` (body → navigation).
    Still {
        /// Start, s from the first sample.
        start_s: f64,
        /// Length, s.
        length_s: f64,
        /// The attitude.
        attitude: Rotation3<f64>,
    },
    /// A hand turn.
    Turn(Turn),
}

/// A hand turn (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Turn {
    /// Start, s.
    pub start_s: f64,
    /// Length `T`, s.
    pub length_s: f64,
    /// Attitude at the start.
    pub from: Rotation3<f64>,
    /// Turn axis `e`, body frame (unit).
    pub axis: Vector3<f64>,
    /// Angle θ, degrees.
    pub angle_deg: f64,
    /// Swing axis `w`, body frame (unit, ⊥ e).
    pub swing_axis: Vector3<f64>,
    /// Largest swing ψ_max, degrees.
    pub swing_deg: f64,
    /// Direction `d` of the hand's acceleration, navigation frame (unit).
    pub push_dir: Vector3<f64>,
    /// Its amplitude `A`, g.
    pub push_g: f64,
}

impl Turn {
    /// Attitude, body rate (°/s) and hand acceleration (navigation, g) at `tau` s.
    pub fn at(&self, tau: f64) -> (Rotation3<f64>, Vector3<f64>, Vector3<f64>) {
        let t = self.length_s;
        let (rate, turned) = profile(self.angle_deg, t, tau);
        let u = PI * tau / t;
        let psi = self.swing_deg * u.sin().powi(2);
        let psi_rate = self.swing_deg * PI / t * (2.0 * u).sin();
        let e = Unit::new_unchecked(self.axis);
        let w = Unit::new_unchecked(self.swing_axis);
        let a = Rotation3::from_axis_angle(&e, turned.to_radians());
        let b = Rotation3::from_axis_angle(&w, psi.to_radians());
        let omega = b.inverse() * (self.axis * rate) + self.swing_axis * psi_rate;
        let push = self.push_dir * (self.push_g * (2.0 * u).sin());
        (self.from * a * b, omega, push)
    }
}

/// A planned recording: its phases and sample times.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeHandheldLog {
    /// The settings.
    pub config: FreeHandheldConfig,
    /// The phases in order: a still, then (turn, still) per hold.
    pub phases: Vec<Phase>,
    /// Total samples.
    pub samples: u64,
}

/// A uniformly random attitude.
fn random_attitude(rng: &mut StdRng) -> Rotation3<f64> {
    let mut q = [0.0f64; 4];
    for x in &mut q {
        *x = StandardNormal.sample(rng);
    }
    let q = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
    UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

/// A random unit vector.
fn random_direction(rng: &mut StdRng) -> Vector3<f64> {
    let v = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
    v.try_normalize(1e-12).unwrap_or_else(Vector3::z)
}

/// The attitude with body axis `face` (±x, ±y, ±z, index 0–5) up, tilted and turned.
fn face_attitude(rng: &mut StdRng, face: usize, max_tilt_deg: f64) -> Rotation3<f64> {
    let axis = Vector3::ith(face % 3, if face < 3 { 1.0 } else { -1.0 });
    let up = Rotation3::rotation_between(&axis, &Vector3::z())
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), PI));
    let heading = Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(0.0..2.0 * PI));
    let h = rng.random_range(0.0..2.0 * PI);
    let tilt_axis = Unit::new_normalize(Vector3::new(h.cos(), h.sin(), 0.0));
    let tilt = rng.random_range(0.0..=max_tilt_deg).to_radians();
    Rotation3::from_axis_angle(&tilt_axis, tilt) * heading * up
}

/// The attitudes of the start and the holds.
fn attitudes(config: &FreeHandheldConfig, rng: &mut StdRng) -> Vec<Rotation3<f64>> {
    let mut face = 6;
    (0..=config.holds)
        .map(|_| match config.orientations {
            Orientations::Arbitrary => random_attitude(rng),
            Orientations::Faces { max_tilt_deg } => {
                let mut next = rng.random_range(0..6);
                while next == face {
                    next = rng.random_range(0..6);
                }
                face = next;
                face_attitude(rng, face, max_tilt_deg)
            }
        })
        .collect()
}

/// The turn from `from` to `to`, starting at `start_s`.
fn turn(
    config: &FreeHandheldConfig,
    rng: &mut StdRng,
    start_s: f64,
    from: Rotation3<f64>,
    to: Rotation3<f64>,
) -> Turn {
    let (axis, angle) = (from.inverse() * to)
        .axis_angle()
        .map_or((Vector3::z(), 0.0), |(a, t)| (a.into_inner(), t));
    let angle_deg = angle.to_degrees();
    let other = random_direction(rng);
    let swing_axis = (other - axis * axis.dot(&other))
        .try_normalize(1e-9)
        .unwrap_or_else(|| axis.cross(&Vector3::x()).normalize());
    Turn {
        start_s,
        length_s: (0.8 + angle_deg / 90.0) * rng.random_range(0.8..1.2),
        from,
        axis,
        angle_deg,
        swing_axis,
        swing_deg: rng.random_range(0.0..=config.wobble_deg),
        push_dir: random_direction(rng),
        push_g: rng.random_range(0.0..=config.hand_accel_g),
    }
}

impl FreeHandheldLog {
    /// Plan the recording (`seed` draws the orientations, turns and hold lengths).
    pub fn plan(config: &FreeHandheldConfig, seed: u64) -> Result<Self, String> {
        config.validate()?;
        let mut rng = StdRng::seed_from_u64(seed);
        let atts = attitudes(config, &mut rng);
        let mut phases = vec![Phase::Still {
            start_s: 0.0,
            length_s: config.start_still_s,
            attitude: atts[0],
        }];
        let mut t = config.start_still_s;
        for w in atts.windows(2) {
            let tr = turn(config, &mut rng, t, w[0], w[1]);
            t += tr.length_s;
            phases.push(Phase::Turn(tr));
            let length_s = config.hold_s * rng.random_range(1.0..1.5);
            phases.push(Phase::Still {
                start_s: t,
                length_s,
                attitude: w[1],
            });
            t += length_s;
        }
        let samples = (t * config.sample_rate_hz).floor() as u64 + 1;
        Ok(Self {
            config: *config,
            phases,
            samples,
        })
    }

    /// The stills' attitudes and time ranges (s), in order.
    pub fn stills(&self) -> Vec<(f64, f64, Rotation3<f64>)> {
        self.phases
            .iter()
            .filter_map(|p| match p {
                Phase::Still {
                    start_s,
                    length_s,
                    attitude,
                } => Some((*start_s, start_s + length_s, *attitude)),
                Phase::Turn(_) => None,
            })
            .collect()
    }

    /// Time of sample `k`, ns.
    pub fn t_ns(&self, k: u64) -> u64 {
        (k as f64 * 1e9 / self.config.sample_rate_hz).round() as u64
    }

    /// Attitude, body rate (°/s, Earth rate excluded) and hand acceleration
    /// (navigation, g) at `t` s; `phase` is the search's hint (phases in order).
    fn motion_at(&self, phase: &mut usize, t: f64) -> (Rotation3<f64>, Vector3<f64>, Vector3<f64>) {
        let start = |p: &Phase| match p {
            Phase::Still { start_s, .. } => *start_s,
            Phase::Turn(tr) => tr.start_s,
        };
        while *phase + 1 < self.phases.len() && t >= start(&self.phases[*phase + 1]) {
            *phase += 1;
        }
        match &self.phases[*phase] {
            Phase::Still { attitude, .. } => (*attitude, Vector3::zeros(), Vector3::zeros()),
            Phase::Turn(tr) => tr.at(t - tr.start_s),
        }
    }

    /// Run the plan on `unit` (counts; clamped to `raw_range`), handing each sample to
    /// `sink` in order; `seed` draws the noise.
    pub fn run<E>(
        &self,
        unit: &ThermalTruth,
        raw_range: (f64, f64),
        seed: u64,
        mut sink: impl FnMut(&RawSample) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut rng = StdRng::seed_from_u64(seed ^ 0x5eed_f4ee_4a4d_0001);
        let earth = self.config.latitude_deg.map_or(Vector3::zeros(), |lat| {
            let l = lat.to_radians();
            Vector3::new(0.0, l.cos(), l.sin()) * EARTH_RATE_DEG_S
        });
        let drift = self.config.temperature;
        let duration = (self.samples.max(2) - 1) as f64 / self.config.sample_rate_hz;
        let fixed = unit.at(unit.t_ref_c());
        let mut phase = 0;
        for k in 0..self.samples {
            let t = k as f64 / self.config.sample_rate_hz;
            let (att, rate, push) = self.motion_at(&mut phase, t);
            let inv = att.inverse();
            let force = inv * (Vector3::z() + push);
            let temp_c = drift.map(|d| d.start_c + (d.end_c - d.start_c) * t / duration);
            let truth = temp_c.map_or(fixed, |c| unit.at(c));
            let (g, a) = truth.measure(&(rate + inv * earth), &force, &mut rng);
            let clamp = |v: Vector3<f64>| v.map(|x| x.clamp(raw_range.0, raw_range.1)).into();
            sink(&RawSample {
                line: 0,
                t_ns: self.t_ns(k),
                gyro_raw: clamp(g),
                accel_raw: clamp(a),
                temp_c,
            })?;
        }
        Ok(())
    }
}

/// Write the planned recording run on `unit` as a raw log (§6) into `out`.
pub fn write_log<W: Write>(
    plan: &FreeHandheldLog,
    unit: &ThermalTruth,
    raw_range: (f64, f64),
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    let mut w = RawLogWriter::new(out, comments, plan.config.temperature.is_some())?;
    plan.run(unit, raw_range, seed, |s| w.write_sample(s))?;
    Ok(w.into_inner())
}

/// [`write_log`] into the file `path`, atomically.
pub fn write_log_file(
    path: &Path,
    plan: &FreeHandheldLog,
    unit: &ThermalTruth,
    raw_range: (f64, f64),
    seed: u64,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_log(plan, unit, raw_range, seed, file.writer(), comments)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_turn_ends_at_the_next_hold_at_rest() {
        let config = FreeHandheldConfig::default();
        let plan = FreeHandheldLog::plan(&config, 3).unwrap();
        let stills = plan.stills();
        assert_eq!(stills.len(), config.holds + 1);
        for (i, p) in plan.phases.iter().enumerate() {
            let Phase::Turn(tr) = p else { continue };
            let (end, w_end, a_end) = tr.at(tr.length_s);
            let (_, w0, _) = tr.at(0.0);
            assert!(w0.norm() < 1e-9 && w_end.norm() < 1e-6, "{w0} {w_end}");
            assert!(a_end.norm() < 1e-9);
            let Phase::Still { attitude, .. } = &plan.phases[i + 1] else {
                panic!("a turn is followed by a still")
            };
            assert!((end.matrix() - attitude.matrix()).abs().max() < 1e-9);
        }
    }

    #[test]
    fn the_body_rate_is_the_attitude_s_derivative() {
        let plan = FreeHandheldLog::plan(&FreeHandheldConfig::default(), 5).unwrap();
        let Phase::Turn(tr) = &plan.phases[1] else {
            panic!("phase 1 is a turn")
        };
        let (tau, h) = (0.37 * tr.length_s, 1e-6);
        let (r0, w, _) = tr.at(tau - h);
        let (r1, _, _) = tr.at(tau + h);
        let (_, w_mid, _) = tr.at(tau);
        let d = (r0.inverse() * r1).scaled_axis() / (2.0 * h);
        assert!((d.map(f64::to_degrees) - w_mid).norm() < 1e-4 * w.norm().max(1.0));
    }
}
