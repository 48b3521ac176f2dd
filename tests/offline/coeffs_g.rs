//! The coefficient file's g-sensitivity keys (`[gyro] g_sensitivity`,
//! `[traditional.gyro] g_sensitivity`, their `_sigma`): written, read back, and refused
//! with the key and its line when they cannot describe a gyro.

use mimu::coeffs::{Coefficients, CoeffsError, GSensitivity};
use mimu::simulate::thermal_example;
use mimu::simulate::truth::ImuTruth;
use nalgebra::Matrix3;

fn g_matrix() -> Matrix3<f64> {
    Matrix3::new(0.05, -0.02, 0.01, 0.03, 0.08, -0.04, -0.01, 0.02, 0.1)
}

/// `c` with the direct `G` and its counterpart `H = −S_g G`.
fn with_g(mut c: Coefficients, g: Matrix3<f64>, sigma: bool) -> Coefficients {
    c.g_sensitivity = Some(GSensitivity {
        direct: g,
        traditional: -(c.traditional.gyro.s * g),
        direct_sigma: sigma.then(|| g.abs() * 0.1),
        traditional_sigma: sigma.then(|| (c.traditional.gyro.s * g).abs() * 0.1),
    });
    c
}

fn unit() -> Coefficients {
    ImuTruth::default_unit().exact_coefficients().unwrap()
}

fn refused(text: &str) -> CoeffsError {
    match Coefficients::parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// The message names `key` (with backticks, as every refusal does) and a line.
fn assert_names(e: &CoeffsError, key: &str) {
    let msg = e.to_string();
    assert!(msg.contains(&format!("`{key}`")), "{key}: {msg}");
    assert!(msg.contains("line "), "no line: {msg}");
}

/// The file text with `line` added after the table header `table`.
fn insert_after(text: &str, table: &str, line: &str) -> String {
    let at = text
        .find(table)
        .unwrap_or_else(|| panic!("{table} in\n{text}"))
        + table.len();
    format!("{}\n{line}{}", &text[..at], &text[at..])
}

#[test]
fn g_sensitivity_round_trips_with_and_without_sigma_and_changes_the_id() {
    for base in [unit(), thermal_example().unwrap()] {
        for sigma in [false, true] {
            let c = with_g(base.clone(), g_matrix(), sigma);
            let text = c.to_toml().unwrap();
            assert!(text.contains("g_sensitivity = "), "{text}");
            assert_eq!(text.contains("g_sensitivity_sigma"), sigma, "{text}");
            let back = Coefficients::parse(&text).unwrap();
            assert_eq!(back.g_sensitivity, c.g_sensitivity);
            assert_eq!(back, c);
            assert_eq!(back.id(), c.id());
            // G is part of the coefficients' identity; the format stays what it was.
            assert_ne!(back.id(), base.id());
            assert_eq!(
                text.contains("mimu-coefficients/2"),
                base.is_thermal(),
                "{text}"
            );
        }
    }
    // Without the keys: no g-sensitivity, and nothing written.
    let text = unit().to_toml().unwrap();
    assert!(!text.contains("g_sensitivity"));
    assert_eq!(Coefficients::parse(&text).unwrap().g_sensitivity, None);
}

#[test]
fn one_of_the_pair_alone_is_refused_naming_the_missing_key() {
    let text = with_g(unit(), g_matrix(), false).to_toml().unwrap();
    let plain = unit().to_toml().unwrap();
    let line_of = |table: &str| {
        let start = text.find(table).unwrap() + table.len();
        let end = start + text[start..].find("g_sensitivity = ").unwrap();
        let line_end = end + text[end..].find('\n').unwrap();
        text[end..line_end].to_string()
    };
    let direct = line_of("[gyro]");
    let traditional = line_of("[traditional.gyro]");
    let e = refused(&insert_after(&plain, "[gyro]", &direct));
    assert_names(&e, "traditional.gyro.g_sensitivity");
    assert!(e.to_string().contains("both or neither"), "{e}");
    let e = refused(&insert_after(&plain, "[traditional.gyro]", &traditional));
    assert_names(&e, "gyro.g_sensitivity");
}

#[test]
fn g_sensitivity_on_the_accelerometer_is_refused() {
    let text = with_g(unit(), g_matrix(), false).to_toml().unwrap();
    let g = "g_sensitivity = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]";
    for (table, key) in [
        ("[accel]", "accel.g_sensitivity"),
        ("[traditional.accel]", "traditional.accel.g_sensitivity"),
    ] {
        let e = refused(&insert_after(&text, table, g));
        assert_names(&e, key);
        assert!(e.to_string().contains("belongs to the gyro"), "{e}");
    }
}

#[test]
fn a_malformed_g_is_refused_naming_the_key() {
    let plain = unit().to_toml().unwrap();
    let good = "g_sensitivity = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]";
    for (bad, key) in [
        (
            "g_sensitivity = [[0.1, 0.0], [0.0, 0.1], [0.0, 0.0]]",
            "gyro.g_sensitivity",
        ),
        (
            "g_sensitivity = [[0.1, 0.0, 0.0], [0.0, nan, 0.0], [0.0, 0.0, 0.1]]",
            "gyro.g_sensitivity",
        ),
    ] {
        let text = insert_after(&plain, "[gyro]", bad);
        let text = insert_after(&text, "[traditional.gyro]", good);
        let msg = refused(&text).to_string();
        assert!(msg.contains(key), "{key}: {msg}");
    }
}

/// 10⁴ °/s per g: at the accelerometer's ±50 g, 5·10⁵ °/s, beyond the gyro's ±3600:
/// units mixed up, not a gyro.
#[test]
fn an_implausible_g_is_refused_at_its_key() {
    let c = with_g(unit(), Matrix3::identity() * 1e4, false);
    let e = refused(&c.to_toml().unwrap());
    assert_names(&e, "gyro.g_sensitivity");
    assert!(e.to_string().contains("full scale"), "{e}");
    // Large but possible (1 °/s per g, a poor MEMS gyro) is kept.
    let c = with_g(unit(), Matrix3::identity(), false);
    Coefficients::parse(&c.to_toml().unwrap()).unwrap();
}

/// `H` with the sign of `G` (the most likely slip: `N = S ω + H f + c` makes `H`
/// the negative of `S G`) describes another gyro, and is refused at `H`'s key.
#[test]
fn an_h_that_is_not_the_counterpart_of_g_is_refused() {
    let mut c = with_g(unit(), g_matrix(), false);
    let g = c.g_sensitivity.as_mut().unwrap();
    g.traditional = -g.traditional;
    let e = refused(&c.to_toml().unwrap());
    assert_names(&e, "traditional.gyro.g_sensitivity");
    assert!(e.to_string().contains("counterpart"), "{e}");
    // Estimation noise (a few 10⁻³ °/s per g apart) is accepted.
    let mut c = with_g(unit(), g_matrix(), false);
    let g = c.g_sensitivity.as_mut().unwrap();
    g.traditional += Matrix3::repeat(3e-3);
    Coefficients::parse(&c.to_toml().unwrap()).unwrap();
}
