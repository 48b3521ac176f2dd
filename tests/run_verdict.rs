//! The main job's verdict (issue 23) from given paired times and errors: the median's
//! order-statistics interval, the ranking sentence with its paired factors, "no
//! measurable difference" where an interval includes 1, the cached inverse's saving
//! and loss, and no ranking when the machine was too busy.

use mimu::kernel::Method;
use mimu::pipeline::paired::{GapCounts, PairedTimes};
use mimu::pipeline::run::verdict::{median_ci, points, verdict};
use mimu::pipeline::run::{ChainConfig, ChainSummary, RunOutcome};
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
        coeffs_origin: String::new(),
        wall_s: 5.0,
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
    assert!(v.contains("inverse-cached costs 0.9"), "{v}");
    assert!(v.contains("errs 20× as much"), "{v}");
    let pts = points(&outcome(2600.0, quiet()));
    let tb = pts
        .iter()
        .find(|p| p.method == Method::InverseTextbook)
        .unwrap();
    let r = tb.vs_direct.unwrap();
    assert!(r.lo < 40.0 && 40.0 < r.hi && r.hi / r.lo < 1.05, "{r:?}");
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
