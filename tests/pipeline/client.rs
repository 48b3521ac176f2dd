//! The Rust client against real processes: a `RawPublisher` in the test process feeds
//! a spawned `mimu compensate`, whose corrected stream a `CorrectedSubscriber` in the
//! test reads back: every sample once, in order, equal to the f64 reference; a late
//! joiner says what it missed; a second publisher on an instance is refused.

use crate::pipeline_common;

use mimu::client::{
    CorrectedSubscriber, OpenPublisherError, OpenSubscriberError, PublishError, PublisherStats,
    RawPublisher, RawSamples, SubscriberStats,
};
use mimu::coeffs::Coefficients;
use mimu::kernel::reference::compensate_f64;
use mimu::kernel::{Method, WIRE_SCALE};
use mimu::pipeline::clock::now_ns;
use mimu::pipeline::coeffs_source::CoeffsSource;
use mimu::pipeline::delivery::SubscriberDelivery;
use mimu::pipeline::fault::{DeliveryFault, Fault};
use mimu::pipeline::summary::{self, CompensatorSummary};
use pipeline_common::{serial, spawn_role, Cleanup, Kid, ERROR};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Against hangs only; nothing here checks a speed.
const WATCHDOG: Duration = Duration::from_secs(90);

/// Raw value of channel `c` (0..3 gyro, 3..6 accel) of sample `seq`, sensor units
/// (°/s, g): distinct for every sample, inside the default unit's full scale.
fn raw(seq: u64, c: usize) -> f32 {
    let phase = seq as f64 * 0.013 + c as f64;
    let amplitude = if c < 3 { 150.0 } else { 1.5 };
    (amplitude * phase.sin()) as f32
}

/// One batch of samples `first .. first + n` as a driver would hold them.
struct Columns {
    t: Vec<u64>,
    v: [Vec<f32>; 6],
}

impl Columns {
    fn new(first: u64, n: usize) -> Self {
        let t0 = now_ns();
        let seqs = first..first + n as u64;
        Self {
            t: seqs.clone().map(|s| t0 + s * 1000).collect(),
            v: std::array::from_fn(|c| seqs.clone().map(|s| raw(s, c)).collect()),
        }
    }

    fn samples(&self) -> RawSamples<'_> {
        RawSamples {
            sample_ns: &self.t,
            gyro_raw: [&self.v[0], &self.v[1], &self.v[2]],
            accel_raw: [&self.v[3], &self.v[4], &self.v[5]],
            temp_c: &[],
        }
    }
}

/// Publish batches of `sizes` from sequence `first` on (slices, or pushed into a
/// loan for odd batches so both paths are exercised), `gap` apart; the next
/// sequence number.
fn publish_all(p: &mut RawPublisher, first: u64, sizes: &[usize], gap: Duration) -> u64 {
    let mut seq = first;
    for (b, &n) in sizes.iter().enumerate() {
        std::thread::sleep(gap);
        let cols = Columns::new(seq, n);
        if b % 2 == 0 {
            p.publish(&cols.samples()).unwrap();
        } else {
            let mut loan = p.loan().unwrap();
            for i in 0..n {
                let v = |c: usize| cols.v[c][i];
                assert!(loan.push(cols.t[i], [v(0), v(1), v(2)], [v(3), v(4), v(5)]));
            }
            loan.send().unwrap();
        }
        seq += n as u64;
    }
    seq
}

/// A publisher thread (iceoryx2's ports stay in the thread that made them): waits
/// for the compensator, publishes `phases` one after the other (each after a message
/// on `go`, the first at once), reports the sequence after each phase on `done`, then
/// finishes the stream. `file_time` marks the sample times as a recording's; `gap`
/// is the pause before each batch.
fn publisher(
    instance: &str,
    file_time: bool,
    gap: Duration,
    phases: Vec<Vec<usize>>,
    go: mpsc::Receiver<()>,
    done: mpsc::Sender<u64>,
) -> JoinHandle<PublisherStats> {
    let instance = instance.to_string();
    std::thread::spawn(move || {
        let mut p = RawPublisher::open(&instance, 1000.0).unwrap();
        p.set_file_time(file_time);
        assert!(p.wait_for_subscribers(1, WATCHDOG), "no compensator came");
        let mut seq = 0;
        for (i, sizes) in phases.iter().enumerate() {
            if i > 0 {
                go.recv().unwrap();
            }
            seq = publish_all(&mut p, seq, sizes, gap);
            let _ = done.send(seq);
        }
        p.finish()
    })
}

/// One received sample: its sequence number, raw-equivalent outputs and status.
struct Got {
    seq: u64,
    gyro: [f32; 3],
    accel: [f32; 3],
}

/// What a subscriber saw of each batch besides the samples.
#[derive(Default)]
struct Seen {
    samples: Vec<Got>,
    methods: Vec<Option<Method>>,
    coeffs_ids: Vec<u64>,
    raw_units: Vec<bool>,
    file_time: Vec<bool>,
}

/// Take every batch that has arrived.
fn drain(sub: &mut CorrectedSubscriber, seen: &mut Seen) {
    while let Some(b) = sub.receive().unwrap() {
        if b.is_end_of_stream() {
            continue;
        }
        seen.methods.push(b.method());
        seen.coeffs_ids.push(b.coeffs_id());
        seen.raw_units.push(b.raw_units());
        seen.file_time.push(b.file_time());
        let (g, a) = (b.gyro_rad_s(), b.accel_m_s2());
        for i in 0..b.len() {
            seen.samples.push(Got {
                seq: b.first_seq() + i as u64,
                gyro: std::array::from_fn(|k| g[k][i]),
                accel: std::array::from_fn(|k| a[k][i]),
            });
        }
    }
}

/// Receive until `until` holds, blocking on the event between batches.
fn receive_until(
    sub: &mut CorrectedSubscriber,
    seen: &mut Seen,
    mut until: impl FnMut(&SubscriberStats) -> bool,
) {
    let deadline = Instant::now() + WATCHDOG;
    loop {
        drain(sub, seen);
        if until(sub.stats()) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "watchdog: stream stuck at {:?}",
            sub.stats()
        );
        sub.wait(Duration::from_millis(2)).unwrap();
    }
}

/// A running chain: `mimu compensate` with `method` and a publisher thread
/// streaming `phases`. Fields drop in order: the processes before the instance's
/// cleanup.
struct Chain {
    comp: Kid,
    thread: Option<JoinHandle<PublisherStats>>,
    go: mpsc::Sender<()>,
    done: mpsc::Receiver<u64>,
    coeffs: Coefficients,
    inst: String,
    _cleanup: Cleanup,
    _dir: tempfile::TempDir,
}

impl Chain {
    /// Start the chain behind a subscriber opened first (so it misses nothing); the
    /// caller keeps the subscriber. The relay chain also marks its times as a file's.
    fn start(tag: &str, method: &str, phases: Vec<Vec<usize>>) -> (Chain, CorrectedSubscriber) {
        Self::start_paced(tag, method, phases, Duration::ZERO)
    }

    /// As [`Chain::start`], the publisher pausing `gap` before each batch.
    fn start_paced(
        tag: &str,
        method: &str,
        phases: Vec<Vec<usize>>,
        gap: Duration,
    ) -> (Chain, CorrectedSubscriber) {
        let dir = tempfile::tempdir().unwrap();
        let inst = pipeline_common::instance(tag);
        let cleanup = Cleanup(inst.clone());
        let coeffs = CoeffsSource::SimulatedDefault.load().unwrap();
        let file = dir.path().join("coeffs.toml");
        coeffs.write(&file).unwrap();
        let sub = CorrectedSubscriber::open(&inst).unwrap();
        let summary = dir.path().join("compensator.json");
        let args = [
            "--coeffs",
            file.to_str().unwrap(),
            "--method",
            method,
            "--summary",
            summary.to_str().unwrap(),
        ];
        let comp = spawn_role(dir.path(), "compensator", "compensate", &inst, &args);
        let (go, go_rx) = mpsc::channel();
        let (done_tx, done) = mpsc::channel();
        let file_time = method == "relay";
        let thread = Some(publisher(&inst, file_time, gap, phases, go_rx, done_tx));
        let chain = Chain {
            comp,
            thread,
            go,
            done,
            coeffs,
            inst,
            _cleanup: cleanup,
            _dir: dir,
        };
        (chain, sub)
    }

    /// Drop the subscribers first (the compensator lingers while they stay), then
    /// join the publisher and wait for the compensator.
    fn finish(&mut self, subscribers: Vec<CorrectedSubscriber>) -> PublisherStats {
        self.finish_with_exit(subscribers, 0)
    }

    /// As [`Chain::finish`], the compensator exiting with `code`.
    fn finish_with_exit(
        &mut self,
        subscribers: Vec<CorrectedSubscriber>,
        code: i32,
    ) -> PublisherStats {
        drop(subscribers);
        let sent = self.thread.take().unwrap().join().unwrap();
        self.comp.wait_exit(WATCHDOG, code);
        sent
    }

    /// The compensator's final report (after `finish`).
    fn compensator_summary(&self) -> CompensatorSummary {
        summary::read(&self._dir.path().join("compensator.json")).unwrap()
    }
}

/// Everything a subscriber receives until the end marker.
fn read_to_end(sub: &mut CorrectedSubscriber) -> (Seen, SubscriberStats) {
    let mut seen = Seen::default();
    receive_until(sub, &mut seen, |s| s.end_of_stream_seen);
    (seen, sub.stats().clone())
}

/// Every value equals the f64 reference of its raw sample within 32 f32 ε of the
/// computation's magnitude (`Σ|K||N| + |b|`, the monitor's rule).
fn assert_reference(method: Method, coeffs: &Coefficients, samples: &[Got]) {
    let eps = f32::EPSILON as f64;
    let (gs, as_) = WIRE_SCALE;
    for s in samples {
        let n: [f64; 6] = std::array::from_fn(|c| raw(s.seq, c) as f64);
        let (rg, ra) = compensate_f64(method, coeffs, [n[0], n[1], n[2]], [n[3], n[4], n[5]], None);
        let d = &coeffs.direct;
        for k in 0..3 {
            let mag = |m: &mimu::model::DirectModel, off: usize, scale: f64| {
                let sum: f64 = (0..3).map(|j| m.k[(k, j)].abs() * n[off + j].abs()).sum();
                (sum + m.bias[k].abs()) * scale
            };
            let (mg, ma) = (mag(&d.gyro, 0, gs), mag(&d.accel, 3, as_));
            let (eg, ea) = (
                (s.gyro[k] as f64 - rg[k]).abs(),
                (s.accel[k] as f64 - ra[k]).abs(),
            );
            assert!(
                eg <= 32.0 * eps * mg && ea <= 32.0 * eps * ma,
                "sample {} axis {k}: gyro {} vs {}, accel {} vs {}",
                s.seq,
                s.gyro[k],
                rg[k],
                s.accel[k],
                ra[k]
            );
        }
    }
}

fn assert_once_in_order(samples: &[Got], from: u64, to: u64) {
    let seqs: Vec<u64> = samples.iter().map(|s| s.seq).collect();
    let want: Vec<u64> = (from..to).collect();
    assert!(
        seqs == want,
        "sequence {from}..{to} not received once in order"
    );
}

#[test]
fn every_sample_reaches_a_rust_client_once_in_order_with_the_reference_values() {
    let _serial = serial();
    let sizes = vec![1, 7, 1024, 100, 3, 512, 1, 1000, 64, 2];
    let total: u64 = sizes.iter().map(|&n| n as u64).sum();
    let (mut chain, mut sub) = Chain::start("client", "direct", vec![sizes.clone()]);
    let (seen, stats) = read_to_end(&mut sub);
    let sent = chain.finish(vec![sub]);
    let coeffs = &chain.coeffs;

    assert_once_in_order(&seen.samples, 0, total);
    assert_reference(Method::Direct, coeffs, &seen.samples);
    assert_eq!(seen.methods.len(), sizes.len(), "batch boundaries are kept");
    assert!(seen.methods.iter().all(|m| *m == Some(Method::Direct)));
    assert!(seen.coeffs_ids.iter().all(|&id| id == coeffs.id()));
    assert!(seen.raw_units.iter().all(|r| !r));
    assert!(seen.file_time.iter().all(|f| !f));
    assert_eq!(stats.samples_received, total);
    assert_eq!(stats.messages_received, sizes.len() as u64);
    assert_eq!((stats.samples_lost, stats.gaps), (0, 0));
    assert_eq!(stats.out_of_order_messages, 0);
    assert_eq!(stats.first_seq_seen, Some(0));
    assert_eq!(stats.stream_samples, Some(total));
    assert_eq!(stats.stream_id, sent.stream_id);
    assert_eq!(stats.stream_restarts, 0);
    assert_eq!(
        (sent.samples_sent, sent.batches_sent),
        (total, sizes.len() as u64)
    );
    assert_eq!(sent.undelivered_messages, 0);
    assert!(sent.end_of_stream_delivered);
    pipeline_common::assert_no_leftovers(&chain.inst);
}

#[test]
fn a_relay_stream_is_flagged_as_raw_units_and_carries_the_raw_values_and_file_times() {
    let _serial = serial();
    let (mut chain, mut sub) = Chain::start("relay", "relay", vec![vec![10, 20]]);
    let (seen, _) = read_to_end(&mut sub);
    chain.finish(vec![sub]);

    assert_once_in_order(&seen.samples, 0, 30);
    assert!(
        seen.raw_units.iter().all(|&r| r),
        "relay output not flagged"
    );
    assert!(seen.methods.iter().all(|m| *m == Some(Method::Relay)));
    assert!(seen.coeffs_ids.iter().all(|&id| id == 0));
    assert!(
        seen.file_time.iter().all(|&f| f),
        "file-time flag not carried"
    );
    for s in &seen.samples {
        let want: [f32; 6] = std::array::from_fn(|c| raw(s.seq, c));
        assert_eq!([s.gyro, s.accel].concat(), want, "sample {}", s.seq);
    }
}

#[test]
fn a_client_that_joins_late_reports_the_first_sequence_it_saw_and_no_loss() {
    let _serial = serial();
    let phases = vec![vec![50; 10], vec![30; 10]];
    let (mut chain, mut early) = Chain::start("late", "direct", phases);
    // Phase 1 has passed the compensator once the early client has all of it.
    let phase1 = chain.done.recv_timeout(WATCHDOG).unwrap();
    let mut early_seen = Seen::default();
    receive_until(&mut early, &mut early_seen, |s| s.next_seq >= phase1);
    let mut late = CorrectedSubscriber::open(&chain.inst).unwrap();
    chain.go.send(()).unwrap();
    let total = chain.done.recv_timeout(WATCHDOG).unwrap();
    let (late_seen, l) = read_to_end(&mut late);
    receive_until(&mut early, &mut early_seen, |s| s.end_of_stream_seen);
    let e = early.stats().clone();
    chain.finish(vec![early, late]);

    assert_eq!((phase1, total), (500, 800));
    assert_eq!(
        l.first_seq_seen,
        Some(phase1),
        "the late client missed phase 1"
    );
    assert_eq!(l.samples_received, total - phase1);
    assert_eq!(
        (l.samples_lost, l.gaps),
        (0, 0),
        "loss counts from the first seen"
    );
    assert_eq!(l.stream_samples, Some(total));
    assert_once_in_order(&late_seen.samples, phase1, total);
    assert_eq!(e.first_seq_seen, Some(0));
    assert_eq!((e.samples_received, e.samples_lost), (total, 0));
    assert_once_in_order(&early_seen.samples, 0, total);
    pipeline_common::assert_no_leftovers(&chain.inst);
}

#[test]
fn a_slow_clients_losses_are_counted_for_it_by_name_in_the_compensators_summary() {
    let _serial = serial();
    // Phase 2 is three queues of one-sample batches, more than a client that does
    // not read can hold.
    let queue = mimu::pipeline::service::SUBSCRIBER_BUFFER;
    let phases = vec![vec![1; 10], vec![1; 3 * queue]];
    // Paced (10 kHz at most) so that the fast client keeps up.
    let gap = Duration::from_micros(100);
    let (mut chain, mut fast) = Chain::start_paced("slow", "direct", phases, gap);
    let phase1 = chain.done.recv_timeout(WATCHDOG).unwrap();
    let mut fast_seen = Seen::default();
    receive_until(&mut fast, &mut fast_seen, |s| s.next_seq >= phase1);
    let mut slow = CorrectedSubscriber::open(&chain.inst).unwrap();
    chain.go.send(()).unwrap();
    // The fast client reads while phase 2 goes out; the slow one once it is through.
    let mut total = None;
    receive_until(&mut fast, &mut fast_seen, |s| {
        total = total.or_else(|| chain.done.try_recv().ok());
        total.is_some_and(|t| s.next_seq >= t)
    });
    let total = total.unwrap();
    let (_, slow_stats) = read_to_end(&mut slow);
    receive_until(&mut fast, &mut fast_seen, |s| s.end_of_stream_seen);
    let fast_stats = fast.stats().clone();
    // Undelivered messages are a fault of the stream: the compensator exits 3.
    chain.finish_with_exit(vec![fast, slow], 3);
    let c = chain.compensator_summary();

    assert_eq!(
        (fast_stats.samples_received, fast_stats.samples_lost),
        (total, 0)
    );
    let missed = total - phase1 - queue as u64;
    assert_eq!(slow_stats.first_seq_seen, Some(phase1));
    assert_eq!(slow_stats.samples_lost, missed, "{slow_stats:?}");
    // What the client counted from its sequence numbers is what the compensator
    // counted against its name (one-sample batches: messages = samples).
    let name = format!("client (pid {})", std::process::id());
    assert_eq!(c.undelivered_messages, missed, "{c:?}");
    assert_eq!(
        c.undelivered_by_subscriber,
        vec![SubscriberDelivery {
            subscriber: name.clone(),
            undelivered_messages: missed,
        }],
    );
    pipeline_common::assert_fault(&c, "the client's missed messages", |f| {
        f == &Fault::Delivery(DeliveryFault::Undelivered {
            stream: "corrected".into(),
            messages: missed,
            subscriber: name.clone(),
        })
    });
    pipeline_common::assert_no_leftovers(&chain.inst);
}

#[test]
fn a_second_publisher_on_an_instance_is_refused() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let inst = pipeline_common::instance("second");
    let _cleanup = Cleanup(inst.clone());
    let first = RawPublisher::open(&inst, 100.0).unwrap();
    match RawPublisher::open(&inst, 100.0) {
        Err(OpenPublisherError::AlreadyPublishing { service }) => {
            assert_eq!(service, mimu::wire::raw_service_name(&inst))
        }
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!("a second publisher was let in"),
    }
    // `mimu publish` sees the client as the instance's publisher too.
    let mut cli = spawn_role(
        dir.path(),
        "publisher",
        "publish",
        &inst,
        &["--samples", "10", "--wait-subscribers", "0"],
    );
    cli.wait_exit(WATCHDOG, ERROR);
    // The library names the setting, the command line adds its flag.
    let err = cli.stderr_text();
    assert!(
        err.contains("another publisher already streams")
            && err.contains("stop it, or use another instance name (--instance)"),
        "{err}"
    );
    assert!(first.finish().end_of_stream_delivered);
}

#[test]
fn a_bad_batch_or_rate_is_refused_and_uses_no_sequence_number() {
    let _serial = serial();
    let inst = pipeline_common::instance("bad");
    let _cleanup = Cleanup(inst.clone());
    assert!(matches!(
        RawPublisher::open(&inst, -5.0),
        Err(OpenPublisherError::Rate(_))
    ));
    assert!(matches!(
        RawPublisher::open(&inst, f64::NAN),
        Err(OpenPublisherError::Rate(_))
    ));
    let mut p = RawPublisher::open(&inst, 0.0).unwrap();
    let big = Columns::new(0, 1025);
    assert!(matches!(
        p.publish(&big.samples()),
        Err(PublishError::Count(1025))
    ));
    let empty = Columns::new(0, 0);
    assert!(matches!(
        p.publish(&empty.samples()),
        Err(PublishError::Count(0))
    ));
    let ok = Columns::new(0, 4);
    let mut short = ok.samples();
    short.accel_raw[1] = &ok.v[4][..3];
    match p.publish(&short) {
        Err(e @ PublishError::Length { .. }) => {
            assert_eq!(
                e.to_string(),
                "column accel_raw[1] has 3 values, sample_ns has 4"
            )
        }
        other => panic!("not refused for its length: {other:?}"),
    }
    assert!(matches!(
        p.loan().unwrap().send(),
        Err(PublishError::Count(0))
    ));
    let mut full = p.loan().unwrap();
    while full.push(0, [0.0; 3], [0.0; 3]) {}
    assert!(full.is_full());
    drop(full); // unsent: no number used
    assert_eq!(p.stats().samples_sent, 0);
    p.publish(&ok.samples()).unwrap();
    assert_eq!((p.stats().samples_sent, p.stats().batches_sent), (4, 1));
}

#[test]
fn a_client_beyond_the_services_room_is_refused_by_name() {
    let _serial = serial();
    let inst = pipeline_common::instance("room");
    let _cleanup = Cleanup(inst.clone());
    let max = mimu::pipeline::service::MAX_SUBSCRIBERS;
    let clients: Vec<_> = (0..max)
        .map(|_| CorrectedSubscriber::open(&inst).unwrap())
        .collect();
    match CorrectedSubscriber::open(&inst) {
        Err(OpenSubscriberError::NoRoom { service, max: m }) => {
            assert_eq!(service, mimu::wire::corrected_service_name(&inst));
            assert_eq!(m, max);
        }
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!("a client beyond the room was let in"),
    }
    drop(clients);
    assert!(
        CorrectedSubscriber::open(&inst).is_ok(),
        "room again once they left"
    );
}
