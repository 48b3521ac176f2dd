//! The simulator's side of the calibration over temperature: the record's optional
//! `t_ns` and `temp_c` columns, the thermal truth, the chamber record and the exact
//! thermal coefficients.

use mimu::coeffs::Coefficients;
use mimu::csv_fields::FieldError;
use mimu::procedure::{PointKind, Procedure};
use mimu::record::{RecordColumns, RecordError, RecordReader, RecordWriter, Row, HEADER};
use mimu::simulate::chamber::{
    simulate_thermal_rows, split_plateau, write_thermal_record, Chamber,
};
use mimu::simulate::turntable::TurntableConfig;
use mimu::simulate::ThermalTruth;
use nalgebra::Vector3;
use std::collections::HashMap;

const GOOD: &str = "p1,static,0,0,0,0,0,1,0.5,-0.4,0.6,0.02,-0.01,1.01";

fn read_err(text: &str) -> RecordError {
    let mut r = RecordReader::new(text.as_bytes());
    loop {
        match r.next_row() {
            Ok(Some(_)) => continue,
            Ok(None) => panic!("expected an error reading\n{text}"),
            Err(e) => return e,
        }
    }
}

fn row(point: &str, t_ns: u64, temp_c: f64) -> Row<'_> {
    Row {
        line: 0,
        point,
        kind: PointKind::Rate,
        ref_rate_deg_s: Vector3::new(0.0, 0.0, -6.0),
        ref_force_g: Vector3::z(),
        gyro_raw: Vector3::new(0.1, 1.0 / 3.0, -6.02),
        accel_raw: Vector3::new(0.01, -0.02, 1.003),
        t_ns: Some(t_ns),
        temp_c: Some(temp_c),
        ref_rot_deg: Vector3::zeros(),
    }
}

#[test]
fn optional_columns_round_trip_bit_exact() {
    let columns = RecordColumns {
        t_ns: true,
        temp_c: true,
        ..RecordColumns::NONE
    };
    let rows = [
        row("p1-20C/zup/-6@1", 0, -19.99),
        row("p1-20C/zup/-6@1", 10_000_000, 0.1 + 0.2),
        row("p2+5C/zup/-6@1", u64::MAX, -273.0),
    ];
    let mut w = RecordWriter::with_columns(Vec::new(), &["c".into()], columns).unwrap();
    for r in &rows {
        w.write_row(r).unwrap();
    }
    let text = String::from_utf8(w.into_inner()).unwrap();
    assert!(text.contains(&format!("{HEADER},t_ns,temp_c\n")), "{text}");
    let mut r = RecordReader::new(text.as_bytes());
    assert_eq!(r.columns().unwrap(), columns);
    for want in &rows {
        let got = r.next_row().unwrap().unwrap();
        assert_eq!(Row { line: 0, ..got }, *want);
    }
    assert!(r.next_row().unwrap().is_none());
}

#[test]
fn optional_columns_may_come_in_any_order_or_alone() {
    let text = format!("{HEADER},temp_c,t_ns\n{GOOD},31.5,1000\n");
    let mut r = RecordReader::new(text.as_bytes());
    let got = r.next_row().unwrap().unwrap();
    assert_eq!((got.t_ns, got.temp_c), (Some(1000), Some(31.5)));
    let text = format!("{HEADER},temp_c\n{GOOD},31.5\n");
    let mut r = RecordReader::new(text.as_bytes());
    let got = r.next_row().unwrap().unwrap();
    assert_eq!((got.t_ns, got.temp_c), (None, Some(31.5)));
    // Format 1 has neither.
    let text = format!("{HEADER}\n{GOOD}\n");
    let mut r = RecordReader::new(text.as_bytes());
    let got = r.next_row().unwrap().unwrap();
    assert_eq!((got.t_ns, got.temp_c), (None, None));
}

#[test]
fn format_1_writer_leaves_the_optional_values_out() {
    let mut w = RecordWriter::new(Vec::new(), &[]).unwrap();
    w.write_row(&row("a", 5, 20.0)).unwrap();
    let text = String::from_utf8(w.into_inner()).unwrap();
    assert_eq!(text.lines().nth(1).unwrap().split(',').count(), 14);
    // A record with a column needs the value.
    let columns = RecordColumns {
        t_ns: false,
        temp_c: true,
        ..RecordColumns::NONE
    };
    let mut w = RecordWriter::with_columns(Vec::new(), &[], columns).unwrap();
    let no_temp = Row {
        temp_c: None,
        ..row("a", 5, 20.0)
    };
    assert!(w.write_row(&no_temp).is_err());
    assert!(w.write_row(&row("a", 5, f64::NAN)).is_err());
}

#[test]
fn an_unknown_column_is_named() {
    let e = read_err(&format!("# c\n{HEADER},t_ns,temp\n{GOOD},1,2\n"));
    assert!(matches!(e, RecordError::UnknownColumn { .. }), "{e}");
    assert_eq!((e.line(), e.column()), (2, Some(16)));
    assert!(e.to_string().contains("`temp`"), "{e}");
}

#[test]
fn a_column_twice_is_refused() {
    let e = read_err(&format!("{HEADER},temp_c,temp_c\n{GOOD},1,2\n"));
    assert!(matches!(e, RecordError::DuplicateColumn { .. }), "{e}");
    assert_eq!((e.line(), e.column()), (1, Some(16)));
}

#[test]
fn rotation_columns_come_together_and_a_rotation_needs_times() {
    // Two of the three rotation columns: refused on the header, naming the missing one.
    let e = read_err(&format!("{HEADER},ref_rot_x,ref_rot_y\n{GOOD},0,0\n"));
    assert!(matches!(e, RecordError::Rotation { .. }), "{e}");
    assert_eq!((e.line(), e.column()), (1, Some(15)));
    assert!(e.to_string().contains("add ref_rot_z"), "{e}");
    // A rotation point in a record without t_ns.
    let e = read_err(&format!(
        "{HEADER},ref_rot_x,ref_rot_y,ref_rot_z\n{},90,0,0\n",
        GOOD.replace("static", "rotation")
    ));
    assert!(matches!(e, RecordError::Rotation { .. }), "{e}");
    assert_eq!((e.line(), e.column()), (2, Some(2)));
    assert!(e.to_string().contains("t_ns"), "{e}");
    // With t_ns it reads, the rotation vector on the row.
    let text = format!(
        "{HEADER},t_ns,ref_rot_x,ref_rot_y,ref_rot_z\n{},5,90,0,-1.5\n",
        GOOD.replace("static", "rotation")
    );
    let mut r = RecordReader::new(text.as_bytes());
    let row = r.next_row().unwrap().unwrap();
    assert_eq!(row.ref_rot_deg, Vector3::new(90.0, 0.0, -1.5));
    // A nonzero rotation vector on another kind is refused, naming its column.
    let e = read_err(&format!(
        "{HEADER},t_ns,ref_rot_x,ref_rot_y,ref_rot_z\n{GOOD},5,0,3,0\n"
    ));
    assert_eq!((e.line(), e.column()), (2, Some(17)));
    assert!(e.to_string().contains("ref_rot_y"), "{e}");
}

#[test]
fn a_non_finite_temperature_names_line_and_column() {
    let e = read_err(&format!(
        "{HEADER},t_ns,temp_c\n{GOOD},0,25\n{GOOD},1,inf\n"
    ));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::NonFinite { name: "temp_c", .. })
        ),
        "{e}"
    );
    assert_eq!((e.line(), e.column()), (3, Some(16)));
    let e = read_err(&format!("{HEADER},temp_c\n{GOOD},warm\n"));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::Number { name: "temp_c", .. })
        ),
        "{e}"
    );
    assert_eq!((e.line(), e.column()), (2, Some(15)));
}

#[test]
fn a_bad_time_names_line_and_column() {
    for bad in ["-1", "1.5", "1e9", "x"] {
        let e = read_err(&format!("{HEADER},temp_c,t_ns\n{GOOD},25,{bad}\n"));
        assert!(
            matches!(e, RecordError::Field(FieldError::Time { .. })),
            "{bad}: {e}"
        );
        assert_eq!((e.line(), e.column()), (2, Some(16)), "{bad}");
    }
    let e = read_err(&format!("{HEADER},t_ns\n{GOOD}\n"));
    assert!(
        matches!(
            e,
            RecordError::Field(FieldError::FieldCount {
                expected: 15,
                found: 14,
                ..
            })
        ),
        "{e}"
    );
}

#[test]
fn time_going_backwards_within_a_point_is_refused() {
    let other = GOOD.replace("p1,", "p2,");
    // p2 may start earlier than p1 ended, and p1 may resume later (points need not be
    // contiguous); p1 going back from 300 to 250 is refused at line 5.
    let text = format!("{HEADER},t_ns\n{GOOD},100\n{GOOD},300\n{other},50\n{GOOD},250\n");
    let e = read_err(&text);
    match &e {
        RecordError::TimeBackwards {
            was,
            was_line,
            now,
            point,
            ..
        } => assert_eq!((*was, *was_line, *now, point.as_str()), (300, 3, 250, "p1")),
        _ => panic!("{e}"),
    }
    assert_eq!((e.line(), e.column()), (5, Some(15)));
    let ok = format!("{HEADER},t_ns\n{GOOD},100\n{other},50\n{GOOD},100\n{other},60\n");
    let mut r = RecordReader::new(ok.as_bytes());
    while r.next_row().unwrap().is_some() {}
}

fn small_procedure() -> Procedure {
    let mut p = Procedure::paper();
    p.samples_per_point = 20;
    p.repeats = 2;
    p
}

/// (label, t_ns, temp_c, kind, ref rate, ref force, gyro, accel) of every row.
type Owned = (
    String,
    u64,
    f64,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
);

fn thermal_rows(truth: &ThermalTruth, chamber: &Chamber, config: &TurntableConfig) -> Vec<Owned> {
    let mut rows = Vec::new();
    simulate_thermal_rows(truth, &small_procedure(), chamber, config, 7, |r| {
        rows.push((
            r.point.to_string(),
            r.t_ns.unwrap(),
            r.temp_c.unwrap(),
            r.ref_rate_deg_s,
            r.ref_force_g,
            r.gyro_raw,
            r.accel_raw,
        ));
        Ok::<_, ()>(())
    })
    .unwrap();
    rows
}

#[test]
fn thermal_record_reads_its_plateaus_within_the_sensor_noise() {
    let truth = ThermalTruth::default_unit();
    let chamber = Chamber::default();
    let bytes = write_thermal_record(
        &truth,
        &small_procedure(),
        &chamber,
        &TurntableConfig::default(),
        3,
        Vec::new(),
        &[],
    )
    .unwrap();
    let mut r = RecordReader::new(&bytes[..]);
    let s = truth.sensor;
    let tolerance = 5.0 * s.noise_sigma_c + s.quantum_c;
    let mut per_plateau: HashMap<usize, (f64, usize)> = HashMap::new();
    let mut last_t = 0;
    while let Some(row) = r.next_row().unwrap() {
        let (k, plateau_c, _) = split_plateau(row.point).expect("a plateau label");
        assert_eq!(plateau_c, chamber.plateaus_c[k - 1]);
        let temp = row.temp_c.unwrap();
        assert!(
            (temp - plateau_c).abs() < tolerance,
            "{}: {temp}",
            row.point
        );
        let t = row.t_ns.unwrap();
        assert!(
            t > last_t,
            "the record's time runs on across points and plateaus"
        );
        last_t = t;
        let e = per_plateau.entry(k).or_default();
        e.0 += temp - plateau_c;
        e.1 += 1;
    }
    assert_eq!(per_plateau.len(), 4);
    for (k, (sum, n)) in per_plateau {
        let mean = sum / n as f64;
        // The mean of n noisy, quantized readings: within 5σ/√n and half a quantum.
        let bound = 5.0 * s.noise_sigma_c / (n as f64).sqrt() + 0.5 * s.quantum_c;
        assert!(mean.abs() < bound, "plateau {k}: mean offset {mean}");
    }
}

#[test]
fn noise_free_thermal_record_is_the_forward_model_at_the_die_temperature() {
    // A short soak: the die is still moving while the points are recorded, so every
    // row has its own temperature.
    let truth = ThermalTruth::with_degree(3)
        .unwrap()
        .without_imperfections();
    let chamber = Chamber {
        soak_s: 60.0,
        ..Chamber::default()
    };
    let config = TurntableConfig {
        latitude_deg: None,
        ..TurntableConfig::default()
    };
    let rows = thermal_rows(&truth, &chamber, &config);
    assert_eq!(rows.len(), small_procedure().rows() * 4);
    let mut temps = Vec::new();
    for (label, _, temp, rate, force, gyro, accel) in &rows {
        let unit = truth.at(*temp);
        let g = unit.gyro.model.s * rate + unit.gyro.model.c;
        let a = unit.accel.model.s * force + unit.accel.model.c;
        assert!((g - gyro).abs().max() < 1e-9, "{label}: {g} vs {gyro}");
        assert!((a - accel).abs().max() < 1e-12, "{label}");
        temps.push(*temp);
    }
    // The die is still settling: within a plateau the temperature moves.
    let first = &rows[..small_procedure().rows()];
    let spread = first.iter().map(|r| r.2).fold(f64::NEG_INFINITY, f64::max)
        - first.iter().map(|r| r.2).fold(f64::INFINITY, f64::min);
    assert!(spread > 1.0, "spread {spread}");
}

#[test]
fn at_the_reference_temperature_the_thermal_unit_is_its_base() {
    for d in 1..=3 {
        let t = ThermalTruth::with_degree(d).unwrap();
        assert_eq!(t.at(t.t_ref_c()), t.base);
    }
}

/// The documented bounds of `exact_coefficients`' direct fit of the default unit over
/// −20 … 55 °C, fit degree = truth degree 1, 2, 3: (K elements, gyro bias °/s, accel
/// bias g). Measured: K 7.3e-5, 1.6e-5, 3.1e-6; gyro bias 6.5, 2.4, 0.86 mdeg/s; accel
/// bias 44, 6.0, 5.6 µg.
const FIT_BOUND: [(f64, f64, f64); 3] =
    [(1e-4, 7e-3, 5e-5), (2e-5, 3e-3, 1e-5), (4e-6, 1e-3, 1e-5)];

#[test]
fn exact_coefficients_direct_terms_are_s_inverse_within_the_fit_error() {
    let range = [-20.0, 55.0];
    for d in 1..=3 {
        let truth = ThermalTruth::with_degree(d).unwrap();
        let c = truth.exact_coefficients(range, d).unwrap();
        let err = truth.max_direct_error(&c, range).unwrap();
        let (k, gyro_bias, accel_bias) = FIT_BOUND[d - 1];
        assert!(
            err.gyro.k_max < k && err.accel.k_max < k,
            "degree {d}: {err:?}"
        );
        assert!(err.gyro.bias_max < gyro_bias, "degree {d}: {err:?}");
        assert!(err.accel.bias_max < accel_bias, "degree {d}: {err:?}");
        // One degree more than the truth's fits the direct form much better.
        if d < 3 {
            let more = truth.exact_coefficients(range, d + 1).unwrap();
            let e = truth.max_direct_error(&more, range).unwrap();
            assert!(e.gyro.k_max < 0.1 * err.gyro.k_max, "{e:?} vs {err:?}");
        }
        // The traditional terms are the truth's: exact at every temperature.
        for t in [-20.0, 0.0, 25.0, 41.3, 55.0] {
            let unit = truth.at(t);
            let trad = c.traditional_at(t);
            assert_eq!(trad.gyro, unit.gyro.model);
            assert_eq!(trad.accel, unit.accel.model);
        }
        // A valid /2 file.
        let text = c.to_toml().unwrap();
        assert!(text.contains("mimu-coefficients/2"));
        let back = Coefficients::parse(&text).unwrap();
        assert_eq!(back.thermal, c.thermal);
    }
}

mod warm_up {
    use mimu::estimate::warm_up::{estimate_warm_up_log, WarmUpError, WarmUpOptions};
    use mimu::raw_log::RawLogReader;
    use mimu::simulate::turntable::earth_rate_body_deg_s;
    use mimu::simulate::warm_up::{write_warm_up_log, WarmUp};
    use mimu::simulate::ThermalTruth;
    use nalgebra::Vector3;

    fn log(truth: &ThermalTruth, warm: &WarmUp, seed: u64) -> Vec<u8> {
        write_warm_up_log(truth, warm, seed, Vec::new(), &["warm-up".into()]).unwrap()
    }

    /// The still unit's true raw polynomial terms `n_j = c_j + S_j x` (j = 0: at t_ref).
    fn true_terms(truth: &ThermalTruth, warm: &WarmUp) -> [Vec<Vector3<f64>>; 2] {
        let rate = earth_rate_body_deg_s(&warm.force_g, warm.latitude_deg.unwrap());
        let terms = |base: &mimu::simulate::TriadTruth,
                     th: &mimu::thermal::TemperatureTerms,
                     x: &Vector3<f64>| {
            let mut v = vec![base.model.s * x + base.model.c];
            v.extend(th.matrix.iter().zip(&th.vector).map(|(s, c)| s * x + c));
            v
        };
        [
            terms(&truth.base.gyro, truth.gyro.as_ref().unwrap(), &rate),
            terms(
                &truth.base.accel,
                truth.accel.as_ref().unwrap(),
                &warm.force_g,
            ),
        ]
    }

    #[test]
    fn warm_up_recovers_the_bias_terms_within_3_sigma() {
        let warm = WarmUp::default();
        for (degree, seed) in [(1, 1), (2, 2), (2, 3), (3, 4)] {
            let truth = ThermalTruth::with_degree(degree).unwrap();
            let options = WarmUpOptions {
                degree,
                sensor_lag_s: truth.sensor.lag_s,
                ..WarmUpOptions::default()
            };
            let bytes = log(&truth, &warm, seed);
            let est = estimate_warm_up_log(RawLogReader::new(&bytes[..]), &options).unwrap();
            assert_eq!(est.samples, warm.samples());
            let want = true_terms(&truth, &warm);
            for (name, fit, want) in [
                ("gyro", &est.gyro, &want[0]),
                ("accel", &est.accel, &want[1]),
            ] {
                assert_eq!(want.len(), degree + 1);
                for (j, want) in want.iter().enumerate() {
                    let (got, sigma) = (fit.raw_terms[j], fit.raw_sigma[j]);
                    for i in 0..3 {
                        let err = (got[i] - want[i]).abs();
                        assert!(
                            err < 3.0 * sigma[i],
                            "degree {degree} seed {seed} {name} n_{j}[{i}]: {} vs {} (σ {})",
                            got[i],
                            want[i],
                            sigma[i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn ignoring_the_sensor_lag_shifts_the_bias_curve() {
        // The default ramp (70 °C in 600 s) and a 2 s lag: the reading is 0.23 °C
        // behind, so the bias at t_ref comes out ~5 mdeg/s off — many σ.
        let warm = WarmUp::default();
        let truth = ThermalTruth::default_unit();
        let bytes = log(&truth, &warm, 5);
        let lagless = WarmUpOptions {
            sensor_lag_s: 0.0,
            ..WarmUpOptions::default()
        };
        let est = estimate_warm_up_log(RawLogReader::new(&bytes[..]), &lagless).unwrap();
        let want = true_terms(&truth, &warm);
        let off = (est.gyro.raw_terms[0] - want[0][0]).abs();
        let shift = truth.gyro.as_ref().unwrap().vector[0].abs() * warm.ramp_c_per_s() * 2.0;
        for i in 0..3 {
            assert!(off[i] > 3.0 * est.gyro.raw_sigma[0][i], "axis {i}: {off}");
            assert!(
                (off[i] - shift[i]).abs() < 0.3 * shift[i],
                "axis {i}: {off} vs {shift}"
            );
        }
    }

    #[test]
    fn warm_up_terms_go_into_a_coefficient_file_as_bias_only_terms() {
        let warm = WarmUp::default();
        let truth = ThermalTruth::default_unit();
        let bytes = log(&truth, &warm, 6);
        let est =
            estimate_warm_up_log(RawLogReader::new(&bytes[..]), &WarmUpOptions::default()).unwrap();
        let mut coeffs = truth.base.exact_coefficients().unwrap();
        let k = coeffs.direct.gyro.k;
        let terms = est.gyro.direct_terms(&k, est.t_ref_c, est.t_range_c);
        assert!(terms.matrix.iter().all(|m| m.iter().all(|x| *x == 0.0)));
        coeffs.thermal.gyro.direct = Some(terms);
        let text = coeffs.to_toml().unwrap();
        let back = mimu::coeffs::Coefficients::parse(&text).unwrap();
        // The gyro at 40 °C then reads the still unit's Earth rate back, to the fit's
        // noise and the scale-factor drift it leaves out (K constant): ~1e-3 °/s.
        let n = truth.at(40.0).gyro.model.c
            + truth.at(40.0).gyro.model.s
                * earth_rate_body_deg_s(&warm.force_g, warm.latitude_deg.unwrap());
        let x = back.direct_at(40.0).gyro.apply(&n);
        let rate = earth_rate_body_deg_s(&warm.force_g, warm.latitude_deg.unwrap());
        assert!((x - rate).abs().max() < 2e-3, "{x} vs {rate}");
    }

    #[test]
    fn a_log_without_temperature_is_refused() {
        let text = "t_ns,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n10,0,0,0,0,0,1\n";
        let e = estimate_warm_up_log(
            RawLogReader::new(text.as_bytes()),
            &WarmUpOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, WarmUpError::NoTemperature { line: 2 }), "{e}");
        // Too short to determine the polynomial.
        let text = "t_ns,gx,gy,gz,ax,ay,az,temp_c\n0,0,0,0,0,0,1,20\n10,0,0,0,0,0,1,20\n";
        let e = estimate_warm_up_log(
            RawLogReader::new(text.as_bytes()),
            &WarmUpOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(e, WarmUpError::TooFewBins { .. }), "{e}");
    }
}
