//! The unit and its two models, what calibration and the run time share: the direct
//! model `x = K N + b` and the traditional `N = S x + c` ([`model`]), their
//! temperature terms ([`thermal`]), the sensor's ranges ([`sensor`]), the units on
//! both sides ([`units`]) and the coefficient file that hands the estimate over to
//! the run time ([`coeffs`]).

pub mod coeffs;
pub mod model;
pub mod sensor;
pub mod thermal;
pub mod units;
