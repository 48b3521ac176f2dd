//! The segments file (CSV, docs/formats.md "Segments file"): where each test point is
//! in a raw log and its measured reference, replacing detection.
//!
//! ```text
//! start_ns,end_ns,point,kind,ref_wx,ref_wy,ref_wz,ref_fx,ref_fy,ref_fz[,ref_rot_x,ref_rot_y,ref_rot_z]
//! ```
//!
//! One line per point: the samples with `start_ns ≤ t_ns ≤ end_ns` (the log's time
//! base) are its rows; `point` its record label (`name@k` for repeat k); `kind`
//! `static`, `rate` or `position`; `ref_w*` the reference rate in the body frame, °/s
//! (Earth rate excluded; e.g. the table encoder's measured rate), `ref_f*` the
//! reference specific force, g. Lines are in time order and do not overlap. `#` lines
//! are comments; blank lines are skipped. The optional `ref_rot_*` columns are a
//! `rotation` point's turn (rotation vector, body frame, °; docs/formats.md §1): its
//! window should run from rest before the turn to rest after it, since the turn is
//! integrated over the window's samples; every other kind has them 0. Lines, fields
//! and numbers are read by [`crate::csv_fields`] ([`SegmentError::SegmentsField`]).

use super::matching::windowed;
use super::{Segment, SegmentError};
use crate::csv_fields::{
    self, field_count, first_mismatch, is_blank, read_bare_line, split_fields, trim_blank, utf8,
    FieldError,
};
use crate::procedure::PointKind;
use nalgebra::Vector3;
use std::collections::HashMap;
use std::io::{self, BufRead, Write};

/// The header without the rotation columns.
pub const HEADER: &str = "start_ns,end_ns,point,kind,ref_wx,ref_wy,ref_wz,ref_fx,ref_fy,ref_fz";

/// The columns, the last three optional.
pub const COLUMNS: [&str; 13] = [
    "start_ns",
    "end_ns",
    "point",
    "kind",
    "ref_wx",
    "ref_wy",
    "ref_wz",
    "ref_fx",
    "ref_fy",
    "ref_fz",
    "ref_rot_x",
    "ref_rot_y",
    "ref_rot_z",
];

/// One line of a segments file.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentLine {
    /// First sample time of the point, ns (inclusive).
    pub start_ns: u64,
    /// Last sample time, ns (inclusive).
    pub end_ns: u64,
    /// Record label.
    pub point: String,
    /// Kind.
    pub kind: PointKind,
    /// Reference rate, body frame, °/s.
    pub ref_rate_deg_s: Vector3<f64>,
    /// Reference specific force, body frame, g.
    pub ref_force_g: Vector3<f64>,
    /// A `rotation` point's turn, rotation vector in the body frame, ° (zero on other
    /// kinds).
    pub ref_rot_deg: Vector3<f64>,
}

/// A field error as a segments file says it: `line N, column C: name: cause`.
pub(super) fn field_problem(e: &FieldError) -> String {
    let column = e.column().map(|c| format!(", column {c}"));
    let name = e.name().map(|n| format!("{n}: "));
    format!(
        "line {}{}: {}{}",
        e.line(),
        column.unwrap_or_default(),
        name.unwrap_or_default(),
        e.cause()
    )
}

fn bad(line: u64, column: Option<usize>, problem: impl Into<String>) -> SegmentError {
    SegmentError::SegmentsFile {
        line,
        column,
        problem: problem.into(),
    }
}

/// Read a segments file.
pub fn read(mut reader: impl BufRead) -> Result<Vec<SegmentLine>, SegmentError> {
    let mut buf = Vec::new();
    let mut line = 0u64;
    let mut columns = 0usize;
    let mut out: Vec<SegmentLine> = Vec::new();
    let mut labels: HashMap<String, (usize, u64)> = HashMap::new();
    while read_bare_line(&mut reader, &mut buf, &mut line)? {
        if buf.first() == Some(&b'#') || is_blank(&buf) {
            continue;
        }
        let text = utf8(&buf, line)?;
        let mut f: [&str; 13] = [""; 13];
        let found = split_fields(text, &mut f);
        if columns == 0 {
            columns = header(line, &f, found)?;
            continue;
        }
        field_count(line, columns, found)?;
        let s = parse_line(line, &f, columns)?;
        check_order(line, &s, &out, &mut labels)?;
        out.push(s);
    }
    if columns == 0 {
        return Err(bad(line, None, format!("no header: expected `{HEADER}`")));
    }
    if out.is_empty() {
        return Err(bad(line, None, "a header but no segments"));
    }
    Ok(out)
}

/// The header's column count (10, or 13 with the rotation columns), or its refusal
/// naming the first wrong column.
fn header(line: u64, f: &[&str; 13], found: usize) -> Result<usize, SegmentError> {
    let want = &COLUMNS[..if found == 13 { 13 } else { 10 }];
    let fields = f.map(trim_blank);
    if let Some(c) = first_mismatch(&fields[..found.min(13)], want) {
        return Err(bad(
            line,
            Some(c + 1),
            format!(
                "wrong header: expected `{HEADER}` (optionally `,ref_rot_x,ref_rot_y,ref_rot_z`), column {} should be `{}`",
                c + 1,
                want.get(c).copied().unwrap_or("<end of line>")
            ),
        ));
    }
    match found {
        10 | 13 => Ok(found),
        _ => Err(bad(
            line,
            None,
            format!("wrong header: expected `{HEADER}`"),
        )),
    }
}

/// One segment line's fields, each checked (the column named on refusal).
fn parse_line(line: u64, f: &[&str; 13], columns: usize) -> Result<SegmentLine, SegmentError> {
    let time = |c: usize| csv_fields::time_ns(f[c], line, c, COLUMNS[c]);
    let (start_ns, end_ns) = (time(0)?, time(1)?);
    if end_ns < start_ns {
        return Err(bad(
            line,
            Some(2),
            format!("end_ns {end_ns} is before start_ns {start_ns}"),
        ));
    }
    let point = f[2];
    if point.is_empty() || point != point.trim() || point.chars().any(char::is_control) {
        return Err(bad(
            line,
            Some(3),
            "point: a label must be non-empty, without white space at its ends or control characters",
        ));
    }
    let kind = PointKind::parse(f[3]).ok_or_else(|| {
        bad(
            line,
            Some(4),
            format!(
                "unknown kind `{}` (static, rate, position or rotation)",
                f[3].escape_debug()
            ),
        )
    })?;
    let v = numbers(line, f, columns)?;
    check_rotation(line, kind, &v[6..9], columns)?;
    Ok(SegmentLine {
        start_ns,
        end_ns,
        point: point.to_string(),
        kind,
        ref_rate_deg_s: Vector3::new(v[0], v[1], v[2]),
        ref_force_g: Vector3::new(v[3], v[4], v[5]),
        ref_rot_deg: Vector3::new(v[6], v[7], v[8]),
    })
}

/// The reference columns (5 on) as numbers; absent rotation columns are 0.
fn numbers(line: u64, f: &[&str; 13], columns: usize) -> Result<[f64; 9], SegmentError> {
    let mut v = [0.0; 9];
    for (i, slot) in v.iter_mut().enumerate().take(columns - 4) {
        let c = i + 4;
        *slot = csv_fields::number(f[c], false, line, c, COLUMNS[c])?;
    }
    Ok(v)
}

/// Segments in time order without overlap; a label reused only with the same kind
/// and references (`labels`: each label's first index in `out` and its line).
fn check_order(
    line: u64,
    s: &SegmentLine,
    out: &[SegmentLine],
    labels: &mut HashMap<String, (usize, u64)>,
) -> Result<(), SegmentError> {
    if let Some(prev) = out.last() {
        if s.start_ns <= prev.end_ns {
            return Err(bad(
                line,
                Some(1),
                format!(
                    "start_ns {} is not after the previous segment's end_ns {} (`{}`): segments are in time order and do not overlap",
                    s.start_ns, prev.end_ns, prev.point
                ),
            ));
        }
    }
    if let Some(&(i, first)) = labels.get(&s.point) {
        let o = &out[i];
        if (o.kind, o.ref_rate_deg_s, o.ref_force_g, o.ref_rot_deg)
            != (s.kind, s.ref_rate_deg_s, s.ref_force_g, s.ref_rot_deg)
        {
            return Err(bad(
                line,
                Some(3),
                format!(
                    "point `{}` has another kind or reference on line {first}",
                    s.point
                ),
            ));
        }
    } else {
        labels.insert(s.point.clone(), (out.len(), line));
    }
    Ok(())
}

/// A `rotation` line needs its turn (the `ref_rot_*` columns, not all 0); any other
/// kind has none.
fn check_rotation(
    line: u64,
    kind: PointKind,
    rot: &[f64],
    columns: usize,
) -> Result<(), SegmentError> {
    let turned = rot.iter().any(|&r| r != 0.0);
    if kind == PointKind::Rotation && !turned {
        let problem = if columns == 13 {
            "kind rotation: ref_rot_x, ref_rot_y, ref_rot_z are all 0; give the turn's rotation vector (deg, body frame)"
        } else {
            "kind rotation needs the turn's angle: add the columns ref_rot_x,ref_rot_y,ref_rot_z to the header and give its rotation vector (deg, body frame)"
        };
        return Err(bad(line, Some(4), problem));
    }
    if let Some(i) = rot.iter().position(|&r| r != 0.0) {
        if kind != PointKind::Rotation {
            return Err(bad(
                line,
                Some(i + 11),
                format!(
                    "{}: only rotation points have a rotation (this one is `{}`)",
                    COLUMNS[i + 10],
                    kind.name()
                ),
            ));
        }
    }
    Ok(())
}

/// Read the segments file at `path`.
pub fn read_path(path: &std::path::Path) -> Result<Vec<SegmentLine>, SegmentError> {
    read(io::BufReader::new(std::fs::File::open(path)?))
}

/// The segments of a file's lines; rate points windowed to whole turns when `whole`.
pub fn to_segments(lines: &[SegmentLine], whole: bool) -> Vec<Segment> {
    lines
        .iter()
        .map(|l| Segment {
            ref_rot_deg: l.ref_rot_deg,
            ..windowed(
                l.point.clone(),
                l.kind,
                l.ref_rate_deg_s,
                l.ref_force_g,
                (l.start_ns, l.end_ns + 1),
                whole,
            )
        })
        .collect()
}

/// Write a segments file: `comments` as `#` lines, the header (with the `ref_rot_*`
/// columns when a line is a rotation), one line per segment (numbers in shortest
/// round-trip form).
pub fn write<W: Write>(mut out: W, comments: &[String], lines: &[SegmentLine]) -> io::Result<W> {
    for c in comments {
        for l in c.lines() {
            writeln!(out, "# {l}")?;
        }
    }
    let rot = lines.iter().any(|l| l.kind == PointKind::Rotation);
    writeln!(out, "{}", COLUMNS[..if rot { 13 } else { 10 }].join(","))?;
    for l in lines {
        let (w, f, r) = (l.ref_rate_deg_s, l.ref_force_g, l.ref_rot_deg);
        write!(
            out,
            "{},{},{},{},{},{},{},{},{},{}",
            l.start_ns,
            l.end_ns,
            l.point,
            l.kind.name(),
            w.x,
            w.y,
            w.z,
            f.x,
            f.y,
            f.z
        )?;
        if rot {
            write!(out, ",{},{},{}", r.x, r.y, r.z)?;
        }
        writeln!(out)?;
    }
    Ok(out)
}

/// The segments of a detection as file lines (the window's samples: `end_ns` is the
/// window's last ns).
pub fn lines_of(segments: &[Segment]) -> Vec<SegmentLine> {
    segments
        .iter()
        .map(|s| SegmentLine {
            start_ns: s.window_ns.0,
            end_ns: s.window_ns.1.saturating_sub(1),
            point: s.point.clone(),
            kind: s.kind,
            ref_rate_deg_s: s.ref_rate_deg_s,
            ref_force_g: s.ref_force_g,
            ref_rot_deg: s.ref_rot_deg,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_round_trips_and_bad_lines_name_line_and_column() {
        let lines = vec![
            SegmentLine {
                start_ns: 10,
                end_ns: 20,
                point: "zup/+40@1".into(),
                kind: PointKind::Rate,
                ref_rate_deg_s: Vector3::new(0.0, 0.0, 39.998),
                ref_force_g: Vector3::z(),
                ref_rot_deg: Vector3::zeros(),
            },
            SegmentLine {
                start_ns: 30,
                end_ns: 40,
                point: "zup/static@1".into(),
                kind: PointKind::Static,
                ref_rate_deg_s: Vector3::zeros(),
                ref_force_g: Vector3::z(),
                ref_rot_deg: Vector3::zeros(),
            },
        ];
        let text = write(Vec::new(), &["c".into()], &lines).unwrap();
        assert_eq!(read(&text[..]).unwrap(), lines);
        let h = format!("{HEADER}\n");
        let e = read(format!("{h}1,2,a,spin,0,0,0,0,0,1\n").as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 2, column 4"), "{e}");
        let e = read(format!("{h}1,2,a,rate,0,x,0,0,0,1\n").as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 2, column 6"), "{e}");
        let e =
            read(format!("{h}5,9,a,rate,0,0,1,0,0,1\n# c\n9,12,b,rate,0,0,1,0,0,1\n").as_bytes())
                .unwrap_err();
        assert!(e.to_string().contains("line 4, column 1"), "{e}");
        let e = read("start_ns,end,point\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 1, column 2"), "{e}");
        // A rotation needs its turn, and only a rotation has one.
        let e = read(format!("{h}1,2,a,rotation,0,0,0,0,0,1\n").as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 2, column 4"), "{e}");
        assert!(e.to_string().contains("ref_rot_x"), "{e}");
        let h13 = format!("{}\n", COLUMNS.join(","));
        let e = read(format!("{h13}1,2,a,static,0,0,0,0,0,1,0,5,0\n").as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 2, column 12"), "{e}");
    }

    // The issue said "segments files refuse `rotation`": they carry it now, and a
    // file with a turn round-trips with the rotation columns.
    #[test]
    fn a_segments_file_carries_rotation_points() {
        let turn = SegmentLine {
            start_ns: 50,
            end_ns: 90,
            point: "turn/x".into(),
            kind: PointKind::Rotation,
            ref_rate_deg_s: Vector3::zeros(),
            ref_force_g: Vector3::z(),
            ref_rot_deg: Vector3::new(90.5, 0.0, 0.0),
        };
        let hold = SegmentLine {
            kind: PointKind::Position,
            point: "hold/zup".into(),
            start_ns: 10,
            end_ns: 40,
            ref_rot_deg: Vector3::zeros(),
            ..turn.clone()
        };
        let lines = vec![hold, turn];
        let text = write(Vec::new(), &[], &lines).unwrap();
        assert!(String::from_utf8_lossy(&text).contains(",ref_rot_z\n"));
        assert_eq!(read(&text[..]).unwrap(), lines);
        let segs = to_segments(&lines, true);
        assert_eq!(segs[1].ref_rot_deg, Vector3::new(90.5, 0.0, 0.0));
        assert_eq!(segs[1].window_ns, (50, 91));
    }
}
