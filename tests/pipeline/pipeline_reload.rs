//! Coefficients swapped live: `mimu compensate` reloads its coefficient file on SIGHUP,
//! between two batches, losing no sample; every corrected batch carries the id of the
//! coefficients that made it, and the monitor's f64 check follows the switch. A bad
//! file is refused and the old coefficients kept.

use crate::pipeline_common;

use mimu::coeffs::Coefficients;
use mimu::pipeline::coeffs_source::CoeffsSource;
use mimu::pipeline::service::Services;
use mimu::pipeline::summary::{self, CompensatorSummary, MonitorSummary, PublisherSummary};
use pipeline_common::{instance, spawn_role, wait_for_sequence, wait_until, Cleanup};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(90);

/// The default coefficients and a second set with another x-gyro gain and bias.
fn two_sets() -> (Coefficients, Coefficients) {
    let a = CoeffsSource::SimulatedDefault.load().unwrap();
    let mut b = a.clone();
    b.direct.gyro.k[(0, 0)] *= 1.01;
    b.direct.gyro.bias[0] += 0.5;
    b.traditional = b.direct.to_traditional().unwrap();
    (a, b)
}

#[test]
fn a_reload_mid_stream_switches_at_one_batch_boundary_losing_nothing_and_a_bad_file_is_refused() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inst = instance("reload");
    let _cleanup = Cleanup(inst.clone());
    let (a, b) = two_sets();
    let file = d.join("coeffs.toml");
    a.write(&file).unwrap();
    let f = file.to_str().unwrap();
    let (pj, cj, mj) = (d.join("p.json"), d.join("c.json"), d.join("m.json"));
    let mut monitor = spawn_role(
        d,
        "monitor",
        "monitor",
        &inst,
        &["--coeffs", f, "--summary", mj.to_str().unwrap()],
    );
    let mut compensator = spawn_role(
        d,
        "compensator",
        "compensate",
        &inst,
        &["--coeffs", f, "--summary", cj.to_str().unwrap()],
    );
    // 10 kHz, batch 1, 4 s: the reloads fall mid-stream.
    let mut publisher = spawn_role(
        d,
        "publisher",
        "publish",
        &inst,
        &[
            "--rate-hz",
            "10000",
            "--duration",
            "4",
            "--summary",
            pj.to_str().unwrap(),
        ],
    );
    // Mid-stream: after sample 5 000 (0.5 s) of 40 000 has passed, as a client sees it.
    let services = Services::open(&inst, "test").unwrap();
    wait_for_sequence(&services, 5_000);
    drop(services);
    // A good new file: switched to.
    b.write(&file).unwrap();
    compensator.signal(libc::SIGHUP);
    wait_until(WATCHDOG, "the reload", || {
        compensator.stderr_text().contains("coefficients reloaded")
    });
    std::thread::sleep(Duration::from_millis(500));
    // A bad one: refused, the stream goes on with the second set.
    std::fs::write(&file, "format = \"mimu-coefficients/1\"\n[gyro]\nk = 1\n").unwrap();
    compensator.signal(libc::SIGHUP);
    wait_until(WATCHDOG, "the refusal", || {
        compensator.stderr_text().contains("reload refused")
    });
    publisher.wait_ok(WATCHDOG);
    compensator.wait_ok(WATCHDOG);
    monitor.wait_ok(WATCHDOG);

    let p: PublisherSummary = summary::read(&pj).unwrap();
    let c: CompensatorSummary = summary::read(&cj).unwrap();
    let m: MonitorSummary = summary::read(&mj).unwrap();
    assert_eq!((c.reloads, c.reloads_refused), (1, 1), "{c:?}");
    assert_eq!(c.coeffs_id, format!("{:016x}", b.id()));
    assert!(
        compensator.stderr_text().contains("gyro.k"),
        "the refusal names the key"
    );
    // Nothing lost, every sample checked against the coefficients that made it.
    assert_eq!(m.samples_lost, 0, "{m:?}");
    assert_eq!(m.samples_received, p.samples_published);
    assert_eq!(m.mismatched_samples, 0, "{m:?}");
    assert_eq!(m.foreign_coeffs_samples, 0, "{m:?}");
    assert_eq!(m.verified_samples, m.samples_received);
    // Two spans, the second starting exactly where the first ends.
    let ids: Vec<&str> = m.coeffs.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(
        ids,
        [format!("{:016x}", a.id()), format!("{:016x}", b.id())],
        "{m:?}"
    );
    assert_eq!(m.coeffs_switches, 1);
    assert_eq!(m.coeffs[0].first_seq, 0);
    assert_eq!(m.coeffs[1].first_seq, m.coeffs[0].samples);
    assert!(m.coeffs[0].samples > 0 && m.coeffs[1].samples > 0);
    assert_eq!(
        m.coeffs[0].samples + m.coeffs[1].samples,
        m.samples_received
    );
}
