//! The pipeline's command line: `mimu run` writes the report of docs/formats.md §4 with
//! consistent counts, Ctrl-C stops every process with a final report, bad input is
//! refused with the documented exit code and a message (never a panic, never after
//! opening a service), the roles say what they wait for and what went wrong (a second
//! compensator, different coefficients, lost samples), and a role runs from its JSON
//! job.
//!
//! Roles started here never spin (`--wait event`, sleeping publishers, `--no-pin`):
//! the machine may have two cores.

use crate::pipeline_common;

use mimu::pipeline::coeffs_source::CoeffsSource;
use mimu::pipeline::publisher::{PublisherConfig, Source};
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, MonitorSummary, PublisherSummary};
use mimu::pipeline::{Pacing, RoleJob};
use pipeline_common::{
    check_refusals, exe, instance, refusal, role_args, spawn_role, strs, wait_until, Cleanup, Kid,
    ERROR, LOSS, USAGE,
};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn mimu_run_writes_the_contract_report_with_consistent_counts() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let inst = instance("run");
    let out = Command::new(exe())
        .args([
            "run",
            "--duration",
            "5",
            "--rate-hz",
            "2000",
            "--batch",
            "1",
            "--no-baseline",
            "--instance",
            &inst,
        ])
        .args(["--out-dir", dir.path().join("files").to_str().unwrap()])
        .args(["--report", report.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    for m in ["direct", "inverse-per-sample", "inverse-cached"] {
        assert!(table.contains(m), "table without {m}:\n{table}");
    }
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    for m in ["direct", "inverse-per-sample", "inverse-cached"] {
        let r = &json["methods"][m];
        let n = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{m}.{k}: {r}"));
        assert!(n("samples_published") > 0);
        assert_eq!(
            n("samples_received") + n("samples_lost"),
            n("samples_published"),
            "{m}"
        );
        for k in ["p50", "p99", "max"] {
            assert!(r["kernel_ns_per_sample"][k].is_number(), "{m} kernel {k}");
        }
        for k in ["p50", "p99", "p999", "max"] {
            assert!(r["latency_ns"][k].as_u64().unwrap() > 0, "{m} latency {k}");
        }
        let e = &r["max_abs_error_vs_reference"];
        assert!(e["gyro_rad_s"].as_f64().unwrap() < 1e-4);
        assert!(e["accel_m_s2"].as_f64().unwrap() < 1e-3);
        assert_eq!(r["mismatched_samples"].as_u64(), Some(0));
        assert_eq!(r["leftover_shm_files"].as_u64(), Some(0));
    }
}

#[test]
fn ctrl_c_stops_every_process_and_still_prints_the_final_report() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = instance("ctrlc");
    let report = dir.path().join("report.json");
    let out_dir = dir.path().join("files");
    let mut run = Kid::spawn(
        dir.path(),
        "run",
        &[
            "run",
            "--duration",
            "60",
            "--rate-hz",
            "2000",
            "--batch",
            "1",
            "--instance",
            &inst,
            "--out-dir",
            out_dir.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ],
    );
    // Wait until the first chain streams: its monitor's interval log holds an
    // interval with latencies (the file alone exists before the publisher starts,
    // which on a loaded machine may be seconds later).
    let hlog = out_dir.join(format!("{inst}-direct.hlog"));
    let deadline = Instant::now() + Duration::from_secs(60);
    let streaming = || std::fs::read_to_string(&hlog).is_ok_and(|t| t.contains("Tag=e2e_ns"));
    while !streaming() {
        assert!(Instant::now() < deadline, "the run never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    run.signal(libc::SIGINT);
    run.wait_ok(Duration::from_secs(30));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let d = &json["methods"]["direct"];
    assert_eq!(
        d["interrupted"].as_bool(),
        Some(true),
        "stdout:\n{}\nstderr:\n{}",
        run.stdout_text(),
        run.stderr_text()
    );
    let n = |k: &str| d[k].as_u64().unwrap();
    assert!(n("samples_published") > 0);
    assert_eq!(
        n("samples_received") + n("samples_lost"),
        n("samples_published")
    );
    // The later methods never started.
    assert!(json["methods"].get("inverse-cached").is_none());
    for m in ["direct", "inverse-per-sample", "inverse-cached"] {
        let i = format!("{inst}-{m}");
        let left = mimu::pipeline::service::leftover_files(&i);
        assert!(left.is_empty(), "{i}: {left:?}");
    }
}

/// A publisher job as `mimu run` hands it to its child: the library's own
/// serialisation of [`RoleJob`].
fn publisher_job(inst: &str, samples: u64, summary: Option<&Path>) -> serde_json::Value {
    let job = RoleJob {
        config: PublisherConfig {
            source: Source::Simulated {
                seed: 3,
                thermal: None,
            },
            rate_hz: 2000.0,
            batch: 4,
            samples: Some(samples),
            duration: None,
            wait_subscribers: 0,
            wait_timeout: None,
            core: None,
            pacing: Pacing::Auto,
            nice: None,
            ..PublisherConfig::new(inst)
        },
        summary: summary.map(Path::to_path_buf),
        quiet: true,
        allow_loss: false,
    };
    serde_json::from_str(&serde_json::to_string(&job).unwrap()).unwrap()
}

#[test]
fn bad_command_lines_are_refused_with_the_documented_code_and_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let (bad, nan, typo, job) = (
        path("bad.csv"),
        path("nan.csv"),
        path("typo.json"),
        path("job.json"),
    );
    std::fs::write(&bad, "point,kind\n").unwrap();
    // The contract refuses non-finite raw values unless asked to inject them.
    std::fs::write(
        &nan,
        format!(
            "{}\np,static,0,0,0,0,0,1,NaN,0,0,0,0,1\n",
            mimu::pipeline::source::RECORD_HEADER
        ),
    )
    .unwrap();
    let mut v = publisher_job("typo", 10, None);
    v["config"]["rate"] = 5.into();
    std::fs::write(&typo, v.to_string()).unwrap();
    std::fs::write(&job, publisher_job("job", 10, None).to_string()).unwrap();
    let replay = |file: &str| {
        [
            "publish",
            "--replay",
            file,
            "--no-pin",
            "--wait-subscribers",
            "0",
        ]
        .map(String::from)
    };
    check_refusals(&[
        // The UDP input and its sender.
        refusal(
            &["publish", "--udp", "127.0.0.1:1", "--rate-hz", "5"],
            USAGE,
            "cannot be used with",
        ),
        refusal(&["publish", "--idle-timeout", "3"], USAGE, "--udp"),
        refusal(
            &["publish", "--udp", "no-such-host.invalid:9", "--no-pin"],
            ERROR,
            "UDP bind no-such-host.invalid:9",
        )
        .once(),
        // A port that is not one is a usage error, found before anything is opened.
        refusal(
            &["publish", "--udp", "no-such-host:x", "--no-pin"],
            USAGE,
            "port `x` is not a number in 0 ..= 65535",
        ),
        refusal(
            &["send-udp", "--to", "127.0.0.1:9", "--per-datagram", "0"],
            USAGE,
            "must be 1 ..= 2046",
        ),
        refusal(
            &["send-udp", "--to", "127.0.0.1:9", "--rate-hz", "0"],
            ERROR,
            "at least 1 Hz",
        ),
        // Negative numbers reach the value parser instead of reading as a flag.
        refusal(
            &["publish", "--rate-hz", "-5"],
            USAGE,
            "rate must be 0 (as fast as possible) or ≥ 1 Hz, got -5",
        ),
        refusal(&["publish", "--rate-hz=-5", "--no-pin"], USAGE, "≥ 1 Hz"),
        refusal(&["run", "--rate-hz", "0.5"], USAGE, "≥ 1 Hz, got 0.5"),
        refusal(
            &["publish", "--batch", "0", "--no-pin"],
            USAGE,
            "1 ..= 1024, got 0",
        ),
        // Refused before "waiting for 2 subscriber(s)" (the checker refuses any wait).
        refusal(
            &["publish", "--batch", "100000"],
            USAGE,
            "1 ..= 1024, got 100000",
        ),
        // … and before a `mimu-run-*` directory appears in TMPDIR.
        refusal(
            &["run", "--batch", "100000"],
            USAGE,
            "1 ..= 1024, got 100000",
        ),
        refusal(&["run", "--duration", "-3"], USAGE, "≥ 0, got -3"),
        refusal(&["publish", "--samples", "-1"], USAGE, "≥ 0, got -1"),
        refusal(
            &["publish", "--core", "999"],
            USAGE,
            "core 999 does not exist",
        ),
        refusal(
            &["run", "--compensator-core", "999"],
            USAGE,
            "core 999 does not exist",
        ),
        refusal(
            &["publish", "--core", "0", "--no-pin"],
            USAGE,
            "cannot be used with",
        ),
        refusal(
            &["compensate", "--method", "inverse"],
            USAGE,
            "unknown method `inverse`",
        ),
        refusal(
            &["run", "--methods", "direct,fast"],
            USAGE,
            "unknown method `fast`",
        ),
        refusal(
            &["monitor", "--wait", "sleep"],
            USAGE,
            "unknown wait mode `sleep`",
        ),
        refusal(
            &["run", "--monitor-wait", "bogus"],
            USAGE,
            "unknown wait mode `bogus`",
        ),
        refusal(&["publish", "--pacing", "fast"], USAGE, "fast"),
        refusal(&["publish", "--allow-non-finite"], USAGE, "--replay"),
        refusal(
            &["publish", "--sample-rate", "5"],
            USAGE,
            "unexpected argument",
        ),
        refusal(&["run", "--duration", "1"], ERROR, "too short"),
        refusal(
            &["publish", "--instance", "a/b", "--no-pin"],
            ERROR,
            "instance name",
        ),
        // The OS cause once, not once per layer of the error chain.
        refusal(
            &["compensate", "--coeffs", "/nonexistent/c.toml", "--no-pin"],
            ERROR,
            "No such file or directory",
        )
        .once(),
        refusal(
            &["monitor", "--coeffs", "/nonexistent/c.toml", "--no-pin"],
            ERROR,
            "No such file or directory",
        )
        .once(),
        refusal(
            &["run", "--coeffs", "/nonexistent/c.toml"],
            ERROR,
            "No such file or directory",
        )
        .once(),
        refusal(
            &["compensate", "--coeffs", "/nonexistent/c.toml", "--no-pin"],
            ERROR,
            "/nonexistent/c.toml",
        ),
        refusal(&strs(&replay(&bad)), ERROR, "line 1"),
        refusal(&strs(&replay(&nan)), ERROR, "line 2"),
        refusal(
            &["publish", "--config", &typo],
            ERROR,
            "unknown field `rate`",
        ),
        refusal(
            &["publish", "--config", "/nonexistent/job.json"],
            ERROR,
            "No such file or directory",
        )
        .once(),
        // A job is the whole configuration: no flag goes with it.
        refusal(
            &["publish", "--config", &job, "--rate-hz", "5"],
            USAGE,
            "'--config <CONFIG>' cannot be used with",
        ),
        refusal(
            &["monitor", "--config", &job, "--quiet"],
            USAGE,
            "cannot be used with",
        ),
        // A publisher's job is not a monitor's.
        refusal(&["monitor", "--config", &job], ERROR, "unknown field"),
    ]);
}

/// How long any role of these tests may take (a watchdog against hangs only).
const WATCHDOG: Duration = Duration::from_secs(120);

/// The message a role logs while its input stream has no publisher.
fn waiting_line(inst: &str, stream: &str) -> String {
    format!("waiting for the {stream} stream on mimu/{inst}/{stream}")
}

#[test]
fn a_role_without_its_input_says_once_what_it_waits_for_and_stops_on_ctrl_c_with_a_report() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    for (role, stream, report) in [
        ("compensate", "raw", "compensated 0 samples"),
        ("monitor", "corrected", "received 0 samples"),
    ] {
        let inst = instance(role);
        let _cleanup = Cleanup(inst.clone());
        let mut kid = spawn_role(dir.path(), role, role, &inst, &[]);
        let line = waiting_line(&inst, stream);
        wait_until(WATCHDOG, &line, || kid.stderr_text().contains(&line));
        // Waiting on: the line is not repeated.
        std::thread::sleep(Duration::from_secs(1));
        assert!(
            kid.running(),
            "{role} gave up waiting:\n{}",
            kid.stderr_text()
        );
        kid.signal(libc::SIGINT);
        kid.wait_ok(WATCHDOG);
        let err = kid.stderr_text();
        assert_eq!(err.matches(&line).count(), 1, "{role}:\n{err}");
        let out = kid.stdout_text();
        assert!(out.contains(report), "{role} report:\n{out}");
        pipeline_common::assert_no_leftovers(&inst);
    }
}

#[test]
fn a_second_compensator_on_an_instance_is_refused_while_the_first_keeps_working() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("second");
    let _cleanup = Cleanup(inst.clone());
    let summary = d.join("first.json");
    let mut first = spawn_role(
        d,
        "first",
        "compensate",
        &inst,
        &["--summary", summary.to_str().unwrap()],
    );
    let line = waiting_line(&inst, "raw");
    wait_until(WATCHDOG, &line, || first.stderr_text().contains(&line));
    let second = Command::new(exe())
        .args(role_args("compensate", &inst, &[]))
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(ERROR), "{err}");
    let needle = format!("another compensator already publishes on mimu/{inst}/corrected");
    assert_eq!(err.matches(&needle).count(), 1, "{err}");
    assert!(
        first.running(),
        "the first stopped:\n{}",
        first.stderr_text()
    );
    // The first still compensates a whole stream.
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &inst,
        &[
            "--samples",
            "400",
            "--rate-hz",
            "2000",
            "--wait-subscribers",
            "1",
        ],
    );
    publisher.wait_ok(WATCHDOG);
    first.wait_ok(WATCHDOG);
    let s: mimu::pipeline::summary::CompensatorSummary = summary::read(&summary).unwrap();
    assert_eq!(s.samples_published, 400);
    pipeline_common::assert_no_leftovers(&inst);
}

/// Coefficient files `a.toml` (the default calibration) and `b.toml` (its gyro x
/// gain and bias changed, the traditional part derived again) in `dir`.
fn two_coefficient_files(dir: &Path) -> (String, String) {
    let a = CoeffsSource::SimulatedDefault.load().unwrap();
    let mut b = a.clone();
    b.direct.gyro.k[(0, 0)] *= 1.01;
    b.direct.gyro.bias[0] += 0.5;
    b.traditional = b.direct.to_traditional().unwrap();
    let (pa, pb) = (dir.join("a.toml"), dir.join("b.toml"));
    a.write(&pa).unwrap();
    b.write(&pb).unwrap();
    (
        pa.to_str().unwrap().to_string(),
        pb.to_str().unwrap().to_string(),
    )
}

/// A stream of `samples` through a compensator with `comp_coeffs` to a monitor with
/// `mon_coeffs` and `monitor_extra` flags; the monitor, still to be waited for.
fn chain_to_monitor(
    dir: &Path,
    inst: &str,
    comp_coeffs: &str,
    mon_coeffs: &str,
    monitor_extra: &[&str],
) -> Kid {
    let monitor = spawn_role(
        dir,
        "monitor",
        "monitor",
        inst,
        &[&["--coeffs", mon_coeffs][..], monitor_extra].concat(),
    );
    let mut compensator = spawn_role(
        dir,
        "compensator",
        "compensate",
        inst,
        &["--coeffs", comp_coeffs],
    );
    let mut publisher = spawn_role(
        dir,
        "publisher",
        "publish",
        inst,
        &["--samples", "2000", "--rate-hz", "2000", "--batch", "10"],
    );
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    monitor
}

#[test]
fn a_monitor_and_a_compensator_with_different_coefficients_say_so_and_exit_3_unless_allowed() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (a, b) = two_coefficient_files(d);
    for allow_loss in [false, true] {
        let inst = instance("coeffs");
        let _cleanup = Cleanup(inst.clone());
        let json = d.join(format!("monitor-{allow_loss}.json"));
        let mut extra = vec!["--summary", json.to_str().unwrap()];
        if allow_loss {
            extra.push("--allow-loss");
        }
        let mut monitor = chain_to_monitor(d, &inst, &b, &a, &extra);
        monitor.wait_exit(WATCHDOG, if allow_loss { 0 } else { LOSS });
        // Said either way: --allow-loss changes the exit code, not the report.
        let err = monitor.stderr_text();
        assert_eq!(
            err.matches("give both the same --coeffs").count(),
            1,
            "{err}"
        );
        let m: MonitorSummary = summary::read(&json).unwrap();
        assert_eq!(m.samples_lost, 0);
        assert_eq!(m.samples_received, 2000);
        // The corrected headers carry the compensator's coefficient id: the monitor
        // knows the batches were made with other coefficients and does not check them.
        assert_eq!(m.foreign_coeffs_samples, 2000);
        assert_eq!(m.mismatched_samples, 0);
        pipeline_common::assert_no_leftovers(&inst);
    }
    // The same file on both sides: clean.
    let inst = instance("same");
    let _cleanup = Cleanup(inst.clone());
    let mut monitor = chain_to_monitor(d, &inst, &b, &b, &[]);
    monitor.wait_ok(WATCHDOG);
}

#[test]
fn a_monitor_that_missed_samples_exits_3_and_with_allow_loss_0_reporting_them_either_way() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("late");
    let _cleanup = Cleanup(inst.clone());
    // Exact coefficients: a monitor that joins late must start in moments.
    let coeffs = d.join("exact.toml");
    mimu::simulate::ImuTruth::default_unit()
        .exact_coefficients()
        .unwrap()
        .write(&coeffs)
        .unwrap();
    let coeffs = coeffs.to_str().unwrap();
    let samples: u64 = 20_000;
    let mut compensator = spawn_role(d, "compensator", "compensate", &inst, &["--coeffs", coeffs]);
    let line = waiting_line(&inst, "raw");
    wait_until(WATCHDOG, &line, || {
        compensator.stderr_text().contains(&line)
    });
    let n = samples.to_string();
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &inst,
        &[
            "--samples",
            &n,
            "--rate-hz",
            "2000",
            "--batch",
            "10",
            "--wait-subscribers",
            "1",
        ],
    );
    // Watch the corrected stream until it has passed sample 1000, then start two
    // monitors: both miss the start.
    {
        let services = Services::open(&inst, "test").unwrap();
        let sub = services.corrected_subscriber().unwrap();
        wait_until(WATCHDOG, "the stream passes sample 1000", || {
            std::iter::from_fn(|| sub.receive().ok().flatten())
                .any(|s| s.payload().header.first_seq >= 1000)
        });
    }
    let json = |n: &str| d.join(n).to_str().unwrap().to_string();
    let (strict_json, lenient_json) = (json("strict.json"), json("lenient.json"));
    let common = ["--coeffs", coeffs, "--verify-every", "0", "--summary"];
    let mut strict = spawn_role(
        d,
        "strict",
        "monitor",
        &inst,
        &[&common[..], &[&strict_json]].concat(),
    );
    let mut lenient = spawn_role(
        d,
        "lenient",
        "monitor",
        &inst,
        &[&common[..], &[&lenient_json, "--allow-loss"]].concat(),
    );
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    strict.wait_exit(WATCHDOG, LOSS);
    lenient.wait_ok(WATCHDOG);
    for (kid, path) in [(&strict, &strict_json), (&lenient, &lenient_json)] {
        let err = kid.stderr_text();
        assert_eq!(
            err.matches("sample(s) lost").count(),
            1,
            "{}:\n{err}",
            kid.name
        );
        let m: MonitorSummary = summary::read(Path::new(path)).unwrap();
        assert!(m.samples_lost >= 1000, "{}: {m:?}", kid.name);
        assert_eq!(m.samples_received + m.samples_lost, samples, "{}", kid.name);
    }
    pipeline_common::assert_no_leftovers(&inst);
}

#[test]
fn a_role_runs_from_its_json_job_and_writes_its_summary_where_the_job_says() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    for via_stdin in [false, true] {
        let inst = instance("job");
        let _cleanup = Cleanup(inst.clone());
        let summary_path = dir.path().join(format!("summary-{via_stdin}.json"));
        let job = publisher_job(&inst, 200, Some(&summary_path)).to_string();
        let file = dir.path().join("job.json");
        std::fs::write(&file, &job).unwrap();
        let mut cmd = Command::new(exe());
        cmd.env_remove("RUST_LOG")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if via_stdin {
            cmd.args(["publish", "--config", "-"]).stdin(Stdio::piped());
        } else {
            cmd.args(["publish", "--config", file.to_str().unwrap()])
                .stdin(Stdio::null());
        }
        let mut child = cmd.spawn().unwrap();
        if via_stdin {
            use std::io::Write;
            child
                .stdin
                .take()
                .unwrap()
                .write_all(job.as_bytes())
                .unwrap();
        }
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "stdin {via_stdin}: {err}");
        // The job says quiet.
        assert!(
            out.stdout.is_empty(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        let s: PublisherSummary = summary::read(&summary_path).unwrap();
        assert_eq!(s.samples_published, 200);
        assert_eq!(s.batch, 4);
        assert_eq!(s.rate_hz, 2000.0);
        assert_eq!(s.core, None);
        pipeline_common::assert_no_leftovers(&inst);
    }
}
