//! The compensator's load as the monitor sees it in the corrected headers: how much
//! of the streaming time the compensator spent on batches, and how much of that in
//! the kernel. Every corrected header carries `receive_ns`, `done_ns` and
//! `compute_ns`, so the monitor needs nothing from the compensator's own report.

use crate::wire::CorrectedHeader;
use serde::{Deserialize, Serialize};

/// Sums over the in-order corrected batches the monitor received.
///
/// - busy time: Σ (`done_ns` − `receive_ns`), from the compensator's receipt of a raw
///   batch to the moment it hands the corrected twin to iceoryx2 (stream check,
///   kernel, status and stamping; the `send` itself and the polling between batches
///   excluded);
/// - kernel time: Σ `compute_ns`, the kernel call alone;
/// - streaming time: from the first batch's `receive_ns` to the last batch's
///   `done_ns` (one `CLOCK_MONOTONIC` on the machine for both processes).
///
/// One compensator thread handles one batch after the other, so busy time ≤
/// streaming time and the busy fraction is in (0, 1] (1 for a single batch).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompensatorLoad {
    /// Batches summed.
    pub batches: u64,
    /// Σ (`done_ns` − `receive_ns`), ns.
    pub busy_ns: u64,
    /// Σ `compute_ns`, ns.
    pub kernel_ns: u64,
    /// `receive_ns` of the first batch summed, `CLOCK_MONOTONIC` ns (0: none).
    pub first_receive_ns: u64,
    /// `done_ns` of the last batch summed, `CLOCK_MONOTONIC` ns.
    pub last_done_ns: u64,
}

impl CompensatorLoad {
    /// Add one in-order corrected batch.
    #[inline]
    pub fn note(&mut self, h: &CorrectedHeader) {
        if self.batches == 0 {
            self.first_receive_ns = h.receive_ns;
        }
        self.batches += 1;
        self.busy_ns += h.done_ns.saturating_sub(h.receive_ns);
        self.kernel_ns += h.compute_ns;
        self.last_done_ns = self.last_done_ns.max(h.done_ns);
    }

    /// Streaming time: first receipt to last send, ns.
    pub fn span_ns(&self) -> u64 {
        self.last_done_ns.saturating_sub(self.first_receive_ns)
    }

    /// Busy time ÷ streaming time (`None` before any batch or over an empty span).
    pub fn busy_fraction(&self) -> Option<f64> {
        self.fraction(self.busy_ns)
    }

    /// Kernel time ÷ streaming time.
    pub fn kernel_fraction(&self) -> Option<f64> {
        self.fraction(self.kernel_ns)
    }

    fn fraction(&self, part_ns: u64) -> Option<f64> {
        let span = self.span_ns();
        (self.batches > 0 && span > 0).then(|| (part_ns as f64 / span as f64).min(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(receive_ns: u64, done_ns: u64, compute_ns: u64) -> CorrectedHeader {
        CorrectedHeader {
            receive_ns,
            done_ns,
            compute_ns,
            ..Default::default()
        }
    }

    #[test]
    fn busy_and_kernel_fractions_are_sums_over_the_streaming_span() {
        let mut load = CompensatorLoad::default();
        assert_eq!(load.busy_fraction(), None);
        // Three batches at 1000, 2000, 3000 ns, each 100 ns busy of which 40 kernel.
        for t in [1_000u64, 2_000, 3_000] {
            load.note(&header(t, t + 100, 40));
        }
        assert_eq!(load.span_ns(), 2_100);
        assert_eq!(load.busy_ns, 300);
        assert_eq!(load.kernel_ns, 120);
        assert!((load.busy_fraction().unwrap() - 300.0 / 2_100.0).abs() < 1e-12);
        assert!((load.kernel_fraction().unwrap() - 120.0 / 2_100.0).abs() < 1e-12);
    }

    #[test]
    fn one_batch_is_all_busy() {
        let mut load = CompensatorLoad::default();
        load.note(&header(5_000, 5_250, 200));
        assert_eq!(load.busy_fraction(), Some(1.0));
    }
}
