//! Calibration from a continuous raw log: the paper's procedure simulated as one log
//! (table accelerations, rotations between orientations, Earth rate turning with the
//! table, encoder-measured rates), segmented, matched to the procedure and calibrated;
//! mismatches refused naming the log time and the point; whole turns against a fixed
//! window; the point record round trip; the command line.

use crate::calib_common::estimate_options;
use mimu::estimate::{calibrate_points, Accumulator, Calibration, EstimateOptions, PointMean};
use mimu::procedure::{PointKind, Procedure};
use mimu::raw_log::RawSample;
use mimu::record::{RecordColumns, RecordWriter};
use mimu::segment::segments_file::{self, SegmentLine};
use mimu::segment::{self, Assigner, Detected, Segment, SegmentError, SegmentOptions, Segmenter};
use mimu::sensor::FullScale;
use mimu::simulate::continuous::{ContinuousConfig, ContinuousLog};
use mimu::simulate::truth::ImuTruth;
use nalgebra::{Matrix3, Vector3};

use crate::sigma_common;

const LATITUDE: f64 = 45.0;

/// The rig at 100 Hz (the tests' logs stay small).
fn rig() -> ContinuousConfig {
    ContinuousConfig {
        sample_rate_hz: 100.0,
        ..ContinuousConfig::default()
    }
}

fn paper(repeats: usize) -> Procedure {
    Procedure {
        repeats,
        ..Procedure::paper()
    }
}

/// The log's samples, in memory.
fn samples(plan: &ContinuousLog, truth: &ImuTruth, seed: u64) -> Vec<RawSample> {
    let mut v = Vec::with_capacity(plan.samples() as usize);
    plan.run(truth, seed, None, |s| {
        v.push(*s);
        Ok::<(), ()>(())
    })
    .unwrap();
    v
}

fn detect(
    log: &[RawSample],
    procedure: &Procedure,
    o: &SegmentOptions,
) -> Result<Detected, SegmentError> {
    let mut s = Segmenter::new(o.block_samples);
    for chunk in log.chunks(4096) {
        s.push_chunk(chunk);
    }
    segment::segment_blocks(&s.finish(), procedure, o)
}

fn points(log: &[RawSample], segments: &[Segment]) -> Vec<PointMean> {
    let mut a = Assigner::new(segments);
    let mut acc = Accumulator::new();
    for s in log {
        if let Some(row) = a.push(s) {
            acc.add(&row).unwrap();
        }
    }
    acc.finish()
}

fn options(truth: &ImuTruth) -> EstimateOptions {
    estimate_options(
        Some(LATITUDE),
        truth.full_scale().unwrap_or(FullScale::unlimited()),
    )
}

/// RMS of (estimate − truth) / σ over K and b of both triads (direct model).
fn rms_normalised_error(cal: &Calibration, truth: &ImuTruth) -> f64 {
    let exact = truth.exact_coefficients().unwrap();
    let mut sum = 0.0;
    for (est, t) in [
        (&cal.gyro, exact.direct.gyro),
        (&cal.accel, exact.direct.accel),
    ] {
        sum += (est.direct.k - t.k)
            .component_div(&est.sigma.k)
            .norm_squared();
        sum += (est.direct.bias - t.bias)
            .component_div(&est.sigma.bias)
            .norm_squared();
    }
    (sum / 24.0).sqrt()
}

/// Largest |estimate − truth| / σ over K and b of both triads (direct model).
fn worst_normalised_error(cal: &Calibration, truth: &ImuTruth) -> (f64, String) {
    let exact = truth.exact_coefficients().unwrap();
    let mut worst = (0.0, String::new());
    for (name, est, t) in [
        ("gyro", &cal.gyro, exact.direct.gyro),
        ("accel", &cal.accel, exact.direct.accel),
    ] {
        for r in 0..3 {
            for c in 0..3 {
                let e = (est.direct.k[(r, c)] - t.k[(r, c)]).abs() / est.sigma.k[(r, c)];
                if e > worst.0 {
                    worst = (e, format!("{name} K[{r}][{c}]"));
                }
            }
            let e = (est.direct.bias[r] - t.bias[r]).abs() / est.sigma.bias[r];
            if e > worst.0 {
                worst = (e, format!("{name} b[{r}]"));
            }
        }
    }
    worst
}

/// The normalised errors (estimate − truth) / σ of K and b of both triads (direct
/// model), as (group, z): `gyro K`, `gyro b`, `accel K`, `accel b`.
fn z_values(cal: &Calibration, truth: &ImuTruth) -> Vec<(&'static str, f64)> {
    let exact = truth.exact_coefficients().unwrap();
    let mut z = Vec::with_capacity(24);
    for (names, est, t) in [
        (["gyro K", "gyro b"], &cal.gyro, exact.direct.gyro),
        (["accel K", "accel b"], &cal.accel, exact.direct.accel),
    ] {
        for i in 0..9 {
            z.push((names[0], (est.direct.k[i] - t.k[i]) / est.sigma.k[i]));
        }
        for j in 0..3 {
            z.push((
                names[1],
                (est.direct.bias[j] - t.bias[j]) / est.sigma.bias[j],
            ));
        }
    }
    z
}

/// The z of every seed in `seeds`, each calibrated from `points_of(seed)` with
/// `options`; the statistics of each group are printed.
fn coverage(
    seeds: std::ops::RangeInclusive<u64>,
    options: &EstimateOptions,
    points_of: impl Fn(u64) -> Vec<PointMean>,
) -> Vec<f64> {
    let truth = ImuTruth::default_unit();
    let mut all = Vec::new();
    for seed in seeds {
        let cal = calibrate_points(&points_of(seed), options).unwrap();
        all.extend(z_values(&cal, &truth));
    }
    for group in ["gyro K", "gyro b", "accel K", "accel b"] {
        let z: Vec<f64> = all.iter().filter(|g| g.0 == group).map(|g| g.1).collect();
        eprintln!("{group}: {}", sigma_common::stats(&z));
    }
    all.into_iter().map(|g| g.1).collect()
}

/// σ coverage of the continuous-log path, detected segmentation, exact table: seeds
/// 1..=20 (plan seed s, noise seed 1000 + s), 480 z over K and b of both triads,
/// against the shared bounds (tests/sigma_common: RMS z 0.8–1.25, ≤ 1 % beyond 3σ).
#[test]
fn detected_logs_of_20_seeds_have_sigma_that_cover_the_errors() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(1);
    let config = ContinuousConfig {
        table_rate_error_deg_s: 0.0,
        ..rig()
    };
    let z = coverage(1..=20, &options(&truth), |seed| {
        let plan = ContinuousLog::plan(&procedure, &config, seed).unwrap();
        let log = samples(&plan, &truth, 1000 + seed);
        let d = detect(&log, &procedure, &SegmentOptions::default()).unwrap();
        points(&log, &d.segments)
    });
    sigma_common::assert_covers("detected log, 20 seeds", &z);
}

/// σ coverage with the table's encoder rates as references (a segments file of the
/// simulated plateaus, rate error 0.02 °/s, encoder noise 0.002 °/s): seeds 1..=20
/// (plan seed s, noise seed 1000 + s), 480 z, the shared bounds.
#[test]
fn encoder_referenced_logs_of_20_seeds_have_sigma_that_cover_the_errors() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(1);
    let options = EstimateOptions {
        pair_tolerance: 2e-2,
        ..options(&truth)
    };
    let z = coverage(1..=20, &options, |seed| {
        let plan = ContinuousLog::plan(&procedure, &rig(), seed).unwrap();
        let segs = segments_file::to_segments(plan.segments(), true);
        points(&samples(&plan, &truth, 1000 + seed), &segs)
    });
    sigma_common::assert_covers("encoder-referenced log, 20 seeds", &z);
}

#[test]
fn a_simulated_log_segments_and_calibrates_within_3_sigma() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(2);
    // An exact table: the commanded rates are the references.
    let config = ContinuousConfig {
        table_rate_error_deg_s: 0.0,
        ..rig()
    };
    let plan = ContinuousLog::plan(&procedure, &config, 3).unwrap();
    let log = samples(&plan, &truth, 4);
    let o = SegmentOptions::default();
    let d = detect(&log, &procedure, &o).unwrap();
    assert_eq!(d.segments.len(), procedure.points.len() * 2);
    // Every detected window lies inside the simulated plateau of its point and the
    // stillness before it (the table settling is steady too).
    let settle_ns = (config.settle_s * 1e9) as u64;
    for (s, truth_seg) in d.segments.iter().zip(plan.segments()) {
        assert_eq!(s.point, truth_seg.point);
        assert!(
            s.window_ns.0 + settle_ns >= truth_seg.start_ns
                && s.window_ns.1 <= truth_seg.end_ns + 1,
            "{}: window {:?} outside the plateau {}..={}",
            s.point,
            s.window_ns,
            truth_seg.start_ns,
            truth_seg.end_ns
        );
    }
    // The look-alike zup/static and zup/0 share one plateau, split in two halves.
    for k in 1..=2 {
        let find = |label: String| d.segments.iter().find(|s| s.point == label).unwrap();
        let (a, b) = (find(format!("zup/static@{k}")), find(format!("zup/0@{k}")));
        assert_eq!(a.window_ns.1, b.window_ns.0);
        let (la, lb) = (a.window_ns.1 - a.window_ns.0, b.window_ns.1 - b.window_ns.0);
        assert!(la.abs_diff(lb) <= 1, "{la} vs {lb}");
    }
    let pts = points(&log, &d.segments);
    let cal = calibrate_points(&pts, &options(&truth)).unwrap();
    let (worst, at) = worst_normalised_error(&cal, &truth);
    let rms = rms_normalised_error(&cal, &truth);
    eprintln!("detected: worst normalised error {worst:.2} at {at}, rms {rms:.2}");
    assert!(worst < 3.0, "{at}: {worst:.2} σ");
    assert!(rms < 1.6, "rms {rms:.2}");
}

#[test]
fn via_the_segments_file_the_measured_references_reach_the_rows_and_calibrate() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(1);
    // An exact table and encoder: the file's references are the true rates.
    let exact = ContinuousConfig {
        table_rate_error_deg_s: 0.0,
        encoder_noise_deg_s: 0.0,
        ..rig()
    };
    let plan = ContinuousLog::plan(&procedure, &exact, 2).unwrap();
    let text = segments_file::write(Vec::new(), &[], plan.segments()).unwrap();
    let lines = segments_file::read(&text[..]).unwrap();
    assert_eq!(lines, plan.segments());
    let log = samples(&plan, &truth, 102);
    let pts = points(&log, &segments_file::to_segments(&lines, true));
    let cal = calibrate_points(&pts, &options(&truth)).unwrap();
    let (worst, at) = worst_normalised_error(&cal, &truth);
    let rms = rms_normalised_error(&cal, &truth);
    eprintln!("segments file: worst normalised error {worst:.2} at {at}, rms {rms:.2}");
    assert!(worst < 3.0, "{at}: {worst:.2} σ");
    assert!(rms < 1.6, "rms {rms:.2}");

    // A real table: the encoder's rates differ from the commanded ones and from each
    // other's opposites (299.98 and −300.02); each point keeps its own.
    let plan = ContinuousLog::plan(&procedure, &rig(), 5).unwrap();
    let lines = plan.segments().to_vec();
    let pts = points(
        &samples(&plan, &truth, 6),
        &segments_file::to_segments(&lines, true),
    );
    let mut differ = 0;
    for (p, l) in pts.iter().zip(&lines) {
        assert_eq!(
            (p.label.as_str(), p.ref_rate_deg_s),
            (l.point.as_str(), l.ref_rate_deg_s)
        );
        let commanded = procedure
            .points
            .iter()
            .find(|q| format!("{}@1", q.label) == l.point)
            .unwrap();
        if l.kind == PointKind::Rate && commanded.rate_deg_s != Vector3::zeros() {
            assert!((l.ref_rate_deg_s - commanded.rate_deg_s).norm() < 0.2);
            differ += (l.ref_rate_deg_s != commanded.rate_deg_s) as usize;
        }
    }
    assert_eq!(
        differ, 58,
        "every nonzero rate point has its measured reference"
    );
}

/// Needs the gyro estimator's tolerant pairing (branch i12-gyro): the encoder's
/// ±Ω are not exact opposites.
#[test]
fn measured_encoder_rates_calibrate_within_3_sigma() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(1);
    let plan = ContinuousLog::plan(&procedure, &rig(), 5).unwrap();
    let segs = segments_file::to_segments(plan.segments(), true);
    let pts = points(&samples(&plan, &truth, 6), &segs);
    // The simulated table's rate error is 0.02 °/s (1σ) at every rate: at the slowest
    // rates (6 °/s) the measured ±Ω differ by up to ~1e-2 relative, beyond the default
    // pair tolerance of 1e-3 (which suits a table whose error is relative).
    let options = EstimateOptions {
        pair_tolerance: 2e-2,
        ..options(&truth)
    };
    let cal = calibrate_points(&pts, &options).unwrap();
    assert!(cal.gyro.unpaired.is_empty(), "{:?}", cal.gyro.unpaired);
    let (worst, at) = worst_normalised_error(&cal, &truth);
    assert!(worst < 3.0, "{at}: {worst:.2} σ");
}

/// The paper's procedure with `edit` applied, simulated, detected against the
/// paper's procedure: the refusal, and the plan of the edited log.
fn refusal(edit: impl FnOnce(&mut Procedure)) -> (SegmentError, ContinuousLog) {
    let truth = ImuTruth::default_unit();
    let mut run = paper(1);
    edit(&mut run);
    let plan = ContinuousLog::plan(&run, &rig(), 8).unwrap();
    let log = samples(&plan, &truth, 9);
    let e = detect(&log, &paper(1), &SegmentOptions::default()).expect_err("refused");
    (e, plan)
}

/// The log time (s) of the simulated plateau of `point`, before its settling.
fn plateau_s(plan: &ContinuousLog, point: &str) -> f64 {
    let s = plan.segments().iter().find(|s| s.point == point).unwrap();
    (s.start_ns - plan.t_ns(0)) as f64 * 1e-9
}

fn check_time(e: &SegmentError, t_s: f64, expected_s: f64) {
    // The steady run starts with the table's settling, before the plateau proper.
    assert!(
        (expected_s - 1.0..=expected_s + 0.1).contains(&t_s),
        "{e}: at {t_s} s, expected near {expected_s} s"
    );
    let text = e.to_string();
    assert!(
        text.contains(&format!("log time {t_s:.3} s (t_ns ")),
        "{text}"
    );
}

#[test]
fn a_missing_plateau_is_refused_naming_the_log_time_and_the_point() {
    let (e, plan) = refusal(|p| p.points.retain(|q| q.label != "xup/+12"));
    match &e {
        SegmentError::Missing {
            point, next, t_s, ..
        } => {
            assert_eq!((point.as_str(), next.as_str()), ("xup/+12@1", "xup/-12@1"));
            check_time(&e, *t_s, plateau_s(&plan, "xup/-12@1"));
        }
        e => panic!("{e}"),
    }
}

#[test]
fn an_extra_plateau_is_refused_naming_the_log_time_and_the_point() {
    let (e, plan) = refusal(|p| {
        let i = p.points.iter().position(|q| q.label == "xup/-30").unwrap();
        let mut extra = p.points[i].clone();
        extra.label = "xup/+50".into();
        extra.rate_deg_s = Vector3::new(50.0, 0.0, 0.0);
        p.points.insert(i + 1, extra);
    });
    match &e {
        SegmentError::Extra { point, t_s, .. } => {
            assert_eq!(point, "xup/+60@1");
            check_time(&e, *t_s, plateau_s(&plan, "xup/+50@1"));
        }
        e => panic!("{e}"),
    }
}

#[test]
fn a_rate_that_does_not_fit_is_refused_naming_the_log_time_and_the_point() {
    let (e, plan) = refusal(|p| {
        let q = p.points.iter_mut().find(|q| q.label == "yup/+24").unwrap();
        q.rate_deg_s = Vector3::new(0.0, 30.0, 0.0);
    });
    match &e {
        SegmentError::Mismatch {
            point, t_s, why, ..
        } => {
            assert_eq!(point, "yup/+24@1");
            assert!(why.contains("measured rate"), "{why}");
            check_time(&e, *t_s, plateau_s(&plan, "yup/+24@1"));
        }
        e => panic!("{e}"),
    }
    // A log shorter than the procedure: the first point without a plateau is named.
    let truth = ImuTruth::default_unit();
    let plan = ContinuousLog::plan(&paper(1), &rig(), 8).unwrap();
    let log = samples(&plan, &truth, 9);
    match detect(&log, &paper(2), &SegmentOptions::default()) {
        Err(SegmentError::Ended { point, left, .. }) => {
            assert_eq!((point.as_str(), left), ("xup/static@2", 95));
        }
        other => panic!("{other:?}"),
    }
}

/// The mean horizontal Earth rate left in each x/y rate point of a noise-free unit,
/// °/s: the largest over the points of |ω − Ω − vertical Earth rate| from the truth's
/// exact direct model.
fn earth_rate_residual(pts: &[PointMean], truth: &ImuTruth) -> f64 {
    let k = truth.direct().unwrap().gyro;
    pts.iter()
        .filter(|p| {
            p.kind == PointKind::Rate
                && p.ref_rate_deg_s.z == 0.0
                && p.ref_rate_deg_s != Vector3::zeros()
        })
        .map(|p| {
            let w = k.k * p.gyro_mean + k.bias;
            let vertical = p.ref_force_g.normalize()
                * (mimu::units::EARTH_RATE_DEG_S * LATITUDE.to_radians().sin());
            (w - p.ref_rate_deg_s - vertical).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn whole_turns_cancel_the_horizontal_earth_rate_that_a_fixed_window_keeps() {
    let truth = ImuTruth::default_unit().without_imperfections();
    let procedure = paper(1);
    let config = ContinuousConfig {
        table_rate_error_deg_s: 0.0,
        ..rig()
    };
    let plan = ContinuousLog::plan(&procedure, &config, 11).unwrap();
    let log = samples(&plan, &truth, 12);
    let exact_k: Matrix3<f64> = truth.direct().unwrap().gyro.k;
    let mut result = Vec::new();
    for whole_turns in [true, false] {
        let o = SegmentOptions {
            whole_turns,
            ..SegmentOptions::default()
        };
        let d = detect(&log, &procedure, &o).unwrap();
        if whole_turns {
            let short: Vec<_> = d.segments.iter().filter(|s| s.short_of_a_turn).collect();
            assert!(short.is_empty(), "{short:?}");
            assert_eq!(d.segments.iter().filter(|s| s.turns.is_some()).count(), 58);
        }
        let pts = points(&log, &d.segments);
        let residual = earth_rate_residual(&pts, &truth);
        let cal = calibrate_points(&pts, &options(&truth)).unwrap();
        let dk = cal.gyro.direct.k - exact_k;
        let k_err = dk[(2, 0)].abs().max(dk[(2, 1)].abs());
        // The error K[z][x], K[z][y] make at the slowest x/y rate, °/s... and at 300.
        eprintln!(
            "whole turns {whole_turns}: largest point residual {residual:.2e} °/s, |ΔK[z][x|y]| {k_err:.2e} ({:.2e} °/s at 300 °/s)",
            k_err * 300.0
        );
        result.push((residual, k_err));
    }
    let (whole, fixed) = (result[0], result[1]);
    assert!(whole.0 < 2e-4, "whole turns leave {:.2e} °/s", whole.0);
    assert!(
        fixed.0 > 5.0 * whole.0,
        "fixed window {:.2e} vs whole {:.2e}",
        fixed.0,
        whole.0
    );
    assert!(whole.1 * 300.0 < 4e-4, "K error {:.2e}", whole.1);
    assert!(
        fixed.1 > 3.0 * whole.1,
        "K error fixed {:.2e} vs whole {:.2e}",
        fixed.1,
        whole.1
    );
}

#[test]
fn the_point_record_of_a_log_calibrates_to_identical_coefficients() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(1);
    let plan = ContinuousLog::plan(&procedure, &rig(), 13).unwrap();
    let log = samples(&plan, &truth, 14);
    let d = detect(&log, &procedure, &SegmentOptions::default()).unwrap();
    let mut a = Assigner::new(&d.segments);
    let mut acc = Accumulator::new();
    let columns = RecordColumns {
        t_ns: true,
        ..RecordColumns::NONE
    };
    let mut w = RecordWriter::with_columns(Vec::new(), &["points".into()], columns).unwrap();
    for s in &log {
        if let Some(row) = a.push(s) {
            acc.add(&row).unwrap();
            w.write_row(&row).unwrap();
        }
    }
    let summary = a.finish();
    assert_eq!(summary.samples, log.len() as u64);
    assert_eq!(
        summary.used.iter().sum::<u64>() + summary.unused,
        summary.samples
    );
    let direct = calibrate_points(&acc.finish(), &options(&truth)).unwrap();
    let record = w.into_inner();
    let back = mimu::estimate::calibrate_record(&record[..], &options(&truth)).unwrap();
    assert_eq!(
        direct.coefficients().to_toml().unwrap(),
        back.coefficients().to_toml().unwrap()
    );
}

#[test]
fn a_detected_segmentation_written_as_a_segments_file_gives_the_same_points() {
    let truth = ImuTruth::default_unit();
    let procedure = paper(1);
    let plan = ContinuousLog::plan(&procedure, &rig(), 15).unwrap();
    let log = samples(&plan, &truth, 16);
    let d = detect(&log, &procedure, &SegmentOptions::default()).unwrap();
    let text =
        segments_file::write(Vec::new(), &[], &segments_file::lines_of(&d.segments)).unwrap();
    let lines: Vec<SegmentLine> = segments_file::read(&text[..]).unwrap();
    // Already whole turns: windowing again keeps them.
    let again = segments_file::to_segments(&lines, true);
    assert_eq!(points(&log, &again), points(&log, &d.segments));
}

fn mimu(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mimu"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run mimu")
}

#[test]
fn the_command_line_simulates_segments_and_calibrates_a_log() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ok = |o: std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let out = ok(mimu(
        &[
            "simulate",
            "--log",
            "log.csv",
            "--segments-out",
            "segs.csv",
            "--repeats",
            "1",
            "--log-rate-hz",
            "100",
            "--seed",
            "21",
        ],
        d,
    ));
    assert!(out.contains("95 segments"), "{out}");
    let out = ok(mimu(
        &[
            "calibrate",
            "--log",
            "log.csv",
            "--repeats",
            "1",
            "--latitude",
            "45",
            "--points-out",
            "pts.csv",
            "--segments-out",
            "det.csv",
            "-o",
            "a.toml",
        ],
        d,
    ));
    assert!(out.contains("segmentation: 95 points"), "{out}");
    assert!(out.contains("xup/+6@1"), "{out}");
    // The point record and the detected segmentation give the same coefficients.
    ok(mimu(
        &["calibrate", "pts.csv", "--latitude", "45", "-o", "b.toml"],
        d,
    ));
    ok(mimu(
        &[
            "calibrate",
            "--log",
            "log.csv",
            "--segments",
            "det.csv",
            "--latitude",
            "45",
            "-o",
            "c.toml",
        ],
        d,
    ));
    let read = |f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read("a.toml"), read("b.toml"));
    assert_eq!(read("a.toml"), read("c.toml"));
    // The simulator's own segments file reads (its measured rates are checked above).
    assert_eq!(
        segments_file::read_path(&d.join("segs.csv")).unwrap().len(),
        95
    );
    // A log of one repeat against two: refused, naming the point and the log time.
    let o = mimu(
        &[
            "calibrate",
            "--log",
            "log.csv",
            "--repeats",
            "2",
            "-o",
            "x.toml",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("xup/static@2") && err.contains("log time"),
        "{err}"
    );
    assert!(!d.join("x.toml").exists());
    // A bad segments file names its line and column.
    std::fs::write(
        d.join("bad.csv"),
        format!("{}\n1,2,p,spin,0,0,0,0,0,1\n", segments_file::HEADER),
    )
    .unwrap();
    let o = mimu(
        &[
            "calibrate",
            "--log",
            "log.csv",
            "--segments",
            "bad.csv",
            "-o",
            "y.toml",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("line 2, column 4"), "{err}");
}

/// The unit: offset-binary counts (midpoint 32768) and a zero-rate output of
/// several °/s. Before offsets were removed the rest level was sought only among
/// plateaus reading under 4 °/s, and the orientations were matched on the raw
/// accelerometer means, so this log was refused at its first plateau.
#[test]
fn a_log_in_offset_binary_counts_with_a_large_zero_rate_output_is_matched() {
    use mimu::simulate::free_handheld::{offset_binary_unit, CountsScale};
    // 8 counts per °/s (±4096 °/s over 16 bits: the paper's 3600 °/s fits), 2048 per g.
    let scale = CountsScale {
        gyro_counts_per_deg_s: 8.0,
        accel_counts_per_g: 2048.0,
        ..CountsScale::default()
    };
    let truth = offset_binary_unit(&ImuTruth::default_unit(), &scale);
    let procedure = paper(1);
    let plan = ContinuousLog::plan(&procedure, &rig(), 5).unwrap();
    let log = samples(&plan, &truth, 6);
    let counts = SegmentOptions {
        gyro_raw_per_deg_s: 8.0,
        accel_raw_per_g: 2048.0,
        ..SegmentOptions::default()
    };
    for (what, o) in [
        (
            "midpoint given",
            SegmentOptions {
                raw_midpoint: 32768.0,
                ..counts
            },
        ),
        ("midpoint found", counts),
    ] {
        let d = detect(&log, &procedure, &o).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(d.segments.len(), procedure.points.len(), "{what}");
        let zero_rate = truth.gyro.model.c;
        assert!(
            (d.rest_level - zero_rate).norm() < 0.5 * 8.0,
            "{what}: {}",
            d.rest_level
        );
        let accel0 = truth.accel.model.c;
        assert!(
            (d.accel_offset - accel0).norm() < 0.1 * 2048.0,
            "{what}: {}",
            d.accel_offset
        );
    }
}
