//! Per-point accumulation of raw rows: the streaming half of the estimator.
//!
//! Each point keeps running sums of its samples (shifted by the point's first sample,
//! so a noise-free point averages exactly and variances do not cancel catastrophically)
//! and the largest |raw| per axis (for saturation). Memory is per point, not per row.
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
    /// Mean sensor temperature over the point's samples, °C (`temp_c` column); `None`
    /// when any of its rows has none.
    pub temp_c: Option<f64>,
}

#[derive(Debug, Clone)]
struct Sums {
    shift: Vector3<f64>,
    sum: Vector3<f64>,
    sq: Vector3<f64>,
    peak: Vector3<f64>,
}

impl Sums {
    fn new(first: &Vector3<f64>) -> Self {
        Self {
            shift: *first,
            sum: Vector3::zeros(),
            sq: Vector3::zeros(),
            peak: Vector3::zeros(),
        }
    }

    #[inline]
    fn add(&mut self, x: &Vector3<f64>) {
        for i in 0..3 {
            let d = x[i] - self.shift[i];
            self.sum[i] += d;
            self.sq[i] += d * d;
            self.peak[i] = self.peak[i].max(x[i].abs());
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
        let idx = match self.last {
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
                    });
                    self.index.insert(row.point.to_string(), i);
                    i
                }
            },
        };
        self.last = Some(idx);
        let p = &mut self.points[idx];
        if p.kind != row.kind {
            return Err(RecordError::KindChanged {
                line: row.line,
                point: p.label.clone(),
                first_line: p.first_line,
                was: p.kind.name(),
                now: row.kind.name(),
            });
        }
        if p.ref_rate != row.ref_rate_deg_s || p.ref_force != row.ref_force_g {
            let was = [p.ref_rate, p.ref_force];
            let now = [row.ref_rate_deg_s, row.ref_force_g];
            for c in 0..6 {
                let (a, b) = (was[c / 3][c % 3], now[c / 3][c % 3]);
                if a != b {
                    return Err(RecordError::ReferenceChanged {
                        line: row.line,
                        column: c + 3,
                        name: COLUMNS[c + 2],
                        point: p.label.clone(),
                        first_line: p.first_line,
                        was: a,
                        now: b,
                    });
                }
            }
        }
        p.n += 1;
        p.gyro.add(&row.gyro_raw);
        p.accel.add(&row.accel_raw);
        if let Some(t) = row.temp_c {
            p.temp_sum_c += t;
            p.temp_rows += 1;
        }
        self.rows += 1;
        Ok(())
    }

    /// The points' averages, in order of first appearance.
    pub fn finish(self) -> Vec<PointMean> {
        self.points
            .into_iter()
            .map(|p| {
                let (gyro_mean, gyro_var_of_mean) = p.gyro.mean_and_var_of_mean(p.n);
                let (accel_mean, accel_var_of_mean) = p.accel.mean_and_var_of_mean(p.n);
                let (base, repeat) = split_repeat(&p.label);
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
                    gyro_peak_abs: p.gyro.peak,
                    accel_peak_abs: p.accel.peak,
                    temp_c: (p.temp_rows == p.n && p.n > 0).then(|| p.temp_sum_c / p.n as f64),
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
    }
}
