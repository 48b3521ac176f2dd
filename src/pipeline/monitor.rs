//! `mimu monitor`: receives the corrected stream, measures it and checks it.
//!
//! - Latency histograms (hdrhistogram): end to end (raw publish → corrected receipt
//!   here), each stage, and the kernel time per sample; written once a second as an
//!   HdrHistogram interval log by a helper thread.
//! - Every sequence number from 0 to the end of the stream is accounted for: received,
//!   or lost (counted per gap).
//! - Correctness: the monitor also subscribes to the raw stream, holds each raw batch
//!   (zero-copy, borrowed) until its corrected twin arrives, recomputes it in f64
//!   (`kernel::reference::compensate_f64`) and records the largest difference.

use super::clock::{self, PinError};
use super::histograms::{
    HistLogError, HistSet, IntervalLogger, Percentiles, E2E, IN_COMPENSATOR, KERNEL_PS, TAGS,
    TO_COMPENSATOR, TO_MONITOR,
};
use super::service::{IpcError, Services, MAX_BORROWED};
use super::signals;
use super::summary::{MaxAbsError, MonitorSummary};
use super::WaitMode;
use crate::coeffs::Coefficients;
use crate::kernel::reference::compensate_f64;
use crate::kernel::status::{NON_FINITE_ACCEL, NON_FINITE_GYRO, SATURATED_ACCEL, SATURATED_GYRO};
use crate::kernel::Method;
use crate::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use crate::wire::{CorrectedBatch, RawBatch, BATCH_CAPACITY, FLAG_END_OF_STREAM};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Duration;
use thiserror::Error;

/// Configuration of a monitor.
#[derive(Debug, Clone)]
pub struct MonitorConfig {
    /// Instance name.
    pub instance: String,
    /// Coefficients of the f64 reference (the compensator's file).
    pub coeffs: Coefficients,
    /// Busy-poll or block on the corrected event.
    pub wait: WaitMode,
    /// Core to pin to (the log writer thread shares it).
    pub core: Option<usize>,
    /// Stop at the end of the stream.
    pub exit_on_end: bool,
    /// Compare one corrected batch in this many with the f64 reference (1: all; 0:
    /// none, and the raw stream is not subscribed).
    pub verify_every: u64,
    /// Interval log to write.
    pub hlog: Option<PathBuf>,
    /// Length of one logged interval.
    pub interval: Duration,
    /// With `exit_on_end`: when the raw end marker was seen but no corrected one, stop
    /// after this long without corrected messages (a dead compensator).
    pub end_grace: Duration,
}

impl MonitorConfig {
    /// Defaults: busy-poll on core 0 (which it shares with the sleeping publisher),
    /// exit at the end, verify every batch, 1 s intervals.
    pub fn new(instance: &str, coeffs: Coefficients) -> Self {
        Self {
            instance: instance.to_string(),
            coeffs,
            wait: WaitMode::Spin,
            core: Some(0),
            exit_on_end: true,
            verify_every: 1,
            hlog: None,
            interval: Duration::from_secs(1),
            end_grace: Duration::from_secs(2),
        }
    }
}

/// Why a monitor failed.
#[derive(Debug, Error)]
pub enum MonitorError {
    /// iceoryx2.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Pinning.
    #[error(transparent)]
    Pin(#[from] PinError),
    /// The interval log.
    #[error(transparent)]
    Log(#[from] HistLogError),
}

type RawSample = iceoryx2::sample::Sample<super::service::Ipc, RawBatch, ()>;

/// Raw batches held until their corrected twins arrive.
const HOLD: usize = MAX_BORROWED - 8;

/// Wire-unit direct coefficients, for the error bound of each output.
struct Scale {
    gyro: [[f64; 3]; 3],
    accel: [[f64; 3]; 3],
    gyro_b: [f64; 3],
    accel_b: [f64; 3],
}

impl Scale {
    fn new(coeffs: &Coefficients) -> Self {
        let m = |k: &nalgebra::Matrix3<f64>, s: f64| {
            std::array::from_fn(|r| std::array::from_fn(|c| (k[(r, c)] * s).abs()))
        };
        let b = |v: &nalgebra::Vector3<f64>, s: f64| std::array::from_fn(|r| (v[r] * s).abs());
        Self {
            gyro: m(&coeffs.direct.gyro.k, RAD_PER_DEG),
            accel: m(&coeffs.direct.accel.k, STANDARD_GRAVITY_M_S2),
            gyro_b: b(&coeffs.direct.gyro.bias, RAD_PER_DEG),
            accel_b: b(&coeffs.direct.accel.bias, STANDARD_GRAVITY_M_S2),
        }
    }
}

/// Magnitude of the sum a kernel computes for one output: `Σ |K_ij N_j| + |b_i|`
/// (relay: `|N_i|`). f32 rounding errors are proportional to it.
fn magnitude(method: Method, k: &[[f64; 3]; 3], b: &[f64; 3], n: &[f64; 3], i: usize) -> f64 {
    if method == Method::Relay {
        return n[i].abs();
    }
    k[i][0] * n[0].abs() + k[i][1] * n[1].abs() + k[i][2] * n[2].abs() + b[i]
}

/// Errors larger than this many f32 ε of the computation's magnitude are mismatches.
pub const MISMATCH_EPS: f64 = 32.0;

struct Checker {
    coeffs: Coefficients,
    scale: Scale,
    max: MaxAbsError,
    max_eps: f64,
    verified: u64,
    mismatched: u64,
}

impl Checker {
    fn check(&mut self, method: Method, raw: &RawBatch, out: &CorrectedBatch, n: usize) {
        let eps = f32::EPSILON as f64;
        for i in 0..n {
            if out.status[i] & (NON_FINITE_GYRO | NON_FINITE_ACCEL) != 0 {
                continue;
            }
            let g: [f64; 3] = std::array::from_fn(|k| raw.gyro_raw[k][i] as f64);
            let a: [f64; 3] = std::array::from_fn(|k| raw.accel_raw[k][i] as f64);
            let (rg, ra) = compensate_f64(method, &self.coeffs, g, a);
            let mut bad = false;
            for k in 0..3 {
                let eg = (out.gyro_rad_s[k][i] as f64 - rg[k]).abs();
                let ea = (out.accel_m_s2[k][i] as f64 - ra[k]).abs();
                let mg = magnitude(method, &self.scale.gyro, &self.scale.gyro_b, &g, k);
                let ma = magnitude(method, &self.scale.accel, &self.scale.accel_b, &a, k);
                let rel_g = eg / (eps * mg.max(f32::MIN_POSITIVE as f64));
                let rel_a = ea / (eps * ma.max(f32::MIN_POSITIVE as f64));
                self.max.gyro_rad_s = self.max.gyro_rad_s.max(eg);
                self.max.accel_m_s2 = self.max.accel_m_s2.max(ea);
                self.max_eps = self.max_eps.max(rel_g).max(rel_a);
                // NaN compares false: a NaN output is a mismatch too.
                bad |= !(rel_g <= MISMATCH_EPS && rel_a <= MISMATCH_EPS);
            }
            self.verified += 1;
            self.mismatched += bad as u64;
        }
    }
}

#[derive(Default)]
struct Sequence {
    stream: u64,
    expected: u64,
    started: bool,
}

/// Run until the end of the stream (with `exit_on_end`) or a stop request.
pub fn monitor(cfg: &MonitorConfig) -> Result<MonitorSummary, MonitorError> {
    if let Some(core) = cfg.core {
        clock::pin_to_core(core)?;
    }
    let _last_out = super::service::LastOut(cfg.instance.clone());
    let services = Services::open(&cfg.instance, "monitor")?;
    // Corrected first: when the publisher sees our raw subscription, both exist.
    let corrected = services.corrected_subscriber()?;
    let mut feed = RawFeed {
        sub: if cfg.verify_every > 0 {
            Some(services.raw_subscriber()?)
        } else {
            None
        },
        hold: VecDeque::with_capacity(HOLD + 1),
        end: None,
        received: 0,
    };
    let listener = match cfg.wait {
        WaitMode::Event => Some(services.corrected_listener()?),
        WaitMode::Spin | WaitMode::Yield => None,
    };
    let origin_ns = clock::now_ns();
    let mut logger = match &cfg.hlog {
        Some(path) => Some(IntervalLogger::start(
            path,
            &format!("mimu monitor, instance {}", cfg.instance),
        )?),
        None => None,
    };
    let mut interval = HistSet::new();
    let mut total = HistSet::new();
    let mut interval_start_ns = origin_ns;
    let interval_ns = cfg.interval.as_nanos().max(1) as u64;
    let mut checker = Checker {
        coeffs: cfg.coeffs.clone(),
        scale: Scale::new(&cfg.coeffs),
        max: MaxAbsError::default(),
        max_eps: 0.0,
        verified: 0,
        mismatched: 0,
    };
    let mut s = MonitorSummary {
        wait: cfg.wait.as_str().to_string(),
        core: cfg.core,
        hlog: cfg.hlog.clone(),
        ..Default::default()
    };
    let mut seq = Sequence::default();
    let mut batch_index: u64 = 0;
    let mut last_activity_ns = origin_ns;

    let mut drain = signals::Drain::default();
    'outer: while drain.keep_going() {
        let mut busy = false;
        while let Ok(Some(c)) = corrected.receive() {
            let now = clock::now_ns();
            busy = true;
            last_activity_ns = now;
            let b = c.payload();
            let h = b.header;
            if h.stream_id != seq.stream {
                if seq.started {
                    s.stream_restarts += 1;
                }
                seq = Sequence {
                    stream: h.stream_id,
                    expected: 0,
                    started: true,
                };
                s.end_of_stream_seen = false;
            }
            if h.flags & FLAG_END_OF_STREAM != 0 {
                if !s.end_of_stream_seen {
                    s.end_of_stream_seen = true;
                    s.stream_samples = Some(h.first_seq);
                    account(&mut s, &mut seq, h.first_seq, 0);
                }
                if cfg.exit_on_end || signals::stop_requested() {
                    break 'outer;
                }
                continue;
            }
            let n = (h.count as usize).min(BATCH_CAPACITY);
            account(&mut s, &mut seq, h.first_seq, n as u64);
            s.samples_received += n as u64;
            s.messages_received += 1;
            s.timer_overhead_ns = h.timer_overhead_ns;
            let method = Method::from_code(h.method);
            if s.method.is_none() {
                s.method = method.map(|m| m.as_str().to_string());
            }
            let nn = n as u64;
            for set in [&mut interval, &mut total] {
                set.record(E2E, now.saturating_sub(h.raw_publish_ns), nn);
                set.record(
                    TO_COMPENSATOR,
                    h.receive_ns.saturating_sub(h.raw_publish_ns),
                    nn,
                );
                set.record(IN_COMPENSATOR, h.done_ns.saturating_sub(h.receive_ns), nn);
                set.record(TO_MONITOR, now.saturating_sub(h.done_ns), nn);
                if n > 0 {
                    set.record(KERNEL_PS, h.compute_ns * 1000 / nn, 1);
                }
            }
            // Almost every batch is clean: one OR over the bytes (vectorised), and the
            // per-bit counts only when something is set.
            let status = &b.status[..n];
            if status.iter().fold(0u8, |acc, &x| acc | x) != 0 {
                for &st in status {
                    s.status.saturated_gyro += (st & SATURATED_GYRO != 0) as u64;
                    s.status.saturated_accel += (st & SATURATED_ACCEL != 0) as u64;
                    s.status.non_finite_gyro += (st & NON_FINITE_GYRO != 0) as u64;
                    s.status.non_finite_accel += (st & NON_FINITE_ACCEL != 0) as u64;
                }
            }
            if feed.enabled() {
                let wanted = batch_index.is_multiple_of(cfg.verify_every);
                match (feed.twin(&h), method) {
                    (Some(r), Some(m)) if wanted => checker.check(m, r.payload(), b, n),
                    (Some(_), Some(_)) => {}
                    _ => s.unverified_samples += nn,
                }
            }
            batch_index += 1;
        }
        let now = clock::now_ns();
        if now.saturating_sub(last_activity_ns) > IDLE_DRAIN_NS {
            // No corrected stream: keep the raw queue moving and watch for its end.
            busy |= feed.drain();
        }
        if now.saturating_sub(interval_start_ns) >= interval_ns {
            if let Some(l) = logger.as_mut() {
                let start = Duration::from_nanos(interval_start_ns - origin_ns);
                let length = Duration::from_nanos(now - interval_start_ns);
                if l.rotate(&mut interval, start, length) {
                    interval_start_ns = now;
                }
            } else {
                interval.reset();
                interval_start_ns = now;
            }
        }
        if cfg.exit_on_end && !s.end_of_stream_seen {
            if let Some((stream, total_samples)) = feed.end {
                let grace = cfg.end_grace.as_nanos() as u64;
                if now.saturating_sub(last_activity_ns) > grace {
                    // The compensator never forwarded the end: account from the raw one.
                    if stream != seq.stream {
                        seq = Sequence {
                            stream,
                            expected: 0,
                            started: true,
                        };
                    }
                    s.stream_samples = Some(total_samples);
                    account(&mut s, &mut seq, total_samples, 0);
                    break;
                }
            }
        }
        if !busy {
            match &listener {
                Some(l) => {
                    let _ = l.timed_wait(|_| {}, Duration::from_millis(100));
                }
                None if cfg.wait == WaitMode::Yield => clock::yield_now(),
                None => std::hint::spin_loop(),
            }
        }
    }
    if !s.end_of_stream_seen {
        // Stopped before the corrected end marker came: account from the raw one.
        if let Some((stream, total_samples)) = feed.end {
            if stream == seq.stream {
                s.stream_samples = Some(total_samples);
                account(&mut s, &mut seq, total_samples, 0);
            }
        }
    }
    s.raw_samples_received = feed.received;
    drop(feed);
    s.stopped_by_signal = signals::stop_requested();
    s.verified_samples = checker.verified;
    s.mismatched_samples = checker.mismatched;
    s.max_abs_error_vs_reference = checker.max;
    s.max_error_f32_eps = checker.max_eps;
    for (h, tag) in total.h.iter().zip(TAGS) {
        s.histograms.insert(tag.to_string(), Percentiles::of(h));
    }
    if let Some(l) = logger {
        let now = clock::now_ns();
        l.finish(
            interval,
            Duration::from_nanos(interval_start_ns - origin_ns),
            Duration::from_nanos(now - interval_start_ns),
        )?;
    }
    Ok(s)
}

/// Without corrected messages for this long (a stopped compensator, not a stall of a
/// busy machine), the raw queue is drained anyway, to see its end marker; raw batches
/// drained then may have to go before their twins arrive.
const IDLE_DRAIN_NS: u64 = 500_000_000;

/// The raw stream as the monitor reads it: lazily, as far as the next corrected
/// batch needs, so a backlog never pushes raw batches out before their twins come.
struct RawFeed {
    sub: Option<super::service::RawSubscriber>,
    hold: VecDeque<RawSample>,
    /// (stream id, samples) of the raw end marker, once seen.
    end: Option<(u64, u64)>,
    received: u64,
}

impl RawFeed {
    fn enabled(&self) -> bool {
        self.sub.is_some()
    }

    /// Receive one raw message; false when none is waiting.
    fn pull(&mut self) -> bool {
        let Some(sub) = &self.sub else {
            return false;
        };
        let Ok(Some(r)) = sub.receive() else {
            return false;
        };
        let h = r.payload().header;
        if h.flags & FLAG_END_OF_STREAM != 0 {
            self.end = Some((h.stream_id, h.first_seq));
            return true;
        }
        self.received += h.count as u64;
        if self.hold.len() >= HOLD {
            self.hold.pop_front();
        }
        self.hold.push_back(r);
        true
    }

    /// Receive everything waiting; whether anything was.
    fn drain(&mut self) -> bool {
        let mut any = false;
        while self.pull() {
            any = true;
        }
        any
    }

    /// The raw batch of corrected header `h`, if it arrived: older raw batches are
    /// released, newer ones kept for the next corrected batches.
    fn twin(&mut self, h: &crate::wire::CorrectedHeader) -> Option<&RawSample> {
        loop {
            while let Some(front) = self.hold.front() {
                let fh = front.payload().header;
                if fh.stream_id != h.stream_id || fh.first_seq < h.first_seq {
                    self.hold.pop_front();
                } else {
                    break;
                }
            }
            if !self.hold.is_empty() || !self.pull() {
                break;
            }
        }
        self.hold.front().filter(|f| {
            let fh = f.payload().header;
            fh.first_seq == h.first_seq && fh.count == h.count
        })
    }
}

/// Account for a message starting at `first` with `n` samples (an end marker has
/// `n` 0 and `first` = the stream's total).
fn account(s: &mut MonitorSummary, seq: &mut Sequence, first: u64, n: u64) {
    if first > seq.expected {
        let gap = first - seq.expected;
        s.gaps += 1;
        s.samples_lost += gap;
        s.largest_gap = s.largest_gap.max(gap);
    } else if first < seq.expected && n > 0 {
        s.out_of_order_messages += 1;
    }
    seq.expected = seq.expected.max(first + n);
}
