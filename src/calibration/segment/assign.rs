//! The second pass: each sample inside a segment's window becomes a record row of
//! that point (`t_ns` always, `temp_c` when the log has it); every other sample is
//! counted. Segments are in time order and do not overlap, so the work per sample is
//! a comparison or two.

use super::Segment;
use crate::raw_log::RawSample;
use crate::record::Row;
use nalgebra::Vector3;

/// What the pass did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AssignSummary {
    /// Samples seen.
    pub samples: u64,
    /// Time of the first sample seen, ns.
    pub first_ns: u64,
    /// Rows given to each segment, in the segments' order.
    pub used: Vec<u64>,
    /// Samples in each segment's range (its steady range before the whole-turns
    /// cut): `in_range − used` were left out to make whole turns.
    pub in_range: Vec<u64>,
    /// Samples in no segment's window (transitions, trimmed ends, turn remainders).
    pub unused: u64,
}

/// Turns samples into rows of the segments they fall in.
pub struct Assigner<'a> {
    segments: &'a [Segment],
    current: usize,
    ranged: usize,
    summary: AssignSummary,
}

impl<'a> Assigner<'a> {
    /// An assigner over `segments` (in time order, windows not overlapping).
    pub fn new(segments: &'a [Segment]) -> Self {
        Self {
            segments,
            current: 0,
            ranged: 0,
            summary: AssignSummary {
                used: vec![0; segments.len()],
                in_range: vec![0; segments.len()],
                ..AssignSummary::default()
            },
        }
    }

    /// The row of sample `s`, if it falls in a window (samples in log order).
    #[inline]
    pub fn push(&mut self, s: &RawSample) -> Option<Row<'a>> {
        if self.summary.samples == 0 {
            self.summary.first_ns = s.t_ns;
        }
        self.summary.samples += 1;
        let segs = self.segments;
        while self.ranged < segs.len() && s.t_ns >= segs[self.ranged].range_ns.1 {
            self.ranged += 1;
        }
        if segs
            .get(self.ranged)
            .is_some_and(|r| s.t_ns >= r.range_ns.0)
        {
            self.summary.in_range[self.ranged] += 1;
        }
        while self.current < segs.len() && s.t_ns >= segs[self.current].window_ns.1 {
            self.current += 1;
        }
        match segs.get(self.current) {
            Some(seg) if s.t_ns >= seg.window_ns.0 => {
                self.summary.used[self.current] += 1;
                Some(Row {
                    line: s.line,
                    point: &seg.point,
                    kind: seg.kind,
                    ref_rate_deg_s: seg.ref_rate_deg_s,
                    ref_force_g: seg.ref_force_g,
                    gyro_raw: Vector3::from(s.gyro_raw),
                    accel_raw: Vector3::from(s.accel_raw),
                    t_ns: Some(s.t_ns),
                    temp_c: s.temp_c,
                    ref_rot_deg: seg.ref_rot_deg,
                })
            }
            _ => {
                self.summary.unused += 1;
                None
            }
        }
    }

    /// The counts.
    pub fn finish(self) -> AssignSummary {
        self.summary
    }
}
