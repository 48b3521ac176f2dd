//! Simulation of the MIMU: its truth (error model) and the inputs it sees.

pub mod chamber;
pub mod continuous;
pub mod example_unit;
pub mod free_handheld;
pub mod handheld;
pub mod noise;
pub mod nonlinear;
pub mod thermal;
pub mod trajectory;
pub mod truth;
pub mod truth_file;
pub mod turntable;
pub mod warm_up;

pub use example_unit::thermal_example;
pub use thermal::{TemperatureSensor, ThermalTruth};
pub use truth::{ImuTruth, TriadTruth};
