//! f64 figures in the JSON summaries and reports that may be non-finite (an error
//! against the reference that overflowed, say). serde_json writes NaN and ±∞ as
//! `null`, which no reader can take back as a number; these helpers write them as the
//! strings `"nan"`, `"inf"` and `"-inf"` (docs/formats.md "Non-finite figures") and
//! read both JSON numbers and those strings.
//!
//! Use as `#[serde(with = "mimu::json_float")]` on an `f64` field, or
//! [`value`] where a report is built as a `serde_json::Value`.

use serde::de::{self, Visitor};
use serde::{Deserializer, Serializer};
use std::fmt;

/// The string a non-finite `x` is written as (`None` for a finite one).
pub fn non_finite_name(x: f64) -> Option<&'static str> {
    if x.is_nan() {
        Some("nan")
    } else if x == f64::INFINITY {
        Some("inf")
    } else if x == f64::NEG_INFINITY {
        Some("-inf")
    } else {
        None
    }
}

/// `x` as a JSON value: a number, or its string when it is not finite.
pub fn value(x: f64) -> serde_json::Value {
    match non_finite_name(x) {
        Some(name) => serde_json::Value::String(name.into()),
        None => serde_json::Value::from(x),
    }
}

/// Write `x` as a number, or as `"nan"`, `"inf"` or `"-inf"`.
pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    match non_finite_name(*x) {
        Some(name) => s.serialize_str(name),
        None => s.serialize_f64(*x),
    }
}

/// Read a number, or one of the strings `"nan"`, `"inf"`, `"-inf"`.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    d.deserialize_any(FigureVisitor)
}

struct FigureVisitor;

impl Visitor<'_> for FigureVisitor {
    type Value = f64;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number, or \"nan\", \"inf\" or \"-inf\"")
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            "nan" => Ok(f64::NAN),
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct Figure {
        #[serde(with = "super")]
        x: f64,
    }

    fn round_trip(x: f64) -> (String, f64) {
        let text = serde_json::to_string(&Figure { x }).unwrap();
        let back: Figure = serde_json::from_str(&text).unwrap();
        (text, back.x)
    }

    // Defect of issue 11: an infinite figure was written as `null` and never read back.
    #[test]
    fn non_finite_figures_are_written_as_strings_and_read_back() {
        assert_eq!(
            round_trip(f64::INFINITY),
            (r#"{"x":"inf"}"#.into(), f64::INFINITY)
        );
        assert_eq!(
            round_trip(f64::NEG_INFINITY),
            (r#"{"x":"-inf"}"#.into(), f64::NEG_INFINITY)
        );
        let (text, nan) = round_trip(f64::NAN);
        assert_eq!(text, r#"{"x":"nan"}"#);
        assert!(nan.is_nan());
        assert_eq!(round_trip(1.5e-7), (r#"{"x":1.5e-7}"#.into(), 1.5e-7));
    }

    #[test]
    fn integers_are_read_and_other_strings_and_null_are_refused() {
        let f: Figure = serde_json::from_str(r#"{"x":3}"#).unwrap();
        assert_eq!(f.x, 3.0);
        let e = serde_json::from_str::<Figure>(r#"{"x":"infinity"}"#).unwrap_err();
        assert!(e.to_string().contains(r#""nan", "inf" or "-inf""#), "{e}");
        assert!(serde_json::from_str::<Figure>(r#"{"x":null}"#).is_err());
    }

    #[test]
    fn values_of_reports_keep_numbers_as_numbers() {
        assert_eq!(super::value(2.0), serde_json::json!(2.0));
        assert_eq!(super::value(f64::NEG_INFINITY), serde_json::json!("-inf"));
    }
}
