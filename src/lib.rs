#![doc = include_str!("../README.md")]
//!
//! ## Using the library
//!
//! What a Rust user gets: the two models ([`model`]), the sensor's description
//! ([`sensor`]), the coefficient file ([`coeffs`]), turntable records ([`record`]) and
//! procedures ([`procedure`]), the estimators ([`estimate`]), the simulator
//! ([`simulate`]) and the verification ([`verify`]), the batch kernels ([`kernel`]),
//! the shared-memory payloads ([`wire`]), the pipeline's roles, services and
//! orchestration ([`pipeline`]), and the clients a user's own processes use to feed
//! the pipeline or read it ([`client`]).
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
//! use mimu::pipeline::service::{close_instance_if_last, Services};
//!
//! let instance = format!("doc-{}", std::process::id());
//! let services = Services::open(&instance, "navigator")?;
//! let subscriber = services.corrected_subscriber()?;
//! while let Some(batch) = subscriber.receive()? {
//!     let b = batch.payload();
//!     for i in 0..b.header.count as usize {
//!         let (seq, t_ns) = (b.header.first_seq + i as u64, b.sample_ns[i]);
//!         let omega_z_rad_s = b.gyro_rad_s[2][i];
//!         let good = b.status[i] == 0;
//!         # let _ = (seq, t_ns, omega_z_rad_s, good);
//!     }
//! }
//! drop(subscriber);
//! drop(services);
//! close_instance_if_last(&instance); // nothing of the instance stays in /dev/shm
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

#[cfg(feature = "bridge")]
pub mod bridge;
pub mod client;
pub mod coeffs;
pub mod csv_fields;
pub mod estimate;
pub mod export;
pub mod io;
pub mod kernel;
pub mod model;
pub mod noise;
pub mod pipeline;
pub mod procedure;
pub mod raw_log;
pub mod record;
pub mod report_page;
pub mod segment;
pub mod sensor;
pub mod simulate;
pub mod thermal;
pub mod toml_file;
pub mod units;
pub mod verify;
pub mod wire;
/// The command line's workflows (calibrate, calibrate a log, simulate, verify) as calls.
pub mod workflow;

// Support of the `mimu` binary (atomic report files, `mimu info`'s machine facts, the
// benchmark's charts): public so the binary can use them, not part of the API.
#[doc(hidden)]
pub mod atomic_file;
#[doc(hidden)]
pub mod host;
#[doc(hidden)]
pub mod plot;
// Non-finite figures in the JSON reports: shared by the library's reports and the
// binary's, not part of the API.
#[doc(hidden)]
pub mod json_float;
// Network-namespace hosts for the two-host tests and the bench: a test harness.
#[doc(hidden)]
pub mod testbed;
