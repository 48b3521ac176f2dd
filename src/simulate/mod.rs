//! Simulation of the MIMU: its truth (error model) and the inputs it sees.

pub mod trajectory;
pub mod truth;
pub mod truth_file;
pub mod turntable;

pub use truth::{ImuTruth, TriadTruth};
