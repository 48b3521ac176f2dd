//! The gap report of a log's time stamps, in memory bounded by the number of distinct
//! intervals (not by the log's length): each interval value is kept once, with how
//! often it occurred and the first lines it ended.

use super::{GAPS_LISTED, GAP_FACTOR};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// One gap of a log: an interval longer than [`GAP_FACTOR`] median periods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gap {
    /// Line of the sample after the gap.
    pub line: u64,
    /// The interval, ns.
    pub interval_ns: u64,
}

/// The gaps of a log's time stamps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GapReport {
    /// The median interval between two samples, ns (0 with fewer than two samples).
    pub median_period_ns: u64,
    /// Intervals longer than [`GAP_FACTOR`] × the median.
    pub gaps: u64,
    /// The first [`GAPS_LISTED`] of them, in file order.
    pub first: Vec<Gap>,
}

/// How often one interval value occurred, and the first lines that ended it (all a
/// gap list can need of them: at most [`GAPS_LISTED`] gaps are listed).
#[derive(Debug, Clone, Copy)]
struct Seen {
    count: u64,
    listed: usize,
    lines: [u64; GAPS_LISTED],
}

/// A hasher for u64 keys (intervals, ns): one multiply and a fold, so that round
/// intervals (multiples of 10⁶ ns, low bits all zero) still spread over the buckets.
#[derive(Default)]
pub(super) struct IntervalHasher(u64);

impl Hasher for IntervalHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(self.0 ^ b as u64);
        }
    }

    fn write_u64(&mut self, n: u64) {
        let h = (n ^ self.0).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 29);
    }
}

/// Collects a log's intervals (with the line that ends each) for the gap report,
/// which needs their median, so only at the end.
#[derive(Debug, Clone, Default)]
pub struct GapFinder {
    by_interval: HashMap<u64, Seen, BuildHasherDefault<IntervalHasher>>,
    intervals: u64,
}

impl GapFinder {
    /// Note the interval `interval_ns` that ends at `line` (lines in file order).
    #[inline]
    pub fn push(&mut self, interval_ns: u64, line: u64) {
        self.intervals += 1;
        let seen = self.by_interval.entry(interval_ns).or_insert(Seen {
            count: 0,
            listed: 0,
            lines: [0; GAPS_LISTED],
        });
        seen.count += 1;
        if seen.listed < GAPS_LISTED {
            seen.lines[seen.listed] = line;
            seen.listed += 1;
        }
    }

    /// Add the intervals of `later`, all of which come after this one's in the file.
    pub fn merge(&mut self, later: &GapFinder) {
        self.intervals += later.intervals;
        for (&interval_ns, other) in &later.by_interval {
            let seen = self.by_interval.entry(interval_ns).or_insert(Seen {
                count: 0,
                listed: 0,
                lines: [0; GAPS_LISTED],
            });
            seen.count += other.count;
            for &line in &other.lines[..other.listed] {
                if seen.listed == GAPS_LISTED {
                    break;
                }
                seen.lines[seen.listed] = line;
                seen.listed += 1;
            }
        }
    }

    /// Forget every interval (keeping the memory for the next use).
    pub fn clear(&mut self) {
        self.by_interval.clear();
        self.intervals = 0;
    }

    /// The median and the gaps of the intervals noted.
    pub fn report(&self) -> GapReport {
        if self.intervals == 0 {
            return GapReport::default();
        }
        let mut values: Vec<(u64, &Seen)> = self.by_interval.iter().map(|(&v, s)| (v, s)).collect();
        values.sort_unstable_by_key(|&(v, _)| v);
        // The upper median (index n/2 of the sorted intervals), as before.
        let mid = self.intervals / 2;
        let mut below = 0;
        let mut median = 0;
        for &(v, seen) in &values {
            below += seen.count;
            if below > mid {
                median = v;
                break;
            }
        }
        let limit = median as f64 * GAP_FACTOR;
        let mut report = GapReport {
            median_period_ns: median,
            ..GapReport::default()
        };
        let mut first = Vec::new();
        for &(interval_ns, seen) in values.iter().filter(|(v, _)| *v as f64 > limit) {
            report.gaps += seen.count;
            first.extend(
                seen.lines[..seen.listed]
                    .iter()
                    .map(|&line| Gap { line, interval_ns }),
            );
        }
        first.sort_unstable_by_key(|g| g.line);
        first.truncate(GAPS_LISTED);
        report.first = first;
        report
    }
}
