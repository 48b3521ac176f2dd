//! The calibration report as a page: HTML that opens alone (inline SVG plots, no
//! external reference) holding the coefficients, the residuals per rate and the
//! nonlinearity test; Markdown with its plots beside it; the CLI's --report-page.

use mimu::estimate::{calibrate_points, Accumulator, Calibration, EstimateOptions};
use mimu::procedure::Procedure;
use mimu::report_page::{self, PageInput, Provenance};
use mimu::sensor::FullScale;
use mimu::simulate::nonlinear::{self, NonlinearTruth};
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::TurntableConfig;
use mimu::verify::verify_simulated;
use std::path::Path;
use std::process::{Command, Output};

fn nonlinear_calibration() -> Calibration {
    let truth = NonlinearTruth::default_unit_with_ppm(500.0);
    let mut proc = Procedure::paper();
    proc.samples_per_point = 100;
    proc.repeats = 2;
    let mut acc = Accumulator::new();
    let config = TurntableConfig::default();
    nonlinear::simulate_rows(&truth, &proc, &config, 5, |r| acc.add(r)).unwrap();
    let options = EstimateOptions {
        latitude_deg: config.latitude_deg,
        full_scale: FullScale {
            gyro: truth.base.gyro.range,
            accel: truth.base.accel.range,
        },
        ..EstimateOptions::default()
    };
    calibrate_points(&acc.finish(), &options).unwrap()
}

fn provenance() -> Provenance {
    Provenance {
        record_name: "unit-0042 <turntable> & co.csv".into(),
        record_path: "/data/unit-0042.csv".into(),
        rows: 19_000,
        record_modified_utc: Some("2026-12-01 10:00:00".into()),
        created_utc: "2026-12-19 22:00:00".into(),
        coefficients_path: Some("c.toml".into()),
        note: None,
    }
}

/// What makes a page depend on anything outside itself.
fn external_references(page: &str) -> Vec<&'static str> {
    [
        "src=\"http",
        "href=\"http",
        "src='http",
        "<script",
        "<link",
        "<img",
        "url(http",
        "@import",
        "xlink:href=\"http",
    ]
    .into_iter()
    .filter(|p| page.contains(p))
    .collect()
}

#[test]
fn the_html_page_holds_the_coefficients_plots_and_test_and_opens_alone() {
    let cal = nonlinear_calibration();
    let prov = provenance();
    let verification =
        verify_simulated(&ImuTruth::default_unit(), &cal.coefficients(), 20, 9).unwrap();
    let input = PageInput {
        calibration: &cal,
        provenance: &prov,
        verification: Some(&verification),
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cal.html");
    let written = report_page::write_page(&path, &input).unwrap();
    assert_eq!(written, vec![path.clone()]);
    let page = std::fs::read_to_string(&path).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    assert!(page.trim_end().ends_with("</html>"));
    // Three residual plots (about x, y, z) and the ±Ω plot, each a whole SVG.
    assert_eq!(page.matches("<svg").count(), 4, "svg count");
    assert_eq!(page.matches("</svg>").count(), 4);
    assert!(
        !page.contains("<?xml"),
        "an inline SVG keeps no XML declaration"
    );
    assert_eq!(external_references(&page), Vec::<&str>::new());
    assert_eq!(
        page.matches("<table>").count(),
        page.matches("</table>").count()
    );
    // Provenance, escaped.
    assert!(page.contains("unit-0042 &lt;turntable&gt; &amp; co.csv"));
    assert!(!page.contains("<turntable>"));
    // Both models' coefficients with their σ, as the page formats them.
    for (m, s) in [
        (cal.gyro.direct.k[(0, 2)], cal.gyro.sigma.k[(0, 2)]),
        (cal.gyro.direct.bias[1], cal.gyro.sigma.bias[1]),
        (cal.gyro.traditional.s[(2, 2)], cal.gyro.sigma.s[(2, 2)]),
        (cal.accel.direct.k[(1, 0)], cal.accel.sigma.k[(1, 0)]),
        (cal.accel.traditional.c[2], cal.accel.sigma.c[2]),
    ] {
        let cell = format!("{m:+.7} ± {s:.2e}");
        assert!(page.contains(&cell), "missing {cell}");
    }
    // Fit diagnostics, residuals per rate, the test, Table 3.
    assert!(page.contains(&format!("{:.3e}", cal.gyro.direct_fit.condition)));
    assert!(page.contains(&cal.gyro.direct_fit.worst_label));
    assert!(page.contains("<td>zup/+3600</td>"));
    assert!(page.contains("NOT applied at run time"));
    assert_eq!(
        page.matches("<td>yes</td>").count(),
        3,
        "three significant axes"
    );
    assert!(page.contains("Verification (Table 3)"));
    assert!(page.contains("<td>gyro_z</td>"));
    assert!(page.contains("Repeat spread"));
}

#[test]
fn the_markdown_page_has_its_plots_beside_it() {
    let cal = nonlinear_calibration();
    let prov = provenance();
    let input = PageInput {
        calibration: &cal,
        provenance: &prov,
        verification: None,
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("unit.md");
    let written = report_page::write_page(&path, &input).unwrap();
    assert_eq!(written.len(), 5, "{written:?}");
    let page = std::fs::read_to_string(&path).unwrap();
    assert!(page.starts_with("# mimu calibration report"));
    for p in &written[1..] {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with("unit-") && name.ends_with(".svg"),
            "{name}"
        );
        assert!(page.contains(&format!("]({name})")), "{name} not linked");
        let svg = std::fs::read_to_string(p).unwrap();
        assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"));
    }
    assert!(!page.contains("Verification (Table 3)"));
    assert!(page.contains("| x | "));
    // A page path that is neither HTML nor Markdown is refused before writing.
    let bad = dir.path().join("unit.pdf");
    let e = report_page::write_page(&bad, &input).unwrap_err();
    assert!(e.to_string().contains(".html"), "{e}");
    assert!(!bad.exists());
}

fn mimu(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn calibrate_writes_the_page_with_the_verification() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let small = ["--samples-per-point", "40", "--repeats", "2", "--seed", "3"];
    ok(&mimu(
        d,
        &[&["simulate", "-o", "rec.csv"][..], &small].concat(),
    ));
    ok(&mimu(
        d,
        &[
            "simulate",
            "--verification",
            "-o",
            "ver.csv",
            "--samples-per-point",
            "20",
        ],
    ));
    let out = ok(&mimu(
        d,
        &[
            "calibrate",
            "rec.csv",
            "-o",
            "c.toml",
            "--report-page",
            "cal.html",
            "--verification-record",
            "ver.csv",
        ],
    ));
    assert!(out.contains("wrote cal.html"), "{out}");
    assert!(out.contains("residuals per rate point"));
    let page = std::fs::read_to_string(d.join("cal.html")).unwrap();
    assert!(page.contains("<td>rec.csv</td>"));
    assert!(page.contains("Verification (Table 3)"));
    assert_eq!(page.matches("<svg").count(), 4);
    assert_eq!(external_references(&page), Vec::<&str>::new());
    assert!(d.join("c.toml").exists());

    let out = ok(&mimu(
        d,
        &[
            "calibrate",
            "rec.csv",
            "-o",
            "c2.toml",
            "--report-page",
            "cal.md",
        ],
    ));
    assert!(out.contains("wrote cal-residuals-z.svg") || out.contains("cal-residuals-z.svg"));
    assert!(d.join("cal.md").exists() && d.join("cal-plus-minus.svg").exists());

    // A page that is neither .html nor .md is refused before any work, naming the flag.
    let o = mimu(
        d,
        &[
            "calibrate",
            "rec.csv",
            "-o",
            "c3.toml",
            "--report-page",
            "cal.pdf",
        ],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--report-page") && err.contains(".html"),
        "{err}"
    );
    assert!(!d.join("c3.toml").exists());
    // --verification-record needs --report-page.
    let o = mimu(
        d,
        &[
            "calibrate",
            "rec.csv",
            "-o",
            "c4.toml",
            "--verification-record",
            "ver.csv",
        ],
    );
    assert!(!o.status.success());
}
