//! The calibration and the noise figures in the formats downstream tools read: Kalibr's
//! `imu.yaml` ([`KalibrImu`], written with [`KalibrStream`] from the figures
//! [`checked_figures`] checks) and a plain JSON of every coefficient with σ
//! ([`coefficients_json`]).

// The formats' writers and checks, named at this module's root (`kalibr` stays
// reachable for the binary's `yaml_float`).
mod json;
#[doc(hidden)]
pub mod kalibr;
mod kalibr_figures;
mod kalibr_yaml;

pub use json::coefficients_json;
pub use kalibr::{KalibrError, KalibrImu, KalibrIntrinsics};
pub use kalibr_figures::{checked_figures, FigureProblem, FiguresError, KalibrFigure};
pub use kalibr_yaml::{KalibrExtras, KalibrStream};
