//! The two-host testbed itself (`mimu::testbed`): each host's /dev/shm, /tmp and
//! /run/mimu are its own, the hosts reach each other over the veth pair and nothing
//! else, the link can be cut, and nothing is left after a drop, even after a panic.
//! Needs root: as another user each test says on stderr that it skipped and why
//! (`Hosts::for_test`), and fails instead when `MIMU_TESTBED=require` (`.ci/run`).

use crate::pipeline_common;
use mimu::testbed::Hosts;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn hosts(tag: &str) -> Option<Hosts> {
    Hosts::for_test(tag)
}

/// Run `sh -c script` on a host; its exit code.
fn sh(host: &mimu::testbed::Host, script: &str) -> i32 {
    host.command("sh")
        .args(["-c", script])
        .stdin(Stdio::null())
        .status()
        .unwrap()
        .code()
        .unwrap_or(-1)
}

fn netns_list() -> String {
    let out = Command::new("ip").args(["netns", "list"]).output().unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn alive(pid: u32) -> bool {
    // A zombie is gone for our purpose; the testbed reaps its holders anyway.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| !s.contains(") Z "))
        .unwrap_or(false)
}

#[test]
fn each_host_has_its_own_dev_shm_tmp_and_run_mimu() {
    let _serial = pipeline_common::serial();
    let Some(hosts) = hosts("files") else {
        return;
    };
    let name = format!("mimu-testbed-probe-{}", std::process::id());
    for dir in ["/dev/shm", "/tmp", "/run/mimu"] {
        let path = format!("{dir}/{name}");
        assert_eq!(sh(&hosts.a, &format!("echo on-a > {path}")), 0, "{path}");
        // Another process of host a sees it (the host's processes share it) ...
        assert_eq!(sh(&hosts.a, &format!("test -e {path}")), 0, "{path} on a");
        // ... host b does not, nor the machine itself.
        assert_eq!(sh(&hosts.b, &format!("test -e {path}")), 1, "{path} on b");
        assert!(!std::path::Path::new(&path).exists(), "{path} outside");
        // Read from outside through the holder's root.
        let outside = hosts.a.outside(&path);
        assert_eq!(std::fs::read_to_string(&outside).unwrap(), "on-a\n");
        assert!(!hosts.b.outside(&path).exists());
    }
    // The host's mimu root is private to root, as mimu requires.
    let out = hosts
        .b
        .command("stat")
        .args(["-c", "%a %u", "/run/mimu"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "700 0");
    // Host b's /dev/shm starts empty (the machine's segments are hidden).
    let out = hosts
        .b
        .command("ls")
        .arg("-A")
        .arg("/dev/shm")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "");
}

#[test]
fn the_hosts_reach_each_other_over_tcp_and_nothing_else() {
    let _serial = pipeline_common::serial();
    let Some(hosts) = hosts("net") else {
        return;
    };
    let (a, b) = (&hosts.a, &hosts.b);
    assert_ne!(a.addr(), b.addr());
    // A listener on host b (a socket stays in the namespace it was made in).
    let listener = b
        .in_net(|| TcpListener::bind((b.addr(), 0)))
        .unwrap()
        .unwrap();
    let to: SocketAddr = listener.local_addr().unwrap();
    let server = std::thread::spawn(move || {
        let mut got = Vec::new();
        for _ in 0..2 {
            let (mut s, peer) = listener.accept().unwrap();
            let mut buf = String::new();
            s.read_to_string(&mut buf).unwrap();
            got.push((peer.ip(), buf));
        }
        got
    });
    // From a thread in host a's namespace ...
    a.in_net(|| {
        let mut s = TcpStream::connect_timeout(&to, Duration::from_secs(5)).unwrap();
        s.write_all(b"thread").unwrap();
    })
    .unwrap();
    // ... and from a process of host a.
    let status = a
        .command("bash")
        .args([
            "-c",
            &format!("echo -n process >/dev/tcp/{}/{}", to.ip(), to.port()),
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let got = server.join().unwrap();
    // The bytes went over the pair: host a sent what host b received.
    let (_, a_tx) = a.iface_bytes().unwrap();
    let (b_rx, _) = b.iface_bytes().unwrap();
    assert!(a_tx > 0 && b_rx > 0, "{a_tx} {b_rx}");
    assert_eq!(
        got,
        vec![
            (std::net::IpAddr::V4(a.addr()), "thread".to_string()),
            (std::net::IpAddr::V4(a.addr()), "process".to_string())
        ]
    );
    // The machine's own namespace has no route to the pair's subnet.
    assert!(TcpStream::connect_timeout(&to, Duration::from_millis(300)).is_err());
    // Host a's loopback is up.
    let lo = a
        .in_net(|| TcpListener::bind("127.0.0.1:0").map(|l| l.local_addr().unwrap()))
        .unwrap()
        .unwrap();
    assert!(lo.port() > 0);
}

#[test]
fn a_link_taken_down_blocks_the_hosts_until_it_is_up_again() {
    let _serial = pipeline_common::serial();
    let Some(hosts) = hosts("link") else {
        return;
    };
    let (a, b) = (&hosts.a, &hosts.b);
    let listener = b
        .in_net(|| TcpListener::bind((b.addr(), 0)))
        .unwrap()
        .unwrap();
    listener.set_nonblocking(true).unwrap();
    let to = listener.local_addr().unwrap();
    let connect = |limit: Duration| {
        a.in_net(|| TcpStream::connect_timeout(&to, limit).map(drop))
            .unwrap()
    };
    connect(Duration::from_secs(5)).unwrap();
    hosts.set_link(false).unwrap();
    let err = connect(Duration::from_millis(500)).unwrap_err();
    eprintln!("link down: {err}");
    hosts.set_link(true).unwrap();
    // The carrier comes back within a moment; retry under a watchdog.
    let deadline = Instant::now() + Duration::from_secs(20);
    while connect(Duration::from_millis(500)).is_err() {
        assert!(Instant::now() < deadline, "the link never came back");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn dropping_the_hosts_removes_namespaces_holders_and_processes() {
    let _serial = pipeline_common::serial();
    let Some(hosts) = hosts("drop") else {
        return;
    };
    let names = [hosts.a.name().to_string(), hosts.b.name().to_string()];
    let holders = [hosts.a.holder_pid(), hosts.b.holder_pid()];
    // A process started on host b, never waited for by the caller.
    let mut sleeper = hosts.b.command("sleep").arg("1000").spawn().unwrap();
    let sleeper_pid = sleeper.id();
    // nsenter enters the namespaces after `spawn` returns: wait for it (bounded).
    let deadline = Instant::now() + Duration::from_secs(10);
    while !hosts.b.pids().contains(&sleeper_pid) {
        assert!(Instant::now() < deadline, "nsenter execs the program");
        std::thread::sleep(Duration::from_millis(10));
    }
    let list = netns_list();
    assert!(names.iter().all(|n| list.contains(n.as_str())), "{list}");
    drop(hosts);
    let list = netns_list();
    assert!(names.iter().all(|n| !list.contains(n.as_str())), "{list}");
    assert!(holders.iter().all(|&p| !alive(p)));
    // The sleeper was killed by the drop (our own child: reap it).
    let status = sleeper.wait().unwrap();
    assert!(!status.success());
    assert!(!alive(sleeper_pid));
}

#[test]
fn a_panicking_test_leaves_nothing_behind() {
    let _serial = pipeline_common::serial();
    if hosts("canmake").is_none() {
        return;
    }
    let mut names = Vec::new();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let hosts = hosts("panic").expect("made above");
        names.push(hosts.a.name().to_string());
        names.push(hosts.b.name().to_string());
        panic!("the test failed");
    }));
    assert!(result.is_err());
    let list = netns_list();
    assert_eq!(names.len(), 2);
    assert!(names.iter().all(|n| !list.contains(n.as_str())), "{list}");
}

#[test]
fn two_testbeds_at_once_use_different_names_and_subnets() {
    let _serial = pipeline_common::serial();
    let Some(one) = hosts("para") else {
        return;
    };
    let Some(two) = hosts("para") else {
        return;
    };
    assert_ne!(one.a.name(), two.a.name());
    let net = |h: &Hosts| h.a.addr().octets()[..3].to_vec();
    assert_ne!(net(&one), net(&two));
    // Each pair works on its own.
    for h in [&one, &two] {
        let l =
            h.b.in_net(|| TcpListener::bind((h.b.addr(), 0)))
                .unwrap()
                .unwrap();
        let to = l.local_addr().unwrap();
        h.a.in_net(|| TcpStream::connect_timeout(&to, Duration::from_secs(5)).map(drop))
            .unwrap()
            .unwrap();
    }
}

#[test]
fn namespaces_of_a_killed_run_are_removed_by_the_next_one() {
    let _serial = pipeline_common::serial();
    if hosts("canmake").is_none() {
        return;
    }
    // A pid that no longer exists: a child that has exited and been reaped.
    let mut child = Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let stale = format!("mimu-stale-{dead}-0-a");
    let made = Command::new("ip")
        .args(["netns", "add", &stale])
        .status()
        .unwrap();
    assert!(made.success());
    let Some(hosts) = hosts("after") else {
        return;
    };
    let list = netns_list();
    assert!(!list.contains(&stale), "{list}");
    assert!(list.contains(hosts.a.name()));
}

#[test]
fn a_local_chain_on_one_host_runs_in_its_private_shared_memory() {
    let _serial = pipeline_common::serial();
    use mimu::testbed::chain::{run_chain, unique_instance, ChainPlan, MonitorSide};
    let Some(hosts) = hosts("chain") else {
        return;
    };
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_mimu"));
    let instance = unique_instance("tb-local");
    let mut plan = ChainPlan::new(&exe, &instance, 10_000.0, 1, 5_000);
    plan.monitor = MonitorSide::Local;
    let out = run_chain(&hosts, &plan).unwrap_or_else(|e| panic!("{e}"));
    assert!(out.all_clean(), "{}", out.describe_failures());
    let m = &out.monitor;
    assert_eq!(out.publisher.samples_published, 5_000);
    assert_eq!(m.samples_received + m.samples_lost, 5_000);
    assert_eq!(m.samples_lost, 0);
    assert_eq!(m.verified_samples, 5_000);
    // Nothing of the instance ever reached the machine's own /dev/shm.
    let prefix = format!("mimu_{instance}_");
    let leaked: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(leaked.is_empty(), "{leaked:?}");
}
