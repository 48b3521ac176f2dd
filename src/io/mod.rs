//! Sources and sinks at the edge of the pipeline: what comes in from outside (a live
//! sensor over UDP) and what goes out to files.

pub mod udp;
