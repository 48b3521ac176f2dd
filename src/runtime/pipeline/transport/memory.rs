//! Resident memory of the chain's processes, sampled by the orchestrator once a second
//! while they stream, so a long `mimu run` shows whether each stays flat.
//!
//! From `/proc/PID/status` (Linux): `VmRSS` in total, `RssAnon` (heap and stacks: a
//! leak grows here) and `RssShmem` (the iceoryx2 segments: grows while chunks of the
//! pools are touched for the first time, then stays). "Growth" is measured from the
//! reading at the end of a warm-up, so the first touches of the pools do not count.
//!
//! Each `mimu` role command locks its process's memory at start ([`lock_all`]) where
//! it may: every page of every mapping, the iceoryx2 segments included, is faulted in
//! and pinned before the stream starts. (The role functions themselves do not:
//! `mlockall` is process-wide, a decision for a process that embeds them.) Resident memory is then at its bound from the first second (a long
//! run shows it flat), and no first touch of a pool chunk costs a page fault on the
//! hot path.

use serde::Serialize;

/// Whether a role's memory is locked ([`lock_all`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryLock {
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    Locked,
    /// Not attempted: the locked-memory limit (`RLIMIT_MEMLOCK`, KiB) is finite and the
    /// process is not privileged; locking all future mappings under it would make
    /// iceoryx2's segment mappings fail. `ulimit -l unlimited` (or `CAP_IPC_LOCK`)
    /// allows it.
    LimitTooLow(u64),
    /// The OS refused (errno).
    Refused(i32),
    /// Not on this target.
    Unsupported,
}

impl MemoryLock {
    /// Whether memory is locked.
    pub fn is_locked(self) -> bool {
        self == MemoryLock::Locked
    }

    /// A line for a role's stderr when memory is not locked, `None` when it is.
    pub fn warning(self) -> Option<String> {
        match self {
            MemoryLock::Locked => None,
            MemoryLock::LimitTooLow(kib) => Some(format!(
                "memory not locked: RLIMIT_MEMLOCK is {kib} KiB (`ulimit -l unlimited` or \
                 CAP_IPC_LOCK allows it); resident memory grows as pool chunks are first used"
            )),
            MemoryLock::Refused(errno) => Some(format!(
                "memory not locked: mlockall failed (errno {errno})"
            )),
            MemoryLock::Unsupported => Some("memory not locked: not supported here".into()),
        }
    }
}

/// Lock every current and future page of this process into memory, when the process
/// is privileged or its locked-memory limit is unlimited.
pub fn lock_all() -> MemoryLock {
    #[cfg(target_os = "linux")]
    {
        let mut limit = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit and geteuid only read process state; `limit` is a valid
        // out-pointer.
        let (got, euid) = unsafe {
            (
                libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit),
                libc::geteuid(),
            )
        };
        if euid != 0 && !(got == 0 && limit.rlim_cur == libc::RLIM_INFINITY) {
            return MemoryLock::LimitTooLow(limit.rlim_cur / 1024);
        }
        // SAFETY: mlockall changes only this process's paging.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            MemoryLock::Locked
        } else {
            MemoryLock::Refused(std::io::Error::last_os_error().raw_os_error().unwrap_or(0))
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        MemoryLock::Unsupported
    }
}

/// One reading of a process, KiB.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MemoryReading {
    /// `VmRSS`: all resident memory.
    pub rss_kib: u64,
    /// `RssAnon`: anonymous memory (heap, stacks).
    pub anon_kib: u64,
    /// `RssShmem`: resident shared memory (the iceoryx2 segments).
    pub shmem_kib: u64,
}

/// The reading of process `pid`, or `None` when it cannot be read (process gone, not
/// Linux).
pub fn read(pid: u32) -> Option<MemoryReading> {
    parse_status(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?)
}

/// The three fields of a `/proc/PID/status` text (`None` without `VmRSS`).
pub(crate) fn parse_status(status: &str) -> Option<MemoryReading> {
    let field = |name: &str| -> Option<u64> {
        status
            .lines()
            .find(|l| l.starts_with(name))?
            .split_whitespace()
            .nth(1)?
            .parse()
            .ok()
    };
    Some(MemoryReading {
        rss_kib: field("VmRSS:")?,
        anon_kib: field("RssAnon:").unwrap_or(0),
        shmem_kib: field("RssShmem:").unwrap_or(0),
    })
}

/// The readings of one process over a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MemoryTrace {
    /// Readings taken.
    pub readings: u64,
    /// The first reading at or after the warm-up, with its time (s after the chain's
    /// start); `None` while warming up.
    pub warm: Option<(f64, MemoryReading)>,
    /// Seconds after the chain's start of the last reading.
    pub last_at_s: f64,
    /// The last reading.
    pub last: MemoryReading,
    /// Largest `VmRSS` seen, KiB.
    pub max_rss_kib: u64,
}

impl MemoryTrace {
    /// Add a reading taken `at_s` seconds after the start; `warm_up_s` ends the warm-up.
    pub fn push(&mut self, at_s: f64, warm_up_s: f64, r: MemoryReading) {
        self.readings += 1;
        if self.warm.is_none() && at_s >= warm_up_s {
            self.warm = Some((at_s, r));
        }
        self.last = r;
        self.last_at_s = at_s;
        self.max_rss_kib = self.max_rss_kib.max(r.rss_kib);
    }

    /// `VmRSS` growth from the warm reading to the last, KiB (negative: shrank);
    /// `None` before the warm-up ended.
    pub fn rss_growth_kib(&self) -> Option<i64> {
        self.warm
            .map(|(_, w)| self.last.rss_kib as i64 - w.rss_kib as i64)
    }

    /// `RssAnon` growth from the warm reading to the last, KiB.
    pub fn anon_growth_kib(&self) -> Option<i64> {
        self.warm
            .map(|(_, w)| self.last.anon_kib as i64 - w.anon_kib as i64)
    }
}

/// The warm-up of a chain streaming for `stream_s`: a quarter of it, at most 10 s.
pub(crate) fn warm_up_s(stream_s: f64) -> f64 {
    (stream_s / 4.0).min(10.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_this_process() {
        if cfg!(target_os = "linux") {
            let r = read(std::process::id()).unwrap();
            assert!(r.rss_kib > 0);
            assert!(r.anon_kib <= r.rss_kib);
        }
    }

    #[test]
    fn parses_the_status_fields_and_refuses_a_text_without_vmrss() {
        let text = "Name:\tmimu\nVmRSS:\t  5000 kB\nRssAnon:\t  1200 kB\nRssFile:\t 800 kB\nRssShmem:\t  3000 kB\n";
        assert_eq!(
            parse_status(text),
            Some(MemoryReading {
                rss_kib: 5000,
                anon_kib: 1200,
                shmem_kib: 3000
            })
        );
        assert_eq!(parse_status("Name:\tmimu\n"), None);
    }

    #[test]
    fn growth_counts_from_the_first_reading_after_the_warm_up() {
        let r = |rss, anon| MemoryReading {
            rss_kib: rss,
            anon_kib: anon,
            shmem_kib: rss - anon,
        };
        let mut t = MemoryTrace::default();
        t.push(0.5, 2.0, r(1000, 100));
        assert_eq!(t.rss_growth_kib(), None);
        t.push(2.5, 2.0, r(5000, 300));
        t.push(3.5, 2.0, r(5100, 310));
        t.push(4.5, 2.0, r(5050, 305));
        assert_eq!(t.rss_growth_kib(), Some(50));
        assert_eq!(t.anon_growth_kib(), Some(5));
        assert_eq!(t.max_rss_kib, 5100);
        assert_eq!((t.warm.unwrap().0, t.last_at_s, t.readings), (2.5, 4.5, 4));
        assert_eq!(warm_up_s(600.0), 10.0);
        assert_eq!(warm_up_s(4.0), 1.0);
    }
}
