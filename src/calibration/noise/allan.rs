//! Streaming overlapping Allan variance of one channel (IEEE 952-1997 Annex C; NIST SP
//! 1065 §5.2.4), at log-spaced cluster lengths `m` (τ = m τ₀).
//!
//! With `θ_n = Σ_{i<n} (x_i − x_0)` (the integrated channel, in sample units),
//! `σ²(τ) = Σ_k (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 m² · terms)`. Each τ keeps a ring of
//! `θ` taken every `stride` samples: stride 1 (every k, fully overlapping) while
//! `m ≤` [`FULL_OVERLAP_MAX_M`], then a power of two that keeps at least
//! [`MIN_STEPS_PER_CLUSTER`] start points per cluster length. So the memory is bounded
//! per τ (at most `2 · 2 · MIN_STEPS_PER_CLUSTER + 1` values) whatever the log's length,
//! and the cost per sample is that of the fully overlapping τs only. The strided
//! estimate at long τ is the "partially overlapping" Allan variance: the same
//! expectation, a few per cent fewer degrees of freedom than the fully overlapping
//! one (its clusters overlap by `1 − stride/m`).
//!
//! Subtracting the first sample keeps θ small (a bias does not change σ², and a large
//! θ would cost digits in the second differences).

use serde::{Deserialize, Serialize};

/// Cluster lengths up to this are fully overlapping (stride 1).
pub const FULL_OVERLAP_MAX_M: u64 = 64;

/// Past [`FULL_OVERLAP_MAX_M`], at least this many start points per cluster length.
pub const MIN_STEPS_PER_CLUSTER: u64 = 32;

/// The longest cluster the grid goes to (2⁴⁰ samples: 35 years at 1 kHz).
const MAX_M: u64 = 1 << 40;

/// One τ of the curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AllanPoint {
    /// Cluster length, samples.
    pub m: u64,
    /// Overlapping Allan variance, (channel unit)².
    pub avar: f64,
    /// Second differences summed.
    pub terms: u64,
    /// Step between start points, samples (1: fully overlapping).
    pub stride: u64,
}

/// One τ's state.
#[derive(Debug, Clone)]
struct Tau {
    m: u64,
    stride: u64,
    /// `m / stride`.
    q: usize,
    /// θ every `stride` samples, the last `2q + 1`.
    ring: Vec<f64>,
    /// The slot the next θ goes to.
    head: usize,
    /// Values pushed so far.
    pushed: u64,
    sum_sq: f64,
    terms: u64,
}

impl Tau {
    fn new(m: u64) -> Self {
        let stride = if m <= FULL_OVERLAP_MAX_M {
            1
        } else {
            // The largest power of two with m / stride ≥ MIN_STEPS_PER_CLUSTER.
            let ratio = m / MIN_STEPS_PER_CLUSTER;
            1u64 << (63 - ratio.leading_zeros())
        };
        let q = (m / stride) as usize;
        Self {
            m: q as u64 * stride,
            stride,
            q,
            ring: vec![0.0; 2 * q + 1],
            head: 0,
            pushed: 0,
            sum_sq: 0.0,
            terms: 0,
        }
    }

    #[inline]
    fn push(&mut self, theta: f64) {
        // Ring indices by compare-and-subtract, not `%`: this runs ~25 times per sample
        // and axis, and a division would be most of the work.
        let len = self.ring.len();
        let at = self.head;
        self.ring[at] = theta;
        self.head = if at + 1 == len { 0 } else { at + 1 };
        self.pushed += 1;
        if self.pushed > 2 * self.q as u64 {
            // The ring holds θ_k (oldest, the slot after `at`), θ_{k+q}, θ_{k+2q} = θ.
            let oldest = self.head;
            let mid = oldest + self.q;
            let mid = if mid >= len { mid - len } else { mid };
            let d = theta - 2.0 * self.ring[mid] + self.ring[oldest];
            self.sum_sq += d * d;
            self.terms += 1;
        }
    }
}

/// The log-spaced cluster lengths: `round(2^(j / points_per_octave))`, distinct, each
/// rounded down to a multiple of its stride, up to `2⁴⁰`.
pub fn cluster_lengths(points_per_octave: u32) -> Vec<u64> {
    let ppo = points_per_octave.max(1) as f64;
    let mut out: Vec<u64> = Vec::new();
    for j in 0.. {
        let m = (2f64.powf(j as f64 / ppo)).round() as u64;
        if m > MAX_M {
            break;
        }
        let m = Tau::new(m).m;
        if out.last() != Some(&m) {
            out.push(m);
        }
    }
    out
}

/// Overlapping Allan variance of one channel, fed one sample at a time.
#[derive(Debug, Clone)]
pub struct AllanAccumulator {
    /// τs by increasing stride: `groups[g]` holds those of stride `2^g`.
    groups: Vec<Vec<Tau>>,
    first: Option<f64>,
    theta: f64,
    /// θ values so far (samples + 1 once started).
    n: u64,
}

impl AllanAccumulator {
    /// An accumulator at `points_per_octave` τs per octave (1 to 16).
    pub fn new(points_per_octave: u32) -> Self {
        let mut groups: Vec<Vec<Tau>> = Vec::new();
        for m in cluster_lengths(points_per_octave.clamp(1, 16)) {
            let tau = Tau::new(m);
            let g = tau.stride.trailing_zeros() as usize;
            if groups.len() <= g {
                groups.resize_with(g + 1, Vec::new);
            }
            groups[g].push(tau);
        }
        Self {
            groups,
            first: None,
            theta: 0.0,
            n: 0,
        }
    }

    /// Samples fed.
    pub fn samples(&self) -> u64 {
        self.n.saturating_sub(1)
    }

    /// Feed one sample (channel units).
    #[inline]
    pub fn push(&mut self, x: f64) {
        let x0 = *self.first.get_or_insert(x);
        if self.n == 0 {
            self.push_theta();
        }
        self.theta += x - x0;
        self.push_theta();
    }

    /// θ_n joins every τ whose stride divides n.
    #[inline]
    fn push_theta(&mut self) {
        let n = self.n;
        let levels = if n == 0 {
            self.groups.len()
        } else {
            (n.trailing_zeros() as usize + 1).min(self.groups.len())
        };
        let theta = self.theta;
        for group in &mut self.groups[..levels] {
            for tau in group.iter_mut() {
                tau.push(theta);
            }
        }
        self.n += 1;
    }

    /// The curve: every τ with at least one second difference, by increasing m.
    pub fn points(&self) -> Vec<AllanPoint> {
        let mut out: Vec<AllanPoint> = self
            .groups
            .iter()
            .flatten()
            .filter(|t| t.terms > 0)
            .map(|t| AllanPoint {
                m: t.m,
                avar: t.sum_sq / (2.0 * (t.m as f64).powi(2) * t.terms as f64),
                terms: t.terms,
                stride: t.stride,
            })
            .collect();
        out.sort_by_key(|p| p.m);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook formula over every start point.
    fn direct_avar(x: &[f64], m: usize) -> f64 {
        let mut theta = vec![0.0];
        for v in x {
            theta.push(theta.last().unwrap() + v);
        }
        let n = theta.len();
        let mut s = 0.0;
        let mut terms = 0;
        for k in 0..n - 2 * m {
            let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
            s += d * d;
            terms += 1;
        }
        s / (2.0 * (m * m) as f64 * terms as f64)
    }

    #[test]
    fn matches_the_textbook_formula_where_fully_overlapping() {
        // A deterministic, non-trivial signal: a ramp plus a wobble.
        let x: Vec<f64> = (0..5000)
            .map(|i| 3.0 + 1e-3 * i as f64 + (i as f64 * 0.7).sin())
            .collect();
        let mut acc = AllanAccumulator::new(4);
        x.iter().for_each(|&v| acc.push(v));
        let pts = acc.points();
        assert!(pts.iter().any(|p| p.m == 1) && pts.iter().any(|p| p.m == 64));
        for p in pts.iter().filter(|p| p.stride == 1) {
            let want = direct_avar(&x, p.m as usize);
            assert!(
                (p.avar - want).abs() <= 1e-9 * want.abs().max(1e-12),
                "m {}: {} vs {want}",
                p.m,
                p.avar
            );
            assert_eq!(p.terms, 5001 - 2 * p.m);
        }
        assert_eq!(acc.samples(), 5000);
    }

    #[test]
    fn strided_taus_keep_bounded_rings_and_whole_multiples() {
        for m in cluster_lengths(4) {
            let t = Tau::new(m);
            assert_eq!(t.m % t.stride, 0);
            assert!(t.ring.len() as u64 <= 4 * MIN_STEPS_PER_CLUSTER + 1 + 2 * FULL_OVERLAP_MAX_M);
            if m > FULL_OVERLAP_MAX_M {
                assert!(t.m / t.stride >= MIN_STEPS_PER_CLUSTER, "m {m}");
            }
        }
    }
}
