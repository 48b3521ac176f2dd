//! Support: the CSV field toolkit the readers share ([`csv_fields`]), the TOML and
//! JSON helpers, atomic files, the host's facts, the charts and the network-namespace
//! hosts of the two-host tests.

pub mod atomic_file;
pub mod csv_fields;
pub mod host;
pub mod json_float;
pub mod plot;
pub mod testbed;
pub mod toml_file;
