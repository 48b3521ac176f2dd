//! Liveness (issue 11, "Crashes and liveness"): the children of a killed `mimu run`
//! die with it, and a publisher waiting for subscribers that never come says so and,
//! with a timeout, gives up non-zero.

use crate::pipeline_common;

use pipeline_common::{assert_no_leftovers, instance, wait_until, Cleanup, Kid};
use std::time::{Duration, Instant};

const WATCHDOG: Duration = Duration::from_secs(60);

/// Pids of the live (not zombie) processes whose parent is `parent`.
fn children_of(parent: u32) -> Vec<u32> {
    let mut kids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if let Some((ppid, state)) = ppid_and_state(pid) {
            if ppid == parent && state != 'Z' {
                kids.push(pid);
            }
        }
    }
    kids
}

/// `(ppid, state)` from /proc/PID/stat (`None`: gone).
fn ppid_and_state(pid: u32) -> Option<(u32, char)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) state ppid ...": comm may hold spaces, so split after the last ')'.
    let rest = &stat[stat.rfind(')')? + 2..];
    let mut fields = rest.split(' ');
    let state = fields.next()?.chars().next()?;
    let ppid = fields.next()?.parse().ok()?;
    Some((ppid, state))
}

fn alive(pid: u32) -> bool {
    ppid_and_state(pid).is_some_and(|(_, state)| state != 'Z')
}

/// Defect: a `mimu run` killed with SIGKILL left its publisher, compensator and monitor
/// running (to the end of the stream, or forever for a monitor without an end marker).
/// Now they get SIGTERM from the kernel when it dies and stop, and the instance's
/// shared memory can be cleaned.
#[test]
fn the_children_of_a_killed_run_die_with_it() {
    let _serial = pipeline_common::serial();
    let prefix = instance("orphans");
    let inst = format!("{prefix}-direct");
    let _cleanup = Cleanup(inst.clone());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut run = Kid::spawn(
        dir.path(),
        "run",
        &[
            "run",
            "--methods",
            "direct",
            "--duration",
            "120",
            "--instance",
            &prefix,
            "--out-dir",
            out.to_str().unwrap(),
        ],
    );
    let pid = run.child.id();
    // Both data segments exist once the publisher and the compensator have set up.
    wait_until(
        WATCHDOG,
        "the three children and both data segments",
        || {
            children_of(pid).len() == 3
                && mimu::pipeline::service::leftover_files(&inst)
                    .iter()
                    .filter(|f| f.extension().is_some_and(|e| e == "data"))
                    .count()
                    == 2
        },
    );
    let kids = children_of(pid);
    assert_eq!(kids.len(), 3, "{kids:?}");
    run.kill(); // SIGKILL: no handler runs in the orchestrator
    let killed = Instant::now();
    wait_until(
        Duration::from_secs(20),
        "the orphaned children to exit",
        || kids.iter().all(|&k| !alive(k)),
    );
    eprintln!("children gone {:?} after the SIGKILL", killed.elapsed());
    assert_no_leftovers(&inst);
}

/// Defect: a publisher waiting for subscribers that never come said so once and then
/// nothing (and its error counted the raw service only). Now it says every few seconds
/// what it waits for and how many are there, and with `--wait-timeout` exits 1 naming
/// them.
#[test]
fn a_publisher_without_its_subscribers_says_so_and_gives_up_non_zero() {
    let _serial = pipeline_common::serial();
    let inst = instance("lonely");
    let _cleanup = Cleanup(inst.clone());
    let dir = tempfile::tempdir().unwrap();
    // One of the two subscribers it waits for.
    let services = mimu::pipeline::service::Services::open(&inst, "test").unwrap();
    let subscriber = services.raw_subscriber().unwrap();
    let mut publisher = Kid::spawn(
        dir.path(),
        "publisher",
        &[
            "publish",
            "--instance",
            &inst,
            "--no-pin",
            "--wait-timeout",
            "6",
        ],
    );
    publisher.wait_exit(WATCHDOG, pipeline_common::ERROR);
    let err = publisher.stderr_text();
    let raw = mimu::wire::raw_service_name(&inst);
    let waiting = format!("2 subscriber(s) on {raw} (1 present)");
    assert!(
        err.contains(&format!("still waiting for {waiting}")),
        "{err}"
    );
    assert!(err.contains("giving up after 6 s"), "{err}");
    assert!(
        err.contains("error: no stream: waited") && err.contains(&waiting),
        "{err}"
    );
    assert!(
        err.contains("wait for fewer subscribers (--instance, --wait-subscribers)"),
        "{err}"
    );
    drop(subscriber);
    drop(services);
    assert_no_leftovers(&inst);
}
