//! The main job's verdict (issue 23) from given paired times and errors: the median's
//! order-statistics interval, the ranking sentence with its paired factors, "no
//! measurable difference" where an interval includes 1, the cached inverse's saving
//! and loss, and no ranking when the machine was too busy.

use mimu::kernel::Method;
use mimu::pipeline::paired::{GapCounts, PairedTimes};
use mimu::pipeline::run::verdict::{median_ci, points, turn_disturbed, verdict};
use mimu::pipeline::run::{ChainConfig, ChainSummary, RepeatedTurn, RunOutcome};
use mimu::pipeline::summary::{CompensatorSummary, MaxAbsError, MonitorSummary};
use mimu::pipeline::WaitMode;
use rand::{Rng, SeedableRng};
use std::path::Path;

/// Paired times of `messages` 1024-sample messages: each method's nominal ns per
/// message times a common per-message factor (the machine's drift, shared by all
/// methods of a message) and its own ±`jitter` noise.
fn times(nominal: &[(Method, f64)], messages: usize, jitter: f64, seed: u64) -> PairedTimes {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut ns = vec![Vec::new(); nominal.len()];
    for _ in 0..messages {
        let drift = rng.random_range(0.5..3.0);
        for (col, (_, t)) in ns.iter_mut().zip(nominal) {
            col.push((t * drift * rng.random_range(1.0 - jitter..1.0 + jitter)) as u32);
        }
    }
    PairedTimes {
        methods: nominal
            .iter()
            .map(|(m, _)| m.as_str().to_string())
            .collect(),
        ns,
        samples: 1024 * messages as u64,
        untimed_messages: 0,
    }
}

fn chain(method: Method, err: (f64, f64), paired: PairedTimes, gaps: GapCounts) -> ChainSummary {
    let p = Path::new("/x");
    ChainSummary {
        config: ChainConfig::new(p, "i", method, p, p),
        monitor_wait: WaitMode::Spin,
        publisher: Default::default(),
        compensator: CompensatorSummary {
            paired: Some(paired),
            idle_gaps: Some(gaps),
            ..Default::default()
        },
        monitor: MonitorSummary {
            verified_samples: 1000,
            max_abs_error_vs_reference: MaxAbsError {
                gyro_rad_s: err.0,
                accel_m_s2: err.1,
            },
            ..Default::default()
        },
        histograms: Default::default(),
        interrupted: false,
        leftover_files: 0,
        wall_s: 1.0,
        memory: Default::default(),
        rounds: Vec::new(),
    }
}

fn quiet() -> GapCounts {
    GapCounts {
        gaps: 2,
        gap_ns: 200_000,
        max_gap_ns: 120_000,
        observed_ns: 1_000_000_000,
    }
}

/// A run of four chains: direct 2 µs a message, per-sample `per_sample_ns`, cached
/// 1.8 µs with 20× the error, textbook 80 µs.
fn outcome(per_sample_ns: f64, gaps: GapCounts) -> RunOutcome {
    let nominal = [
        (Method::Direct, 2000.0),
        (Method::InversePerSample, per_sample_ns),
        (Method::InverseCached, 1800.0),
        (Method::InverseTextbook, 80_000.0),
    ];
    let errs = [(2e-6, 9e-6), (3e-6, 1.2e-5), (4e-5, 1.8e-4), (5e-7, 2e-6)];
    RunOutcome {
        chains: nominal
            .iter()
            .zip(errs)
            .enumerate()
            .map(|(i, (&(m, _), e))| {
                chain(m, e, times(&nominal, 400, 0.05, 1 + i as u64), gaps.clone())
            })
            .collect(),
        baseline: None,
        stream_s: 1.0,
        rounds: 1,
        coeffs_origin: String::new(),
        wall_s: 5.0,
        repeated: Vec::new(),
    }
}

#[test]
fn the_median_interval_is_the_order_statistics_one() {
    let r = median_ci((1..=101).map(f64::from).rev().collect()).unwrap();
    assert_eq!(r.median, 51.0);
    // n = 101: ranks ⌊(101 − 1.96·√101)/2⌋ = 40 and ⌈1 + (101 + 1.96·√101)/2⌉ = 62.
    assert_eq!((r.lo, r.hi, r.n), (40.0, 62.0, 101));
    assert_eq!(median_ci(vec![1.0; 9]), None, "too few");
    assert_eq!(median_ci([vec![f64::NAN], vec![1.0; 20]].concat()), None);
}

#[test]
fn the_verdict_ranks_by_paired_factor_and_says_what_caching_costs() {
    let v = verdict(&outcome(2600.0, quiet()));
    assert!(
        v.starts_with("verdict: direct is the cheapest exact method"),
        "{v}"
    );
    // The per-message drift cancels in the paired ratio: 1.30 within the 5 % jitter.
    assert!(v.contains("inverse-per-sample costs 1.3"), "{v}");
    assert!(v.contains("inverse-textbook costs 40×"), "{v}");
    assert!(v.contains("inverse-cached saves 10 % (0.90×"), "{v}");
    assert!(v.contains("errs 20× as much"), "{v}");
    let pts = points(&outcome(2600.0, quiet()));
    let tb = pts
        .iter()
        .find(|p| p.method == Method::InverseTextbook)
        .unwrap();
    let r = tb.vs_direct.unwrap();
    // Nominally 40; this seed's 1600 messages put the median 0.25 % below it (about
    // two standard errors): the interval is asked to be narrow and near it.
    assert!(
        r.lo <= r.median && r.median <= r.hi && r.hi / r.lo < 1.05,
        "{r:?}"
    );
    assert!((r.median / 40.0 - 1.0).abs() < 0.005, "{r:?}");
}

#[test]
fn an_interval_including_one_is_no_measurable_difference() {
    let v = verdict(&outcome(2000.0, quiet()));
    assert!(
        v.contains("inverse-per-sample no measurable difference in cost"),
        "{v}"
    );
}

#[test]
fn a_disturbed_machine_or_a_loss_gets_no_ranking() {
    let busy = GapCounts {
        gaps: 900,
        gap_ns: 300_000_000,
        max_gap_ns: 9_000_000,
        observed_ns: 1_000_000_000,
    };
    let v = verdict(&outcome(2600.0, busy));
    assert!(
        v.starts_with("verdict: the machine was too busy to tell"),
        "{v}"
    );
    assert!(v.contains("30.0 %"), "{v}");
    assert!(!v.contains("cheapest"), "{v}");
    let mut lossy = outcome(2600.0, quiet());
    lossy.chains[1].monitor.samples_lost = 1024;
    let v = verdict(&lossy);
    assert!(v.contains("1024 samples lost"), "{v}");
}

/// Set a chain's latency (p50, p99) and served kernel time (ps per sample), as the
/// monitor's percentiles give them.
fn with_latency(mut c: ChainSummary, p50_ns: u64, p99_ns: u64, kernel_ps: u64) -> ChainSummary {
    use mimu::pipeline::histograms::Percentiles;
    let p = |p50, p99| Percentiles {
        count: 1000,
        p50,
        p99,
        ..Default::default()
    };
    c.config.batch = 1024;
    c.monitor
        .histograms
        .insert("e2e_ns".into(), p(p50_ns, p99_ns));
    c.monitor
        .histograms
        .insert("kernel_ps_per_sample".into(), p(kernel_ps, kernel_ps));
    c
}

// Issue 23: the interval took the messages as independent; the messages of one round
// share its process start and the machine's state then, so a shift between rounds
// must widen it. Six rounds of direct whose per-sample ratio moves 1.2 … 1.45.
#[test]
fn the_paired_interval_spans_the_rounds_not_just_the_messages() {
    use mimu::pipeline::run::rounds::RoundSummary;
    use mimu::pipeline::run::verdict::{all_blocks, paired_ci, paired_ratios};
    let mut run = outcome(2600.0, quiet());
    let direct = &mut run.chains[0];
    direct.rounds = (0..6)
        .map(|r| {
            let nominal = [
                (Method::Direct, 2000.0),
                (Method::InversePerSample, 2000.0 * (1.2 + 0.05 * r as f64)),
            ];
            RoundSummary {
                round: r,
                paired: Some(times(&nominal, 400, 0.05, 100 + r as u64)),
                ..Default::default()
            }
        })
        .collect();
    let blocks = all_blocks(&run);
    // Direct's six rounds and the three other chains' one block each.
    assert_eq!(blocks.len(), 9);
    let ratios = paired_ratios(&blocks, Method::InversePerSample, Method::Direct);
    let independent = median_ci(ratios).unwrap();
    let r = paired_ci(&blocks, Method::InversePerSample, Method::Direct).unwrap();
    assert_eq!(r.blocks, 9);
    assert_eq!(r.median, independent.median);
    assert!(
        r.hi - r.lo > 4.0 * (independent.hi - independent.lo),
        "block {r:?} vs independent {independent:?}"
    );
    // One round alone: cut into blocks of consecutive messages, still an interval.
    let one = [blocks[0]];
    let r = paired_ci(&one, Method::InversePerSample, Method::Direct).unwrap();
    assert!(
        r.blocks >= 6 && r.lo <= r.median && r.median <= r.hi,
        "{r:?}"
    );
}

// Issue 23: only the compensator's core was probed; a busy monitor core (the
// publisher's too) or a compensator that never idled ranked all the same.
#[test]
fn a_busy_monitor_core_or_a_backlog_gets_no_ranking() {
    let mut run = outcome(2600.0, quiet());
    run.chains[2].monitor.idle_gaps = Some(GapCounts {
        gaps: 300,
        gap_ns: 100_000_000,
        max_gap_ns: 4_000_000,
        observed_ns: 1_000_000_000,
    });
    let v = verdict(&run);
    assert!(
        v.contains("too busy to tell: the monitor's core lost 10.0 %"),
        "{v}"
    );
    let backlog = outcome(2600.0, GapCounts::default());
    let v = verdict(&backlog);
    assert!(v.contains("busy-poll never found itself idle"), "{v}");
}

// Issue 23: a separate "reading" line could call direct's median excess the machine's
// while the verdict ranked; the one verdict now says how the medians compare with the
// relay's, and when direct's is below the relay's, that the machine moved them.
#[test]
fn the_verdict_says_how_directs_median_stands_to_the_relays() {
    let relay_of = |p50| {
        let paired = times(
            &[(Method::Direct, 2000.0), (Method::Relay, 600.0)],
            400,
            0.05,
            9,
        );
        with_latency(
            chain(Method::Relay, (0.0, 0.0), paired, quiet()),
            p50,
            20_000,
            500,
        )
    };
    let mut run = outcome(2600.0, quiet());
    // Direct: 2 ns/sample, 2.05 µs a message of 1024.
    run.chains[0] = with_latency(run.chains[0].clone(), 12_000, 30_000, 2_000);
    run.baseline = Some(relay_of(10_500));
    let v = verdict(&run);
    assert!(
        v.starts_with("verdict: direct is the cheapest exact method"),
        "{v}"
    );
    assert!(
        v.contains("direct +1.5 µs over the relay (its kernel 2.0 µs a message), as expected"),
        "{v}"
    );
    assert!(v.contains("every p99 within ×2 of the relay's"), "{v}");
    run.baseline = Some(relay_of(13_000));
    let v = verdict(&run);
    assert!(v.contains("direct -1.0 µs over the relay"), "{v}");
    assert!(v.contains("below the relay"), "{v}");
    run.baseline = Some(relay_of(6_000));
    let v = verdict(&run);
    assert!(v.contains("more than its kernel + 1 µs explains"), "{v}");
}

/// Set a chain's stage p99s (µs): publish → compensator, in the compensator,
/// compensator → monitor.
fn with_stages(mut c: ChainSummary, to_c_us: u64, in_c_us: u64, to_m_us: u64) -> ChainSummary {
    use mimu::pipeline::histograms::Percentiles;
    for (tag, us) in [
        ("publish_to_compensator_ns", to_c_us),
        ("compensator_ns", in_c_us),
        ("compensator_to_monitor_ns", to_m_us),
    ] {
        let p = Percentiles {
            count: 1000,
            p50: us * 100,
            p99: us * 1000,
            ..Default::default()
        };
        c.monitor.histograms.insert(tag.into(), p);
    }
    c
}

// Issue 23: a p99 beyond ×2 the relay's was named as the method's, while the stages
// showed the message waiting for a core (the compensator's own work as fast as the
// relay's); the verdict now says whose tail it is.
#[test]
fn a_tail_beyond_the_relays_says_whether_it_waited_for_a_core_or_worked() {
    let mut run = outcome(2600.0, quiet());
    let relay = chain(
        Method::Relay,
        (0.0, 0.0),
        times(&[(Method::Direct, 2000.0)], 400, 0.05, 9),
        quiet(),
    );
    let relay = with_stages(with_latency(relay, 4_000, 30_000, 500), 20, 10, 5);
    run.baseline = Some(relay);
    run.chains[0] = with_latency(run.chains[0].clone(), 6_000, 40_000, 2_000);
    // Per-sample: its p99 ×3.3 the relay's; the message waited 90 µs for the compensator.
    let waited = with_latency(run.chains[1].clone(), 8_000, 100_000, 4_000);
    run.chains[1] = with_stages(waited, 90, 12, 4);
    let v = verdict(&run);
    assert!(
        v.contains(
            "inverse-per-sample ×3.3 (its own work 2 µs of the 70 µs excess, mostly waiting \
             for a core: the machine's)"
        ),
        "{v}"
    );
    // The same tail from the compensator's own work: the method's.
    run.chains[1] = with_stages(run.chains[1].clone(), 30, 60, 4);
    let v = verdict(&run);
    assert!(
        v.contains(
            "inverse-per-sample ×3.3 (its own work 50 µs of the 70 µs excess, mostly its own work)"
        ),
        "{v}"
    );
}

#[test]
fn a_turn_whose_probe_saw_the_machine_is_named_but_a_turn_that_lost_samples_is_kept() {
    let one = |share: f64| GapCounts {
        gaps: 3,
        gap_ns: (share * 1e9) as u64,
        max_gap_ns: 9_000_000,
        observed_ns: 1_000_000_000,
    };
    let direct = |gaps| {
        let t = times(&[(Method::Direct, 2000.0)], 50, 0.05, 1);
        chain(Method::Direct, (2e-6, 9e-6), t, gaps)
    };
    assert_eq!(turn_disturbed(&direct(quiet())), None);
    let why = turn_disturbed(&direct(one(0.153))).expect("a disturbed turn");
    assert!(why.contains("compensator's core lost 15.3 %"), "{why}");
    assert!(why.contains("the longest 9.0 ms"), "{why}");
    // A loss is never a reason to run again: it is counted, and the run says so.
    let mut lossy = direct(one(0.153));
    lossy.monitor.samples_lost = 5;
    assert_eq!(turn_disturbed(&lossy), None);
    // The verdict names the repeated turns.
    let mut o = outcome(3000.0, quiet());
    o.repeated.push(RepeatedTurn {
        method: "direct",
        round: 1,
        why,
    });
    let v = verdict(&o);
    assert!(
        v.starts_with("verdict: direct is the cheapest exact method"),
        "{v}"
    );
    assert!(v.contains("Run again, their figures left out"), "{v}");
    assert!(
        v.contains("direct round 2 (the compensator's core lost 15.3 %"),
        "{v}"
    );
}
