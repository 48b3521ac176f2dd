#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod atomic_file;
pub mod coeffs;
pub mod estimate;
pub mod host;
pub mod kernel;
pub mod model;
pub mod pipeline;
pub mod plot;
pub mod procedure;
pub mod record;
pub mod sensor;
pub mod simulate;
pub mod toml_file;
pub mod units;
pub mod verify;
pub mod wire;
