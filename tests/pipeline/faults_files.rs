//! Output files under faults (issue 11, "Crashes and liveness"): a full disk leaves no
//! temporary file and is reported as a write error; a missing or read-only directory
//! for `--report`, `--out-dir`, `-o` or `--summary` is refused before any work starts.

use crate::pipeline_common;

use pipeline_common::{check_refusals, exe, refusal, ERROR, USAGE};
use std::path::Path;
use std::process::Command;

/// Defect: `--report`/`--out-dir` were checked after the run (minutes of work lost).
/// Now every command that writes files refuses a missing directory, or a path under a
/// regular file, before it starts: no process started, nothing written.
#[test]
fn missing_output_directories_are_refused_before_any_work() {
    let missing = "does not exist: create it first";
    check_refusals(&[
        refusal(&["run", "--report", "missing/r.json"], USAGE, missing),
        refusal(
            &["run", "--out-dir", "/dev/null/out"],
            USAGE,
            "is not a directory",
        ),
        refusal(&["simulate", "-o", "missing/rec.csv"], USAGE, missing),
        refusal(
            &[
                "simulate",
                "-o",
                "rec.csv",
                "--write-truth",
                "missing/t.toml",
            ],
            USAGE,
            missing,
        ),
        refusal(
            &["calibrate", "rec.csv", "-o", "missing/c.toml"],
            USAGE,
            missing,
        ),
        refusal(
            &["calibrate", "rec.csv", "-o", "."],
            USAGE,
            "is a directory",
        ),
        refusal(&["publish", "--summary", "missing/p.json"], USAGE, missing),
        refusal(&["monitor", "--hlog", "missing/h.hlog"], USAGE, missing),
        refusal(&["record", "-o", "missing/x.mcap"], USAGE, missing),
        refusal(
            &["verify", "--out-dir", "/dev/null/v"],
            ERROR,
            "is not a directory",
        ),
        refusal(
            &["bench", "--quick", "--report", "/dev/null/b/r.json"],
            ERROR,
            "is not a directory",
        ),
    ]);
}

fn root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// Run `script` under `sh` in a private mount namespace (root), `$M` the binary and
/// `$D` a scratch directory; `None` (skipped, reason printed) when that is not possible.
fn in_namespace(dir: &Path, script: &str) -> Option<()> {
    if !root() {
        eprintln!("skipped: needs root to mount a tmpfs in a private namespace");
        return None;
    }
    let status = Command::new("unshare")
        .args(["--mount", "sh", "-c", script])
        .env("M", exe())
        .env("D", dir)
        .env("TMPDIR", dir.join("tmp"))
        .env_remove("RUST_LOG")
        .status();
    match status {
        Ok(s) if s.success() => Some(()),
        other => {
            eprintln!("skipped: `unshare --mount` failed here ({other:?})");
            None
        }
    }
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_default()
}

/// A read-only directory (a read-only tmpfs: root writes anywhere else) for
/// `--report` and `--out-dir`: refused with exit 2 before any child starts.
#[test]
fn a_read_only_report_or_out_dir_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("tmp")).unwrap();
    std::fs::create_dir(dir.path().join("ro")).unwrap();
    let script = "mount -t tmpfs -o ro tmpfs $D/ro || exit 1\n\
        $M run --duration 2 --methods direct --report $D/ro/r.json 2>$D/report.err; \
          echo $? >$D/report.rc\n\
        $M run --duration 2 --methods direct --out-dir $D/ro/out 2>$D/out.err; \
          echo $? >$D/out.rc\n\
        ls -A $D/ro >$D/ro.left";
    if in_namespace(dir.path(), script).is_none() {
        return;
    }
    for (name, flag) in [("report", "--report"), ("out", "--out-dir")] {
        let err = read(dir.path(), &format!("{name}.err"));
        assert_eq!(read(dir.path(), &format!("{name}.rc")).trim(), "2", "{err}");
        assert!(
            err.contains(flag) && err.contains("is not writable"),
            "{err}"
        );
        assert!(err.contains("Read-only file system"), "{err}");
        assert!(!err.contains("mimu run:"), "the run started: {err}");
    }
    assert!(read(dir.path(), "ro.left").trim().is_empty());
    let started: Vec<_> = std::fs::read_dir(dir.path().join("tmp")).unwrap().collect();
    assert!(started.is_empty(), "a run directory was made: {started:?}");
}

/// Defect: a full disk left a 0-byte temporary file behind, and a write error could be
/// reported as a read. Now: exit 1, "cannot write" naming the output, and nothing
/// left in the directory.
#[test]
fn a_full_disk_is_a_write_error_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("tmp")).unwrap();
    std::fs::create_dir(dir.path().join("tiny")).unwrap();
    let record = dir.path().join("rec.csv");
    let made = Command::new(exe())
        .args(["simulate", "--repeats", "1", "-o"])
        .arg(&record)
        .output()
        .unwrap();
    assert!(made.status.success(), "{made:?}");
    // One page of room: the 6 KiB coefficient file and the record do not fit.
    let script = "mount -t tmpfs -o size=4k tmpfs $D/tiny || exit 1\n\
        $M calibrate $D/rec.csv -o $D/tiny/c.toml >/dev/null 2>$D/cal.err; \
          echo $? >$D/cal.rc\n\
        $M simulate --repeats 1 -o $D/tiny/rec.csv 2>$D/sim.err; echo $? >$D/sim.rc\n\
        ls -A $D/tiny >$D/tiny.left";
    if in_namespace(dir.path(), script).is_none() {
        return;
    }
    for (name, output) in [("cal", "c.toml"), ("sim", "rec.csv")] {
        let err = read(dir.path(), &format!("{name}.err"));
        assert_eq!(read(dir.path(), &format!("{name}.rc")).trim(), "1", "{err}");
        assert!(
            err.contains(&format!(
                "cannot write {}",
                dir.path().join("tiny").join(output).display()
            )),
            "{err}"
        );
        assert!(err.contains("No space left on device"), "{err}");
        assert!(!err.contains("cannot read"), "{err}");
    }
    let left = read(dir.path(), "tiny.left");
    assert!(left.trim().is_empty(), "left behind: {left}");
}
