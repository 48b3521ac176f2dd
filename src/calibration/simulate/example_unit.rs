//! The thermal example unit of the tests and benchmarks ([`thermal_example`]):
//! the simulator's default unit ([`ImuTruth::default_unit`]) with quadratic temperature
//! terms, as coefficients of format /2 that the thermal kernels
//! (`crate::kernel::thermal`) run. It lives with the simulator, whose unit it starts
//! from, so that the kernels depend on nothing of the simulation.

use super::truth::ImuTruth;
use crate::coeffs::Coefficients;
use crate::model::{DirectModel, Imu, ModelError, TraditionalModel};
use crate::thermal::TemperatureTerms;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Least-squares polynomial terms `j = 1 ..= degree` of `f(T) − f(t_ref)` over
/// `range_c`, for each of the `N` numbers `f` returns (sampled every 0.5 °C).
fn fit_terms<const N: usize>(
    f: impl Fn(f64) -> [f64; N],
    t_ref_c: f64,
    range_c: [f64; 2],
    degree: usize,
) -> Vec<[f64; N]> {
    let temps: Vec<f64> = (0..)
        .map(|i| range_c[0] + 0.5 * i as f64)
        .take_while(|&t| t <= range_c[1])
        .collect();
    let at_ref = f(t_ref_c);
    let a = DMatrix::from_fn(temps.len(), degree, |r, j| {
        (temps[r] - t_ref_c).powi(j as i32 + 1)
    });
    let svd = a.svd(true, true);
    let mut terms = vec![[0.0; N]; degree];
    for k in 0..N {
        let y = DVector::from_iterator(temps.len(), temps.iter().map(|&t| f(t)[k] - at_ref[k]));
        if let Ok(x) = svd.solve(&y, 1e-18) {
            for j in 0..degree {
                terms[j][k] = x[j];
            }
        }
    }
    terms
}

/// The twelve numbers of a direct model, `k` row-major then `bias`.
fn direct_numbers(m: &DirectModel) -> [f64; 12] {
    std::array::from_fn(|i| {
        if i < 9 {
            m.k[(i / 3, i % 3)]
        } else {
            m.bias[i - 9]
        }
    })
}

/// A realistic thermal unit for tests and benchmarks: the simulator's default unit
/// with quadratic temperature terms around 25 °C, calibrated range 0–70 °C. Gyro scale
/// factors move by 150–250 ppm/°C (plus 1 ppm/°C² and a 5 µrad/°C misalignment drift),
/// gyro biases by 0.015–0.025 °/s/°C (and ~2·10⁻⁴ °/s/°C²); accelerometer scale factors
/// by 80–120 ppm/°C, biases by ~0.1 mg/°C. The traditional terms are the truth; the
/// direct terms are their least-squares fit over the range, `K(T) ≈ S(T)⁻¹`,
/// `b(T) ≈ −S(T)⁻¹ c(T)` (the fit's residual is ~10⁻⁶ of the reading: each method is
/// checked against its own model, not against the other's).
pub fn thermal_example() -> Result<Coefficients, ModelError> {
    let mut coeffs = ImuTruth::default_unit().exact_coefficients()?;
    let terms = example_terms(&coeffs.traditional);
    for (trad, terms, th) in [
        (
            &coeffs.traditional.gyro,
            terms.gyro,
            &mut coeffs.thermal.gyro,
        ),
        (
            &coeffs.traditional.accel,
            terms.accel,
            &mut coeffs.thermal.accel,
        ),
    ] {
        th.direct = Some(fitted_direct(trad, &terms)?);
        th.traditional = Some(terms);
    }
    Ok(coeffs)
}

/// Reference temperature and calibrated range of [`thermal_example`], °C.
const EXAMPLE_T_REF_C: f64 = 25.0;
const EXAMPLE_RANGE_C: [f64; 2] = [0.0, 70.0];

/// The example's traditional temperature terms (the truth) of the models `trad`:
/// per-row scale-factor terms of degree 1 and 2 (fractions of `S`'s rows per °C, °C²),
/// a misalignment drift in `S_xy` and bias terms (raw units per °C, °C²).
fn example_terms(trad: &Imu<TraditionalModel>) -> Imu<TemperatureTerms> {
    let (t_ref_c, range_c) = (EXAMPLE_T_REF_C, EXAMPLE_RANGE_C);
    let rows = |d: [f64; 3], s: &Matrix3<f64>| Matrix3::from_diagonal(&Vector3::from(d)) * s;
    let thermal_of = |s: &Matrix3<f64>, sf1: [f64; 3], sf2: [f64; 3], c1, c2, mis1: f64| {
        let mut s1 = rows(sf1, s);
        s1[(0, 1)] += mis1;
        TemperatureTerms {
            t_ref_c,
            matrix: vec![s1, rows(sf2, s)],
            vector: vec![Vector3::from(c1), Vector3::from(c2)],
            sigma: None,
            t_range_c: Some(range_c),
        }
    };
    Imu {
        gyro: thermal_of(
            &trad.gyro.s,
            [200e-6, -150e-6, 250e-6],
            [1e-6, 0.8e-6, -1.2e-6],
            [0.02, -0.015, 0.025],
            [2e-4, -1e-4, 1.5e-4],
            5e-6,
        ),
        accel: thermal_of(
            &trad.accel.s,
            [100e-6, 80e-6, -120e-6],
            [0.5e-6, -0.4e-6, 0.6e-6],
            [1e-4, -8e-5, 1.2e-4],
            [1e-6, -1e-6, 2e-6],
            2e-6,
        ),
    }
}

/// The direct terms of the traditional model `trad` with `terms`: the least-squares
/// fit over the example's range of `K(T) = S(T)⁻¹`, `b(T) = −S(T)⁻¹ c(T)`; refused when
/// `S(T)` is singular anywhere in the range (checked every 0.5 °C).
fn fitted_direct(
    trad: &TraditionalModel,
    terms: &TemperatureTerms,
) -> Result<TemperatureTerms, ModelError> {
    let (t_ref_c, range_c) = (EXAMPLE_T_REF_C, EXAMPLE_RANGE_C);
    let exact_direct = |t: f64| {
        let tm = TraditionalModel {
            s: terms.matrix_at(&trad.s, t),
            c: terms.vector_at(&trad.c, t),
        };
        tm.to_direct().map(|d| direct_numbers(&d))
    };
    // Every temperature of the range is checked here, so the fit below only
    // sees models that exist.
    for i in 0..=140 {
        exact_direct(range_c[0] + 0.5 * i as f64)?;
    }
    let fitted = fit_terms(
        |t| exact_direct(t).unwrap_or([f64::NAN; 12]),
        t_ref_c,
        range_c,
        terms.degree(),
    );
    Ok(TemperatureTerms {
        t_ref_c,
        matrix: fitted
            .iter()
            .map(|v| Matrix3::from_fn(|r, c| v[3 * r + c]))
            .collect(),
        vector: fitted
            .iter()
            .map(|v| Vector3::new(v[9], v[10], v[11]))
            .collect(),
        sigma: None,
        t_range_c: Some(range_c),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::reference::compensate_f64;
    use crate::kernel::{Method, WIRE_SCALE};

    /// The kernels' f64 reference (`crate::kernel::reference`) on this unit: before the
    /// temperature argument it applied thermal coefficients at their reference
    /// temperature, so the monitor's check could not see a kernel that ignored the
    /// temperature.
    #[test]
    fn the_reference_uses_the_exact_model_at_the_temperature() {
        let coeffs = thermal_example().unwrap();
        let (g, a) = ([100.0, -50.0, 1000.0], [1.0, -0.5, 0.2]);
        let (gs, as_) = WIRE_SCALE;
        for t in [0.0, 25.0, 47.3, 70.0] {
            let d = coeffs.direct_at(t);
            let (rg, ra) = compensate_f64(Method::Direct, &coeffs, g, a, Some(t));
            let want_g = d.gyro.apply(&Vector3::from(g)) * gs;
            let want_a = d.accel.apply(&Vector3::from(a)) * as_;
            assert!((Vector3::from(rg) - want_g).abs().max() < 1e-12);
            assert!((Vector3::from(ra) - want_a).abs().max() < 1e-12);
            // The traditional answer solves S(T) x = N − c(T).
            let tr = coeffs.traditional_at(t);
            for m in [Method::InversePerSample, Method::InverseCached] {
                let (xg, xa) = compensate_f64(m, &coeffs, g, a, Some(t));
                let back = tr.gyro.s * (Vector3::from(xg) / gs) + tr.gyro.c;
                assert!((back - Vector3::from(g)).abs().max() < 1e-9);
                let back = tr.accel.s * (Vector3::from(xa) / as_) + tr.accel.c;
                assert!((back - Vector3::from(a)).abs().max() < 1e-12);
            }
        }
        // No temperature: the models as stored (at t_ref_c = 25 °C).
        assert_eq!(
            compensate_f64(Method::Direct, &coeffs, g, a, None),
            compensate_f64(Method::Direct, &coeffs, g, a, Some(25.0))
        );
        assert_ne!(
            compensate_f64(Method::Direct, &coeffs, g, a, None),
            compensate_f64(Method::Direct, &coeffs, g, a, Some(60.0))
        );
        let (ng, na) = compensate_f64(Method::Direct, &coeffs, g, a, Some(f64::NAN));
        assert!(ng.iter().chain(&na).all(|x| x.is_nan()));
    }
}
