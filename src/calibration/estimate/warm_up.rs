//! The bias-only thermal estimate from a static warm-up log (ArduPilot-style): the
//! unit still in one known position while it warms, each triad's raw output fitted as
//! a polynomial in the die temperature, `N(T) = Σ_{j=0..=d} n_j ΔT^j`.
//!
//! Method: the log is cut into consecutive time bins ([`WarmUpOptions::bin_s`]). In
//! each bin a straight line in time is fitted to every raw channel and to the
//! temperature reading; the bin gives the channel's mean, its variance (the residual
//! scatter about the line / samples) and the die temperature `y + λ ẏ` — the reading
//! `y` corrected for the sensor's first-order lag `λ` ([`WarmUpOptions::sensor_lag_s`])
//! with its slope `ẏ`, exact for a first-order lag (`λ ẏ = T − y`). Without the
//! correction a ramp of `r` °C/s shifts the curve by `r λ` °C (on the default
//! 70 °C / 10 min ramp and a 2 s lag, 0.23 °C: ~6 mdeg/s of gyro bias). Then a
//! weighted least-squares polynomial through the bins; 1σ from the weights, scaled up
//! by √(χ²/dof) when the residual scatter is larger than the noise explains.
//!
//! What the terms are: the still unit's raw output is `S(T) x + c(T)` with `x` the
//! known input (Earth rate, gravity), so `n_j = c_j + S_j x`: the gyro terms are its
//! bias terms (`S_j x` is ~1e-6 °/s/°C); the accelerometer terms along gravity also
//! hold that axis' scale-factor drift (`S_j` times 1 g), across it the misalignment
//! drift — a bias-only model absorbs them at this position only.
//! [`TriadWarmUp::direct_terms`] turns them into the terms of a coefficient file's
//! `[gyro.thermal]` with zero `k` terms.

use super::poly_fit;
use crate::raw_log::{RawLogError, RawLogReader};
use crate::thermal::{TemperatureTerms, TermsSigma, MAX_DEGREE};
use nalgebra::{Matrix3, Vector3};
use std::io::BufRead;
use thiserror::Error;

/// How the warm-up is estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmUpOptions {
    /// Polynomial degree, 1 to [`MAX_DEGREE`].
    pub degree: usize,
    /// Reference temperature of the terms, °C.
    pub t_ref_c: f64,
    /// Length of a bin, s.
    pub bin_s: f64,
    /// First-order lag of the temperature reading behind the die, s (0: none).
    pub sensor_lag_s: f64,
}

impl Default for WarmUpOptions {
    /// Degree 2 at 25 °C, 10 s bins, the simulator's default 2 s sensor lag.
    fn default() -> Self {
        Self {
            degree: 2,
            t_ref_c: 25.0,
            bin_s: 10.0,
            sensor_lag_s: 2.0,
        }
    }
}

/// Errors of a warm-up estimate.
#[derive(Debug, Error)]
pub enum WarmUpError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] RawLogError),
    /// A sample has no temperature.
    #[error("line {line}: the log has no temp_c column; a warm-up estimate needs the temperature of every sample")]
    NoTemperature {
        /// The line.
        line: u64,
    },
    /// The polynomial's degree is outside 1 ..= [`MAX_DEGREE`].
    #[error("warm-up estimate: degree {degree} must be 1 to {MAX_DEGREE}")]
    Degree {
        /// The degree asked for.
        degree: usize,
    },
    /// A duration option (`bin_s`, `sensor_lag_s`) is negative, not finite, or a zero bin.
    #[error("warm-up estimate: {option} = {value} must be finite and positive")]
    NotPositive {
        /// The option's field name.
        option: &'static str,
        /// Its value, s.
        value: f64,
    },
    /// The reference temperature is not finite.
    #[error("warm-up estimate: t_ref_c must be finite")]
    ReferenceNotFinite {
        /// Its value, °C.
        t_ref_c: f64,
    },
    /// A channel's bins do not determine the polynomial (they are degenerate in
    /// temperature or not finite).
    #[error("warm-up estimate: the bins of {channel} cannot determine a degree-{degree} polynomial of temperature (their temperatures are too close together, or a value is not finite); use a lower degree or a log over a wider temperature range")]
    Singular {
        /// The raw column (`gx` … `az`).
        channel: &'static str,
        /// The degree asked for.
        degree: usize,
    },
    /// Too few bins (or too narrow a temperature span) for the degree.
    #[error("warm-up estimate: {bins} bins over {span_c:.2} °C cannot determine a degree-{degree} polynomial (needs at least {need} bins spread over the temperature; log longer, or shorter bins (bin_s), or a lower degree)")]
    TooFewBins {
        /// Bins found.
        bins: usize,
        /// Temperature span of the bins, °C.
        span_c: f64,
        /// The degree asked for.
        degree: usize,
        /// Bins needed.
        need: usize,
    },
}

/// One triad's polynomial of the raw output in temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct TriadWarmUp {
    /// `n_j`, j = 0 ..= degree, raw units per °C^j (`n_0`: the output at `t_ref_c`).
    pub raw_terms: Vec<Vector3<f64>>,
    /// 1σ of each `n_j`.
    pub raw_sigma: Vec<Vector3<f64>>,
    /// RMS of the bins' residuals about the polynomial, raw units.
    pub residual_rms: Vector3<f64>,
    /// χ² per degree of freedom of the weighted fit (≈ 1 when the polynomial and the
    /// noise explain the bins).
    pub chi2_per_dof: Vector3<f64>,
}

impl TriadWarmUp {
    /// The terms of the direct model's bias for a triad whose (constant) `k` is given:
    /// at a fixed input `x = K N(T) + b(T)`, so `b_j = −K n_j` (j ≥ 1), σ propagated
    /// (axes independent); the `k` terms are zero (the bias-only case). `t_range_c` is
    /// the warm-up's.
    pub fn direct_terms(
        &self,
        k: &Matrix3<f64>,
        t_ref_c: f64,
        t_range_c: [f64; 2],
    ) -> TemperatureTerms {
        let k2 = k.map(|x| x * x);
        let terms = &self.raw_terms[1..];
        TemperatureTerms {
            t_ref_c,
            matrix: vec![Matrix3::zeros(); terms.len()],
            vector: terms.iter().map(|n| -(k * n)).collect(),
            sigma: Some(TermsSigma {
                matrix: vec![Matrix3::zeros(); terms.len()],
                vector: self.raw_sigma[1..]
                    .iter()
                    .map(|s| (k2 * s.map(|x| x * x)).map(f64::sqrt))
                    .collect(),
            }),
            t_range_c: Some(t_range_c),
        }
    }
}

impl TriadWarmUp {
    /// The terms of the traditional model's bias: at a fixed input `N(T) = S x + c(T)`,
    /// so `c_j = n_j` (j ≥ 1) with their σ; the `s` terms are zero (the bias-only case).
    pub fn traditional_terms(&self, t_ref_c: f64, t_range_c: [f64; 2]) -> TemperatureTerms {
        let degree = self.raw_terms.len() - 1;
        TemperatureTerms {
            t_ref_c,
            matrix: vec![Matrix3::zeros(); degree],
            vector: self.raw_terms[1..].to_vec(),
            sigma: Some(TermsSigma {
                matrix: vec![Matrix3::zeros(); degree],
                vector: self.raw_sigma[1..].to_vec(),
            }),
            t_range_c: Some(t_range_c),
        }
    }
}

/// The warm-up estimate of both triads.
#[derive(Debug, Clone, PartialEq)]
pub struct WarmUpEstimate {
    /// Reference temperature, °C.
    pub t_ref_c: f64,
    /// Degree of the polynomials.
    pub degree: usize,
    /// Gyro (raw units of the gyro).
    pub gyro: TriadWarmUp,
    /// Accelerometer.
    pub accel: TriadWarmUp,
    /// Bins used.
    pub bins: usize,
    /// Samples read.
    pub samples: u64,
    /// Lowest and highest (lag-corrected) bin temperature, °C.
    pub t_range_c: [f64; 2],
}

/// Running sums of one bin: time (s, from the bin's first sample) against the
/// temperature reading and the six raw channels, each shifted by the bin's first
/// value so that the sums do not cancel.
#[derive(Debug, Clone)]
struct Bin {
    t0_ns: u64,
    shift: [f64; 7],
    n: f64,
    st: f64,
    stt: f64,
    sy: [f64; 7],
    syy: [f64; 7],
    sty: [f64; 7],
}

/// One finished bin: die temperature (°C) and per channel mean and variance of the
/// mean (the 6 raw channels).
struct BinMean {
    temp_c: f64,
    mean: [f64; 6],
    var: [f64; 6],
}

impl Bin {
    fn new(t0_ns: u64, values: &[f64; 7]) -> Self {
        Self {
            t0_ns,
            shift: *values,
            n: 0.0,
            st: 0.0,
            stt: 0.0,
            sy: [0.0; 7],
            syy: [0.0; 7],
            sty: [0.0; 7],
        }
    }

    fn add(&mut self, t_ns: u64, values: &[f64; 7]) {
        let t = (t_ns - self.t0_ns) as f64 * 1e-9;
        self.n += 1.0;
        self.st += t;
        self.stt += t * t;
        for (i, value) in values.iter().enumerate() {
            let y = value - self.shift[i];
            self.sy[i] += y;
            self.syy[i] += y * y;
            self.sty[i] += t * y;
        }
    }

    /// The bin's line fits; `None` with fewer than 3 samples or no spread in time.
    fn finish(&self, lag_s: f64) -> Option<BinMean> {
        let n = self.n;
        let stt = self.stt - self.st * self.st / n;
        if n < 3.0 || stt <= 0.0 {
            return None;
        }
        let line = |i: usize| {
            let mean = self.sy[i] / n;
            let sty = self.sty[i] - self.st * self.sy[i] / n;
            let syy = self.syy[i] - self.sy[i] * self.sy[i] / n;
            let slope = sty / stt;
            let resid = ((syy - slope * sty) / (n - 2.0)).max(0.0);
            (self.shift[i] + mean, slope, resid / n)
        };
        // Channel 0 is the temperature: its mean is at the bin's mean time, where the
        // die is the reading plus λ times its slope.
        let (y, slope, _) = line(0);
        let mut mean = [0.0; 6];
        let mut var = [0.0; 6];
        for c in 0..6 {
            (mean[c], _, var[c]) = line(c + 1);
        }
        Some(BinMean {
            temp_c: y + lag_s * slope,
            mean,
            var,
        })
    }
}

/// Estimate from a raw log with `temp_c` (docs/formats.md §6).
pub fn estimate_warm_up_log<R: BufRead>(
    mut log: RawLogReader<R>,
    options: &WarmUpOptions,
) -> Result<WarmUpEstimate, WarmUpError> {
    let mut err = None;
    let result = estimate_warm_up(
        std::iter::from_fn(|| match log.next_sample() {
            Ok(Some(s)) => match s.temp_c {
                Some(t) => Some((s.t_ns, t, s.gyro_raw, s.accel_raw)),
                None => {
                    err = Some(WarmUpError::NoTemperature { line: s.line });
                    None
                }
            },
            Ok(None) => None,
            Err(e) => {
                err = Some(e.into());
                None
            }
        }),
        options,
    );
    match err {
        Some(e) => Err(e),
        None => result,
    }
}

/// Estimate from samples `(t_ns, temp_c, gyro raw, accel raw)` in time order.
pub fn estimate_warm_up(
    samples: impl Iterator<Item = (u64, f64, [f64; 3], [f64; 3])>,
    options: &WarmUpOptions,
) -> Result<WarmUpEstimate, WarmUpError> {
    let o = options;
    if !(1..=MAX_DEGREE).contains(&o.degree) {
        return Err(WarmUpError::Degree { degree: o.degree });
    }
    for (name, v) in [("bin_s", o.bin_s), ("sensor_lag_s", o.sensor_lag_s)] {
        if !(v.is_finite() && v >= 0.0) || (name == "bin_s" && v == 0.0) {
            return Err(WarmUpError::NotPositive {
                option: name,
                value: v,
            });
        }
    }
    if !o.t_ref_c.is_finite() {
        return Err(WarmUpError::ReferenceNotFinite { t_ref_c: o.t_ref_c });
    }
    let bin_ns = (o.bin_s * 1e9) as u64;
    let mut bins = Vec::new();
    let mut current: Option<Bin> = None;
    let mut count = 0u64;
    for (t_ns, temp, g, a) in samples {
        count += 1;
        let v = [temp, g[0], g[1], g[2], a[0], a[1], a[2]];
        let bin = match &mut current {
            Some(b) if t_ns.saturating_sub(b.t0_ns) < bin_ns => b,
            _ => {
                if let Some(done) = current.take().and_then(|b| b.finish(o.sensor_lag_s)) {
                    bins.push(done);
                }
                current.insert(Bin::new(t_ns, &v))
            }
        };
        bin.add(t_ns, &v);
    }
    if let Some(done) = current.and_then(|b| b.finish(o.sensor_lag_s)) {
        bins.push(done);
    }
    let lo = bins.iter().map(|b| b.temp_c).fold(f64::INFINITY, f64::min);
    let hi = bins
        .iter()
        .map(|b| b.temp_c)
        .fold(f64::NEG_INFINITY, f64::max);
    let need = 2 * (o.degree + 1);
    let span_c = if bins.is_empty() { 0.0 } else { hi - lo };
    if bins.len() < need || span_c < 1.0 {
        return Err(WarmUpError::TooFewBins {
            bins: bins.len(),
            span_c,
            degree: o.degree,
            need,
        });
    }
    const CHANNELS: [&str; 6] = ["gx", "gy", "gz", "ax", "ay", "az"];
    let fits = CHANNELS
        .iter()
        .enumerate()
        .map(|(c, name)| {
            fit_channel(&bins, c, o).ok_or(WarmUpError::Singular {
                channel: name,
                degree: o.degree,
            })
        })
        .collect::<Result<Vec<ChannelFit>, _>>()?;
    let triad = |first: usize| {
        let f = &fits[first..first + 3];
        TriadWarmUp {
            raw_terms: (0..=o.degree)
                .map(|j| Vector3::from_fn(|i, _| f[i].terms[j]))
                .collect(),
            raw_sigma: (0..=o.degree)
                .map(|j| Vector3::from_fn(|i, _| f[i].sigma[j]))
                .collect(),
            residual_rms: Vector3::from_fn(|i, _| f[i].residual_rms),
            chi2_per_dof: Vector3::from_fn(|i, _| f[i].chi2_per_dof),
        }
    };
    Ok(WarmUpEstimate {
        t_ref_c: o.t_ref_c,
        degree: o.degree,
        gyro: triad(0),
        accel: triad(3),
        bins: bins.len(),
        samples: count,
        t_range_c: [lo, hi],
    })
}

struct ChannelFit {
    terms: Vec<f64>,
    sigma: Vec<f64>,
    residual_rms: f64,
    chi2_per_dof: f64,
}

/// Weighted least squares of channel `c` of the bins ([`poly_fit::fit`], each bin
/// weighted by the σ of its mean), σ of the terms scaled up by √(χ²/dof) when the bins
/// scatter more than their σ say. `None` when the bins cannot determine the
/// polynomial (the caller names the channel).
fn fit_channel(bins: &[BinMean], c: usize, o: &WarmUpOptions) -> Option<ChannelFit> {
    let dt: Vec<f64> = bins.iter().map(|b| b.temp_c - o.t_ref_c).collect();
    let y: Vec<f64> = bins.iter().map(|b| b.mean[c]).collect();
    let sigma: Vec<f64> = bins.iter().map(|b| b.var[c].sqrt()).collect();
    let fit = poly_fit::fit(&dt, &y, &sigma, o.degree)?;
    let dof = (bins.len() - (o.degree + 1)) as f64;
    let chi2 = fit.chi2 / dof;
    let scale = chi2.max(1.0);
    let rms = dt
        .iter()
        .zip(&y)
        .map(|(&d, &v)| (v - fit.value(d)).powi(2))
        .sum::<f64>()
        / bins.len() as f64;
    Some(ChannelFit {
        sigma: (0..=o.degree)
            .map(|j| (fit.cov[(j, j)] * scale).sqrt())
            .collect(),
        terms: fit.coef,
        residual_rms: rms.sqrt(),
        chi2_per_dof: chi2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The refusal of `options`, before any sample is read.
    fn refused(options: WarmUpOptions) -> WarmUpError {
        estimate_warm_up(std::iter::empty(), &options).unwrap_err()
    }

    #[test]
    fn options_out_of_range_are_refused_naming_the_option_and_its_value() {
        let o = WarmUpOptions::default;
        let e = refused(WarmUpOptions {
            degree: MAX_DEGREE + 1,
            ..o()
        });
        assert!(matches!(e, WarmUpError::Degree { degree } if degree == MAX_DEGREE + 1));
        let e = refused(WarmUpOptions { bin_s: 0.0, ..o() });
        assert!(
            matches!(e, WarmUpError::NotPositive { option: "bin_s", value } if value == 0.0),
            "{e}"
        );
        assert_eq!(
            e.to_string(),
            "warm-up estimate: bin_s = 0 must be finite and positive"
        );
        let e = refused(WarmUpOptions {
            sensor_lag_s: f64::NAN,
            ..o()
        });
        assert!(
            matches!(
                e,
                WarmUpError::NotPositive {
                    option: "sensor_lag_s",
                    ..
                }
            ),
            "{e}"
        );
        let e = refused(WarmUpOptions {
            t_ref_c: f64::INFINITY,
            ..o()
        });
        assert!(matches!(e, WarmUpError::ReferenceNotFinite { .. }), "{e}");
    }
}
