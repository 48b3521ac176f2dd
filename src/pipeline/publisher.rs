//! `mimu publish`: streams raw batches into `mimu/<instance>/raw`.
//!
//! The samples come from a [`SampleTable`] prepared before streaming, so the loop only
//! copies into the loaned shared-memory batch. Paced streams wait for the absolute
//! deadline of each batch (the sampling time of its last sample) by sleeping
//! (`clock_nanosleep`, `CLOCK_MONOTONIC`) or spinning ([`Pacing`]); the publish time
//! is taken right before `send`. A subscriber whose queue is full does not get the
//! message and the publisher counts it: it never blocks.

use super::clock::{self, PinError};
use super::service::{IpcError, Services};
use super::signals;
use super::source::{SampleTable, SourceError};
use super::summary::PublisherSummary;
use super::Pacing;
use crate::wire::{RawBatch, RawHeader, BATCH_CAPACITY, FLAG_END_OF_STREAM};
use std::path::PathBuf;
use std::ptr::addr_of_mut;
use std::time::Duration;
use thiserror::Error;

/// Where the raw samples come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// The simulated unit on the projectile trajectory, from a seed.
    Simulated {
        /// RNG seed of the sensor noise.
        seed: u64,
    },
    /// The raw columns of a turntable record (contracts.md §1), played once in file
    /// order unless a sample count asks for more (then it loops).
    Replay(PathBuf),
    /// As `Replay`, but NaN and ±inf values are streamed instead of refused (to
    /// inject faults).
    ReplayLenient(PathBuf),
}

/// Configuration of a publisher.
#[derive(Debug, Clone, PartialEq)]
pub struct PublisherConfig {
    /// Instance name (services `mimu/<instance>/…`).
    pub instance: String,
    /// Sample source.
    pub source: Source,
    /// Samples per second; 0 publishes as fast as possible.
    pub rate_hz: f64,
    /// Samples per message, 1 ..= [`BATCH_CAPACITY`].
    pub batch: usize,
    /// Stop after this many samples.
    pub samples: Option<u64>,
    /// Stop after this long (whichever limit comes first; neither: until Ctrl-C, or the
    /// end of a replayed record).
    pub duration: Option<Duration>,
    /// Wait until the raw service has this many subscribers before streaming.
    pub wait_subscribers: usize,
    /// Give up waiting for subscribers after this long (`None`: wait forever).
    pub wait_timeout: Option<Duration>,
    /// Core to pin to.
    pub core: Option<usize>,
    /// How to keep the rate.
    pub pacing: Pacing,
    /// Nice value to run at (`None`: leave it). A sleeping publisher with a lower nice
    /// value preempts the monitor it shares a core with as soon as its deadline comes.
    pub nice: Option<i32>,
}

impl PublisherConfig {
    /// The defaults: simulated source seed 1, 10 kHz, batch 1, 10 s, waiting for two
    /// subscribers (compensator and monitor), pinned to core 0.
    pub fn new(instance: &str) -> Self {
        Self {
            instance: instance.to_string(),
            source: Source::Simulated { seed: 1 },
            rate_hz: 10_000.0,
            batch: 1,
            samples: None,
            duration: Some(Duration::from_secs(10)),
            wait_subscribers: 2,
            wait_timeout: None,
            core: Some(0),
            pacing: Pacing::Auto,
            nice: Some(DEFAULT_NICE),
        }
    }
}

/// Why a publisher failed.
#[derive(Debug, Error)]
pub enum PublishError {
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The replayed record could not be read.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// iceoryx2.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Pinning.
    #[error(transparent)]
    Pin(#[from] PinError),
    /// The subscribers did not come.
    #[error("waited {waited_s:.1} s for {wanted} subscribers on the raw service, {found} came")]
    NoSubscribers {
        /// Subscribers wanted.
        wanted: usize,
        /// Subscribers present at the timeout.
        found: usize,
        /// Seconds waited.
        waited_s: f64,
    },
}

/// The publisher's default nice value: on time at 10 kHz next to a spinning monitor
/// (late batches here: ~1 000 of 30 000 at nice 0, ~300 at −10).
pub const DEFAULT_NICE: i32 = -10;

/// How long a publisher waits after its end marker for the subscribers to leave.
pub const LINGER: Duration = Duration::from_secs(2);

/// Largest simulated table: 2^18 samples (6 MiB); longer streams loop over it.
pub const MAX_TABLE: usize = 1 << 18;

/// Check a configuration without touching shared memory.
pub fn validate(cfg: &PublisherConfig) -> Result<(), PublishError> {
    crate::wire::validate_instance(&cfg.instance)
        .map_err(|e| PublishError::Config(e.to_string()))?;
    if cfg.batch == 0 || cfg.batch > BATCH_CAPACITY {
        return Err(PublishError::Config(format!(
            "batch must be 1 ..= {BATCH_CAPACITY}, got {}",
            cfg.batch
        )));
    }
    if !cfg.rate_hz.is_finite() || cfg.rate_hz < 0.0 {
        return Err(PublishError::Config(format!(
            "rate must be a finite number of Hz ≥ 0 (0: unpaced), got {}",
            cfg.rate_hz
        )));
    }
    if cfg.rate_hz > 0.0 && cfg.rate_hz < 1.0 {
        return Err(PublishError::Config(format!(
            "rate below 1 Hz: {}",
            cfg.rate_hz
        )));
    }
    Ok(())
}

fn build_table(cfg: &PublisherConfig) -> Result<(SampleTable, u64), PublishError> {
    match &cfg.source {
        Source::Simulated { seed } => {
            let by_time = cfg
                .duration
                .filter(|_| cfg.rate_hz > 0.0)
                .map(|d| (d.as_secs_f64() * cfg.rate_hz).ceil() as u64);
            let total = match (cfg.samples, by_time) {
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) => a,
                (None, Some(b)) => b,
                (None, None) => u64::MAX,
            };
            let len = total.clamp(BATCH_CAPACITY as u64, MAX_TABLE as u64) as usize;
            Ok((SampleTable::simulated(len, cfg.rate_hz, *seed), u64::MAX))
        }
        Source::Replay(path) | Source::ReplayLenient(path) => {
            let table = if matches!(cfg.source, Source::Replay(_)) {
                SampleTable::from_record(path)?
            } else {
                SampleTable::from_record_lenient(path)?
            };
            let once = table.len() as u64;
            Ok((
                table,
                if cfg.samples.is_some() {
                    u64::MAX
                } else {
                    once
                },
            ))
        }
    }
}

/// Stream until a limit, the end of a replay, or a stop request; then send the
/// end-of-stream marker and return what was done.
pub fn publish(cfg: &PublisherConfig) -> Result<PublisherSummary, PublishError> {
    validate(cfg)?;
    if let Some(core) = cfg.core {
        clock::pin_to_core(core)?;
    }
    clock::tighten_timer_slack();
    let nice = cfg.nice.map(clock::set_nice);
    let (table, table_limit) = build_table(cfg)?;
    let _last_out = super::service::LastOut(cfg.instance.clone());
    let services = Services::open(&cfg.instance, "publish")?;
    let publisher = services.raw_publisher()?;
    let notifier = services.raw_notifier()?;

    let wait_start = std::time::Instant::now();
    while services.raw_subscribers() < cfg.wait_subscribers && !signals::stop_requested() {
        if let Some(t) = cfg.wait_timeout {
            if wait_start.elapsed() > t {
                return Err(PublishError::NoSubscribers {
                    wanted: cfg.wait_subscribers,
                    found: services.raw_subscribers(),
                    waited_s: wait_start.elapsed().as_secs_f64(),
                });
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    let stream_id = stream_id();
    let pacing_mode = if cfg.rate_hz > 0.0 {
        cfg.pacing.resolved(cfg.rate_hz, cfg.batch)
    } else {
        Pacing::Spin
    };
    let pacing = if cfg.rate_hz > 0.0 {
        pacing_mode.as_str()
    } else {
        "unpaced"
    };
    let limit = cfg.samples.unwrap_or(u64::MAX).min(table_limit);
    let ns_per_sample = if cfg.rate_hz > 0.0 {
        1e9 / cfg.rate_hz
    } else {
        0.0
    };
    let mut summary = PublisherSummary {
        stream_id,
        rate_hz: cfg.rate_hz,
        batch: cfg.batch,
        pacing: pacing.to_string(),
        core: cfg.core,
        nice,
        ..Default::default()
    };

    // Lead time so that the first deadline is not already late.
    let start_ns = clock::now_ns() + 1_000_000;
    let end_ns = cfg
        .duration
        .map(|d| start_ns.saturating_add(d.as_nanos() as u64))
        .unwrap_or(u64::MAX);
    let clock_of_samples = SampleClock::new(start_ns, cfg.rate_hz.max(1.0));
    let mut catch_up = CatchUp::default();
    let mut seq: u64 = 0;
    let len = table.len() as u64;
    let timer = clock::DeadlineTimer::new()
        .map_err(|e| PublishError::Config(format!("cannot create a timer (timerfd): {e}")))?;
    let mut armed: Option<u64> = None;
    while seq < limit && !signals::stop_requested() {
        let n = (cfg.batch as u64).min(limit - seq) as usize;
        let deadline = if cfg.rate_hz > 0.0 {
            clock_of_samples.at(seq + n as u64 - 1)
        } else {
            0
        };
        // The duration bounds the wall time too: a publisher behind its schedule
        // stops at the end instead of publishing the rest late.
        let now = clock::now_ns();
        if deadline >= end_ns || now >= end_ns {
            break;
        }
        // Whether this message waited for its deadline (not sent back to back).
        let waited = cfg.rate_hz > 0.0 && now < deadline;
        if cfg.rate_hz > 0.0 {
            match pacing_mode {
                Pacing::Spin => clock::spin_until_ns(deadline),
                Pacing::Sleep => {
                    if armed != Some(deadline) {
                        timer.arm(deadline);
                    }
                    timer.wait();
                    if clock::now_ns() < deadline {
                        clock::sleep_until_ns(deadline); // a signal woke us early
                    }
                    // Arm the next deadline now, so that after this batch's send the
                    // publisher only blocks (see `DeadlineTimer`).
                    let next = seq + n as u64;
                    let next_n = (cfg.batch as u64).min(limit.saturating_sub(next)).max(1);
                    let next_deadline = clock_of_samples.at(next + next_n - 1);
                    timer.arm(next_deadline);
                    armed = Some(next_deadline);
                }
                Pacing::Burst => {
                    if deadline > now {
                        timer.arm(deadline.max(now + super::BURST_PERIOD_NS));
                        armed = None;
                        timer.wait();
                    }
                }
                _ => clock::yield_until_ns(deadline),
            }
            if signals::stop_requested() {
                break;
            }
        }
        let Ok(mut sample) = publisher.loan_uninit() else {
            summary.send_failures += 1;
            continue;
        };
        let fill_ns = clock::now_ns();
        let b: *mut RawBatch = sample.payload_mut().as_mut_ptr();
        // SAFETY: `b` points to a loaned, exclusively owned RawBatch in the shared
        // segment. Writes go through raw pointers to the first `n` elements only.
        // `assume_init` below is sound because every field is an integer or float
        // array (valid for any bit pattern) and the segment's bytes are initialised:
        // the OS zero-fills the shared memory and it is only ever written with such
        // values.
        unsafe {
            let times = std::slice::from_raw_parts_mut(addr_of_mut!((*b).sample_ns) as *mut u64, n);
            if cfg.rate_hz > 0.0 {
                clock_of_samples.fill(seq, times);
            } else {
                times.fill(fill_ns);
            }
            let first = (seq % len) as usize;
            let head = n.min(table.len() - first);
            for k in 0..3 {
                let g = addr_of_mut!((*b).gyro_raw[k]) as *mut f32;
                let a = addr_of_mut!((*b).accel_raw[k]) as *mut f32;
                std::ptr::copy_nonoverlapping(table.gyro[k][first..].as_ptr(), g, head);
                std::ptr::copy_nonoverlapping(table.accel[k][first..].as_ptr(), a, head);
                let mut done = head;
                while done < n {
                    let m = (n - done).min(table.len());
                    std::ptr::copy_nonoverlapping(table.gyro[k].as_ptr(), g.add(done), m);
                    std::ptr::copy_nonoverlapping(table.accel[k].as_ptr(), a.add(done), m);
                    done += m;
                }
            }
            addr_of_mut!((*b).header).write(RawHeader {
                first_seq: seq,
                publish_ns: 0,
                count: n as u32,
                flags: 0,
                stream_id,
                rate_hz: cfg.rate_hz,
                reserved: [0; 3],
            });
        }
        // SAFETY: see above.
        let mut sample = unsafe { sample.assume_init() };
        let subscribers = services.raw_subscribers();
        let publish_ns = clock::now_ns();
        sample.payload_mut().header.publish_ns = publish_ns;
        match sample.send() {
            Ok(delivered) => {
                summary.undelivered_messages += subscribers.saturating_sub(delivered) as u64;
                summary.samples_published += n as u64;
                summary.messages_published += 1;
                if summary.first_publish_ns == 0 {
                    summary.first_publish_ns = publish_ns;
                }
                summary.last_publish_ns = publish_ns;
            }
            Err(_) => summary.send_failures += 1,
        }
        let _ = notifier.notify();
        if cfg.rate_hz > 0.0 {
            let late = publish_ns.saturating_sub(deadline);
            summary.max_late_ns = summary.max_late_ns.max(late);
            let behind = late as f64 > ns_per_sample * cfg.batch as f64;
            if behind {
                summary.late_batches += 1;
            }
            if catch_up.after_send(behind && !waited) {
                summary.catch_up_pauses += 1;
                clock::sleep_until_ns(clock::now_ns() + CATCH_UP_PAUSE_NS);
            }
        }
        seq += n as u64;
    }
    summary.stopped_by_signal = signals::stop_requested();
    summary.end_of_stream_delivered = send_end_of_stream(&services, &publisher, stream_id, seq);
    let _ = notifier.notify();
    // Queued samples live in this publisher's memory: stay until the subscribers are
    // done with them (they leave after the end marker), at most `LINGER`.
    let linger_end = clock::now_ns() + LINGER.as_nanos() as u64;
    while services.raw_subscribers() > 0 && clock::now_ns() < linger_end {
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(summary)
}

/// Messages a publisher behind schedule sends back to back before it pauses.
pub const CATCH_UP_BURST: u32 = 64;

/// The pause, ns: time for the monitor on the same core to drain what was sent.
pub const CATCH_UP_PAUSE_NS: u64 = 100_000;

/// Paces the catch-up after a stall. A paced publisher that was held up (by the VM, by
/// a signal) finds many batches due at once; sent back to back at its higher priority,
/// they would fill the queues of the monitor that shares its core before the monitor
/// runs again (a 111 ms stall at 10 kHz, batch 1, is 1 110 messages against queues of
/// 1 024). So after every [`CATCH_UP_BURST`] messages sent behind schedule it pauses
/// for [`CATCH_UP_PAUSE_NS`]: still many times the nominal message rate, so the
/// backlog clears, and every message is delivered.
#[derive(Debug, Default)]
pub struct CatchUp {
    streak: u32,
}

impl CatchUp {
    /// Note a sent message (`behind`: sent back to back, later than one batch period
    /// after its deadline); whether to pause now.
    pub fn after_send(&mut self, behind: bool) -> bool {
        if !behind {
            self.streak = 0;
            return false;
        }
        self.streak += 1;
        if self.streak >= CATCH_UP_BURST {
            self.streak = 0;
            return true;
        }
        false
    }
}

/// The sampling time of every sample of a paced stream: sample `k` is due at
/// `start + k · period`, in 32.32 fixed point so that a whole batch is filled with
/// integer multiplies and adds (a float-to-integer conversion per sample cost as much
/// as copying the sample).
#[derive(Debug, Clone, Copy)]
pub struct SampleClock {
    start_ns: u64,
    /// Period, ns × 2³².
    period_fp: u64,
}

impl SampleClock {
    /// Samples at `rate_hz` (≥ 1, as [`validate`] checks) from `start_ns`.
    pub fn new(start_ns: u64, rate_hz: f64) -> Self {
        let period_fp = (1e9 / rate_hz * 4_294_967_296.0).round() as u64;
        Self {
            start_ns,
            period_fp,
        }
    }

    /// Sampling time of sample `k`, ns.
    pub fn at(&self, k: u64) -> u64 {
        self.start_ns + ((k as u128 * self.period_fp as u128) >> 32) as u64
    }

    /// `out[i] = self.at(k0 + i)`: the integer part of the period times `i` plus the
    /// carry of the fractional parts.
    pub fn fill(&self, k0: u64, out: &mut [u64]) {
        let first = k0 as u128 * self.period_fp as u128;
        let base = self.start_ns + (first >> 32) as u64;
        let frac0 = (first as u64) & 0xffff_ffff;
        // A period of at most 1 s (rate ≥ 1 Hz) and its fraction are 32-bit numbers,
        // as is a batch index: the products vectorise as 32×32→64-bit multiplies.
        let step_int = (self.period_fp >> 32) as u32 as u64;
        let step_frac = (self.period_fp & 0xffff_ffff) as u32 as u64;
        for (i, t) in out.iter_mut().enumerate() {
            let i = i as u32 as u64;
            *t = base + i * step_int + ((frac0 + i * step_frac) >> 32);
        }
    }
}

/// Send the end marker until every current subscriber has it (a full queue refuses
/// it like any message) or 2 s pass.
fn send_end_of_stream(
    services: &Services,
    publisher: &super::service::RawPublisher,
    stream_id: u64,
    total: u64,
) -> bool {
    let give_up = clock::now_ns() + 2_000_000_000;
    loop {
        let wanted = services.raw_subscribers();
        if let Ok(sample) = publisher.loan_uninit() {
            let mut sample = end_marker(sample, stream_id, total);
            sample.payload_mut().header.publish_ns = clock::now_ns();
            // A subscriber that already has the marker may get it again; the roles
            // ignore a repeated end marker.
            if matches!(sample.send(), Ok(n) if n >= wanted) {
                return true;
            }
        }
        if clock::now_ns() > give_up {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

type RawUninit = iceoryx2::sample_mut_uninit::SampleMutUninit<
    super::service::Ipc,
    std::mem::MaybeUninit<RawBatch>,
    (),
>;
type RawInit = iceoryx2::sample_mut::SampleMut<super::service::Ipc, RawBatch, ()>;

/// The end-of-stream marker in a loaned batch: header only, `count` 0.
fn end_marker(mut sample: RawUninit, stream_id: u64, total: u64) -> RawInit {
    let b: *mut RawBatch = sample.payload_mut().as_mut_ptr();
    // SAFETY: as in `publish`: only the header is written; the arrays hold valid
    // (initialised, any-bit-pattern) values and `count` 0 says none is used.
    unsafe {
        addr_of_mut!((*b).header).write(RawHeader {
            first_seq: total,
            publish_ns: 0,
            count: 0,
            flags: FLAG_END_OF_STREAM,
            stream_id,
            rate_hz: 0.0,
            reserved: [0; 3],
        });
        sample.assume_init()
    }
}

/// A stream identifier: the monotonic clock mixed with the pid (unique per stream on
/// this host, never 0).
fn stream_id() -> u64 {
    let mut x = clock::now_ns() ^ ((std::process::id() as u64) << 40);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn sample_clock_fills_what_it_computes_one_by_one(
            start in 0u64..1 << 50,
            rate_hz in 1.0f64..1e9,
            k0 in 0u64..1_000_000_000,
            len in 1usize..1100,
        ) {
            let clock = SampleClock::new(start, rate_hz);
            let mut out = vec![0u64; len];
            clock.fill(k0, &mut out);
            for (i, &t) in out.iter().enumerate() {
                prop_assert_eq!(t, clock.at(k0 + i as u64));
            }
            // The sampling times are the nominal ones to within a nanosecond (plus
            // the period's rounding to 2^-32 ns, and f64's own in the comparison).
            let k = k0 + len as u64 - 1;
            let nominal = start as f64 + k as f64 * 1e9 / rate_hz;
            let err = (clock.at(k) as f64 - nominal).abs();
            prop_assert!(err <= 1.0 + nominal * 1e-15 + k as f64 * 2.4e-10,
                "k {} rate {} err {}", k, rate_hz, err);
        }
    }

    #[test]
    fn catch_up_pauses_after_every_burst_behind_schedule_only() {
        let mut c = CatchUp::default();
        // On time: never.
        assert!((0..1000).all(|_| !c.after_send(false)));
        // Behind: once every CATCH_UP_BURST messages.
        let pauses: Vec<bool> = (0..3 * CATCH_UP_BURST)
            .map(|_| c.after_send(true))
            .collect();
        assert_eq!(pauses.iter().filter(|&&p| p).count(), 3);
        assert!(pauses[CATCH_UP_BURST as usize - 1]);
        // Back on time resets the streak.
        for _ in 0..CATCH_UP_BURST - 1 {
            assert!(!c.after_send(true));
        }
        assert!(!c.after_send(false));
        assert!(!c.after_send(true));
    }

    #[test]
    fn sample_clock_keeps_exact_periods() {
        let c = SampleClock::new(1000, 10_000.0);
        let mut out = [0u64; 4];
        c.fill(3, &mut out);
        assert_eq!(out, [301_000, 401_000, 501_000, 601_000]);
        // 3 Hz: 333 333 333.33… ns, the fractions carry; the period's rounding
        // (2^-32 ns) may leave a time 1 ns short.
        let c = SampleClock::new(0, 3.0);
        assert_eq!([c.at(1), c.at(2)], [333_333_333, 666_666_666]);
        assert!((999_999_999..=1_000_000_000).contains(&c.at(3)));
    }
}
