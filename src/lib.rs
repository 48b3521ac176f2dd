#![doc = include_str!("../README.md")]
//!
//! ## Using the library
//!
//! What a Rust user gets: the two models ([`model`]) and their temperature terms
//! ([`thermal`]), the units of the calibration and of the wire ([`units`]), the
//! sensor's description ([`sensor`]), the coefficient file ([`coeffs`]; its errors, as
//! every TOML file's, are a [`TomlError`]), procedures ([`procedure`]), turntable
//! records ([`record`]), continuous raw logs ([`raw_log`]) and their test points
//! found ([`segment`]), the CSV field toolkit and errors their readers share
//! ([`csv_fields`]), the estimators ([`estimate`]), the simulator ([`simulate`]),
//! the verification ([`verify`]), the noise analysis ([`noise`]), the exports for
//! other tools ([`export`]), the command line's workflows as calls ([`workflow`]), the
//! batch kernels ([`kernel`]), the shared-memory payloads ([`wire`]), the pipeline's
//! roles, services and orchestration ([`pipeline`]), MCAP record and replay and the
//! UDP datagram ([`io`]), the clients a user's own processes use to feed the pipeline
//! or read it ([`client`]) and, with the cargo feature `bridge`, the streams across
//! hosts over Zenoh (`bridge`).
//!
//! Calibrate a turntable record (here simulated into memory) and read the direct
//! model `x = K N + b`:
//!
//! ```
//! use mimu::estimate::{calibrate_record, EstimateOptions};
//! use mimu::procedure::Procedure;
//! use mimu::simulate::turntable::{write_record, TurntableConfig};
//! use mimu::simulate::ImuTruth;
//!
//! let unit = ImuTruth::default_unit();
//! let table = TurntableConfig { latitude_deg: Some(45.0), sample_rate_hz: 100.0 };
//! let record = write_record(&unit, &Procedure::paper(), &table, 7, Vec::new(), &[])?;
//! let cal = calibrate_record(record.as_slice(), &EstimateOptions::default())?;
//! let coeffs = cal.coefficients();
//! // The x gyro's gain, against the simulated truth.
//! let truth = unit.direct()?;
//! assert!((coeffs.direct.gyro.k[(0, 0)] - truth.gyro.k[(0, 0)]).abs() < 1e-4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Compensate a batch of raw samples (structure of arrays, sensor units in; rad/s and
//! m/s² out, ROS REP 145):
//!
//! ```
//! use mimu::kernel::{Kernel, Method, TriadsIn, TriadsOut};
//! use mimu::simulate::ImuTruth;
//!
//! let coeffs = ImuTruth::default_unit().exact_coefficients()?;
//! let kernel = Kernel::<f32>::new(Method::Direct, &coeffs)?;
//! // Four samples of a unit at rest, z up: raw gyro ≈ its bias, raw accel ≈ +1 g on z.
//! let (gx, gy, gz) = ([0.5f32; 4], [-0.4f32; 4], [0.6f32; 4]);
//! let (ax, ay, az) = ([0.02f32; 4], [-0.015f32; 4], [1.037f32; 4]);
//! let mut w = [[0f32; 4]; 3];
//! let mut f = [[0f32; 4]; 3];
//! let [wx, wy, wz] = &mut w;
//! let [fx, fy, fz] = &mut f;
//! kernel.run(
//!     &TriadsIn { gyro: [&gx, &gy, &gz], accel: [&ax, &ay, &az], temp_c: &[] },
//!     &mut TriadsOut { gyro: [wx, wy, wz], accel: [fx, fy, fz] },
//! );
//! assert!(w.iter().flatten().all(|r| r.abs() < 0.01)); // rad/s: at rest
//! assert!((f[2][0] - 9.81).abs() < 0.1); // m/s²: the reaction to gravity, up
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Open an instance's corrected stream from another process (a navigation filter)
//! and read what has arrived; each batch carries its sequence numbers, sample times,
//! rates, forces and per-sample status:
//!
//! ```
//! use mimu::client::CorrectedSubscriber;
//!
//! let instance = format!("doc-{}", std::process::id());
//! let mut subscriber = CorrectedSubscriber::open(&instance)?;
//! while let Some(batch) = subscriber.receive()? {
//!     let [_wx, _wy, wz] = batch.gyro_rad_s();
//!     for i in 0..batch.len() {
//!         let (seq, t_ns) = (batch.first_seq() + i as u64, batch.sample_ns()[i]);
//!         let omega_z_rad_s = wz[i];
//!         let good = batch.status()[i] == 0;
//!         # let _ = (seq, t_ns, omega_z_rad_s, good);
//!     }
//! }
//! drop(subscriber); // the last one out removes the instance's files from /dev/shm
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

// The folders follow the data flow: the unit and its two models (shared by both
// halves), calibration (procedure → records and logs → estimates → verification),
// the run time (kernels → shared memory → roles → other hosts), and support. The
// groups are folders only: their modules are the crate's, named at its root.
mod calibration;
mod runtime;
mod support;
mod unit;

pub use calibration::{estimate, export, noise, procedure, raw_log, record, segment};
pub use calibration::{simulate, verify};
pub use runtime::{client, io, kernel, pipeline, wire};
pub use support::csv_fields;
pub use unit::{coeffs, model, sensor, thermal, units};
pub mod workflow;

#[cfg(feature = "bridge")]
pub use runtime::bridge;

pub use toml_file::TomlError;

// The TOML files' reader and writer: the library's own; its one error type is
// re-exported above (`CoeffsError`, `ProcedureError` and `TruthFileError` name it).
use support::toml_file;
// Non-finite figures in the JSON reports: the library's serde helpers.
use support::json_float;

// Support of the `mimu` binary (the calibration report page, atomic report files,
// `mimu info`'s machine facts, the charts) and the network-namespace hosts of the
// two-host tests and the bench: public so the binary and the tests can use them, not
// part of the API.
#[doc(hidden)]
pub use calibration::report_page;
#[doc(hidden)]
pub use support::{atomic_file, host, plot, testbed};
