//! Where a role's coefficients come from: a coefficient file, or the seeded simulated
//! calibration of the default unit (so that a compensator and a monitor started by
//! hand without a file compute the same coefficients).

use crate::coeffs::{Coefficients, CoeffsError};
use crate::estimate::EstimateError;
use crate::procedure::Procedure;
use crate::simulate::ImuTruth;
use crate::verify::calibrate_simulated;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use thiserror::Error;

/// Seed of the simulated calibration that gives the default coefficients.
pub const DEFAULT_CALIBRATION_SEED: u64 = 1;

/// Where a role's coefficients come from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoeffsSource {
    /// A coefficient file (contracts §2).
    File(PathBuf),
    /// The paper's procedure simulated on the default unit with seed
    /// [`DEFAULT_CALIBRATION_SEED`], then calibrated.
    SimulatedDefault,
}

/// Why the coefficients could not be had.
#[derive(Debug, Error)]
pub enum CoeffsSourceError {
    /// The file could not be read (the message names it).
    #[error(transparent)]
    Read(CoeffsError),
    /// The file was refused.
    #[error("coefficients {path}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: CoeffsError,
    },
    /// The simulated calibration failed.
    #[error("simulated calibration of the default unit")]
    Simulated(#[source] EstimateError),
}

impl CoeffsSource {
    /// `Some(path)`: that file; `None`: the simulated default.
    pub fn from_path(path: Option<PathBuf>) -> Self {
        path.map_or(CoeffsSource::SimulatedDefault, CoeffsSource::File)
    }

    /// Read or compute the coefficients.
    pub fn load(&self) -> Result<Coefficients, CoeffsSourceError> {
        match self {
            CoeffsSource::File(path) => Coefficients::read(path).map_err(|source| match source {
                CoeffsError::Read { .. } => CoeffsSourceError::Read(source),
                _ => CoeffsSourceError::File {
                    path: path.clone(),
                    source,
                },
            }),
            CoeffsSource::SimulatedDefault => calibrate_simulated(
                &ImuTruth::default_unit(),
                &Procedure::paper(),
                DEFAULT_CALIBRATION_SEED,
            )
            .map(|cal| cal.coefficients())
            .map_err(CoeffsSourceError::Simulated),
        }
    }

    /// Where they came from, for reports.
    pub fn describe(&self) -> String {
        match self {
            CoeffsSource::File(path) => path.display().to_string(),
            CoeffsSource::SimulatedDefault => format!(
                "simulated calibration of the default unit (paper procedure, seed \
                 {DEFAULT_CALIBRATION_SEED})"
            ),
        }
    }
}
