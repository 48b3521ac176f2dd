//! Room for clients is a setting: `MIMU_CLIENTS=N` in the environment of the role
//! that creates an instance gives each service `3 + N` subscribers; a later role that
//! asks for more is refused with what to do, and a bad value is named.

use crate::pipeline_common;

use mimu::client::{CorrectedSubscriber, OpenSubscriberError};
use mimu::pipeline::service::Services;
use pipeline_common::{exe, instance, wait_until, Cleanup};
use std::process::{Command, Stdio};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(60);

fn mimu(args: &[&str], clients: &str) -> Command {
    let mut c = Command::new(exe());
    c.args(args)
        .env("MIMU_CLIENTS", clients)
        .stdin(Stdio::null());
    c
}

#[test]
fn an_instance_created_with_room_for_4_clients_takes_7_subscribers_and_refuses_more() {
    let _serial = pipeline_common::serial();
    let inst = instance("room");
    let _cleanup = Cleanup(inst.clone());
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("compensator.stderr");
    let mut compensator = mimu(
        &[
            "compensate",
            "--instance",
            &inst,
            "--no-pin",
            "--wait",
            "event",
        ],
        "4",
    )
    .stdout(Stdio::null())
    .stderr(std::fs::File::create(&log).unwrap())
    .spawn()
    .unwrap();
    // The compensator creates the instance (it says what it waits for once it has).
    wait_until(WATCHDOG, "the compensator's services", || {
        std::fs::read_to_string(&log).is_ok_and(|t| t.contains("waiting for the raw stream"))
    });
    let probe = Services::open(&inst, "probe").unwrap();
    assert_eq!(probe.corrected_room(), 7);
    let clients: Vec<_> = (0..7)
        .map(|_| CorrectedSubscriber::open(&inst).unwrap())
        .collect();
    assert!(matches!(
        CorrectedSubscriber::open(&inst),
        Err(OpenSubscriberError::NoRoom { max: 7, .. })
    ));
    drop(clients);
    // A role asking for more room than the instance was made with: refused, saying why.
    let out = mimu(&["monitor", "--instance", &inst, "--no-pin"], "6")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("start every role with the same MIMU_CLIENTS"),
        "{err}"
    );
    drop(probe);
    // SAFETY: our own child.
    unsafe { libc::kill(compensator.id() as i32, libc::SIGINT) };
    assert!(compensator.wait().unwrap().success());
}

#[test]
fn a_bad_room_setting_is_named() {
    let out = mimu(
        &["compensate", "--instance", &instance("badroom"), "--no-pin"],
        "many",
    )
    .output()
    .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("MIMU_CLIENTS must be a whole number 0 ..= 12"),
        "{err}"
    );
}
