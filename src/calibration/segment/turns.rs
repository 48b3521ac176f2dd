//! Whole table turns: a rate point averaged over `n` full revolutions.
//!
//! While the table turns at Ω about the up axis, the horizontal Earth rate
//! (`Ω_E cos φ`, 0.0104 °/s at 45°) turns once per revolution in the body frame, so its
//! mean over a window is zero only when the window is a whole number of periods
//! `360 / |Ω|` s long. The window is the largest whole number of periods that fits the
//! point's range, centred in it (the ends, nearest the table's accelerations, are
//! what is left out). The period comes from the point's reference rate and the window
//! from the samples' `t_ns`; with samples at `dt` the window is whole to within one
//! sample, a residual of at most `Ω_E cos φ · dt / T`.

/// The whole-turns window of a rate point of reference rate `rate_deg_s` (its norm)
/// within the half-open `range_ns`: the window (half-open) and the number of turns,
/// or `None` when the range is shorter than one turn (or the rate is 0).
pub fn whole_turns(range_ns: (u64, u64), rate_deg_s: f64) -> Option<((u64, u64), u64)> {
    let rate = rate_deg_s.abs();
    if !(rate.is_finite() && rate > 0.0) {
        return None;
    }
    let period_ns = 360.0 / rate * 1e9;
    let span = range_ns.1.saturating_sub(range_ns.0);
    // A nanosecond's rounding short of whole turns still counts (a window written out
    // and read back keeps its turns).
    let turns = ((span as f64 + 1.0) / period_ns).floor();
    if turns < 1.0 {
        return None;
    }
    let len = ((turns * period_ns).round() as u64).min(span);
    let start = range_ns.0 + (span - len) / 2;
    Some(((start, start + len), turns as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_is_whole_turns_centred_in_the_range() {
        // 60 °/s: 6 s a turn; a 20 s range holds 3 turns, 1 s left on each side.
        let ((a, b), n) = whole_turns((10_000_000_000, 30_000_000_000), -60.0).unwrap();
        assert_eq!(n, 3);
        assert_eq!((a, b), (11_000_000_000, 29_000_000_000));
        assert_eq!(whole_turns((0, 5_000_000_000), 60.0), None);
        assert_eq!(whole_turns((0, 5_000_000_000), 0.0), None);
    }
}
