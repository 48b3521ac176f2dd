//! Helpers of the pipeline tests: unique instance names, child processes that are
//! killed if a test fails, watchdog waits, and the check that nothing of an instance
//! is left in shared memory.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The `mimu` binary under test.
pub fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mimu"))
}

/// An instance name no other test (or test run) uses.
pub fn instance(tag: &str) -> String {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    format!(
        "t{}-{tag}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// A child process that is killed when dropped (a failing test leaves nothing).
pub struct Kid {
    pub name: String,
    pub child: Child,
    pub stderr: PathBuf,
    pub status: Option<ExitStatus>,
}

impl Kid {
    /// Start `mimu <args>` with stderr to a file in `dir`.
    pub fn spawn(dir: &Path, name: &str, args: &[&str]) -> Kid {
        let stderr = dir.join(format!("{name}.stderr"));
        let file = std::fs::File::create(&stderr).unwrap();
        let child = Command::new(exe())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .unwrap();
        Kid {
            name: name.to_string(),
            child,
            stderr,
            status: None,
        }
    }

    /// Wait for the exit, at most `limit` (a watchdog against hangs, not a speed
    /// check); panics with the child's stderr on a timeout or a failure.
    pub fn wait_ok(&mut self, limit: Duration) {
        self.wait_exit(limit, 0);
    }

    /// As [`Kid::wait_ok`], but the exit code must be `code` (3: the stream had
    /// faults, which the role reported).
    pub fn wait_exit(&mut self, limit: Duration, code: i32) {
        let deadline = Instant::now() + limit;
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                self.status = Some(s);
                break;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "{} hung (watchdog {limit:?}); stderr:\n{}",
                    self.name,
                    std::fs::read_to_string(&self.stderr).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(
            self.status.unwrap().code() == Some(code),
            "{} did not exit with {code} ({:?}); stderr:\n{}",
            self.name,
            self.status,
            std::fs::read_to_string(&self.stderr).unwrap_or_default()
        );
    }

    /// SIGKILL now.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
    }

    /// Send a signal.
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own unreaped child.
        unsafe { libc::kill(self.child.id() as i32, sig) };
    }
}

impl Drop for Kid {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Clean an instance as the orchestrator does after a chain, and check that none of
/// its files is left in /dev/shm or /tmp/iceoryx2.
pub fn assert_no_leftovers(instance: &str) {
    mimu::pipeline::service::cleanup_dead_nodes(instance).unwrap();
    mimu::pipeline::service::remove_instance_domain(instance).unwrap();
    let left = mimu::pipeline::service::leftover_files(instance);
    assert!(left.is_empty(), "files left of {instance}: {left:?}");
}

/// The path of a file in tests/golden/.
pub fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name)
}

/// Cleans an instance when dropped, so a failing test leaves nothing in shared memory
/// either. Declare it before the instance's `Kid`s (locals drop in reverse order).
pub struct Cleanup(pub String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        let _ = mimu::pipeline::service::cleanup_dead_nodes(&self.0);
        let _ = mimu::pipeline::service::remove_instance_domain(&self.0);
    }
}
