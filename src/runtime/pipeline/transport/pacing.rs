//! How the publisher keeps its rate: the pacing modes, the sample clock (each sample's
//! sampling time), the catch-up after a stall, and `Pacer`, which waits for each
//! batch's deadline in the chosen mode.
//!
//! A batch's deadline is the sampling time of its last sample: the batch cannot exist
//! before its last sample was taken. Deadlines are absolute (`CLOCK_MONOTONIC`), so the
//! period does not drift with the time the loop body takes.

use crate::pipeline::clock::{self, DeadlineTimer};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// How the publisher keeps its rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// The default: [`Pacing::Sleep`] when the batch period is at least
    /// [`SLEEP_MIN_PERIOD_NS`]; below (a sleep on this VM wakes tens of µs late, so
    /// such periods could not be kept) [`Pacing::Yield`], which leaves the time between
    /// batches to the monitor on the same core.
    Auto,
    /// Sleep to each absolute deadline on a `CLOCK_MONOTONIC` timerfd (1 ns timer
    /// slack), armed for the next deadline right after waking, so that after the send
    /// the publisher only blocks (arming a timer costs microseconds on this VM).
    Sleep,
    /// Busy-wait to the deadline: the publisher then owns its core (the monitor on
    /// that core must block on events).
    Spin,
    /// Wait for the deadline calling `sched_yield`, next to a monitor that yields too:
    /// each gets the core when it has work, and no timer is armed. For short batch
    /// periods; fragile on a busy machine (the scheduler pushes a yielding task's
    /// deadline back at every yield, so other CPU-bound work can starve the pair).
    Yield,
    /// Sleep on the timerfd, but never for less than [`BURST_PERIOD_NS`] (250 µs):
    /// the batches that fall due meanwhile go out back to back at the wake-up, so the
    /// monitor on the same core is preempted less often. Latency then includes up to
    /// one sleep of queueing: for throughput, not for latency measurements.
    Burst,
}

/// Shortest batch period for which [`Pacing::Auto`] sleeps, ns.
pub const SLEEP_MIN_PERIOD_NS: u64 = 40_000;

/// Shortest sleep of [`Pacing::Burst`], ns: 250 µs, 25 batches of 1024 at 10⁸
/// samples/s, well inside a subscriber's queue of
/// [`crate::pipeline::service::SUBSCRIBER_BUFFER`] messages.
pub const BURST_PERIOD_NS: u64 = 250_000;

impl Pacing {
    /// `auto`, `sleep`, `spin`, `yield` or `burst`.
    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::Auto => "auto",
            Pacing::Sleep => "sleep",
            Pacing::Spin => "spin",
            Pacing::Yield => "yield",
            Pacing::Burst => "burst",
        }
    }

    /// What the publisher does at `rate_hz` (> 0) with `batch` samples per message:
    /// `Auto` resolved by the batch period.
    pub fn resolved(self, rate_hz: f64, batch: usize) -> Pacing {
        match self {
            Pacing::Auto if (batch as f64 * 1e9 / rate_hz) < SLEEP_MIN_PERIOD_NS as f64 => {
                Pacing::Yield
            }
            Pacing::Auto => Pacing::Sleep,
            p => p,
        }
    }

    /// Whether a publisher at `rate_hz` (0: unpaced) with `batch` samples per message
    /// never gives its core away: then a monitor on the same core must block on
    /// events instead of polling.
    pub fn publisher_spins(self, rate_hz: f64, batch: usize) -> bool {
        rate_hz <= 0.0 || self.resolved(rate_hz, batch) == Pacing::Spin
    }
}

impl fmt::Display for Pacing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown pacing mode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown pacing `{given}` (expected auto, sleep, spin, yield or burst)")]
pub struct ParsePacingError {
    /// The text given.
    pub given: String,
}

impl FromStr for Pacing {
    type Err = ParsePacingError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Pacing::Auto),
            "sleep" => Ok(Pacing::Sleep),
            "spin" => Ok(Pacing::Spin),
            "yield" => Ok(Pacing::Yield),
            "burst" => Ok(Pacing::Burst),
            _ => Err(ParsePacingError {
                given: s.to_string(),
            }),
        }
    }
}

/// The sampling time of every sample of a paced stream: sample `k` is due at
/// `start + k · period`, in 32.32 fixed point so that a whole batch is filled with
/// integer multiplies and adds (a float-to-integer conversion per sample cost as much
/// as copying the sample).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SampleClock {
    start_ns: u64,
    /// Period, ns × 2³².
    period_fp: u64,
}

impl SampleClock {
    /// Samples at `rate_hz` (≥ 1, as the publisher's configuration check ensures) from
    /// `start_ns`.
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
pub(crate) struct CatchUp {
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

/// One batch's slot in the schedule, as [`Pacer::wait`] returns it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slot {
    /// The batch's deadline, ns (0 for an unpaced stream).
    pub deadline_ns: u64,
    /// Whether the publisher waited for it (it was not already due).
    pub waited: bool,
}

/// What [`Pacer::after_send`] observed about one sent batch.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Lateness {
    /// Publish time minus deadline, ns (0 when on time or unpaced).
    pub late_ns: u64,
    /// Later than one batch period.
    pub behind: bool,
    /// A catch-up pause was taken after it.
    pub paused: bool,
}

/// Waits for each batch's deadline in one pacing mode and says how late each batch
/// went out; for an unpaced stream (`rate_hz` 0) it never waits.
pub(crate) struct Pacer {
    /// `None`: unpaced.
    mode: Option<Pacing>,
    clock: SampleClock,
    /// A replayed log's schedule: each sample's due time after the start, ns (file
    /// time since the first sample over the speed), computed before streaming so
    /// that the loop only indexes. Empty: the rate's [`SampleClock`].
    file_offsets_ns: Vec<u64>,
    timer: DeadlineTimer,
    armed: Option<u64>,
    batch_period_ns: f64,
    catch_up: CatchUp,
}

impl Pacer {
    /// A pacer for `batch`-sample messages at `rate_hz` (0: unpaced), the first sample
    /// due at `start_ns`.
    pub fn new(pacing: Pacing, rate_hz: f64, batch: usize, start_ns: u64) -> std::io::Result<Self> {
        let paced = rate_hz > 0.0;
        Ok(Self {
            mode: paced.then(|| pacing.resolved(rate_hz, batch)),
            clock: SampleClock::new(start_ns, rate_hz.max(1.0)),
            file_offsets_ns: Vec::new(),
            timer: DeadlineTimer::new()?,
            armed: None,
            batch_period_ns: if paced {
                batch as f64 * 1e9 / rate_hz
            } else {
                0.0
            },
            catch_up: CatchUp::default(),
        })
    }

    /// A pacer for a replayed log whose samples were taken at `times_ns` (strictly
    /// increasing, not empty), played `speed` times faster than recorded (0:
    /// unpaced); `rate_hz` is the log's nominal rate (resolves [`Pacing::Auto`] and
    /// the lateness threshold at the replay's rate); the first sample due at
    /// `start_ns`.
    pub fn for_times(
        pacing: Pacing,
        times_ns: &[u64],
        speed: f64,
        rate_hz: f64,
        batch: usize,
        start_ns: u64,
    ) -> std::io::Result<Self> {
        let paced = speed > 0.0 && !times_ns.is_empty();
        let replay_rate_hz = if paced {
            (rate_hz * speed).max(1.0)
        } else {
            0.0
        };
        let mut pacer = Self::new(pacing, replay_rate_hz, batch, start_ns)?;
        if paced {
            let t0 = times_ns[0];
            pacer.file_offsets_ns = times_ns
                .iter()
                .map(|&t| ((t - t0) as f64 / speed).round() as u64)
                .collect();
        }
        Ok(pacer)
    }

    /// The due time of sample `k`, ns.
    fn due(&self, k: u64) -> u64 {
        match self.file_offsets_ns.len() {
            0 => self.clock.at(k),
            len => self.clock.start_ns + self.file_offsets_ns[(k as usize).min(len - 1)],
        }
    }

    /// The resolved mode's name, or `unpaced`.
    pub fn name(&self) -> &'static str {
        self.mode.map_or("unpaced", Pacing::as_str)
    }

    /// Deadline of the batch of samples `first .. first + n` (0 unpaced).
    pub fn deadline(&self, first: u64, n: u64) -> u64 {
        match self.mode {
            Some(_) => self.due(first + n.max(1) - 1),
            None => 0,
        }
    }

    /// Wait for the deadline of batch `first .. first + n`; `next_n` is the size of the
    /// batch after it (so [`Pacing::Sleep`] can arm its deadline at once). May return
    /// early on a signal.
    pub fn wait(&mut self, first: u64, n: u64, next_n: u64, now_ns: u64) -> Slot {
        let deadline_ns = self.deadline(first, n);
        let waited = self.mode.is_some() && now_ns < deadline_ns;
        match self.mode {
            None => {}
            Some(Pacing::Spin) => clock::spin_until_ns(deadline_ns),
            Some(Pacing::Sleep) => {
                if self.armed != Some(deadline_ns) {
                    self.timer.arm(deadline_ns);
                }
                self.timer.wait();
                if clock::now_ns() < deadline_ns {
                    clock::sleep_until_ns(deadline_ns); // a signal woke us early
                }
                // Arm the next deadline now, so that after this batch's send the
                // publisher only blocks (see `DeadlineTimer`).
                let next = self.deadline(first + n, next_n);
                self.timer.arm(next);
                self.armed = Some(next);
            }
            Some(Pacing::Burst) if deadline_ns > now_ns => {
                self.timer.arm(deadline_ns.max(now_ns + BURST_PERIOD_NS));
                self.armed = None;
                self.timer.wait();
            }
            Some(Pacing::Burst) => {}
            Some(Pacing::Yield | Pacing::Auto) => clock::yield_until_ns(deadline_ns),
        }
        Slot {
            deadline_ns,
            waited,
        }
    }

    /// Sampling times of samples `first ..`: the schedule's, or `now_ns` for every
    /// sample of an unpaced stream.
    pub fn fill_times(&self, first: u64, times: &mut [u64], now_ns: u64) {
        match self.mode {
            Some(_) => self.clock.fill(first, times),
            None => times.fill(now_ns),
        }
    }

    /// Account for a batch sent at `publish_ns`; pauses for the catch-up when a stall
    /// left many batches due.
    pub fn after_send(&mut self, slot: Slot, publish_ns: u64) -> Lateness {
        if self.mode.is_none() {
            return Lateness::default();
        }
        let late_ns = publish_ns.saturating_sub(slot.deadline_ns);
        let behind = late_ns as f64 > self.batch_period_ns;
        let paused = self.catch_up.after_send(behind && !slot.waited);
        if paused {
            clock::sleep_until_ns(clock::now_ns() + CATCH_UP_PAUSE_NS);
        }
        Lateness {
            late_ns,
            behind,
            paused,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn pacing_names_round_trip_and_auto_resolves_by_batch_period() {
        for p in [
            Pacing::Auto,
            Pacing::Sleep,
            Pacing::Spin,
            Pacing::Yield,
            Pacing::Burst,
        ] {
            assert_eq!(p.as_str().parse::<Pacing>(), Ok(p));
        }
        assert!("fast".parse::<Pacing>().is_err());
        // 10 kHz, batch 1: a 100 µs period sleeps; 1 MHz, batch 1: 1 µs yields.
        assert_eq!(Pacing::Auto.resolved(10_000.0, 1), Pacing::Sleep);
        assert_eq!(Pacing::Auto.resolved(1e6, 1), Pacing::Yield);
        // A bursting publisher sleeps: the monitor next to it may poll.
        assert!(!Pacing::Burst.publisher_spins(1e6, 1));
        assert!(Pacing::Burst.publisher_spins(0.0, 1));
    }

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

    #[test]
    fn a_log_pacer_keeps_the_file_times_scaled_by_the_speed() {
        let times = [5_000, 6_000, 7_000, 20_000, 21_000];
        let p = Pacer::for_times(Pacing::Sleep, &times, 2.0, 1e6, 2, 100).unwrap();
        // Batches of two: the deadline is the last sample's (scaled) file time.
        assert_eq!(p.deadline(0, 2), 100 + 500);
        assert_eq!(p.deadline(2, 2), 100 + 7_500);
        assert_eq!(p.deadline(4, 1), 100 + 8_000);
        assert_eq!(p.name(), "sleep");
        let fast = Pacer::for_times(Pacing::Sleep, &times, 0.0, 1e6, 2, 100).unwrap();
        assert_eq!((fast.name(), fast.deadline(2, 2)), ("unpaced", 0));
    }

    #[test]
    fn unpaced_pacer_never_waits_and_stamps_the_send_time() {
        let mut p = Pacer::new(Pacing::Sleep, 0.0, 8, 0).unwrap();
        assert_eq!(p.name(), "unpaced");
        let slot = p.wait(0, 8, 8, 5);
        assert!(!slot.waited);
        let mut t = [0u64; 3];
        p.fill_times(0, &mut t, 42);
        assert_eq!(t, [42; 3]);
        assert_eq!(p.after_send(slot, 1_000_000).late_ns, 0);
    }
}
