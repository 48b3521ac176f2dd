//! The rate and batch `mimu run` streams at when not told otherwise.

use std::str::FromStr;
use thiserror::Error;

/// A named (rate, batch) of `mimu run`; `--rate-hz` and `--batch` override either.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scenario {
    /// 10⁶ samples/s in 1024-sample messages (one message every 1.024 ms): the kernel
    /// takes microseconds per message, a visible part of the latency, while the
    /// per-message IPC cost is spread over 1024 samples.
    #[default]
    Batched,
    /// 10⁴ samples/s, one sample a message: the IPC's latency floor, the kernel's tens
    /// of ns drowned in it.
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
