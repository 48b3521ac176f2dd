//! The command line's workflows as library calls: each takes a plain configuration
//! (what the flags resolve to), does the work, writes its report to the caller's
//! sink as the work proceeds (the `mimu` binary passes stdout) and returns what it
//! found and wrote. The binary only parses, calls and prints the error.
//!
//! - [`calibrate_log`]: a continuous raw log's test points found or placed, calibrated
//!   (a free recording too: [`calibrate_log::LogPoints::Free`]);
//! - [`simulate`]: every simulated input the calibration takes, one mode each;
//! - [`calibrate`]: a turntable record calibrated, its report page written;
//! - [`verify`]: the paper's Table 3 of coefficients, simulated or recorded, and over
//!   temperature;
//! - the run's fault and trust totals across its chains, on
//!   [`crate::pipeline::run::RunOutcome`] (`faults`, `untrusted`, `interrupted`).

pub mod calibrate;
pub mod calibrate_log;
mod error;
mod free_log;
mod run_totals;
pub mod simulate;
mod simulate_other;
pub mod verify;

pub use error::{BoxError, Result, WorkflowError};

#[cfg(test)]
mod tests;
