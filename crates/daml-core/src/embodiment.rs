//! The [`Embodiment`] trait: an arm the policy (or a demonstrator) controls.
//!
//! Math is plain `f64` arrays so this crate needs no linear-algebra dependency. Frames:
//! the world is Z-up; a [`Pose`] maps points from the end-effector frame to the base frame.

use serde::{Deserialize, Serialize};

use crate::{CoreError, Result};

/// A rigid transform: `p_base = rotation * p_local + translation`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Translation in metres.
    pub translation: [f64; 3],
    /// Rotation matrix, row-major.
    pub rotation: [[f64; 3]; 3],
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        translation: [0.0; 3],
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };

    /// A pure translation.
    pub fn from_translation(t: [f64; 3]) -> Pose {
        Pose {
            translation: t,
            ..Pose::IDENTITY
        }
    }

    /// Rotation of `angle` radians about the unit `axis`, then translation `t`.
    pub fn from_axis_angle(axis: [f64; 3], angle: f64, t: [f64; 3]) -> Pose {
        let [x, y, z] = axis;
        let (s, c) = angle.sin_cos();
        let v = 1.0 - c;
        Pose {
            translation: t,
            rotation: [
                [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
                [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
                [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
            ],
        }
    }

    /// Roll-pitch-yaw (URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)) and translation.
    pub fn from_rpy(rpy: [f64; 3], t: [f64; 3]) -> Pose {
        let rx = Pose::from_axis_angle([1.0, 0.0, 0.0], rpy[0], [0.0; 3]);
        let ry = Pose::from_axis_angle([0.0, 1.0, 0.0], rpy[1], [0.0; 3]);
        let rz = Pose::from_axis_angle([0.0, 0.0, 1.0], rpy[2], [0.0; 3]);
        let mut p = rz.compose(&ry).compose(&rx);
        p.translation = t;
        p
    }

    /// `self * other` (apply `other` first).
    pub fn compose(&self, other: &Pose) -> Pose {
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3)
                    .map(|k| self.rotation[i][k] * other.rotation[k][j])
                    .sum();
            }
        }
        Pose {
            translation: self.transform_point(other.translation),
            rotation: r,
        }
    }

    /// Rotates a vector.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    /// Transforms a point.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.rotate(p);
        [
            q[0] + self.translation[0],
            q[1] + self.translation[1],
            q[2] + self.translation[2],
        ]
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let r = &self.rotation;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let inv = Pose {
            translation: [0.0; 3],
            rotation: rt,
        };
        let t = inv.rotate(self.translation);
        Pose {
            translation: [-t[0], -t[1], -t[2]],
            rotation: rt,
        }
    }

    /// Axis-angle vector (axis * angle) of the rotation from `self` to `target`, in the
    /// base frame: the angular error a resolved-rate controller drives to zero.
    pub fn rotation_error_to(&self, target: &Pose) -> [f64; 3] {
        let rel = target.compose(&Pose {
            translation: [0.0; 3],
            rotation: self.inverse().rotation,
        });
        let r = rel.rotation;
        let cos = ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
        let angle = cos.acos();
        let v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
        let s = angle.sin();
        if s.abs() < 1e-9 {
            if angle < 1e-9 {
                return [0.0; 3];
            }
            // angle ~ pi: axis from the diagonal.
            let axis = [
                ((r[0][0] + 1.0) / 2.0).max(0.0).sqrt(),
                ((r[1][1] + 1.0) / 2.0).max(0.0).sqrt(),
                ((r[2][2] + 1.0) / 2.0).max(0.0).sqrt(),
            ];
            return [axis[0] * angle, axis[1] * angle, axis[2] * angle];
        }
        let k = angle / (2.0 * s);
        [v[0] * k, v[1] * k, v[2] * k]
    }
}

/// End-effector velocity: linear (m/s) and angular (rad/s) in the base frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity.
    pub linear: [f64; 3],
    /// Angular velocity.
    pub angular: [f64; 3],
}

impl Twist {
    /// As a 6-vector `[linear, angular]`.
    pub fn to_array(&self) -> [f64; 6] {
        let [a, b, c] = self.linear;
        let [d, e, f] = self.angular;
        [a, b, c, d, e, f]
    }
}

/// Limits of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimit {
    /// Lower position limit (rad or m); `-inf` for continuous joints.
    pub lower: f64,
    /// Upper position limit; `+inf` for continuous joints.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
}

/// A kinematic arm.
///
/// Implementors provide joints, forward kinematics and the Jacobian; resolved-rate
/// control, joint integration and the policy's 9-D gripper-point state have default
/// implementations built on those.
pub trait Embodiment: Send + Sync {
    /// Name (`pr2`, `sawyer`, `human`, ...).
    fn name(&self) -> &str;

    /// Names of the actuated arm joints, base to tip.
    fn joint_names(&self) -> &[String];

    /// Limits of the actuated joints, in the order of [`Embodiment::joint_names`].
    fn joint_limits(&self) -> &[JointLimit];

    /// A comfortable starting configuration.
    fn home_configuration(&self) -> Vec<f64>;

    /// End-effector (tool frame) pose in the base frame for joint positions `q`.
    fn forward_kinematics(&self, q: &[f64]) -> Result<Pose>;

    /// Geometric Jacobian at `q`: one column per joint, each `[v_x, v_y, v_z, w_x, w_y, w_z]`
    /// in the base frame, for the tool-frame origin.
    fn jacobian(&self, q: &[f64]) -> Result<Vec<[f64; 6]>>;

    /// Points on the gripper, in the tool frame, whose base-frame positions form the
    /// policy's 9-D pose state. Must be non-collinear.
    fn gripper_point_offsets(&self) -> [[f64; 3]; 3] {
        [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]]
    }

    /// The 9-D gripper-point state at `q`.
    fn gripper_points(&self, q: &[f64]) -> Result<[f32; 9]> {
        let pose = self.forward_kinematics(q)?;
        let mut out = [0.0f32; 9];
        for (i, p) in self.gripper_point_offsets().iter().enumerate() {
            let w = pose.transform_point(*p);
            out[3 * i..3 * i + 3].copy_from_slice(&[w[0] as f32, w[1] as f32, w[2] as f32]);
        }
        Ok(out)
    }

    /// Damped-least-squares resolved-rate control: joint velocities realising `twist`
    /// at `q`, `qdot = J^T (J J^T + damping^2 I)^-1 v`, scaled down together so that
    /// no joint exceeds its velocity limit.
    fn twist_to_joint_velocities(
        &self,
        q: &[f64],
        twist: &Twist,
        damping: f64,
    ) -> Result<Vec<f64>> {
        let jac = self.jacobian(q)?;
        let v = twist.to_array();
        let mut a = [[0.0; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = jac.iter().map(|c| c[i] * c[j]).sum::<f64>()
                    + if i == j { damping * damping } else { 0.0 };
            }
        }
        let y = solve6(a, v).ok_or_else(|| {
            CoreError::Unsupported(format!("{}: singular damped Jacobian", self.name()))
        })?;
        let mut qdot: Vec<f64> = jac
            .iter()
            .map(|c| (0..6).map(|i| c[i] * y[i]).sum())
            .collect();
        let limits = self.joint_limits();
        let scale = qdot
            .iter()
            .zip(limits)
            .map(|(v, l)| {
                if v.abs() > l.velocity {
                    l.velocity / v.abs()
                } else {
                    1.0
                }
            })
            .fold(1.0f64, f64::min);
        qdot.iter_mut().for_each(|v| *v *= scale);
        Ok(qdot)
    }

    /// Integrates `qdot` for `dt` seconds, clamping to position limits.
    fn integrate(&self, q: &[f64], qdot: &[f64], dt: f64) -> Vec<f64> {
        q.iter()
            .zip(qdot)
            .zip(self.joint_limits())
            .map(|((q, v), l)| (q + v * dt).clamp(l.lower, l.upper))
            .collect()
    }
}

/// Solves the 6x6 system `a x = b` by Gaussian elimination with partial pivoting.
pub fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let piv = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let (top, below) = a.split_at_mut(col + 1);
        let pivot = &top[col];
        let (b_top, b_below) = b.split_at_mut(col + 1);
        for (row, b_row) in below.iter_mut().zip(b_below.iter_mut()) {
            let f = row[col] / pivot[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot[col..]) {
                *x -= f * p;
            }
            *b_row -= f * b_top[col];
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_inverse_round_trip() {
        let p = Pose::from_rpy([0.3, -0.2, 1.1], [0.1, 0.2, 0.3]);
        let q = p.compose(&p.inverse());
        for i in 0..3 {
            assert!(q.translation[i].abs() < 1e-12);
            for j in 0..3 {
                assert!((q.rotation[i][j] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rotation_error_recovers_axis_angle() {
        let a = Pose::from_rpy([0.1, 0.2, 0.3], [0.0; 3]);
        let delta = Pose::from_axis_angle([0.0, 0.0, 1.0], 0.4, [0.0; 3]);
        let b = delta.compose(&a);
        let e = a.rotation_error_to(&b);
        assert!(
            (e[2] - 0.4).abs() < 1e-9 && e[0].abs() < 1e-9 && e[1].abs() < 1e-9,
            "{e:?}"
        );
    }
}
