//! The CSV field toolkit under the crate's three CSV readers — the turntable record
//! ([`crate::record`]), the raw log ([`crate::raw_log`]) and the segments file
//! ([`crate::segment::segments_file`]): reading a line without its break, splitting
//! it at its commas, the blanks around a field, numbers and sample times parsed as std
//! parses them (`number`), the field errors the three share ([`FieldError`]),
//! each naming its line and, where one field is at fault, its 1-based column and name,
//! and the file-level errors of a reader with a header ([`TextError`]).
//!
//! What a line means (header, comments, which columns) is each reader's own; this
//! module knows only fields.

pub(crate) mod number;
mod text;

pub use text::{Expected, TextError};

use std::io::{self, BufRead};
use thiserror::Error;

/// A field-level error of a CSV line: the line (1-based) and, for one field, its
/// 1-based column and name, and the field's text as written (blanks included). The
/// readers' errors wrap it; a record's or a raw log's shows it as it is displayed
/// here, a segments file's as `segments file line …` with the column's name after
/// the column.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FieldError {
    /// The line is not UTF-8 text.
    #[error("line {line}: not UTF-8 text")]
    NotUtf8 {
        /// The line.
        line: u64,
    },
    /// A data line does not have as many fields as the header.
    #[error("line {line}: expected {expected} fields, found {found}")]
    FieldCount {
        /// The line.
        line: u64,
        /// The header's column count.
        expected: usize,
        /// Fields found.
        found: usize,
    },
    /// A numeric field does not parse.
    #[error("line {line}, column {column} ({name}): `{}` is not a number", text.escape_debug())]
    Number {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// Column name.
        name: &'static str,
        /// The field's text.
        text: String,
    },
    /// A numeric field is NaN or infinite (and the reader does not keep those).
    #[error("line {line}, column {column} ({name}): `{text}` is not finite")]
    NonFinite {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// Column name.
        name: &'static str,
        /// The field's text.
        text: String,
    },
    /// A time field (`t_ns`, `start_ns`, `end_ns`) is not a non-negative integer.
    #[error("line {line}, column {column} ({name}): `{}` is not a time in ns (a non-negative integer)", text.escape_debug())]
    Time {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// Column name.
        name: &'static str,
        /// The field's text.
        text: String,
    },
}

impl FieldError {
    /// The line at fault.
    pub fn line(&self) -> u64 {
        match self {
            FieldError::NotUtf8 { line }
            | FieldError::FieldCount { line, .. }
            | FieldError::Number { line, .. }
            | FieldError::NonFinite { line, .. }
            | FieldError::Time { line, .. } => *line,
        }
    }

    /// The 1-based column at fault, if the error is about one field.
    pub fn column(&self) -> Option<usize> {
        self.field().map(|(column, _, _)| column)
    }

    /// The column's name, if the error is about one field.
    pub fn name(&self) -> Option<&'static str> {
        self.field().map(|(_, name, _)| name)
    }

    /// The field at fault: its column, name and text.
    fn field(&self) -> Option<(usize, &'static str, &str)> {
        match self {
            FieldError::Number {
                column, name, text, ..
            }
            | FieldError::NonFinite {
                column, name, text, ..
            }
            | FieldError::Time {
                column, name, text, ..
            } => Some((*column, name, text)),
            FieldError::NotUtf8 { .. } | FieldError::FieldCount { .. } => None,
        }
    }

    /// What is wrong, without the line and column, every field's text escaped
    /// (`` `x` is not a number ``, `not UTF-8 text`): the segments file's wording.
    pub fn cause(&self) -> String {
        let text = self.field().map(|(_, _, t)| t.escape_debug().to_string());
        let text = text.unwrap_or_default();
        match self {
            FieldError::NotUtf8 { .. } => "not UTF-8 text".into(),
            FieldError::FieldCount {
                expected, found, ..
            } => format!("expected {expected} fields, found {found}"),
            FieldError::Number { .. } => format!("`{text}` is not a number"),
            FieldError::NonFinite { .. } => format!("`{text}` is not finite"),
            FieldError::Time { .. } => {
                format!("`{text}` is not a time in ns (a non-negative integer)")
            }
        }
    }
}

/// Read the next line into `buf` without its line break (LF or CRLF) and, on line 1,
/// without a UTF-8 byte-order mark; `line` counts the lines read. `false` at the end
/// of the input.
pub(crate) fn read_bare_line(
    reader: &mut impl BufRead,
    buf: &mut Vec<u8>,
    line: &mut u64,
) -> io::Result<bool> {
    buf.clear();
    if reader.read_until(b'\n', buf)? == 0 {
        return Ok(false);
    }
    *line += 1;
    while matches!(buf.last(), Some(b'\n' | b'\r')) {
        buf.pop();
    }
    if *line == 1 && buf.starts_with(b"\xEF\xBB\xBF") {
        buf.drain(..3);
    }
    Ok(true)
}

/// Whether a line holds only white space (the readers skip it).
pub(crate) fn is_blank(buf: &[u8]) -> bool {
    buf.iter().all(u8::is_ascii_whitespace)
}

/// The line as text, or [`FieldError::NotUtf8`].
pub(crate) fn utf8(buf: &[u8], line: u64) -> Result<&str, FieldError> {
    std::str::from_utf8(buf).map_err(|_| FieldError::NotUtf8 { line })
}

/// The 1-based comma-separated column of the line's first NUL byte, if it has one.
pub(crate) fn nul_column(buf: &[u8]) -> Option<usize> {
    let at = buf.iter().position(|&b| b == 0)?;
    Some(1 + buf[..at].iter().filter(|&&b| b == b',').count())
}

/// Split a data line at its commas into `fields` (as written, not trimmed); the
/// number of fields found, which may be more than `fields` holds (the extra ones are
/// counted, not kept).
pub(crate) fn split_fields<'a, const N: usize>(text: &'a str, fields: &mut [&'a str; N]) -> usize {
    let mut found = 0;
    for f in text.split(',') {
        if found < N {
            fields[found] = f;
        }
        found += 1;
    }
    found
}

/// Refuse a line of `found` fields where `expected` are due.
#[inline]
pub(crate) fn field_count(line: u64, expected: usize, found: usize) -> Result<(), FieldError> {
    match found == expected {
        true => Ok(()),
        false => Err(FieldError::FieldCount {
            line,
            expected,
            found,
        }),
    }
}

/// A field without the spaces and tabs around it (the only white space a number may
/// have around it: a non-breaking space, for one, is refused).
#[inline]
pub(crate) fn trim_blank(field: &str) -> &str {
    let blank = |b: &u8| matches!(b, b' ' | b'\t');
    // Most fields have no blanks: no trimming work for them.
    match field.as_bytes() {
        [first, ..] if blank(first) => field.trim_matches([' ', '\t']),
        [.., last] if blank(last) => field.trim_matches([' ', '\t']),
        _ => field,
    }
}

/// The 0-based index of the first header field that is not `expected` (a missing or
/// an extra field counts), or `None` when the header is exactly `expected`.
pub(crate) fn first_mismatch(found: &[&str], expected: &[&str]) -> Option<usize> {
    (0..found.len().max(expected.len())).find(|&i| found.get(i) != expected.get(i))
}

/// The text a header error shows for the field at `index` (`<end of line>` past the
/// last one).
pub(crate) fn field_or_end(fields: &[&str], index: usize) -> String {
    fields
        .get(index)
        .map_or_else(|| "<end of line>".into(), |s| s.to_string())
}

/// Why a field was refused (which [`FieldError`] it makes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Refusal {
    /// Not a number ([`FieldError::Number`]).
    Number,
    /// NaN or infinite ([`FieldError::NonFinite`]).
    NonFinite,
    /// Not a non-negative integer ([`FieldError::Time`]).
    Time,
}

/// The numeric field `text` in column `index` (0-based) called `name` on `line`
/// (spaces and tabs around it ignored; parsed as `str::parse::<f64>` parses it); NaN
/// and ±inf refused unless `allow_non_finite`.
#[inline]
pub(crate) fn number(
    text: &str,
    allow_non_finite: bool,
    line: u64,
    index: usize,
    name: &'static str,
) -> Result<f64, FieldError> {
    match number::parse_f64(trim_blank(text).as_bytes()) {
        Some(x) if x.is_finite() || allow_non_finite => Ok(x),
        Some(_) => Err(field_error(Refusal::NonFinite, line, index, name, text)),
        None => Err(field_error(Refusal::Number, line, index, name, text)),
    }
}

/// The time field `text` (ns, a non-negative integer; spaces and tabs around it
/// ignored) in column `index` (0-based) called `name` on `line`.
#[inline]
pub(crate) fn time_ns(
    text: &str,
    line: u64,
    index: usize,
    name: &'static str,
) -> Result<u64, FieldError> {
    number::parse_u64(trim_blank(text).as_bytes())
        .ok_or_else(|| field_error(Refusal::Time, line, index, name, text))
}

/// The error of the field at `index` (0-based), out of the readers' hot loops.
#[cold]
#[inline(never)]
fn field_error(
    why: Refusal,
    line: u64,
    index: usize,
    name: &'static str,
    text: &str,
) -> FieldError {
    let (column, text) = (index + 1, text.to_string());
    match why {
        Refusal::Number => FieldError::Number {
            line,
            column,
            name,
            text,
        },
        Refusal::NonFinite => FieldError::NonFinite {
            line,
            column,
            name,
            text,
        },
        Refusal::Time => FieldError::Time {
            line,
            column,
            name,
            text,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw_log::{RawLogError, RawLogReader};
    use crate::record::{RecordError, RecordReader, HEADER as RECORD_HEADER};
    use crate::segment::{segments_file, SegmentError};

    fn record_error(row: &str) -> RecordError {
        let text = format!("{RECORD_HEADER}\n{row}\n");
        let mut r = RecordReader::new(text.as_bytes());
        r.next_row().map(|_| ()).unwrap_err()
    }

    fn log_error(row: &str) -> RawLogError {
        let text = format!("t_ns,gx,gy,gz,ax,ay,az\n{row}\n");
        RawLogReader::new(text.as_bytes())
            .next_sample()
            .map(|_| ())
            .unwrap_err()
    }

    fn segments_error(row: &str) -> SegmentError {
        let text = format!("{}\n{row}\n", segments_file::HEADER);
        segments_file::read(text.as_bytes()).unwrap_err()
    }

    /// The three readers refuse a bad number with the same field error, each in its
    /// own wording.
    #[test]
    fn the_three_readers_share_the_field_error_of_a_bad_number() {
        let record = record_error("p,static,0,0,0,0,0,1,0,0,0,0,0,0x");
        let Some(RecordError::Field(e)) = Some(&record) else {
            panic!("{record}")
        };
        assert_eq!((e.line(), e.column(), e.name()), (2, Some(14), Some("az")));
        assert_eq!(
            record.to_string(),
            "line 2, column 14 (az): `0x` is not a number"
        );
        let log = log_error("5,0,0\t,x\t,0,0,0");
        let Some(RawLogError::Field(e)) = Some(&log) else {
            panic!("{log}")
        };
        assert_eq!((e.line(), e.column(), e.name()), (2, Some(4), Some("gz")));
        assert_eq!(
            log.to_string(),
            "line 2, column 4 (gz): `x\\t` is not a number"
        );
        let segments = segments_error("1,2,a,static,0,0,0,0,0,1y");
        let Some(SegmentError::SegmentsField(e)) = Some(&segments) else {
            panic!("{segments}")
        };
        assert_eq!((e.column(), e.name()), (Some(10), Some("ref_fz")));
        assert_eq!(
            segments.to_string(),
            "segments file line 2, column 10: ref_fz: `1y` is not a number"
        );
    }

    /// A non-finite number: a record and a raw log show the field as written, a
    /// segments file escaped (its cause).
    #[test]
    fn a_non_finite_field_is_named_by_every_reader() {
        let record = record_error("p,static,0,0,\tinf,0,0,1,0,0,0,0,0,0");
        assert_eq!(
            record.to_string(),
            "line 2, column 5 (ref_wz): `\tinf` is not finite"
        );
        let log = log_error("5,NaN,0,0,0,0,0");
        assert_eq!(
            log.to_string(),
            "line 2, column 2 (gx): `NaN` is not finite"
        );
        let segments = segments_error("1,2,a,static,\tinf,0,0,0,0,1");
        assert_eq!(
            segments.to_string(),
            "segments file line 2, column 5: ref_wx: `\\tinf` is not finite"
        );
    }

    /// Field counts and times: the same variants, the readers' wording.
    #[test]
    fn field_counts_and_times_are_field_errors() {
        let record = record_error("p,static,0,0,0,0,0,1,0,0,0,0,0");
        assert_eq!(record.to_string(), "line 2: expected 14 fields, found 13");
        assert_eq!((record.line(), record.column()), (2, None));
        let log = log_error("5,0,0,0,0,0,0,0");
        assert_eq!(log.to_string(), "line 2: expected 7 fields, found 8");
        let segments = segments_error("1,2,a,static,0,0,0,0,0");
        assert_eq!(
            segments.to_string(),
            "segments file line 2: expected 10 fields, found 9"
        );
        let segments = segments_error("1,2.5,a,static,0,0,0,0,0,1");
        assert_eq!(
            segments.to_string(),
            "segments file line 2, column 2: end_ns: `2.5` is not a time in ns (a non-negative integer)"
        );
        let e = time_ns(" 7\t", 3, 15, "t_ns");
        assert_eq!(e, Ok(7));
        let e = time_ns("-7", 3, 15, "t_ns").unwrap_err();
        assert_eq!(
            RecordError::from(e).to_string(),
            "line 3, column 16 (t_ns): `-7` is not a time in ns (a non-negative integer)"
        );
    }

    #[test]
    fn first_mismatch_counts_missing_and_extra_fields() {
        let want = ["a", "b", "c"];
        assert_eq!(first_mismatch(&["a", "b", "c"], &want), None);
        assert_eq!(first_mismatch(&["a", "x", "c"], &want), Some(1));
        assert_eq!(first_mismatch(&["a", "b"], &want), Some(2));
        assert_eq!(first_mismatch(&["a", "b", "c", "d"], &want), Some(3));
        assert_eq!(field_or_end(&["a"], 1), "<end of line>");
    }

    #[test]
    fn lines_lose_their_break_and_a_leading_byte_order_mark() {
        let mut input = &b"\xEF\xBB\xBFa,b\r\n\xEF\xBB\xBFc\n"[..];
        let (mut buf, mut line) = (Vec::new(), 0);
        assert!(read_bare_line(&mut input, &mut buf, &mut line).unwrap());
        assert_eq!((&buf[..], line), (&b"a,b"[..], 1));
        assert!(read_bare_line(&mut input, &mut buf, &mut line).unwrap());
        assert_eq!((&buf[..], line), (&b"\xEF\xBB\xBFc"[..], 2));
        assert!(!read_bare_line(&mut input, &mut buf, &mut line).unwrap());
        assert_eq!(nul_column(b"a,b,\0"), Some(3));
        assert_eq!(utf8(b"\xff", 9), Err(FieldError::NotUtf8 { line: 9 }));
    }
}
