//! Time and placement: `CLOCK_MONOTONIC` timestamps (the same clock in every process of
//! the host), absolute-deadline sleeps, a TSC interval timer for the kernel's compute
//! time, and CPU pinning.
//!
//! Why the TSC for compute time: `clock_gettime` through the vDSO costs ~20 ns here,
//! several times the work of a batch-1 kernel call; `rdtsc` fenced with `lfence` costs
//! less and its overhead is measured once and subtracted. At batch 1 the remaining
//! uncertainty is of the order of that overhead, and the corrected header carries it
//! (`timer_overhead_ns`) so the monitor reports it next to the figure.

use thiserror::Error;

/// `CLOCK_MONOTONIC` now, ns.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleep until `deadline_ns` (`CLOCK_MONOTONIC`), an absolute deadline so that the
/// period does not drift with the time the loop body takes. Returns at once if the
/// deadline has passed; returns early if a signal arrives.
pub(crate) fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with
    // TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// A `CLOCK_MONOTONIC` timer file (timerfd) for absolute deadlines. Arming it and
/// blocking on it are separate calls, so a publisher can arm the next deadline right
/// after waking, before it publishes, and after the send only block: on this VM arming
/// a timer costs microseconds (a trap to the hypervisor), and after the send it would
/// delay the monitor that shares the core.
#[derive(Debug)]
pub(crate) struct DeadlineTimer {
    fd: libc::c_int,
}

impl DeadlineTimer {
    /// A new, unarmed timer.
    pub fn new() -> std::io::Result<Self> {
        // SAFETY: plain syscall; the result is checked.
        let fd = unsafe { libc::timerfd_create(libc::CLOCK_MONOTONIC, libc::TFD_CLOEXEC) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Self { fd })
    }

    /// Arm for the absolute time `deadline_ns` (`CLOCK_MONOTONIC`), replacing any
    /// earlier deadline.
    pub fn arm(&self, deadline_ns: u64) {
        let spec = libc::itimerspec {
            it_interval: libc::timespec {
                tv_sec: 0,
                tv_nsec: 0,
            },
            it_value: libc::timespec {
                tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
                tv_nsec: (deadline_ns % 1_000_000_000).max(1) as libc::c_long,
            },
        };
        // SAFETY: `fd` is our timerfd; `spec` is valid; the old value may be null.
        unsafe {
            libc::timerfd_settime(
                self.fd,
                libc::TFD_TIMER_ABSTIME,
                &spec,
                std::ptr::null_mut(),
            )
        };
    }

    /// Block until the armed deadline (at once if it has passed; early on a signal).
    pub fn wait(&self) {
        let mut expirations: u64 = 0;
        // SAFETY: reads 8 bytes into a u64 from our timerfd.
        unsafe {
            libc::read(
                self.fd,
                &mut expirations as *mut u64 as *mut libc::c_void,
                std::mem::size_of::<u64>(),
            )
        };
    }
}

impl Drop for DeadlineTimer {
    fn drop(&mut self) {
        // SAFETY: closing our own descriptor once.
        unsafe { libc::close(self.fd) };
    }
}

/// Busy-wait until `deadline_ns` (`CLOCK_MONOTONIC`): for periods too short to sleep.
#[inline]
pub(crate) fn spin_until_ns(deadline_ns: u64) {
    while now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// Wait until `deadline_ns` calling `sched_yield`: the core goes to any other runnable
/// task at once, and no timer is armed.
pub(crate) fn yield_until_ns(deadline_ns: u64) {
    while now_ns() < deadline_ns {
        yield_now();
    }
}

/// `sched_yield(2)`.
#[inline]
pub(crate) fn yield_now() {
    // SAFETY: sched_yield has no arguments and no memory effects.
    unsafe { libc::sched_yield() };
}

/// Ask the kernel for 1 ns timer slack on this thread (the default 50 µs would make
/// every paced wake-up late by up to that much).
pub(crate) fn tighten_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long and touches only this thread.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
}

/// Set this process's nice value (lower = more CPU share and quicker wake-up
/// preemption of a busy core); returns the value in effect afterwards (unchanged if
/// the OS refused, e.g. without CAP_SYS_NICE for negative values).
pub fn set_nice(nice: i32) -> i32 {
    // SAFETY: setpriority/getpriority on our own process; errors are tolerated.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, nice);
        *libc::__errno_location() = 0;
        libc::getpriority(libc::PRIO_PROCESS, 0)
    }
}

/// Set the calling thread's nice value only (Linux: `setpriority` on the thread id);
/// returns the value in effect afterwards.
pub(crate) fn set_thread_nice(nice: i32) -> i32 {
    // SAFETY: gettid, setpriority and getpriority on this thread; errors are tolerated.
    unsafe {
        let tid = libc::gettid() as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, nice);
        *libc::__errno_location() = 0;
        libc::getpriority(libc::PRIO_PROCESS, tid)
    }
}

/// Pinning to a CPU failed.
#[derive(Debug, Error)]
pub enum PinError {
    /// The machine has no such core.
    #[error("core {core} does not exist (this machine has cores 0..{available})")]
    NoSuchCore {
        /// Requested core.
        core: usize,
        /// Number of cores.
        available: usize,
    },
    /// The OS refused.
    #[error("could not pin to core {0}")]
    Refused(usize),
}

/// Pin the calling thread to `core` (0-based).
pub fn pin_to_core(core: usize) -> Result<(), PinError> {
    let ids = core_affinity::get_core_ids().unwrap_or_default();
    let Some(id) = ids.iter().find(|c| c.id == core) else {
        return Err(PinError::NoSuchCore {
            core,
            available: ids.len(),
        });
    };
    if core_affinity::set_for_current(*id) {
        Ok(())
    } else {
        Err(PinError::Refused(core))
    }
}

/// Number of cores the process may run on.
pub fn core_count() -> usize {
    core_affinity::get_core_ids().map(|v| v.len()).unwrap_or(1)
}

/// An interval timer: TSC ticks on x86-64 (calibrated against `CLOCK_MONOTONIC` at
/// construction), `CLOCK_MONOTONIC` elsewhere.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IntervalTimer {
    ns_per_tick: f64,
    overhead_ns: u32,
    source: &'static str,
}

impl IntervalTimer {
    /// Calibrate (about 20 ms): ticks per ns against `CLOCK_MONOTONIC`, and the smallest
    /// time an empty timed region reads, which [`IntervalTimer::elapsed_ns`] subtracts.
    pub fn calibrate() -> Self {
        let (ns_per_tick, source) = if cfg!(target_arch = "x86_64") {
            let t0 = now_ns();
            let c0 = ticks();
            while now_ns() - t0 < 20_000_000 {
                std::hint::spin_loop();
            }
            let c1 = ticks();
            let t1 = now_ns();
            ((t1 - t0) as f64 / (c1 - c0).max(1) as f64, "tsc")
        } else {
            (1.0, "clock_monotonic")
        };
        let mut timer = Self {
            ns_per_tick,
            overhead_ns: 0,
            source,
        };
        let mut min = u64::MAX;
        for _ in 0..10_000 {
            let a = ticks();
            let b = ticks();
            min = min.min(b.wrapping_sub(a));
        }
        timer.overhead_ns = (min as f64 * ns_per_tick).round() as u32;
        timer
    }

    /// Start (or end) of a timed region, in ticks.
    #[inline(always)]
    pub fn ticks(&self) -> u64 {
        ticks()
    }

    /// Time between two tick readings, ns, with the timer's own overhead subtracted
    /// (0 at least).
    #[inline(always)]
    pub fn elapsed_ns(&self, start: u64, end: u64) -> u64 {
        let raw = (end.wrapping_sub(start) as f64 * self.ns_per_tick) as u64;
        raw.saturating_sub(self.overhead_ns as u64)
    }

    /// The subtracted overhead of one timed region, ns.
    pub fn overhead_ns(&self) -> u32 {
        self.overhead_ns
    }

    /// Nanoseconds per tick.
    #[cfg(test)]
    pub fn ns_per_tick(&self) -> f64 {
        self.ns_per_tick
    }

    /// `"tsc"` or `"clock_monotonic"`.
    pub fn source(&self) -> &'static str {
        self.source
    }
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn ticks() -> u64 {
    // SAFETY: lfence and rdtsc have no memory effects; every x86-64 CPU has both. The
    // fences keep the kernel's instructions from moving across the reading.
    unsafe {
        std::arch::x86_64::_mm_lfence();
        let t = std::arch::x86_64::_rdtsc();
        std::arch::x86_64::_mm_lfence();
        t
    }
}

#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn ticks() -> u64 {
    now_ns()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_does_not_go_back() {
        let a = now_ns();
        let b = now_ns();
        assert!(b >= a);
    }

    #[test]
    fn interval_timer_measures_a_sleep() {
        let t = IntervalTimer::calibrate();
        assert!(t.ns_per_tick() > 0.0);
        let s = t.ticks();
        std::thread::sleep(std::time::Duration::from_millis(5));
        let e = t.ticks();
        // A lower bound only: a sleep may take longer, never shorter.
        assert!(t.elapsed_ns(s, e) >= 4_000_000);
    }
}
