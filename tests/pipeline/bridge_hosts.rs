//! `mimu bridge` between two hosts (two network namespaces joined by a veth pair, each
//! with its own /dev/shm, /tmp and /run/mimu: `mimu::testbed`): publisher, compensator
//! and `mimu bridge --export corrected,raw` on host a; `mimu bridge --import
//! corrected,raw` and `mimu monitor` on host b. Nothing crosses but the network.
//!
//! Every sample arrives and is accounted for at 10 kHz in batches of 1 and at 10⁶
//! samples/s in batches of 1024; with the link taken down for 3 s mid-stream (2 kHz,
//! batches of 1: beyond the exporter's queues in the outage) the
//! monitor's loss equals what the sending side reports it could not deliver to the
//! exporter plus what the bridges report dropped, and samples published after the
//! link came back arrive.
//!
//! Every process blocks on events and none is pinned (`Placement::BLOCKING`): on this
//! 2-core machine no core ever has two spinning processes. Needs root (the testbed
//! says so when it is not).

#![cfg(feature = "bridge")]

use crate::pipeline_common::serial;
use mimu::bridge::payload::packed_len;
use mimu::bridge::StreamKind;
use mimu::bridge::{BridgeSummary, StreamSummary};
use mimu::testbed::chain::{self, ChainOutcome, ChainPlan};
use mimu::testbed::Hosts;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mimu"))
}

fn hosts(tag: &str) -> Option<Hosts> {
    Hosts::for_test(tag)
}

fn bridge_report(v: &Option<serde_json::Value>, which: &str) -> BridgeSummary {
    let v = v.clone().unwrap_or_else(|| panic!("no {which} report"));
    serde_json::from_value(v).unwrap_or_else(|e| panic!("{which} report: {e}"))
}

fn stream<'a>(r: &'a BridgeSummary, name: &str) -> &'a StreamSummary {
    r.streams
        .iter()
        .find(|s| s.stream == name)
        .unwrap_or_else(|| panic!("no {name} stream in the {} report", r.direction))
}

/// Messages a sender's report says the subscriber ports named `bridge (pid …)` missed.
fn undelivered_to_bridge(per_port: &[mimu::pipeline::delivery::SubscriberDelivery]) -> u64 {
    per_port
        .iter()
        .filter(|d| d.subscriber.starts_with("bridge"))
        .map(|d| d.undelivered_messages)
        .sum()
}

/// The checks every clean crossing passes: each process exited 0, and every sample
/// published was received on host b, forwarded and published once by each bridge.
fn assert_every_sample_crossed(out: &ChainOutcome, published: u64) {
    assert!(out.all_clean(), "{}", out.describe_failures());
    let m = &out.monitor;
    assert_eq!(out.publisher.samples_published, published);
    assert_eq!(m.stream_samples, Some(published), "end marker's total");
    assert_eq!(m.samples_received + m.samples_lost, published);
    assert_eq!(m.samples_lost, 0, "{}", out.describe_failures());
    assert_eq!(m.out_of_order_messages, 0);
    // Checked against the f64 reference from the imported raw stream.
    assert_eq!(m.verified_samples, published);
    assert_eq!(m.mismatched_samples, 0);
    assert!(m.end_of_stream_seen);
    let export = bridge_report(&out.export, "export");
    let import = bridge_report(&out.import, "import");
    for name in ["corrected", "raw"] {
        let (e, i) = (stream(&export, name), stream(&import, name));
        assert_eq!(e.samples_forwarded, published, "export {name}");
        assert_eq!(e.put_errors, 0, "export {name}");
        assert_eq!(i.samples_published, published, "import {name}");
        assert_eq!(i.accounting.samples_lost, 0, "import {name}");
        assert_eq!(i.wrong_size_messages, 0, "import {name}");
        assert!(i.end_of_stream_delivered, "import {name}");
    }
    assert_eq!(
        undelivered_to_bridge(&out.compensator.undelivered_by_subscriber),
        0
    );
}

#[test]
fn every_sample_crosses_at_10_khz_in_batches_of_one() {
    let _serial = serial();
    let Some(hosts) = hosts("x10k") else {
        return;
    };
    const SAMPLES: u64 = 30_000; // 3 s
    let plan = ChainPlan::new(
        &exe(),
        &chain::unique_instance("x10k"),
        10_000.0,
        1,
        SAMPLES,
    );
    let out = chain::run_chain(&hosts, &plan).unwrap_or_else(|e| panic!("{e}"));
    assert_every_sample_crossed(&out, SAMPLES);
    // One message per sample on each stream.
    let export = bridge_report(&out.export, "export");
    assert_eq!(stream(&export, "corrected").messages_forwarded, SAMPLES);
}

#[test]
fn every_sample_crosses_at_a_million_per_second_in_batches_of_1024() {
    let _serial = serial();
    let Some(hosts) = hosts("x1m") else {
        return;
    };
    const SAMPLES: u64 = 3_072_000; // 3 000 batches, 3 s
    let plan = ChainPlan::new(
        &exe(),
        &chain::unique_instance("x1m"),
        1_000_000.0,
        1024,
        SAMPLES,
    );
    let out = chain::run_chain(&hosts, &plan).unwrap_or_else(|e| panic!("{e}"));
    assert_every_sample_crossed(&out, SAMPLES);
    let export = bridge_report(&out.export, "export");
    assert_eq!(
        stream(&export, "corrected").messages_forwarded,
        SAMPLES / 1024
    );
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[test]
fn a_link_down_for_three_seconds_is_counted_exactly_and_the_stream_resumes() {
    let _serial = serial();
    let Some(hosts) = hosts("xlink") else {
        return;
    };
    // 2 000 messages a second: a 3 s outage is 6 000 messages on each stream, beyond
    // the exporter's iceoryx2 queue (1 024 messages) and its Zenoh queue (sized for
    // the default --stall-budget-ms 250 at 10 kHz × 1: 2 500 messages, which a 1 s
    // outage at 2 kHz no longer exceeds). The messages are packed (161 + 96 B a sample, both streams:
    // 0.5 MB/s), so Linux's default TCP buffers (up to 4 MiB) would hold the whole
    // outage; the link gets buffers of 64 KiB (this namespace's own sysctls, a rig on
    // a slow link), so the exporter blocks within ~0.1 s and the outage must lose.
    const RATE_HZ: f64 = 2_000.0;
    const SAMPLES: u64 = 10_000; // 5 s
    let mut plan = ChainPlan::new(
        &exe(),
        &chain::unique_instance("xlink"),
        RATE_HZ,
        1,
        SAMPLES,
    );
    // The loss is expected: every role exits 0 and reports it.
    plan.allow_loss = true;
    for (host, key) in [
        (&hosts.a, "net.ipv4.tcp_wmem"),
        (&hosts.b, "net.ipv4.tcp_rmem"),
    ] {
        let set = host
            .command("sysctl")
            .args(["-q", "-w", &format!("{key}=4096 16384 65536")])
            .status()
            .unwrap();
        assert!(set.success(), "sysctl {key} in {}", host.name());
    }
    let running = chain::start_chain(&hosts, &plan).unwrap_or_else(|e| panic!("{e}"));
    // Streaming has begun once host a has sent 400 samples' packed messages (0.2 s of
    // the stream; the Zenoh handshake is a few kB).
    let started = Instant::now();
    let per_sample =
        (packed_len(StreamKind::Corrected, 1, 0) + packed_len(StreamKind::Raw, 1, 0)) as u64;
    while hosts.a.iface_bytes().map_or(0, |(_, tx)| tx) < 400 * per_sample {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the stream never started crossing"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    hosts.set_link(false).unwrap();
    std::thread::sleep(Duration::from_secs(3));
    hosts.set_link(true).unwrap();
    let link_up_ns = monotonic_ns();
    let out = running.finish().unwrap_or_else(|e| panic!("{e}"));
    assert!(out.all_clean(), "{}", out.describe_failures());

    let m = &out.monitor;
    let published = out.publisher.samples_published;
    assert_eq!(published, SAMPLES);
    assert_eq!(m.stream_samples, Some(published), "end marker's total");
    assert_eq!(m.samples_received + m.samples_lost, published);
    // 3 s at 2 kHz is 6 000 messages on each stream: beyond the exporter's iceoryx2
    // and Zenoh queues and the link's 64 KiB buffers, so the outage must show as loss.
    assert!(m.samples_lost > 0, "a 3 s outage lost nothing?");

    // Who dropped what (batch 1: one message is one sample). Congestion control Block:
    // the exporter stalls, its iceoryx2 queue fills, and the compensator counts what it
    // could not deliver to `bridge (pid N)`; what Zenoh refused is in put_errors, what
    // went out while no subscriber matched (a link Zenoh closed) in
    // puts_without_subscriber; what
    // went missing between the bridges is the importer's gap beyond the exporter's own;
    // what the importer could not publish or deliver to the monitor is in its report.
    let export = bridge_report(&out.export, "export");
    let import = bridge_report(&out.import, "import");
    let (e, i) = (stream(&export, "corrected"), stream(&import, "corrected"));
    let at_compensator = undelivered_to_bridge(&out.compensator.undelivered_by_subscriber);
    assert_eq!(
        at_compensator, e.accounting.samples_lost,
        "the compensator's and the exporter's counts of the exporter's misses"
    );
    // Signed: a negative figure (the importer lost less than the exporter) is a bug too.
    let between_bridges = i.accounting.samples_lost as i64
        - e.accounting.samples_lost as i64
        - e.put_errors as i64
        - e.puts_without_subscriber as i64;
    let at_importer = i.publish_failures + undelivered_locally(&i.undelivered_by_subscriber);
    let reported = (at_compensator + e.put_errors + e.puts_without_subscriber + at_importer) as i64
        + between_bridges;
    eprintln!(
        "lost {} = compensator → exporter {at_compensator} + put errors {} + puts with no \
         subscriber {} + between the bridges {between_bridges} + at the importer \
         {at_importer}; gaps {}",
        m.samples_lost, e.put_errors, e.puts_without_subscriber, m.gaps
    );
    assert_eq!(m.samples_lost as i64, reported);
    assert_eq!(between_bridges, 0, "Block: Zenoh dropped nothing silently");
    assert_eq!(i.accounting.out_of_order_messages, 0);

    // The stream resumed: the publisher keeps to absolute deadlines from its first
    // batch, so at most (link_up − first_publish) × rate samples (+ 0.1 s of them for a
    // late first batch) were published before the link came back; the monitor
    // received more than that, so samples published after the outage arrived.
    let before_up = (link_up_ns.saturating_sub(out.publisher.first_publish_ns)) as f64 * RATE_HZ
        / 1e9
        + 0.1 * RATE_HZ;
    assert!(
        (m.samples_received as f64) > before_up,
        "received {} samples, at most {before_up:.0} were published before the link came back",
        m.samples_received
    );
    assert!(m.end_of_stream_seen);
}

/// Messages the importer's local publisher could not deliver to any local subscriber
/// (the monitor): every port counts here.
fn undelivered_locally(per_port: &[mimu::pipeline::delivery::SubscriberDelivery]) -> u64 {
    per_port.iter().map(|d| d.undelivered_messages).sum()
}
