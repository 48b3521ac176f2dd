//! The turntable record (CSV, docs/formats.md §1): a streaming reader with line- and
//! column-numbered errors, and a writer.
//!
//! ```text
//! point,kind,ref_wx,ref_wy,ref_wz,ref_fx,ref_fy,ref_fz,gx,gy,gz,ax,ay,az[,t_ns][,temp_c][,ref_rot_x,ref_rot_y,ref_rot_z]
//! ```
//!
//! One line per raw sample. `ref_w*` is the table's reference rate in the body frame,
//! °/s, Earth rate excluded; `ref_f*` the reference specific force in the body frame,
//! g (+1 g on the axis pointing up); `g*`, `a*` the raw outputs in the sensor's units.
//! After `az` the header may name the optional columns ([`OPTIONAL_COLUMNS`], in any
//! order, each at most once): `t_ns`, the sample time in ns (a non-negative integer,
//! non-decreasing within a point), `temp_c`, the sensor's temperature in °C, and
//! `ref_rot_x,ref_rot_y,ref_rot_z` (all three or none), the rotation vector of a
//! `rotation` point in degrees (angle × unit axis, body frame; 0 on every other kind).
//! A record without them is format 1 ([`HEADER`]). A `rotation` point needs `t_ns` and
//! the `ref_rot_*` columns ([`RecordError::Rotation`]).
//! Lines starting with `#` are comments; white-space-only lines are skipped; a trailing
//! `\r` (CRLF files) and spaces and tabs around a number are ignored. The `point` and
//! `kind` fields are taken exactly as written: `static ` is an unknown kind, and a label
//! may not start or end with white space or hold a control character. A NUL byte is
//! refused on any line, comments included (the file is not text). An empty file is
//! refused as such ([`TextError::Empty`]).
//!
//! NaN and ±inf are refused unless [`ReadOptions::allow_non_finite`] asks to keep them
//! (a replay that injects faults).
//!
//! The reader does not allocate per row: [`RecordReader::next_row`] lends a [`Row`]
//! whose label borrows the reader's line buffer. Its lines, fields and numbers are
//! read by [`crate::csv_fields`], whose [`FieldError`] [`RecordError::Field`] wraps.

use crate::csv_fields::{
    self, field_count, field_or_end, first_mismatch, is_blank, nul_column, read_bare_line,
    split_fields, utf8, Expected, FieldError, TextError,
};
use crate::procedure::PointKind;
use nalgebra::Vector3;
use std::io::{self, BufRead, Write};
use thiserror::Error;

/// The column names, in order.
pub const COLUMNS: [&str; 14] = [
    "point", "kind", "ref_wx", "ref_wy", "ref_wz", "ref_fx", "ref_fy", "ref_fz", "gx", "gy", "gz",
    "ax", "ay", "az",
];

/// The header line of format 1 (no optional columns), exactly.
pub const HEADER: &str = "point,kind,ref_wx,ref_wy,ref_wz,ref_fx,ref_fy,ref_fz,gx,gy,gz,ax,ay,az";

/// A record, as its text errors name it.
const EXPECTED: Expected = Expected {
    name: "a record",
    header: HEADER,
    optional: "",
    or: "",
};

/// The optional columns a header may add after `az`, in any order.
pub const OPTIONAL_COLUMNS: [&str; 5] = ["t_ns", "temp_c", "ref_rot_x", "ref_rot_y", "ref_rot_z"];

/// The rotation columns (all three or none).
pub const ROTATION_COLUMNS: [&str; 3] = ["ref_rot_x", "ref_rot_y", "ref_rot_z"];

/// Most fields a data line can have (the fixed columns and every optional one).
const MAX_FIELDS: usize = COLUMNS.len() + OPTIONAL_COLUMNS.len();

/// Which optional columns a record has.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordColumns {
    /// `t_ns`: sample time, ns.
    pub t_ns: bool,
    /// `temp_c`: sensor temperature, °C.
    pub temp_c: bool,
    /// `ref_rot_x,ref_rot_y,ref_rot_z`: rotation vector of a `rotation` point, °.
    pub ref_rot: bool,
}

impl RecordColumns {
    /// Format 1: no optional columns.
    pub const NONE: Self = Self {
        t_ns: false,
        temp_c: false,
        ref_rot: false,
    };

    /// The header line of a record with these columns (`t_ns`, `temp_c`, `ref_rot_*`).
    pub fn header(&self) -> String {
        let mut h = String::from(HEADER);
        if self.t_ns {
            h.push_str(",t_ns");
        }
        if self.temp_c {
            h.push_str(",temp_c");
        }
        if self.ref_rot {
            h.push_str(",ref_rot_x,ref_rot_y,ref_rot_z");
        }
        h
    }
}

/// Where a record's optional columns are on its lines (0-based field index).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Layout {
    t_ns: Option<usize>,
    temp_c: Option<usize>,
    ref_rot: Option<[usize; 3]>,
}

impl Layout {
    fn fields(&self) -> usize {
        COLUMNS.len()
            + self.t_ns.is_some() as usize
            + self.temp_c.is_some() as usize
            + 3 * self.ref_rot.is_some() as usize
    }

    fn columns(&self) -> RecordColumns {
        RecordColumns {
            t_ns: self.t_ns.is_some(),
            temp_c: self.temp_c.is_some(),
            ref_rot: self.ref_rot.is_some(),
        }
    }
}

/// One raw sample of the record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row<'a> {
    /// 1-based line number in the file (0 for rows that come from memory).
    pub line: u64,
    /// The point's label (`point` column), possibly with a `@k` repeat suffix.
    pub point: &'a str,
    /// The point's kind.
    pub kind: PointKind,
    /// Reference angular rate, body frame, °/s, Earth rate excluded.
    pub ref_rate_deg_s: Vector3<f64>,
    /// Reference specific force, body frame, g.
    pub ref_force_g: Vector3<f64>,
    /// Raw gyro outputs, sensor units.
    pub gyro_raw: Vector3<f64>,
    /// Raw accelerometer outputs, sensor units.
    pub accel_raw: Vector3<f64>,
    /// Sample time, ns (`t_ns` column; `None` when the record has none).
    pub t_ns: Option<u64>,
    /// Sensor temperature, °C (`temp_c` column; `None` when the record has none).
    pub temp_c: Option<f64>,
    /// Rotation vector of a `rotation` point, body frame, ° (angle × unit axis,
    /// right-hand rule; `ref_rot_*` columns); zero on every other kind and when the
    /// record has no such columns.
    pub ref_rot_deg: Vector3<f64>,
}

/// Errors reading a record. Every variant names the line, and the column where one is
/// at fault (1-based, with its name).
#[derive(Debug, Error)]
pub enum RecordError {
    /// A field of a line is unreadable: not UTF-8, too few or too many fields, a
    /// number or a `t_ns` that does not parse, a non-finite number.
    #[error(transparent)]
    Field(#[from] FieldError),
    /// The file as text: a read error, an empty file, no header line, a header not
    /// starting with [`HEADER`]'s columns, a NUL byte.
    #[error(transparent)]
    Text(#[from] TextError),
    /// A header column after `az` is not one of [`OPTIONAL_COLUMNS`].
    #[error("line {line}, column {column}: unknown column `{}` (after `az` a record may add t_ns, temp_c and ref_rot_x,ref_rot_y,ref_rot_z, in any order)", found.escape_debug())]
    UnknownColumn {
        /// Header's line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// Its name.
        found: String,
    },
    /// A header names an optional column twice.
    #[error("line {line}, column {column}: column `{name}` appears twice in the header (first in column {first})")]
    DuplicateColumn {
        /// Header's line.
        line: u64,
        /// 1-based column of the second one.
        column: usize,
        /// Its name.
        name: &'static str,
        /// 1-based column of the first one.
        first: usize,
    },
    /// A column or kind of the contract that this version cannot use yet.
    #[error("line {line}, column {column}: {what} is not supported yet (rotation points and the ref_rot_x,ref_rot_y,ref_rot_z columns come in a later version; remove them)")]
    NotSupported {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// What (`column ref_rot_x`, `kind rotation`).
        what: String,
    },
    /// A rotation point or column used against the contract: a `rotation` point
    /// without `t_ns` or `ref_rot_*`, only some of the `ref_rot_*` columns, a nonzero
    /// `ref_rot_*` on another kind.
    #[error("line {line}, column {column}: {problem}")]
    Rotation {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// What is wrong and what to do.
        problem: String,
    },
    /// A point's `t_ns` is smaller than on its previous row.
    #[error("line {line}, column {column} (t_ns): point `{point}` goes back in time from {was} ns (line {was_line}) to {now} ns; t_ns must not decrease within a point")]
    TimeBackwards {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// The point's label.
        point: String,
        /// Line of the point's previous row.
        was_line: u64,
        /// Time on that row, ns.
        was: u64,
        /// Time on this row, ns.
        now: u64,
    },
    /// The `kind` field is not `static`, `rate` or `position`.
    #[error(
        "line {line}, column 2 (kind): unknown kind `{}` (expected exactly static, rate, position or rotation, without white space)", text.escape_debug()
    )]
    Kind {
        /// The line.
        line: u64,
        /// The field's text.
        text: String,
    },
    /// The `point` label is unusable.
    #[error("line {line}, column 1 (point): {problem}")]
    Label {
        /// The line.
        line: u64,
        /// What is wrong.
        problem: String,
    },
    /// A point's reference value differs from the one on its first row.
    #[error("line {line}, column {column} ({name}): point `{point}` changes its reference from {was} (line {first_line}) to {now}")]
    ReferenceChanged {
        /// The line.
        line: u64,
        /// 1-based column.
        column: usize,
        /// Column name.
        name: &'static str,
        /// The point's label.
        point: String,
        /// Line of the point's first row.
        first_line: u64,
        /// Value on the first row.
        was: f64,
        /// Value on this row.
        now: f64,
    },
    /// A point's kind differs from the one on its first row.
    #[error("line {line}, column 2 (kind): point `{point}` changes its kind from {was} (line {first_line}) to {now}")]
    KindChanged {
        /// The line.
        line: u64,
        /// The point's label.
        point: String,
        /// Line of the point's first row.
        first_line: u64,
        /// Kind on the first row.
        was: &'static str,
        /// Kind on this row.
        now: &'static str,
    },
    /// The header is followed by no data.
    #[error("line {line}: the record has a header but no samples")]
    NoSamples {
        /// Last line read.
        line: u64,
    },
}

impl RecordError {
    /// The line at fault (0 for an empty file).
    pub fn line(&self) -> u64 {
        match self {
            RecordError::Text(e) => e.line(),
            RecordError::Field(e) => e.line(),
            RecordError::Kind { line, .. }
            | RecordError::Label { line, .. }
            | RecordError::ReferenceChanged { line, .. }
            | RecordError::KindChanged { line, .. }
            | RecordError::UnknownColumn { line, .. }
            | RecordError::DuplicateColumn { line, .. }
            | RecordError::NotSupported { line, .. }
            | RecordError::Rotation { line, .. }
            | RecordError::TimeBackwards { line, .. }
            | RecordError::NoSamples { line } => *line,
        }
    }

    /// The 1-based column at fault, if the error is about one column.
    pub fn column(&self) -> Option<usize> {
        match self {
            RecordError::ReferenceChanged { column, .. }
            | RecordError::UnknownColumn { column, .. }
            | RecordError::DuplicateColumn { column, .. }
            | RecordError::NotSupported { column, .. }
            | RecordError::Rotation { column, .. }
            | RecordError::TimeBackwards { column, .. } => Some(*column),
            RecordError::Text(e) => e.column(),
            RecordError::Field(e) => e.column(),
            RecordError::Kind { .. } | RecordError::KindChanged { .. } => Some(2),
            RecordError::Label { .. } => Some(1),
            _ => None,
        }
    }
}

/// How a [`RecordReader`] reads; the default is the contract (docs/formats.md §1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Keep NaN and ±inf in numeric columns instead of refusing them
    /// ([`FieldError::NonFinite`]), so that a replay can inject the faults the
    /// compensator must flag. Everything else is still checked.
    pub allow_non_finite: bool,
}

/// Streaming reader of a record.
pub struct RecordReader<R> {
    reader: R,
    options: ReadOptions,
    buf: Vec<u8>,
    line: u64,
    header_seen: bool,
    rows: u64,
    layout: Layout,
    times: TimeCheck,
}

/// The last `t_ns` of each point, to refuse a time going backwards within a point.
/// The current point is kept apart so that contiguous rows cost no hashing.
#[derive(Default)]
struct TimeCheck {
    /// (label, last t_ns, its line) of the point of the previous row.
    current: Option<(String, u64, u64)>,
    /// The same for every other point seen.
    others: std::collections::HashMap<String, (u64, u64)>,
}

impl TimeCheck {
    /// Record `t_ns` of `point` on `line` (column `column`); refused if the point's
    /// previous time was later. Out of line: it must not weigh on format 1's inlined
    /// row path.
    #[inline(never)]
    fn check(
        &mut self,
        point: &str,
        t_ns: u64,
        line: u64,
        column: usize,
    ) -> Result<(), RecordError> {
        let backwards = |(was, was_line): (u64, u64)| RecordError::TimeBackwards {
            line,
            column,
            point: point.to_string(),
            was_line,
            was,
            now: t_ns,
        };
        if let Some((label, t, l)) = &mut self.current {
            if label == point {
                if t_ns < *t {
                    return Err(backwards((*t, *l)));
                }
                (*t, *l) = (t_ns, line);
                return Ok(());
            }
        }
        if let Some(&(t, l)) = self.others.get(point) {
            if t_ns < t {
                return Err(backwards((t, l)));
            }
        }
        if let Some((label, t, l)) = self.current.take() {
            self.others.insert(label, (t, l));
        }
        self.others.remove(point);
        self.current = Some((point.to_string(), t_ns, line));
        Ok(())
    }
}

enum Line {
    Eof,
    Skip,
    Text,
}

impl<R: BufRead> RecordReader<R> {
    /// Read from `reader` (wrap a file in a `BufReader` with a large buffer, e.g. 256 KiB).
    pub fn new(reader: R) -> Self {
        Self::with_options(reader, ReadOptions::default())
    }

    /// Read from `reader` as `options` say.
    pub fn with_options(reader: R, options: ReadOptions) -> Self {
        Self {
            reader,
            options,
            buf: Vec::with_capacity(256),
            line: 0,
            header_seen: false,
            rows: 0,
            layout: Layout::default(),
            times: TimeCheck::default(),
        }
    }

    /// The optional columns of the record (reads the header if it has not been read).
    pub fn columns(&mut self) -> Result<RecordColumns, RecordError> {
        if !self.header_seen {
            self.read_header()?;
        }
        Ok(self.layout.columns())
    }

    /// Number of the last line read.
    pub fn line(&self) -> u64 {
        self.line
    }

    /// Data rows returned so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn read_line(&mut self) -> Result<Line, RecordError> {
        let more =
            read_bare_line(&mut self.reader, &mut self.buf, &mut self.line).map_err(|source| {
                TextError::Io {
                    line: self.line + 1,
                    source,
                }
            })?;
        if !more {
            return Ok(Line::Eof);
        }
        if let Some(column) = nul_column(&self.buf) {
            return Err(TextError::Nul {
                line: self.line,
                column,
                file: &EXPECTED,
            }
            .into());
        }
        if self.buf.first() == Some(&b'#') || is_blank(&self.buf) {
            return Ok(Line::Skip);
        }
        utf8(&self.buf, self.line)?;
        Ok(Line::Text)
    }

    fn text(&self) -> &str {
        // Checked in read_line.
        std::str::from_utf8(&self.buf).unwrap_or("")
    }

    fn read_header(&mut self) -> Result<(), RecordError> {
        loop {
            match self.read_line()? {
                Line::Eof if self.line == 0 => {
                    return Err(TextError::Empty { file: &EXPECTED }.into())
                }
                Line::Eof => {
                    return Err(TextError::MissingHeader {
                        line: self.line,
                        file: &EXPECTED,
                    }
                    .into())
                }
                Line::Skip => continue,
                Line::Text => break,
            }
        }
        let line = self.line;
        self.layout = parse_header(self.text(), line)?;
        self.header_seen = true;
        Ok(())
    }

    /// The next data row, `None` at the end of the file. A record with a header and no
    /// rows is an error ([`RecordError::NoSamples`]).
    pub fn next_row(&mut self) -> Result<Option<Row<'_>>, RecordError> {
        if !self.header_seen {
            self.read_header()?;
        }
        loop {
            match self.read_line()? {
                Line::Eof if self.rows == 0 => {
                    return Err(RecordError::NoSamples { line: self.line })
                }
                Line::Eof => return Ok(None),
                Line::Skip => continue,
                Line::Text => break,
            }
        }
        self.rows += 1;
        let line = self.line;
        let text = std::str::from_utf8(&self.buf).unwrap_or("");
        let row = parse_row_layout(text, line, self.options, self.layout)?;
        if let (Some(t), Some(i)) = (row.t_ns, self.layout.t_ns) {
            self.times.check(row.point, t, line, i + 1)?;
        }
        Ok(Some(row))
    }
}

/// The layout of a header line: the fixed columns exactly, then optional ones.
fn parse_header(text: &str, line: u64) -> Result<Layout, RecordError> {
    if text == HEADER {
        return Ok(Layout::default());
    }
    let found: Vec<&str> = text.split(',').collect();
    // The fixed columns first; what follows them is checked below.
    let fixed = &found[..found.len().min(COLUMNS.len())];
    if let Some(column) = first_mismatch(fixed, &COLUMNS) {
        return Err(TextError::Header {
            line,
            column: column + 1,
            column_name: COLUMNS[column],
            found: field_or_end(&found, column),
            file: &EXPECTED,
        }
        .into());
    }
    let mut layout = Layout::default();
    let mut rot: [Option<usize>; 3] = [None; 3];
    for (i, &name) in found.iter().enumerate().skip(COLUMNS.len()) {
        let slot = match name {
            "t_ns" => &mut layout.t_ns,
            "temp_c" => &mut layout.temp_c,
            "ref_rot_x" => &mut rot[0],
            "ref_rot_y" => &mut rot[1],
            "ref_rot_z" => &mut rot[2],
            _ => {
                return Err(RecordError::UnknownColumn {
                    line,
                    column: i + 1,
                    found: name.to_string(),
                })
            }
        };
        if let Some(first) = *slot {
            return Err(RecordError::DuplicateColumn {
                line,
                column: i + 1,
                name: OPTIONAL_COLUMNS
                    .iter()
                    .find(|&&c| c == name)
                    .copied()
                    .unwrap_or("t_ns"),
                first: first + 1,
            });
        }
        *slot = Some(i);
    }
    layout.ref_rot = rotation_columns(rot, line)?;
    Ok(layout)
}

/// The three rotation columns' indices, all or none; naming the missing ones.
fn rotation_columns(rot: [Option<usize>; 3], line: u64) -> Result<Option<[usize; 3]>, RecordError> {
    match rot {
        [Some(x), Some(y), Some(z)] => Ok(Some([x, y, z])),
        [None, None, None] => Ok(None),
        _ => {
            let given = rot.iter().flatten().min().copied().unwrap_or(0);
            let missing: Vec<&str> = (0..3)
                .filter(|&k| rot[k].is_none())
                .map(|k| ROTATION_COLUMNS[k])
                .collect();
            Err(RecordError::Rotation {
                line,
                column: given + 1,
                problem: format!(
                    "the rotation columns come all three together: add {} to the header",
                    missing.join(", ")
                ),
            })
        }
    }
}

/// Parse one data line (without its line break) as the contract says.
pub fn parse_row(text: &str, line: u64) -> Result<Row<'_>, RecordError> {
    parse_row_with(text, line, ReadOptions::default())
}

/// Parse one data line (without its line break) of a format-1 record as `options` say.
pub fn parse_row_with(text: &str, line: u64, options: ReadOptions) -> Result<Row<'_>, RecordError> {
    parse_row_layout(text, line, options, Layout::default())
}

/// Parse one data line of a record whose optional columns are at `layout`.
#[inline(always)]
fn parse_row_layout(
    text: &str,
    line: u64,
    options: ReadOptions,
    layout: Layout,
) -> Result<Row<'_>, RecordError> {
    let mut fields: [&str; MAX_FIELDS] = [""; MAX_FIELDS];
    let mut row = parse_fixed(text, &mut fields, layout.fields(), line, options)?;
    if layout != Layout::default() {
        parse_optional(&mut row, &fields, line, options, layout)?;
    }
    if row.kind == PointKind::Rotation && (layout.t_ns.is_none() || layout.ref_rot.is_none()) {
        return Err(rotation_without_columns(line, layout));
    }
    Ok(row)
}

/// The error of a `rotation` row in a record without `t_ns` or `ref_rot_*`.
#[cold]
fn rotation_without_columns(line: u64, layout: Layout) -> RecordError {
    let missing = if layout.t_ns.is_none() {
        "sample times: add the t_ns column (ns) to the header and every row"
    } else {
        "its angle: add the columns ref_rot_x,ref_rot_y,ref_rot_z (rotation vector, °)"
    };
    RecordError::Rotation {
        line,
        column: 2,
        problem: format!(
            "a rotation point is integrated over its sample times and needs {missing}"
        ),
    }
}

/// The optional values of a row whose fields are `fields` (out of line, like
/// [`TimeCheck::check`]).
#[inline(never)]
fn parse_optional(
    row: &mut Row<'_>,
    fields: &[&str; MAX_FIELDS],
    line: u64,
    options: ReadOptions,
    layout: Layout,
) -> Result<(), RecordError> {
    if let Some(i) = layout.t_ns {
        row.t_ns = Some(csv_fields::time_ns(fields[i], line, i, "t_ns")?);
    }
    if let Some(i) = layout.temp_c {
        let t = csv_fields::number(fields[i], options.allow_non_finite, line, i, "temp_c");
        row.temp_c = Some(t?);
    }
    if let Some(cols) = layout.ref_rot {
        for (k, &i) in cols.iter().enumerate() {
            // Finite always: an angle is a reference, never an injected fault.
            let v = csv_fields::number(fields[i], false, line, i, ROTATION_COLUMNS[k])?;
            if v != 0.0 && row.kind != PointKind::Rotation {
                return Err(RecordError::Rotation {
                    line,
                    column: i + 1,
                    problem: format!(
                        "{} is {v} on a {} point; only rotation points have a rotation \
                         vector (write 0)",
                        ROTATION_COLUMNS[k],
                        row.kind.name()
                    ),
                });
            }
            row.ref_rot_deg[k] = v;
        }
    }
    Ok(())
}

/// Split `text` into `fields` (exactly `expected` of them) and parse the fixed columns;
/// the optional values are left `None`.
fn parse_fixed<'a, const N: usize>(
    text: &'a str,
    fields: &mut [&'a str; N],
    expected: usize,
    line: u64,
    options: ReadOptions,
) -> Result<Row<'a>, RecordError> {
    field_count(line, expected, split_fields(text, fields))?;
    let point = fields[0];
    if let Some(problem) = record_label_problem(point) {
        return Err(RecordError::Label {
            line,
            problem: problem.into(),
        });
    }
    let kind = PointKind::parse(fields[1]).ok_or_else(|| kind_error(line, fields[1]))?;
    let mut v = [0.0f64; 12];
    for (i, slot) in v.iter_mut().enumerate() {
        let column = i + 2;
        let text = fields[column];
        *slot = csv_fields::number(
            text,
            options.allow_non_finite,
            line,
            column,
            COLUMNS[column],
        )?;
    }
    Ok(Row {
        line,
        point,
        kind,
        ref_rate_deg_s: Vector3::new(v[0], v[1], v[2]),
        ref_force_g: Vector3::new(v[3], v[4], v[5]),
        gyro_raw: Vector3::new(v[6], v[7], v[8]),
        accel_raw: Vector3::new(v[9], v[10], v[11]),
        t_ns: None,
        temp_c: None,
        ref_rot_deg: Vector3::zeros(),
    })
}

/// The error of a `kind` field that is not a kind this version reads.
#[cold]
fn kind_error(line: u64, text: &str) -> RecordError {
    RecordError::Kind {
        line,
        text: text.to_string(),
    }
}

/// Why a record's `point` label is refused, if it is. Unlike a procedure's label
/// ([`crate::procedure::label_problem`]) it may carry a `@k` repeat suffix; it cannot
/// hold `,` or start with `#` (the line would split or be a comment).
fn record_label_problem(label: &str) -> Option<&'static str> {
    if label.is_empty() {
        Some("empty label")
    } else if label.chars().any(char::is_control) {
        Some("a label may not hold a control character (NUL, tab, …)")
    } else if label != label.trim() {
        Some("a label may not start or end with white space")
    } else {
        None
    }
}

/// Writes a record: the header on creation, then one line per row. Numbers are written
/// in Rust's shortest round-trip form, so reading the file back gives the same f64s.
pub struct RecordWriter<W: Write> {
    out: W,
    columns: RecordColumns,
}

impl<W: Write> RecordWriter<W> {
    /// Write `comments` (each as a `# ` line) and the format-1 header.
    pub fn new(out: W, comments: &[String]) -> io::Result<Self> {
        Self::with_columns(out, comments, RecordColumns::NONE)
    }

    /// Write `comments` and the header with the optional `columns` (`t_ns` then
    /// `temp_c`).
    pub fn with_columns(
        mut out: W,
        comments: &[String],
        columns: RecordColumns,
    ) -> io::Result<Self> {
        for c in comments {
            for l in c.lines() {
                writeln!(out, "# {l}")?;
            }
        }
        writeln!(out, "{}", columns.header())?;
        Ok(Self { out, columns })
    }

    /// The optional columns this writer writes.
    pub fn columns(&self) -> RecordColumns {
        self.columns
    }

    /// Write one row. The label must be valid (see [`crate::procedure::label_problem`]);
    /// a non-finite number is refused (`InvalidData`): it never reaches a record. A row
    /// must carry the optional values the record has columns for (`InvalidData`
    /// otherwise); values it has no column for are not written.
    pub fn write_row(&mut self, row: &Row<'_>) -> io::Result<()> {
        let values = [
            &row.ref_rate_deg_s,
            &row.ref_force_g,
            &row.gyro_raw,
            &row.accel_raw,
        ];
        let invalid = |what: &str| {
            Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("point {}: {what}", row.point),
            ))
        };
        if values.iter().any(|v| v.iter().any(|x| !x.is_finite()))
            || row.temp_c.is_some_and(|t| !t.is_finite())
            || row.ref_rot_deg.iter().any(|x| !x.is_finite())
        {
            return invalid("refusing to write a non-finite number");
        }
        let t_ns = match (self.columns.t_ns, row.t_ns) {
            (true, None) => return invalid("the record has a t_ns column but the row no time"),
            (true, t) => t,
            (false, _) => None,
        };
        let temp_c = match (self.columns.temp_c, row.temp_c) {
            (true, None) => {
                return invalid("the record has a temp_c column but the row no temperature")
            }
            (true, t) => t,
            (false, _) => None,
        };
        let rotation = row.kind == PointKind::Rotation || row.ref_rot_deg != Vector3::zeros();
        if rotation && !(self.columns.ref_rot && self.columns.t_ns) {
            return invalid("a rotation point needs a record with the t_ns and ref_rot_* columns");
        }
        let o = &mut self.out;
        write!(o, "{},{}", row.point, row.kind.name())?;
        for v in values {
            write!(o, ",{},{},{}", v.x, v.y, v.z)?;
        }
        if let Some(t) = t_ns {
            write!(o, ",{t}")?;
        }
        if let Some(t) = temp_c {
            write!(o, ",{t}")?;
        }
        if self.columns.ref_rot {
            let r = &row.ref_rot_deg;
            write!(o, ",{},{},{}", r.x, r.y, r.z)?;
        }
        o.write_all(b"\n")
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_all(text: &str) -> Result<Vec<(u64, String)>, RecordError> {
        let mut r = RecordReader::new(text.as_bytes());
        let mut out = Vec::new();
        while let Some(row) = r.next_row()? {
            out.push((row.line, row.point.to_string()));
        }
        Ok(out)
    }

    #[test]
    fn comments_anywhere_and_crlf_are_accepted() {
        let text = format!(
            "# a comment\r\n{HEADER}\r\n# another\r\np1,static,0,0,0,0,0,1,0.1,0.2,0.3,0,0,1\r\n\r\np1,static,0,0,0,0,0,1,0.1,0.2,0.3,0,0,1\n"
        );
        let rows = read_all(&text).unwrap();
        assert_eq!(rows, vec![(4, "p1".into()), (6, "p1".into())]);
    }

    #[test]
    fn writer_output_reads_back_bit_exact() {
        let row = Row {
            line: 0,
            point: "zup/+3600@2",
            kind: PointKind::Rate,
            ref_rate_deg_s: Vector3::new(0.0, -0.0, 3600.0),
            ref_force_g: Vector3::new(0.1 + 0.2, 0.0, 1.0),
            gyro_raw: Vector3::new(1.0 / 3.0, -2.5e-300, 3621.6),
            accel_raw: Vector3::new(-0.001, 1e-9, 1.012),
            t_ns: None,
            temp_c: None,
            ref_rot_deg: Vector3::zeros(),
        };
        let mut w = RecordWriter::new(Vec::new(), &["test".into()]).unwrap();
        w.write_row(&row).unwrap();
        let bytes = w.into_inner();
        let text = String::from_utf8(bytes).unwrap();
        let mut r = RecordReader::new(text.as_bytes());
        let back = r.next_row().unwrap().unwrap();
        assert_eq!(back.line, 3);
        assert_eq!(Row { line: 0, ..back }, row);
    }
}
