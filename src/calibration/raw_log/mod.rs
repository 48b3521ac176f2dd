//! The continuous raw log (CSV, docs/formats.md §6): a streaming reader with line- and
//! column-numbered errors, the sniffing of a recorded file's kind by its header, and
//! the gap report of a log's time stamps.
//!
//! ```text
//! t_ns,gx,gy,gz,ax,ay,az[,temp_c]
//! ```
//!
//! One line per raw sample: `t_ns` the sample time, ns (integer, strictly
//! increasing), `g*`, `a*` the raw outputs in the sensor's units, `temp_c` the
//! sensor's temperature, °C. The EuRoC / Kalibr IMU CSV ([`EUROC_COLUMNS`]) is read as
//! well, its rad/s and m/s² values taken as the raw outputs. Its header starts with
//! `#`: before the header, a line whose first field is `#timestamp [ns]` is that
//! header, every other `#` line is a comment; after the header every `#` line is a
//! comment. White-space-only lines are skipped; a trailing `\r` and spaces and tabs
//! around a field are ignored (no other white space: a number ending in a non-breaking
//! space is refused). A NUL byte is refused on any line, comments included; an empty
//! file is refused as such ([`TextError::Empty`]). Lines, fields and numbers are read
//! by [`crate::csv_fields`], whose [`FieldError`] [`RawLogError::Field`] wraps.

mod block;
mod chunks;
mod gaps;

pub use chunks::{for_each_chunk, for_each_chunk_in_blocks, BLOCK_BYTES};
pub use gaps::{Gap, GapFinder, GapReport};

use crate::csv_fields::{
    self, field_or_end, first_mismatch, is_blank, nul_column, read_bare_line, split_fields,
    trim_blank, utf8, Expected, FieldError, TextError,
};
use crate::record::{ReadOptions, HEADER as RECORD_HEADER};
use serde::{Deserialize, Serialize};
use std::io::{self, BufRead};
use thiserror::Error;

/// The columns of a raw log, `temp_c` optional.
pub const COLUMNS: [&str; 8] = ["t_ns", "gx", "gy", "gz", "ax", "ay", "az", "temp_c"];

/// The raw-log header without the optional temperature.
pub const HEADER: &str = "t_ns,gx,gy,gz,ax,ay,az";

/// The raw-log header with the temperature.
pub const HEADER_TEMP: &str = "t_ns,gx,gy,gz,ax,ay,az,temp_c";

/// The EuRoC / Kalibr IMU CSV columns (the first one with its `#`).
pub const EUROC_COLUMNS: [&str; 7] = [
    "#timestamp [ns]",
    "w_RS_S_x [rad s^-1]",
    "w_RS_S_y [rad s^-1]",
    "w_RS_S_z [rad s^-1]",
    "a_RS_S_x [m s^-2]",
    "a_RS_S_y [m s^-2]",
    "a_RS_S_z [m s^-2]",
];

/// An interval longer than this many median periods is a gap.
pub const GAP_FACTOR: f64 = 1.5;

/// Gaps listed one by one in a [`GapReport`] (the rest only counted).
pub const GAPS_LISTED: usize = 8;

/// What a recorded file is, by its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FileKind {
    /// A turntable record (docs/formats.md §1).
    TurntableRecord,
    /// A raw log without temperature (§6).
    RawLog,
    /// A raw log with `temp_c` (§6).
    RawLogTemp,
    /// The EuRoC / Kalibr IMU CSV (§6).
    Euroc,
    /// An MCAP file (told by its magic bytes, [`MCAP_MAGIC`]), replayed from its
    /// `sensor_msgs/msg/Imu` messages (`crate::io::mcap_replay`).
    Mcap,
}

/// The first bytes of an MCAP file.
pub const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

impl FileKind {
    /// Whether the file is a log of timed samples, played with its own sample times:
    /// a raw log (of either header, or the EuRoC CSV, read by [`RawLogReader`]) or an
    /// MCAP file of IMU messages.
    pub fn is_raw_log(self) -> bool {
        self != FileKind::TurntableRecord
    }

    fn columns(self) -> usize {
        match self {
            FileKind::RawLogTemp => 8,
            FileKind::TurntableRecord => 14,
            FileKind::RawLog | FileKind::Euroc | FileKind::Mcap => 7,
        }
    }

    fn column_name(self, i: usize) -> &'static str {
        match self {
            FileKind::Euroc => EUROC_COLUMNS[i],
            _ => COLUMNS[i],
        }
    }
}

/// One raw sample of a log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawSample {
    /// 1-based line number in the file.
    pub line: u64,
    /// Sample time, ns (the file's time base).
    pub t_ns: u64,
    /// Raw gyro outputs x, y, z, sensor units (EuRoC: rad/s).
    pub gyro_raw: [f64; 3],
    /// Raw accelerometer outputs x, y, z, sensor units (EuRoC: m/s²).
    pub accel_raw: [f64; 3],
    /// The sensor's temperature, °C, if the log has the column.
    pub temp_c: Option<f64>,
}

/// Errors reading a raw log. Every variant names the line, and the column where one is
/// at fault (1-based, with its name).
#[derive(Debug, Error)]
pub enum RawLogError {
    /// A field of a line is unreadable: not UTF-8, too few or too many fields, a
    /// number that does not parse or is not finite.
    #[error(transparent)]
    Field(#[from] FieldError),
    /// The file as text: a read error, an empty file, no header line, a header
    /// neither a raw log's nor the EuRoC one, a NUL byte.
    #[error(transparent)]
    Text(#[from] TextError),
    /// The time field is not a non-negative integer.
    #[error("line {line}, column 1 ({name}): `{}` is not an integer number of ns", text.escape_debug())]
    Time {
        /// The line.
        line: u64,
        /// Column name.
        name: &'static str,
        /// The field's text.
        text: String,
    },
    /// A sample time is not after the previous sample's.
    #[error("line {line}, column 1: t_ns {t_ns} is not after {previous_ns} (line {previous_line}): sample times must increase strictly")]
    NotIncreasing {
        /// The line.
        line: u64,
        /// Its sample time, ns.
        t_ns: u64,
        /// The previous sample's time, ns.
        previous_ns: u64,
        /// The previous sample's line.
        previous_line: u64,
    },
    /// The header is followed by no data.
    #[error("line {line}: the log has a header but no samples")]
    NoSamples {
        /// Last line read.
        line: u64,
    },
}

impl RawLogError {
    /// The line at fault (0 for an empty file).
    pub fn line(&self) -> u64 {
        match self {
            RawLogError::Text(e) => e.line(),
            RawLogError::Field(e) => e.line(),
            RawLogError::Time { line, .. }
            | RawLogError::NotIncreasing { line, .. }
            | RawLogError::NoSamples { line } => *line,
        }
    }

    /// The 1-based column at fault, if the error is about one column.
    pub fn column(&self) -> Option<usize> {
        match self {
            RawLogError::Text(e) => e.column(),
            RawLogError::Field(e) => e.column(),
            RawLogError::Time { .. } | RawLogError::NotIncreasing { .. } => Some(1),
            _ => None,
        }
    }
}

/// A recorded file's kind by its first header line: a turntable record, a raw log or
/// the EuRoC IMU CSV; or an MCAP file by its magic bytes. Reads up to and including
/// the header (comments and blank lines before it skipped); a header of none of these
/// kinds is refused as a raw log's.
pub fn sniff(mut reader: impl BufRead) -> Result<FileKind, RawLogError> {
    let start = reader
        .fill_buf()
        .map_err(|source| TextError::Io { line: 1, source })?;
    if start.starts_with(MCAP_MAGIC) {
        return Ok(FileKind::Mcap);
    }
    let mut buf = Vec::with_capacity(256);
    let mut line = 0;
    let (kind, _) = read_header(&mut reader, &mut buf, &mut line)?;
    Ok(kind)
}

/// [`sniff`] a file.
pub fn sniff_path(path: &std::path::Path) -> Result<FileKind, RawLogError> {
    let file = std::fs::File::open(path).map_err(|source| TextError::Io { line: 0, source })?;
    sniff(io::BufReader::new(file))
}

/// A raw log, as its text errors name it.
const EXPECTED: Expected = Expected {
    name: "a raw log",
    header: HEADER,
    optional: "[,temp_c]",
    or: EUROC_OR,
};

/// The EuRoC header as the raw log's errors name it (`EUROC_COLUMNS` joined; a unit
/// test checks).
const EUROC_OR: &str = " or the EuRoC IMU header `#timestamp [ns],w_RS_S_x [rad s^-1],\
                        w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],\
                        a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]`";

/// The error of a NUL byte at `column` of `line`.
pub(super) fn nul(line: u64, column: usize) -> RawLogError {
    TextError::Nul {
        line,
        column,
        file: &EXPECTED,
    }
    .into()
}

/// The error of a header whose column `column` (1-based) is `found`, not `column_name`.
fn wrong_header(line: u64, column: usize, column_name: &'static str, found: String) -> RawLogError {
    TextError::Header {
        line,
        column,
        column_name,
        found,
        file: &EXPECTED,
    }
    .into()
}

/// The error of a turntable record's header (on `line`) read as a raw log's.
pub(super) fn a_record_is_not_a_log(line: u64) -> RawLogError {
    wrong_header(line, 1, COLUMNS[0], "point".into())
}

/// Refuse a line holding a NUL byte, naming its column.
fn refuse_nul(buf: &[u8], line: u64) -> Result<(), RawLogError> {
    match nul_column(buf) {
        Some(column) => Err(nul(line, column)),
        None => Ok(()),
    }
}

/// Whether a line is the EuRoC header (before the header only): its first field.
fn euroc_like(buf: &[u8]) -> bool {
    let first = buf.split(|&b| b == b',').next().unwrap_or(&[]);
    first.trim_ascii() == EUROC_COLUMNS[0].as_bytes()
}

/// Read to the header and check it: the file's kind and the header's line.
fn read_header(
    reader: &mut impl BufRead,
    buf: &mut Vec<u8>,
    line: &mut u64,
) -> Result<(FileKind, u64), RawLogError> {
    loop {
        let more = read_bare_line(reader, buf, line).map_err(|source| TextError::Io {
            line: *line + 1,
            source,
        })?;
        if !more && *line == 0 {
            return Err(TextError::Empty { file: &EXPECTED }.into());
        }
        if !more {
            return Err(TextError::MissingHeader {
                line: *line,
                file: &EXPECTED,
            }
            .into());
        }
        refuse_nul(buf, *line)?;
        if is_blank(buf) || (buf.first() == Some(&b'#') && !euroc_like(buf)) {
            continue;
        }
        break;
    }
    let text = utf8(buf, *line)?;
    let mut fields: [&str; 14] = [""; 14];
    let found = split_fields(text, &mut fields);
    let fields = &fields.map(trim_blank)[..found.min(14)];
    let kind = if text == RECORD_HEADER {
        FileKind::TurntableRecord
    } else if euroc_like(buf) {
        check_columns(fields, found, &EUROC_COLUMNS, *line)?;
        FileKind::Euroc
    } else if found == 8 {
        check_columns(fields, found, &COLUMNS, *line)?;
        FileKind::RawLogTemp
    } else {
        check_columns(fields, found, &COLUMNS[..7], *line)?;
        FileKind::RawLog
    };
    Ok((kind, *line))
}

/// Refuse a header whose fields are not `expected`, naming the first that differs.
fn check_columns(
    fields: &[&str],
    found: usize,
    expected: &[&'static str],
    line: u64,
) -> Result<(), RawLogError> {
    if found == expected.len() && fields.iter().zip(expected).all(|(f, e)| f == e) {
        return Ok(());
    }
    let column = first_mismatch(fields, expected).unwrap_or(0);
    Err(wrong_header(
        line,
        column + 1,
        expected.get(column).copied().unwrap_or("<end of line>"),
        field_or_end(fields, column),
    ))
}

/// Streaming reader of a raw log (either header). The time stamps are checked as the
/// rows come; [`RawLogReader::gaps`] says afterwards where the stream had gaps.
pub struct RawLogReader<R> {
    reader: R,
    options: ReadOptions,
    buf: Vec<u8>,
    line: u64,
    kind: Option<FileKind>,
    rows: u64,
    previous: Option<(u64, u64)>,
    first_ns: u64,
    intervals: GapFinder,
}

impl<R: BufRead> RawLogReader<R> {
    /// Read from `reader` (wrap a file in a `BufReader` with a large buffer).
    pub fn new(reader: R) -> Self {
        Self::with_options(reader, ReadOptions::default())
    }

    /// Read as `options` say (NaN and ±inf kept if they allow it; everything else,
    /// the time stamps included, still checked).
    pub fn with_options(reader: R, options: ReadOptions) -> Self {
        Self {
            reader,
            options,
            buf: Vec::with_capacity(256),
            line: 0,
            kind: None,
            rows: 0,
            previous: None,
            first_ns: 0,
            intervals: GapFinder::default(),
        }
    }

    /// The file's kind, once the header has been read (after the first
    /// [`RawLogReader::next_sample`]). A turntable record's header is refused.
    pub fn kind(&self) -> Option<FileKind> {
        self.kind
    }

    /// Data rows returned so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The next sample, `None` at the end of the file. A log with a header and no rows
    /// is an error ([`RawLogError::NoSamples`]).
    pub fn next_sample(&mut self) -> Result<Option<RawSample>, RawLogError> {
        let kind = match self.kind {
            Some(k) => k,
            None => self.header()?,
        };
        loop {
            let more = read_bare_line(&mut self.reader, &mut self.buf, &mut self.line).map_err(
                |source| TextError::Io {
                    line: self.line + 1,
                    source,
                },
            )?;
            if !more {
                if self.rows == 0 {
                    return Err(RawLogError::NoSamples { line: self.line });
                }
                return Ok(None);
            }
            refuse_nul(&self.buf, self.line)?;
            if !(is_blank(&self.buf) || self.buf.first() == Some(&b'#')) {
                break;
            }
        }
        let line = self.line;
        let sample = match block::fast_sample(&self.buf, line, kind.columns()) {
            Some(sample) => sample,
            None => parse_sample(utf8(&self.buf, line)?, line, kind, self.options)?,
        };
        if let Some((previous_ns, previous_line)) = self.previous {
            if sample.t_ns <= previous_ns {
                return Err(RawLogError::NotIncreasing {
                    line,
                    t_ns: sample.t_ns,
                    previous_ns,
                    previous_line,
                });
            }
            self.intervals.push(sample.t_ns - previous_ns, line);
        } else {
            self.first_ns = sample.t_ns;
        }
        self.previous = Some((sample.t_ns, line));
        self.rows += 1;
        Ok(Some(sample))
    }

    fn header(&mut self) -> Result<FileKind, RawLogError> {
        let (kind, line) = read_header(&mut self.reader, &mut self.buf, &mut self.line)?;
        if kind == FileKind::TurntableRecord {
            return Err(a_record_is_not_a_log(line));
        }
        self.kind = Some(kind);
        Ok(kind)
    }

    /// The gaps among the rows read so far.
    pub fn gaps(&self) -> GapReport {
        self.intervals.report()
    }

    /// What was read so far: kind, samples, time span and gaps.
    pub fn report(&self) -> LogReport {
        LogReport {
            kind: self.kind.unwrap_or(FileKind::RawLog),
            samples: self.rows,
            first_t_ns: self.first_ns,
            last_t_ns: self.previous.map_or(0, |(t, _)| t),
            gaps: self.gaps(),
        }
    }
}

/// What a log held: kind, samples, time span and gaps (a replay's summary).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogReport {
    /// The header's kind.
    pub kind: FileKind,
    /// Data rows.
    pub samples: u64,
    /// First and last sample time, ns (the file's time base).
    pub first_t_ns: u64,
    /// See `first_t_ns`.
    pub last_t_ns: u64,
    /// The gaps of the time stamps.
    pub gaps: GapReport,
}

impl LogReport {
    /// The log's rate from its median period, Hz (0 for a single sample).
    pub fn rate_hz(&self) -> f64 {
        match self.gaps.median_period_ns {
            0 => 0.0,
            p => 1e9 / p as f64,
        }
    }
}

/// Parse one data line of a log of `kind` (without its line break).
pub fn parse_sample(
    text: &str,
    line: u64,
    kind: FileKind,
    options: ReadOptions,
) -> Result<RawSample, RawLogError> {
    let mut fields: [&str; 8] = [""; 8];
    let found = split_fields(text, &mut fields);
    let expected = kind.columns();
    // A turntable record's rows are not samples: refused as a count.
    if found != expected || !kind.is_raw_log() {
        return Err(FieldError::FieldCount {
            line,
            expected,
            found,
        }
        .into());
    }
    let t_ns =
        csv_fields::number::parse_u64(trim_blank(fields[0]).as_bytes()).ok_or_else(|| {
            RawLogError::Time {
                line,
                name: kind.column_name(0),
                text: fields[0].to_string(),
            }
        })?;
    let mut v = [0.0f64; 7];
    for (i, slot) in v.iter_mut().enumerate().take(expected - 1) {
        let (column, allow) = (i + 1, options.allow_non_finite);
        *slot = csv_fields::number(
            fields[column],
            allow,
            line,
            column,
            kind.column_name(column),
        )?;
    }
    Ok(RawSample {
        line,
        t_ns,
        gyro_raw: [v[0], v[1], v[2]],
        accel_raw: [v[3], v[4], v[5]],
        temp_c: (expected == 8).then_some(v[6]),
    })
}

/// Writes a raw log (§6): comments, the header ([`HEADER`] or [`HEADER_TEMP`]), one
/// line per sample. Numbers in Rust's shortest round-trip form; a time that does not
/// increase, a non-finite number or a missing temperature is refused (`InvalidData`):
/// it never reaches a log.
pub struct RawLogWriter<W: io::Write> {
    out: W,
    temp_c: bool,
    previous_ns: Option<u64>,
}

impl<W: io::Write> RawLogWriter<W> {
    /// Write `comments` (each as a `# ` line) and the header, with the `temp_c` column
    /// if `temp_c`.
    pub fn new(mut out: W, comments: &[String], temp_c: bool) -> io::Result<Self> {
        for c in comments {
            for l in c.lines() {
                writeln!(out, "# {l}")?;
            }
        }
        writeln!(out, "{}", if temp_c { HEADER_TEMP } else { HEADER })?;
        Ok(Self {
            out,
            temp_c,
            previous_ns: None,
        })
    }

    /// Write one sample (its `line` is ignored; its temperature only if the log has
    /// the column).
    pub fn write_sample(&mut self, s: &RawSample) -> io::Result<()> {
        let invalid = |what: String| {
            Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("t_ns {}: {what}", s.t_ns),
            ))
        };
        if let Some(p) = self.previous_ns.filter(|&p| s.t_ns <= p) {
            return invalid(format!("not after the previous sample's {p} ns"));
        }
        let values = s.gyro_raw.iter().chain(&s.accel_raw);
        if values.clone().any(|x| !x.is_finite()) || s.temp_c.is_some_and(|t| !t.is_finite()) {
            return invalid("refusing to write a non-finite number".into());
        }
        write!(self.out, "{}", s.t_ns)?;
        for x in values {
            write!(self.out, ",{x}")?;
        }
        if self.temp_c {
            match s.temp_c {
                Some(t) => write!(self.out, ",{t}")?,
                None => {
                    return invalid(
                        "the log has a temp_c column but the sample no temperature".into(),
                    )
                }
            }
        }
        self.previous_ns = Some(s.t_ns);
        self.out.write_all(b"\n")
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<RawSample>, RawLogError> {
        let mut r = RawLogReader::new(text.as_bytes());
        let mut out = Vec::new();
        while let Some(s) = r.next_sample()? {
            out.push(s);
        }
        Ok(out)
    }

    fn refused(text: &str) -> RawLogError {
        read(text).expect_err("the log should be refused")
    }

    const EUROC: &str = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";

    #[test]
    fn comments_anywhere_crlf_and_temperature_are_read() {
        let text = "# a log\r\n\r\nt_ns,gx,gy,gz,ax,ay,az,temp_c\r\n# mid\r\n\
                    10, 0.5,-0.4,0.6,0.02,-0.01,1.01,25.5\r\n20,1,2,3,4,5,6,26\r\n";
        let s = read(text).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].line, s[0].t_ns, s[0].temp_c), (5, 10, Some(25.5)));
        assert_eq!(s[1].gyro_raw, [1.0, 2.0, 3.0]);
        assert_eq!(s[1].accel_raw, [4.0, 5.0, 6.0]);
        let s = read("t_ns,gx,gy,gz,ax,ay,az\n7,1,2,3,4,5,6\n").unwrap();
        assert_eq!(s[0].temp_c, None);
    }

    #[test]
    fn the_euroc_header_is_a_header_and_other_hash_lines_are_comments() {
        let text = format!(
            "# exported by a tool\n{EUROC}\n# a comment after the header\n\
             1403636579758555392,-0.099,0.142,0.026,8.1,-1.9,-2.1\n\
             1403636579763555584,-0.1,0.14,0.03,8.2,-1.8,-2.0\n"
        );
        let mut r = RawLogReader::new(text.as_bytes());
        let first = r.next_sample().unwrap().unwrap();
        assert_eq!(r.kind(), Some(FileKind::Euroc));
        assert_eq!(first.t_ns, 1_403_636_579_758_555_392);
        assert_eq!(first.line, 4);
        assert_eq!(first.accel_raw, [8.1, -1.9, -2.1]);
        assert!(r.next_sample().unwrap().is_some());
        assert!(r.next_sample().unwrap().is_none());
        assert_eq!(sniff(text.as_bytes()).unwrap(), FileKind::Euroc);
        // An EuRoC header with a wrong unit names its column.
        let bad = EUROC.replace("w_RS_S_y [rad s^-1]", "w_RS_S_y [deg s^-1]");
        let e = refused(&format!("{bad}\n1,0,0,0,0,0,0\n"));
        assert_eq!((e.line(), e.column()), (1, Some(3)), "{e}");
    }

    #[test]
    fn sniff_tells_the_three_kinds_apart() {
        let rec = format!("# c\n{RECORD_HEADER}\n");
        assert_eq!(sniff(rec.as_bytes()).unwrap(), FileKind::TurntableRecord);
        assert_eq!(
            sniff(&b"t_ns,gx,gy,gz,ax,ay,az\n"[..]).unwrap(),
            FileKind::RawLog
        );
        assert_eq!(
            sniff(&b"\xEF\xBB\xBFt_ns,gx,gy,gz,ax,ay,az,temp_c\n"[..]).unwrap(),
            FileKind::RawLogTemp
        );
        assert_eq!(
            sniff(&b"\x89MCAP0\r\n\x01\x00"[..]).unwrap(),
            FileKind::Mcap
        );
        assert!(sniff(&b"\x89MCAP1\r\n"[..]).is_err());
        // The reader refuses a turntable record.
        let e = refused(&format!("{RECORD_HEADER}\n"));
        assert!(
            matches!(
                e,
                RawLogError::Text(TextError::Header {
                    line: 1,
                    column: 1,
                    ..
                })
            ),
            "{e}"
        );
    }

    #[test]
    fn the_euroc_header_in_the_errors_is_the_one_read() {
        assert_eq!(
            EUROC_OR,
            format!(" or the EuRoC IMU header `{}`", EUROC_COLUMNS.join(","))
        );
    }

    #[test]
    fn wrong_headers_name_line_and_column() {
        let e = refused("# c\nt_ns,gx,gy,gq,ax,ay,az\n");
        assert_eq!((e.line(), e.column()), (2, Some(4)), "{e}");
        assert!(e.to_string().contains("`gz`"), "{e}");
        let e = refused("t_ns,gx,gy,gz,ax,ay\n");
        assert_eq!(e.column(), Some(7), "{e}");
        let e = refused("t_ns,gx,gy,gz,ax,ay,az,temp_c,extra\n");
        assert_eq!(e.column(), Some(8), "{e}");
        assert!(matches!(
            refused("# only\n\n"),
            RawLogError::Text(TextError::MissingHeader { line: 2, .. })
        ));
        assert!(matches!(
            refused("t_ns,gx,gy,gz,ax,ay,az\n# c\n"),
            RawLogError::NoSamples { line: 2 }
        ));
        let mut r = RawLogReader::new(&b"t_ns,gx,gy,gz,ax,ay,az\n1,\xff,0,0,0,0,0\n"[..]);
        assert!(matches!(
            r.next_sample(),
            Err(RawLogError::Field(FieldError::NotUtf8 { line: 2 }))
        ));
    }

    #[test]
    fn bad_rows_name_line_and_column() {
        let h = "t_ns,gx,gy,gz,ax,ay,az,temp_c\n";
        let e = refused(&format!("{h}1,0,0,0,0,0,0\n"));
        assert!(
            matches!(
                e,
                RawLogError::Field(FieldError::FieldCount {
                    line: 2,
                    expected: 8,
                    found: 7
                })
            ),
            "{e}"
        );
        let e = refused(&format!("{h}1,0,0,0,0,0,0,20\n2,0,0,x,0,0,0,20\n"));
        assert!(
            matches!(
                e,
                RawLogError::Field(FieldError::Number {
                    line: 3,
                    column: 4,
                    name: "gz",
                    ..
                })
            ),
            "{e}"
        );
        let e = refused(&format!("{h}1,0,0,0,0,0,inf,20\n"));
        assert!(
            matches!(
                e,
                RawLogError::Field(FieldError::NonFinite { column: 7, .. })
            ),
            "{e}"
        );
        let e = refused(&format!("{h}1,0,0,0,0,0,0,NaN\n"));
        assert!(
            matches!(
                e,
                RawLogError::Field(FieldError::NonFinite {
                    column: 8,
                    name: "temp_c",
                    ..
                })
            ),
            "{e}"
        );
        for t in ["1.5", "-3", "", "1e9"] {
            let e = refused(&format!("{h}{t},0,0,0,0,0,0,20\n"));
            assert!(matches!(e, RawLogError::Time { line: 2, .. }), "{t}: {e}");
            assert_eq!(e.column(), Some(1));
        }
        // Lenient reading keeps NaN but still refuses the rest.
        let lenient = ReadOptions {
            allow_non_finite: true,
        };
        let text = format!("{h}1,NaN,0,0,0,0,0,20\n");
        let mut r = RawLogReader::with_options(text.as_bytes(), lenient);
        assert!(r.next_sample().unwrap().unwrap().gyro_raw[0].is_nan());
    }

    #[test]
    fn non_increasing_times_are_refused_naming_both_lines() {
        let h = "t_ns,gx,gy,gz,ax,ay,az\n";
        for t in ["20", "15"] {
            let e = refused(&format!(
                "{h}10,0,0,0,0,0,0\n# c\n20,0,0,0,0,0,0\n{t},0,0,0,0,0,0\n"
            ));
            match e {
                RawLogError::NotIncreasing {
                    line: 5,
                    previous_line: 4,
                    previous_ns: 20,
                    ..
                } => {}
                e => panic!("{t}: {e}"),
            }
        }
    }

    #[test]
    fn gaps_are_intervals_beyond_one_and_a_half_median_periods() {
        let mut text = String::from("t_ns,gx,gy,gz,ax,ay,az\n");
        let mut t = 0u64;
        for i in 0..100u64 {
            t += match i {
                30 => 1_600_000, // 1.6 periods: a gap
                60 => 1_500_000, // 1.5 periods: not one
                70 => 5_000_000,
                _ => 1_000_000,
            };
            text.push_str(&format!("{t},0,0,0,0,0,0\n"));
        }
        let mut r = RawLogReader::new(text.as_bytes());
        while r.next_sample().unwrap().is_some() {}
        let g = r.gaps();
        assert_eq!(g.median_period_ns, 1_000_000);
        let report = r.report();
        assert_eq!((report.samples, report.first_t_ns), (100, 1_000_000));
        assert_eq!(report.last_t_ns, 105_100_000);
        assert_eq!(report.rate_hz(), 1000.0);
        assert_eq!(g.gaps, 2);
        assert_eq!(
            g.first,
            vec![
                Gap {
                    line: 32,
                    interval_ns: 1_600_000
                },
                Gap {
                    line: 72,
                    interval_ns: 5_000_000
                }
            ]
        );
        let mut one = RawLogReader::new(&b"t_ns,gx,gy,gz,ax,ay,az\n5,0,0,0,0,0,0\n"[..]);
        while one.next_sample().unwrap().is_some() {}
        assert_eq!(one.gaps(), GapReport::default());
    }
}
