//! Plateaus matched in order to the procedure's points, repeated `repeats` times.
//!
//! A plateau fits a point when
//! * its rate — the gyro mean less the rest level, over the nominal scale — is within
//!   `rate_rel_tolerance · |Ω| + rate_abs_tolerance_deg_s` of the reference rate
//!   (kind, axis and sign follow: a rest point's reference is 0), and
//! * its accelerometer mean points within `direction_tolerance_deg` of the reference
//!   force (the orientation).
//!
//! **Offsets are removed first**, so that a unit's zero-rate output or offset-binary
//! counts do not matter. The rest level is found among the plateaus by agreement, not
//! by a value near zero: the plateau whose gyro mean has the most others within
//! [`REST_CLUSTER_DEG_S`] of it (a turntable log holds more points at rest, which all
//! read the zero-rate output, than at any one rate; ties go to the one nearest the raw
//! zero), and the rest level is the per-axis median of that group. The accelerometer
//! offset is [`SegmentOptions::raw_midpoint`] when it is given; otherwise, when the
//! plateaus' mean outputs are far from 1 g in size, the centre of the axis-aligned
//! ellipsoid through them ([`accel_offset`]).
//!
//! **Look-alike points.** Consecutive points at rest (kinds `static` and `position`, or
//! `rate` with a zero reference) with the same reference force, such as the paper's
//! `zup/static` then `zup/0`, look the same to the sensor; a table that does not move
//! between them leaves one plateau. Such a run of k points takes either k consecutive
//! fitting plateaus, one each, or one plateau split in k equal consecutive parts, in
//! the procedure's order; any other number is refused.
//!
//! Refusals name the plateau's log time and the point: a plateau that fits the next
//! point instead (the expected one is missing), one followed by a plateau that fits
//! the expected point (an extra one), one that fits neither (a wrong rate or
//! orientation), the log ending before the procedure, or plateaus after its end.

use super::detect::Plateau;
use super::turns::whole_turns;
use super::{log_time_s, Segment, SegmentError, SegmentOptions};
use crate::procedure::{PointKind, Procedure, TestPoint};
use nalgebra::Vector3;

/// Plateaus whose gyro means are within this (°/s, nominal) of each other read the
/// same rate (g-sensitivity moves a MEMS gyro's rest output by up to ~0.4 °/s between
/// orientations; the paper's smallest rate is 6 °/s).
pub const REST_CLUSTER_DEG_S: f64 = 0.5;

/// One expected point: its record label and test point.
struct Expected<'a> {
    label: String,
    point: &'a TestPoint,
}

fn at_rest(p: &TestPoint) -> bool {
    p.kind != PointKind::Rate || p.rate_deg_s == Vector3::zeros()
}

fn look_alike(a: &TestPoint, b: &TestPoint) -> bool {
    at_rest(a) && at_rest(b) && a.force_g == b.force_g
}

/// The gyro output at rest (raw units): the per-axis median of the largest group of
/// plateaus that read the same rate (module docs).
pub fn rest_level(plateaus: &[Plateau], o: &SegmentOptions) -> Vector3<f64> {
    let zero = Vector3::repeat(o.raw_midpoint);
    let tol = REST_CLUSTER_DEG_S * o.gyro_raw_per_deg_s;
    let near = |p: &Plateau| {
        plateaus
            .iter()
            .filter(|q| (q.gyro_mean - p.gyro_mean).norm() <= tol)
            .count()
    };
    let Some(centre) = plateaus.iter().max_by(|a, b| {
        near(a).cmp(&near(b)).then(
            (b.gyro_mean - zero)
                .norm()
                .total_cmp(&(a.gyro_mean - zero).norm()),
        )
    }) else {
        return zero;
    };
    let rest: Vec<&Plateau> = plateaus
        .iter()
        .filter(|q| (q.gyro_mean - centre.gyro_mean).norm() <= tol)
        .collect();
    Vector3::from_fn(|i, _| {
        let mut v: Vec<f64> = rest.iter().map(|p| p.gyro_mean[i]).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    })
}

/// The accelerometer output at zero force (raw units): [`SegmentOptions::raw_midpoint`]
/// when the plateaus' outputs about it are near 1 g in size (median within 0.5–2 g
/// over the nominal scale), else the centre of the axis-aligned ellipsoid through
/// their means, or the midpoint when that fit fails.
pub fn accel_offset(plateaus: &[Plateau], o: &SegmentOptions) -> Vector3<f64> {
    let zero = Vector3::repeat(o.raw_midpoint);
    let mut size: Vec<f64> = plateaus
        .iter()
        .map(|p| (p.accel_mean - zero).norm() / o.accel_raw_per_g)
        .collect();
    if size.is_empty() {
        return zero;
    }
    size.sort_by(f64::total_cmp);
    if (0.5..=2.0).contains(&size[size.len() / 2]) {
        return zero;
    }
    let means: Vec<Vector3<f64>> = plateaus.iter().map(|p| p.accel_mean).collect();
    crate::estimate::free_accel::ellipsoid(&means).map_or(zero, |(c, _)| c)
}

/// The matcher's view of a plateau: nominal rate and force direction.
struct Seen {
    rate_deg_s: Vector3<f64>,
    force_dir: Vector3<f64>,
}

impl Seen {
    fn of(p: &Plateau, rest: &Vector3<f64>, accel0: &Vector3<f64>, o: &SegmentOptions) -> Self {
        Self {
            rate_deg_s: (p.gyro_mean - rest) / o.gyro_raw_per_deg_s,
            force_dir: (p.accel_mean - accel0)
                .try_normalize(1e-300)
                .unwrap_or_else(Vector3::zeros),
        }
    }

    fn describe(&self) -> String {
        let r = self.rate_deg_s;
        let f = self.force_dir;
        format!(
            "rate ({:.2}, {:.2}, {:.2}) °/s, force direction ({:.3}, {:.3}, {:.3})",
            r.x, r.y, r.z, f.x, f.y, f.z
        )
    }

    /// Why the plateau does not fit `p`, if it does not.
    fn misfit(&self, p: &TestPoint, o: &SegmentOptions) -> Option<String> {
        let w = p.rate_deg_s;
        let err = (self.rate_deg_s - w).norm();
        let tol = o.rate_rel_tolerance * w.norm() + o.rate_abs_tolerance_deg_s;
        if err > tol {
            return Some(format!(
                "measured rate ({:.2}, {:.2}, {:.2}) °/s, expected ({}, {}, {}) °/s ± {tol:.2}",
                self.rate_deg_s.x, self.rate_deg_s.y, self.rate_deg_s.z, w.x, w.y, w.z
            ));
        }
        if let Some(f) = p.force_g.try_normalize(0.5) {
            let angle = self.force_dir.dot(&f).clamp(-1.0, 1.0).acos().to_degrees();
            if angle > o.direction_tolerance_deg {
                return Some(format!(
                    "gravity reads along ({:.3}, {:.3}, {:.3}), {angle:.1}° from the expected force ({}, {}, {}) g (tolerance {}°)",
                    self.force_dir.x, self.force_dir.y, self.force_dir.z, p.force_g.x, p.force_g.y, p.force_g.z,
                    o.direction_tolerance_deg
                ));
            }
        }
        None
    }
}

/// Match the plateaus (in log order) to `procedure`'s points over its repeats: one
/// [`Segment`] per point, labelled `name@k`. `first_ns`/`last_ns`: the log's first
/// and last sample times, for messages.
pub fn match_procedure(
    plateaus: &[Plateau],
    procedure: &Procedure,
    o: &SegmentOptions,
    first_ns: u64,
    last_ns: u64,
) -> Result<Vec<Segment>, SegmentError> {
    let expected = expected_points(procedure);
    let groups = look_alike_runs(&expected);
    let rest = rest_level(plateaus, o);
    let accel0 = accel_offset(plateaus, o);
    let m = Matcher {
        plateaus,
        seen: plateaus
            .iter()
            .map(|p| Seen::of(p, &rest, &accel0, o))
            .collect(),
        o,
        first_ns,
    };
    let mut segments = Vec::with_capacity(expected.len());
    let mut i = 0;
    for (g, group) in groups.iter().enumerate() {
        let head = &group[0];
        if i >= plateaus.len() {
            return Err(SegmentError::Ended {
                point: head.label.clone(),
                left: groups[g..].iter().map(|g| g.len()).sum(),
                t_s: log_time_s(last_ns, first_ns),
                t_ns: last_ns,
            });
        }
        if let Some(why) = m.seen[i].misfit(head.point, o) {
            return Err(m.misfit_error(i, head, groups.get(g + 1), why));
        }
        i += m.take_run(i, group, &mut segments)?;
    }
    if i < plateaus.len() {
        let (t_s, t_ns) = m.at(i);
        return Err(SegmentError::Trailing {
            point: expected.last().map(|e| e.label.clone()).unwrap_or_default(),
            count: plateaus.len() - i,
            t_s,
            t_ns,
            what: m.seen[i].describe(),
        });
    }
    Ok(segments)
}

/// The procedure's points over its repeats, labelled `name@k`.
fn expected_points(procedure: &Procedure) -> Vec<Expected<'_>> {
    (1..=procedure.repeats)
        .flat_map(|k| {
            procedure.points.iter().map(move |p| Expected {
                label: format!("{}@{k}", p.label),
                point: p,
            })
        })
        .collect()
}

/// The expected points cut into runs of look-alike points (a run of one otherwise).
fn look_alike_runs<'e, 'p>(expected: &'e [Expected<'p>]) -> Vec<&'e [Expected<'p>]> {
    let mut groups: Vec<&[Expected<'_>]> = Vec::new();
    let mut start = 0;
    for i in 1..=expected.len() {
        if i == expected.len() || !look_alike(expected[i - 1].point, expected[i].point) {
            groups.push(&expected[start..i]);
            start = i;
        }
    }
    groups
}

/// The plateaus as the matcher sees them.
struct Matcher<'a> {
    plateaus: &'a [Plateau],
    /// Each plateau's nominal rate and force direction.
    seen: Vec<Seen>,
    o: &'a SegmentOptions,
    /// The log's first sample time, ns (log times in messages count from it).
    first_ns: u64,
}

impl Matcher<'_> {
    /// Log time (s) and `t_ns` of plateau `i`'s steady start.
    fn at(&self, i: usize) -> (f64, u64) {
        (
            log_time_s(self.plateaus[i].steady_ns.0, self.first_ns),
            self.plateaus[i].steady_ns.0,
        )
    }

    /// Why plateau `i` does not fit `head` (`why`): it fits the next run's first point
    /// (`head` is missing), the next plateau fits `head` (plateau `i` is extra), or
    /// neither (a wrong rate or orientation).
    fn misfit_error(
        &self,
        i: usize,
        head: &Expected<'_>,
        next: Option<&&[Expected<'_>]>,
        why: String,
    ) -> SegmentError {
        let o = self.o;
        let (t_s, t_ns) = self.at(i);
        if let Some(next) = next {
            if self.seen[i].misfit(next[0].point, o).is_none() {
                return SegmentError::Missing {
                    point: head.label.clone(),
                    next: next[0].label.clone(),
                    t_s,
                    t_ns,
                };
            }
        }
        if self
            .seen
            .get(i + 1)
            .is_some_and(|s| s.misfit(head.point, o).is_none())
        {
            return SegmentError::Extra {
                point: head.label.clone(),
                t_s,
                t_ns,
                what: self.seen[i].describe(),
            };
        }
        SegmentError::Mismatch {
            point: head.label.clone(),
            t_s,
            t_ns,
            why,
        }
    }

    /// Give the run `group` its segments from plateau `i` on (which fits its head):
    /// one plateau each, or one plateau cut in equal parts. Returns the plateaus used.
    fn take_run(
        &self,
        i: usize,
        group: &[Expected<'_>],
        segments: &mut Vec<Segment>,
    ) -> Result<usize, SegmentError> {
        let (o, plateaus) = (self.o, self.plateaus);
        let head = &group[0];
        let fitting = (i..plateaus.len().min(i + group.len()))
            .take_while(|&j| self.seen[j].misfit(head.point, o).is_none())
            .count();
        if fitting == group.len() {
            for (e, p) in group.iter().zip(&plateaus[i..]) {
                segments.push(segment(e, p.range_ns, o));
            }
        } else if fitting == 1 {
            let (a, b) = plateaus[i].range_ns;
            let k = group.len() as u64;
            for (j, e) in group.iter().enumerate() {
                let j = j as u64;
                let part = (a + (b - a) * j / k, a + (b - a) * (j + 1) / k);
                segments.push(segment(e, part, o));
            }
        } else {
            let (t_s, t_ns) = self.at(i);
            return Err(SegmentError::LookAlike {
                point: head.label.clone(),
                points: group.len(),
                plateaus: fitting,
                t_s,
                t_ns,
            });
        }
        Ok(fitting)
    }
}

/// The segment of an expected point over `range_ns`, with the whole-turns window of a
/// rate point.
fn segment(e: &Expected<'_>, range_ns: (u64, u64), o: &SegmentOptions) -> Segment {
    let p = e.point;
    windowed(
        e.label.clone(),
        p.kind,
        p.rate_deg_s,
        p.force_g,
        range_ns,
        o.whole_turns,
    )
}

/// A segment over `range_ns` whose window is whole turns of its reference rate (when
/// `whole_turns` and the rate is not 0), else the range.
pub fn windowed(
    point: String,
    kind: PointKind,
    ref_rate_deg_s: Vector3<f64>,
    ref_force_g: Vector3<f64>,
    range_ns: (u64, u64),
    whole: bool,
) -> Segment {
    let turning = whole && kind == PointKind::Rate && ref_rate_deg_s.norm() > 0.0;
    let turned = turning
        .then(|| whole_turns(range_ns, ref_rate_deg_s.norm()))
        .flatten();
    Segment {
        point,
        kind,
        ref_rate_deg_s,
        ref_force_g,
        range_ns,
        window_ns: turned.map_or(range_ns, |t| t.0),
        turns: turned.map(|t| t.1),
        short_of_a_turn: turning && turned.is_none(),
        ref_rot_deg: Vector3::zeros(),
    }
}
