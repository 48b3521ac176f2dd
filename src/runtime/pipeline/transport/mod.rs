//! Between the roles: iceoryx2 services and ports and their root, locked memory,
//! per-subscriber delivery, waiting, pacing, time and pinning, stop requests, and the
//! sequence accounting every receiver shares.

pub mod clock;
pub mod delivery;
pub mod ipc_root;
pub mod memory;
pub mod pacing;
pub mod service;
pub mod signals;
pub mod stream_check;
pub mod wait;
