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
    pub stdout: PathBuf,
    pub status: Option<ExitStatus>,
}

impl Kid {
    /// Start `mimu <args>` with stdout and stderr to files in `dir`.
    pub fn spawn(dir: &Path, name: &str, args: &[&str]) -> Kid {
        let stderr = dir.join(format!("{name}.stderr"));
        let stdout = dir.join(format!("{name}.stdout"));
        let child = Command::new(exe())
            .args(args)
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).unwrap())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .unwrap();
        Kid {
            name: name.to_string(),
            child,
            stderr,
            stdout,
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
/// its files is left in /dev/shm or in this user's iceoryx2 root
/// (`mimu::pipeline::ipc_root`, e.g. /run/mimu for root).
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

/// Exit codes documented in `mimu --help`.
pub const ERROR: i32 = 1;
/// clap's usage error: unknown flag, out-of-range value.
pub const USAGE: i32 = 2;
/// The stream ran with faults (lost, out-of-order or mismatched samples).
pub const LOSS: i32 = 3;

/// One refused command line: the arguments, the exit code and a fragment of stderr.
pub struct Refusal {
    pub args: Vec<String>,
    pub code: i32,
    pub fragment: String,
    /// The fragment must appear exactly once (a cause printed once, not twice).
    pub once: bool,
}

/// A row: `mimu <args>` exits with `code` and says `fragment` on stderr.
pub fn refusal(args: &[&str], code: i32, fragment: &str) -> Refusal {
    Refusal {
        args: args.iter().map(|s| s.to_string()).collect(),
        code,
        fragment: fragment.to_string(),
        once: false,
    }
}

impl Refusal {
    /// The fragment must appear exactly once.
    pub fn once(self) -> Self {
        Self { once: true, ..self }
    }
}

/// Run each row in a fresh, empty directory that is also its TMPDIR, and collect every
/// failing row: a wrong exit code, the fragment missing (or repeated), a panic, a
/// "waiting for" line (a refusal comes before any service is opened), or anything
/// left in the directory (such as a `mimu-run-*` directory).
pub fn check_refusals(rows: &[Refusal]) {
    let mut failures = Vec::new();
    for row in rows {
        let dir = tempfile::tempdir().unwrap();
        let o = Command::new(exe())
            .args(&row.args)
            .current_dir(dir.path())
            .env("TMPDIR", dir.path())
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let count = err.matches(row.fragment.as_str()).count();
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        let mut wrong = Vec::new();
        if o.status.code() != Some(row.code) {
            wrong.push(format!("exit {:?}, want {}", o.status.code(), row.code));
        }
        if count == 0 || (row.once && count > 1) {
            wrong.push(format!("`{}` found {count} time(s)", row.fragment));
        }
        if err.contains("panicked") {
            wrong.push("panicked".into());
        }
        if err.contains("waiting for") {
            wrong.push("waited before refusing".into());
        }
        if !left.is_empty() {
            wrong.push(format!("left {left:?} behind"));
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "mimu {:?}: {}\n--- stderr\n{err}",
                row.args,
                wrong.join("; ")
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Poll `f` every 10 ms until it is true; panics after `limit` (a watchdog against
/// hangs, not a speed check), naming `what` it waited for.
pub fn wait_until(limit: Duration, what: &str, mut f: impl FnMut() -> bool) {
    let deadline = Instant::now() + limit;
    while !f() {
        assert!(
            Instant::now() < deadline,
            "never: {what} (watchdog {limit:?})"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

impl Kid {
    /// What the child wrote to stderr so far.
    pub fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// What the child wrote to stdout so far.
    pub fn stdout_text(&self) -> String {
        std::fs::read_to_string(&self.stdout).unwrap_or_default()
    }

    /// Whether the child has not exited yet.
    pub fn running(&mut self) -> bool {
        self.status.is_none() && self.child.try_wait().unwrap().is_none()
    }
}

/// The `mimu` arguments as `&str`s.
pub fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Hold this while a test runs role processes: the tests of one binary run on
/// parallel threads, and two chains at once on a loaded 2-core machine lose samples.
/// Re-entrant on the test's thread (a test that holds it may call a helper, such as
/// [`replay_through_compensator`], that takes it too); a failed test that held it
/// does not block the others.
pub fn serial() -> Serial {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    if HOLDS_SERIAL.get() {
        return Serial(None);
    }
    let guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    HOLDS_SERIAL.set(true);
    Serial(Some(guard))
}

thread_local! {
    /// Whether this thread holds [`serial`]'s lock.
    static HOLDS_SERIAL: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// [`serial`]'s hold: the lock, or nothing where this thread held it already.
pub struct Serial(Option<std::sync::MutexGuard<'static, ()>>);

impl Drop for Serial {
    fn drop(&mut self) {
        if self.0.is_some() {
            HOLDS_SERIAL.set(false);
        }
    }
}

/// `mimu <role> --instance <instance> --no-pin [--wait event] <extra>`: the roles of
/// these tests never pin and never spin.
pub fn role_args(role: &str, instance: &str, extra: &[&str]) -> Vec<String> {
    let mut a = vec![role, "--instance", instance, "--no-pin"];
    if role != "publish" {
        a.extend(["--wait", "event"]);
    }
    a.extend(extra);
    a.into_iter().map(String::from).collect()
}

/// Start a role (see [`role_args`]).
pub fn spawn_role(dir: &Path, name: &str, role: &str, instance: &str, extra: &[&str]) -> Kid {
    Kid::spawn(dir, name, &strs(&role_args(role, instance, extra)))
}

/// Receive corrected samples as an extra client until sequence number `upto` has
/// passed (or the watchdog fires).
pub fn wait_for_sequence(services: &mimu::pipeline::service::Services, upto: u64) {
    let sub = services.corrected_subscriber().unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        while let Ok(Some(s)) = sub.receive() {
            let h = s.payload().header;
            if h.first_seq >= upto {
                return;
            }
        }
        assert!(Instant::now() < deadline, "stream never reached {upto}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// One corrected sample as a client received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    pub seq: u64,
    pub sample_ns: u64,
    pub flags: u32,
    pub gyro: [f32; 3],
    pub accel: [f32; 3],
}

/// Receive every corrected sample until the end-of-stream marker (whose `first_seq`
/// must equal the samples received), or panic after `limit`.
pub fn receive_until_end(
    sub: &mimu::pipeline::service::CorrectedSubscriberPort,
    limit: Duration,
) -> Vec<Received> {
    let mut rows = Vec::new();
    let deadline = Instant::now() + limit;
    loop {
        while let Ok(Some(s)) = sub.receive() {
            let b = s.payload();
            let h = b.header;
            if h.flags & mimu::wire::FLAG_END_OF_STREAM != 0 {
                assert_eq!(h.first_seq, rows.len() as u64, "end marker's count");
                return rows;
            }
            for i in 0..h.count as usize {
                rows.push(Received {
                    seq: h.first_seq + i as u64,
                    sample_ns: b.sample_ns[i],
                    flags: h.flags,
                    gyro: std::array::from_fn(|k| b.gyro_rad_s[k][i]),
                    accel: std::array::from_fn(|k| b.accel_m_s2[k][i]),
                });
            }
        }
        assert!(
            Instant::now() < deadline,
            "no end of stream (watchdog {limit:?})"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Replay `log` with `publish_extra` through `mimu compensate` (the golden
/// coefficients, direct method) to a client; the corrected samples, the publisher's
/// summary and the publisher's wall time.
pub fn replay_through_compensator(
    log: &Path,
    publish_extra: &[&str],
) -> (
    Vec<Received>,
    mimu::pipeline::summary::PublisherSummary,
    Duration,
) {
    replay_through_compensator_with(log, &golden("coefficients.toml"), publish_extra)
}

/// The shipped coefficients for SI input (`[input] units = "si"`), for replays of
/// EuRoC CSVs and MCAP files.
pub fn identity_si() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/identity-si.toml")
}

/// [`replay_through_compensator`] with the coefficient file `coeffs`.
pub fn replay_through_compensator_with(
    log: &Path,
    coeffs: &Path,
    publish_extra: &[&str],
) -> (
    Vec<Received>,
    mimu::pipeline::summary::PublisherSummary,
    Duration,
) {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = instance("replay");
    let _cleanup = Cleanup(inst.clone());
    let services = mimu::pipeline::service::Services::open(&inst, "replay-client").unwrap();
    let sub = services.corrected_subscriber().unwrap();
    let mut compensator = spawn_role(
        dir.path(),
        "compensator",
        "compensate",
        &inst,
        &["--coeffs", coeffs.to_str().unwrap(), "--quiet"],
    );
    let summary = dir.path().join("publisher.json");
    let mut extra = vec![
        "--replay",
        log.to_str().unwrap(),
        "--wait-subscribers",
        "1",
        "--wait-timeout",
        "30",
        "--summary",
        summary.to_str().unwrap(),
        "--quiet",
    ];
    extra.extend(publish_extra);
    let started = std::time::Instant::now();
    let mut publisher = spawn_role(dir.path(), "publisher", "publish", &inst, &extra);
    let rows = receive_until_end(&sub, Duration::from_secs(120));
    publisher.wait_ok(Duration::from_secs(60));
    let wall = started.elapsed();
    compensator.wait_ok(Duration::from_secs(30));
    drop(sub);
    let summary: mimu::pipeline::summary::PublisherSummary =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    (rows, summary, wall)
}

/// Asserts that `summary` lists a fault `is` accepts (a typed match on the
/// [`Fault`](mimu::pipeline::fault::Fault), not on its sentence); on failure prints
/// the faults and `what` was looked for.
pub fn assert_fault(
    summary: &impl mimu::pipeline::summary::StreamFaults,
    what: &str,
    is: impl Fn(&mimu::pipeline::fault::Fault) -> bool,
) {
    let faults = summary.fault_list();
    assert!(faults.iter().any(is), "no {what} among {faults:#?}");
}
