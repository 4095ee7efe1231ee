//! Conversions between the f64 poses of `daml-core` and rapier's f32 glam types, and small
//! vector helpers.

use daml_core::Pose;
use rapier3d::math::{Matrix, Pose as RPose, Rotation, Vector};

/// `daml_core::Pose` to a rapier pose.
pub(crate) fn to_rapier(p: &Pose) -> RPose {
    let r = p.rotation;
    let col = |j: usize| Vector::new(r[0][j] as f32, r[1][j] as f32, r[2][j] as f32);
    let m = Matrix::from_cols(col(0), col(1), col(2));
    RPose::from_parts(
        Vector::new(
            p.translation[0] as f32,
            p.translation[1] as f32,
            p.translation[2] as f32,
        ),
        Rotation::from_mat3(&m).normalize(),
    )
}

/// A rapier pose to `daml_core::Pose`.
pub(crate) fn from_rapier(p: &RPose) -> Pose {
    let m = Matrix::from_quat(p.rotation);
    let mut rotation = [[0.0; 3]; 3];
    for (j, c) in [m.x_axis, m.y_axis, m.z_axis].iter().enumerate() {
        rotation[0][j] = f64::from(c.x);
        rotation[1][j] = f64::from(c.y);
        rotation[2][j] = f64::from(c.z);
    }
    Pose {
        translation: [
            f64::from(p.translation.x),
            f64::from(p.translation.y),
            f64::from(p.translation.z),
        ],
        rotation,
    }
}

/// Rotation matrix from its three columns (the frame's axes in world coordinates).
pub(crate) fn from_columns(x: [f64; 3], y: [f64; 3], z: [f64; 3]) -> [[f64; 3]; 3] {
    [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn scale(a: [f64; 3], k: f64) -> [f64; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

pub(crate) fn planar_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// `a` moved toward `b` by at most `step`.
pub(crate) fn toward(a: [f64; 3], b: [f64; 3], step: f64) -> [f64; 3] {
    let d = sub(b, a);
    let n = norm(d);
    if n <= step || n == 0.0 {
        b
    } else {
        add(a, scale(d, step / n))
    }
}

/// Rotation of a pose as a `daml_render` row-major f32 matrix.
pub(crate) fn render_rotation(p: &Pose) -> [[f32; 3]; 3] {
    let r = p.rotation;
    [
        [r[0][0] as f32, r[0][1] as f32, r[0][2] as f32],
        [r[1][0] as f32, r[1][1] as f32, r[1][2] as f32],
        [r[2][0] as f32, r[2][1] as f32, r[2][2] as f32],
    ]
}

/// Translation of a pose as f32.
pub(crate) fn render_translation(p: &Pose) -> [f32; 3] {
    [
        p.translation[0] as f32,
        p.translation[1] as f32,
        p.translation[2] as f32,
    ]
}
