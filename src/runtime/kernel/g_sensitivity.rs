//! The gyro's g-sensitivity in the kernels' coefficients: the direct form folded into
//! one 3×6 map on the raw inputs, the traditional `H` in wire units.
//!
//! Direct: `ω = K_g N_g + G f + b_g` with `f = K_a N_a + b_a` is
//! `ω = K_g N_g + (G K_a) N_a + (G b_a + b_g)`, a constant-coefficient map of the six
//! raw columns: no inverse, and no per-sample dependency on the accelerometer's output.
//! Traditional: `ω = S_g⁻¹ (N_g − c_g − H f)` is the same form with `G = −S_g⁻¹ H`.

use super::soa::{Lane, MulAdd};
use super::{Affine, Affine6, WIRE_SCALE};
use crate::model::{DirectModel, Imu};
use nalgebra::Matrix3;

/// The gyro's map of the six raw columns with `g_deg_s_per_g` (°/s per g) folded in,
/// computed in f64 and rounded once: rad/s from raw gyro and accelerometer outputs.
pub fn fold_g<T: Lane>(direct: &Imu<DirectModel>, g_deg_s_per_g: &Matrix3<f64>) -> Affine6<T> {
    let gs = WIRE_SCALE.0;
    let (kg, ka) = (&direct.gyro.k, &direct.accel.k);
    let m_force = g_deg_s_per_g * ka;
    let b = g_deg_s_per_g * direct.accel.bias + direct.gyro.bias;
    Affine6 {
        m: std::array::from_fn(|r| {
            std::array::from_fn(|c| {
                T::from_f64(
                    gs * if c < 3 {
                        kg[(r, c)]
                    } else {
                        m_force[(r, c - 3)]
                    },
                )
            })
        }),
        b: std::array::from_fn(|r| T::from_f64(gs * b[r])),
    }
}

/// The direct `G` (°/s per g) of a traditional `H` (raw gyro units per g), given the
/// gyro's direct form `K_g = S_g⁻¹`: `G = −K_g H`.
pub(super) fn direct_of_h(gyro: &DirectModel, h_raw_per_g: &Matrix3<f64>) -> Matrix3<f64> {
    -(gyro.k * h_raw_per_g)
}

/// `H` in raw gyro units per m/s² (the kernels' force is in m/s²), in the lane type.
pub(super) fn h_lanes<T: Lane>(h_raw_per_g: &Matrix3<f64>) -> [[T; 3]; 3] {
    let as_ = WIRE_SCALE.1;
    std::array::from_fn(|r| std::array::from_fn(|c| T::from_f64(h_raw_per_g[(r, c)] / as_)))
}

/// `G` in wire units (rad/s per m/s²), in the lane type: what [`fold_lanes`] takes.
pub(super) fn g_wire_lanes<T: Lane>(g_deg_s_per_g: &Matrix3<f64>) -> [[T; 3]; 3] {
    let (gs, as_) = WIRE_SCALE;
    std::array::from_fn(|r| std::array::from_fn(|c| T::from_f64(g_deg_s_per_g[(r, c)] * gs / as_)))
}

/// [`fold_g`] in the lane type, from the wire-unit maps of both triads at one
/// temperature and `G` in wire units: what the thermal `direct` does per run of equal
/// temperatures and per sample, with the same operations (and so the same bits) in
/// both. Helper functions, not closures: a closure may stay out of line of the
/// `#[target_feature]` loop (see `soa`'s note).
#[inline(always)]
pub(super) fn fold_lanes<T: Lane, F: MulAdd>(
    gyro: &Affine<T>,
    accel: &Affine<T>,
    g_wire: &[[T; 3]; 3],
) -> Affine6<T> {
    Affine6 {
        m: [
            fold_row::<T, F>(gyro, accel, g_wire, 0),
            fold_row::<T, F>(gyro, accel, g_wire, 1),
            fold_row::<T, F>(gyro, accel, g_wire, 2),
        ],
        b: [
            fold_offset::<T, F>(gyro, accel, g_wire, 0),
            fold_offset::<T, F>(gyro, accel, g_wire, 1),
            fold_offset::<T, F>(gyro, accel, g_wire, 2),
        ],
    }
}

/// Row `r` of the 3×6 map: `K_g`'s row, then `(G K_a)`'s.
#[inline(always)]
fn fold_row<T: Lane, F: MulAdd>(
    gyro: &Affine<T>,
    accel: &Affine<T>,
    g: &[[T; 3]; 3],
    r: usize,
) -> [T; 6] {
    let k = &gyro.m[r];
    [
        k[0],
        k[1],
        k[2],
        fold_col::<T, F>(&accel.m, &g[r], 0),
        fold_col::<T, F>(&accel.m, &g[r], 1),
        fold_col::<T, F>(&accel.m, &g[r], 2),
    ]
}

/// `Σ_k g_row[k] a[k][c]`: one element of `G K_a`.
#[inline(always)]
fn fold_col<T: Lane, F: MulAdd>(a: &[[T; 3]; 3], g_row: &[T; 3], c: usize) -> T {
    F::madd(
        g_row[2],
        a[2][c],
        F::madd(g_row[1], a[1][c], g_row[0] * a[0][c]),
    )
}

/// Element `r` of `G b_a + b_g`.
#[inline(always)]
fn fold_offset<T: Lane, F: MulAdd>(
    gyro: &Affine<T>,
    accel: &Affine<T>,
    g: &[[T; 3]; 3],
    r: usize,
) -> T {
    let b = &accel.b;
    F::madd(
        g[r][2],
        b[2],
        F::madd(g[r][1], b[1], F::madd(g[r][0], b[0], gyro.b[r])),
    )
}
