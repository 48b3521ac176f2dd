//! Gyro calibration from the rotation of gravity: a free hand-held recording, holds at
//! any orientation joined by turns of unknown angle about any axes (docs/calibration.md,
//! "A free recording").
//!
//! Model and unknowns: `ω = K N + b` (°/s, body frame), the 9 elements of `K` and the 3
//! of `b`, in one weighted Gauss–Newton least squares over two groups of equations:
//!
//! ```text
//! transition i → i+1:  E_{i+1} (R_iᵀ u_i − u_{i+1}) = 0      (2 components, rad)
//! still interval i:    K N̄_i + b                    = 0      (3 components, °/s)
//! ```
//!
//! `u_i` is still interval i's gravity direction, the unit vector of the calibrated
//! accelerometers' mean `K_a N̄_a + b_a` (the reaction to gravity, fixed in space, so
//! it turns by `R_iᵀ` in the body frame); `R_i` is the body's rotation over the
//! transition (body at its end → body at its start), integrated from the gyro through
//! the candidate `K`, `b` at the log's own `t_ns`; `E_{i+1}` (2×3) spans the plane
//! normal to `u_{i+1}`, so a residual is the direction miss in radians. The still
//! equations give the bias: Earth rate is not modelled there nor in the turns (0.0042
//! °/s; no latitude or heading is known). Its body projection changes with each hold's
//! orientation, so at the holds it is scatter, not a bias of the fit, and of the size
//! of a hold's mean noise (0.05 °/s over 500 samples: 0.0022 °/s): each still
//! equation's a priori covariance carries it as `Ω_E²/3` per axis, the per-axis share
//! of its squared magnitude over orientations (without it the variance factor reads
//! 1.4–2.0 on the simulator's recordings and every σ is scaled up with it).
//!
//! Integration: one exact rotation per sample step, `Exp(φ)` of the rotation vector
//! `φ = ½(ω_k + ω_{k+1}) Δt + (Δt²/12) ω_k × ω_{k+1}` (trapezoid plus the two-sample
//! coning term). For a rate that varies linearly over the step this is the rotation
//! vector to third order in `Δt`, the order to which the samples determine the rate at
//! all (RK4 on the quaternion gains nothing over the linear interpolation it needs);
//! the product of exact rotations stays orthonormal. The Jacobian of `R_i` with respect
//! to `K`, `b` is accumulated in the same pass (right perturbation, midpoint rotation
//! `½(R_k + R_{k+1})` per step), with no allocation.
//!
//! Weights: the residuals' a priori covariance — the accelerometer means' noise through
//! `K_a` (each still's `u` enters two transitions, so consecutive transitions are
//! correlated: block-tridiagonal, whitened by a block Cholesky), the gyro's per-sample
//! noise (pooled from the still intervals) integrated over the turn, and the gyro means'
//! noise for the still equations. The covariance of the estimate is
//! `s² (J̃ᵀJ̃)⁻¹` at the solution, `s² = χ²/(m − 12)` from the whitened residuals.
//!
//! Refusals: too few transitions; turns that do not excite an axis (rotation about the
//! gravity direction is not seen from gravity alone); a transition whose miss is far
//! beyond the others' (named by its log time).

use super::{lsq, EstimateError, FitReport, TriadEstimate, AXIS_NAMES};
use crate::coeffs::TriadSigma;
use crate::model::DirectModel;
use crate::segment::still::{FreeSamples, StillInterval};
use nalgebra::{DMatrix, Matrix2, Matrix3, SMatrix, Vector2, Vector3};

/// Unknowns: `K` row-major (9), then `b` (3).
const P: usize = 12;
/// Fewest transitions: 2 equations each, and `K` has 9 unknowns plus one degree of
/// freedom for the residual variance.
pub const MIN_TRANSITIONS: usize = 5;
const DEG: f64 = std::f64::consts::PI / 180.0;
/// Median of a χ² variable with 2 degrees of freedom (`2 ln 2`).
const CHI2_2_MEDIAN: f64 = 2.0 * std::f64::consts::LN_2;

/// Settings of the free gyro fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeGyroOptions {
    /// Nominal scale of the raw gyro outputs, raw units per °/s (e.g. 131 counts per
    /// °/s): the fit starts at `K = I / gyro_raw_per_deg_s`.
    pub gyro_raw_per_deg_s: f64,
    /// Most Gauss–Newton iterations (each one pass over every transition's samples).
    pub max_iterations: usize,
    /// A transition is refused as an outlier when its χ² (2 components, a priori
    /// weights) exceeds this many times the transitions' typical scale (median / 2 ln 2):
    /// 50 is `P = e^-25 ≈ 1.4e-11` for a transition that only has noise.
    pub outlier_factor: f64,
    /// Largest relative 1σ of a scale factor `K_jj` still called excited (a gyro scale
    /// known worse than this is no calibration).
    pub max_relative_scale_sigma: f64,
    /// Magnitude of the Earth rate in the data, °/s: each still equation's a priori
    /// covariance carries `Ω²/3` per axis (module docs). [`EARTH_RATE_DEG_S`] for a
    /// unit on Earth; 0 for a simulation without it.
    ///
    /// [`EARTH_RATE_DEG_S`]: crate::units::EARTH_RATE_DEG_S
    pub earth_rate_deg_s: f64,
}

impl Default for FreeGyroOptions {
    /// Raw outputs in °/s, 10 iterations, outliers at 50× the typical χ², scales to 1 %,
    /// the Earth rate's magnitude.
    fn default() -> Self {
        Self {
            gyro_raw_per_deg_s: 1.0,
            max_iterations: 10,
            outlier_factor: 50.0,
            max_relative_scale_sigma: 0.01,
            earth_rate_deg_s: crate::units::EARTH_RATE_DEG_S,
        }
    }
}

/// The free fit's own diagnostics (beyond the [`TriadEstimate`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeGyroFit {
    /// The direct model, °/s.
    pub direct: DirectModel,
    /// Covariance of `[K row-major, b]`, (°/s per raw)² and (°/s)².
    pub covariance: SMatrix<f64, P, P>,
    /// Each transition: its samples and the gravity direction's miss at the solution.
    pub transitions: Vec<TransitionResidual>,
    /// RMS of the still equations `K N̄ + b` per axis, °/s.
    pub still_rms_deg_s: Vector3<f64>,
    /// `χ²/(m − 12)` of the whitened residuals (1 when the a priori noise is right).
    pub variance_factor: f64,
    /// Equations (2 per transition, 3 per still interval).
    pub equations: usize,
    /// Condition number of the whitened, column-scaled Jacobian.
    pub condition: f64,
    /// Gauss–Newton iterations done.
    pub iterations: usize,
    /// Transitions left out because a gyro sample reached the raw range (log time,
    /// sample, axis, value, range).
    pub saturated: Vec<String>,
}

/// One transition at the solution.
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionResidual {
    /// First and last sample integrated (the last of one still interval, the first of
    /// the next).
    pub first: usize,
    /// Last sample integrated.
    pub last: usize,
    /// Angle between the next still's gravity direction and the previous one turned by
    /// the integrated rotation, °.
    pub miss_deg: f64,
    /// The miss as a vector in the body frame at the transition's end, ° (rad × 180/π).
    pub miss_body_deg: Vector3<f64>,
    /// Its a priori 1σ (root of the 2×2 covariance's trace), °.
    pub sigma_deg: f64,
    /// Angle turned, °.
    pub angle_deg: f64,
}

/// Estimate the gyro triad from still intervals and the turns between them; `accel`
/// is the accelerometers' direct model in g. The traditional model is the inverse
/// (`S = K⁻¹`, `c = −K⁻¹ b`), its σ propagated to first order.
pub fn estimate(
    samples: &FreeSamples,
    stills: &[StillInterval],
    accel: &DirectModel,
    opts: &FreeGyroOptions,
) -> Result<TriadEstimate, EstimateError> {
    let fit = fit(samples, stills, accel, opts)?;
    triad_estimate(&fit, samples, stills.len())
}

/// The fit itself, with its diagnostics ([`estimate`] turns it into a triad estimate).
pub fn fit(
    samples: &FreeSamples,
    stills: &[StillInterval],
    accel: &DirectModel,
    opts: &FreeGyroOptions,
) -> Result<FreeGyroFit, EstimateError> {
    let problem = Problem::new(samples, stills, accel, opts)?;
    let mut x = problem.start(opts.gyro_raw_per_deg_s);
    // The weights' gyro noise from the first pass (the start's K is within a few per
    // cent of the solution, which changes the weights by as little).
    let first = problem.turns(&x, true);
    let noise: Vec<Matrix3<f64>> = first.iter().map(|t| t.noise).collect();
    let mut turns = first;
    for iteration in 1..=opts.max_iterations.max(1) {
        let step = problem.linearize(&x, &turns, &noise).step(&problem)?;
        x += step.dx;
        if step.converged {
            // The weights and the covariance at the solution.
            let turns = problem.turns(&x, true);
            let noise: Vec<Matrix3<f64>> = turns.iter().map(|t| t.noise).collect();
            let lin = problem.linearize(&x, &turns, &noise);
            return problem.finish(&x, &lin, &turns, iteration, opts);
        }
        turns = problem.turns(&x, false);
    }
    Err(EstimateError::NotConverged {
        sensor: "gyro",
        what: "free fit (gravity's rotation)",
        iterations: opts.max_iterations,
    })
}

/// Pool of what the passes need: the data, the gravity directions, the transitions.
struct Problem<'a> {
    samples: &'a FreeSamples,
    stills: &'a [StillInterval],
    gravity: Vec<Gravity>,
    transitions: Vec<Transition>,
    /// Per-sample gyro covariance, raw² (diagonal, pooled over the still intervals).
    gyro_var: Vector3<f64>,
    /// Log time of the first sample, ns.
    t0_ns: u64,
    /// Transitions left out as clipped, named.
    saturated: Vec<String>,
    /// `Ω_E²/3`, the Earth rate's per-axis variance at a hold, (°/s)².
    earth_var_per_axis: f64,
}

/// A still interval's gravity direction (body frame) and its covariance.
struct Gravity {
    u: Vector3<f64>,
    cov: Matrix3<f64>,
    /// Rows: an orthonormal basis of the plane normal to `u`.
    tangent: SMatrix<f64, 2, 3>,
}

/// The samples between still intervals `from` and `from + 1`.
struct Transition {
    from: usize,
    first: usize,
    last: usize,
}

/// One pass over a transition: rotation, its Jacobian, the integrated gyro noise.
struct Turn {
    /// Body at the transition's end → body at its start.
    r: Matrix3<f64>,
    /// Right-perturbation Jacobian before the final `Rᵀ`: `δθ = Rᵀ M δp`, rad.
    m: SMatrix<f64, 3, P>,
    /// `Σ_j w_j² R_j Q R_jᵀ`, rad² (start frame), when asked for.
    noise: Matrix3<f64>,
}

impl<'a> Problem<'a> {
    fn new(
        samples: &'a FreeSamples,
        stills: &'a [StillInterval],
        accel: &DirectModel,
        opts: &FreeGyroOptions,
    ) -> Result<Self, EstimateError> {
        check_options(opts)?;
        let t0_ns = samples.t_ns.first().copied().unwrap_or(0);
        let last_sample = samples.t_ns.len().saturating_sub(1);
        let (mut transitions, mut saturated) = (Vec::new(), Vec::new());
        for i in 0..stills.len().saturating_sub(1) {
            let t = Transition {
                from: i,
                first: stills[i].end.saturating_sub(1).min(last_sample),
                last: stills[i + 1].start.min(last_sample),
            };
            match clipped(samples, &t) {
                Some(why) => saturated.push(format!(
                    "transition at log time {:.3}-{:.3} s: {why}",
                    (samples.t_ns[t.first] - t0_ns) as f64 * 1e-9,
                    (samples.t_ns[t.last] - t0_ns) as f64 * 1e-9
                )),
                None => transitions.push(t),
            }
        }
        if transitions.len() < MIN_TRANSITIONS {
            return Err(EstimateError::TooFewEquations {
                sensor: "gyro",
                what: "transitions between still intervals (turns of the unit between holds)",
                have: transitions.len(),
                need: MIN_TRANSITIONS,
                saturated: saturated.len(),
            });
        }
        Ok(Self {
            samples,
            stills,
            gravity: stills.iter().map(|s| gravity(s, accel)).collect(),
            transitions,
            gyro_var: pooled_gyro_var(stills),
            t0_ns,
            saturated,
            earth_var_per_axis: opts.earth_rate_deg_s.powi(2) / 3.0,
        })
    }

    /// `K = I / nominal`, `b` from the still intervals' mean raw gyro through it.
    fn start(&self, raw_per_deg_s: f64) -> SMatrix<f64, P, 1> {
        let k = Matrix3::identity() / raw_per_deg_s;
        let n: usize = self.stills.iter().map(StillInterval::samples).sum();
        let mean = self
            .stills
            .iter()
            .map(|s| s.gyro_mean * s.samples() as f64)
            .sum::<Vector3<f64>>()
            / n.max(1) as f64;
        pack(&k, &(-(k * mean)))
    }

    /// One pass over every transition at `x`; with the integrated gyro noise when
    /// `with_noise`. The transitions are independent: split over the cores.
    fn turns(&self, x: &SMatrix<f64, P, 1>, with_noise: bool) -> Vec<Turn> {
        let (k, b) = unpack(x);
        let q = k * Matrix3::from_diagonal(&self.gyro_var) * k.transpose() * (DEG * DEG);
        let q = with_noise.then_some(&q);
        let one = |t: &Transition| integrate(self.samples, t.first, t.last, &k, &b, q);
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        if threads < 2 || self.transitions.len() < 64 {
            return self.transitions.iter().map(one).collect();
        }
        let chunk = self.transitions.len().div_ceil(threads);
        std::thread::scope(|scope| {
            let parts: Vec<_> = self
                .transitions
                .chunks(chunk)
                .map(|c| scope.spawn(move || c.iter().map(one).collect::<Vec<Turn>>()))
                .collect();
            parts
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_default())
                .collect()
        })
    }

    fn log_time_s(&self, sample: usize) -> f64 {
        let t = self.samples.t_ns.get(sample).copied().unwrap_or(self.t0_ns);
        t.saturating_sub(self.t0_ns) as f64 * 1e-9
    }
}

/// Refuse options that cannot work, naming the option.
fn check_options(opts: &FreeGyroOptions) -> Result<(), EstimateError> {
    if !(opts.gyro_raw_per_deg_s.is_finite() && opts.gyro_raw_per_deg_s > 0.0) {
        return Err(EstimateError::InvalidOption {
            what: "gyro nominal scale (raw per deg/s)",
            value: opts.gyro_raw_per_deg_s,
            why: "must be finite and positive",
        });
    }
    if !(opts.earth_rate_deg_s.is_finite() && opts.earth_rate_deg_s >= 0.0) {
        return Err(EstimateError::InvalidOption {
            what: "Earth rate of the free gyro fit (deg/s)",
            value: opts.earth_rate_deg_s,
            why: "must be finite and not negative",
        });
    }
    Ok(())
}

/// Why a transition's turn was clipped: its first gyro sample at the log's raw limits
/// ([`FreeSamples::limits`]; its angle is lost, so the transition is left out).
fn clipped(s: &FreeSamples, t: &Transition) -> Option<String> {
    (t.first..=t.last).find_map(|j| {
        let (axis, value) = s
            .limits
            .saturated(&s.gyro[j], &[0.0; 3])
            .filter(|&(i, _)| i < 3)?;
        Some(format!(
            "sample {j} (t_ns {}), gyro {} = {value} at the raw limits {:?}",
            s.t_ns[j], AXIS_NAMES[axis], s.limits
        ))
    })
}

/// Gravity direction of a still interval through the accelerometers' calibration.
fn gravity(s: &StillInterval, accel: &DirectModel) -> Gravity {
    let f = accel.apply(&s.accel_mean);
    let norm = f.norm().max(f64::MIN_POSITIVE);
    let u = f / norm;
    let cov_f = accel.k
        * Matrix3::from_diagonal(&(s.accel_var / s.samples().max(1) as f64))
        * accel.k.transpose();
    let p = Matrix3::identity() - u * u.transpose();
    Gravity {
        u,
        cov: p * cov_f * p / (norm * norm),
        tangent: tangent_basis(&u),
    }
}

/// Two unit vectors normal to `u` and to each other.
fn tangent_basis(u: &Vector3<f64>) -> SMatrix<f64, 2, 3> {
    let i = u.iamin();
    let mut a = Vector3::zeros();
    a[i] = 1.0;
    let e1 = u.cross(&a).normalize();
    let e2 = u.cross(&e1);
    SMatrix::<f64, 2, 3>::from_rows(&[e1.transpose(), e2.transpose()])
}

/// Per-sample gyro variance pooled over the still intervals (weights: samples − 1).
fn pooled_gyro_var(stills: &[StillInterval]) -> Vector3<f64> {
    let dof: f64 = stills
        .iter()
        .map(|s| s.samples().saturating_sub(1) as f64)
        .sum();
    stills
        .iter()
        .map(|s| s.gyro_var * s.samples().saturating_sub(1) as f64)
        .sum::<Vector3<f64>>()
        / dof.max(1.0)
}

fn pack(k: &Matrix3<f64>, b: &Vector3<f64>) -> SMatrix<f64, P, 1> {
    let mut x = SMatrix::<f64, P, 1>::zeros();
    for j in 0..3 {
        for i in 0..3 {
            x[3 * j + i] = k[(j, i)];
        }
        x[9 + j] = b[j];
    }
    x
}

fn unpack(x: &SMatrix<f64, P, 1>) -> (Matrix3<f64>, Vector3<f64>) {
    let k = Matrix3::from_fn(|j, i| x[3 * j + i]);
    (k, Vector3::new(x[9], x[10], x[11]))
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `Exp(φ)`, Rodrigues; the series of `sin θ/θ` and `(1 − cos θ)/θ²` for a small
/// step (θ < 0.2 rad: the first omitted terms are below 1e-11), so no trigonometry
/// runs per sample at usual rates.
fn exp_so3(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let (a, b) = if t2 < 0.04 {
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0)),
            0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)),
        )
    } else {
        let t = t2.sqrt();
        (t.sin() / t, (1.0 - t.cos()) / t2)
    };
    let s = skew(phi);
    Matrix3::identity() + s * a + s * s * b
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Integrate the gyro over samples `first..=last` through `K`, `b` (°/s); with `q`
/// (the per-sample rate covariance, rad²/s²) also the integrated noise.
fn integrate(
    s: &FreeSamples,
    first: usize,
    last: usize,
    k: &Matrix3<f64>,
    b: &Vector3<f64>,
    q: Option<&Matrix3<f64>>,
) -> Turn {
    let mut turn = Turn {
        r: Matrix3::identity(),
        m: SMatrix::zeros(),
        noise: Matrix3::zeros(),
    };
    let rate = |n: &Vector3<f64>| (k * n + b) * DEG;
    let mut n_a = v3(&s.gyro[first]);
    let mut w_a = rate(&n_a);
    // Trapezoid weight of the current sample gathered from the step before it.
    let mut half_before = 0.0;
    for j in first..last {
        let dt = s.t_ns[j + 1].saturating_sub(s.t_ns[j]) as f64 * 1e-9;
        let n_b = v3(&s.gyro[j + 1]);
        let w_b = rate(&n_b);
        let phi = (w_a + w_b) * (0.5 * dt) + w_a.cross(&w_b) * (dt * dt / 12.0);
        let r_next = turn.r * exp_so3(&phi);
        // δφ = ½Δt (δω_k + δω_{k+1}), δω = δK N + δb, in degrees → radians.
        let c = (turn.r + r_next) * (0.25 * dt * DEG);
        let n_sum = n_a + n_b;
        for row in 0..3 {
            let col = c.column(row);
            for i in 0..3 {
                turn.m.column_mut(3 * row + i).axpy(n_sum[i], &col, 1.0);
            }
            turn.m.column_mut(9 + row).axpy(2.0, &col, 1.0);
        }
        if let Some(q) = q {
            let w = half_before + 0.5 * dt;
            turn.noise += turn.r * q * turn.r.transpose() * (w * w);
            half_before = 0.5 * dt;
        }
        turn.r = r_next;
        (n_a, w_a) = (n_b, w_b);
    }
    if let Some(q) = q {
        turn.noise += turn.r * q * turn.r.transpose() * (half_before * half_before);
    }
    turn
}

/// The whitened equations at one `x`.
struct Linear {
    /// Whitened Jacobian, m × 12.
    j: DMatrix<f64>,
    /// Whitened residuals, m × 1.
    r: DMatrix<f64>,
    /// Transitions: raw residual (rad, 2 components), its a priori covariance, and the
    /// residual vector in the body frame (`R_iᵀ u_i − u_{i+1}`).
    transitions: Vec<(Vector2<f64>, Matrix2<f64>, Vector3<f64>)>,
    /// Still equations `K N̄ + b`, °/s.
    stills: Vec<Vector3<f64>>,
}

/// A Gauss–Newton step.
struct Step {
    dx: SMatrix<f64, P, 1>,
    converged: bool,
}

/// Lower Cholesky factor of a 2×2 covariance (`None` unless positive definite).
fn chol2(a: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let l11 = a[(0, 0)].sqrt();
    let l21 = a[(1, 0)] / l11;
    let d = a[(1, 1)] - l21 * l21;
    (l11 > 0.0 && d > 0.0).then(|| Matrix2::new(l11, 0.0, l21, d.sqrt()))
}

impl Problem<'_> {
    /// One transition's residual, Jacobian and covariance blocks: `(r, J, Σ_tt, B)`
    /// with `B = E_to Rᵀ`, the map of the starting still's direction noise.
    #[allow(clippy::type_complexity)]
    fn transition_block(
        &self,
        t: &Transition,
        turn: &Turn,
        noise: &Matrix3<f64>,
    ) -> (
        Vector3<f64>,
        SMatrix<f64, 2, P>,
        Matrix2<f64>,
        SMatrix<f64, 2, 3>,
    ) {
        let (from, to) = (&self.gravity[t.from], &self.gravity[t.from + 1]);
        let rt = turn.r.transpose();
        let v = rt * from.u;
        let d = to.tangent * skew(&v) * rt;
        let b = to.tangent * rt;
        let sigma = b * from.cov * b.transpose()
            + to.tangent * to.cov * to.tangent.transpose()
            + d * noise * d.transpose();
        (v - to.u, d * turn.m, sigma, b)
    }

    fn linearize(&self, x: &SMatrix<f64, P, 1>, turns: &[Turn], noise: &[Matrix3<f64>]) -> Linear {
        let nt = self.transitions.len();
        let m = 2 * nt + 3 * self.stills.len();
        let mut lin = Linear {
            j: DMatrix::zeros(m, P),
            r: DMatrix::zeros(m, 1),
            transitions: Vec::with_capacity(nt),
            stills: Vec::with_capacity(self.stills.len()),
        };
        // Block Cholesky of the block-tridiagonal covariance, whitening as it goes:
        // y_t = L_tt⁻¹ (x_t − L_{t,t−1} y_{t−1}).
        let mut prev: Option<(Matrix2<f64>, SMatrix<f64, 2, 13>)> = None;
        for (i, t) in self.transitions.iter().enumerate() {
            let (miss, jac, sigma, b) = self.transition_block(t, &turns[i], &noise[i]);
            let res = self.gravity[t.from + 1].tangent * miss;
            let mut xt = SMatrix::<f64, 2, 13>::zeros();
            xt.set_column(0, &res);
            xt.fixed_view_mut::<2, P>(0, 1).copy_from(&jac);
            let mut s = sigma;
            let consecutive = i > 0 && self.transitions[i - 1].from + 1 == t.from;
            if let (Some((l_prev, y_prev)), true) = (prev.as_ref(), consecutive) {
                // Cov(r_t, r_{t−1}) through the still they share.
                let shared = &self.gravity[t.from];
                let cross = -(b * shared.cov * shared.tangent.transpose());
                let l_off = cross * l_prev.transpose().try_inverse().unwrap_or_default();
                s -= l_off * l_off.transpose();
                xt -= l_off * y_prev;
            }
            let l = chol2(&s).unwrap_or_else(|| {
                Matrix2::from_diagonal(&s.diagonal().map(|v| v.abs().sqrt().max(1e-300)))
            });
            let y = l.try_inverse().unwrap_or_default() * xt;
            lin.r[(2 * i, 0)] = y[(0, 0)];
            lin.r[(2 * i + 1, 0)] = y[(1, 0)];
            for p in 0..P {
                lin.j[(2 * i, p)] = y[(0, p + 1)];
                lin.j[(2 * i + 1, p)] = y[(1, p + 1)];
            }
            lin.transitions.push((res, sigma, miss));
            prev = Some((l, y));
        }
        self.still_rows(x, 2 * nt, &mut lin);
        lin
    }

    /// The still equations `K N̄_i + b = 0`, whitened by their mean's covariance.
    fn still_rows(&self, x: &SMatrix<f64, P, 1>, row0: usize, lin: &mut Linear) {
        let (k, b) = unpack(x);
        for (i, s) in self.stills.iter().enumerate() {
            let n = s.samples().max(1) as f64;
            // A floor for an output that did not move at all (quantized, noise-free).
            let var = s.gyro_var.map(|v| v.max(f64::EPSILON)) / n;
            let cov = k * Matrix3::from_diagonal(&var) * k.transpose()
                + Matrix3::identity() * self.earth_var_per_axis;
            let l_inv = cov
                .cholesky()
                .and_then(|c| c.l().try_inverse())
                .unwrap_or_else(|| Matrix3::from_diagonal(&cov.diagonal().map(|v| 1.0 / v.sqrt())));
            let res = k * s.gyro_mean + b;
            let mut jac = SMatrix::<f64, 3, P>::zeros();
            for row in 0..3 {
                for col in 0..3 {
                    jac[(row, 3 * row + col)] = s.gyro_mean[col];
                }
                jac[(row, 9 + row)] = 1.0;
            }
            let (yr, yj) = (l_inv * res, l_inv * jac);
            for row in 0..3 {
                lin.r[(row0 + 3 * i + row, 0)] = yr[row];
                for p in 0..P {
                    lin.j[(row0 + 3 * i + row, p)] = yj[(row, p)];
                }
            }
            lin.stills.push(res);
        }
    }
}

impl Linear {
    fn chi2(&self) -> f64 {
        self.r.norm_squared()
    }

    /// The Gauss–Newton step `J̃ δ ≈ −r̃`; converged when every parameter moves by less
    /// than 1 % of its 1σ (Gauss–Newton converges about quadratically here: the next
    /// step would be far smaller still).
    fn step(&self, problem: &Problem<'_>) -> Result<Step, EstimateError> {
        let fit = lsq::solve(&self.j, &(-&self.r)).map_err(|e| refused(e, problem))?;
        let s2 = self.chi2() / (self.j.nrows() - P) as f64;
        let dx = SMatrix::<f64, P, 1>::from_fn(|p, _| fit.x[(p, 0)]);
        let converged = (0..P).all(|p| {
            let sigma = (fit.cov_unscaled[(p, p)] * s2).max(0.0).sqrt();
            dx[p].abs() <= 1e-2 * sigma
        });
        Ok(Step { dx, converged })
    }
}

fn refused(e: lsq::LsqError, problem: &Problem<'_>) -> EstimateError {
    match e {
        lsq::LsqError::TooFewRows { need, .. } => EstimateError::TooFewEquations {
            sensor: "gyro",
            what: "equations of transitions and still intervals",
            have: 2 * problem.transitions.len() + 3 * problem.stills.len(),
            need,
            saturated: 0,
        },
        lsq::LsqError::RankDeficient { direction, .. } => {
            let j = undetermined_axis(&direction);
            let mut axis = vec![0.0; 3];
            axis[j] = 1.0;
            not_excited(AXIS_NAMES[j], axis, "the turns leave it undetermined")
        }
        lsq::LsqError::NonFinite => EstimateError::NonFinite {
            what: "gyro free fit (a non-finite raw output or gravity direction)".into(),
        },
    }
}

/// The raw gyro axis a null direction of `[K row-major, b]` leaves undetermined: the
/// column of `K` it moves most. A raw output that never varied (the turns never moved
/// about that axis) makes its column `K_·j` one with the bias, `K_ij N̄_j + b_i`, in
/// every row `i` alike; so the axis is the column, not the row (a row names the rate
/// output the error lands in, which may be any of the three). The bias part is left
/// out of the choice: it is `N̄_j` times the column's (32768 counts for offset-binary
/// data) and says nothing of the axis. Only a direction in the bias alone names its
/// row.
fn undetermined_axis(direction: &[f64]) -> usize {
    let weight = |j: usize| (0..3).map(|i| direction[3 * i + j].powi(2)).sum::<f64>();
    if (0..3).map(weight).sum::<f64>() > 0.0 {
        (0..3)
            .max_by(|&a, &b| weight(a).total_cmp(&weight(b)))
            .unwrap_or(0)
    } else {
        super::dominant(&direction[9..P], 3)
    }
}

fn not_excited(axis: &'static str, direction: Vec<f64>, why: &str) -> EstimateError {
    EstimateError::NotExcited {
        sensor: "gyro",
        what: "turns between still intervals",
        axis,
        hint: format!(
            "{why}; a turn about the gravity direction is not seen from gravity alone: \
             turn the unit about axes away from the vertical, several of them with \
             {axis} horizontal"
        ),
        direction,
    }
}

impl Problem<'_> {
    /// Covariance, refusals and diagnostics at the solution `x`.
    fn finish(
        &self,
        x: &SMatrix<f64, P, 1>,
        lin: &Linear,
        turns: &[Turn],
        iterations: usize,
        opts: &FreeGyroOptions,
    ) -> Result<FreeGyroFit, EstimateError> {
        self.check_outliers(lin, opts)?;
        let fit = lsq::solve(&lin.j, &(-&lin.r)).map_err(|e| refused(e, self))?;
        let m = lin.j.nrows();
        let s2 = lin.chi2() / (m - P) as f64;
        let covariance = SMatrix::<f64, P, P>::from_fn(|a, b| fit.cov_unscaled[(a, b)] * s2);
        let (k, b) = unpack(x);
        check_excited(&k, &covariance, opts)?;
        let transitions = self
            .transitions
            .iter()
            .zip(&lin.transitions)
            .zip(turns)
            .map(|((t, (_, sigma, miss)), turn)| {
                let to = self.gravity[t.from + 1].u;
                TransitionResidual {
                    first: t.first,
                    last: t.last,
                    miss_body_deg: miss / DEG,
                    miss_deg: (miss + to).cross(&to).norm().atan2((miss + to).dot(&to)) / DEG,
                    sigma_deg: sigma.trace().max(0.0).sqrt() / DEG,
                    angle_deg: rotation_angle(&turn.r) / DEG,
                }
            })
            .collect();
        let n = lin.stills.len().max(1) as f64;
        let still_rms_deg_s = (lin
            .stills
            .iter()
            .map(|r| r.component_mul(r))
            .sum::<Vector3<f64>>()
            / n)
            .map(f64::sqrt);
        Ok(FreeGyroFit {
            direct: DirectModel { k, bias: b },
            covariance,
            transitions,
            still_rms_deg_s,
            variance_factor: s2,
            equations: m,
            condition: fit.condition,
            iterations,
            saturated: self.saturated.clone(),
        })
    }

    /// Refuse a transition whose χ² (its own 2×2 a priori covariance) is far beyond the
    /// transitions' typical one (their median, robust to the outlier itself).
    fn check_outliers(&self, lin: &Linear, opts: &FreeGyroOptions) -> Result<(), EstimateError> {
        let chi2: Vec<f64> = lin
            .transitions
            .iter()
            .map(|(r, s, _)| {
                s.try_inverse()
                    .map_or(f64::INFINITY, |w| (r.transpose() * w * r)[0])
            })
            .collect();
        let mut sorted = chi2.clone();
        sorted.sort_by(f64::total_cmp);
        let scale = sorted[sorted.len() / 2] / CHI2_2_MEDIAN;
        let Some((worst, &c)) = chi2.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
            return Ok(());
        };
        if c <= opts.outlier_factor * scale {
            return Ok(());
        }
        let t = &self.transitions[worst];
        let miss = |i: usize| lin.transitions[i].0.norm() / DEG;
        let mut misses: Vec<f64> = (0..chi2.len()).map(miss).collect();
        misses.sort_by(f64::total_cmp);
        Err(EstimateError::TransitionOutlier {
            start_s: self.log_time_s(t.first),
            end_s: self.log_time_s(t.last),
            t_ns: self.samples.t_ns[t.first],
            miss_deg: miss(worst),
            typical_deg: misses[misses.len() / 2],
            ratio: c / scale.max(f64::MIN_POSITIVE),
        })
    }
}

/// Angle of a rotation matrix, rad.
fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

/// Refuse an axis whose scale factor's relative 1σ exceeds the options' bound.
fn check_excited(
    k: &Matrix3<f64>,
    cov: &SMatrix<f64, P, P>,
    opts: &FreeGyroOptions,
) -> Result<(), EstimateError> {
    let rel =
        |j: usize| cov[(4 * j, 4 * j)].max(0.0).sqrt() / k[(j, j)].abs().max(f64::MIN_POSITIVE);
    let worst = (0..3)
        .max_by(|&a, &b| rel(a).total_cmp(&rel(b)))
        .unwrap_or(0);
    let r = rel(worst);
    if r.is_finite() && r <= opts.max_relative_scale_sigma {
        return Ok(());
    }
    let mut direction = vec![0.0; 3];
    direction[worst] = 1.0;
    Err(not_excited(
        AXIS_NAMES[worst],
        direction,
        &format!(
            "the {} scale factor's 1σ is {:.2} % of it (at most {:.2} % is a calibration)",
            AXIS_NAMES[worst],
            100.0 * r,
            100.0 * opts.max_relative_scale_sigma
        ),
    ))
}

/// The triad estimate of a free fit: the direct model, the traditional one by
/// inversion with first-order σ, and the fit report (residuals: the gravity direction's
/// miss after each transition, body axes, °).
fn triad_estimate(
    fit: &FreeGyroFit,
    samples: &FreeSamples,
    stills: usize,
) -> Result<TriadEstimate, EstimateError> {
    let traditional = fit
        .direct
        .to_traditional()
        .map_err(|source| EstimateError::Model {
            sensor: "gyro",
            source,
        })?;
    let (s_sigma, c_sigma) = traditional_sigma(&fit.direct, &traditional.s, &fit.covariance);
    let sigma = TriadSigma {
        k: Matrix3::from_fn(|j, i| fit.covariance[(3 * j + i, 3 * j + i)].max(0.0).sqrt()),
        bias: Vector3::from_fn(|j, _| fit.covariance[(9 + j, 9 + j)].max(0.0).sqrt()),
        s: s_sigma,
        c: c_sigma,
    };
    let report = fit_report(fit, samples);
    Ok(TriadEstimate {
        direct: fit.direct,
        traditional,
        sigma,
        direct_fit: report.clone(),
        traditional_fit: report,
        points_used: stills + fit.transitions.len(),
        static_scatter_rms: Some(fit.still_rms_deg_s),
        earth_rate_sigma: None,
        saturated: fit.saturated.clone(),
        unpaired: Vec::new(),
        g_sensitivity: None,
    })
}

/// σ of `S = K⁻¹` and `c = −S b` from the covariance of `[K, b]`: `dS = −S dK S`,
/// `dc = −dS b − S db`, one parameter at a time.
fn traditional_sigma(
    direct: &DirectModel,
    s: &Matrix3<f64>,
    cov: &SMatrix<f64, P, P>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let mut jac = SMatrix::<f64, P, P>::zeros();
    for p in 0..P {
        let mut dk = Matrix3::zeros();
        let mut db = Vector3::zeros();
        if p < 9 {
            dk[(p / 3, p % 3)] = 1.0;
        } else {
            db[p - 9] = 1.0;
        }
        let ds = -(s * dk * s);
        let dc = -(ds * direct.bias) - s * db;
        for q in 0..9 {
            jac[(q, p)] = ds[(q / 3, q % 3)];
        }
        for q in 0..3 {
            jac[(9 + q, p)] = dc[q];
        }
    }
    let out = jac * cov * jac.transpose();
    (
        Matrix3::from_fn(|j, i| out[(3 * j + i, 3 * j + i)].max(0.0).sqrt()),
        Vector3::from_fn(|j, _| out[(9 + j, 9 + j)].max(0.0).sqrt()),
    )
}

fn fit_report(fit: &FreeGyroFit, samples: &FreeSamples) -> FitReport {
    let t0 = samples.t_ns.first().copied().unwrap_or(0);
    let time = |i: usize| {
        samples
            .t_ns
            .get(i)
            .map_or(0.0, |t| t.saturating_sub(t0) as f64 * 1e-9)
    };
    let n = fit.transitions.len().max(1) as f64;
    let rms = (fit
        .transitions
        .iter()
        .map(|t| t.miss_body_deg.component_mul(&t.miss_body_deg))
        .sum::<Vector3<f64>>()
        / n)
        .map(f64::sqrt);
    let worst = fit
        .transitions
        .iter()
        .max_by(|a, b| a.miss_deg.total_cmp(&b.miss_deg));
    FitReport {
        equations: fit.equations,
        unknowns: P,
        rank: P,
        condition: fit.condition,
        residual_rms: rms,
        residual_unit: "deg (gravity direction after a transition)",
        worst_label: worst.map_or_else(String::new, |t| {
            format!("transition {:.3}-{:.3} s", time(t.first), time(t.last))
        }),
        worst_residual: worst.map_or(0.0, |t| t.miss_deg),
        eiv_relative_bias: None,
        variance_factors: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    /// Samples of the motion `R(t) = Exp(a t e₁) Exp(b t e₂)` (constant `a`, `b`, rad/s),
    /// whose body rate `ω = Exp(b t e₂)ᵀ e₁ a + e₂ b` turns about e₂: a coning motion.
    fn coning(n: usize, dt_s: f64) -> (FreeSamples, Rotation3<f64>) {
        let (e1, e2) = (
            Vector3::x_axis(),
            Unit::new_normalize(Vector3::new(0.0, 0.6, 0.8)),
        );
        let (a, b) = (100f64.to_radians(), 40f64.to_radians());
        let mut s = FreeSamples {
            t_ns: Vec::new(),
            gyro: Vec::new(),
            accel: Vec::new(),
            ..FreeSamples::default()
        };
        for k in 0..n {
            let t = k as f64 * dt_s;
            let rb = Rotation3::from_axis_angle(&e2, b * t);
            let w = (rb.inverse() * e1.into_inner() * a + e2.into_inner() * b) / DEG;
            s.t_ns.push((t * 1e9).round() as u64);
            s.gyro.push([w.x, w.y, w.z]);
            s.accel.push([0.0, 0.0, 1.0]);
        }
        let t = (n - 1) as f64 * dt_s;
        let exact = Rotation3::from_axis_angle(&e1, a * t) * Rotation3::from_axis_angle(&e2, b * t);
        (s, exact)
    }

    fn vee_log(r: &Matrix3<f64>) -> Vector3<f64> {
        Rotation3::from_matrix_unchecked(*r).scaled_axis()
    }

    #[test]
    fn integrated_coning_motion_matches_the_exact_rotation() {
        // 2 s at 100 Hz: 200° about x while the axis cones about e₂.
        let (s, exact) = coning(201, 0.01);
        let turn = integrate(&s, 0, 200, &Matrix3::identity(), &Vector3::zeros(), None);
        let err = vee_log(&(exact.matrix().transpose() * turn.r)).norm();
        // What the samples allow: the trapezoid's error of a curved rate,
        // T Δt² |ω̈| / 12 with |ω̈| = b² a (the rate's axis cones at b): 1.42e-5 rad.
        let (a, b) = (100f64.to_radians(), 40f64.to_radians());
        let bound = 2.0 * 0.01f64.powi(2) * b * b * a / 12.0;
        assert!(err < 1.2 * bound, "error {err} rad, bound {bound}");
    }

    #[test]
    fn rotation_jacobian_matches_finite_differences() {
        let (s, _) = coning(151, 0.01);
        let k = Matrix3::new(1.01, 0.003, -0.002, 0.001, 0.98, 0.004, -0.003, 0.002, 1.02);
        let b = Vector3::new(0.3, -0.2, 0.1);
        let x = pack(&k, &b);
        let turn = integrate(&s, 0, 150, &k, &b, None);
        for p in 0..P {
            let h = if p < 9 { 1e-6 } else { 1e-4 };
            let mut xp = x;
            xp[p] += h;
            let (kp, bp) = unpack(&xp);
            let moved = integrate(&s, 0, 150, &kp, &bp, None);
            let numeric = vee_log(&(turn.r.transpose() * moved.r)) / h;
            let analytic = turn.r.transpose() * turn.m.column(p);
            let rel = (numeric - analytic).norm() / analytic.norm();
            // The coning term's derivative (relative Δt|ω|/6 ≈ 3e-3 here) is left out of
            // the Jacobian: it changes the convergence, not the solution.
            assert!(
                rel < 1e-2,
                "parameter {p}: {numeric:?} vs {analytic:?} ({rel:.2e})"
            );
        }
    }
}
