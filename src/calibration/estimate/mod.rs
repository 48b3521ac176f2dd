//! Estimation of both models of both triads from a turntable record.
//!
//! Data flow: rows (streaming, [`Accumulator`]) → one average per test point
//! ([`PointMean`]) → gyro from opposite-rate pairs ([`RatePair`]) and static points,
//! accelerometer from positions, each in the direct form (the paper's) and the
//! traditional form, by SVD least squares ([`Fit`]) → [`Calibration`] with 1σ of every
//! coefficient, residuals, rank and condition of every design, and the spread across
//! repeats ([`RepeatSpread`]). The other procedures have modules of their own: over
//! temperature ([`thermal`]), the warm-up drift ([`warm_up`]) and the free
//! (hand-held) fits of the accelerometer ([`free_accel`]) and the gyro
//! ([`free_gyro`]).
//!
//! Uncertainties: `Cov(row j) = σ_j² (AᵀA)⁻¹` with `σ_j²` from the residuals of the
//! fit; the biases propagate the `K` (or `S`) covariance and the within-point sample
//! variance of the static points. The direct model's regressors (raw outputs) are
//! noisy: the errors-in-variables attenuation this causes is reported per fit
//! ([`FitReport::eiv_relative_bias`]); with averaged points it is far below 1σ.

pub mod free_accel;
pub mod free_gyro;
pub mod thermal;
pub mod warm_up;

// The steps of the turntable calibration: their types are named at this module's root
// (below); `gyro`, `points` and `saturation` stay reachable for the binary and the tests.
pub(crate) mod accel;
mod fits;
mod gsens;
#[doc(hidden)]
pub mod gyro;
mod gyro_rest;
mod lsq;
pub(crate) mod nonlinearity;
#[doc(hidden)]
pub mod points;
mod poly_fit;
mod rates_report;
mod repeats;
mod report;
pub(crate) mod residuals;
mod rotation;
#[doc(hidden)]
pub mod saturation;
mod thermal_report;

pub use gsens::{GSensitivityEstimate, GSensitivityMode};
pub use gyro::{RatePair, DEFAULT_PAIR_TOLERANCE};
pub use lsq::{Fit, LsqError};
pub use nonlinearity::{AxisCubic, NonlinearityTest};
pub use points::{Accumulator, PeakSample, PointMean};
pub use poly_fit::PolyFit;
pub use repeats::RepeatSpread;
pub use residuals::{RateResidual, RateResiduals, RateSymmetry};
pub use saturation::SaturatedPoint;
pub use thermal::{
    calibrate_any, AnyCalibration, ThermalCalibration, ThermalError, ThermalOptions,
};

use crate::coeffs::{Coefficients, GSensitivity, TriadSigma};
use crate::model::{DirectModel, Imu, ModelError, TraditionalModel};
use crate::procedure::ProcedureError;
use crate::record::{RecordError, RecordReader, Row};
use crate::sensor::FullScale;
use nalgebra::Vector3;
use std::io::BufRead;
use thiserror::Error;

/// Settings of an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateOptions {
    /// Latitude of the turntable, degrees north. With it, the vertical component of
    /// Earth rate (`Ω_E sin φ` along the up axis of each static point) is removed from
    /// the gyro bias; the horizontal component (`Ω_E cos φ`, heading unknown) stays in
    /// it. `None` neglects Earth rate, as the paper does (≤ 0.0042 °/s).
    pub latitude_deg: Option<f64>,
    /// Full scale of the unit, raw units per axis: a point with any sample at or beyond
    /// it is saturated and left out of that triad's estimate. Written to the
    /// coefficient file ([`Calibration::coefficients`]) when finite, so that the
    /// compensator flags saturation against the calibrated unit's range.
    pub full_scale: FullScale,
    /// Relative tolerance of ±Ω pairing: `|ω⁺ + ω⁻| ≤ tolerance × |Ω|`
    /// ([`DEFAULT_PAIR_TOLERANCE`]).
    pub pair_tolerance: f64,
    /// Whether the gyro estimate fits g-sensitivity ([`GSensitivityMode::Auto`]).
    pub g_sensitivity: GSensitivityMode,
}

impl Default for EstimateOptions {
    /// No Earth-rate correction; the default simulated unit's output ranges (the paper's
    /// nominal ranges + 15 %: ±345, ±345, ±4140 °/s; ±57.5 g).
    fn default() -> Self {
        Self {
            latitude_deg: None,
            full_scale: FullScale::simulated_unit(),
            pair_tolerance: gyro::DEFAULT_PAIR_TOLERANCE,
            g_sensitivity: GSensitivityMode::Auto,
        }
    }
}

/// Errors of an estimate.
#[derive(Debug, Error)]
pub enum EstimateError {
    /// The record is malformed (names line and column).
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The procedure is invalid (a calibration that runs a procedure on a model unit,
    /// in `verify`).
    #[error(transparent)]
    Procedure(#[from] ProcedureError),
    /// The reference inputs do not excite an axis, so some coefficients are not
    /// determined (e.g. no rate pairs about z; all positions in one plane).
    #[error("{sensor}: the {what} do not excite the {axis} axis ({hint}; weakest reference direction {direction:.3?}); the {axis} coefficients are not determined")]
    NotExcited {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// `rate pairs` or `positions`.
        what: &'static str,
        /// Body axis (`x`, `y`, `z`) closest to the unexcited direction, or `bias`.
        axis: &'static str,
        /// What is missing, in words.
        hint: String,
        /// Unit vector of the unexcited direction (x, y, z[, constant]).
        direction: Vec<f64>,
    },
    /// A raw output does not vary with the input (dead or stuck sensor axis).
    #[error("{sensor}: the raw outputs do not vary along {direction:.3?} (largest on output {axis}); a dead or stuck output axis cannot be calibrated")]
    OutputNotExcited {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// Output axis with the largest component of the null direction.
        axis: &'static str,
        /// Null direction of the raw-output design.
        direction: Vec<f64>,
    },
    /// No static point to give the gyro bias.
    #[error("gyro: no rest point (kind `static` or `position`, or `rate` with zero reference) that is not saturated: the gyro bias is not determined")]
    NoStaticPoint,
    /// Too few equations to estimate the coefficients and their uncertainty.
    #[error("{sensor}: {have} {what}, at least {need} are needed (the unknowns plus one, for the residual variance){}{}", saturated_note(sensor, *.saturated), no_gyro_reference(sensor, *.have))]
    TooFewEquations {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// `rate pairs` or `positions`.
        what: &'static str,
        /// How many there are.
        have: usize,
        /// How many are needed.
        need: usize,
        /// Points left out as saturated (a full scale that does not fit the raw units
        /// leaves everything out).
        saturated: usize,
    },
    /// The estimated traditional `S` is singular (the file would be refused on
    /// reading), e.g. a sensor whose outputs do not respond to its inputs.
    #[error("{sensor}: {source}")]
    Model {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// The failed inversion.
        source: ModelError,
    },
    /// Points were left out as saturated and what remains cannot determine the triad:
    /// the points (each by its sample of largest |raw output|) come first, then the
    /// refusal without them.
    #[error("{sensor}: {} of {of} points were left out as saturated: {}; {}; without them: {without}", points.len(), saturation::list(points), saturation::advice(sensor, *counts_level))]
    Saturated {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// The points left out, in record order.
        points: Vec<saturation::SaturatedPoint>,
        /// Points in the record.
        of: usize,
        /// Median |mean raw output| of the rest points when every one of them is at or
        /// beyond full scale (the raw outputs look like counts), raw units.
        counts_level: Option<f64>,
        /// The refusal of the points that remain.
        without: Box<EstimateError>,
    },
    /// One transition between still intervals misses the next hold's gravity
    /// direction by far more than the others (the unit moved during a hold, a knock,
    /// a turn not recorded whole): named by its log time (s from the first sample).
    #[error("gyro: the transition at log time {start_s:.3}-{end_s:.3} s (t_ns {t_ns}) misses the next hold's gravity direction by {miss_deg:.4} deg, where the typical transition misses by {typical_deg:.4} deg (chi2 {ratio:.0} times the typical): the unit moved during a hold or the turn was not recorded whole; cut that part of the log")]
    TransitionOutlier {
        /// Log time of the transition's first sample, s from the log's first sample.
        start_s: f64,
        /// Log time of its last sample, s.
        end_s: f64,
        /// `t_ns` of its first sample.
        t_ns: u64,
        /// Its miss, °.
        miss_deg: f64,
        /// The transitions' median miss, °.
        typical_deg: f64,
        /// Its χ² over the transitions' typical χ².
        ratio: f64,
    },
    /// An iterative fit did not converge.
    #[error("{sensor}: the {what} did not converge in {iterations} iterations (a nominal scale far from the unit's, or turns too fast for the sample rate)")]
    NotConverged {
        /// `gyro` or `accel`.
        sensor: &'static str,
        /// Which fit.
        what: &'static str,
        /// Iterations done.
        iterations: usize,
    },
    /// An option of the estimate is out of its range.
    #[error("{what} = {value}: {why}")]
    InvalidOption {
        /// The option.
        what: &'static str,
        /// Its value.
        value: f64,
        /// Its range.
        why: &'static str,
    },
    /// A computed number is not finite (a guard: no NaN reaches an output).
    #[error("{what} is not finite")]
    NonFinite {
        /// Which quantity.
        what: String,
    },
}

fn saturated_note(sensor: &str, n: usize) -> String {
    if n == 0 {
        return String::new();
    }
    // The full scale is in raw units: its default (the simulated unit's ±345, ±345,
    // ±4140 and ±57.5) leaves out every point of a unit whose raw outputs are counts.
    let example = if sensor == "gyro" {
        "4140 deg/s x 16.4 LSB per deg/s = 67896"
    } else {
        "57.5 g x 4096 LSB per g = 235520"
    };
    format!(
        "; {n} points were left out as saturated: check the full scale \
         (--{sensor}-full-scale) against the raw units; raw outputs in counts (LSB) \
         need the full scale in counts, the range times the LSB per unit (e.g. {example})"
    )
}

/// What a gyro estimate without any rate pair needs: the holds alone (rest points)
/// give the bias, not the scale.
fn no_gyro_reference(sensor: &str, have: usize) -> &'static str {
    if sensor == "gyro" && have == 0 {
        "; no rate pair and no `rotation` point: rest points give the gyro bias, not its \
         scale; add rate pairs (+W/-W) or turns through a known angle (kind `rotation`)"
    } else {
        ""
    }
}

/// Diagnostics of one least-squares fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// Number of equations (rows of the design: pairs or positions).
    pub equations: usize,
    /// Unknowns per output axis (3 for the gyro `K`/`S`, 4 for accelerometer `K|b`).
    pub unknowns: usize,
    /// Numerical rank of the design.
    pub rank: usize,
    /// Condition number of the design with its columns scaled to unit norm
    /// (independent of the raw units, [`Fit::condition`]).
    pub condition: f64,
    /// Residual RMS per output axis, in the fit's units (`residual_unit`).
    pub residual_rms: Vector3<f64>,
    /// Unit of the residuals (°/s, g, or raw units).
    pub residual_unit: &'static str,
    /// Label of the equation with the largest residual (norm over the 3 axes).
    pub worst_label: String,
    /// Its residual norm.
    pub worst_residual: f64,
    /// Relative errors-in-variables attenuation of the slope estimates,
    /// `max_i Σ var(regressor_i) / Σ regressor_i²` (direct fits only, whose regressors
    /// are noisy raw outputs).
    pub eiv_relative_bias: Option<f64>,
    /// The variance factors of the fit's equation groups, estimated from their own
    /// residuals (Förstner's iteration of Helmert's estimate); empty for a fit with one shared factor.
    pub variance_factors: Vec<VarianceFactor>,
}

/// The variance factor of one group of equations (or one component of their
/// variance), per output axis: the estimated variance over the a priori one.
#[derive(Debug, Clone, PartialEq)]
pub struct VarianceFactor {
    /// The group (`rest points`, `rate pairs: noise`, `rate pairs: reference`,
    /// `rotations`).
    pub group: String,
    /// Its factor per output axis (dimensionless for a noise component; the
    /// variance itself, in the fit's units squared, for a reference component).
    pub factor: Vector3<f64>,
    /// The residual degrees of freedom it rests on, per output axis.
    pub redundancy: Vector3<f64>,
}

/// Both models of one triad with their uncertainties and diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct TriadEstimate {
    /// Direct model `x = K N + b`.
    pub direct: DirectModel,
    /// Traditional model `N = S x + c`.
    pub traditional: TraditionalModel,
    /// 1σ of every coefficient of both models.
    pub sigma: TriadSigma,
    /// Fit of the direct `K` (gyro) or `K|b` (accelerometer).
    pub direct_fit: FitReport,
    /// Fit of the traditional `S` (gyro) or `S|c` (accelerometer).
    pub traditional_fit: FitReport,
    /// Points that entered the estimate.
    pub points_used: usize,
    /// RMS scatter of the per-point gyro bias across static points, °/s (gyro only).
    pub static_scatter_rms: Option<Vector3<f64>>,
    /// The part of the bias 1σ (°/s, per axis) that is the unknown Earth rate at the
    /// static points (gyro only); included in `sigma.bias` and `sigma.c`.
    pub earth_rate_sigma: Option<Vector3<f64>>,
    /// Points left out because a sample reached full scale.
    pub saturated: Vec<String>,
    /// Rate points without an opposite partner in the same repeat (gyro only).
    pub unpaired: Vec<String>,
    /// The g-sensitivity estimate (gyro only; `None` when off or not excited). The
    /// triad's biases are those of the fit with `G` when it is applied.
    pub g_sensitivity: Option<GSensitivityEstimate>,
}

/// A calibration: both triads, both models, diagnostics, repeat spread.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Gyro triad (°/s).
    pub gyro: TriadEstimate,
    /// Accelerometer triad (g).
    pub accel: TriadEstimate,
    /// Spread of the per-repeat estimates (with 2 or more repeats).
    pub spread: Option<RepeatSpread>,
    /// Test points in the record (all repeats).
    pub points: usize,
    /// Raw samples in the record.
    pub samples: u64,
    /// Highest repeat number seen.
    pub repeats: usize,
    /// Options used.
    pub options: EstimateOptions,
    /// Residuals of the gyro's direct model per rate point.
    pub rate_residuals: RateResiduals,
    /// The cubic scale-factor term of each gyro axis and its F-test (a diagnostic,
    /// not applied at run time); `None` with too few rate pairs.
    pub nonlinearity: Option<nonlinearity::NonlinearityTest>,
}

pub(crate) const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// Index of the largest |component| among the first `n`.
pub(crate) fn dominant(v: &[f64], n: usize) -> usize {
    (0..n.min(v.len()))
        .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))
        .unwrap_or(0)
}

/// Diagnostics of a finished fit; `labels` names its equations.
pub(crate) fn fit_report(
    fit: &lsq::Fit,
    labels: &[String],
    unit: &'static str,
    eiv: Option<f64>,
) -> FitReport {
    let m = fit.residuals.nrows();
    let rms = Vector3::from_iterator(
        fit.residuals
            .column_iter()
            .map(|c| (c.norm_squared() / m as f64).sqrt()),
    );
    let (worst, worst_residual) = (0..m)
        .map(|i| (i, fit.residuals.row(i).norm()))
        .fold((0, -1.0), |a, b| if b.1 > a.1 { b } else { a });
    FitReport {
        equations: m,
        unknowns: fit.x.nrows(),
        rank: fit.rank,
        condition: fit.condition,
        residual_rms: rms,
        residual_unit: unit,
        worst_label: labels.get(worst).cloned().unwrap_or_default(),
        worst_residual: worst_residual.max(0.0),
        eiv_relative_bias: eiv,
        variance_factors: Vec::new(),
    }
}

/// Estimate both triads from point averages (all repeats together).
pub fn estimate_triads(
    points: &[&PointMean],
    options: &EstimateOptions,
) -> Result<(TriadEstimate, TriadEstimate), EstimateError> {
    // The accelerometers first: a rotation's force integral goes through them. A
    // refusal names the points left out as saturated first (`saturation`).
    let a = accel::estimate(points, options)
        .map_err(|e| saturation::named_first(e, "accel", points, options));
    let g = gyro::estimate_with_accel(points, options, a.as_ref().ok().map(|a| &a.direct))
        .map_err(|e| saturation::named_first(e, "gyro", points, options))?;
    Ok((g, a?))
}

/// Calibrate from point averages: the estimate from all data, and with several
/// repeats the estimate of each repeat and their spread.
pub fn calibrate_points(
    points: &[PointMean],
    options: &EstimateOptions,
) -> Result<Calibration, EstimateError> {
    let refs: Vec<&PointMean> = points.iter().collect();
    let (gyro, accel) = estimate_triads(&refs, options)?;
    let repeats = points.iter().map(|p| p.repeat).max().unwrap_or(1);
    let spread = if repeats >= 2 {
        repeats::spread(points, repeats, options)
    } else {
        None
    };
    let rate_residuals = residuals::rate_residuals(&refs, &gyro, options);
    let nonlinearity = nonlinearity::test_cubic(&refs, options);
    let cal = Calibration {
        rate_residuals,
        nonlinearity,
        gyro,
        accel,
        spread,
        points: points.len(),
        samples: points.iter().map(|p| p.samples).sum(),
        repeats,
        options: *options,
    };
    cal.check_finite()?;
    Ok(cal)
}

/// Calibrate from a record, reading it streaming (memory per point, not per row).
pub fn calibrate_record<R: BufRead>(
    reader: R,
    options: &EstimateOptions,
) -> Result<Calibration, EstimateError> {
    let mut rows = RecordReader::new(reader);
    let mut acc = Accumulator::new();
    while let Some(row) = rows.next_row()? {
        acc.add(&row)?;
    }
    calibrate_points(&acc.finish(), options)
}

/// Calibrate from an iterator of rows (e.g. rows produced in memory), streaming.
pub fn calibrate_rows<'a, I>(
    rows: I,
    options: &EstimateOptions,
) -> Result<Calibration, EstimateError>
where
    I: IntoIterator<Item = Row<'a>>,
{
    let mut acc = Accumulator::new();
    for row in rows {
        acc.add(&row)?;
    }
    calibrate_points(&acc.finish(), options)
}

impl Calibration {
    /// Both direct models.
    pub fn direct(&self) -> Imu<DirectModel> {
        Imu {
            gyro: self.gyro.direct,
            accel: self.accel.direct,
        }
    }

    /// Both traditional models.
    pub fn traditional(&self) -> Imu<TraditionalModel> {
        Imu {
            gyro: self.gyro.traditional,
            accel: self.accel.traditional,
        }
    }

    /// The coefficient file's content: both models, their 1σ, the unit's full scale
    /// used for the saturation checks (`[sensor]`; left out when a range is infinite,
    /// i.e. unknown) and a `[diagnostics]` table (residuals, rank, condition, repeat
    /// spread).
    pub fn coefficients(&self) -> Coefficients {
        Coefficients {
            direct: self.direct(),
            traditional: self.traditional(),
            sigma: Some(Imu {
                gyro: self.gyro.sigma,
                accel: self.accel.sigma,
            }),
            full_scale: Some(self.options.full_scale).filter(FullScale::is_finite),
            thermal: Imu::default(),
            g_sensitivity: self
                .gyro
                .g_sensitivity
                .as_ref()
                .filter(|g| g.applied)
                .map(|g| GSensitivity {
                    direct: g.direct,
                    traditional: g.traditional,
                    direct_sigma: Some(g.direct_sigma),
                    traditional_sigma: Some(g.traditional_sigma),
                }),
            extra: report::diagnostics_table(self),
        }
    }

    fn check_finite(&self) -> Result<(), EstimateError> {
        for (name, t) in [("gyro", &self.gyro), ("accel", &self.accel)] {
            let conditions = [t.direct_fit.condition, t.traditional_fit.condition];
            let mut all = t
                .direct
                .k
                .iter()
                .chain(t.direct.bias.iter())
                .chain(t.traditional.s.iter())
                .chain(t.traditional.c.iter())
                .chain(t.sigma.k.iter())
                .chain(t.sigma.bias.iter())
                .chain(t.sigma.s.iter())
                .chain(t.sigma.c.iter())
                .chain(t.direct_fit.residual_rms.iter())
                .chain(t.traditional_fit.residual_rms.iter())
                .chain(conditions.iter());
            if all.any(|v| !v.is_finite()) {
                return Err(EstimateError::NonFinite {
                    what: format!("{name} estimate"),
                });
            }
        }
        Ok(())
    }
}
