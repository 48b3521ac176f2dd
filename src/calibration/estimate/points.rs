//! Per-point accumulation of raw rows: the streaming half of the estimator.
//!
//! Each point keeps running sums of its samples (shifted by the point's first sample,
//! so a noise-free point averages exactly and variances do not cancel catastrophically)
//! and the largest |raw| per axis (for saturation). Memory is per point, not per row.
//!
//! A `rotation` point also keeps the time integral of its raw outputs over its sample
//! times (trapezoid rule on `t_ns`, in raw units × s), its duration and the sum of the
//! squared trapezoid weights (the integral's white-noise variance is that sum times the
//! per-sample variance).
//!
//! Repeat convention: a label `name@k` (k = 1, 2, …) is test point `name` in repeat k of
//! the procedure; a label without `@k` is repeat 1. (Matching repeats by equal kind and
//! reference would not work: the paper's own schedule has equal references under two
//! labels — x down at 90° and z down at 0° both read −1 g on z.)

use crate::procedure::PointKind;
use crate::record::{RecordError, Row, COLUMNS};
use nalgebra::Vector3;
use std::collections::HashMap;

/// The average of one test point's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct PointMean {
    /// Label as in the record (with its `@k` suffix, if any).
    pub label: String,
    /// Label without the repeat suffix: the same test point in every repeat.
    pub base: String,
    /// Repeat number, 1-based.
    pub repeat: usize,
    /// Kind.
    pub kind: PointKind,
    /// Reference rate, body frame, °/s (Earth rate excluded).
    pub ref_rate_deg_s: Vector3<f64>,
    /// Reference specific force, body frame, g.
    pub ref_force_g: Vector3<f64>,
    /// Number of samples.
    pub samples: u64,
    /// Line of the first sample in the record (0 if from memory).
    pub first_line: u64,
    /// Mean raw gyro output, sensor units.
    pub gyro_mean: Vector3<f64>,
    /// Mean raw accelerometer output, sensor units.
    pub accel_mean: Vector3<f64>,
    /// Variance of the gyro mean (sample variance / samples), sensor units².
    pub gyro_var_of_mean: Vector3<f64>,
    /// Variance of the accelerometer mean, sensor units².
    pub accel_var_of_mean: Vector3<f64>,
    /// Largest |raw gyro output| of any sample, per axis.
    pub gyro_peak_abs: Vector3<f64>,
    /// Largest |raw accelerometer output| of any sample, per axis.
    pub accel_peak_abs: Vector3<f64>,
    /// The sample of each gyro axis's largest |raw output| (a saturated point is
    /// named by it).
    pub gyro_peak: [PeakSample; 3],
    /// The sample of each accelerometer axis's largest |raw output|.
    pub accel_peak: [PeakSample; 3],
    /// Mean sensor temperature over the point's samples, °C (`temp_c` column); `None`
    /// when any of its rows has none.
    pub temp_c: Option<f64>,
    /// Rotation vector of a `rotation` point, body frame, ° (zero on other kinds).
    pub ref_rot_deg: Vector3<f64>,
    /// `rotation` points: ∫ raw gyro output dt over the sample times, raw units × s
    /// (zero on other kinds).
    pub gyro_integral: Vector3<f64>,
    /// `rotation` points: ∫ raw accelerometer output dt, raw units × s.
    pub accel_integral: Vector3<f64>,
    /// `rotation` points: last minus first sample time, s.
    pub duration_s: f64,
    /// `rotation` points: Σ w_k² of the trapezoid weights w_k (s²); the white-noise
    /// variance of an integral is this times the per-sample variance.
    pub integral_weight_sq_s2: f64,
}

/// One sample's raw output on one axis and where it is in the record.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeakSample {
    /// The raw output, signed, raw units.
    pub value: f64,
    /// Line of the sample in the record (or the log; 0 if from memory).
    pub line: u64,
    /// The sample's `t_ns`, when the rows carry one.
    pub t_ns: Option<u64>,
}

/// Trapezoid integral of one point's samples over `t_ns` (rotation points).
#[derive(Debug, Clone, Default)]
struct Integral {
    /// Previous sample: time (ns) and outputs minus the point's shift.
    prev: Option<(u64, Vector3<f64>, Vector3<f64>)>,
    /// Interval before the previous sample, s (half of it is in that sample's weight).
    prev_dt_s: f64,
    gyro: Vector3<f64>,
    accel: Vector3<f64>,
    duration_s: f64,
    weight_sq: f64,
}

impl Integral {
    fn add(&mut self, t_ns: u64, g: Vector3<f64>, a: Vector3<f64>) {
        if let Some((t0, g0, a0)) = self.prev {
            let dt = t_ns.saturating_sub(t0) as f64 * 1e-9;
            self.gyro += (g0 + g) * (0.5 * dt);
            self.accel += (a0 + a) * (0.5 * dt);
            self.duration_s += dt;
            let w = 0.5 * (self.prev_dt_s + dt);
            self.weight_sq += w * w;
            self.prev_dt_s = dt;
        }
        self.prev = Some((t_ns, g, a));
    }

    /// Σ w² including the last sample's weight (half its interval).
    fn weight_sq(&self) -> f64 {
        let w = 0.5 * self.prev_dt_s;
        self.weight_sq + w * w
    }
}

#[derive(Debug, Clone)]
struct Sums {
    shift: Vector3<f64>,
    sum: Vector3<f64>,
    sq: Vector3<f64>,
    peak: Vector3<f64>,
    peak_at: [PeakSample; 3],
}

impl Sums {
    fn new(first: &Vector3<f64>) -> Self {
        Self {
            shift: *first,
            sum: Vector3::zeros(),
            sq: Vector3::zeros(),
            // Below any |x|, so that the first sample is a peak and names its line.
            peak: Vector3::repeat(-1.0),
            peak_at: [PeakSample::default(); 3],
        }
    }

    #[inline]
    fn add(&mut self, x: &Vector3<f64>, line: u64, t_ns: Option<u64>) {
        for i in 0..3 {
            let d = x[i] - self.shift[i];
            self.sum[i] += d;
            self.sq[i] += d * d;
            if x[i].abs() > self.peak[i] {
                self.peak[i] = x[i].abs();
                self.peak_at[i] = PeakSample {
                    value: x[i],
                    line,
                    t_ns,
                };
            }
        }
    }

    fn mean_and_var_of_mean(&self, n: u64) -> (Vector3<f64>, Vector3<f64>) {
        let nf = n as f64;
        let mut mean = Vector3::zeros();
        let mut var = Vector3::zeros();
        for i in 0..3 {
            let m = self.sum[i] / nf;
            mean[i] = self.shift[i] + m;
            if n > 1 {
                let s2 = ((self.sq[i] - nf * m * m) / (nf - 1.0)).max(0.0);
                var[i] = s2 / nf;
            }
        }
        (mean, var)
    }
}

#[derive(Debug, Clone)]
struct Acc {
    label: String,
    kind: PointKind,
    ref_rate: Vector3<f64>,
    ref_force: Vector3<f64>,
    first_line: u64,
    n: u64,
    gyro: Sums,
    accel: Sums,
    /// Sum of the rows' temperatures, °C, and how many rows had one.
    temp_sum_c: f64,
    temp_rows: u64,
    ref_rot: Vector3<f64>,
    integral: Integral,
}

impl Acc {
    /// Refuse a row whose kind, reference rate, force or rotation differs from its
    /// point's first row, naming the line and column.
    fn check_same(&self, row: &Row<'_>) -> Result<(), RecordError> {
        if self.kind != row.kind {
            return Err(RecordError::KindChanged {
                line: row.line,
                point: self.label.clone(),
                first_line: self.first_line,
                was: self.kind.name(),
                now: row.kind.name(),
            });
        }
        if self.ref_rate != row.ref_rate_deg_s || self.ref_force != row.ref_force_g {
            let was = [self.ref_rate, self.ref_force];
            let now = [row.ref_rate_deg_s, row.ref_force_g];
            for c in 0..6 {
                let (a, b) = (was[c / 3][c % 3], now[c / 3][c % 3]);
                if a != b {
                    return Err(RecordError::ReferenceChanged {
                        line: row.line,
                        column: c + 3,
                        name: COLUMNS[c + 2],
                        point: self.label.clone(),
                        first_line: self.first_line,
                        was: a,
                        now: b,
                    });
                }
            }
        }
        if self.ref_rot != row.ref_rot_deg {
            let k = (0..3)
                .find(|&k| self.ref_rot[k] != row.ref_rot_deg[k])
                .unwrap_or(0);
            return Err(RecordError::Rotation {
                line: row.line,
                column: 1,
                problem: format!(
                    "point `{}` changes its {} from {} (line {}) to {}; a point's reference \
                 must be the same on all its rows",
                    self.label,
                    ["ref_rot_x", "ref_rot_y", "ref_rot_z"][k],
                    self.ref_rot[k],
                    self.first_line,
                    row.ref_rot_deg[k]
                ),
            });
        }
        Ok(())
    }

    /// Add a row known to belong here: its sums, temperature and (rotation) integral.
    fn add_row(&mut self, row: &Row<'_>) -> Result<(), RecordError> {
        if self.kind == PointKind::Rotation {
            let Some(t) = row.t_ns else {
                return Err(RecordError::Rotation {
                    line: row.line,
                    column: 2,
                    problem: format!(
                        "rotation point `{}` has a row without a sample time (t_ns): a \
                     rotation is integrated over its sample times",
                        self.label
                    ),
                });
            };
            let g = row.gyro_raw - self.gyro.shift;
            let a = row.accel_raw - self.accel.shift;
            self.integral.add(t, g, a);
        }
        self.n += 1;
        self.gyro.add(&row.gyro_raw, row.line, row.t_ns);
        self.accel.add(&row.accel_raw, row.line, row.t_ns);
        if let Some(t) = row.temp_c {
            self.temp_sum_c += t;
            self.temp_rows += 1;
        }
        Ok(())
    }
}

/// Accumulates rows into points. Rows of a point need not be contiguous.
#[derive(Debug, Default)]
pub struct Accumulator {
    points: Vec<Acc>,
    index: HashMap<String, usize>,
    last: Option<usize>,
    rows: u64,
}

impl Accumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Rows added so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Add one row. Refuses a row whose kind or reference differs from its point's
    /// first row, naming the line and column.
    pub fn add(&mut self, row: &Row<'_>) -> Result<(), RecordError> {
        let idx = self.point_index(row);
        self.last = Some(idx);
        let p = &mut self.points[idx];
        p.check_same(row)?;
        p.add_row(row)?;
        self.rows += 1;
        Ok(())
    }

    /// The index of `row`'s point (the last one's, found by label, or a new point
    /// with `row`'s kind and references).
    fn point_index(&mut self, row: &Row<'_>) -> usize {
        match self.last {
            Some(i) if self.points[i].label == row.point => i,
            _ => match self.index.get(row.point) {
                Some(&i) => i,
                None => {
                    let i = self.points.len();
                    self.points.push(Acc {
                        label: row.point.to_string(),
                        kind: row.kind,
                        ref_rate: row.ref_rate_deg_s,
                        ref_force: row.ref_force_g,
                        first_line: row.line,
                        n: 0,
                        gyro: Sums::new(&row.gyro_raw),
                        accel: Sums::new(&row.accel_raw),
                        temp_sum_c: 0.0,
                        temp_rows: 0,
                        ref_rot: row.ref_rot_deg,
                        integral: Integral::default(),
                    });
                    self.index.insert(row.point.to_string(), i);
                    i
                }
            },
        }
    }

    /// The points' averages, in order of first appearance.
    pub fn finish(self) -> Vec<PointMean> {
        self.points
            .into_iter()
            .map(|p| {
                let (gyro_mean, gyro_var_of_mean) = p.gyro.mean_and_var_of_mean(p.n);
                let (accel_mean, accel_var_of_mean) = p.accel.mean_and_var_of_mean(p.n);
                let (base, repeat) = split_repeat(&p.label);
                let int = &p.integral;
                // The integral was of outputs minus the shift: add the shift back.
                let (gyro_integral, accel_integral) = if p.kind == PointKind::Rotation {
                    (
                        int.gyro + p.gyro.shift * int.duration_s,
                        int.accel + p.accel.shift * int.duration_s,
                    )
                } else {
                    (Vector3::zeros(), Vector3::zeros())
                };
                PointMean {
                    base: base.to_string(),
                    repeat,
                    label: p.label,
                    kind: p.kind,
                    ref_rate_deg_s: p.ref_rate,
                    ref_force_g: p.ref_force,
                    samples: p.n,
                    first_line: p.first_line,
                    gyro_mean,
                    accel_mean,
                    gyro_var_of_mean,
                    accel_var_of_mean,
                    gyro_peak_abs: p.gyro.peak.map(|v| v.max(0.0)),
                    accel_peak_abs: p.accel.peak.map(|v| v.max(0.0)),
                    gyro_peak: p.gyro.peak_at,
                    accel_peak: p.accel.peak_at,
                    temp_c: (p.temp_rows == p.n && p.n > 0).then(|| p.temp_sum_c / p.n as f64),
                    ref_rot_deg: p.ref_rot,
                    gyro_integral,
                    accel_integral,
                    duration_s: int.duration_s,
                    integral_weight_sq_s2: if p.kind == PointKind::Rotation {
                        int.weight_sq()
                    } else {
                        0.0
                    },
                }
            })
            .collect()
    }
}

/// Split `name@k` into (`name`, k); a label without a valid `@k` is repeat 1.
pub fn split_repeat(label: &str) -> (&str, usize) {
    if let Some((base, k)) = label.rsplit_once('@') {
        if let Ok(k) = k.parse::<usize>() {
            if k >= 1 && !base.is_empty() {
                return (base, k);
            }
        }
    }
    (label, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeat_suffix_convention() {
        assert_eq!(split_repeat("xup/+6@3"), ("xup/+6", 3));
        assert_eq!(split_repeat("xup/+6"), ("xup/+6", 1));
        assert_eq!(split_repeat("a@b"), ("a@b", 1));
        assert_eq!(split_repeat("a@0"), ("a@0", 1));
    }

    #[test]
    fn mean_and_variance_of_a_point() {
        let mut acc = Accumulator::new();
        for (i, g) in [1.0, 2.0, 3.0, 4.0].iter().enumerate() {
            let row = Row {
                line: i as u64 + 2,
                point: "p",
                kind: PointKind::Static,
                ref_rate_deg_s: Vector3::zeros(),
                ref_force_g: Vector3::z(),
                gyro_raw: Vector3::new(*g, 1e6 + g, -g),
                accel_raw: Vector3::new(0.0, 0.0, 1.0),
                t_ns: None,
                temp_c: None,
                ref_rot_deg: Vector3::zeros(),
            };
            acc.add(&row).unwrap();
        }
        let p = &acc.finish()[0];
        assert_eq!(p.samples, 4);
        assert_eq!(p.gyro_mean, Vector3::new(2.5, 1e6 + 2.5, -2.5));
        // sample variance 5/3, of the mean 5/12
        assert!((p.gyro_var_of_mean[1] - 5.0 / 12.0).abs() < 1e-12);
        assert_eq!(p.accel_var_of_mean, Vector3::zeros());
        assert_eq!(p.gyro_peak_abs[1], 1e6 + 4.0);
        // The peak's sample is named: line 5 (the fourth row), signed value.
        assert_eq!(
            p.gyro_peak[2],
            PeakSample {
                value: -4.0,
                line: 5,
                t_ns: None
            }
        );
        assert_eq!((p.gyro_integral, p.duration_s), (Vector3::zeros(), 0.0));
    }

    #[test]
    fn a_rotation_integrates_over_its_sample_times() {
        // A rate ramp g = 10 t (°/s) sampled unevenly over 2 s: ∫ = 20 exactly
        // (trapezoid is exact on a line), shifted by a large constant on y.
        let mut acc = Accumulator::new();
        let times_s = [0.0, 0.5, 0.6, 1.5, 2.0];
        for (i, t) in times_s.iter().enumerate() {
            let row = Row {
                line: i as u64 + 2,
                point: "r",
                kind: PointKind::Rotation,
                ref_rate_deg_s: Vector3::zeros(),
                ref_force_g: Vector3::z(),
                gyro_raw: Vector3::new(10.0 * t, 1e6, 0.0),
                accel_raw: Vector3::new(0.0, 0.0, 1.0),
                t_ns: Some((t * 1e9) as u64),
                temp_c: None,
                ref_rot_deg: Vector3::new(20.0, 0.0, 0.0),
            };
            acc.add(&row).unwrap();
        }
        let p = &acc.finish()[0];
        assert!((p.duration_s - 2.0).abs() < 1e-12);
        assert!(
            (p.gyro_integral.x - 20.0).abs() < 1e-9,
            "{}",
            p.gyro_integral
        );
        assert!((p.gyro_integral.y - 2e6).abs() < 1e-6);
        assert!((p.accel_integral.z - 2.0).abs() < 1e-12);
        // weights: 0.25, 0.3, 0.5, 0.7, 0.25
        let w2 = 0.25f64.powi(2) + 0.09 + 0.25 + 0.49 + 0.0625;
        assert!((p.integral_weight_sq_s2 - w2).abs() < 1e-12);
        assert_eq!(p.ref_rot_deg.x, 20.0);
        // A rotation row without a time is refused, naming the kind column.
        let mut acc = Accumulator::new();
        let row = Row {
            line: 7,
            point: "r",
            kind: PointKind::Rotation,
            ref_rate_deg_s: Vector3::zeros(),
            ref_force_g: Vector3::z(),
            gyro_raw: Vector3::zeros(),
            accel_raw: Vector3::zeros(),
            t_ns: None,
            temp_c: None,
            ref_rot_deg: Vector3::new(90.0, 0.0, 0.0),
        };
        let e = acc.add(&row).unwrap_err();
        assert_eq!((e.line(), e.column()), (7, Some(2)));
    }
}
