//! The rate, batch and unit `mimu run` streams when not told otherwise.

use crate::coeffs::Coefficients;
use crate::model::ModelError;
use crate::pipeline::source::TemperatureRamp;
use crate::simulate::thermal::ThermalTruth;
use std::str::FromStr;
use thiserror::Error;

/// The default run's temperature: the default thermal unit warms from 25 to 35 °C and
/// cools back once per pass of the publisher's table (2¹⁸ samples, 0.26 s at
/// 10⁶ samples/s; the table loops), its sensor reading in steps of 1/128 °C. Every
/// method must then follow `K(T)`, `S(T)`: the direct kernel evaluates `K(T)`, the
/// per-sample inverse inverts `S(T)` for every sample, the cached inverse re-inverts
/// whenever the reading moves by more than its quantum.
pub const WARM_UP: TemperatureRamp = TemperatureRamp {
    start_c: 25.0,
    peak_c: 35.0,
    noise_sigma_c: 0.0,
    quantum_c: 1.0 / 128.0,
};

/// Temperature range of the default run's coefficients, °C (the ramp with margin).
pub const THERMAL_RANGE_C: [f64; 2] = [20.0, 40.0];

/// Degree of the default run's direct terms: the unit's own (its traditional terms are
/// of degree 2), so that every method evaluates polynomials of one degree and the
/// kernels compare like for like. (`K(T) = S(T)⁻¹` is not exactly a polynomial; the
/// fit's error against the unit is the model's, not a kernel's: the run checks each
/// method against the f64 evaluation of the same coefficients.)
pub const THERMAL_DEGREE: usize = 2;

/// The default run's coefficients: the exact models of the default thermal unit over
/// [`THERMAL_RANGE_C`] (traditional terms the unit's own, direct terms fitted).
pub fn thermal_coefficients() -> Result<Coefficients, ModelError> {
    ThermalTruth::default_unit().exact_coefficients(THERMAL_RANGE_C, THERMAL_DEGREE)
}

/// Where [`thermal_coefficients`] come from, for the report.
pub fn thermal_origin() -> String {
    format!(
        "the default thermal unit's exact coefficients (direct terms of degree \
         {THERMAL_DEGREE} fitted over {} … {} °C)",
        THERMAL_RANGE_C[0], THERMAL_RANGE_C[1]
    )
}

/// A named (rate, batch) of `mimu run`; `--rate-hz` and `--batch` override either.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scenario {
    /// 10⁶ samples/s in 1024-sample messages (one message every 1.024 ms) of the
    /// default thermal unit along [`WARM_UP`]: the kernel takes microseconds per
    /// message, a visible part of the latency, while the per-message IPC cost is
    /// spread over 1024 samples.
    #[default]
    Batched,
    /// 10⁴ samples/s, one sample a message, the default unit at a constant
    /// temperature: the IPC's latency floor, the kernel's tens of ns drowned in it.
    Classic,
}

impl Scenario {
    /// Every scenario, the default first.
    pub const ALL: [Scenario; 2] = [Scenario::Batched, Scenario::Classic];

    /// Samples per second, Hz.
    pub fn rate_hz(self) -> f64 {
        match self {
            Scenario::Batched => 1_000_000.0,
            Scenario::Classic => 10_000.0,
        }
    }

    /// Samples per message.
    pub fn batch(self) -> usize {
        match self {
            Scenario::Batched => 1024,
            Scenario::Classic => 1,
        }
    }

    /// Whether the scenario streams the thermal unit (temperature on the wire,
    /// temperature-dependent coefficients).
    pub fn thermal(self) -> bool {
        self == Scenario::Batched
    }

    /// Its name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Scenario::Batched => "batched",
            Scenario::Classic => "classic",
        }
    }
}

/// A scenario name that is not one.
#[derive(Debug, Error)]
#[error("unknown scenario {given:?}: expected batched or classic")]
pub struct ParseScenarioError {
    /// What was given.
    pub given: String,
}

impl FromStr for Scenario {
    type Err = ParseScenarioError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Scenario::ALL
            .into_iter()
            .find(|sc| sc.as_str() == s)
            .ok_or_else(|| ParseScenarioError { given: s.into() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_classic_is_the_old_default() {
        for sc in Scenario::ALL {
            assert_eq!(sc.as_str().parse::<Scenario>().unwrap(), sc);
        }
        assert_eq!(
            (Scenario::Classic.rate_hz(), Scenario::Classic.batch()),
            (10_000.0, 1)
        );
        assert!("fast".parse::<Scenario>().is_err());
    }
}
