//! The workflows called directly: simulate → calibrate (a record, a continuous log)
//! → the coefficients against the simulated truth; verify's Table 3; refusals that
//! name their flag; the run's fault and trust totals.

use super::calibrate::{self, CalibrateConfig};
use super::calibrate_log::{self, LogCalibrationConfig, LogPoints};
use super::simulate::{self, LogMotion, Schedule, SimulateConfig, SimulateMode};
use super::verify::{self, VerifyConfig};
use super::WorkflowError;
use crate::estimate::{EstimateOptions, ThermalOptions};
use crate::model::{DirectModel, Imu};
use crate::segment::SegmentOptions;
use crate::simulate::ImuTruth;

/// A simulation of the default unit, seed 1, 100 Hz, no Earth rate.
fn sim(mode: SimulateMode, exact: bool) -> SimulateConfig {
    SimulateConfig {
        mode,
        truth: None,
        truth_degree: 2,
        write_truth: None,
        seed: 1,
        rate_hz: 100.0,
        latitude_deg: None,
        exact,
    }
}

/// The paper's procedure with `samples` per point and one repeat.
fn short_paper(samples: usize) -> Schedule {
    Schedule {
        procedure: None,
        verification: false,
        samples_per_point: Some(samples),
        repeats: Some(1),
    }
}

/// The largest |estimate − truth| of every K and b, relative to `scale` (1, or the
/// estimate's σ element by element).
fn worst_miss(
    est: &Imu<DirectModel>,
    truth: &Imu<DirectModel>,
    sigma: Option<&Imu<crate::coeffs::TriadSigma>>,
) -> f64 {
    let mut worst = 0f64;
    for (e, t, s) in [
        (&est.gyro, &truth.gyro, sigma.map(|s| &s.gyro)),
        (&est.accel, &truth.accel, sigma.map(|s| &s.accel)),
    ] {
        for i in 0..9 {
            let scale = s.map_or(1.0, |s| s.k[i]);
            worst = worst.max((e.k[i] - t.k[i]).abs() / scale);
        }
        for i in 0..3 {
            let scale = s.map_or(1.0, |s| s.bias[i]);
            worst = worst.max((e.bias[i] - t.bias[i]).abs() / scale);
        }
    }
    worst
}

#[test]
fn a_simulated_exact_record_calibrates_to_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (record, coeffs) = (dir.path().join("cal.csv"), dir.path().join("c.toml"));
    let mode = SimulateMode::Record {
        output: record.clone(),
        schedule: short_paper(20),
        chamber: None,
        write_procedure: None,
    };
    let mut out = Vec::new();
    let simulated = simulate::run(&sim(mode, true), &mut out).unwrap();
    assert_eq!(simulated.written, vec![record.clone()]);
    let config = CalibrateConfig {
        record,
        output: coeffs.clone(),
        estimate: EstimateOptions::default(),
        thermal: ThermalOptions::default(),
        report_page: None,
        verification_record: None,
    };
    let cal = calibrate::run(&config, &mut out, &|_| {}).unwrap();
    let truth = ImuTruth::default_unit().direct().unwrap();
    let miss = worst_miss(&cal.coefficients.direct, &truth, None);
    assert!(miss < 1e-9, "largest |K, b − truth| {miss}");
    assert_eq!(cal.rows as usize, simulated.count.unwrap());
    let read = crate::coeffs::Coefficients::read(&coeffs).unwrap();
    assert_eq!(read.direct, cal.coefficients.direct);
    assert!(String::from_utf8(out)
        .unwrap()
        .ends_with(&format!("\nwrote {}\n", coeffs.display())));
}

#[test]
fn a_simulated_continuous_log_calibrates_within_six_sigma_of_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (log, coeffs) = (dir.path().join("log.csv"), dir.path().join("c.toml"));
    let motion = LogMotion {
        rate_hz: 200.0,
        heading_deg: 30.0,
        hold_s: 3.0,
        table_rate_error_deg_s: 0.0,
    };
    let mode = SimulateMode::Log {
        log: log.clone(),
        segments_out: None,
        schedule: short_paper(500),
        motion,
    };
    simulate::run(&sim(mode, false), &mut Vec::new()).unwrap();
    let config = LogCalibrationConfig {
        log,
        points: LogPoints::Detect {
            procedure: None,
            repeats: Some(1),
            segments_out: None,
        },
        points_out: None,
        segment: SegmentOptions::default(),
        raw_range: None,
        estimate: EstimateOptions::default(),
        thermal: ThermalOptions::default(),
        output: coeffs,
    };
    let cal = calibrate_log::run(&config, &mut Vec::new()).unwrap();
    assert_eq!(
        cal.segments.len(),
        crate::procedure::Procedure::paper().points.len()
    );
    let truth = ImuTruth::default_unit().direct().unwrap();
    let sigma = cal.coefficients.sigma.as_ref().expect("the estimate's σ");
    let miss = worst_miss(&cal.coefficients.direct, &truth, Some(sigma));
    assert!(miss < 6.0, "largest |K, b − truth| / σ = {miss}");
}

#[test]
fn a_segments_file_with_a_bad_line_is_refused_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let segments = dir.path().join("segs.csv");
    std::fs::write(&segments, "start_ns,end_ns,point,kind,ref_wx,ref_wy,ref_wz,ref_fx,ref_fy,ref_fz\n10,nope,p1,static,0,0,0,0,0,1\n").unwrap();
    let config = LogCalibrationConfig {
        log: dir.path().join("absent.csv"),
        points: LogPoints::Segments(segments.clone()),
        points_out: None,
        segment: SegmentOptions::default(),
        raw_range: None,
        estimate: EstimateOptions::default(),
        thermal: ThermalOptions::default(),
        output: dir.path().join("c.toml"),
    };
    let e = calibrate_log::run(&config, &mut Vec::new()).unwrap_err();
    let text = chain(&e);
    assert!(text.starts_with(&segments.display().to_string()), "{text}");
    assert!(text.contains("line 2"), "{text}");
}

#[test]
fn a_default_thermal_unit_of_degree_four_is_refused_naming_the_setting() {
    let dir = tempfile::tempdir().unwrap();
    let mode = SimulateMode::WarmUp {
        output: dir.path().join("warm.csv"),
        warm: crate::simulate::warm_up::WarmUp::default(),
    };
    let config = SimulateConfig {
        truth_degree: 4,
        ..sim(mode, false)
    };
    let e = simulate::run(&config, &mut Vec::new()).unwrap_err();
    assert!(matches!(e, WorkflowError::TruthDegree { degree: 4 }), "{e}");
    assert_eq!(e.to_string(), "truth degree 4: must be 1 to 3");
    assert!(!dir.path().join("warm.csv").exists());
}

#[test]
fn verify_of_the_simulated_unit_compensates_every_sweep_below_its_raw_error() {
    let config = VerifyConfig {
        coeffs: None,
        record: None,
        truth: None,
        seed: 1,
        samples_per_point: 50,
        gyro_full_scale: None,
        accel_full_scale: None,
        nominal: Default::default(),
        out_dir: None,
    };
    let mut out = Vec::new();
    let v = verify::run(&config, &mut out).unwrap();
    let rows = v.verification.summary();
    assert!(!rows.is_empty());
    for r in &rows {
        assert!(
            r.direct.max_abs < r.raw.max_abs,
            "{} axis {}: {:?} vs raw {:?}",
            r.sweep,
            r.output_axis,
            r.direct,
            r.raw
        );
    }
    assert!(v.written.is_empty());
    let text = String::from_utf8(out).unwrap();
    assert!(text.starts_with("calibration of the simulated default unit (seed 1):"));
}

/// The error's chain as the command line prints it (messages joined by ": ").
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text = format!("{text}: {s}");
        source = s.source();
    }
    text
}

mod run_totals {
    use crate::kernel::Method;
    use crate::pipeline::run::{ChainConfig, ChainSummary, RunOutcome};
    use std::path::Path;

    fn chain(method: Method) -> ChainSummary {
        let p = Path::new("/x");
        ChainSummary {
            config: ChainConfig::new(p, "i", method, p, p),
            monitor_wait: crate::pipeline::WaitMode::Spin,
            publisher: Default::default(),
            compensator: Default::default(),
            monitor: Default::default(),
            histograms: Default::default(),
            interrupted: false,
            leftover_files: 0,
            wall_s: 1.0,
            memory: Default::default(),
            rounds: Vec::new(),
        }
    }

    fn outcome(chains: Vec<ChainSummary>, baseline: Option<ChainSummary>) -> RunOutcome {
        RunOutcome {
            chains,
            baseline,
            stream_s: 1.0,
            rounds: 1,
            coeffs_origin: "test".into(),
            wall_s: 1.0,
            repeated: Vec::new(),
        }
    }

    #[test]
    fn every_chains_faults_are_named_by_method_and_role() {
        let mut direct = chain(Method::Direct);
        direct.monitor.samples_lost = 3;
        let mut relay = chain(Method::Relay);
        relay.publisher.send_failures = 2;
        let run = outcome(vec![chain(Method::InverseCached), direct], Some(relay));
        let faults = run.faults();
        assert_eq!(faults.len(), 2, "{faults:?}");
        let (d, r) = (Method::Direct.as_str(), Method::Relay.as_str());
        assert!(
            faults[0].starts_with(&format!("{d}, monitor: ")),
            "{faults:?}"
        );
        assert!(
            faults[1].starts_with(&format!("{r}, publisher: ")),
            "{faults:?}"
        );
        assert!(!run.untrusted() && !run.interrupted());
    }

    #[test]
    fn one_refused_sample_or_one_cut_chain_marks_the_whole_run() {
        let mut relay = chain(Method::Relay);
        relay.compensator.units_refused_samples = 1;
        relay.interrupted = true;
        let run = outcome(vec![chain(Method::Direct)], Some(relay));
        assert!(run.untrusted() && run.interrupted());
        assert!(outcome(vec![chain(Method::Direct)], None)
            .faults()
            .is_empty());
    }
}
