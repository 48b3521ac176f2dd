//! The procedure file reader: never panics; a refusal names a key or a line; a
//! procedure it accepts, written back by `to_toml`, reads back equal.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use mimu::procedure::Procedure;

fuzz_target!(|data: &[u8]| {
    common::toml_round_trip(data, Procedure::parse, |p| Some(p.to_toml()));
});
