//! The command line as a new user meets it: bad numbers, unknown names and missing
//! files are refused with the documented exit code and a message that names the
//! fault (each cause once); every help has examples; `mimu info` prints what its help
//! promises. Table-driven: one row per invocation.

use crate::pipeline_common;
use std::path::Path;
use std::process::{Command, Output};

/// Exit codes documented in `mimu --help`.
const OK: i32 = 0;
const ERROR: i32 = 1;
const USAGE: i32 = 2;

#[derive(Clone, Copy)]
enum Stream {
    Stdout,
    Stderr,
}

struct Row {
    args: &'static [&'static str],
    code: i32,
    stream: Stream,
    fragment: &'static str,
    /// The fragment must appear exactly once (a cause printed once, not twice).
    once: bool,
}

const fn err(args: &'static [&'static str], code: i32, fragment: &'static str) -> Row {
    Row {
        args,
        code,
        stream: Stream::Stderr,
        fragment,
        once: false,
    }
}

const fn once(args: &'static [&'static str], code: i32, fragment: &'static str) -> Row {
    Row {
        args,
        code,
        stream: Stream::Stderr,
        fragment,
        once: true,
    }
}

const fn out(args: &'static [&'static str], fragment: &'static str) -> Row {
    Row {
        args,
        code: OK,
        stream: Stream::Stdout,
        fragment,
        once: false,
    }
}

const ENOENT: &str = "No such file or directory";

fn mimu(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .current_dir(dir)
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("the mimu binary runs")
}

/// Run every row in a fresh directory; report every failing row, not just the first.
fn check(rows: &[Row]) {
    let mut failures = Vec::new();
    for row in rows {
        let dir = tempfile::tempdir().unwrap();
        let o = mimu(dir.path(), row.args);
        let stdout = String::from_utf8_lossy(&o.stdout);
        let stderr = String::from_utf8_lossy(&o.stderr);
        let text = match row.stream {
            Stream::Stdout => &stdout,
            Stream::Stderr => &stderr,
        };
        let count = text.matches(row.fragment).count();
        let code = o.status.code();
        let fragment_ok = if row.once { count == 1 } else { count >= 1 };
        if code != Some(row.code) || !fragment_ok {
            failures.push(format!(
                "mimu {:?}: exit {code:?} (want {}), `{}` found {count} time(s) (want {})\n\
                 --- stdout\n{stdout}--- stderr\n{stderr}",
                row.args,
                row.code,
                row.fragment,
                if row.once { "exactly 1" } else { "≥ 1" }
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn bad_numbers_are_refused_at_parse_time_naming_the_range() {
    check(&[
        // Negative numbers reach the value parser instead of reading as a flag.
        err(
            &["simulate", "-o", "r.csv", "--rate-hz", "-5"],
            USAGE,
            "must be > 0, got -5",
        ),
        err(
            &["simulate", "-o", "r.csv", "--rate-hz", "0"],
            USAGE,
            "must be > 0",
        ),
        err(
            &["simulate", "-o", "r.csv", "--rate-hz", "inf"],
            USAGE,
            "finite",
        ),
        err(
            &["simulate", "-o", "r.csv", "--rate-hz", "fast"],
            USAGE,
            "not a number",
        ),
        err(
            &["simulate", "-o", "r.csv", "--samples-per-point", "0"],
            USAGE,
            "≥ 1, got 0",
        ),
        err(
            &["simulate", "-o", "r.csv", "--samples-per-point", "-5"],
            USAGE,
            "≥ 1, got -5",
        ),
        err(
            &["simulate", "-o", "r.csv", "--repeats", "-1"],
            USAGE,
            "≥ 1, got -1",
        ),
        err(
            &["simulate", "-o", "r.csv", "--latitude", "-95"],
            USAGE,
            "-90 ..= 90",
        ),
        // The range is checked before the record is opened.
        err(
            &["calibrate", "nope.csv", "-o", "c.toml", "--latitude", "91"],
            USAGE,
            "-90 ..= 90",
        ),
        err(
            &[
                "calibrate",
                "nope.csv",
                "-o",
                "c.toml",
                "--gyro-full-scale",
                "-300",
            ],
            USAGE,
            "`-300`: must be > 0",
        ),
        err(
            &[
                "calibrate",
                "nope.csv",
                "-o",
                "c.toml",
                "--accel-full-scale",
                "1,2",
            ],
            USAGE,
            "one value or three",
        ),
        err(&["verify", "--samples-per-point", "0"], USAGE, "≥ 1"),
        err(
            &["verify", "--gyro-full-scale", "1,2,-3"],
            USAGE,
            "`-3`: must be > 0",
        ),
        err(&["bench", "--rate-hz", "-5"], USAGE, "must be > 0, got -5"),
        err(&["bench", "--rate-hz", "0"], USAGE, "must be > 0"),
        err(&["bench", "--batch", "0"], USAGE, "1 ..= 1024, got 0"),
        err(&["bench", "--batch", "-3"], USAGE, "1 ..= 1024, got -3"),
        // Refused before the calibration and the kernel sweep, not after them.
        err(
            &["bench", "--batch", "100000"],
            USAGE,
            "1 ..= 1024, got 100000",
        ),
        err(&["bench", "--seed", "-1"], USAGE, "got -1"),
        err(
            &["simulate", "-o", "r.csv", "--seed", "-1"],
            USAGE,
            "got -1",
        ),
        err(&["verify", "--seed", "1.5"], USAGE, "not a whole number"),
    ]);
}

#[test]
fn a_valid_negative_number_is_a_value() {
    check(&[out(
        &[
            "simulate",
            "-o",
            "r.csv",
            "--latitude",
            "-33.9",
            "--samples-per-point",
            "2",
            "--repeats",
            "1",
        ],
        "wrote r.csv",
    )]);
}

#[test]
fn renamed_and_unknown_names_are_usage_errors() {
    check(&[
        // Renamed: a rate is --rate-hz everywhere, a per-point count --samples-per-point.
        err(
            &["simulate", "-o", "r.csv", "--sample-rate", "100"],
            USAGE,
            "--sample-rate",
        ),
        err(
            &["simulate", "-o", "r.csv", "--samples", "5"],
            USAGE,
            "--samples",
        ),
        err(&["verify", "--samples", "5"], USAGE, "--samples"),
        err(&["frobnicate"], USAGE, "frobnicate"),
        err(&[], USAGE, "Usage"),
        err(&["verify", "--record", "v.csv"], USAGE, "--coeffs"),
        // Unknown method names, before any process starts.
        err(&["compensate", "--method", "bogus"], USAGE, "bogus"),
        err(&["run", "--methods", "direct,bogus"], USAGE, "bogus"),
    ]);
}

#[test]
fn a_missing_file_names_its_cause_once() {
    check(&[
        once(&["calibrate", "nope.csv", "-o", "c.toml"], ERROR, ENOENT),
        once(
            &["calibrate", "nope.csv", "-o", "c.toml"],
            ERROR,
            "nope.csv",
        ),
        once(
            &["verify", "--no-files", "--coeffs", "nope.toml"],
            ERROR,
            ENOENT,
        ),
        once(
            &["verify", "--no-files", "--coeffs", "nope.toml"],
            ERROR,
            "error:",
        ),
        once(
            &["simulate", "-o", "r.csv", "--procedure", "nope.toml"],
            ERROR,
            ENOENT,
        ),
        once(
            &["simulate", "-o", "r.csv", "--truth", "nope.toml"],
            ERROR,
            ENOENT,
        ),
        once(
            &[
                "verify",
                "--no-files",
                "--coeffs",
                "nope.toml",
                "--record",
                "v.csv",
            ],
            ERROR,
            ENOENT,
        ),
    ]);
}

#[test]
fn info_prints_what_its_help_promises() {
    let help = mimu(Path::new("."), &["info", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    for promise in ["version", "CPU", "kernel build", "memory-lock", "/dev/shm"] {
        assert!(help.contains(promise), "`{promise}` not in\n{help}");
    }
    check(&[
        out(&["info"], concat!("mimu ", env!("CARGO_PKG_VERSION"))),
        out(&["info"], "cpu: "),
        out(&["info"], "cpu features: "),
        out(&["info"], "kernel build: "),
        out(&["info"], "memory lock limit: "),
        out(&["info"], "shared memory (/dev/shm): "),
        out(&["info"], "one pipeline instance needs "),
    ]);
}

#[test]
fn the_top_level_help_documents_the_exit_codes() {
    check(&[
        out(&["--help"], "Examples:"),
        out(&["--help"], "Exit codes:"),
        out(&["--help"], "0  success"),
        out(&["--help"], "2  command-line usage"),
        out(&["--help"], "3  the stream ran but samples were lost"),
        out(&["--help"], "RUST_LOG"),
    ]);
}

#[test]
fn every_subcommand_help_has_examples() {
    check(&[
        out(&["simulate", "--help"], "Examples:"),
        out(&["calibrate", "--help"], "Examples:"),
        out(&["verify", "--help"], "Examples:"),
        out(&["bench", "--help"], "Examples:"),
        out(&["info", "--help"], "Examples:"),
        // The pipeline commands' help is rewritten with the role skeleton (issue 7,
        // the lead's part): these rows fail until it lands.
        out(&["publish", "--help"], "Examples:"),
        out(&["compensate", "--help"], "Examples:"),
        out(&["monitor", "--help"], "Examples:"),
        out(&["run", "--help"], "Examples:"),
    ]);
}

#[test]
fn help_states_the_units_of_quantities() {
    check(&[
        out(&["simulate", "--help"], "--rate-hz <HZ>"),
        out(&["simulate", "--help"], "--samples-per-point <N>"),
        out(&["simulate", "--help"], "degrees north"),
        out(&["verify", "--help"], "--samples-per-point <N>"),
        out(&["bench", "--help"], "--rate-hz <HZ>"),
        out(&["bench", "--help"], "samples/s"),
    ]);
}

#[test]
fn logging_follows_v_and_rust_log_and_progress_stays_off_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str], rust_log: Option<&str>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_mimu"));
        c.current_dir(dir.path()).args(args).env_remove("RUST_LOG");
        if let Some(v) = rust_log {
            c.env("RUST_LOG", v);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let sim = [
        "simulate",
        "-o",
        "r.csv",
        "--samples-per-point",
        "3",
        "--repeats",
        "1",
    ];
    // Default: info for mimu, so no debug line; stderr not a terminal, so no progress.
    assert_eq!(run(&sim, None), "");
    assert_eq!(run(&["calibrate", "r.csv", "-o", "c.toml"], None), "");
    let verbose: Vec<&str> = std::iter::once("-v").chain(sim).collect();
    assert!(run(&verbose, None).contains("simulating"));
    assert!(run(&sim, Some("mimu=debug")).contains("simulating"));
    // RUST_LOG replaces the -v default.
    assert_eq!(run(&verbose, Some("off")), "");
}

#[test]
fn a_quick_kernel_bench_writes_its_report_quietly() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let o = mimu(
        dir.path(),
        &[
            "bench",
            "--quick",
            "--kernels-only",
            "--out-dir",
            "b",
            "--report",
            "b/r.json",
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr),
        "",
        "no progress on a pipe"
    );
    assert!(stdout.contains("kernel cost, ns per sample"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("b/r.json")).unwrap()).unwrap();
    assert_eq!(json["format"], "mimu-bench/1");
    assert!(json["kernel_ns_per_sample"]["direct"].as_f64().unwrap() > 0.0);
    assert!(dir.path().join("b/kernel_ns_per_sample.png").exists());
}
