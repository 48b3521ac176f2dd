//! `mimu bench`: what compensation costs, measured in one run side by side with the
//! baselines that mark the limits (contracts.md §5).
//!
//! * kernel cost per sample of each method next to a copy of the same bytes (memcpy),
//!   in cache (batch 1024) and far beyond the caches;
//! * end-to-end latency through the three processes next to the relay chain (the same
//!   processes with the middle one only copying);
//! * the highest sample rate the three processes sustain without loss.

pub mod inputs;
pub mod kernel_cost;
pub mod machine;
