//! Ctrl-C and `kill`: SIGINT and SIGTERM set a process-wide flag that every loop of the
//! pipeline checks (one relaxed atomic load, cheap enough for a busy-poll loop). The
//! loops then stop, and each role writes its final report. iceoryx2's own signal
//! handling is disabled on our nodes so there is one owner of the handlers. SIGHUP asks
//! the compensator and the monitor to reload their coefficients.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static RELOAD: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    STOP.store(true, Ordering::Relaxed);
}

extern "C" fn on_reload(_sig: libc::c_int) {
    RELOAD.store(true, Ordering::Relaxed);
}

/// Install the SIGINT and SIGTERM handlers (idempotent). Without `SA_RESTART`, so a
/// sleeping call returns early and the loop sees the flag at once.
pub fn install() {
    // SAFETY: a zeroed sigaction with a plain handler and an empty mask is valid; the
    // handler only stores to an atomic.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
        libc::sigemptyset(&mut action.sa_mask);
        action.sa_flags = 0;
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
    }
}

/// Install the SIGHUP handler that asks for a reload of the coefficients (the
/// compensator and the monitor): SIGHUP then no longer ends the process.
pub fn install_reload() {
    // SAFETY: as in `install`; the handler only stores to an atomic.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_reload as extern "C" fn(libc::c_int) as usize;
        libc::sigemptyset(&mut action.sa_mask);
        action.sa_flags = libc::SA_RESTART;
        libc::sigaction(libc::SIGHUP, &action, std::ptr::null_mut());
    }
}

/// Whether a reload was requested since the last call (SIGHUP or
/// [`request_reload`]); clears the request.
#[inline]
pub fn take_reload_request() -> bool {
    RELOAD.load(Ordering::Relaxed) && RELOAD.swap(false, Ordering::Relaxed)
}

/// Ask for a reload of the coefficients, as SIGHUP does.
pub fn request_reload() {
    RELOAD.store(true, Ordering::Relaxed);
}

/// Whether a stop was requested (by a signal or by [`request_stop`]).
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Ask every loop of this process to stop, as a signal would.
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}

/// How long a role keeps receiving after a stop request, so that the end-of-stream
/// marker (which the publisher sends when it stops) still arrives and every sample in
/// flight is accounted for.
pub const DRAIN: std::time::Duration = std::time::Duration::from_secs(1);

/// The loop condition of a receiving role: true until a stop was requested and
/// [`DRAIN`] has passed since (the role leaves earlier when it sees the end marker).
#[derive(Debug, Default)]
pub struct Drain {
    since_ns: Option<u64>,
}

impl Drain {
    /// Whether to go on.
    #[inline]
    pub fn keep_going(&mut self) -> bool {
        if !stop_requested() {
            return true;
        }
        let now = crate::pipeline::clock::now_ns();
        let since = *self.since_ns.get_or_insert(now);
        now.saturating_sub(since) < DRAIN.as_nanos() as u64
    }
}
