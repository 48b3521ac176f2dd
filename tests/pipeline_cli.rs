//! The pipeline's command line: `mimu run` writes the report of contracts.md §4 with
//! consistent counts, Ctrl-C stops every process with a final report, bad input is
//! refused with the documented exit code and a message (never a panic, never after
//! opening a service), the roles say what they wait for and what went wrong (a second
//! compensator, different coefficients, lost samples), and a role runs from its JSON
//! job.
//!
//! Roles started here never spin (`--wait event`, sleeping publishers, `--no-pin`):
//! the machine may have two cores.

mod pipeline_common;

use mimu::pipeline::coeffs_source::CoeffsSource;
use mimu::pipeline::publisher::{PublisherConfig, Source};
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, MonitorSummary, PublisherSummary};
use mimu::pipeline::{Pacing, RoleJob};
use pipeline_common::{
    check_refusals, exe, instance, refusal, strs, wait_until, Cleanup, Kid, ERROR, LOSS, USAGE,
};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn mimu_run_writes_the_contract_report_with_consistent_counts() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let inst = instance("run");
    let out = Command::new(exe())
        .args([
            "run",
            "--duration",
            "3",
            "--rate-hz",
            "2000",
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
            "--instance",
            &inst,
            "--out-dir",
            out_dir.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ],
    );
    // Wait until the first chain streams (its monitor's interval log exists).
    let hlog = out_dir.join(format!("{inst}-direct.hlog"));
    let deadline = Instant::now() + Duration::from_secs(60);
    while !hlog.exists() {
        assert!(Instant::now() < deadline, "the run never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    run.signal(libc::SIGINT);
    run.wait_ok(Duration::from_secs(30));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let d = &json["methods"]["direct"];
    assert_eq!(d["interrupted"].as_bool(), Some(true));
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
            source: Source::Simulated { seed: 3 },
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
