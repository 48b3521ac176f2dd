//! `mimu run` shows the cost (issue 9, "the main job shows the cost"): the default
//! scenario streams 10⁶ samples/s in 1024-sample messages, runs the relay baseline
//! after the methods, prints it as a column with the computed verdict under the table,
//! reports it under `baseline.relay` with each method's share against it and the
//! compensator's busy fraction, and draws the latency tails as a PNG in its output
//! directory. `--scenario classic` is the old 10 kHz, batch-1 run.
//!
//! Short runs (`--duration` just above the minimum) with `--allow-loss`: a loaded test
//! machine may lose samples, which these tests do not judge (the counts must add up).

use crate::pipeline_common;

use pipeline_common::{check_refusals, exe, instance, refusal, USAGE};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(inst: &str, out_dir: &Path, report: &Path, extra: &[&str]) -> Output {
    let files = ["--out-dir", out_dir.to_str().unwrap()];
    let out = Command::new(exe())
        .args(["run", "--instance", inst, "--allow-loss"])
        .args(files.iter().chain(&["--report", report.to_str().unwrap()]))
        .args(extra)
        .env_remove("RUST_LOG")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "mimu run failed: {stderr}");
    out
}

/// A temporary directory with an output directory `files` and a report path in it.
fn files() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("files");
    std::fs::create_dir(&out_dir).unwrap();
    let report = dir.path().join("report.json");
    (dir, out_dir, report)
}

fn read_json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Width and height from a PNG's signature and IHDR chunk; panics if it is not one.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        bytes.len() > 1000,
        "{} is {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

/// The figures of one chain that must agree with each other.
fn check_chain(name: &str, r: &Value, batch: u64) {
    let n = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{name}.{k}: {r}"));
    assert!(n("samples_published") > 0, "{name}");
    assert_eq!(
        n("samples_received") + n("samples_lost"),
        n("samples_published"),
        "{name}"
    );
    assert_eq!(n("leftover_shm_files"), 0, "{name}");
    let busy = r["compensator_busy_fraction"].as_f64().unwrap();
    let kernel = r["kernel_busy_fraction"].as_f64().unwrap();
    assert!(busy > 0.0 && busy <= 1.0, "{name}: busy {busy}");
    assert!(
        kernel > 0.0 && kernel <= busy,
        "{name}: kernel {kernel} busy {busy}"
    );
    let load = &r["compensator_load_ns"];
    let l = |k: &str| load[k].as_u64().unwrap();
    assert!(
        l("kernel") <= l("busy") && l("busy") <= l("streaming"),
        "{name}: {load}"
    );
    assert!(
        (busy - l("busy") as f64 / l("streaming") as f64).abs() < 1e-9,
        "{name}: {load}"
    );
    // Every received message counted once: whole messages, the last one maybe short.
    let received = n("samples_received");
    assert!(l("batches") * batch >= received, "{name}: {load}");
    assert!((l("batches") - 1) * batch < received, "{name}: {load}");
    let k50 = r["kernel_ns_per_sample"]["p50"].as_f64().unwrap();
    let per_batch = r["kernel_us_per_batch_p50"].as_f64().unwrap();
    assert!(
        (per_batch - k50 * batch as f64 / 1e3).abs() < 1e-9,
        "{name}"
    );
}

// Issue 9: the default run (10 kHz, batch 1) hid the kernel in the IPC, had no relay
// baseline to tell the machine's share from the method's, no busy fraction and no
// latency chart.
#[test]
fn the_default_run_shows_the_relay_baseline_the_busy_fraction_and_a_latency_chart() {
    let _serial = pipeline_common::serial();
    let (_dir, out_dir, report) = files();
    let inst = instance("cost");
    // 5 chains (four methods and the relay) of 0.34 s streaming each.
    let out = run(&inst, &out_dir, &report, &["--duration", "5"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = read_json(&report);
    assert_eq!(json["rate_hz"].as_f64(), Some(1e6), "the batched scenario");
    assert_eq!(json["batch"].as_u64(), Some(1024));
    let relay = &json["baseline"]["relay"];
    check_chain("relay", relay, 1024);
    // No chain streams longer than its share of the duration (later ones may stream
    // less after slow start-ups, to keep the run within it).
    let share_s = json["stream_s_per_method"].as_f64().unwrap();
    let mut chains: Vec<&Value> = json["methods"].as_object().unwrap().values().collect();
    chains.push(relay);
    for r in chains {
        let stream_s = r["stream_s"].as_f64().unwrap();
        assert!(
            stream_s > 0.0 && stream_s <= share_s + 1e-9,
            "{stream_s} of {share_s}"
        );
    }
    let relay_p50 = relay["latency_ns"]["p50"].as_i64().unwrap();
    let relay_p99 = relay["latency_ns"]["p99"].as_f64().unwrap();
    for m in [
        "direct",
        "inverse-per-sample",
        "inverse-cached",
        "inverse-textbook",
    ] {
        let r = &json["methods"][m];
        check_chain(m, r, 1024);
        let vs = &r["vs_relay"];
        let p50 = r["latency_ns"]["p50"].as_i64().unwrap();
        assert_eq!(
            vs["latency_p50_over_relay_ns"].as_i64(),
            Some(p50 - relay_p50),
            "{m}"
        );
        let kernel_ns = 1e3 * vs["kernel_us_per_message_over_relay"].as_f64().unwrap();
        let excess_ns = (p50 - relay_p50) as f64;
        let tolerance_ns = kernel_ns
            .abs()
            .max(mimu::pipeline::run::reading::P50_NOISE_NS);
        let explained = (excess_ns - kernel_ns).abs() <= tolerance_ns;
        assert_eq!(
            vs["p50_explained_by_kernel"].as_bool(),
            Some(explained),
            "{m}"
        );
        let ratio = r["latency_ns"]["p99"].as_f64().unwrap() / relay_p99;
        assert!((vs["latency_p99_over_relay_ratio"].as_f64().unwrap() - ratio).abs() < 1e-9);
        let factor = vs["machine_noise_factor"].as_f64().unwrap();
        assert_eq!(
            vs["p99_within_machine_noise"].as_bool(),
            Some(ratio <= factor),
            "{m}"
        );
        let err = &r["max_abs_error_vs_reference"];
        assert!(err["gyro_rad_s"].as_f64().unwrap() < 1e-4, "{m}");
        assert_eq!(r["mismatched_samples"].as_u64(), Some(0), "{m}");
    }
    // Issue 9: the default unit warms and cools, every method follows K(T) / S(T)
    // checked against the exact model at each sample's temperature, and caching the
    // inverse shows its price: its error exceeds the exact methods' (f32 rounding only).
    assert_eq!(json["temperature"]["start_c"].as_f64(), Some(25.0));
    assert_eq!(json["temperature"]["peak_c"].as_f64(), Some(35.0));
    assert!(json["coefficients"].as_str().unwrap().contains("thermal"));
    let gyro_err = |m: &str| {
        json["methods"][m]["max_abs_error_vs_reference"]["gyro_rad_s"]
            .as_f64()
            .unwrap()
    };
    assert!(
        gyro_err("inverse-cached") > 3.0 * gyro_err("direct").max(gyro_err("inverse-per-sample")),
        "cached {} direct {} per-sample {}",
        gyro_err("inverse-cached"),
        gyro_err("direct"),
        gyro_err("inverse-per-sample")
    );
    assert!(
        stdout.contains("temperature: the unit warms 25 → 35 °C"),
        "{stdout}"
    );
    // The table: the relay's column, the new rows, the reading computed from the report.
    let head = stdout.lines().next().unwrap();
    assert!(head.trim_end().ends_with("relay baseline"), "{stdout}");
    for row in [
        "compensator busy %",
        "kernel µs/message p50",
        "p50 over relay µs",
        "max |err| gyro rad/s",
    ] {
        assert!(
            stdout.lines().any(|l| l.starts_with(row)),
            "no {row}:\n{stdout}"
        );
    }
    // One verdict, no second reading beside it that could disagree.
    assert_eq!(json["reading"], json["verdict"]);
    assert!(!stdout.contains("reading: "), "{stdout}");
    // The chart, by default in the output directory, said in the output and the report.
    let png = out_dir.join("latency.png");
    assert_eq!(png_size(&png), (900, 600));
    assert!(
        stdout.contains(&format!("latency chart: {}", png.display())),
        "{stdout}"
    );
    assert_eq!(json["plot"].as_str(), Some(png.to_str().unwrap()));
    check_paired(&json, &stdout, &out_dir);
}

/// Issue 23: every method timed on the same messages in every chain, the paired ratios
/// with their intervals in the report and the table, the verdict, the machine's gaps
/// and the cost-against-accuracy chart.
fn check_paired(json: &Value, stdout: &str, out_dir: &Path) {
    let paired = &json["paired"]["methods"];
    let ratio = |m: &str, key: &str| paired[m]["vs_direct"][key].as_f64().unwrap();
    for m in [
        "direct",
        "inverse-per-sample",
        "inverse-cached",
        "inverse-textbook",
        "relay",
    ] {
        let (lo, med, hi) = (
            ratio(m, "ci95_low"),
            ratio(m, "median"),
            ratio(m, "ci95_high"),
        );
        assert!(0.0 < lo && lo <= med && med <= hi, "{m}: {lo} {med} {hi}");
        assert!(
            paired[m]["ns_per_sample_p50"].as_f64().unwrap() > 0.0,
            "{m}"
        );
        // Five chains, each timing every method on every message it served.
        let messages = paired[m]["vs_direct"]["messages"].as_u64().unwrap();
        let served: u64 = json["methods"]
            .as_object()
            .unwrap()
            .values()
            .chain([&json["baseline"]["relay"]])
            .map(|c| c["samples_received"].as_u64().unwrap() / 1024)
            .sum();
        assert!(messages + 5 >= served, "{m}: {messages} of {served}");
    }
    assert_eq!(ratio("direct", "median"), 1.0);
    // A general inverse per sample in scalar f64 is far dearer than K N + b.
    assert!(ratio("inverse-textbook", "ci95_low") > 10.0, "{json}");
    let verdict = json["verdict"].as_str().unwrap();
    assert!(verdict.starts_with("verdict: "), "{verdict}");
    assert!(stdout.lines().any(|l| l == verdict), "{stdout}");
    assert!(
        json["machine_gaps"]["observed_ns"].as_u64().is_some(),
        "{json}"
    );
    assert!(stdout
        .lines()
        .any(|l| l.starts_with("paired cost ÷ direct")));
    for row in ["gaps comp. core %", "gaps mon. core %"] {
        assert!(
            stdout.lines().any(|l| l.starts_with(row)),
            "{row}:\n{stdout}"
        );
    }
    // Issue 23: the monitor's core (the publisher's too) is probed as well.
    assert!(
        json["monitor_gaps"]["observed_ns"].as_u64().is_some(),
        "{json}"
    );
    let png = out_dir.join("cost-accuracy.png");
    assert_eq!(png_size(&png), (900, 600));
    assert_eq!(
        json["cost_accuracy_plot"].as_str(),
        Some(png.to_str().unwrap())
    );
}

// Issue 23: the chains streamed one after another, so a drift of the machine counted
// as one method's cost; now they take turns in rounds, the order rotated, and each
// round's figures are kept (fails without rounds: `--rounds` was no flag).
#[test]
fn the_chains_take_turns_in_rotated_rounds_each_with_its_own_whole_accounting() {
    let _serial = pipeline_common::serial();
    let (_dir, out_dir, report) = files();
    let inst = instance("rounds");
    // Two chains (direct, relay) in two rounds: four turns of about 1.3 s.
    let args = ["--duration", "8", "--rounds", "2", "--methods", "direct"];
    let out = run(&inst, &out_dir, &report, &args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = read_json(&report);
    // Two rounds; one when start-ups are so slow (a loaded machine) that a second
    // would overrun the duration (the run then ends after whole rounds).
    let ran = json["rounds"].as_u64().unwrap() as usize;
    assert!(ran == 1 || ran == 2, "{json}");
    let chains = [&json["methods"]["direct"], &json["baseline"]["relay"]];
    for (first, c) in chains.into_iter().enumerate() {
        let rounds = c["rounds"].as_array().unwrap();
        assert_eq!(rounds.len(), ran, "{c}");
        let sum = |k: &str| rounds.iter().map(|r| r[k].as_u64().unwrap()).sum::<u64>();
        // Each round a whole stream: the merged counts are the rounds' sums.
        for k in ["samples_published", "samples_received", "samples_lost"] {
            assert_eq!(sum(k), c[k].as_u64().unwrap(), "{k}");
        }
        for r in rounds {
            let n = |k: &str| r[k].as_u64().unwrap();
            let whole = n("samples_received") + n("samples_lost");
            assert_eq!(n("samples_published"), whole, "{r}");
        }
        let p50 = c["latency_ns"]["p50"].as_u64().unwrap();
        let (lo, hi) = rounds.iter().fold((u64::MAX, 0), |(lo, hi), r| {
            let v = r["latency_p50_ns"].as_u64().unwrap();
            (lo.min(v), hi.max(v))
        });
        assert!(
            lo <= p50 && p50 <= hi,
            "merged p50 {p50} outside its rounds' {lo}..{hi}"
        );
        // The order rotated: direct first in round 0, the relay first in round 1.
        for (i, r) in rounds.iter().enumerate() {
            assert_eq!(r["round"].as_u64(), Some(i as u64));
            assert_eq!(
                r["position"].as_u64(),
                Some(((first + i) % 2) as u64),
                "{c}"
            );
        }
    }
    // Up to four turns are too few blocks: runs of 64 messages within each turn are.
    let blocks = json["paired"]["methods"]["relay"]["vs_direct"]["blocks"].as_u64();
    assert!(blocks.unwrap() >= 8, "{blocks:?}");
    if ran == 2 {
        let p50_row = stdout
            .lines()
            .find(|l| l.starts_with("latency p50 µs (rounds)"))
            .unwrap();
        assert!(p50_row.contains('–'), "the rounds' spread: {p50_row}");
    }
}

// Issue 9: the constant-coefficient case is one option away from the default.
#[test]
fn constant_temperature_streams_no_temperature_with_constant_coefficients() {
    let _serial = pipeline_common::serial();
    let (_dir, out_dir, report) = files();
    let inst = instance("const");
    let extra = [
        "--constant-temperature",
        "--methods",
        "inverse-cached",
        "--duration",
        "1.5",
        "--no-baseline",
        "--no-plot",
    ];
    let out = run(&inst, &out_dir, &report, &extra);
    let json = read_json(&report);
    assert_eq!(json["rate_hz"].as_f64(), Some(1e6));
    assert!(json["temperature"].is_null());
    let r = &json["methods"]["inverse-cached"];
    check_chain("inverse-cached", r, 1024);
    assert_eq!(r["mismatched_samples"].as_u64(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("temperature: constant"), "{stdout}");
}

#[test]
fn the_classic_scenario_is_one_option_away_and_the_extras_can_be_left_out() {
    let _serial = pipeline_common::serial();
    let (_dir, out_dir, report) = files();
    let inst = instance("classic");
    let extra = [
        "--scenario",
        "classic",
        "--methods",
        "direct",
        "--duration",
        "1.5",
        "--no-baseline",
        "--no-plot",
    ];
    let out = run(&inst, &out_dir, &report, &extra);
    let json = read_json(&report);
    assert_eq!(json["rate_hz"].as_f64(), Some(10_000.0));
    assert_eq!(json["batch"].as_u64(), Some(1));
    assert!(
        json["temperature"].is_null(),
        "classic: constant coefficients"
    );
    assert!(!json["coefficients"].as_str().unwrap().contains("thermal"));
    assert_eq!(json["baseline"], serde_json::json!({}));
    assert!(json["plot"].is_null());
    check_chain("direct", &json["methods"]["direct"], 1);
    assert!(json["methods"]["direct"].get("vs_relay").is_none());
    assert!(!out_dir.join("latency.png").exists());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let head = stdout.lines().next().unwrap();
    assert!(head.trim_end().ends_with("direct"), "{stdout}");
    assert!(!stdout.contains("p50 over relay"), "{stdout}");
    assert!(stdout.contains("No relay baseline"), "{stdout}");
}

#[test]
fn a_bad_scenario_or_a_run_too_short_for_the_baseline_is_refused() {
    let rows: [(&[&str], i32, &str); 3] = [
        (
            &["--scenario", "fast"],
            USAGE,
            "expected batched or classic",
        ),
        (
            &["--plot", "x.png", "--no-plot"],
            USAGE,
            "cannot be used with",
        ),
        // Four methods and the relay need 5 × 0.8 s and 0.3 s for the chart and report.
        (
            &["--duration", "4"],
            pipeline_common::ERROR,
            "and the relay baseline): give at least 4.3 s",
        ),
    ];
    let refusals: Vec<_> = rows
        .iter()
        .map(|(args, code, fragment)| refusal(&[&["run"], *args].concat(), *code, fragment))
        .collect();
    check_refusals(&refusals);
}
