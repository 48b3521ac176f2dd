//! The calibration and the noise figures in the formats downstream tools read: Kalibr's
//! `imu.yaml` ([`kalibr`], written by [`kalibr_yaml`] from the figures
//! [`kalibr_figures`] checks) and a plain JSON of every coefficient with σ ([`json`]).

pub mod json;
pub mod kalibr;
pub mod kalibr_figures;
pub mod kalibr_yaml;

pub use json::coefficients_json;
pub use kalibr::{KalibrError, KalibrImu, KalibrIntrinsics};
pub use kalibr_figures::{checked_figures, FigureProblem, FiguresError, KalibrFigure};
pub use kalibr_yaml::{KalibrExtras, KalibrStream};
