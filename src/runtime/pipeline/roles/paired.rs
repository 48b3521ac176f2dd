//! Paired kernel timing in the compensator: after the served batch has been sent,
//! every method ([`Method::ALL`], the served one again) runs on the same raw batch
//! into scratch buffers, each timed with the TSC, the order rotated by one from
//! batch to batch (each method is first once in every five batches). Every message
//! so gives one time per method on the same data: their ratios are free of the
//! drift between chains and of where the shared memory happens to lie, which the
//! served kernel's own time is not (it reads a batch another core has just written,
//! into a loaned batch the monitor last read).
//!
//! Both the raw batch and the scratch are in this core's cache by then (the served
//! kernel read the one, the previous message's methods wrote the other): the times
//! are the methods' arithmetic and L1 traffic. The work follows the send, so the
//! served message's latency does not include it; it delays the next message only
//! when that arrives before the shadow work ends.
//!
//! [`GapProbe`] measures the machine's share of a busy-polling role's core (the
//! compensator's, and the monitor's, which is the publisher's too in the default
//! placement): gaps in the role's busy-poll loop while idle (nothing received), i.e.
//! time the core ran something else.

use crate::coeffs::Coefficients;
use crate::kernel::{AlignedVec, Kernel, Method, TriadsIn, TriadsOut};
use crate::model::ModelError;
use crate::pipeline::clock::{self, IntervalTimer};
use crate::wire::{RawBatch, BATCH_CAPACITY, FLAG_TEMPERATURE};
use serde::{Deserialize, Serialize};

/// Messages whose paired times are kept (about a minute at 1000 messages/s);
/// later messages are counted in [`PairedTimes::untimed_messages`].
pub const MAX_PAIRED_MESSAGES: usize = 1 << 16;

/// The paired kernel times of a compensator's messages.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PairedTimes {
    /// Method names, in the order of `ns`.
    pub methods: Vec<String>,
    /// `ns[m][i]`: kernel time of method `m` on message `i`, ns (timer overhead
    /// subtracted).
    pub ns: Vec<Vec<u32>>,
    /// Samples timed per method (the sum of the messages' counts).
    pub samples: u64,
    /// Messages compensated beyond [`MAX_PAIRED_MESSAGES`], not timed.
    pub untimed_messages: u64,
}

/// Runs and times every method on each batch after the served one was sent.
pub struct PairedTimer {
    kernels: Vec<Kernel<f32>>,
    out: [AlignedVec<f32>; 6],
    timer: IntervalTimer,
    turn: usize,
    times: PairedTimes,
}

impl PairedTimer {
    /// Every method's kernel for `coeffs`.
    pub fn new(coeffs: &Coefficients) -> Result<Self, ModelError> {
        let kernels = Method::ALL
            .iter()
            .map(|&m| Kernel::new(m, coeffs))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            times: PairedTimes {
                methods: Method::ALL.iter().map(|m| m.as_str().to_string()).collect(),
                ns: vec![Vec::with_capacity(4096); kernels.len()],
                ..Default::default()
            },
            kernels,
            out: std::array::from_fn(|_| AlignedVec::new(BATCH_CAPACITY)),
            timer: IntervalTimer::calibrate(),
            turn: 0,
        })
    }

    /// Run and time every method on the first `n` samples of `rb`, in this batch's
    /// rotation.
    pub fn time(&mut self, rb: &RawBatch, n: usize) {
        if self.times.ns[0].len() >= MAX_PAIRED_MESSAGES {
            self.times.untimed_messages += 1;
            return;
        }
        let n = n.min(BATCH_CAPACITY);
        let input = TriadsIn {
            gyro: std::array::from_fn(|k| &rb.gyro_raw[k][..n]),
            accel: std::array::from_fn(|k| &rb.accel_raw[k][..n]),
            temp_c: match rb.header.flags & FLAG_TEMPERATURE != 0 {
                true => &rb.temp_c[..n],
                false => &[],
            },
        };
        let [o0, o1, o2, o3, o4, o5] = &mut self.out;
        let mut output = TriadsOut {
            gyro: [&mut o0[..n], &mut o1[..n], &mut o2[..n]],
            accel: [&mut o3[..n], &mut o4[..n], &mut o5[..n]],
        };
        let count = self.kernels.len();
        for j in 0..count {
            let m = (self.turn + j) % count;
            let t0 = self.timer.ticks();
            self.kernels[m].run(&input, &mut output);
            let t1 = self.timer.ticks();
            let ns = self.timer.elapsed_ns(t0, t1).min(u32::MAX as u64) as u32;
            self.times.ns[m].push(ns);
        }
        self.turn = (self.turn + 1) % count;
        self.times.samples += n as u64;
    }

    /// What was timed.
    pub fn times(&self) -> &PairedTimes {
        &self.times
    }
}

/// Gaps longer than this in a role's idle loop are the machine's, ns: one
/// pass of the loop (a receive that finds nothing) takes well under a µs, a liveness
/// look at the publisher a few µs.
pub const GAP_THRESHOLD_NS: u64 = 50_000;

/// A role's core's scheduling gaps while it waits for a batch.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GapCounts {
    /// Gaps over [`GAP_THRESHOLD_NS`].
    pub gaps: u64,
    /// Their total length, ns.
    pub gap_ns: u64,
    /// The longest, ns.
    pub max_gap_ns: u64,
    /// Idle time observed (the sum of the intervals between idle passes), ns.
    pub observed_ns: u64,
}

impl GapCounts {
    /// The share of the observed idle time lost to gaps (`None`: nothing observed).
    pub fn share(&self) -> Option<f64> {
        (self.observed_ns > 0).then(|| self.gap_ns as f64 / self.observed_ns as f64)
    }
}

/// Records the gaps between consecutive idle passes of a busy-poll loop.
#[derive(Debug, Default)]
pub struct GapProbe {
    last_idle_ns: Option<u64>,
    counts: GapCounts,
}

impl GapProbe {
    /// An idle pass of the loop (nothing received).
    #[inline]
    pub fn idle(&mut self) {
        let now = clock::now_ns();
        if let Some(last) = self.last_idle_ns {
            let gap = now.saturating_sub(last);
            self.counts.observed_ns += gap;
            if gap > GAP_THRESHOLD_NS {
                self.counts.gaps += 1;
                self.counts.gap_ns += gap;
                self.counts.max_gap_ns = self.counts.max_gap_ns.max(gap);
            }
        }
        self.last_idle_ns = Some(now);
    }

    /// An idle pass that counts only while `counting` (a busy-polling role with a
    /// stream open: start-up and shutdown are not the stream's); otherwise the next
    /// counted pass starts afresh.
    #[inline]
    pub fn idle_if(&mut self, counting: bool) {
        match counting {
            true => self.idle(),
            false => self.busy(),
        }
    }

    /// The loop did work (a batch): the time until the next idle pass is not a gap.
    #[inline]
    pub fn busy(&mut self) {
        self.last_idle_ns = None;
    }

    /// What was recorded.
    pub fn counts(&self) -> &GapCounts {
        &self.counts
    }
}
