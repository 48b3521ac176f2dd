//! The coefficient file reader (docs/formats.md §2): never panics; a refusal names a
//! key or a line; a file it accepts, written back by `to_toml`, reads back equal.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use mimu::coeffs::Coefficients;

fuzz_target!(|data: &[u8]| {
    // Extra tables are kept as they are, so a non-finite number there is refused on
    // writing; everything else that was read can be written.
    common::toml_round_trip(data, Coefficients::parse, |c| c.to_toml().ok());
});
