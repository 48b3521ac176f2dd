//! Every refusal of docs/formats.md: malformed records (line and column named), malformed
//! coefficient files (key named), data that cannot determine every coefficient (axis
//! named) — through the library and through the `mimu` binary, whose failed runs must
//! leave an existing output file untouched.

use crate::calib_common::estimate_options;
use crate::pipeline_common::{check_refusals, refusal, ERROR};
use mimu::coeffs::{Coefficients, CoeffsError};
use mimu::csv_fields::{FieldError, TextError};
use mimu::estimate::{calibrate_record, EstimateError, EstimateOptions};
use mimu::procedure::{PointKind, Procedure};
use mimu::record::{RecordError, HEADER};
use mimu::sensor::FullScale;
use mimu::simulate::truth::ImuTruth;
use mimu::verify::calibrate_simulated;
use std::process::Command;

const GOOD: &str = "p1,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01,1.01";

fn record(lines: &[&str]) -> String {
    let mut s = String::from("# comment\n");
    s.push_str(HEADER);
    s.push('\n');
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

fn refuse(text: &str) -> RecordError {
    match calibrate_record(text.as_bytes(), &EstimateOptions::default()) {
        Err(EstimateError::Record(e)) => e,
        other => panic!("expected a record error, got {other:?}"),
    }
}

#[test]
fn wrong_header_names_line_and_column() {
    let text = format!("# c\n{}\n{GOOD}\n", HEADER.replace("ref_wy", "ref_w_y"));
    let e = refuse(&text);
    assert!(
        matches!(e, RecordError::Text(TextError::Header { .. })),
        "{e}"
    );
    assert_eq!((e.line(), e.column()), (2, Some(4)));
    assert!(e.to_string().contains("line 2, column 4"), "{e}");
}

#[test]
fn missing_header_column_is_named() {
    let short = HEADER.rsplit_once(',').unwrap().0;
    let e = refuse(&format!("{short}\n{GOOD}\n"));
    assert_eq!((e.line(), e.column()), (1, Some(14)));
}

#[test]
fn empty_file_has_no_header() {
    let e = refuse("# only a comment\n");
    assert!(
        matches!(e, RecordError::Text(TextError::MissingHeader { .. })),
        "{e}"
    );
}

#[test]
fn header_without_samples_is_refused() {
    let e = refuse(&record(&[]));
    assert!(matches!(e, RecordError::NoSamples { .. }), "{e}");
}

#[test]
fn wrong_number_of_fields_names_the_line() {
    let e = refuse(&record(&[
        GOOD,
        "p1,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01",
    ]));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::FieldCount { found: 13, .. })
        ),
        "{e}"
    );
    assert_eq!(e.line(), 4);
    let e = refuse(&record(&[&format!("{GOOD},7")]));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::FieldCount { found: 15, .. })
        ),
        "{e}"
    );
}

#[test]
fn unparsable_number_names_line_and_column() {
    let bad = GOOD.replace("-0.4", "-0.4x");
    let e = refuse(&record(&[GOOD, GOOD, &bad]));
    assert!(
        matches!(e, RecordError::Field(FieldError::Number { name: "gy", .. })),
        "{e}"
    );
    assert_eq!((e.line(), e.column()), (5, Some(10)));
    assert!(e.to_string().contains("line 5, column 10 (gy)"), "{e}");
}

#[test]
fn nan_is_refused_naming_line_and_column() {
    let bad = GOOD.replace("0.02", "NaN");
    let e = refuse(&record(&[&bad]));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::NonFinite { name: "ax", .. })
        ),
        "{e}"
    );
    assert_eq!((e.line(), e.column()), (3, Some(12)));
}

#[test]
fn infinity_is_refused_naming_line_and_column() {
    for inf in ["inf", "-infinity", "1e400"] {
        let bad = GOOD.replacen("0,0,0,0,0,1", &format!("0,0,{inf},0,0,1"), 1);
        let e = refuse(&record(&[&bad]));
        assert!(
            matches!(
                e,
                RecordError::Field(FieldError::NonFinite { name: "ref_wz", .. })
            ),
            "{inf}: {e}"
        );
        assert_eq!((e.line(), e.column()), (3, Some(5)));
    }
}

#[test]
fn unknown_kind_names_the_line() {
    let bad = GOOD.replace("static", "spin");
    let e = refuse(&record(&[GOOD, &bad]));
    assert!(matches!(e, RecordError::Kind { .. }), "{e}");
    assert_eq!((e.line(), e.column()), (4, Some(2)));
    assert!(e.to_string().contains("spin"));
}

#[test]
fn reference_change_within_a_point_names_line_and_column() {
    let moved = GOOD.replace("0,0,0,0,0,1", "0,0,0,0,0.5,1");
    let e = refuse(&record(&[
        GOOD,
        "p2,rate,0,0,10,0,0,1,0,0,10,0,0,1",
        &moved,
    ]));
    match &e {
        RecordError::ReferenceChanged {
            point, first_line, ..
        } => {
            assert_eq!(point, "p1");
            assert_eq!(*first_line, 3);
        }
        other => panic!("{other}"),
    }
    assert_eq!((e.line(), e.column()), (5, Some(7)));
    assert!(e.to_string().contains("ref_fy"), "{e}");
}

#[test]
fn kind_change_within_a_point_names_the_line() {
    let other = GOOD.replace("static", "position");
    let e = refuse(&record(&[GOOD, &other]));
    assert!(matches!(e, RecordError::KindChanged { .. }), "{e}");
    assert_eq!(e.line(), 4);
}

#[test]
fn empty_label_is_refused() {
    let e = refuse(&record(&[&GOOD.replacen("p1", "", 1)]));
    assert_eq!((e.line(), e.column()), (3, Some(1)));
}

#[test]
fn overflowing_raw_values_give_an_error_or_finite_coefficients_never_a_panic_or_nan() {
    let mut proc = Procedure::paper();
    proc.samples_per_point = 3;
    proc.repeats = 1;
    let cfg = mimu::simulate::turntable::TurntableConfig::default();
    let bytes = mimu::simulate::turntable::write_record(
        &ImuTruth::default_unit(),
        &proc,
        &cfg,
        1,
        Vec::new(),
        &[],
    )
    .unwrap();
    let text = String::from_utf8(bytes).unwrap();
    for huge in ["1e300", "-1.7e308", "1e-310"] {
        let edited: String = text
            .lines()
            .map(|l| {
                if l.starts_with("zup/+10,") {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f[8] = huge;
                    f.join(",")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        // No full scale, so that the value reaches the fits instead of being left out.
        let options = estimate_options(
            None,
            FullScale {
                gyro: nalgebra::Vector3::repeat(f64::INFINITY),
                ..FullScale::paper_unit()
            },
        );
        match calibrate_record(edited.as_bytes(), &options) {
            Ok(cal) => {
                let c = cal.coefficients();
                let toml = c.to_toml().unwrap();
                assert!(!toml.contains("nan") && !toml.contains("inf"), "{huge}");
            }
            Err(e) => eprintln!("{huge}: {e}"),
        }
    }
}

#[test]
fn a_full_scale_that_leaves_everything_out_says_so() {
    let mut proc = Procedure::paper();
    proc.samples_per_point = 3;
    proc.repeats = 1;
    let bytes = mimu::simulate::turntable::write_record(
        &ImuTruth::default_unit(),
        &proc,
        &mimu::simulate::turntable::TurntableConfig::default(),
        1,
        Vec::new(),
        &[],
    )
    .unwrap();
    let options = estimate_options(
        None,
        FullScale {
            gyro: nalgebra::Vector3::repeat(1.0),
            ..FullScale::paper_unit()
        },
    );
    let e = calibrate_record(&bytes[..], &options).unwrap_err();
    // The points left out come first (named, tests/refusal_causes.rs), then what the
    // estimate could not do without them.
    match &e {
        EstimateError::Saturated {
            sensor: "gyro",
            points,
            without,
            ..
        } => {
            assert!(points.len() > 50, "{e}");
            assert!(
                matches!(
                    **without,
                    EstimateError::TooFewEquations { sensor: "gyro", .. }
                ),
                "{e}"
            );
        }
        other => panic!("expected the saturated points named, got {other}"),
    }
    assert!(e.to_string().contains("left out as saturated"), "{e}");
}

fn paper_without(pred: impl Fn(&mimu::procedure::TestPoint) -> bool) -> Procedure {
    let mut p = Procedure::paper();
    p.samples_per_point = 20;
    p.repeats = 1;
    p.points.retain(|q| !pred(q));
    p
}

#[test]
fn no_z_rate_pairs_is_refused_naming_z() {
    let p = paper_without(|q| q.kind == PointKind::Rate && q.rate_deg_s.z != 0.0);
    match calibrate_simulated(&ImuTruth::default_unit(), &p, 3) {
        Err(
            e @ EstimateError::NotExcited {
                sensor: "gyro",
                axis: "z",
                ..
            },
        ) => {
            let m = e.to_string();
            assert!(m.contains("no rate pairs about z"), "{m}");
        }
        other => panic!("expected the z axis named, got {other:?}"),
    }
}

#[test]
fn all_positions_in_one_plane_is_refused_naming_the_normal_axis() {
    // Keep only the y-down set-up (forces in the x–y plane).
    let p = paper_without(|q| q.kind == PointKind::Position && !q.label.starts_with("ydown"));
    match calibrate_simulated(&ImuTruth::default_unit(), &p, 3) {
        Err(
            e @ EstimateError::NotExcited {
                sensor: "accel",
                axis: "z",
                ..
            },
        ) => {
            assert!(e.to_string().contains("one plane"), "{e}");
        }
        other => panic!("expected the z axis named, got {other:?}"),
    }
}

#[test]
fn no_static_point_is_refused() {
    let p = paper_without(|q| {
        q.kind == PointKind::Static || (q.kind == PointKind::Rate && q.rate_deg_s.norm() == 0.0)
    });
    assert!(matches!(
        calibrate_simulated(&ImuTruth::default_unit(), &p, 3),
        Err(EstimateError::NoStaticPoint)
    ));
}

#[test]
fn too_few_positions_is_refused() {
    let p = paper_without(|q| {
        q.kind == PointKind::Position
            && !["xdown/000", "xdown/090", "ydown/090"].contains(&q.label.as_str())
    });
    assert!(matches!(
        calibrate_simulated(&ImuTruth::default_unit(), &p, 3),
        Err(EstimateError::TooFewEquations {
            sensor: "accel",
            have: 3,
            ..
        })
    ));
}

// ---- coefficient files (docs/formats.md §2) ----

fn good_toml() -> String {
    let c = ImuTruth::default_unit().exact_coefficients().unwrap();
    c.to_toml().unwrap()
}

fn refuse_toml(text: &str) -> CoeffsError {
    match Coefficients::parse(text) {
        Err(e) => e,
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

/// Remove the line of `table` that starts with `key =`.
fn without_key(text: &str, table: &str, key: &str) -> String {
    let mut out = String::new();
    let mut current = String::new();
    for line in text.lines() {
        if line.starts_with('[') {
            current = line.trim_matches(|c| c == '[' || c == ']').to_string();
        }
        if current == table && line.starts_with(&format!("{key} =")) {
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

fn replace_key(text: &str, table: &str, key: &str, value: &str) -> String {
    let mut out = String::new();
    let mut current = String::new();
    for line in text.lines() {
        if line.starts_with('[') {
            current = line.trim_matches(|c| c == '[' || c == ']').to_string();
        }
        if current == table && line.starts_with(&format!("{key} =")) {
            out.push_str(&format!("{key} = {value}\n"));
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

#[test]
fn good_coefficient_file_is_accepted() {
    Coefficients::parse(&good_toml()).unwrap();
}

#[test]
fn missing_required_key_is_named() {
    for (table, key, full) in [
        ("gyro", "k", "gyro.k"),
        ("gyro", "bias", "gyro.bias"),
        ("accel", "k", "accel.k"),
        ("traditional.gyro", "s", "traditional.gyro.s"),
        ("traditional.accel", "c", "traditional.accel.c"),
    ] {
        let e = refuse_toml(&without_key(&good_toml(), table, key));
        assert!(
            matches!(&e, CoeffsError::MissingKey { key, .. } if key == full),
            "{full}: {e}"
        );
        assert!(e.to_string().contains(full));
    }
    let e = refuse_toml(&good_toml().replace("format = \"mimu-coefficients/1\"", ""));
    assert!(e.to_string().contains("format"), "{e}");
}

#[test]
fn missing_required_table_is_named() {
    let text = good_toml();
    let start = text.find("[traditional.accel]").unwrap();
    let end = text.find("[traditional.gyro]").unwrap();
    assert!(start < end);
    let e = refuse_toml(&format!("{}{}", &text[..start], &text[end..]));
    assert!(e.to_string().contains("traditional.accel"), "{e}");
}

#[test]
fn matrix_of_wrong_shape_is_named() {
    let e = refuse_toml(&replace_key(
        &good_toml(),
        "gyro",
        "k",
        "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]",
    ));
    assert!(e.to_string().contains("gyro.k"), "{e}");
    let e = refuse_toml(&replace_key(
        &good_toml(),
        "accel",
        "k",
        "[[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]]",
    ));
    assert!(e.to_string().contains("accel.k[1]"), "{e}");
    let e = refuse_toml(&replace_key(&good_toml(), "gyro", "bias", "[0.1, 0.2]"));
    assert!(e.to_string().contains("gyro.bias"), "{e}");
}

#[test]
fn non_finite_number_is_named() {
    let e = refuse_toml(&replace_key(
        &good_toml(),
        "traditional.gyro",
        "s",
        "[[1.0, 0.0, 0.0], [0.0, nan, 0.0], [0.0, 0.0, 1.0]]",
    ));
    assert!(e.to_string().contains("traditional.gyro.s[1][1]"), "{e}");
    let e = refuse_toml(&replace_key(
        &good_toml(),
        "accel",
        "bias",
        "[0.0, inf, 0.0]",
    ));
    assert!(e.to_string().contains("accel.bias[1]"), "{e}");
}

#[test]
fn singular_s_is_named() {
    let e = refuse_toml(&replace_key(
        &good_toml(),
        "traditional.accel",
        "s",
        "[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]",
    ));
    assert!(
        matches!(&e, CoeffsError::Singular { key, .. } if key == "traditional.accel.s"),
        "{e}"
    );
}

/// 1-based line of the first line of `text` that starts with `prefix`.
fn line_starting(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

/// Refuse `text` and check that the error names the line that starts with `prefix`.
fn refused_at_line(text: &str, prefix: &str) -> CoeffsError {
    let e = refuse_toml(text);
    assert_eq!(e.line(), Some(line_starting(text, prefix)), "{e}");
    e
}

#[test]
fn toml_errors_name_the_line() {
    let text = replace_key(&good_toml(), "accel", "bias", "[0.0, 0.5]");
    let e = refused_at_line(&text, "bias = [0.0, 0.5]");
    assert!(
        e.to_string()
            .contains(&format!("(line {})", e.line().unwrap())),
        "{e}"
    );
    let k = "[[1, 0, 0], [0, \"x\", 0], [0, 0, 1]]";
    let e = refused_at_line(&replace_key(&good_toml(), "gyro", "k", k), "k = [[1, 0, 0]");
    assert_eq!(e.key(), Some("gyro.k[1][1]"), "{e}");
    // Not TOML at all: the line of the syntax error.
    let text = good_toml().replace("[traditional.gyro]", "[traditional.gyro");
    let e = refused_at_line(&text, "[traditional.gyro");
    assert!(matches!(e, CoeffsError::Syntax { .. }), "{e}");
    // Checks after parsing still find the line of their key.
    let s = "[[1, 2, 3], [2, 4, 6], [0, 0, 1]]";
    let text = replace_key(&good_toml(), "traditional.gyro", "s", s);
    refused_at_line(&text, "s = [[1, 2, 3]");
    let text = good_toml().replace("mimu-coefficients/1", "mimu-coefficients/9");
    let e = refused_at_line(&text, "format =");
    assert_eq!(e.key(), Some("format"), "{e}");
}

#[test]
fn vector_with_too_many_elements_is_named() {
    let e = refuse_toml(&replace_key(
        &good_toml(),
        "gyro",
        "bias",
        "[0.1, 0.2, 0.3, 0.4]",
    ));
    assert_eq!(e.key(), Some("gyro.bias"), "{e}");
    assert!(e.to_string().contains("found 4"), "{e}");
}

fn calibrated_toml() -> String {
    let p = paper_without(|_| false);
    let mut c = calibrate_simulated(&ImuTruth::default_unit(), &p, 5)
        .unwrap()
        .coefficients();
    c.full_scale = Some(mimu::sensor::FullScale::paper_unit());
    c.to_toml().unwrap()
}

#[test]
fn coefficient_file_with_uncertainties_sensor_and_diagnostics_round_trips() {
    let text = calibrated_toml();
    let c = Coefficients::parse(&text).unwrap();
    assert!(c.sigma.is_some() && c.full_scale.is_some());
    assert!(c.extra.contains_key("diagnostics"), "{text}");
    assert_eq!(Coefficients::parse(&c.to_toml().unwrap()).unwrap(), c);
    assert_eq!(c.to_toml().unwrap(), text);
}

#[test]
fn hand_written_file_in_the_contract_layout_reads() {
    let text = "format = \"mimu-coefficients/1\"\n\
        \n[gyro]  # direct\nk = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nbias = [0.5, -0.25, 0]\n\
        \n[accel]\nk = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nbias = [0, 0, 0]\n\
        \n[traditional.gyro]\ns = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nc = [-0.5, 0.25, 0]\n\
        \n[traditional.accel]\ns = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nc = [0, 0, 0]\n\
        \n[provenance]\ntool = \"other\"\n";
    let c = Coefficients::parse(text).unwrap();
    assert_eq!(c.direct.gyro.bias.y, -0.25);
    assert!(c.sigma.is_none() && c.full_scale.is_none());
    assert_eq!(c.extra["provenance"]["tool"].as_str(), Some("other"));
    assert_eq!(Coefficients::parse(&c.to_toml().unwrap()).unwrap(), c);
}

#[test]
fn partial_uncertainties_are_refused_naming_the_key() {
    let c = calibrated_toml();
    let e = refuse_toml(&without_key(&c, "traditional.accel", "c_sigma"));
    assert_eq!(e.key(), Some("accel.k_sigma"), "{e}");
    assert!(e.to_string().contains("traditional.accel.c_sigma"), "{e}");
}

#[test]
fn incomplete_sensor_table_is_named() {
    let c = calibrated_toml();
    let e = refuse_toml(&without_key(&c, "sensor", "accel_full_scale"));
    assert!(
        matches!(&e, CoeffsError::MissingKey { key, .. } if key == "sensor.accel_full_scale"),
        "{e}"
    );
    let e = refuse_toml(&replace_key(&c, "sensor", "gyro_full_scale", "[1, nan, 1]"));
    assert_eq!(e.key(), Some("sensor.gyro_full_scale[1]"), "{e}");
}

#[test]
fn non_finite_number_is_refused_on_writing_naming_the_key() {
    let mut c = Coefficients::parse(&good_toml()).unwrap();
    c.direct.accel.k[(2, 1)] = f64::NAN;
    let e = c.to_toml().unwrap_err();
    assert_eq!(e.key(), Some("accel.k[2][1]"), "{e}");
}

#[test]
fn procedure_errors_name_the_key_and_line() {
    let text = "samples_per_point = 10\n\n[[point]]\nlabel = \"a\"\nkind = \"static\"\n\
        rate_deg_s = [0, 0, 0]\nforce_g = [0, 0, 1]\n\n[[point]]\nlabel = \"b\"\n\
        kind = \"spin\"\nrate_deg_s = [0, 0, 0]\nforce_g = [0, 0, 1]\n";
    let e = Procedure::parse(text).unwrap_err();
    assert_eq!(e.key(), Some("point[1].kind"), "{e}");
    assert_eq!(e.line(), Some(11), "{e}");
    let e = Procedure::parse(&text.replace("samples_per_point = 10", "samples_per_point = -1"))
        .unwrap_err();
    assert_eq!(
        (e.key(), e.line()),
        (Some("samples_per_point"), Some(1)),
        "{e}"
    );
    let e = Procedure::parse("repeats = 2\n").unwrap_err();
    assert!(
        matches!(&e, CoeffsError::MissingKey { key, .. } if key == "point"),
        "{e}"
    );
}

#[test]
fn truth_file_errors_name_the_key_and_line() {
    use mimu::simulate::truth_file;
    let text = truth_file::to_toml(&ImuTruth::default_unit());
    let bad = text.replacen("quantum = [", "quantum = [inf, ", 1);
    let e = truth_file::parse(&bad).unwrap_err();
    assert_eq!(e.key(), Some("gyro.quantum[0]"), "{e}");
    assert_eq!(e.line(), Some(line_starting(&bad, "quantum = [inf")), "{e}");
    let bad = text.replacen("range = [", "range = [0, ", 1);
    let e = truth_file::parse(&bad).unwrap_err();
    assert_eq!(e.key(), Some("gyro.range"), "{e}");
}

// ---- the replay reader: the same CSV reader with non-finite values let through ----

#[test]
fn non_finite_values_pass_only_when_allowed() {
    use mimu::record::{ReadOptions, RecordReader};
    let text = record(&[
        GOOD,
        &GOOD.replace("0.6", "NaN"),
        &GOOD.replace("1.01", "-inf"),
    ]);
    let mut strict = RecordReader::new(text.as_bytes());
    strict.next_row().unwrap();
    let e = strict.next_row().unwrap_err();
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::NonFinite {
                line: 4,
                column: 11,
                ..
            })
        ),
        "{e}"
    );
    let options = ReadOptions {
        allow_non_finite: true,
    };
    let mut lenient = RecordReader::with_options(text.as_bytes(), options);
    lenient.next_row().unwrap();
    assert!(lenient.next_row().unwrap().unwrap().gyro_raw.z.is_nan());
    assert_eq!(
        lenient.next_row().unwrap().unwrap().accel_raw.z,
        f64::NEG_INFINITY
    );
    // Everything else is still refused, with its line and column.
    let bad = record(&[GOOD, &GOOD.replace("static", "spin")]);
    let mut lenient = RecordReader::with_options(bad.as_bytes(), options);
    lenient.next_row().unwrap();
    let e = lenient.next_row().unwrap_err();
    assert!(matches!(e, RecordError::Kind { line: 4, .. }), "{e}");
}

#[test]
fn replay_tables_keep_non_finite_values_only_when_lenient() {
    use mimu::pipeline::source::{SampleTable, SourceError};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    std::fs::write(&path, record(&[GOOD, &GOOD.replace("-0.4", "inf")])).unwrap();
    let t = SampleTable::from_record_lenient(&path).unwrap();
    assert_eq!(t.len(), 2);
    assert_eq!(t.gyro[1][1], f32::INFINITY);
    match SampleTable::from_record(&path) {
        Err(SourceError::Record { source, .. }) => {
            assert_eq!((source.line(), source.column()), (4, Some(10)))
        }
        other => panic!("{other:?}"),
    }
    let e = SampleTable::from_record_lenient(&dir.path().join("absent.csv")).unwrap_err();
    assert!(matches!(e, SourceError::Io { .. }), "{e}");
}

// ---- through the binary: exit 1, the message, the old output kept (the shared
// refusal table: no panic, nothing left in the working or temporary directory) ----

fn mimu() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mimu"))
}

#[test]
fn failed_calibrate_exits_nonzero_names_the_line_and_keeps_the_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("bad.csv");
    let out = dir.path().join("coeffs.toml");
    std::fs::write(&rec, record(&[GOOD, &GOOD.replace("0.6", "zz")])).unwrap();
    std::fs::write(&out, "precious").unwrap();
    let (rec, out_arg) = (rec.to_str().unwrap(), out.to_str().unwrap());
    check_refusals(&[refusal(
        &["calibrate", rec, "-o", out_arg],
        ERROR,
        "line 4, column 11 (gz)",
    )]);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "no temporary left"
    );
}

#[test]
fn rank_deficient_record_exits_nonzero_naming_the_axis() {
    let dir = tempfile::tempdir().unwrap();
    let proc_path = dir.path().join("proc.toml");
    let p = paper_without(|q| q.kind == PointKind::Rate && q.rate_deg_s.z != 0.0);
    std::fs::write(&proc_path, p.to_toml()).unwrap();
    let rec = dir.path().join("rec.csv");
    let out = dir.path().join("c.toml");
    let o = mimu()
        .args([
            "simulate",
            "-o",
            rec.to_str().unwrap(),
            "--procedure",
            proc_path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (rec, out_arg) = (rec.to_str().unwrap(), out.to_str().unwrap());
    check_refusals(&[refusal(
        &["calibrate", rec, "-o", out_arg],
        ERROR,
        "do not excite the z axis",
    )]);
    assert!(!out.exists());
}

#[test]
fn bad_coefficient_file_exits_nonzero_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("c.toml");
    std::fs::write(&c, without_key(&good_toml(), "accel", "bias")).unwrap();
    check_refusals(&[refusal(
        &["verify", "--no-files", "--coeffs", c.to_str().unwrap()],
        ERROR,
        "accel.bias",
    )]);
}

#[test]
fn failed_simulate_names_the_procedure_key_and_keeps_the_old_record() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.csv");
    let proc_path = dir.path().join("p.toml");
    std::fs::write(&out, "precious").unwrap();
    std::fs::write(
        &proc_path,
        "[[point]]\nlabel = \"a\"\nkind = \"rate\"\nrate_deg_s = [0, 0, \"fast\"]\nforce_g = [0, 0, 1]\n",
    )
    .unwrap();
    let (out_arg, proc_arg) = (out.to_str().unwrap(), proc_path.to_str().unwrap());
    check_refusals(&[refusal(
        &["simulate", "-o", out_arg, "--procedure", proc_arg],
        ERROR,
        "point[0].rate_deg_s",
    )]);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
}
