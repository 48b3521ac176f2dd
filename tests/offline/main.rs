//! The integration tests that start no role process and open no shared memory: the
//! calibration, the coefficient files, the kernels against their f64 reference, the
//! exports, the readers and the refusal tables of the one-shot commands (`mimu
//! calibrate`, `simulate`, `verify`, `noise`, `export`). One test binary, one module
//! per former test file (`calib_log::…`), so the crate is linked once; the shared
//! fixtures are in tests/common/.
//!
//! These tests are pure computation or short `mimu` runs in their own temporary
//! directories (never `std::env::set_var` or `set_current_dir`), so any of them may
//! run beside any other. The tests that start role processes are in tests/pipeline/,
//! a binary of their own, so that the CPU-heavy tests here (the property and coverage
//! tests) never share the machine with a running chain.

#[path = "../common/calib_common.rs"]
mod calib_common;
#[path = "../common/free_common.rs"]
mod free_common;
#[path = "../common/kernel_common.rs"]
mod kernel_common;
#[path = "../common/pipeline_common.rs"]
mod pipeline_common;
#[path = "../common/sigma_common.rs"]
mod sigma_common;

mod api_map;
mod calib_conventions;
mod calib_counts;
mod calib_free_accel;
mod calib_free_cli;
mod calib_free_end_to_end;
mod calib_free_gyro;
mod calib_gsens;
mod calib_handheld;
mod calib_log;
mod calib_property;
mod calib_recovery;
mod calib_refusals;
mod calib_residuals;
mod calib_thermal;
mod calib_verify;
mod coeffs_g;
mod coeffs_id_spec;
mod coeffs_thermal;
mod export;
mod export_kalibr;
mod faults_nonfinite;
mod info_json;
mod kernel_range;
mod kernel_textbook;
mod kernel_thermal;
mod kernel_vs_reference;
mod module_layers;
mod module_map;
mod noise;
mod raw_log_fast;
mod refusal_causes;
mod report_page;
mod run_verdict;
mod simulate_thermal;
mod strict_readers;
