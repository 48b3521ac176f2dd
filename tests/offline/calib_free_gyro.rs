//! Gyros from the rotation of gravity (`mimu::estimate::free_gyro`) on a seeded free
//! hand-held session made here: a 10 s still start, then holds at random orientations
//! joined by smooth hand turns of random angle about random axes (two simultaneous
//! rotations, so the rate's axis moves and the integration's coning term matters),
//! 100 Hz with ±5 % jitter in `t_ns`, 16-bit offset-binary counts (gyro 131.072
//! counts per °/s, accelerometer 16384 counts per g, zero-rate and zero-g outputs
//! hundreds of counts from 32768), white noise and rounding to whole counts. No Earth
//! rate. The accelerometers' direct model given to the fit is the truth (the free
//! accelerometer fit is tested on its own), so the gravity directions carry only the
//! accelerometer noise.
//!
//! Truth: `ω = K N + b` with `K = S⁻¹`, `b = −S⁻¹ c` of the simulated `N = S ω + c`.
//! Seeds 1..=20, fixed before looking.

use crate::free_common::transition_noise;
use mimu::estimate::free_gyro::{self, FreeGyroOptions};
use mimu::estimate::EstimateError;
use mimu::model::DirectModel;
use mimu::segment::still::{FreeSamples, RawLimits, StillInterval};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

const GYRO_COUNTS_PER_DEG_S: f64 = 131.072;
const ACCEL_COUNTS_PER_G: f64 = 16384.0;
const MIDPOINT: f64 = 32768.0;
/// Still-interval trim at each end of a hold, s (as a detector would cut).
const TRIM_S: f64 = 0.2;

/// What the session looks like.
#[derive(Clone, Copy)]
struct Config {
    /// Sample rate, Hz (`t_ns` jitters by ±5 % of the period).
    rate_hz: f64,
    holds: usize,
    hold_s: f64,
    gyro_noise_counts: f64,
    accel_noise_counts: f64,
    /// Every turn about the body z axis with z vertical (a turn about gravity).
    vertical_only: bool,
    /// This turn (0-based) runs at about 400 °/s peak: beyond the 250 °/s full scale.
    fast_turn: Option<usize>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            holds: 33,
            hold_s: 5.0,
            gyro_noise_counts: 3.0,
            accel_noise_counts: 8.0,
            vertical_only: false,
            fast_turn: None,
        }
    }
}

/// The simulated unit: `N = S x + c` for both triads (counts).
struct Mimu {
    s_g: Matrix3<f64>,
    c_g: Vector3<f64>,
    s_a: Matrix3<f64>,
    c_a: Vector3<f64>,
}

impl Mimu {
    fn random(rng: &mut StdRng) -> Self {
        let mut m = |nominal: f64, scale: f64, mis: f64| {
            Matrix3::from_fn(|i, j| {
                let e = if i == j { scale } else { mis };
                nominal * (f64::from(u8::from(i == j)) + rng.random_range(-e..e))
            })
        };
        let s_g = m(GYRO_COUNTS_PER_DEG_S, 0.03, 0.01);
        let s_a = m(ACCEL_COUNTS_PER_G, 0.01, 0.005);
        let mut c =
            |spread: f64| Vector3::from_fn(|_, _| MIDPOINT + rng.random_range(-spread..spread));
        let (c_g, c_a) = (c(700.0), c(300.0));
        Self { s_g, c_g, s_a, c_a }
    }

    fn gyro_truth(&self) -> DirectModel {
        let k = self.s_g.try_inverse().expect("invertible");
        DirectModel {
            k,
            bias: -(k * self.c_g),
        }
    }

    fn accel_truth(&self) -> DirectModel {
        let k = self.s_a.try_inverse().expect("invertible");
        DirectModel {
            k,
            bias: -(k * self.c_a),
        }
    }
}

/// A part of the session: a hold at `r` (body → world), or a turn from `r`:
/// `R(τ) = r Exp(φ₁(τ) e₁) Exp(φ₂(τ) e₂)`, `φ(τ) = θ (τ − sin 2πτ / 2π)`, `τ = t/T`.
struct Part {
    start_s: f64,
    len_s: f64,
    r: Rotation3<f64>,
    turn: Option<[(Unit<Vector3<f64>>, f64); 2]>,
}

impl Part {
    /// Orientation and body rate (°/s) at `t_s` inside the part.
    fn at(&self, t_s: f64) -> (Rotation3<f64>, Vector3<f64>) {
        let Some([(e1, th1), (e2, th2)]) = self.turn else {
            return (self.r, Vector3::zeros());
        };
        let tau = ((t_s - self.start_s) / self.len_s).clamp(0.0, 1.0);
        let phi = |th: f64| th * (tau - (2.0 * PI * tau).sin() / (2.0 * PI));
        let dphi = |th: f64| th / self.len_s * (1.0 - (2.0 * PI * tau).cos());
        let a = Rotation3::from_axis_angle(&e1, phi(th1));
        let b = Rotation3::from_axis_angle(&e2, phi(th2));
        // ω = Bᵀ e₁ φ̇₁ + e₂ φ̇₂ (body frame).
        let w = b.inverse() * e1.into_inner() * dphi(th1) + e2.into_inner() * dphi(th2);
        (self.r * a * b, w.map(f64::to_degrees))
    }

    fn end(&self) -> Rotation3<f64> {
        self.at(self.start_s + self.len_s).0
    }
}

fn random_axis(rng: &mut StdRng) -> Unit<Vector3<f64>> {
    let v = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
    Unit::new_normalize(v)
}

fn plan(cfg: &Config, rng: &mut StdRng) -> Vec<Part> {
    let mut r = if cfg.vertical_only {
        Rotation3::identity()
    } else {
        Rotation3::from_scaled_axis(random_axis(rng).into_inner() * rng.random_range(0.0..PI))
    };
    let mut parts = vec![Part {
        start_s: 0.0,
        len_s: 10.0,
        r,
        turn: None,
    }];
    for h in 1..cfg.holds {
        let start_s = parts.last().map_or(0.0, |p| p.start_s + p.len_s);
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let th1 = sign * rng.random_range(40f64..150.0).to_radians();
        let (e1, e2) = if cfg.vertical_only {
            (Vector3::z_axis(), Vector3::z_axis())
        } else {
            (random_axis(rng), random_axis(rng))
        };
        let th2 = if cfg.vertical_only {
            0.0
        } else {
            rng.random_range(-30f64..30.0).to_radians()
        };
        let fast = cfg.fast_turn == Some(h - 1);
        let len_s = if fast {
            0.8
        } else {
            rng.random_range(2.0..3.5)
        };
        let th1 = if fast { 170f64.to_radians() } else { th1 };
        let turn = Part {
            start_s,
            len_s,
            r,
            turn: Some([(e1, th1), (e2, th2)]),
        };
        r = turn.end();
        parts.push(turn);
        parts.push(Part {
            start_s: start_s + len_s,
            len_s: cfg.hold_s,
            r,
            turn: None,
        });
    }
    parts
}

/// The recorded session: its samples, the still intervals, the parts.
struct Session {
    samples: FreeSamples,
    stills: Vec<StillInterval>,
    parts: Vec<Part>,
}

fn counts(v: f64) -> f64 {
    v.round().clamp(0.0, 65535.0)
}

fn record(cfg: &Config, unit: &Mimu, rng: &mut StdRng) -> Session {
    let parts = plan(cfg, rng);
    let end_s = parts.last().map_or(0.0, |p| p.start_s + p.len_s);
    let n = (end_s * cfg.rate_hz) as usize;
    let period_ns = 1e9 / cfg.rate_hz;
    let mut samples = FreeSamples {
        t_ns: Vec::with_capacity(n),
        gyro: Vec::with_capacity(n),
        accel: Vec::with_capacity(n),
        ..FreeSamples::default()
    };
    let mut part = 0;
    for k in 0..n {
        let jitter = rng.random_range(-0.05..0.05);
        let t_ns = ((k as f64 + 0.1 + jitter) * period_ns) as u64;
        let t_s = t_ns as f64 * 1e-9;
        while part + 1 < parts.len() && t_s >= parts[part + 1].start_s {
            part += 1;
        }
        let (r, w) = parts[part].at(t_s);
        let f = r.inverse() * Vector3::z();
        let mut z = || -> f64 { StandardNormal.sample(rng) };
        let g = unit.s_g * w + unit.c_g + Vector3::new(z(), z(), z()) * cfg.gyro_noise_counts;
        let a = unit.s_a * f + unit.c_a + Vector3::new(z(), z(), z()) * cfg.accel_noise_counts;
        samples.t_ns.push(t_ns);
        samples.gyro.push([counts(g.x), counts(g.y), counts(g.z)]);
        samples.accel.push([counts(a.x), counts(a.y), counts(a.z)]);
    }
    let stills = parts
        .iter()
        .filter(|p| p.turn.is_none())
        .map(|p| {
            let index = |t_s: f64| samples.t_ns.partition_point(|&t| (t as f64) * 1e-9 < t_s);
            let (a, b) = (
                index(p.start_s + TRIM_S),
                index(p.start_s + p.len_s - TRIM_S),
            );
            StillInterval::of(&samples, a, b)
        })
        .collect();
    Session {
        samples,
        stills,
        parts,
    }
}

fn options() -> FreeGyroOptions {
    FreeGyroOptions {
        gyro_raw_per_deg_s: GYRO_COUNTS_PER_DEG_S,
        // This generator has no Earth rate.
        earth_rate_deg_s: 0.0,
        ..FreeGyroOptions::default()
    }
}

/// The expected squared miss after each transition from the simulated noise alone, rad²:
/// 2 tangent components × (both holds' accelerometer-mean variance + the gyro noise
/// integrated over the transition's steps, `σ_ω² Σ w_j²`); each noise includes the
/// rounding's 1/12 count², at the nominal scales.
fn expected_miss2(cfg: &Config, session: &Session) -> Vec<f64> {
    let var_f = (cfg.accel_noise_counts.powi(2) + 1.0 / 12.0) / ACCEL_COUNTS_PER_G.powi(2);
    let var_w = (cfg.gyro_noise_counts.powi(2) + 1.0 / 12.0) / GYRO_COUNTS_PER_DEG_S.powi(2)
        * (PI / 180.0).powi(2);
    let t = &session.samples.t_ns;
    session
        .stills
        .windows(2)
        .map(|w| {
            let (_, accel, sum_w2) = transition_noise(t, &w[0], &w[1], var_f);
            2.0 * (accel + var_w * sum_w2)
        })
        .collect()
}

/// z of every K and b element, and (miss², expected miss²) of every transition.
fn run_seed(seed: u64) -> (Vec<f64>, Vec<(f64, f64)>) {
    let cfg = Config::default();
    let mut rng = StdRng::seed_from_u64(seed);
    let unit = Mimu::random(&mut rng);
    let session = record(&cfg, &unit, &mut rng);
    let fit = free_gyro::fit(
        &session.samples,
        &session.stills,
        &unit.accel_truth(),
        &options(),
    )
    .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    eprintln!(
        "seed {seed}: {} iterations, variance factor {:.3}, condition {:.1}",
        fit.iterations, fit.variance_factor, fit.condition
    );
    let truth = unit.gyro_truth();
    let mut z = Vec::new();
    for p in 0..12 {
        let (est, tru) = if p < 9 {
            (fit.direct.k[(p / 3, p % 3)], truth.k[(p / 3, p % 3)])
        } else {
            (fit.direct.bias[p - 9], truth.bias[p - 9])
        };
        z.push((est - tru) / fit.covariance[(p, p)].sqrt());
    }
    let expected = expected_miss2(&cfg, &session);
    let misses = fit
        .transitions
        .iter()
        .zip(expected)
        .map(|(t, e)| (t.miss_deg.to_radians().powi(2), e))
        .collect();
    (z, misses)
}

#[test]
fn k_and_b_are_within_their_sigma_over_seeds_1_to_20() {
    let (mut z, mut misses) = (Vec::new(), Vec::new());
    for seed in 1..=20 {
        let (zs, ms) = run_seed(seed);
        z.extend(zs);
        misses.extend(ms);
    }
    let rms_z = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let beyond = z.iter().filter(|v| v.abs() > 3.0).count() as f64 / z.len() as f64;
    let rms_miss = (misses.iter().map(|m| m.0).sum::<f64>() / misses.len() as f64).sqrt();
    let rms_expected = (misses.iter().map(|m| m.1).sum::<f64>() / misses.len() as f64).sqrt();
    eprintln!(
        "{} z: RMS {rms_z:.3}, beyond 3σ {:.2} %; gravity miss RMS {:.5}° against {:.5}° from the noise",
        z.len(),
        100.0 * beyond,
        rms_miss.to_degrees(),
        rms_expected.to_degrees()
    );
    assert!((0.8..=1.25).contains(&rms_z), "RMS z {rms_z}");
    assert!(beyond <= 0.01, "{:.2} % of z beyond 3", 100.0 * beyond);
    assert!(
        rms_miss <= 2.0 * rms_expected,
        "miss {rms_miss} against {rms_expected} rad"
    );
}

#[test]
fn four_transitions_are_refused_with_the_count_needed() {
    let cfg = Config {
        holds: 5,
        ..Config::default()
    };
    let mut rng = StdRng::seed_from_u64(1);
    let unit = Mimu::random(&mut rng);
    let s = record(&cfg, &unit, &mut rng);
    let err = free_gyro::fit(&s.samples, &s.stills, &unit.accel_truth(), &options()).unwrap_err();
    eprintln!("{err}");
    assert!(
        matches!(
            err,
            EstimateError::TooFewEquations {
                have: 4,
                need: 5,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("transitions between still intervals"),
        "{err}"
    );
}

/// Turns about the vertical body z alone: the raw x and y outputs never move (their
/// columns of `K` are one with the bias) and the z turns do not move gravity; the
/// refusal names an axis the turns never moved about and says why gravity cannot show
/// a turn about itself.
#[test]
fn turns_about_gravity_alone_are_refused_naming_an_axis_never_turned_about() {
    let cfg = Config {
        vertical_only: true,
        holds: 12,
        ..Config::default()
    };
    let mut rng = StdRng::seed_from_u64(1);
    let unit = Mimu::random(&mut rng);
    let s = record(&cfg, &unit, &mut rng);
    let err = free_gyro::fit(&s.samples, &s.stills, &unit.accel_truth(), &options()).unwrap_err();
    eprintln!("{err}");
    assert!(
        matches!(
            err,
            EstimateError::NotExcited {
                axis: "x" | "y",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("gravity direction"), "{err}");
}

#[test]
fn a_saturated_turn_is_refused_naming_its_log_time() {
    let cfg = Config {
        fast_turn: Some(7),
        ..Config::default()
    };
    let mut rng = StdRng::seed_from_u64(1);
    let unit = Mimu::random(&mut rng);
    let s = record(&cfg, &unit, &mut rng);
    let turn = &s.parts[2 * 7 + 1];
    let err = free_gyro::fit(&s.samples, &s.stills, &unit.accel_truth(), &options()).unwrap_err();
    eprintln!("{err}");
    let EstimateError::TransitionOutlier { start_s, end_s, .. } = err else {
        panic!("{err}");
    };
    // Log time counts from the first sample (t_ns 1 ms ± 0.5 ms at 100 Hz).
    let t0 = s.samples.t_ns[0] as f64 * 1e-9;
    assert!(
        start_s + t0 <= turn.start_s && end_s + t0 >= turn.start_s + turn.len_s,
        "{start_s}-{end_s} s"
    );
    assert!(
        end_s - start_s < turn.len_s + 2.0 * TRIM_S + 0.05,
        "{start_s}-{end_s} s"
    );
}

/// The fit's share of `mimu calibrate --log` on 10⁷ rows: a 1 kHz session of 1290 holds
/// (10⁷ samples, a third of them in turns). Run by hand:
/// `cargo test --release --test calib_free_gyro -- --ignored --nocapture`.
#[test]
#[ignore = "a timing, not a check: run by hand"]
fn timing_of_ten_million_rows() {
    let cfg = Config {
        rate_hz: 1000.0,
        holds: 1290,
        ..Config::default()
    };
    let mut rng = StdRng::seed_from_u64(1);
    let unit = Mimu::random(&mut rng);
    let s = record(&cfg, &unit, &mut rng);
    let start = std::time::Instant::now();
    let fit = free_gyro::fit(&s.samples, &s.stills, &unit.accel_truth(), &options()).unwrap();
    eprintln!(
        "{} rows, {} transitions: fit {:.3} s, {} iterations",
        s.samples.t_ns.len(),
        fit.transitions.len(),
        start.elapsed().as_secs_f64(),
        fit.iterations
    );
}

#[test]
fn with_the_raw_limits_a_clipped_turn_is_left_out_and_named() {
    let cfg = Config {
        fast_turn: Some(7),
        ..Config::default()
    };
    let mut rng = StdRng::seed_from_u64(1);
    let unit = Mimu::random(&mut rng);
    let mut s = record(&cfg, &unit, &mut rng);
    s.samples.limits = RawLimits::Interval {
        min: 0.0,
        max: 65535.0,
    };
    let fit = free_gyro::fit(&s.samples, &s.stills, &unit.accel_truth(), &options()).unwrap();
    assert_eq!(fit.saturated.len(), 1, "{:?}", fit.saturated);
    assert!(fit.saturated[0].contains("65535"), "{}", fit.saturated[0]);
    assert_eq!(fit.transitions.len(), cfg.holds - 2);
    let truth = unit.gyro_truth();
    for p in 0..9 {
        let z = (fit.direct.k[(p / 3, p % 3)] - truth.k[(p / 3, p % 3)])
            / fit.covariance[(p, p)].sqrt();
        assert!(z.abs() < 4.0, "K element {p}: z {z}");
    }
}
