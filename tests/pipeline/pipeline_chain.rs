//! Three processes over real iceoryx2 shared memory (`run_chain`): every published
//! sample arrives once and in order, the corrected values equal the f64 reference
//! within f32 precision, the counts add up, and nothing is left in shared memory.

use crate::pipeline_common;

use mimu::kernel::Method;
use mimu::pipeline::monitor::MISMATCH_EPS;
use mimu::pipeline::run::{run_chain, ChainConfig, ChainSummary, Cores};
use mimu::pipeline::{Pacing, WaitMode};
use mimu::simulate::ImuTruth;
use pipeline_common::{assert_no_leftovers, exe, instance};
use std::time::Duration;

fn chain(tag: &str, method: Method, dir: &std::path::Path) -> ChainConfig {
    let coeffs = dir.join("coefficients.toml");
    ImuTruth::default_unit()
        .exact_coefficients()
        .unwrap()
        .write(&coeffs)
        .unwrap();
    let mut c = ChainConfig::new(&exe(), &instance(tag), method, &coeffs, dir);
    c.duration = None;
    c.grace = Duration::from_secs(60);
    c
}

/// The accounting every chain must satisfy, lossy or not.
fn assert_counts_add_up(s: &ChainSummary) {
    let m = &s.monitor;
    assert!(m.end_of_stream_seen, "no end marker: {m:?}");
    assert_eq!(m.stream_samples, Some(s.samples_published()));
    assert_eq!(
        m.samples_received + m.samples_lost,
        s.samples_published(),
        "received + lost != published: {m:?}"
    );
    assert_eq!(m.out_of_order_messages, 0);
    assert_eq!(
        m.verified_samples + m.unverified_samples + m.skipped_samples,
        m.samples_received,
        "{m:?}"
    );
    assert_eq!(m.mismatched_samples, 0, "{m:?}");
    assert!(m.max_error_f32_eps <= MISMATCH_EPS);
    assert_eq!(s.leftover_files, 0);
    assert_no_leftovers(&s.config.instance);
}

fn assert_lossless_and_exact(s: &ChainSummary, samples: u64) {
    assert_eq!(s.samples_published(), samples);
    assert_eq!(s.samples_received(), samples, "{:?}", s.monitor);
    assert_eq!(s.samples_lost(), 0);
    assert_eq!(s.monitor.gaps, 0);
    assert_eq!(s.monitor.verified_samples, samples);
    assert_eq!(s.compensator.samples_published, samples);
    assert_eq!(s.publisher.undelivered_messages, 0);
    assert_eq!(s.compensator.undelivered_messages, 0);
    // f32 precision at the largest outputs of this stream (3400 °/s ≈ 59 rad/s and
    // ~6 g ≈ 60 m/s²): a few ulps.
    let e = s.monitor.max_abs_error_vs_reference;
    assert!(e.gyro_rad_s < 64.0 * f32::EPSILON as f64 * 8.0, "{e:?}");
    assert!(e.accel_m_s2 < 64.0 * f32::EPSILON as f64 * 8.0, "{e:?}");
    // Every histogram saw every sample.
    assert_eq!(s.histograms["e2e_ns"].len(), samples);
    assert_eq!(
        s.histograms["kernel_ps_per_sample"].len(),
        s.monitor.messages_received
    );
    assert_counts_add_up(s);
}

#[test]
fn every_sample_arrives_once_in_order_and_equals_the_reference_direct_batch_1() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let mut c = chain("direct", Method::Direct, dir.path());
    c.rate_hz = 2_000.0;
    c.samples = Some(3_000);
    let s = run_chain(&c).unwrap();
    assert_eq!(s.monitor.method.as_deref(), Some("direct"));
    assert_lossless_and_exact(&s, 3_000);
}

#[test]
fn every_sample_arrives_once_in_order_and_equals_the_reference_inverse_batch_37() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let mut c = chain("inv", Method::InversePerSample, dir.path());
    c.rate_hz = 20_000.0;
    c.batch = 37;
    c.samples = Some(20_000);
    c.cores = Cores {
        publisher: None,
        compensator: None,
        monitor: None,
    };
    c.compensator_wait = WaitMode::Event;
    c.monitor_wait = Some(WaitMode::Event);
    let s = run_chain(&c).unwrap();
    assert_eq!(s.monitor.method.as_deref(), Some("inverse-per-sample"));
    assert_eq!(s.publisher.messages_published, 20_000u64.div_ceil(37));
    assert_lossless_and_exact(&s, 20_000);
}

#[test]
fn an_unpaced_stream_may_drop_but_every_sample_is_accounted_for() {
    let _serial = pipeline_common::serial();
    let dir = tempfile::tempdir().unwrap();
    let mut c = chain("unpaced", Method::InverseCached, dir.path());
    c.rate_hz = 0.0;
    c.batch = 1024;
    c.samples = Some(2_000_000);
    c.pacing = Pacing::Auto;
    c.cores = Cores {
        publisher: None,
        compensator: None,
        monitor: None,
    };
    c.compensator_wait = WaitMode::Event;
    // Overloaded on purpose: the monitor's raw queue overflows as the compensator's
    // does, so some received samples have no raw twin left to be checked against.
    c.allow_unverified = true;
    let s = run_chain(&c).unwrap();
    assert_eq!(
        s.monitor_wait,
        WaitMode::Spin,
        "unpinned: no core is shared"
    );
    assert_eq!(s.publisher.pacing, "unpaced");
    assert_eq!(s.samples_published(), 2_000_000);
    assert_counts_add_up(&s);
    // What the monitor lost is what the publisher and compensator could not deliver
    // (undelivered messages are whole batches here).
    if s.samples_lost() > 0 {
        assert!(s.publisher.undelivered_messages + s.compensator.undelivered_messages > 0);
    }
}

#[test]
fn the_monitor_waits_as_documented_for_each_placement() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = ChainConfig::new(
        &exe(),
        "x",
        Method::Direct,
        &dir.path().join("c.toml"),
        dir.path(),
    );
    // Default: paced publisher sleeping on the monitor's core → the monitor spins.
    assert_eq!(c.effective_monitor_wait(), WaitMode::Spin);
    c.pacing = Pacing::Yield;
    assert_eq!(c.effective_monitor_wait(), WaitMode::Yield);
    c.pacing = Pacing::Auto;
    // Batch periods under 40 µs: the publisher yields between batches, so does the
    // monitor.
    c.rate_hz = 1e6;
    c.batch = 16;
    assert_eq!(c.effective_monitor_wait(), WaitMode::Yield);
    c.pacing = Pacing::Spin;
    assert_eq!(c.effective_monitor_wait(), WaitMode::Event);
    c.pacing = Pacing::Auto;
    c.batch = 64;
    assert_eq!(c.effective_monitor_wait(), WaitMode::Spin);
    c.rate_hz = 0.0;
    assert_eq!(c.effective_monitor_wait(), WaitMode::Event);
    c.cores.monitor = Some(1);
    assert_eq!(c.effective_monitor_wait(), WaitMode::Spin);
    c.monitor_wait = Some(WaitMode::Event);
    assert_eq!(c.effective_monitor_wait(), WaitMode::Event);
}
