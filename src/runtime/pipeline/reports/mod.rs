//! What the roles report: each role's summary and its typed faults, the run report
//! (docs/formats.md §4) and the latency histograms.

pub mod fault;
pub mod histograms;
pub mod report;
pub mod summary;
