//! From an Allan variance to a curve with confidence, and the read-off of the three
//! figures IEEE 952-1997 Annex C names, in the channel's unit `u` (rad/s or m/s²):
//!
//! - white rate noise `N` (angle / velocity random walk), u/√Hz: the slope −1/2 line
//!   `σ = N/√τ`, read at τ = 1 s, fitted where the curve's slope is within
//!   [`WHITE_SLOPE`] (the point of most degrees of freedom there);
//! - bias instability `B`, u: the minimum of the curve between the other two regions
//!   divided by `√(2 ln 2 / π)` = 0.664;
//! - rate random walk `K`, u/s/√Hz: the slope +1/2 line `σ = K √(τ/3)`, read at
//!   τ = 3 s, fitted at the first point past the white region whose slope is within
//!   [`RRW_SLOPE`].
//!
//! The classic graphical read-off takes each line through one point of the curve, where
//! the other terms still add (Allan variances of independent noises add): at the
//! minimum, `σ² = B'² + N²/τ + K²τ/3`, so a curve whose flat part is short reads `B` too
//! high. Each figure here is read with the other two terms' variances at its τ taken
//! off (iterated to convergence); the classic value is kept beside it
//! ([`Figure::classic`]). A figure whose correction took off more than half the
//! variance at its τ, that had no point in its slope region, or whose 1σ interval is
//! wider than ±[`MAX_RELATIVE_INTERVAL`] of it, is not `identified`.
//!
//! Confidence: the χ² interval of the read point's Allan deviation with the equivalent
//! degrees of freedom of the figure's noise type ([`super::NoiseType`]), carried through the
//! correction; 1σ (68 %).

use super::allan::AllanPoint;
use super::edf::{edf, interval_1sigma, NoiseType};
use serde::{Deserialize, Serialize};

/// Slopes (of log σ against log τ) taken as the white region.
pub const WHITE_SLOPE: [f64; 2] = [-0.75, -0.35];

/// Slopes taken as the rate-random-walk region.
pub const RRW_SLOPE: [f64; 2] = [0.35, 0.75];

/// A figure whose 1σ interval is wider than ± this fraction of it is not identified
/// (the read point has too few degrees of freedom: a slope there may be chance).
pub const MAX_RELATIVE_INTERVAL: f64 = 0.25;

/// `σ_min / B` of flicker rate noise: `√(2 ln 2 / π)`.
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664_282_089_420_7;

/// One τ of an Allan deviation curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Cluster time, s.
    pub tau_s: f64,
    /// Cluster length, samples.
    pub m: u64,
    /// Overlapping Allan deviation, channel units.
    pub adev: f64,
    /// 1σ interval of `adev`, low end.
    pub adev_lo: f64,
    /// 1σ interval of `adev`, high end.
    pub adev_hi: f64,
    /// Equivalent degrees of freedom used for the interval.
    pub edf: f64,
    /// Local log-log slope (least squares over ±1 octave).
    pub slope: f64,
    /// The noise type the slope points to (chooses the EDF formula).
    pub noise: NoiseType,
    /// Second differences averaged.
    pub terms: u64,
    /// Step between cluster starts, samples (1: fully overlapping).
    pub stride: u64,
}

/// The curve of `points` from `samples` samples at `period_s`: the τs with at least
/// one cluster length of data beyond the two clusters (`m ≤ samples / 3`).
pub fn curve(points: &[AllanPoint], samples: u64, period_s: f64) -> Vec<CurvePoint> {
    let pts: Vec<&AllanPoint> = points
        .iter()
        .filter(|p| p.m <= samples / 3 && p.avar > 0.0 && p.avar.is_finite())
        .collect();
    let ln: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| ((p.m as f64).ln(), 0.5 * p.avar.ln()))
        .collect();
    let mut out = Vec::with_capacity(pts.len());
    for (i, p) in pts.iter().enumerate() {
        let slope = local_slope(&ln, i);
        let noise = NoiseType::from_slope(slope);
        let adev = p.avar.sqrt();
        let nu = edf(noise, samples, p.m);
        let [lo, hi] = interval_1sigma(adev, nu);
        out.push(CurvePoint {
            tau_s: p.m as f64 * period_s,
            m: p.m,
            adev,
            adev_lo: lo,
            adev_hi: hi,
            edf: nu,
            slope,
            noise,
            terms: p.terms,
            stride: p.stride,
        });
    }
    out
}

/// Least-squares slope over the points within one octave of point `i`.
fn local_slope(ln: &[(f64, f64)], i: usize) -> f64 {
    let x0 = ln[i].0;
    let near: Vec<&(f64, f64)> = ln
        .iter()
        .filter(|(x, _)| (x - x0).abs() <= std::f64::consts::LN_2 + 1e-9)
        .collect();
    if near.len() < 2 {
        return 0.0;
    }
    let n = near.len() as f64;
    let mx = near.iter().map(|p| p.0).sum::<f64>() / n;
    let my = near.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = near.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = near.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

/// One read-off figure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// The figure, with the other terms' variances taken off at its τ.
    pub value: f64,
    /// 1σ interval, low end.
    pub lo: f64,
    /// 1σ interval, high end.
    pub hi: f64,
    /// The classic one-point read-off (nothing taken off).
    pub classic: f64,
    /// The τ it was read at, s.
    pub tau_s: f64,
    /// Whether the curve shows the figure's region clearly (see the module doc).
    pub identified: bool,
}

/// The three figures of one channel (unit `u`: rad/s or m/s²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReadOff {
    /// White rate noise density `N`, u/√Hz (= the deviation at τ = 1 s of the −1/2 line).
    pub white: Figure,
    /// Bias instability `B`, u.
    pub bias_instability: Figure,
    /// Rate random walk `K`, u/s/√Hz.
    pub rate_random_walk: Figure,
}

/// The read-off of a curve of `samples` samples (empty curve: `None`).
pub fn read_off(c: &[CurvePoint], samples: u64) -> Option<ReadOff> {
    if c.is_empty() {
        return None;
    }
    let at = pick_points(c);
    let (iw, ib) = (at.white, at.bias);
    let (n2, b2, k2) = take_off(c, &at);
    let (pw, pb) = (&c[iw], &c[ib]);
    let white = figure(
        pw,
        NoiseType::White,
        others_w(pw.tau_s, b2, k2),
        pw.tau_s,
        at.white_found,
        samples,
    );
    let mut bias = figure(
        pb,
        NoiseType::Flicker,
        others_b(pb.tau_s, n2, k2),
        1.0 / BIAS_INSTABILITY_FACTOR.powi(2),
        ib != iw && ib + 1 < at.end,
        samples,
    );
    bias.identified &= pb.slope.abs() <= 0.25;
    let rate_random_walk = match at.rrw {
        Some(ik) => {
            let pk = &c[ik];
            figure(
                pk,
                NoiseType::RandomWalk,
                others_k(pk.tau_s, n2, b2),
                3.0 / pk.tau_s,
                at.rrw_found,
                samples,
            )
        }
        None => Figure {
            value: 0.0,
            lo: 0.0,
            hi: 0.0,
            classic: 0.0,
            tau_s: 0.0,
            identified: false,
        },
    };
    Some(ReadOff {
        white,
        bias_instability: bias,
        rate_random_walk,
    })
}

/// The curve points each figure is read at.
struct Picks {
    /// The white noise's point.
    white: usize,
    /// Whether it lies in the white region (else: the slope closest to −1/2).
    white_found: bool,
    /// The rate random walk's point, if the curve goes past the white one.
    rrw: Option<usize>,
    /// Whether it lies in the random walk's region.
    rrw_found: bool,
    /// The bias instability's point: the minimum between the two.
    bias: usize,
    /// The end of the bias instability's search (the RRW point, or the curve's end).
    end: usize,
}

/// Pick the points: white noise where the region has most freedom, the random walk
/// at the first point past it in its region, the bias instability at the minimum
/// between them.
fn pick_points(c: &[CurvePoint]) -> Picks {
    let within = |s: f64, [a, b]: [f64; 2]| (a..=b).contains(&s);
    let closest = |idx: &mut dyn Iterator<Item = usize>, target: f64| {
        idx.min_by(|&a, &b| {
            (c[a].slope - target)
                .abs()
                .total_cmp(&(c[b].slope - target).abs())
        })
    };
    // White: most freedom in the region, else the slope closest to −1/2.
    let w_found = (0..c.len())
        .filter(|&i| within(c[i].slope, WHITE_SLOPE))
        .max_by(|&a, &b| c[a].edf.total_cmp(&c[b].edf));
    let iw = w_found.unwrap_or_else(|| closest(&mut (0..c.len()), -0.5).unwrap_or(0));
    // RRW: the first point past the white one in its region.
    let k_found = (iw + 1..c.len()).find(|&i| within(c[i].slope, RRW_SLOPE));
    let ik = k_found.or_else(|| closest(&mut (iw + 1..c.len()), 0.5));
    // Bias instability: the minimum between them.
    let end = ik.unwrap_or(c.len());
    let ib = (iw..end)
        .min_by(|&a, &b| c[a].adev.total_cmp(&c[b].adev))
        .unwrap_or(iw);
    Picks {
        white: iw,
        white_found: w_found.is_some(),
        rrw: ik,
        rrw_found: k_found.is_some(),
        bias: ib,
        end,
    }
}

/// The variance the bias instability and the random walk add at τ (s) to the white
/// noise's point.
fn others_w(t: f64, b2: f64, k2: f64) -> f64 {
    b2 + k2 * t / 3.0
}

/// The variance the white noise and the bias instability add at τ to the random
/// walk's point.
fn others_k(t: f64, n2: f64, b2: f64) -> f64 {
    n2 / t + b2
}

/// The variance the white noise and the random walk add at τ to the bias
/// instability's point.
fn others_b(t: f64, n2: f64, k2: f64) -> f64 {
    n2 / t + k2 * t / 3.0
}

/// `N²`, `B'²` and `K²` with the other terms' variances taken off at each point
/// (20 rounds of the fixed point, from zero).
fn take_off(c: &[CurvePoint], at: &Picks) -> (f64, f64, f64) {
    let (iw, ib) = (at.white, at.bias);
    let (mut n2, mut b2, mut k2) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..20 {
        let (tw, tb) = (c[iw].tau_s, c[ib].tau_s);
        n2 = (c[iw].adev.powi(2) - others_w(tw, b2, k2)).max(0.0) * tw;
        if let Some(ik) = at.rrw {
            let tk = c[ik].tau_s;
            k2 = (c[ik].adev.powi(2) - others_k(tk, n2, b2)).max(0.0) * 3.0 / tk;
        }
        b2 = (c[ib].adev.powi(2) - others_b(tb, n2, k2)).max(0.0);
    }
    (n2, b2, k2)
}

/// A figure `f(v) = √(max(v² − others, 0) · scale)` at point `p`, its interval from
/// the point's interval under the figure's own noise type (`samples`: the log's).
fn figure(
    p: &CurvePoint,
    noise: NoiseType,
    others: f64,
    scale: f64,
    found: bool,
    samples: u64,
) -> Figure {
    let nu = edf(noise, samples, p.m);
    let [lo, hi] = interval_1sigma(p.adev, nu);
    let f = |v: f64| ((v * v - others).max(0.0) * scale).sqrt();
    Figure {
        value: f(p.adev),
        lo: f(lo),
        hi: f(hi),
        classic: p.adev * scale.sqrt(),
        tau_s: p.tau_s,
        identified: found
            && others <= 0.5 * p.adev * p.adev
            && f(hi) - f(lo) <= 2.0 * MAX_RELATIVE_INTERVAL * f(p.adev),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A noise-free curve of `σ² = N²/τ + B'² + K²τ/3` on the usual grid.
    fn model_curve(n: f64, b: f64, k: f64, period_s: f64, samples: u64) -> Vec<CurvePoint> {
        let floor = (BIAS_INSTABILITY_FACTOR * b).powi(2);
        let points: Vec<AllanPoint> = super::super::allan::cluster_lengths(4)
            .into_iter()
            .filter(|&m| m <= samples / 3)
            .map(|m| {
                let t = m as f64 * period_s;
                AllanPoint {
                    m,
                    avar: n * n / t + floor + k * k * t / 3.0,
                    terms: samples + 1 - 2 * m,
                    stride: 1,
                }
            })
            .collect();
        curve(&points, samples, period_s)
    }

    fn c_samples(c: &[CurvePoint]) -> u64 {
        c[0].terms + 1
    }

    #[test]
    fn the_three_terms_are_read_back_from_their_sum() {
        let c = model_curve(0.5, 1.5, 0.9, 0.005, 1_440_000);
        let r = read_off(&c, c_samples(&c)).unwrap();
        for (f, want) in [
            (r.white, 0.5),
            (r.bias_instability, 1.5),
            (r.rate_random_walk, 0.9),
        ] {
            assert!((f.value / want - 1.0).abs() < 1e-6, "{f:?} vs {want}");
            assert!(f.identified, "{f:?}");
            assert!(f.lo < f.value && f.hi > f.value);
        }
        // The classic read-off of B is high on this curve (the flat part is short).
        assert!(r.bias_instability.classic > 1.05 * 1.5);
    }

    #[test]
    fn pure_white_noise_leaves_the_other_figures_unidentified() {
        let c = model_curve(0.2, 0.0, 0.0, 0.01, 100_000);
        let r = read_off(&c, c_samples(&c)).unwrap();
        assert!((r.white.value - 0.2).abs() < 1e-9 && r.white.identified);
        assert!(!r.rate_random_walk.identified);
        assert!(!r.bias_instability.identified, "{:?}", r.bias_instability);
    }

    #[test]
    fn slopes_of_the_model_lines() {
        let c = model_curve(1.0, 0.0, 0.0, 1.0, 1 << 20);
        assert!(c.iter().all(|p| (p.slope + 0.5).abs() < 1e-9));
    }
}
