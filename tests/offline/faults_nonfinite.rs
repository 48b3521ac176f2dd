//! Non-finite figures and absurd coefficients (issue 11, "Crashes and liveness"): a
//! summary with an infinity reads back, and the coefficient reader refuses a direct `k`
//! no sensor has, naming the key and its line.

use mimu::coeffs::{Coefficients, CoeffsError};
use mimu::pipeline::summary::{self, MonitorSummary, PublisherSummary};
use mimu::simulate::truth::ImuTruth;

fn good() -> Coefficients {
    ImuTruth::default_unit().exact_coefficients().unwrap()
}

/// `good()` with element (i, j) of `[table].k` replaced, as a file's text.
fn with_k(table: &str, i: usize, j: usize, value: f64) -> String {
    let mut c = good();
    let m = match table {
        "gyro" => &mut c.direct.gyro,
        _ => &mut c.direct.accel,
    };
    m.k[(i, j)] = value;
    c.to_toml().unwrap()
}

fn refused(text: &str) -> CoeffsError {
    match Coefficients::parse(text) {
        Err(e) => e,
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

fn line_starting(text: &str, table: &str, prefix: &str) -> usize {
    let start = text
        .lines()
        .position(|l| l == format!("[{table}]"))
        .unwrap();
    start
        + text
            .lines()
            .skip(start)
            .position(|l| l.starts_with(prefix))
            .unwrap()
        + 1
}

/// Defect: `k33 = 1e38` was accepted, the monitor's error overflowed to infinity and
/// the run wrote no report. Now the reader refuses it, naming `gyro.k` and its line.
#[test]
fn a_direct_k_of_1e38_is_refused_naming_the_key() {
    let text = with_k("gyro", 2, 2, 1e38);
    let e = refused(&text);
    assert_eq!(e.key(), Some("gyro.k"), "{e}");
    assert_eq!(e.line(), Some(line_starting(&text, "gyro", "k =")), "{e}");
    assert!(e.to_string().contains("ill-conditioned"), "{e}");
}

#[test]
fn a_rank_deficient_or_huge_direct_k_is_refused() {
    // Third row a copy of the first: rank 2.
    let mut c = good();
    let row = c.direct.accel.k.row(0).into_owned();
    c.direct.accel.k.set_row(2, &row);
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("accel.k"), "{e}");
    assert!(e.to_string().contains("ill-conditioned"), "{e}");
    // Well conditioned but 10⁸ times too large: 5·10⁹ g at the raw full scale.
    let mut c = good();
    c.direct.accel.k *= 1e8;
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("accel.k"), "{e}");
    assert!(e.to_string().contains("beyond any sensor's range"), "{e}");
}

#[test]
fn a_direct_k_that_disagrees_with_s_is_refused() {
    let text = with_k("gyro", 0, 1, 0.3);
    let e = refused(&text);
    assert_eq!(e.key(), Some("gyro.k"), "{e}");
    assert!(e.to_string().contains("traditional.gyro.s"), "{e}");
}

#[test]
fn real_coefficients_still_read() {
    let c = good();
    assert_eq!(Coefficients::parse(&c.to_toml().unwrap()).unwrap(), c);
    let golden = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/golden/coefficients.toml"
    );
    Coefficients::read(std::path::Path::new(golden)).unwrap();
}

/// Defect: an infinite figure was written as JSON `null` and `mimu run` could not read
/// the summary back. Now it is written as "inf" (docs/formats.md) and reads back.
#[test]
fn a_monitor_summary_with_infinities_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("monitor.json");
    let s = MonitorSummary {
        max_error_f32_eps: f64::INFINITY,
        max_abs_error_vs_reference: mimu::pipeline::summary::MaxAbsError {
            gyro_rad_s: f64::NEG_INFINITY,
            accel_m_s2: f64::NAN,
        },
        ..Default::default()
    };
    summary::write(&path, &s).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(r#""max_error_f32_eps": "inf""#), "{text}");
    assert!(text.contains(r#""gyro_rad_s": "-inf""#), "{text}");
    assert!(text.contains(r#""accel_m_s2": "nan""#), "{text}");
    let back: MonitorSummary = summary::read(&path).unwrap();
    assert_eq!(back.max_error_f32_eps, f64::INFINITY);
    assert_eq!(
        back.max_abs_error_vs_reference.gyro_rad_s,
        f64::NEG_INFINITY
    );
    assert!(back.max_abs_error_vs_reference.accel_m_s2.is_nan());
    // Finite figures stay plain numbers.
    let p = PublisherSummary {
        rate_hz: 10_000.0,
        ..Default::default()
    };
    summary::write(&path, &p).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(v["rate_hz"].as_f64(), Some(10_000.0));
}
