//! Resolved-rate control and inverse kinematics on top of [`Embodiment`].

use daml_core::{Embodiment, Pose, Twist};
use serde::{Deserialize, Serialize};

/// Settings of the damped-least-squares inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IkOptions {
    /// Iterations at most (default 300).
    pub max_iters: usize,
    /// Stop when the position error is below this (metres, default 1e-4).
    pub position_tolerance: f64,
    /// Stop when the rotation error is below this (radians, default 1e-3).
    pub rotation_tolerance: f64,
    /// Damping of the least-squares step (default 0.05).
    pub damping: f64,
    /// Weight of the orientation error against position (default 0.3; 0 solves position only).
    pub rotation_weight: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iters: 300,
            position_tolerance: 1e-4,
            rotation_tolerance: 1e-3,
            damping: 0.05,
            rotation_weight: 0.3,
        }
    }
}

/// Result of [`solve_ik`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint positions (within limits).
    pub q: Vec<f64>,
    /// Remaining position error in metres.
    pub position_error: f64,
    /// Remaining rotation error in radians.
    pub rotation_error: f64,
    /// Whether both tolerances were met.
    pub converged: bool,
}

/// The twist that moves `current` toward `target` in one second with proportional gains,
/// limited to `max_linear` m/s and `max_angular` rad/s.
pub fn pose_error_twist(
    current: &Pose,
    target: &Pose,
    gain: f64,
    max_linear: f64,
    max_angular: f64,
) -> Twist {
    let mut lin = [0.0; 3];
    for (i, l) in lin.iter_mut().enumerate() {
        *l = gain * (target.translation[i] - current.translation[i]);
    }
    let rot = current.rotation_error_to(target);
    let mut ang = [gain * rot[0], gain * rot[1], gain * rot[2]];
    scale_to(&mut lin, max_linear);
    scale_to(&mut ang, max_angular);
    Twist {
        linear: lin,
        angular: ang,
    }
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn scale_to(v: &mut [f64; 3], max: f64) {
    let n = norm(v);
    if n > max && n > 0.0 {
        v.iter_mut().for_each(|x| *x *= max / n);
    }
}

/// One resolved-rate control step: joint velocities realising `twist` (damped least
/// squares, scaled to the velocity limits), integrated for `dt` within the position limits.
/// Returns the new joint positions and the joint velocities actually applied.
pub fn resolved_rate_step(
    arm: &dyn Embodiment,
    q: &[f64],
    twist: &Twist,
    dt: f64,
    damping: f64,
) -> daml_core::Result<(Vec<f64>, Vec<f64>)> {
    let qdot = arm.twist_to_joint_velocities(q, twist, damping)?;
    let next = arm.integrate(q, &qdot, dt);
    let applied = next.iter().zip(q).map(|(a, b)| (a - b) / dt).collect();
    Ok((next, applied))
}

/// Damped-least-squares inverse kinematics from `q0` toward `target` (tool pose in the
/// base frame), respecting position limits by clamping.
pub fn solve_ik(
    arm: &dyn Embodiment,
    target: &Pose,
    q0: &[f64],
    opts: &IkOptions,
) -> daml_core::Result<IkSolution> {
    let mut q = q0.to_vec();
    let limits = arm.joint_limits().to_vec();
    let mut best: Option<IkSolution> = None;
    for _ in 0..opts.max_iters {
        let pose = arm.forward_kinematics(&q)?;
        let dp = [
            target.translation[0] - pose.translation[0],
            target.translation[1] - pose.translation[1],
            target.translation[2] - pose.translation[2],
        ];
        let dr = pose.rotation_error_to(target);
        let (pe, re) = (norm(&dp), norm(&dr));
        let converged = pe < opts.position_tolerance
            && (opts.rotation_weight == 0.0 || re < opts.rotation_tolerance);
        let score = pe + opts.rotation_weight * re;
        if best
            .as_ref()
            .is_none_or(|b| score < b.position_error + opts.rotation_weight * b.rotation_error)
        {
            best = Some(IkSolution {
                q: q.clone(),
                position_error: pe,
                rotation_error: re,
                converged,
            });
        }
        if converged {
            break;
        }
        let w = opts.rotation_weight;
        let mut lin = dp;
        scale_to(&mut lin, 0.1);
        let mut ang = [dr[0] * w, dr[1] * w, dr[2] * w];
        scale_to(&mut ang, 0.3);
        let twist = Twist {
            linear: lin,
            angular: ang,
        };
        let jac = arm.jacobian(&q)?;
        // Weighted DLS without the velocity-limit scaling of the trait's default.
        let mut a = [[0.0; 6]; 6];
        let v = twist.to_array();
        for (i, row) in a.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = jac.iter().map(|c| c[i] * c[j]).sum::<f64>()
                    + if i == j {
                        opts.damping * opts.damping
                    } else {
                        0.0
                    };
            }
        }
        let Some(y) = daml_core::embodiment::solve6(a, v) else {
            break;
        };
        for (k, c) in jac.iter().enumerate() {
            let dq: f64 = (0..6).map(|i| c[i] * y[i]).sum();
            q[k] = (q[k] + dq).clamp(limits[k].lower, limits[k].upper);
        }
    }
    best.ok_or_else(|| {
        daml_core::CoreError::Unsupported(format!(
            "{}: inverse kinematics made no step",
            arm.name()
        ))
    })
}
