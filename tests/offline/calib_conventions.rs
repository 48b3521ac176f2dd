//! The axis and sign conventions, as named tests.
//!
//! Body frame x, y, z of the MIMU, right-handed, z = spin axis. A positive rate is
//! counter-clockwise seen from the tip of the axis (right-hand rule). The reference
//! specific force is the reaction to gravity: +1 g on the axis that points up.

use mimu::estimate::points::split_repeat;
use mimu::estimate::{calibrate_points, Accumulator, EstimateOptions};
use mimu::procedure::{position_force_g, PointKind, Procedure, TestPoint};
use mimu::record::Row;
use mimu::simulate::truth::ImuTruth;
use mimu::simulate::turntable::{simulate_rows, TurntableConfig};
use mimu::units::EARTH_RATE_DEG_S;
use nalgebra::{Rotation3, Vector3};

fn ideal() -> ImuTruth {
    let mut t = ImuTruth::default_unit().without_imperfections();
    t.gyro.model = mimu::model::TraditionalModel::identity();
    t.accel.model = mimu::model::TraditionalModel::identity();
    t
}

fn one_point(
    point: TestPoint,
    latitude_deg: Option<f64>,
) -> Vec<(String, Vector3<f64>, Vector3<f64>)> {
    let proc = Procedure {
        points: vec![point],
        samples_per_point: 2,
        repeats: 1,
    };
    let config = TurntableConfig {
        latitude_deg,
        ..TurntableConfig::default()
    };
    let mut out = Vec::new();
    simulate_rows(&ideal(), &proc, &config, 1, |r: &Row<'_>| {
        out.push((r.point.to_string(), r.gyro_raw, r.accel_raw));
        Ok::<(), ()>(())
    })
    .unwrap();
    out
}

fn paper_point(label: &str) -> TestPoint {
    Procedure::paper()
        .points
        .into_iter()
        .find(|p| p.label == label)
        .unwrap()
}

#[test]
fn z_gyro_reads_positive_for_counterclockwise_table() {
    // z up, the table turning counter-clockwise seen from above (from the tip of z):
    // the rotation that takes body x towards body y.
    let p = paper_point("zup/+10");
    let rotation = Rotation3::from_scaled_axis(p.rate_deg_s.map(f64::to_radians) * 0.1);
    let moved = rotation * Vector3::x();
    assert!(
        moved.y > 0.0,
        "counter-clockwise about +z moves x towards +y"
    );
    assert_eq!(p.rate_deg_s, Vector3::new(0.0, 0.0, 10.0));
    let rows = one_point(p, None);
    assert!(rows
        .iter()
        .all(|(_, g, _)| g.z > 0.0 && (g.z - 10.0).abs() < 1e-12));
}

#[test]
fn x_gyro_reads_positive_for_counterclockwise_rotation_seen_from_the_tip_of_x() {
    let p = paper_point("xup/+6");
    let moved = Rotation3::from_scaled_axis(p.rate_deg_s.map(f64::to_radians)) * Vector3::y();
    assert!(
        moved.z > 0.0,
        "counter-clockwise about +x moves y towards +z"
    );
    let rows = one_point(p, None);
    assert!(rows
        .iter()
        .all(|(_, g, _)| (g.x - 6.0).abs() < 1e-12 && g.y == 0.0));
}

#[test]
fn level_unit_reads_plus_one_g_up() {
    let p = paper_point("zup/static");
    assert_eq!(p.force_g, Vector3::new(0.0, 0.0, 1.0));
    let rows = one_point(p, None);
    assert!(rows
        .iter()
        .all(|(_, _, a)| *a == Vector3::new(0.0, 0.0, 1.0)));
}

#[test]
fn axis_pointing_down_reads_minus_one_g() {
    assert_eq!(
        paper_point("xdown/000").force_g,
        Vector3::new(-1.0, 0.0, 0.0)
    );
    assert_eq!(
        paper_point("ydown/000").force_g,
        Vector3::new(0.0, -1.0, 0.0)
    );
    assert_eq!(
        paper_point("zdown/000").force_g,
        Vector3::new(0.0, 0.0, -1.0)
    );
    // Half a turn later the same axis points up.
    assert_eq!(
        paper_point("zdown/180").force_g,
        Vector3::new(0.0, 0.0, 1.0)
    );
}

#[test]
fn position_angle_turns_by_the_right_hand_rule_about_the_horizontal_axis() {
    // x down, the unit turning +90° about body y (right-hand rule): Earth's up, fixed
    // in space, turns by −90° about y in the body frame, from −x to −z.
    let f = position_force_g(0, 1, 90.0);
    let expected =
        Rotation3::from_scaled_axis(Vector3::y() * (-90f64).to_radians()) * -Vector3::x();
    assert!((f - expected).norm() < 1e-15);
    assert!((f - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15, "{f}");
}

#[test]
fn earth_rate_is_in_the_raw_output_not_in_the_reference() {
    let p = paper_point("zup/static");
    let rows = one_point(p.clone(), Some(45.0));
    assert_eq!(p.rate_deg_s, Vector3::zeros());
    let vertical = EARTH_RATE_DEG_S * 45f64.to_radians().sin();
    for (_, g, _) in rows {
        assert!((g.z - vertical).abs() < 1e-15, "{g}");
        assert!((g.norm() - EARTH_RATE_DEG_S).abs() < 1e-15);
    }
}

#[test]
fn repeat_k_is_the_at_k_label_suffix() {
    let mut proc = Procedure::paper();
    proc.repeats = 3;
    assert_eq!(proc.record_label(&proc.points[0], 2), "xup/static@2");
    assert_eq!(split_repeat("xup/static@2"), ("xup/static", 2));
    proc.repeats = 1;
    assert_eq!(proc.record_label(&proc.points[0], 1), "xup/static");
    assert_eq!(split_repeat("xup/static"), ("xup/static", 1));
}

#[test]
fn opposite_rates_pair_only_within_a_repeat() {
    // Repeat 1 has +Ω only, repeat 2 has −Ω only: nothing pairs.
    let mut acc = Accumulator::new();
    for (label, w) in [("a@1", 10.0), ("a@2", -10.0)] {
        for _ in 0..3 {
            acc.add(&Row {
                line: 0,
                point: label,
                kind: PointKind::Rate,
                ref_rate_deg_s: Vector3::new(0.0, 0.0, w),
                ref_force_g: Vector3::z(),
                gyro_raw: Vector3::new(0.0, 0.0, w),
                accel_raw: Vector3::z(),
                t_ns: None,
                temp_c: None,
                ref_rot_deg: Vector3::zeros(),
            })
            .unwrap();
        }
    }
    let points = acc.finish();
    let refs: Vec<_> = points.iter().collect();
    let rates: Vec<_> = refs
        .iter()
        .copied()
        .filter(|p| p.kind == PointKind::Rate)
        .collect();
    let (pairs, unpaired) = mimu::estimate::gyro::pair(&rates);
    assert!(pairs.is_empty());
    assert_eq!(unpaired, vec!["a@1".to_string(), "a@2".to_string()]);
    assert!(calibrate_points(&points, &EstimateOptions::default()).is_err());
}
