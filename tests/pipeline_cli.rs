//! The pipeline's command line: `mimu run` writes the report of contracts.md §4 with
//! consistent counts, Ctrl-C stops every process with a final report, and bad input
//! is refused with a message, never a panic.

mod pipeline_common;

use pipeline_common::{exe, instance, Kid};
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

fn refused(args: &[&str], needle: &str) {
    let out = Command::new(exe()).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} was accepted");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected `{needle}` in: {err}"
    );
}

#[test]
fn bad_command_lines_are_refused_with_a_clear_message() {
    refused(
        &["publish", "--batch", "0", "--no-pin"],
        "batch must be 1 ..= 1024",
    );
    refused(&["publish", "--batch", "2000", "--no-pin"], "batch must be");
    refused(&["publish", "--rate-hz=-5", "--no-pin"], "rate");
    refused(
        &["publish", "--instance", "a/b", "--no-pin"],
        "instance name",
    );
    refused(&["publish", "--core", "999"], "core 999 does not exist");
    refused(
        &["compensate", "--method", "inverse"],
        "unknown method `inverse`",
    );
    refused(&["monitor", "--wait", "sleep"], "unknown wait mode");
    refused(&["run", "--duration", "1"], "too short");
    refused(
        &["run", "--methods", "direct,fast"],
        "unknown method `fast`",
    );
    refused(
        &["compensate", "--coeffs", "/nonexistent/c.toml"],
        "/nonexistent/c.toml",
    );
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "point,kind\n").unwrap();
    refused(
        &[
            "publish",
            "--replay",
            bad.to_str().unwrap(),
            "--no-pin",
            "--wait-subscribers",
            "0",
        ],
        "line 1",
    );
    // The contract refuses non-finite raw values unless asked to inject them.
    let nan = dir.path().join("nan.csv");
    std::fs::write(
        &nan,
        format!(
            "{}\np,static,0,0,0,0,0,1,NaN,0,0,0,0,1\n",
            mimu::pipeline::source::RECORD_HEADER
        ),
    )
    .unwrap();
    refused(
        &[
            "publish",
            "--replay",
            nan.to_str().unwrap(),
            "--no-pin",
            "--wait-subscribers",
            "0",
        ],
        "line 2",
    );
}
