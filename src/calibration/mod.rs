//! Calibration, in the order of its data: the test points ([`procedure`]), the
//! recordings (turntable [`record`]s, continuous [`raw_log`]s and the test points
//! found in them, [`segment`]), the least-squares fits ([`estimate`]), and the checks
//! of the whole procedure on simulated units ([`simulate`], [`verify`]), the noise
//! analysis ([`noise`]), the coefficients for other tools ([`export`]) and the
//! calibration report as a page (`report_page`, the binary's).

pub mod estimate;
pub mod export;
pub mod noise;
pub mod procedure;
pub mod raw_log;
pub mod record;
pub mod report_page;
pub mod segment;
pub mod simulate;
pub mod verify;
