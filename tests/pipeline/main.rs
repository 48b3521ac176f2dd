//! The integration tests that start `mimu` role processes (publish, compensate,
//! monitor, record, run, bench, bridge) or open an instance's shared memory. One test
//! binary, one module per former test file (`pipeline_chain::…`), so the crate (and,
//! with the feature, Zenoh) is linked once; the shared fixtures are in tests/common/.
//! The `bridge_*` modules need the `bridge` feature.
//!
//! The tests of this binary run on parallel threads, and two chains at once on a
//! loaded 2-core machine lose samples: every test that starts role processes holds
//! `pipeline_common::serial()`, one lock for the whole binary (re-entrant on the
//! test's thread). What may run beside a chain is only what never starts a role:
//! refusals that exit before any service is opened, and checks of files.

#[cfg(feature = "bridge")]
#[path = "../common/bridge_common.rs"]
mod bridge_common;
#[path = "../common/kernel_common.rs"]
mod kernel_common;
#[path = "../common/pipeline_common.rs"]
mod pipeline_common;

#[cfg(feature = "bridge")]
mod bridge_dead_publisher;
#[cfg(feature = "bridge")]
mod bridge_hosts;
#[cfg(feature = "bridge")]
mod bridge_loopback;
#[cfg(feature = "bridge")]
mod bridge_tls;
mod c_header;
mod cli_refusals;
mod client;
mod faults_files;
mod faults_liveness;
mod faults_room;
mod hostile_stream;
mod kernel_g_sensitivity;
mod pipeline_chain;
mod pipeline_cli;
mod pipeline_golden;
mod pipeline_liveness;
mod pipeline_ready;
mod pipeline_reload;
mod pipeline_restart;
mod pipeline_room;
mod pipeline_udp;
mod pipeline_verify;
mod record_mcap;
mod replay_log;
mod replay_mcap;
mod run_report;
mod security_second_user;
mod si_input;
mod testbed;
