//! What several targets assert (included with `#[path]`: not a target of its own).

// Each target uses only some of these.
#![allow(dead_code)]

use mimu::TomlError;
use std::fmt::Debug;

/// A refusal of a CSV reader names its line (`line N…`, N ≥ 1) or says the file is
/// empty.
pub fn assert_names_line(line: u64, message: &str) {
    assert!(
        line > 0 && message.starts_with(&format!("line {line}")) || message.contains("empty"),
        "a refusal names its line: {message}"
    );
}

/// A TOML file's reader: a refusal names its key or line; what it accepts, written
/// back (`write` gives `None` where writing refuses, as it may for kept foreign
/// tables), reads back equal.
pub fn toml_round_trip<T: PartialEq + Debug>(
    data: &[u8],
    parse: impl Fn(&str) -> Result<T, TomlError>,
    write: impl Fn(&T) -> Option<String>,
) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let value = match parse(text) {
        Ok(value) => value,
        Err(e) => {
            assert!(
                e.key().is_some() || e.line().is_some(),
                "a refusal names its key or line: {e}"
            );
            return;
        }
    };
    let Some(written) = write(&value) else {
        return;
    };
    let back =
        parse(&written).unwrap_or_else(|e| panic!("the written file is refused: {e}\n{written}"));
    assert_eq!(back, value, "{written}");
}
