use super::*;
use crate::procedure::PointKind;

fn point(label: &str, temp_c: Option<f64>) -> PointMean {
    PointMean {
        label: label.into(),
        base: label.into(),
        repeat: 1,
        kind: PointKind::Static,
        ref_rate_deg_s: Vector3::zeros(),
        ref_force_g: Vector3::z(),
        samples: 10,
        first_line: 7,
        gyro_mean: Vector3::zeros(),
        accel_mean: Vector3::z(),
        gyro_var_of_mean: Vector3::zeros(),
        accel_var_of_mean: Vector3::zeros(),
        gyro_peak_abs: Vector3::zeros(),
        accel_peak_abs: Vector3::z(),
        gyro_peak: Default::default(),
        accel_peak: Default::default(),
        temp_c,
        ref_rot_deg: Vector3::zeros(),
        gyro_integral: Vector3::zeros(),
        accel_integral: Vector3::zeros(),
        duration_s: 0.0,
        integral_weight_sq_s2: 0.0,
    }
}

#[test]
fn plateaus_split_where_neighbours_differ_by_more_than_the_tolerance() {
    // A slow drift within a plateau (0.5 °C steps) stays one plateau; the gaps of
    // 10 °C split. Record order is kept inside each plateau.
    let temps = [25.4, -9.8, 25.0, 40.0, -10.0, 25.9, 39.5, -10.3];
    let pts: Vec<PointMean> = temps
        .iter()
        .enumerate()
        .map(|(i, t)| point(&format!("p{i}"), Some(*t)))
        .collect();
    let g = plateaus(&pts, 2.0).unwrap().unwrap();
    assert_eq!(g, vec![vec![1, 4, 7], vec![0, 2, 5], vec![3, 6]]);
    // A tolerance larger than the gaps makes one plateau.
    assert_eq!(plateaus(&pts, 40.0).unwrap().unwrap().len(), 1);
    assert!(matches!(
        plateaus(&pts, 0.0),
        Err(ThermalError::BadTolerance { .. })
    ));
}

#[test]
fn no_temperature_is_not_thermal_and_a_partial_one_is_refused() {
    let none = vec![point("a", None), point("b", None)];
    assert_eq!(plateaus(&none, 2.0).unwrap(), None);
    let mixed = vec![point("a", Some(20.0)), point("b", None)];
    let e = plateaus(&mixed, 2.0).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("`b`") && msg.contains("line 7"), "{msg}");
}

#[test]
fn a_degree_out_of_range_is_refused() {
    let pts = vec![point("a", Some(20.0))];
    let opts = ThermalOptions {
        degree: Some(4),
        ..ThermalOptions::default()
    };
    let e = calibrate_any(&pts, &EstimateOptions::default(), &opts).unwrap_err();
    assert!(e.to_string().contains("degree 4"), "{e}");
}
