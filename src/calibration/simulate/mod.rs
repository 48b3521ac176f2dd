//! Simulation of the MIMU: its truth (error model) and the inputs it sees.
//!
//! The unit's truth is [`ImuTruth`] (the two triads' [`TriadTruth`], with its
//! [`ThermalTruth`] and [`NonlinearTruth`] terms), read from and written to a truth
//! file by [`truth_file`]. One module per kind of input: the turntable procedure
//! ([`turntable`], or [`nonlinear`] with a cubic term), the procedure as one
//! continuous log ([`continuous`]), the climatic chamber ([`chamber`]), the warm-up
//! ([`warm_up`]), a still log's noise ([`noise`]), the hand-held sweeps ([`handheld`],
//! [`free_handheld`]).

pub mod chamber;
pub mod continuous;
#[doc(hidden)]
pub mod example_unit;
pub mod free_handheld;
pub mod handheld;
pub mod noise;
pub mod nonlinear;
pub mod truth_file;
pub mod turntable;
pub mod warm_up;

// The truth's parts, named at this module's root; reachable for the tests.
#[doc(hidden)]
pub mod thermal;
#[doc(hidden)]
pub mod trajectory;
#[doc(hidden)]
pub mod truth;

pub use example_unit::thermal_example;
pub use nonlinear::NonlinearTruth;
pub use thermal::{DirectFitError, TemperatureSensor, ThermalTruth};
pub use trajectory::ProjectileTrajectory;
pub use truth::{ImuTruth, TriadTruth};
