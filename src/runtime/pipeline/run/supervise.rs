//! The children of a chain: each started as `mimu <role> --config -` with its job as
//! JSON on stdin, watched until the stream ends (with a watchdog), stopped on Ctrl-C,
//! and their resident memory read once a second. A child dies with the orchestrator
//! (`PR_SET_PDEATHSIG`), so a killed `mimu run` leaves no role streaming.

use super::super::memory::{self, MemoryTrace};
use super::super::signals;
use super::chain::ChainConfig;
use super::RunError;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub(crate) struct Proc {
    role: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    stderr: PathBuf,
}

impl Proc {
    pub(crate) fn poll(&mut self) -> bool {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status.is_some()
    }

    fn signal(&mut self, sig: libc::c_int) {
        if !self.poll() {
            // SAFETY: kill(2) on the pid of our own child that has not been reaped.
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) };
        }
    }

    /// Wait until `deadline`; returns whether it exited.
    fn wait_until(&mut self, deadline: Instant) -> bool {
        while !self.poll() {
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        true
    }

    /// SIGINT, then SIGKILL after `patience`.
    pub(crate) fn stop(&mut self, patience: Duration) {
        self.signal(libc::SIGINT);
        if !self.wait_until(Instant::now() + patience) {
            self.signal(libc::SIGKILL);
            self.wait_until(Instant::now() + Duration::from_secs(5));
        }
    }

    pub(crate) fn failure(&self) -> Option<RunError> {
        let status = self.status?;
        if status.success() {
            return None;
        }
        let text = std::fs::read_to_string(&self.stderr).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(6).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        Some(RunError::ChildFailed {
            role: self.role,
            status: status.to_string(),
            stderr: tail.join(" | "),
        })
    }
}

/// Start `mimu <role> --config -` and write `job` to its stdin.
pub(crate) fn spawn<J: Serialize>(
    cfg: &ChainConfig,
    role: &'static str,
    job: &J,
) -> Result<Proc, RunError> {
    let stderr_path = cfg.file(&format!("{role}.stderr"));
    let stderr = std::fs::File::create(&stderr_path).map_err(|source| RunError::Io {
        path: stderr_path.clone(),
        source,
    })?;
    let command = match role {
        "compensator" => "compensate",
        "publisher" => "publish",
        other => other,
    };
    let parent = std::process::id();
    let mut builder = Command::new(&cfg.exe);
    builder
        .args([command, "--config", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(stderr);
    // SAFETY: the closure runs between fork and exec and makes only async-signal-safe
    // calls (prctl, getppid), allocating nothing.
    unsafe { builder.pre_exec(move || die_with_parent(parent)) };
    let mut child = builder.spawn().map_err(|source| RunError::Spawn {
        role,
        exe: cfg.exe.clone(),
        source,
    })?;
    let text = serde_json::to_vec(job).expect("role jobs serialise (plain data)");
    let written = child.stdin.take().map(|mut stdin| stdin.write_all(&text));
    let mut proc = Proc {
        role,
        child,
        status: None,
        stderr: stderr_path,
    };
    if let Some(Err(source)) = written {
        proc.stop(Duration::from_secs(1));
        return Err(RunError::Spawn {
            role,
            exe: cfg.exe.clone(),
            source,
        });
    }
    Ok(proc)
}

/// The signal a child gets when the `mimu run` that started it dies (even by SIGKILL):
/// SIGTERM, on which a role stops as on Ctrl-C and removes its shared memory.
const PARENT_DEATH_SIGNAL: libc::c_int = libc::SIGTERM;

/// In the child before exec: ask the kernel for [`PARENT_DEATH_SIGNAL`] when the
/// parent dies, and give up if it died already (between fork and prctl, when the
/// request would never fire: the child then has another parent).
fn die_with_parent(parent: u32) -> std::io::Result<()> {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number and changes only this
    // process's own setting.
    if unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, PARENT_DEATH_SIGNAL as libc::c_ulong) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: getppid has no preconditions.
    if unsafe { libc::getppid() } as u32 != parent {
        return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
    }
    Ok(())
}

/// How often the resident memory of the children is read.
const MEMORY_PERIOD: Duration = Duration::from_secs(1);

/// Watch the children until the publisher has finished and the others followed,
/// reading their resident memory once a second.
pub(crate) fn supervise(
    cfg: &ChainConfig,
    procs: &mut [Proc],
    memory: &mut BTreeMap<String, MemoryTrace>,
) -> Result<(), RunError> {
    let started = Instant::now();
    let warm_up_s = memory::warm_up_s(cfg.duration.map_or(10.0, |d| d.as_secs_f64()));
    let mut next_reading = started + MEMORY_PERIOD;
    let stream = cfg
        .duration
        .unwrap_or(Duration::ZERO)
        .max(Duration::from_secs_f64(
            // Unpaced: assume at least 10^6 samples/s for the watchdog.
            cfg.samples.unwrap_or(0) as f64 / if cfg.rate_hz > 0.0 { cfg.rate_hz } else { 1e6 },
        ));
    let deadline = Instant::now() + stream + cfg.grace;
    loop {
        if signals::stop_requested() {
            for p in procs.iter_mut() {
                p.signal(libc::SIGINT);
            }
            for p in procs.iter_mut() {
                if !p.wait_until(Instant::now() + Duration::from_secs(5)) {
                    p.stop(Duration::from_secs(1));
                }
            }
            return Ok(());
        }
        let mut all_done = true;
        for p in procs.iter_mut() {
            all_done &= p.poll();
            if let Some(e) = p.failure() {
                return Err(e);
            }
        }
        if all_done {
            return Ok(());
        }
        if Instant::now() >= next_reading {
            next_reading += MEMORY_PERIOD;
            let at_s = started.elapsed().as_secs_f64();
            for p in procs.iter_mut() {
                if p.poll() {
                    continue;
                }
                if let Some(r) = memory::read(p.child.id()) {
                    let trace = memory.entry(p.role.to_string()).or_default();
                    trace.push(at_s, warm_up_s, r);
                }
            }
        }
        if Instant::now() >= deadline {
            let role = procs
                .iter_mut()
                .find_map(|p| (!p.poll()).then_some(p.role))
                .unwrap_or("chain");
            return Err(RunError::Timeout { role });
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
