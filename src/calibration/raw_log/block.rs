//! Parse one block of whole lines of a raw log's data (after the header) into samples,
//! with exactly the validation of [`super::RawLogReader`]: a common data line is read
//! in one pass ([`fast_sample`]); any other line (blanks around a field, `inf`, a bad
//! field, …) goes through the reader's own [`parse_sample`], so its value or its error
//! is the reader's.

use super::gaps::GapFinder;
use super::{parse_sample, FileKind, RawLogError, RawSample};
use crate::csv_fields::number::{decimal_prefix, integer_prefix};
use crate::csv_fields::{self, is_blank, nul_column};
use crate::record::ReadOptions;

/// What one block of lines held: its samples in order, the intervals between them, and
/// the block's first bad line (the samples are those before it).
#[derive(Debug, Default)]
pub(super) struct Parsed {
    /// The block's samples, in file order.
    pub samples: Vec<RawSample>,
    /// The intervals between the block's own samples (not the one before its first).
    pub gaps: GapFinder,
    /// The first error of the block, if any: nothing after it was read.
    pub error: Option<RawLogError>,
}

impl Parsed {
    fn clear(&mut self) {
        self.samples.clear();
        self.gaps.clear();
        self.error = None;
    }
}

/// Parse `bytes` (whole lines, LF-terminated but perhaps the last; the first is line
/// `first_line`) of a log of `kind` into `out`.
pub(super) fn parse_block(
    bytes: &[u8],
    first_line: u64,
    kind: FileKind,
    options: ReadOptions,
    out: &mut Parsed,
) {
    out.clear();
    let columns = if kind == FileKind::RawLogTemp { 8 } else { 7 };
    // Checked once per block: a block of UTF-8 text cut at line breaks has every line
    // UTF-8, and one with no NUL byte no line with one.
    let utf8 = std::str::from_utf8(bytes).is_ok();
    let nul = memchr::memchr(0, bytes).is_some();
    let mut line = first_line.wrapping_sub(1);
    let mut pos = 0;
    while pos < bytes.len() {
        let end = memchr::memchr(b'\n', &bytes[pos..]).map_or(bytes.len(), |i| pos + i);
        let mut text = &bytes[pos..end];
        pos = end + 1;
        line += 1;
        while let [rest @ .., b'\r'] = text {
            text = rest;
        }
        if nul {
            if let Some(column) = nul_column(text) {
                out.error = Some(super::nul(line, column));
                return;
            }
        }
        if !text.first().is_some_and(u8::is_ascii_digit) && (is_blank(text) || text[0] == b'#') {
            continue;
        }
        let sample = match fast_sample(text, line, columns) {
            Some(s) => s,
            None => match slow_sample(text, line, kind, options, utf8) {
                Ok(s) => s,
                Err(e) => {
                    out.error = Some(e);
                    return;
                }
            },
        };
        if let Some(previous) = out.samples.last() {
            if sample.t_ns <= previous.t_ns {
                out.error = Some(RawLogError::NotIncreasing {
                    line,
                    t_ns: sample.t_ns,
                    previous_ns: previous.t_ns,
                    previous_line: previous.line,
                });
                return;
            }
            out.gaps.push(sample.t_ns - previous.t_ns, line);
        }
        out.samples.push(sample);
    }
}

/// A line that is not in the common form: the reader's own parse (out of line).
#[cold]
#[inline(never)]
fn slow_sample(
    text: &[u8],
    line: u64,
    kind: FileKind,
    options: ReadOptions,
    utf8: bool,
) -> Result<RawSample, RawLogError> {
    let text = match utf8 {
        // The block is UTF-8 and cut at line breaks, so the line is too.
        true => std::str::from_utf8(text).unwrap_or_default(),
        false => csv_fields::utf8(text, line)?,
    };
    parse_sample(text, line, kind, options)
}

/// A data line in the common form (`t_ns` digits, then `columns - 1` decimals, commas
/// between and nothing else, every value finite), read in one pass; `None` for any
/// other line, which [`parse_sample`] then reads (with the same result for the lines
/// this accepts: the fields are exactly the tokens read, parsed as std parses them).
#[inline]
pub(super) fn fast_sample(text: &[u8], line: u64, columns: usize) -> Option<RawSample> {
    let (t_ns, mut i) = integer_prefix(text)?;
    let mut v = [0.0f64; 7];
    for slot in v.iter_mut().take(columns - 1) {
        if text.get(i) != Some(&b',') {
            return None;
        }
        i += 1;
        let (x, n) = decimal_prefix(&text[i..])?;
        *slot = x;
        i += n;
    }
    // Non-finite values (from a huge exponent) are left to the reader's rules.
    if i != text.len() || !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(RawSample {
        line,
        t_ns,
        gyro_raw: [v[0], v[1], v[2]],
        accel_raw: [v[3], v[4], v[5]],
        temp_c: (columns == 8).then_some(v[6]),
    })
}
