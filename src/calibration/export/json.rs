//! Every coefficient of a coefficient file as plain JSON (docs/formats.md "JSON
//! export"): each quantity an object `{ "value", "sigma", "unit" }` (`sigma` null where
//! the file has none), matrices row-major, plus the noise figures when given.

use crate::coeffs::{Coefficients, TriadSigma};
use crate::noise::NoiseReport;
use crate::thermal::TemperatureTerms;
use nalgebra::{Matrix3, Vector3};
use serde_json::{json, Value};

/// The `format` of the JSON export.
pub const FORMAT: &str = "mimu-coefficients-json/1";

fn mat(m: &Matrix3<f64>) -> Value {
    json!((0..3)
        .map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<_>>())
        .collect::<Vec<_>>())
}

fn vec3(v: &Vector3<f64>) -> Value {
    json!([v[0], v[1], v[2]])
}

fn quantity(value: Value, sigma: Option<Value>, unit: &str) -> Value {
    json!({ "value": value, "sigma": sigma.unwrap_or(Value::Null), "unit": unit })
}

/// The units of one triad's quantities: (output unit, raw unit name).
fn units(gyro: bool) -> (&'static str, &'static str) {
    if gyro {
        ("deg/s", "raw gyro unit")
    } else {
        ("g", "raw accel unit")
    }
}

fn thermal_terms(t: &TemperatureTerms, matrix_unit: &str, vector_unit: &str) -> Value {
    let terms: Vec<Value> = (0..t.degree())
        .map(|j| {
            let s = t.sigma.as_ref();
            json!({
                "degree": j + 1,
                "matrix": quantity(mat(&t.matrix[j]), s.map(|s| mat(&s.matrix[j])),
                                   &format!("{matrix_unit} per degC^{}", j + 1)),
                "vector": quantity(vec3(&t.vector[j]), s.map(|s| vec3(&s.vector[j])),
                                   &format!("{vector_unit} per degC^{}", j + 1)),
            })
        })
        .collect();
    json!({ "t_ref_c": t.t_ref_c, "t_range_c": t.t_range_c, "terms": terms })
}

/// The JSON export of `c` (and of the noise figures of `noise`, if given).
pub fn coefficients_json(c: &Coefficients, noise: Option<&NoiseReport>) -> Value {
    let (gd, gt) = triad_json(c, true);
    let (ad, at) = triad_json(c, false);
    let mut root = json!({
        "format": FORMAT,
        "coefficients_id": format!("{:016x}", c.id()),
        "direct": {
            "equation": "omega[deg/s] = gyro.k * N_g + gyro.g_sensitivity * f + gyro.bias; \
                         f[g] = accel.k * N_a + accel.bias",
            "gyro": gd,
            "accel": ad,
        },
        "traditional": {
            "equation": "N_g = s * omega + g_sensitivity * f + c; N_a = s * f + c",
            "gyro": gt,
            "accel": at,
        },
        "full_scale": c.full_scale.map(|fs| json!({
            "gyro": quantity(vec3(&fs.gyro), None, "raw gyro unit"),
            "accel": quantity(vec3(&fs.accel), None, "raw accel unit"),
        })),
    });
    if let Some(n) = noise {
        root["noise"] = noise_json(n);
    }
    root
}

/// One triad's direct and traditional objects (gyro: with `g_sensitivity`), with
/// their thermal terms.
fn triad_json(c: &Coefficients, gyro: bool) -> (Value, Value) {
    let s: Option<&TriadSigma> = c
        .sigma
        .as_ref()
        .map(|s| if gyro { &s.gyro } else { &s.accel });
    let (out, raw) = units(gyro);
    let d = if gyro {
        &c.direct.gyro
    } else {
        &c.direct.accel
    };
    let t = if gyro {
        &c.traditional.gyro
    } else {
        &c.traditional.accel
    };
    let mut direct = json!({
        "k": quantity(mat(&d.k), s.map(|s| mat(&s.k)), &format!("{out} per {raw}")),
        "bias": quantity(vec3(&d.bias), s.map(|s| vec3(&s.bias)), out),
    });
    let mut traditional = json!({
        "s": quantity(mat(&t.s), s.map(|s| mat(&s.s)), &format!("{raw} per {out}")),
        "c": quantity(vec3(&t.c), s.map(|s| vec3(&s.c)), raw),
    });
    if gyro {
        add_g_sensitivity(c, &mut direct, &mut traditional);
    }
    let th = if gyro {
        &c.thermal.gyro
    } else {
        &c.thermal.accel
    };
    if let Some(terms) = &th.direct {
        direct["thermal"] = thermal_terms(terms, &format!("{out} per {raw}"), out);
    }
    if let Some(terms) = &th.traditional {
        traditional["thermal"] = thermal_terms(terms, &format!("{raw} per {out}"), raw);
    }
    (direct, traditional)
}

/// The gyro's `g_sensitivity` (G, H) into its direct and traditional objects, when
/// the file has it.
fn add_g_sensitivity(c: &Coefficients, direct: &mut Value, traditional: &mut Value) {
    if let Some(g) = &c.g_sensitivity {
        direct["g_sensitivity"] = quantity(
            mat(&g.direct),
            g.direct_sigma.as_ref().map(mat),
            "deg/s per g",
        );
        traditional["g_sensitivity"] = quantity(
            mat(&g.traditional),
            g.traditional_sigma.as_ref().map(mat),
            "raw gyro unit per g",
        );
    }
}

/// The noise figures: per sensor (SI, as Kalibr takes them) and per axis with their
/// 1σ intervals.
fn noise_json(n: &NoiseReport) -> Value {
    let sensor = |s: &crate::noise::SensorNoise, gyro: bool| {
        let u = if gyro { "rad/s" } else { "m/s^2" };
        json!({
            "noise_density": quantity(json!(s.noise_density), None, &format!("{u}/sqrt(Hz)")),
            "random_walk": quantity(json!(s.random_walk), None, &format!("{u}/s/sqrt(Hz)")),
            "bias_instability": quantity(json!(s.bias_instability), None, u),
        })
    };
    let axes: Vec<Value> = n
        .channels
        .iter()
        .filter_map(|ch| {
            let f = ch.figures.as_ref()?;
            let u = &ch.unit;
            let fig = |x: &crate::noise::figures::Figure, unit: String| {
                json!({ "value": x.value, "interval_1sigma": [x.lo, x.hi],
                        "unit": unit, "identified": x.identified, "tau_s": x.tau_s })
            };
            Some(json!({
                "channel": ch.name,
                "white": fig(&f.white, format!("{u}/sqrt(Hz)")),
                "bias_instability": fig(&f.bias_instability, u.clone()),
                "rate_random_walk": fig(&f.rate_random_walk, format!("{u}/s/sqrt(Hz)")),
            }))
        })
        .collect();
    json!({
        "gyro": sensor(&n.gyro, true),
        "accel": sensor(&n.accel, false),
        "axes": axes,
        "samples": n.samples,
        "rate_hz": n.rate_hz,
    })
}
