//! The coefficient file's format /2: temperature terms written, read back, and refused
//! with their key when they cannot describe a sensor.

use mimu::coeffs::{Coefficients, CoeffsError};
use mimu::simulate::truth::ImuTruth;
use mimu::thermal::{TemperatureTerms, TermsSigma};
use nalgebra::{Matrix3, Vector3};

fn terms(degree: usize, scale: f64) -> TemperatureTerms {
    let m = |j: usize| {
        Matrix3::from_fn(|r, c| scale * (1 + r + 2 * c) as f64 * 1e-5 / 10f64.powi(j as i32))
    };
    let v = |j: usize| Vector3::new(0.01, -0.02, 0.015) * scale / 10f64.powi(j as i32);
    TemperatureTerms {
        t_ref_c: 25.0,
        matrix: (0..degree).map(m).collect(),
        vector: (0..degree).map(v).collect(),
        sigma: Some(TermsSigma {
            matrix: (0..degree).map(|j| m(j).abs() * 0.01).collect(),
            vector: (0..degree).map(|j| v(j).abs() * 0.01).collect(),
        }),
        t_range_c: Some([-40.0, 85.0]),
    }
}

fn thermal(degree: usize) -> Coefficients {
    let mut c = ImuTruth::default_unit().exact_coefficients().unwrap();
    for t in [&mut c.thermal.gyro, &mut c.thermal.accel] {
        t.direct = Some(terms(degree, 1.0));
        t.traditional = Some(terms(degree, -1.0));
    }
    c
}

fn refused(text: &str) -> CoeffsError {
    match Coefficients::parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn thermal_terms_round_trip_through_format_2() {
    for degree in 1..=3 {
        let c = thermal(degree);
        let text = c.to_toml().unwrap();
        assert!(text.contains("format = \"mimu-coefficients/2\""), "{text}");
        assert!(text.contains("[gyro.thermal]"), "{text}");
        assert!(text.contains("[traditional.accel.thermal]"), "{text}");
        let back = Coefficients::parse(&text).unwrap();
        assert_eq!(back.thermal, c.thermal, "degree {degree}");
        assert_eq!(back.id(), c.id());
        assert!(back.is_thermal());
        assert_eq!(back.calibrated_range_c(), Some([-40.0, 85.0]));
        let at = back.direct_at(60.0);
        let dt: f64 = 35.0;
        let mut k = c.direct.gyro.k;
        for (j, m) in c
            .thermal
            .gyro
            .direct
            .as_ref()
            .unwrap()
            .matrix
            .iter()
            .enumerate()
        {
            k += m * dt.powi(j as i32 + 1);
        }
        assert!((at.gyro.k - k).abs().max() < 1e-12);
    }
}

#[test]
fn coefficients_without_terms_stay_format_1_with_the_same_id() {
    let c = ImuTruth::default_unit().exact_coefficients().unwrap();
    let text = c.to_toml().unwrap();
    assert!(text.contains("format = \"mimu-coefficients/1\""));
    assert!(!text.contains("thermal"));
    assert_eq!(Coefficients::parse(&text).unwrap().id(), c.id());
    assert_ne!(thermal(1).id(), c.id());
    // A /2 file without thermal tables is coefficients independent of temperature.
    let v2 = text.replace("mimu-coefficients/1", "mimu-coefficients/2");
    let back = Coefficients::parse(&v2).unwrap();
    assert!(!back.is_thermal());
    assert_eq!(back.direct_at(80.0), back.direct);
}

#[test]
fn thermal_tables_in_a_format_1_file_are_refused() {
    let text = thermal(1)
        .to_toml()
        .unwrap()
        .replace("mimu-coefficients/2", "mimu-coefficients/1");
    let e = refused(&text);
    assert_eq!(e.key(), Some("format"), "{e}");
    assert!(e.to_string().contains("mimu-coefficients/2"), "{e}");
}

#[test]
fn a_degree_beyond_three_or_unequal_lists_are_refused_with_their_key() {
    let mut c = thermal(3);
    c.thermal
        .gyro
        .direct
        .as_mut()
        .unwrap()
        .matrix
        .push(Matrix3::zeros());
    c.thermal
        .gyro
        .direct
        .as_mut()
        .unwrap()
        .vector
        .push(Vector3::zeros());
    c.thermal.gyro.direct.as_mut().unwrap().sigma = None;
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("gyro.thermal.k"), "{e}");
    assert!(e.to_string().contains("1 to 3"), "{e}");

    let mut c = thermal(2);
    c.thermal.accel.traditional.as_mut().unwrap().vector.pop();
    c.thermal.accel.traditional.as_mut().unwrap().sigma = None;
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("traditional.accel.thermal.c"), "{e}");

    let mut c = thermal(2);
    c.thermal
        .gyro
        .traditional
        .as_mut()
        .unwrap()
        .sigma
        .as_mut()
        .unwrap()
        .vector
        .pop();
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("traditional.gyro.thermal.s_sigma"), "{e}");

    let mut c = thermal(1);
    c.thermal.gyro.direct.as_mut().unwrap().t_range_c = Some([85.0, -40.0]);
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("gyro.thermal.t_range_c"), "{e}");
}

#[test]
fn a_missing_reference_temperature_or_a_non_finite_term_is_refused() {
    let text = thermal(1).to_toml().unwrap();
    let no_ref = text.replacen("t_ref_c = 25.0\n", "", 1);
    let e = refused(&no_ref);
    assert_eq!(e.key(), Some("accel.thermal.t_ref_c"), "{e}");
    let nan = text.replacen("t_ref_c = 25.0", "t_ref_c = nan", 1);
    let e = refused(&nan);
    assert!(e.key().unwrap().ends_with("thermal.t_ref_c"), "{e}");
}

#[test]
fn an_s_of_t_singular_inside_its_range_is_refused_naming_the_temperature() {
    // S(T) = S - S * dT / 50: singular at 75 °C, inside [-40, 85].
    let mut c = thermal(1);
    let s = c.traditional.gyro.s;
    let t = c.thermal.gyro.traditional.as_mut().unwrap();
    t.matrix = vec![-s / 50.0];
    t.sigma = None;
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("traditional.gyro.thermal.s"), "{e}");
    assert!(e.to_string().contains("°C"), "{e}");
}

/// The terms are used up to 5 °C beyond `t_range_c` (issue 22: the compensator clamps
/// there), so they are checked there too: an `S(T)` singular at 88 °C is refused for a
/// file calibrated up to 85 °C. Before, such a file was accepted and gave garbage just
/// outside its range.
#[test]
fn an_s_of_t_singular_within_the_margin_is_refused() {
    // S(T) = S − S·ΔT/63: singular at 88 °C, in [85, 85 + RANGE_MARGIN_C].
    let mut c = thermal(1);
    let s = c.traditional.gyro.s;
    let t = c.thermal.gyro.traditional.as_mut().unwrap();
    t.matrix = vec![-s / 63.0];
    t.sigma = None;
    assert_eq!(mimu::thermal::RANGE_MARGIN_C, 5.0);
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("traditional.gyro.thermal.s"), "{e}");
    assert!(e.to_string().contains("°C"), "{e}");
    // The same terms calibrated up to 70 °C are used up to 75 °C only, where
    // det s(T) = (13/63)³ is still above the limit: accepted.
    for th in [&mut c.thermal.gyro, &mut c.thermal.accel] {
        for terms in [&mut th.direct, &mut th.traditional].into_iter().flatten() {
            terms.t_range_c = Some([-40.0, 70.0]);
        }
    }
    let back = Coefficients::parse(&c.to_toml().unwrap()).unwrap();
    assert_eq!(back.valid_range_c(true), Some([-45.0, 75.0]));
}

/// Both triads are compensated at one temperature: their valid ranges must overlap.
#[test]
fn triads_whose_valid_ranges_do_not_overlap_are_refused_at_the_accelerometer() {
    let mut c = thermal(1);
    c.thermal.gyro.direct.as_mut().unwrap().t_range_c = Some([-40.0, 0.0]);
    c.thermal.accel.direct.as_mut().unwrap().t_range_c = Some([11.0, 85.0]);
    let text = c.to_toml().unwrap();
    let e = refused(&text);
    assert_eq!(e.key(), Some("accel.thermal.t_range_c"), "{e}");
    let line = text.lines().position(|l| l == "[accel.thermal]").unwrap() + 1;
    assert_eq!(e.line(), Some(line), "{e}");
    assert!(e.to_string().contains("do not overlap"), "{e}");
    // 10 °C apart: the two 5 °C margins meet; the intersection is one temperature.
    c.thermal.accel.direct.as_mut().unwrap().t_range_c = Some([10.0, 85.0]);
    let back = Coefficients::parse(&c.to_toml().unwrap()).unwrap();
    assert_eq!(back.valid_range_c(false), Some([5.0, 5.0]));
    assert_eq!(back.valid_range_c(true), Some([-45.0, 90.0]));
    // The traditional tables are named at theirs.
    let mut c = thermal(1);
    c.thermal.accel.traditional.as_mut().unwrap().t_range_c = Some([100.0, 120.0]);
    let e = refused(&c.to_toml().unwrap());
    assert_eq!(e.key(), Some("traditional.accel.thermal.t_range_c"), "{e}");
}
