//! A second local user against root's instance (issue 11, "Other local users"): it can
//! neither read it, inject into it nor block it, and a planted root directory is
//! refused by name. Each test creates its own user with `useradd` and removes it with
//! `userdel -r`; the attacker's commands run through `runuser -u USER --`. Skipped,
//! with the reason printed, when not run as root or without useradd/runuser.

use crate::pipeline_common;

use mimu::pipeline::ipc_root;
use mimu::pipeline::service::{self, Services};
use pipeline_common::{exe, instance, Cleanup};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;

/// useradd and userdel lock /etc/passwd: one test at a time.
static USERS: Mutex<()> = Mutex::new(());

/// A local user that exists while this lives.
struct SecondUser {
    name: String,
    uid: u32,
}

impl SecondUser {
    /// Create the user, or say why the test cannot run here.
    fn create(tag: &str) -> Result<Self, String> {
        if ipc_root::euid() != 0 {
            return Err("not running as root (useradd needs it)".into());
        }
        for tool in ["useradd", "userdel", "runuser"] {
            let found = Command::new("sh")
                .args(["-c", &format!("command -v {tool}")])
                .stdout(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if !found {
                return Err(format!("{tool} is not installed"));
            }
        }
        let name = format!("mimusec{}{tag}", std::process::id() % 100_000);
        let out = Command::new("useradd")
            .args(["--no-create-home", "--shell", "/bin/sh", &name])
            .output()
            .map_err(|e| format!("useradd: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "useradd {name} failed: {}",
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let id = Command::new("id").args(["-u", &name]).output().unwrap();
        let uid = String::from_utf8_lossy(&id.stdout).trim().parse().unwrap();
        Ok(Self { name, uid })
    }

    /// Run `program args` as this user, with a clean mimu environment, from `/`.
    fn run(&self, program: &str, args: &[&str], env: &[(&str, &str)]) -> Output {
        let mut cmd = Command::new("runuser");
        cmd.args(["-u", &self.name, "--", program])
            .args(args)
            .env_remove(ipc_root::IPC_DIR_ENV)
            .env_remove(ipc_root::SHARE_GROUP_ENV)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("RUST_LOG")
            .current_dir("/")
            .stdin(Stdio::null());
        for (k, v) in env {
            cmd.env(k, v);
        }
        cmd.output().unwrap()
    }

    /// `sh -c script` as this user.
    fn sh(&self, script: &str) -> Output {
        self.run("/bin/sh", &["-c", script], &[])
    }

    /// `mimu args` as this user.
    fn mimu(&self, args: &[&str], env: &[(&str, &str)]) -> Output {
        self.run(exe().to_str().unwrap(), args, env)
    }
}

impl Drop for SecondUser {
    fn drop(&mut self) {
        // The user's own private directory (its mimu runs made it).
        let _ = std::fs::remove_dir_all(format!("/tmp/mimu-{}", self.uid));
        let _ = Command::new("userdel")
            .args(["-r", &self.name])
            .stderr(Stdio::null())
            .status();
    }
}

/// The user for one test, or `None` after printing why the test is skipped.
fn second_user(tag: &str) -> Option<(SecondUser, std::sync::MutexGuard<'static, ()>)> {
    let guard = USERS.lock().unwrap_or_else(|e| e.into_inner());
    match SecondUser::create(tag) {
        Ok(u) => Some((u, guard)),
        Err(why) => {
            eprintln!("skipped: {why}");
            None
        }
    }
}

fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The instance's files in /dev/shm now.
fn shm_files(inst: &str) -> Vec<PathBuf> {
    let prefix = mimu::wire::file_prefix(inst);
    std::fs::read_dir(ipc_root::SHM_DIR)
        .unwrap()
        .flatten()
        .filter(|e| ipc_root::is_instance_shm_name(&e.file_name().to_string_lossy(), &prefix))
        .map(|e| e.path())
        .collect()
}

/// The file name the node counter of `inst` has in /dev/shm: learnt from a throw-away
/// instance, so the test does not hard-code iceoryx2's type hash or version.
fn node_counter_name(inst: &str) -> String {
    let probe = instance("counter");
    let _cleanup = Cleanup(probe.clone());
    let name = {
        let _node = Services::open(&probe, "probe").unwrap();
        let files = shm_files(&probe);
        let counter = files
            .iter()
            .find(|p| p.to_string_lossy().ends_with(".global_mgmt"))
            .unwrap_or_else(|| panic!("no node counter among {files:?}"));
        counter.file_name().unwrap().to_string_lossy().into_owned()
    };
    name.replacen(
        &mimu::wire::file_prefix(&probe),
        &mimu::wire::file_prefix(inst),
        1,
    )
}

/// Reading: the instance's segments in /dev/shm are 0600 (the node counter included,
/// which iceoryx2 made 0666), its root directory is closed, and a `mimu monitor` of
/// the same instance run by the other user is refused instead of receiving.
#[test]
fn another_user_cannot_read_the_instance() {
    let _serial = pipeline_common::serial();
    let Some((user, _lock)) = second_user("r") else {
        return;
    };
    let inst = instance("secread");
    let _cleanup = Cleanup(inst.clone());
    let services = Services::open(&inst, "victim").unwrap();
    let _publisher = services.raw_publisher().unwrap();
    let files = shm_files(&inst);
    assert!(files.len() >= 2, "too few files of {inst}: {files:?}");
    for f in &files {
        let mode = std::fs::symlink_metadata(f).unwrap().mode() & 0o777;
        // The defect: the node counter was 0666.
        assert_eq!(mode, 0o600, "{} has mode {mode:o}", f.display());
        let out = user.sh(&format!("cat '{}' > /dev/null", f.display()));
        assert!(
            !out.status.success(),
            "read {}: {}",
            f.display(),
            text(&out)
        );
    }
    let root = ipc_root::choose().unwrap().path;
    let facts = ipc_root::dir_facts(&root).unwrap();
    assert_eq!((facts.mode, facts.uid), (0o700, 0), "{}", root.display());
    let out = user.sh(&format!("ls '{}'", root.display()));
    assert!(
        !out.status.success(),
        "listed {}: {}",
        root.display(),
        text(&out)
    );
    let out = user.mimu(
        &["monitor", "--instance", &inst, "--quiet", "--no-pin"],
        &[],
    );
    assert!(!out.status.success(), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("belongs to uid 0 (root)") && err.contains("/dev/shm/"),
        "{}",
        text(&out)
    );
    // Pointed at root's directory, the other user is refused there too.
    let out = user.mimu(
        &["monitor", "--instance", &inst, "--quiet", "--no-pin"],
        &[(ipc_root::IPC_DIR_ENV, root.to_str().unwrap())],
    );
    assert!(!out.status.success(), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("belongs to uid 0 (root)"),
        "{}",
        text(&out)
    );
}

/// Injecting: the other user's `mimu publish` into root's instance fails, writing into
/// the segments directly fails, and root's subscriber receives nothing.
#[test]
fn another_user_cannot_inject_into_the_instance() {
    let _serial = pipeline_common::serial();
    let Some((user, _lock)) = second_user("i") else {
        return;
    };
    let inst = instance("secinject");
    let _cleanup = Cleanup(inst.clone());
    let services = Services::open(&inst, "victim").unwrap();
    let subscriber = services.raw_subscriber().unwrap();
    let publish = [
        "publish",
        "--instance",
        &inst,
        "--samples",
        "100",
        "--wait-subscribers",
        "0",
        "--quiet",
        "--no-pin",
    ];
    let out = user.mimu(&publish, &[]);
    assert!(!out.status.success(), "{}", text(&out));
    for f in shm_files(&inst) {
        let out = user.sh(&format!("printf x >> '{}'", f.display()));
        assert!(
            !out.status.success(),
            "wrote {}: {}",
            f.display(),
            text(&out)
        );
    }
    assert!(
        subscriber.receive().unwrap().is_none(),
        "root's subscriber received a batch of the other user"
    );
    drop(subscriber);
    drop(services);
}

/// Blocking: the other user plants the node counter under the instance's predictable
/// name (an empty file, then a symlink) before root starts it, and tries to truncate
/// it while the instance runs. Before, every role then failed with
/// `UnableToGenerateUniqueNodeId`; now root's roles start and a second role still
/// joins.
#[test]
fn another_user_cannot_block_the_instance() {
    let _serial = pipeline_common::serial();
    let Some((user, _lock)) = second_user("b") else {
        return;
    };
    let inst = instance("secblock");
    let _cleanup = Cleanup(inst.clone());
    let counter = Path::new(ipc_root::SHM_DIR).join(node_counter_name(&inst));
    let c = counter.display();
    for plant in [
        format!("umask 0; : > '{c}'"),
        format!("ln -s /etc/passwd '{c}'"),
    ] {
        let out = user.sh(&plant);
        assert!(out.status.success(), "{plant}: {}", text(&out));
        assert_eq!(std::fs::symlink_metadata(&counter).unwrap().uid(), user.uid);
        let first =
            Services::open(&inst, "victim").unwrap_or_else(|e| panic!("after `{plant}`: {e}"));
        let meta = std::fs::symlink_metadata(&counter).unwrap();
        assert_eq!((meta.uid(), meta.mode() & 0o777), (0, 0o600), "{c}");
        let out = user.sh(&format!(": > '{c}'"));
        assert!(!out.status.success(), "truncated {c}: {}", text(&out));
        let second = Services::open(&inst, "second").expect("a second role joins");
        drop(second);
        drop(first);
        service::cleanup_dead_nodes(&inst).unwrap();
        service::remove_instance_domain(&inst).unwrap();
    }
    assert!(std::fs::read_to_string("/etc/passwd")
        .unwrap()
        .contains(&user.name));
}

/// A root directory planted by the other user (a symlink to its own directory, or a
/// directory it owns) is refused by name, and nothing is written through it.
#[test]
fn a_planted_root_directory_is_refused_by_name() {
    let _serial = pipeline_common::serial();
    let Some((user, _lock)) = second_user("d") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    let target = tmp.path().join("theirs");
    let link = tmp.path().join("link");
    let out = user.sh(&format!(
        "mkdir -m 777 '{}' && ln -s '{}' '{}'",
        target.display(),
        target.display(),
        link.display()
    ));
    assert!(out.status.success(), "{}", text(&out));
    let inst = instance("secdir");
    for (dir, says) in [
        (&link, "is a symbolic link".to_string()),
        (&target, format!("belongs to uid {}", user.uid)),
    ] {
        let out = Command::new(exe())
            .args(["monitor", "--instance", &inst, "--quiet", "--no-pin"])
            .env(ipc_root::IPC_DIR_ENV, dir)
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&dir.display().to_string()) && err.contains(&says),
            "{}",
            text(&out)
        );
    }
    assert_eq!(std::fs::read_dir(&target).unwrap().count(), 0);
    assert!(shm_files(&inst).is_empty());
}

/// An empty node counter (truncated): iceoryx2 0.10 waited on it forever, so every
/// new role of the instance hung. Now it is removed and the role starts. (Runs as
/// any user: the counter is this user's own.)
#[test]
fn an_empty_node_counter_no_longer_hangs_a_role() {
    let _serial = pipeline_common::serial();
    let inst = instance("secempty");
    let _cleanup = Cleanup(inst.clone());
    let counter = Path::new(ipc_root::SHM_DIR).join(node_counter_name(&inst));
    std::fs::write(&counter, b"").unwrap();
    let role = Services::open(&inst, "victim").expect("the empty counter is replaced");
    assert_eq!(std::fs::metadata(&counter).unwrap().len(), 16);
    drop(role);
}

/// The hint of a node that cannot be numbered: it named `/tmp/iceoryx2`, while the
/// node counter at fault is in /dev/shm. (A counter of another iceoryx2 version, or
/// garbage; runs as any user: it is this user's own, so it is not reclaimed.)
#[test]
fn a_broken_node_counter_is_named_where_it_is() {
    let _serial = pipeline_common::serial();
    let inst = instance("seccounter");
    let _cleanup = Cleanup(inst.clone());
    let counter = Path::new(ipc_root::SHM_DIR).join(node_counter_name(&inst));
    std::fs::write(&counter, [0xff; 16]).unwrap();
    let e = Services::open(&inst, "victim")
        .err()
        .expect("a garbage counter fails");
    let _ = std::fs::remove_file(&counter);
    let msg = e.to_string();
    assert!(
        msg.contains("UnableToGenerateUniqueNodeId")
            && msg.contains(&format!("/dev/shm/{}", mimu::wire::file_prefix(&inst)))
            && msg.contains("global_mgmt")
            && !msg.contains("/tmp/iceoryx2"),
        "{msg}"
    );
}
