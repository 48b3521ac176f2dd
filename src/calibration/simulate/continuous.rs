//! A procedure run as one continuous raw log (docs/formats.md §6), with the table's
//! motion between the points: what a turntable rig records, for the segmenter.
//!
//! For each repeat and point, in order:
//! * if the point's up direction (its reference force) differs from the current one:
//!   the table ramps down to rest at `angular_accel_deg_s2`, settles for `settle_s`,
//!   turns the unit to the new orientation about the shortest axis with a smooth
//!   (raised-cosine) profile peaking at `rotation_rate_deg_s`, and settles again;
//! * if the point's rate differs from the table's: a ramp at `angular_accel_deg_s2`
//!   (straight from +Ω to −Ω), then `settle_s`;
//! * the point's plateau: `hold_s` at rest, or `max(hold_s, turns · 360/|Ω|)` at rate.
//!   The table turns at the commanded rate plus an offset of 1σ
//!   `table_rate_error_deg_s` along it (drawn per point); its encoder reads that true
//!   rate with 1σ `encoder_noise_deg_s` — the segments file's reference.
//!
//! Look-alike consecutive points (the paper's `zup/static` then `zup/0`) need no motion:
//! their plateaus touch. The attitude is integrated sample by sample (body → Earth,
//! Earth frame east, north, up); the gyro sees the table rate plus Earth rate
//! `Ω_E (cos φ · north + sin φ · up)` turned into the body frame, so the horizontal
//! component rotates at the table rate; the accelerometer sees `up` in the body
//! frame (1 g). At the start the first point's up axis is turned to vertical and the
//! unit is then turned by `heading_deg` about the vertical. Procedures whose rate axes
//! are not along their reference force are simulated as their physics says (the force
//! turns); their references would not describe it.

use super::truth::ImuTruth;
use crate::atomic_file::AtomicFile;
use crate::procedure::{PointKind, Procedure, TestPoint};
use crate::raw_log::{RawLogWriter, RawSample};
use crate::segment::segments_file::{self, SegmentLine};
use crate::units::EARTH_RATE_DEG_S;
use nalgebra::{Rotation3, Unit, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::io::{self, Write};
use std::path::Path;

/// The rig's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuousConfig {
    /// Sample rate, Hz. Default 1000.
    pub sample_rate_hz: f64,
    /// Latitude, degrees north; `None`: no Earth rate. Default 45.
    pub latitude_deg: Option<f64>,
    /// Heading of the set-up: the turn about the vertical after the first point's up
    /// axis is made vertical, degrees. Default 30.
    pub heading_deg: f64,
    /// Plateau of a point at rest, and the shortest of a rate point, s. Default 3.
    pub hold_s: f64,
    /// Table turns a rate plateau lasts at least. Default 1.5.
    pub turns: f64,
    /// Angular acceleration of the rate ramps, °/s². Default 200.
    pub angular_accel_deg_s2: f64,
    /// Peak rate of the rotations between orientations, °/s. Default 30.
    pub rotation_rate_deg_s: f64,
    /// Stillness after each motion before the plateau counts, s. Default 0.5.
    pub settle_s: f64,
    /// 1σ offset of the table's true rate from the commanded one, °/s. Default 0.02.
    pub table_rate_error_deg_s: f64,
    /// 1σ of the encoder's measured rate about the true one, °/s. Default 0.002.
    pub encoder_noise_deg_s: f64,
    /// Time of the first sample, ns. Default 1 s.
    pub start_ns: u64,
}

impl Default for ContinuousConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 1000.0,
            latitude_deg: Some(45.0),
            heading_deg: 30.0,
            hold_s: 3.0,
            turns: 1.5,
            angular_accel_deg_s2: 200.0,
            rotation_rate_deg_s: 30.0,
            settle_s: 0.5,
            table_rate_error_deg_s: 0.02,
            encoder_noise_deg_s: 0.002,
            start_ns: 1_000_000_000,
        }
    }
}

impl ContinuousConfig {
    /// Refuse settings that cannot make a log, naming the setting.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        for (name, x) in [
            ("sample_rate_hz", self.sample_rate_hz),
            ("hold_s", self.hold_s),
            ("turns", self.turns),
            ("angular_accel_deg_s2", self.angular_accel_deg_s2),
            ("rotation_rate_deg_s", self.rotation_rate_deg_s),
        ] {
            if !positive(x) {
                return Err(format!("{name} must be a positive number, not {x}"));
            }
        }
        for (name, x) in [
            ("settle_s", self.settle_s),
            ("table_rate_error_deg_s", self.table_rate_error_deg_s),
            ("encoder_noise_deg_s", self.encoder_noise_deg_s),
            ("heading_deg", self.heading_deg.abs()),
        ] {
            if !non_negative(x) {
                return Err(format!("{name} must be a finite number ≥ 0, not {x}"));
            }
        }
        if self
            .latitude_deg
            .is_some_and(|l| l.is_nan() || l.abs() > 90.0)
        {
            return Err("latitude_deg must be within -90 ..= 90".into());
        }
        Ok(())
    }
}

/// One stretch of the table's motion, in body-frame terms.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Constant body rate, °/s.
    Hold(Vector3<f64>),
    /// Rate going linearly from the first to the second, °/s.
    Ramp(Vector3<f64>, Vector3<f64>),
    /// A turn of `angle` degrees about the body unit axis, raised-cosine profile.
    Turn(Vector3<f64>, f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Phase {
    start_s: f64,
    duration_s: f64,
    motion: Motion,
}

impl Phase {
    /// Body rate at `t_s` (global), °/s.
    fn rate(&self, t_s: f64) -> Vector3<f64> {
        let x = ((t_s - self.start_s) / self.duration_s).clamp(0.0, 1.0);
        match self.motion {
            Motion::Hold(w) => w,
            Motion::Ramp(a, b) => a + (b - a) * x,
            Motion::Turn(axis, angle) => {
                axis * (angle * std::f64::consts::PI / (2.0 * self.duration_s)
                    * (std::f64::consts::PI * x).sin())
            }
        }
    }
}

/// The planned run: the table's motion and where each point's plateau is.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousLog {
    config: ContinuousConfig,
    phases: Vec<Phase>,
    initial: Rotation3<f64>,
    segments: Vec<SegmentLine>,
    samples: u64,
}

/// The rotation taking unit `a` to unit `b` about the shortest axis (any axis normal
/// to `a` when they are opposite).
fn rotation_between(a: &Vector3<f64>, b: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::rotation_between(a, b).unwrap_or_else(|| {
        let n = a
            .cross(&Vector3::x())
            .try_normalize(1e-6)
            .unwrap_or_else(|| a.cross(&Vector3::y()).normalize());
        Rotation3::from_axis_angle(&Unit::new_normalize(n), std::f64::consts::PI)
    })
}

/// The Earth-fixed up of a point's reference force (z when there is none).
fn up_of(f: &Vector3<f64>) -> Vector3<f64> {
    f.try_normalize(1e-9).unwrap_or_else(Vector3::z)
}

/// The state of [`ContinuousLog::plan`] as it lays out the table's motion.
struct Planner<'a> {
    /// The rig.
    c: &'a ContinuousConfig,
    /// The phases so far.
    phases: Vec<Phase>,
    /// End of the last phase, s.
    t: f64,
    /// Earth-fixed up in the body now.
    up: Vector3<f64>,
    /// The table's true rate now, °/s.
    w: Vector3<f64>,
    /// The points' plateaus so far.
    segments: Vec<SegmentLine>,
}

impl Planner<'_> {
    /// Append a phase of `duration_s` (none when not positive).
    fn push(&mut self, duration_s: f64, motion: Motion) {
        if duration_s > 0.0 {
            self.phases.push(Phase {
                start_s: self.t,
                duration_s,
                motion,
            });
            self.t += duration_s;
        }
    }

    /// Stop the table if it turns, then turn the body so that up becomes `target_up`,
    /// and settle.
    fn turn_to(&mut self, target_up: Vector3<f64>) {
        let c = self.c;
        if self.w != Vector3::zeros() {
            self.push(
                self.w.norm() / c.angular_accel_deg_s2,
                Motion::Ramp(self.w, Vector3::zeros()),
            );
            self.push(c.settle_s, Motion::Hold(Vector3::zeros()));
            self.w = Vector3::zeros();
        }
        let up = self.up;
        let angle = up.dot(&target_up).clamp(-1.0, 1.0).acos().to_degrees();
        let n = up.cross(&target_up).try_normalize(1e-9).unwrap_or_else(|| {
            rotation_between(&up, &target_up)
                .axis()
                .map_or(Vector3::x(), |a| a.into_inner())
        });
        let duration =
            angle.to_radians() * std::f64::consts::PI / (2.0 * c.rotation_rate_deg_s.to_radians());
        // The body turns by −angle about n: Earth-fixed up goes from `up` to `target_up`.
        self.push(duration, Motion::Turn(-n, angle));
        self.push(c.settle_s, Motion::Hold(Vector3::zeros()));
        self.up = target_up;
    }

    /// Ramp to point `p`'s true rate (its command plus the table's offset, drawn from
    /// `rng`), hold its plateau and note it with the encoder's measured rate (drawn next).
    fn point(&mut self, p: &TestPoint, repeat: usize, rng: &mut StdRng) {
        let c = self.c;
        let cmd = if p.kind == PointKind::Rate {
            p.rate_deg_s
        } else {
            Vector3::zeros()
        };
        let dir = cmd.try_normalize(0.0);
        let offset: f64 = StandardNormal.sample(rng);
        let true_w = dir.map_or(Vector3::zeros(), |d| {
            cmd + d * (offset * c.table_rate_error_deg_s)
        });
        if true_w != self.w {
            self.push(
                (true_w - self.w).norm() / c.angular_accel_deg_s2,
                Motion::Ramp(self.w, true_w),
            );
            self.push(c.settle_s, Motion::Hold(true_w));
            self.w = true_w;
        }
        let hold = match dir {
            Some(_) => c.hold_s.max(c.turns * 360.0 / cmd.norm()),
            None => c.hold_s,
        };
        let start = self.t;
        self.push(hold, Motion::Hold(self.w));
        let noise: f64 = StandardNormal.sample(rng);
        let measured = dir.map_or(Vector3::zeros(), |d| {
            true_w + d * (noise * c.encoder_noise_deg_s)
        });
        self.segments.push(SegmentLine {
            start_ns: c.start_ns + (start * 1e9).ceil() as u64,
            end_ns: c.start_ns + (self.t * 1e9).floor() as u64 - 1,
            point: format!("{}@{repeat}", p.label),
            kind: p.kind,
            ref_rate_deg_s: if p.kind == PointKind::Rate {
                measured
            } else {
                Vector3::zeros()
            },
            ref_force_g: p.force_g,
            ref_rot_deg: Vector3::zeros(),
        });
    }
}

impl ContinuousLog {
    /// Plan `procedure` (all repeats) on the rig; `seed` draws the table's rate
    /// offsets and the encoder's noise.
    pub fn plan(
        procedure: &Procedure,
        config: &ContinuousConfig,
        seed: u64,
    ) -> Result<Self, String> {
        config.validate()?;
        procedure.validate().map_err(|e| e.to_string())?;
        let mut rng = StdRng::seed_from_u64(seed ^ 0x7ab1e);
        let c = config;
        let first_up = up_of(&procedure.points[0].force_g);
        let initial = Rotation3::from_axis_angle(&Vector3::z_axis(), c.heading_deg.to_radians())
            * rotation_between(&first_up, &Vector3::z());
        let mut planner = Planner {
            c,
            phases: Vec::new(),
            t: 0.0,
            up: first_up,
            w: Vector3::zeros(),
            segments: Vec::new(),
        };
        for repeat in 1..=procedure.repeats {
            for p in &procedure.points {
                let target_up = up_of(&p.force_g);
                if (target_up - planner.up).norm() > 1e-9 {
                    planner.turn_to(target_up);
                }
                planner.point(p, repeat, &mut rng);
            }
        }
        let samples = (planner.t * c.sample_rate_hz).floor() as u64;
        Ok(Self {
            config: *c,
            phases: planner.phases,
            initial,
            segments: planner.segments,
            samples,
        })
    }

    /// Samples the log will have.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Where each point's plateau is, with the encoder's measured rates.
    pub fn segments(&self) -> &[SegmentLine] {
        &self.segments
    }

    /// Time of sample `k`, ns.
    pub fn t_ns(&self, k: u64) -> u64 {
        self.config.start_ns + (k as f64 * 1e9 / self.config.sample_rate_hz).round() as u64
    }

    /// Run the plan on `truth`, handing each sample to `sink` in order (`seed` draws the
    /// sensor's noise; `temp_c` is written into every sample when given).
    pub fn run<E>(
        &self,
        truth: &ImuTruth,
        seed: u64,
        temp_c: Option<f64>,
        mut sink: impl FnMut(&RawSample) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut rng = StdRng::seed_from_u64(seed);
        let earth = self.config.latitude_deg.map_or(Vector3::zeros(), |lat| {
            let l = lat.to_radians();
            Vector3::new(0.0, l.cos(), l.sin()) * EARTH_RATE_DEG_S
        });
        let dt = 1.0 / self.config.sample_rate_hz;
        let mut attitude = self.initial;
        let mut phase = 0;
        let rate_at = |phase: &mut usize, t: f64| -> Vector3<f64> {
            while *phase + 1 < self.phases.len() && t >= self.phases[*phase + 1].start_s {
                *phase += 1;
            }
            self.phases
                .get(*phase)
                .map_or(Vector3::zeros(), |p| p.rate(t))
        };
        for k in 0..self.samples {
            let t = k as f64 * dt;
            let table = rate_at(&mut phase, t);
            let inverse = attitude.inverse();
            let rate = table + inverse * earth;
            let force = inverse * Vector3::z();
            let s = RawSample {
                line: 0,
                t_ns: self.t_ns(k),
                gyro_raw: truth.gyro.measure(&rate, &mut rng).into(),
                accel_raw: truth.accel.measure(&force, &mut rng).into(),
                temp_c,
            };
            sink(&s)?;
            // Midpoint rate over the step; the body turns in its own frame.
            let mut look = phase;
            let w = rate_at(&mut look, t + 0.5 * dt);
            attitude *= Rotation3::new(w * (dt.to_radians()));
        }
        Ok(())
    }
}

/// Write the planned log run on `truth` as a raw log (§6) into `out`.
pub fn write_log<W: Write>(
    plan: &ContinuousLog,
    truth: &ImuTruth,
    seed: u64,
    out: W,
    comments: &[String],
) -> io::Result<W> {
    let mut w = RawLogWriter::new(out, comments, false)?;
    plan.run(truth, seed, None, |s| w.write_sample(s))?;
    Ok(w.into_inner())
}

/// [`write_log`] into the file `path`, atomically, and with `segments_path` the
/// segments file (docs/formats.md) of the plan, also atomically.
pub fn write_log_files(
    plan: &ContinuousLog,
    truth: &ImuTruth,
    seed: u64,
    path: &Path,
    segments_path: Option<&Path>,
    comments: &[String],
) -> io::Result<()> {
    let mut file = AtomicFile::create(path)?;
    write_log(plan, truth, seed, file.writer(), comments)?;
    if let Some(sp) = segments_path {
        let mut seg = AtomicFile::create(sp)?;
        let mut c = comments.to_vec();
        c.push("plateaus of the simulated log; ref_w* = the table encoder's measured rate".into());
        segments_files_write(seg.writer(), &c, plan.segments())?;
        file.commit()?;
        return seg.commit();
    }
    file.commit()
}

fn segments_files_write<W: Write>(
    out: W,
    comments: &[String],
    lines: &[SegmentLine],
) -> io::Result<()> {
    segments_file::write(out, comments, lines).map(|_| ())
}
