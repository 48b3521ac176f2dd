//! Spread across repeats: estimate each repeat on its own, then the mean and the
//! sample standard deviation of every coefficient (the paper averages five runs).
//!
//! For independent repeats the spread of one repeat's estimate should be about
//! `σ_all × √repeats`, where `σ_all` is the 1σ of the estimate from all data: a
//! check of the reported uncertainties.

use super::{estimate_triads, EstimateOptions, PointMean, TriadEstimate};
use crate::coeffs::TriadSigma;
use crate::model::{DirectModel, Imu, TraditionalModel};
use nalgebra::{Matrix3, Vector3};

/// Mean and spread of the per-repeat estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct RepeatSpread {
    /// Repeats that gave an estimate.
    pub used: Vec<usize>,
    /// Repeats that could not be estimated alone, with the reason.
    pub skipped: Vec<(usize, String)>,
    /// Mean of the per-repeat direct models (the paper's averaged estimate).
    pub mean_direct: Imu<DirectModel>,
    /// Mean of the per-repeat traditional models.
    pub mean_traditional: Imu<TraditionalModel>,
    /// Sample standard deviation across repeats of every coefficient.
    pub std: Imu<TriadSigma>,
}

fn flatten(t: &TriadEstimate) -> [f64; 24] {
    let mut v = [0.0; 24];
    v[0..9].copy_from_slice(t.direct.k.as_slice());
    v[9..12].copy_from_slice(t.direct.bias.as_slice());
    v[12..21].copy_from_slice(t.traditional.s.as_slice());
    v[21..24].copy_from_slice(t.traditional.c.as_slice());
    v
}

fn unflatten(v: &[f64; 24]) -> (DirectModel, TraditionalModel, TriadSigma) {
    let m = |a: &[f64]| Matrix3::from_column_slice(a);
    let w = |a: &[f64]| Vector3::from_column_slice(a);
    (
        DirectModel {
            k: m(&v[0..9]),
            bias: w(&v[9..12]),
        },
        TraditionalModel {
            s: m(&v[12..21]),
            c: w(&v[21..24]),
        },
        TriadSigma {
            k: m(&v[0..9]),
            bias: w(&v[9..12]),
            s: m(&v[12..21]),
            c: w(&v[21..24]),
        },
    )
}

/// The mean models and the sample standard deviation of the 24 numbers of triad
/// `triad` (0 gyro, 1 accel) over the repeats' estimates `per`.
fn mean_and_std(
    per: &[[[f64; 24]; 2]],
    triad: usize,
) -> (DirectModel, TraditionalModel, TriadSigma) {
    // Two passes (mean, then squared deviations) for an accurate spread.
    let n = per.len() as f64;
    let mut mean = [0.0; 24];
    for v in per {
        for i in 0..24 {
            mean[i] += v[triad][i] / n;
        }
    }
    let mut std = [0.0; 24];
    for v in per {
        for i in 0..24 {
            std[i] += (v[triad][i] - mean[i]).powi(2);
        }
    }
    for s in std.iter_mut() {
        *s = (*s / (n - 1.0)).sqrt();
    }
    let (d, t, _) = unflatten(&mean);
    let (_, _, s) = unflatten(&std);
    (d, t, s)
}

/// Estimate each repeat alone; `None` if fewer than two repeats give an estimate.
pub fn spread(
    points: &[PointMean],
    repeats: usize,
    options: &EstimateOptions,
) -> Option<RepeatSpread> {
    let mut used = Vec::new();
    let mut skipped = Vec::new();
    let mut per: Vec<[[f64; 24]; 2]> = Vec::new();
    for r in 1..=repeats {
        let subset: Vec<&PointMean> = points.iter().filter(|p| p.repeat == r).collect();
        if subset.is_empty() {
            continue;
        }
        match estimate_triads(&subset, options) {
            Ok((g, a)) => {
                used.push(r);
                per.push([flatten(&g), flatten(&a)]);
            }
            Err(e) => skipped.push((r, e.to_string())),
        }
    }
    if per.len() < 2 {
        return None;
    }
    let out: Vec<_> = (0..2).map(|triad| mean_and_std(&per, triad)).collect();
    let (gd, gt, gs) = out[0];
    let (ad, at, as_) = out[1];
    Some(RepeatSpread {
        used,
        skipped,
        mean_direct: Imu {
            gyro: gd,
            accel: ad,
        },
        mean_traditional: Imu {
            gyro: gt,
            accel: at,
        },
        std: Imu {
            gyro: gs,
            accel: as_,
        },
    })
}
