//! The monitor's correctness check: each corrected sample against an f64
//! recomputation of its raw twin, with an error bound proportional to the magnitude
//! of the sums the kernel computes.

use super::inverse_cache::InverseAtTemperature;
use crate::coeffs::Coefficients;
use crate::kernel::reference::compensate_f64;
use crate::kernel::status::{NON_FINITE_ACCEL, NON_FINITE_GYRO};
use crate::kernel::{valid_temperature_range_c, Method, DEFAULT_TEMP_QUANTUM_C};
use crate::pipeline::coeffs_source::CoeffsSource;
use crate::pipeline::summary::MaxAbsError;
use crate::units::{RAD_PER_DEG, STANDARD_GRAVITY_M_S2};
use crate::wire::{CorrectedBatch, RawBatch, FLAG_TEMPERATURE};

/// Wire-unit direct coefficients, for the error bound of each output.
struct Scale {
    gyro: [[f64; 3]; 3],
    accel: [[f64; 3]; 3],
    gyro_b: [f64; 3],
    accel_b: [f64; 3],
    /// |G| in wire units (rad/s per m/s²), zero without g-sensitivity.
    g: [[f64; 3]; 3],
}

impl Scale {
    fn new(coeffs: &Coefficients) -> Self {
        let m = |k: &nalgebra::Matrix3<f64>, s: f64| {
            std::array::from_fn(|r| std::array::from_fn(|c| (k[(r, c)] * s).abs()))
        };
        let b = |v: &nalgebra::Vector3<f64>, s: f64| std::array::from_fn(|r| (v[r] * s).abs());
        Self {
            gyro: m(&coeffs.direct.gyro.k, RAD_PER_DEG),
            accel: m(&coeffs.direct.accel.k, STANDARD_GRAVITY_M_S2),
            gyro_b: b(&coeffs.direct.gyro.bias, RAD_PER_DEG),
            accel_b: b(&coeffs.direct.accel.bias, STANDARD_GRAVITY_M_S2),
            g: coeffs.g_sensitivity.as_ref().map_or([[0.0; 3]; 3], |g| {
                m(&g.direct, RAD_PER_DEG / STANDARD_GRAVITY_M_S2)
            }),
        }
    }
}

/// Magnitude of the sum a kernel computes for one output: `Σ |K_ij N_j| + |b_i|`
/// (relay: `|N_i|`). f32 rounding errors are proportional to it.
fn magnitude(method: Method, k: &[[f64; 3]; 3], b: &[f64; 3], n: &[f64; 3], i: usize) -> f64 {
    if method == Method::Relay {
        return n[i].abs();
    }
    k[i][0] * n[0].abs() + k[i][1] * n[1].abs() + k[i][2] * n[2].abs() + b[i]
}

/// Errors larger than this many f32 ε of the computation's magnitude are mismatches.
pub const MISMATCH_EPS: f64 = 32.0;

pub(crate) struct Checker {
    coeffs: Coefficients,
    /// `coeffs.id()`: batches with another id were made with other coefficients.
    id: u64,
    /// An id the coefficient source was re-read for and did not give (not retried).
    unknown: u64,
    scale: Scale,
    pub max: MaxAbsError,
    pub max_eps: f64,
    pub verified: u64,
    pub mismatched: u64,
    inverse_cache: InverseAtTemperature,
}

impl Checker {
    pub fn new(coeffs: &Coefficients) -> Self {
        Self {
            coeffs: coeffs.clone(),
            id: coeffs.id(),
            unknown: 0,
            scale: Scale::new(coeffs),
            max: MaxAbsError::default(),
            max_eps: 0.0,
            verified: 0,
            mismatched: 0,
            inverse_cache: InverseAtTemperature::default(),
        }
    }

    /// Whether a batch made with coefficients `id` can be checked: they are ours, or
    /// the source (re-read once per new id: the compensator may have reloaded the same
    /// file) now gives them.
    pub fn follows(&mut self, id: u64, source: &CoeffsSource) -> bool {
        if id == self.id {
            return true;
        }
        if id != self.unknown {
            self.unknown = id;
            self.reload(source);
        }
        id == self.id
    }

    /// Read the coefficient source again (SIGHUP, or a batch with an unknown id); a
    /// source that cannot be read keeps the current coefficients.
    pub fn reload(&mut self, source: &CoeffsSource) {
        match source.load() {
            Ok(c) => {
                self.scale = Scale::new(&c);
                self.id = c.id();
                self.coeffs = c;
                self.inverse_cache = InverseAtTemperature::default();
            }
            Err(e) => tracing::warn!(
                "monitor: cannot re-read its coefficients: {}",
                crate::pipeline::role::error_text(&e)
            ),
        }
    }

    /// Id of the coefficients the check uses.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Check the first `n` samples of a corrected batch against the exact f64 model at
    /// each raw sample's temperature (the reference temperature when the raw batch has
    /// none, as the kernel does). `inverse-cached` with temperature-dependent
    /// coefficients may use an inverse of any temperature within
    /// [`DEFAULT_TEMP_QUANTUM_C`] of the sample's: the model's change over that
    /// quantum is allowed on top of the f32 bound (its error is still reported in
    /// `max`, the price of caching). A temperature outside the coefficients' valid
    /// range is checked at the edge the kernel clamped it to (the sample carries
    /// `TEMPERATURE_OUT_OF_RANGE`); a sample flagged non-finite is not checked.
    pub fn check(&mut self, method: Method, raw: &RawBatch, out: &CorrectedBatch, n: usize) {
        let eps = f32::EPSILON as f64;
        let with_temp = raw.header.flags & FLAG_TEMPERATURE != 0;
        // Clamped here, not only inside `compensate_f64`, so that the cached inverse's
        // allowance below is taken around the temperature the kernel used.
        let [lo, hi] = valid_temperature_range_c(method, &self.coeffs)
            .unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
        // (`f64::max` would turn NaN into `lo`: a NaN stays NaN.)
        let clamp = |t: f64| if t.is_finite() { t.max(lo).min(hi) } else { t };
        // Only the traditional terms make the cached inverse depend on temperature.
        let th = &self.coeffs.thermal;
        let cached_thermal = method == Method::InverseCached
            && (th.gyro.traditional.is_some() || th.accel.traditional.is_some());
        for i in 0..n {
            if out.status[i] & (NON_FINITE_GYRO | NON_FINITE_ACCEL) != 0 {
                continue;
            }
            let g: [f64; 3] = std::array::from_fn(|k| raw.gyro_raw[k][i] as f64);
            let a: [f64; 3] = std::array::from_fn(|k| raw.accel_raw[k][i] as f64);
            let temp_c = with_temp.then(|| clamp(raw.temp_c[i] as f64));
            let ((rg, ra), (allow_g, allow_a)) = match (cached_thermal, temp_c) {
                (true, Some(t)) => self.cached_reference(g, a, t, clamp),
                _ => (
                    compensate_f64(method, &self.coeffs, g, a, temp_c),
                    ([0.0; 3], [0.0; 3]),
                ),
            };
            let mut bad = false;
            let ma: [f64; 3] = std::array::from_fn(|k| {
                magnitude(method, &self.scale.accel, &self.scale.accel_b, &a, k)
            });
            for k in 0..3 {
                let eg = (out.gyro_rad_s[k][i] as f64 - rg[k]).abs();
                let ea = (out.accel_m_s2[k][i] as f64 - ra[k]).abs();
                // With g-sensitivity the gyro's sums include `G f`: |G| times the
                // magnitude of the force's own sums.
                let g_term = match method {
                    Method::Relay => 0.0,
                    _ => (0..3).map(|j| self.scale.g[k][j] * ma[j]).sum::<f64>(),
                };
                let mg = magnitude(method, &self.scale.gyro, &self.scale.gyro_b, &g, k) + g_term;
                let ma = ma[k];
                // What caching explains (the model is near-linear over a quantum).
                let (xg, xa) = (1.01 * allow_g[k], 1.01 * allow_a[k]);
                let rel_g = (eg - xg) / (eps * mg.max(f32::MIN_POSITIVE as f64));
                let rel_a = (ea - xa) / (eps * ma.max(f32::MIN_POSITIVE as f64));
                self.max.gyro_rad_s = self.max.gyro_rad_s.max(eg);
                self.max.accel_m_s2 = self.max.accel_m_s2.max(ea);
                self.max_eps = self.max_eps.max(rel_g).max(rel_a);
                // NaN compares false: a NaN output is a mismatch too.
                bad |= !(rel_g <= MISMATCH_EPS && rel_a <= MISMATCH_EPS);
            }
            self.verified += 1;
            self.mismatched += bad as u64;
        }
    }
}

impl Checker {
    /// The cached inverse's reference at reading `t` (°C, clamped) and the allowance
    /// of caching: the model's largest change within ± one quantum (each neighbour
    /// clamped to the valid range too).
    fn cached_reference(
        &mut self,
        g: [f64; 3],
        a: [f64; 3],
        t: f64,
        clamp: impl Fn(f64) -> f64,
    ) -> (Triads, Triads) {
        let (rg, ra) = self.inverse_cache.compensate(&self.coeffs, g, a, t);
        let (mut allow_g, mut allow_a) = ([0.0; 3], [0.0; 3]);
        for dt in [DEFAULT_TEMP_QUANTUM_C, -DEFAULT_TEMP_QUANTUM_C] {
            let (qg, qa) = self
                .inverse_cache
                .compensate(&self.coeffs, g, a, clamp(t + dt));
            for k in 0..3 {
                allow_g[k] = f64::max(allow_g[k], (qg[k] - rg[k]).abs());
                allow_a[k] = f64::max(allow_a[k], (qa[k] - ra[k]).abs());
            }
        }
        ((rg, ra), (allow_g, allow_a))
    }
}

/// (gyro rad/s, accel m/s²) of one sample.
type Triads = ([f64; 3], [f64; 3]);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::status::{RawLimits, TEMPERATURE_OUT_OF_RANGE};
    use crate::kernel::{Kernel, TriadsIn, TriadsOut};
    use crate::simulate::thermal_example;
    use crate::wire::{CorrectedHeader, RawHeader, BATCH_CAPACITY};

    /// A raw batch of `n` samples at 30 °C, with the given hostile temperatures.
    fn raw_batch(n: usize, hostile: &[(usize, f32)]) -> Box<RawBatch> {
        let mut b = Box::new(RawBatch {
            header: RawHeader {
                count: n as u32,
                flags: FLAG_TEMPERATURE,
                ..Default::default()
            },
            sample_ns: [0; BATCH_CAPACITY],
            gyro_raw: [[0.0; BATCH_CAPACITY]; 3],
            accel_raw: [[0.0; BATCH_CAPACITY]; 3],
            temp_c: [30.0; BATCH_CAPACITY],
        });
        for i in 0..n {
            let s = (0.37 * i as f32).sin();
            for k in 0..3 {
                b.gyro_raw[k][i] = [150.0, -100.0, 1500.0][k] * s;
                b.accel_raw[k][i] = [0.3, -0.2, 1.0][k] * (1.0 + s);
            }
        }
        for &(i, t) in hostile {
            b.temp_c[i] = t;
        }
        b
    }

    /// What the compensator does with a raw batch: the kernel, then the status bits.
    fn compensate(method: Method, coeffs: &Coefficients, raw: &RawBatch) -> Box<CorrectedBatch> {
        let n = raw.header.count as usize;
        let mut out = Box::new(CorrectedBatch {
            header: CorrectedHeader::default(),
            sample_ns: [0; BATCH_CAPACITY],
            gyro_rad_s: [[0.0; BATCH_CAPACITY]; 3],
            accel_m_s2: [[0.0; BATCH_CAPACITY]; 3],
            status: [0; BATCH_CAPACITY],
        });
        let input = TriadsIn {
            gyro: raw.gyro_raw.each_ref().map(|c| &c[..n]),
            accel: raw.accel_raw.each_ref().map(|c| &c[..n]),
            temp_c: &raw.temp_c[..n],
        };
        let CorrectedBatch {
            gyro_rad_s: [g0, g1, g2],
            accel_m_s2: [a0, a1, a2],
            status,
            ..
        } = &mut *out;
        let mut output = TriadsOut {
            gyro: [&mut g0[..n], &mut g1[..n], &mut g2[..n]],
            accel: [&mut a0[..n], &mut a1[..n], &mut a2[..n]],
        };
        let k = Kernel::<f32>::new(method, coeffs).unwrap();
        k.run(&input, &mut output);
        k.flag(&RawLimits::default_unit(), &input, &output, status);
        out
    }

    /// Defect: the reference ran at the sample's own temperature, so a sample the
    /// kernel compensated at the range's edge (1e6 °C, or 80 °C against 0 … 70 + 5)
    /// counted as a mismatch, and a NaN output from 1e30 °C as one too.
    #[test]
    fn a_clamped_sample_is_checked_at_its_edge_and_matches() {
        let coeffs = thermal_example().unwrap();
        let hostile = [
            (3, 1e30),
            (40, -1e30),
            (41, 3.4e38),
            (500, 1e6),
            (900, 80.0),
        ];
        let raw = raw_batch(1000, &hostile);
        for method in Method::ALL_COMPENSATING {
            let out = compensate(method, &coeffs, &raw);
            for &(i, _) in &hostile {
                assert_eq!(out.status[i], TEMPERATURE_OUT_OF_RANGE, "{method} {i}");
            }
            let mut checker = Checker::new(&coeffs);
            checker.check(method, &raw, &out, 1000);
            assert_eq!(checker.verified, 1000, "{method}");
            assert_eq!(checker.mismatched, 0, "{method}: {}", checker.max_eps);
            // A kernel that ignored the clamp is still caught: sample 900 at 80 °C.
            let mut wrong = out.clone();
            let exact = compensate_f64(
                method,
                &Coefficients {
                    thermal: Default::default(),
                    ..coeffs.clone()
                },
                std::array::from_fn(|k| raw.gyro_raw[k][900] as f64),
                std::array::from_fn(|k| raw.accel_raw[k][900] as f64),
                None,
            );
            wrong.gyro_rad_s[0][900] = exact.0[0] as f32;
            let mut checker = Checker::new(&coeffs);
            checker.check(method, &raw, &wrong, 1000);
            assert_eq!(checker.mismatched, 1, "{method}");
        }
    }
}
