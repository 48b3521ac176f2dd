//! The roles: the publisher and what it streams, the compensator with its
//! coefficients and paired timing, the monitor, the recorder, the UDP ingest and
//! sender, and what they share (opening the instance, the start-up hand-over).

pub mod coeffs_source;
pub mod compensator;
pub mod monitor;
pub mod paired;
pub mod publisher;
pub mod ready;
pub mod recorder;
pub mod role;
pub mod source;
pub mod udp_ingest;
pub mod udp_send;
