//! Room in `/dev/shm` (issue 11, "Crashes and liveness"): a role refuses to start with
//! the figure still needed, never dies of SIGBUS. Each case runs in a private mount
//! namespace with a small tmpfs on /dev/shm (`unshare --mount`, root only; skipped with
//! a printed reason otherwise).

use crate::pipeline_common;

use mimu::pipeline::service::{instance_shm_bytes, segment_bytes, MAX_BORROWED, SUBSCRIBER_BUFFER};
use mimu::wire::RawBatch;
use pipeline_common::{assert_no_leftovers, exe, instance, Cleanup};
use std::process::Command;

/// Whether this test can make a private mount namespace (root with `unshare`).
fn can_unshare() -> bool {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: needs root to mount a small tmpfs in a private namespace");
        return false;
    }
    let ok = Command::new("unshare")
        .args(["--mount", "true"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("skipped: `unshare --mount` is not available here");
    }
    ok
}

/// Run `script` under `sh` in a private mount namespace whose /dev/shm is a tmpfs of
/// `size_mib`; `$M` is the mimu binary, `$D` a scratch directory. Returns the scratch
/// directory (the script leaves its files there).
fn in_small_shm(size_mib: u64, script: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let full = format!("mount -t tmpfs -o size={size_mib}m tmpfs /dev/shm || exit 99\n{script}");
    let status = Command::new("unshare")
        .args(["--mount", "sh", "-c", &full])
        .env("M", exe())
        .env("D", dir.path())
        .env_remove("MIMU_CLIENTS")
        .env_remove("RUST_LOG")
        .status()
        .unwrap();
    assert!(status.success(), "the namespace script failed: {status:?}");
    dir
}

fn read(dir: &tempfile::TempDir, name: &str) -> String {
    std::fs::read_to_string(dir.path().join(name)).unwrap_or_default()
}

fn mib_up(bytes: u64) -> u64 {
    bytes.div_ceil(1 << 20)
}

/// Defect: with less room than a whole instance, the compensator died of SIGBUS (the
/// check counted one segment, and the message halved the need). Now: exit 1, the
/// whole figure named.
#[test]
fn a_fresh_instance_in_a_small_dev_shm_is_refused_with_the_whole_figure() {
    let _serial = pipeline_common::serial();
    if !can_unshare() {
        return;
    }
    let inst = instance("room-small");
    let _cleanup = Cleanup(inst.clone());
    let dir = in_small_shm(
        200,
        &format!(
            "$M compensate --instance {inst} --no-pin 2>$D/comp.err; echo $? >$D/comp.rc\n\
             ls /dev/shm >$D/left"
        ),
    );
    let err = read(&dir, "comp.err");
    assert_eq!(read(&dir, "comp.rc").trim(), "1", "{err}");
    let whole = mib_up(instance_shm_bytes());
    assert!(
        err.contains(&format!("still needs {whole} MiB")),
        "want {whole} MiB named: {err}"
    );
    assert!(err.contains("raw data segment") && err.contains("corrected data segment"));
    assert!(
        read(&dir, "left").trim().is_empty(),
        "{}",
        read(&dir, "left")
    );
    assert_no_leftovers(&inst);
}

/// Defect: a role checked the room its own MIMU_CLIENTS asks for, not the room of the
/// instance it joins. A publisher joining an instance made for 12 clients (15
/// subscribers per service) with ~300 MiB free passed the check for 271 MiB and died
/// of SIGBUS creating its 501 MiB raw segment. Now it is refused with that figure.
#[test]
fn a_publisher_joining_a_larger_instance_is_refused_with_its_segment_figure() {
    let _serial = pipeline_common::serial();
    if !can_unshare() {
        return;
    }
    let inst = instance("room-join");
    let _cleanup = Cleanup(inst.clone());
    let subscribers = 3 + 12;
    let raw = segment_bytes(std::mem::size_of::<RawBatch>(), subscribers);
    let raw_mib = mib_up(raw);
    // The compensator's corrected segment (~517 MiB) and ~300 MiB free after the filler.
    let dir = in_small_shm(
        1100,
        &format!(
            "MIMU_CLIENTS=12 $M compensate --instance {inst} --no-pin --wait event \
               >/dev/null 2>$D/comp.err &\n\
             C=$!\n\
             i=0; until grep -q 'waiting for the raw stream' $D/comp.err; do \
               i=$((i+1)); [ $i -gt 600 ] && break; sleep 0.1; done\n\
             dd if=/dev/zero of=/dev/shm/filler bs=1M count=260 2>/dev/null\n\
             $M publish --instance {inst} --no-pin --duration 1 --wait-subscribers 0 \
               2>$D/pub.err; echo $? >$D/pub.rc\n\
             kill -INT $C; wait $C; echo $? >$D/comp.rc"
        ),
    );
    let err = read(&dir, "pub.err");
    assert_eq!(
        read(&dir, "pub.rc").trim(),
        "1",
        "the publisher must be refused (135 is SIGBUS): {err}\ncompensator: {}",
        read(&dir, "comp.err")
    );
    assert!(
        err.contains(&format!("raw data segment {raw_mib} MiB")),
        "want the {raw_mib} MiB raw segment named: {err}"
    );
    assert!(
        err.contains(&format!("room for {subscribers} subscribers")),
        "{err}"
    );
    assert!(
        !err.contains("corrected data segment"),
        "it exists already: {err}"
    );
    assert_eq!(
        read(&dir, "comp.rc").trim(),
        "0",
        "{}",
        read(&dir, "comp.err")
    );
    let per_sample = (SUBSCRIBER_BUFFER + MAX_BORROWED) * subscribers;
    assert!(raw > (per_sample * std::mem::size_of::<RawBatch>()) as u64);
    assert_no_leftovers(&inst);
}
