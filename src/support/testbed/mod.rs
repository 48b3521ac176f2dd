//! Two hosts on one machine, for tests and benchmarks that cross a network: two
//! network namespaces joined by a veth pair, each with its own `/dev/shm`, `/tmp`
//! and `/run/mimu`, so nothing passes between them but the network.
//!
//! ```text
//!  host a: netns mimu-<tag>-<pid>-<n>-a          host b: netns mimu-<tag>-<pid>-<n>-b
//!   lo up, veth 10.X.Y.1/24  ◀──── veth pair ────▶  veth 10.X.Y.2/24, lo up
//!   /dev/shm, /tmp, /run/mimu: private tmpfs        /dev/shm, /tmp, /run/mimu: private tmpfs
//! ```
//!
//! [`Hosts::new`] creates both (as root), [`Host::command`] gives a
//! [`std::process::Command`] that runs a program on one host, [`Hosts::set_link`] takes
//! the link down and up again, and dropping the [`Hosts`] removes everything, also
//! when the test that made them panics. [`chain`] places the pipeline's roles (and
//! `mimu bridge`, `mimu bridge probe`) on the two hosts for `tests/pipeline/bridge_hosts.rs` and
//! `mimu bench --bridge`.
//!
//! # How it is built
//!
//! - **Network**: `ip netns add` for each host, then `ip link add … netns A type veth
//!   peer … netns B` (the pair never exists in the machine's own namespace), an
//!   address of a /24 of its own per [`Hosts`] (`10.X.Y.1` and `10.X.Y.2`, X and Y
//!   from the process id and a counter, so the tests of one binary and of parallel
//!   runs get different subnets), both ends and both loopbacks up. No route leaves
//!   the pair: a host reaches the other host and nothing else.
//! - **Files**: one holder process per host, started as `ip netns exec NS unshare
//!   --mount --propagation private sh -c 'mount -t tmpfs … /dev/shm; … /tmp; …
//!   /run/mimu; exec sleep infinity'`. Its mount namespace is the host's: the private
//!   tmpfs mounts hide the machine's `/dev/shm`, `/tmp` and `/run/mimu` and each
//!   other's. Every program of the host runs through `nsenter --target HOLDER --mount
//!   --net --wd=CWD -- program`, so all the processes of one host share its
//!   shared memory (iceoryx2 works between them as on one machine) and none sees the
//!   other host's. The rest of the file system (`/work`, the binaries) is shared.
//! - **Environment** of a host's commands: `MIMU_IPC_DIR=/run/mimu` (the host's private
//!   iceoryx2 root, whatever the caller's environment says), `TMPDIR=/tmp` (the host's),
//!   and `MIMU_SHARE_GROUP` removed. Each process gets `PR_SET_PDEATHSIG` = SIGKILL, so
//!   a test killed outright does not leave its roles running.
//! - **Files written inside a host** are read from outside through the holder's root:
//!   [`Host::outside`] maps `/tmp/report.json` to `/proc/<holder>/root/tmp/report.json`.
//! - **Clean-up** ([`Drop`] of [`Hosts`]): every process still in either network
//!   namespace is killed (`ip netns pids`: the holders and whatever the caller started
//!   on the hosts), then `ip netns del` of both; the veth pair and the tmpfs mounts
//!   go with the last process of their namespace. Namespaces left by a process that
//!   was killed before it could clean up (names carry its pid) are removed by the next
//!   [`Hosts::new`] of any process.
//!
//! # Requirements
//!
//! Root (network namespaces and mounts), and `ip` (iproute2), `unshare` and `nsenter`
//! (util-linux) on `PATH`. Without them [`Hosts::new`] returns
//! [`TestbedError::NotRoot`] or [`TestbedError::MissingTool`], which say what to do;
//! it never skips silently.
//!
//! # Example
//!
//! ```no_run
//! use mimu::testbed::Hosts;
//!
//! let hosts = Hosts::new("demo")?;
//! let out = hosts.b.command("sh").args(["-c", "ls /dev/shm | wc -l"]).output()?;
//! assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "0"); // B's /dev/shm is empty
//! hosts.set_link(false)?; // cut the cable
//! hosts.set_link(true)?;
//! drop(hosts); // both namespaces gone
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod chain;

use std::ffi::OsStr;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::Ipv4Addr;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use thiserror::Error;

/// Prefix of every network namespace this module makes.
pub const NETNS_PREFIX: &str = "mimu-";

/// The programs the testbed needs on `PATH`.
pub const TOOLS: [&str; 3] = ["ip", "unshare", "nsenter"];

/// Why the hosts could not be made or changed.
#[derive(Debug, Error)]
pub enum TestbedError {
    /// Not running as root.
    #[error(
        "the two-host testbed needs root (network namespaces, veth pairs and tmpfs mounts); \
         this process runs as uid {euid}: run the test or benchmark as root (e.g. sudo -E)"
    )]
    NotRoot {
        /// The effective user id.
        euid: u32,
    },
    /// A program is not on `PATH`.
    #[error(
        "the two-host testbed needs `{tool}` ({package}), which is not on PATH: install {package}"
    )]
    MissingTool {
        /// The program.
        tool: &'static str,
        /// The package that has it.
        package: &'static str,
    },
    /// A command of the set-up or clean-up failed.
    #[error("`{command}` failed ({status}): {stderr}")]
    Command {
        /// The command line.
        command: String,
        /// Its exit status.
        status: String,
        /// What it wrote on stderr.
        stderr: String,
    },
    /// A command could not be started.
    #[error("starting `{command}`")]
    Spawn {
        /// The command line.
        command: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A host's holder process did not get its mounts ready.
    #[error(
        "host {host}: the holder process (private /dev/shm, /tmp, /run/mimu) failed: {stderr}"
    )]
    Holder {
        /// The host's network namespace.
        host: String,
        /// What the holder wrote on stderr.
        stderr: String,
    },
    /// Entering a host's network namespace from a thread failed.
    #[error("entering the network namespace of host {host}")]
    EnterNet {
        /// The host's network namespace.
        host: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// One of the two hosts.
#[derive(Debug)]
pub struct Host {
    netns: String,
    iface: String,
    addr: Ipv4Addr,
    holder: Option<Child>,
}

impl Host {
    /// The host's network namespace (`ip netns` name).
    pub fn name(&self) -> &str {
        &self.netns
    }

    /// The host's address on the veth pair.
    pub fn addr(&self) -> Ipv4Addr {
        self.addr
    }

    /// The host's end of the veth pair (an interface of its namespace).
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The pid of the host's holder process (whose namespaces the host's commands
    /// enter); 0 once it is gone.
    pub fn holder_pid(&self) -> u32 {
        self.holder.as_ref().map_or(0, Child::id)
    }

    /// A command that runs `program` on this host: in its network and mount
    /// namespaces, with its private `/dev/shm`, `/tmp` and `/run/mimu`, the working
    /// directory of the caller and `program` if it is a path both seen through
    /// `/proc/<caller>/root` (relative paths resolve as outside, even under the
    /// caller's `/tmp`; the host's own `/tmp` is still `/tmp`), the environment of
    /// the module docs, and SIGKILL when the process that spawns it dies. Add arguments,
    /// standard streams and environment as for any [`Command`]; do not call
    /// `current_dir` (the namespaces are entered after it; the caller's directory at
    /// the time of this call is the one used). The spawned [`Child`] is `program`
    /// itself (`nsenter` execs it), so killing it kills the program.
    pub fn command(&self, program: impl AsRef<OsStr>) -> Command {
        let mut c = Command::new("nsenter");
        c.arg("--target")
            .arg(self.holder_pid().to_string())
            .args(["--mount", "--net"]);
        if let Ok(cwd) = std::env::current_dir() {
            let mut wd = std::ffi::OsString::from("--wd=");
            wd.push(callers_path(&cwd).as_os_str());
            c.arg(wd);
        }
        let program = Path::new(program.as_ref());
        let program = if program.components().count() > 1 {
            callers_path(program)
        } else {
            program.to_path_buf() // a name looked up on PATH
        };
        c.arg("--")
            .arg(program)
            .env("MIMU_IPC_DIR", "/run/mimu")
            .env("TMPDIR", "/tmp")
            .env_remove("MIMU_SHARE_GROUP");
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            c.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                Ok(())
            });
        }
        c
    }

    /// The path, seen from outside the host, of the file `inside` seen on the host
    /// (through the holder's root: `/proc/<holder>/root/<inside>`), e.g. to read a
    /// report a role wrote into the host's `/tmp`.
    pub fn outside(&self, inside: impl AsRef<Path>) -> PathBuf {
        let inside = inside.as_ref();
        let rel = inside.strip_prefix("/").unwrap_or(inside);
        PathBuf::from(format!("/proc/{}/root", self.holder_pid())).join(rel)
    }

    /// Run `f` on a thread of this process that has entered the host's network
    /// namespace (sockets it opens are the host's; files are still this process's).
    pub fn in_net<R: Send>(&self, f: impl FnOnce() -> R + Send) -> Result<R, TestbedError> {
        let ns_path = format!("/proc/{}/ns/net", self.holder_pid());
        std::thread::scope(|s| {
            s.spawn(|| {
                let file =
                    std::fs::File::open(&ns_path).map_err(|source| TestbedError::EnterNet {
                        host: self.netns.clone(),
                        source,
                    })?;
                use std::os::fd::AsRawFd;
                // SAFETY: setns on a valid namespace fd; CLONE_NEWNET changes only
                // this thread's network namespace.
                if unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) } != 0 {
                    return Err(TestbedError::EnterNet {
                        host: self.netns.clone(),
                        source: std::io::Error::last_os_error(),
                    });
                }
                Ok(f())
            })
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
        })
    }

    /// Bytes received and sent so far on the host's end of the veth pair (its row of
    /// `/proc/<holder>/net/dev`); `None` if it cannot be read.
    pub fn iface_bytes(&self) -> Option<(u64, u64)> {
        let text = std::fs::read_to_string(format!("/proc/{}/net/dev", self.holder_pid())).ok()?;
        let row = text.lines().find_map(|l| {
            let (name, rest) = l.split_once(':')?;
            (name.trim() == self.iface).then_some(rest)
        })?;
        let fields: Vec<u64> = row
            .split_whitespace()
            .map(|f| f.parse().ok())
            .collect::<Option<_>>()?;
        // Receive: bytes packets errs drop fifo frame compressed multicast; then transmit.
        Some((*fields.first()?, *fields.get(8)?))
    }

    /// The pids of every process in the host's network namespace.
    pub fn pids(&self) -> Vec<u32> {
        ip_quiet(&["netns", "pids", &self.netns])
            .map(|out| {
                out.split_whitespace()
                    .filter_map(|p| p.parse().ok())
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// Two hosts joined by a veth pair (see the module docs). Dropping it removes both.
#[derive(Debug)]
pub struct Hosts {
    /// The first host (`10.X.Y.1`): in the cross-host tests, the sending side.
    pub a: Host,
    /// The second host (`10.X.Y.2`).
    pub b: Host,
    created: Vec<String>,
}

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// `path` (absolute, or relative to the current directory) as a host sees the caller's
/// file: through `/proc/<caller>/root`, the caller's own mount namespace. The host's
/// `/tmp` is its own, so a program or directory of the caller under `/tmp` (a clean
/// clone of the project there) is not at its own path inside the host.
fn callers_path(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        match std::env::current_dir() {
            Ok(cwd) => cwd.join(path),
            Err(_) => return path.to_path_buf(),
        }
    };
    let rel = absolute.strip_prefix("/").unwrap_or(&absolute);
    Path::new("/proc")
        .join(std::process::id().to_string())
        .join("root")
        .join(rel)
}

/// Environment variable that makes [`Hosts::for_test`] fail instead of skip when this
/// user cannot make the hosts: `.ci/run` sets it to `require` (CI runs as root, so a
/// missing testbed there is a failure, never a silent pass).
pub const REQUIRE_ENV: &str = "MIMU_TESTBED";

impl Hosts {
    /// The hosts for a test, or `None` when this user cannot make them (not root, a
    /// tool missing): the test then says on stderr that it skipped and why, unless
    /// [`REQUIRE_ENV`] is `require`, where it panics with the reason. Any other failure
    /// panics.
    pub fn for_test(tag: &str) -> Option<Hosts> {
        match Hosts::new(tag) {
            Ok(hosts) => Some(hosts),
            Err(e @ (TestbedError::NotRoot { .. } | TestbedError::MissingTool { .. }))
                if std::env::var(REQUIRE_ENV).as_deref() != Ok("require") =>
            {
                // Straight to the stderr handle: the test harness captures eprintln!,
                // and a skip must show.
                let _ = writeln!(
                    std::io::stderr(),
                    "SKIPPED {tag} ({REQUIRE_ENV}=require makes this a failure): {e}"
                );
                None
            }
            Err(e) => panic!("{e}"),
        }
    }

    /// Make two hosts for `tag` (letters and digits are kept, at most 12, to name the
    /// namespaces `mimu-<tag>-<pid>-<n>-a` and `…-b`). Needs root and the tools of
    /// [`TOOLS`]; on any failure, whatever was already made is removed.
    pub fn new(tag: &str) -> Result<Hosts, TestbedError> {
        check_requirements()?;
        remove_stale();
        let pid = std::process::id();
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tag: String = tag
            .chars()
            .filter(char::is_ascii_alphanumeric)
            .take(12)
            .collect::<String>()
            .to_ascii_lowercase();
        let tag = if tag.is_empty() { "t".to_string() } else { tag };
        let base = format!("{NETNS_PREFIX}{tag}-{pid}-{n}");
        // A /24 of its own: 10.X.Y.0 with X in 64..=191 from the pid, Y the counter.
        let (x, y) = (64 + (pid % 128) as u8, (n % 256) as u8);
        // Interface names live in the hosts' namespaces only; kept short (≤ 15 bytes).
        let ifbase = format!(
            "mv{}{}",
            radix36(pid % 36u32.pow(5)),
            radix36(n % 36u32.pow(3))
        );
        let mut hosts = Hosts {
            a: Host {
                netns: format!("{base}-a"),
                iface: format!("{ifbase}a"),
                addr: Ipv4Addr::new(10, x, y, 1),
                holder: None,
            },
            b: Host {
                netns: format!("{base}-b"),
                iface: format!("{ifbase}b"),
                addr: Ipv4Addr::new(10, x, y, 2),
                holder: None,
            },
            created: Vec::new(),
        };
        for ns in [hosts.a.netns.clone(), hosts.b.netns.clone()] {
            ip(&["netns", "add", &ns])?;
            hosts.created.push(ns);
        }
        let (a, b) = (&hosts.a, &hosts.b);
        ip(&[
            "link", "add", "name", &a.iface, "netns", &a.netns, "type", "veth", "peer", "name",
            &b.iface, "netns", &b.netns,
        ])?;
        for h in [&hosts.a, &hosts.b] {
            let cidr = format!("{}/24", h.addr);
            ip(&["-n", &h.netns, "addr", "add", &cidr, "dev", &h.iface])?;
            ip(&["-n", &h.netns, "link", "set", &h.iface, "up"])?;
            ip(&["-n", &h.netns, "link", "set", "lo", "up"])?;
        }
        hosts.a.holder = Some(start_holder(&hosts.a.netns)?);
        hosts.b.holder = Some(start_holder(&hosts.b.netns)?);
        Ok(hosts)
    }

    /// Take the link down (`false`) or up again (`true`): `ip link set … down|up` on
    /// host a's end of the pair (host b's end then has no carrier either). While it is
    /// down nothing passes between the hosts.
    pub fn set_link(&self, up: bool) -> Result<(), TestbedError> {
        let state = if up { "up" } else { "down" };
        ip(&["-n", &self.a.netns, "link", "set", &self.a.iface, state])
    }

    /// Both hosts, a then b.
    pub fn both(&self) -> [&Host; 2] {
        [&self.a, &self.b]
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for h in [&mut self.a, &mut self.b] {
            if self.created.contains(&h.netns) {
                for pid in h.pids() {
                    // SAFETY: kill(2) of a process in a namespace this value made.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                }
            }
            if let Some(mut holder) = h.holder.take() {
                let _ = holder.kill();
                let _ = holder.wait();
            }
        }
        for ns in self.created.drain(..) {
            let _ = ip(&["netns", "del", &ns]);
        }
    }
}

fn radix36(mut v: u32) -> String {
    let digits = b"0123456789abcdefghijklmnopqrstuvwxyz";
    let mut out = Vec::new();
    loop {
        out.push(digits[(v % 36) as usize]);
        v /= 36;
        if v == 0 {
            break;
        }
    }
    out.reverse();
    String::from_utf8(out).unwrap_or_default()
}

/// Root and the tools on `PATH`.
pub fn check_requirements() -> Result<(), TestbedError> {
    // SAFETY: geteuid has no failure mode.
    let euid = unsafe { libc::geteuid() };
    if euid != 0 {
        return Err(TestbedError::NotRoot { euid });
    }
    for tool in TOOLS {
        if !on_path(tool) {
            let package = if tool == "ip" {
                "iproute2"
            } else {
                "util-linux"
            };
            return Err(TestbedError::MissingTool { tool, package });
        }
    }
    Ok(())
}

fn on_path(tool: &str) -> bool {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path).any(|d| {
        let p = d.join(tool);
        std::fs::metadata(&p).is_ok_and(|m| {
            use std::os::unix::fs::PermissionsExt;
            m.is_file() && m.permissions().mode() & 0o111 != 0
        })
    })
}

fn ip(args: &[&str]) -> Result<(), TestbedError> {
    ip_quiet(args).map(drop)
}

/// Run `ip ARGS`; its stdout, or the error with its stderr.
fn ip_quiet(args: &[&str]) -> Result<String, TestbedError> {
    let command = format!("ip {}", args.join(" "));
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|source| TestbedError::Spawn {
            command: command.clone(),
            source,
        })?;
    if !out.status.success() {
        return Err(TestbedError::Command {
            command,
            status: out.status.to_string(),
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The holder's script: the private mounts, a line when they are in place, then sleep.
const HOLDER_SCRIPT: &str = "set -e
mount -t tmpfs -o mode=1777 mimu-testbed-shm /dev/shm
mount -t tmpfs -o mode=1777 mimu-testbed-tmp /tmp
mkdir -p -m 0700 /run/mimu
mount -t tmpfs -o mode=0700 mimu-testbed-run /run/mimu
echo ready
exec sleep infinity";

fn start_holder(netns: &str) -> Result<Child, TestbedError> {
    let mut c = Command::new("ip");
    c.args([
        "netns",
        "exec",
        netns,
        "unshare",
        "--mount",
        "--propagation",
        "private",
    ])
    .args(["sh", "-c", HOLDER_SCRIPT])
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        c.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    let mut child = c.spawn().map_err(|source| TestbedError::Spawn {
        command: format!("ip netns exec {netns} unshare --mount … sh -c …"),
        source,
    })?;
    let mut line = String::new();
    let ready = child
        .stdout
        .take()
        .map(|out| BufReader::new(out).read_line(&mut line).is_ok() && line.trim() == "ready")
        .unwrap_or(false);
    if ready {
        return Ok(child);
    }
    let _ = child.kill();
    let _ = child.wait();
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    Err(TestbedError::Holder {
        host: netns.to_string(),
        stderr: stderr.trim().to_string(),
    })
}

/// Remove the namespaces of this module whose process is gone (a test killed before
/// its clean-up): names `mimu-<tag>-<pid>-<n>-a|b` with no process `<pid>`. Anything
/// still in them is killed first.
fn remove_stale() {
    let Ok(list) = ip_quiet(&["netns", "list"]) else {
        return;
    };
    for name in list.lines().filter_map(|l| l.split_whitespace().next()) {
        let Some(pid) = owner_pid(name) else { continue };
        if Path::new(&format!("/proc/{pid}")).exists() {
            continue;
        }
        if let Ok(pids) = ip_quiet(&["netns", "pids", name]) {
            for p in pids
                .split_whitespace()
                .filter_map(|p| p.parse::<i32>().ok())
            {
                // SAFETY: kill(2) of a process left in a namespace of a dead testbed.
                unsafe { libc::kill(p, libc::SIGKILL) };
            }
        }
        let _ = ip(&["netns", "del", name]);
    }
}

/// The pid in a name `mimu-<tag>-<pid>-<n>-a|b`, if the name has that form.
fn owner_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(NETNS_PREFIX)?;
    let mut parts = rest.rsplitn(4, '-');
    let side = parts.next()?;
    let n = parts.next()?;
    let pid = parts.next()?;
    let tag = parts.next()?;
    let ok = matches!(side, "a" | "b")
        && n.parse::<u32>().is_ok()
        && !tag.is_empty()
        && tag.chars().all(|c| c.is_ascii_alphanumeric());
    ok.then(|| pid.parse().ok()).flatten()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_names_are_recognised_by_their_pid() {
        assert_eq!(owner_pid("mimu-bridge-4242-0-a"), Some(4242));
        assert_eq!(owner_pid("mimu-x1-7-13-b"), Some(7));
        // Not ours: another side, no counter, another prefix, a tag with a dash.
        assert_eq!(owner_pid("mimu-bridge-4242-0-c"), None);
        assert_eq!(owner_pid("mimu-bridge-4242-a"), None);
        assert_eq!(owner_pid("other-bridge-4242-0-a"), None);
        assert_eq!(owner_pid("mimu-my-tag-4242-0-a"), None);
    }

    #[test]
    fn interface_names_fit_the_kernel_limit() {
        let longest = format!(
            "mv{}{}a",
            radix36(36u32.pow(5) - 1),
            radix36(36u32.pow(3) - 1)
        );
        assert!(longest.len() <= 15, "{longest}");
        assert_eq!(radix36(0), "0");
        assert_eq!(radix36(36), "10");
    }
}
