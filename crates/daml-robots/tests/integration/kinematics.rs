//! Forward kinematics against poses worked out by hand from the URDF numbers, Jacobians
//! against finite differences, and resolved-rate control reaching targets.

use daml_core::{Embodiment, Pose};
use daml_robots::{
    human_arm, pose_error_twist, pr2, resolved_rate_step, sawyer, solve_ik, HumanArmDims, IkOptions,
};

fn assert_close(a: [f64; 3], b: [f64; 3], tol: f64, what: &str) {
    for i in 0..3 {
        assert!((a[i] - b[i]).abs() < tol, "{what}: {a:?} vs {b:?}");
    }
}

fn assert_rotation(a: [[f64; 3]; 3], b: [[f64; 3]; 3], tol: f64, what: &str) {
    for i in 0..3 {
        for j in 0..3 {
            assert!((a[i][j] - b[i][j]).abs() < tol, "{what}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn pr2_forward_kinematics_matches_hand_computed_poses() {
    let arm = pr2().unwrap();
    assert_eq!(arm.dof(), 7);
    // q = 0: every joint frame is aligned with the base; the tool is the sum of the offsets
    // torso (-0.05, 0, 0.739675) + pan (0, -0.188, 0) + lift 0.1 + upper arm 0.4 + forearm
    // 0.321 + tool 0.18 along x.
    let p = arm.forward_kinematics(&[0.0; 7]).unwrap();
    assert_close(p.translation, [0.951, -0.188, 0.739675], 1e-9, "pr2 q=0");
    assert_rotation(p.rotation, Pose::IDENTITY.rotation, 1e-12, "pr2 q=0");
    // Shoulder pan -90 deg: the whole 1.001 m arm swings to -y.
    let p = arm
        .forward_kinematics(&[-std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert_close(p.translation, [-0.05, -1.189, 0.739675], 1e-9, "pr2 pan");
    assert_rotation(
        p.rotation,
        [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        1e-12,
        "pr2 pan",
    );
    // Elbow flex -90 deg about y: the forearm + gripper (0.501 m) point straight up from the
    // elbow at (0.45, -0.188, 0.739675).
    let p = arm
        .forward_kinematics(&[0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0])
        .unwrap();
    assert_close(p.translation, [0.45, -0.188, 1.240675], 1e-9, "pr2 elbow");
}

#[test]
fn sawyer_forward_kinematics_matches_hand_computed_pose() {
    let arm = sawyer().unwrap();
    assert_eq!(arm.dof(), 7);
    // q = 0, composing the joint origins by hand: j1 at (0.081, 0.05, 0.317) with rotation
    // [[0,-1,0],[0,0,1],[-1,0,0]]; j2 at (0.221, 0.1925, 0.317); j3 (0.481, 0.1505, 0.317);
    // j4 (0.606, 0.024, 0.317); j5 (0.881, 0.055, 0.317); j6 (0.991, 0.1603, 0.317), whose
    // z axis is base +x; hand 0.0245 + gripper base 0.035 + tip 0.13 further along it.
    let p = arm.forward_kinematics(&[0.0; 7]).unwrap();
    assert_close(p.translation, [1.1805, 0.1603, 0.317], 1e-4, "sawyer q=0");
    let z = [p.rotation[0][2], p.rotation[1][2], p.rotation[2][2]];
    assert_close(z, [1.0, 0.0, 0.0], 1e-4, "sawyer tool z");
}

#[test]
fn human_arm_straight_reach_is_the_sum_of_its_lengths() {
    let dims = HumanArmDims {
        upper_arm: 0.32,
        forearm: 0.25,
        hand: 0.2,
        ..Default::default()
    };
    let arm = human_arm(&dims).unwrap();
    let p = arm.forward_kinematics(&[0.0; 7]).unwrap();
    assert_close(
        p.translation,
        [0.32 + 0.25 + 0.2 * 0.55 / 2.0, 0.0, 0.0],
        1e-9,
        "human q=0",
    );
    assert!((dims.reach() - p.translation[0]).abs() < 1e-12);
    // Elbow bent by -90 deg about y lifts the forearm straight up.
    let p = arm
        .forward_kinematics(&[0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0])
        .unwrap();
    assert_close(
        p.translation,
        [0.32, 0.0, 0.25 + 0.055],
        1e-9,
        "human elbow",
    );
}

#[allow(clippy::needless_range_loop)]
fn check_jacobian(arm: &dyn Embodiment, q: &[f64]) {
    let jac = arm.jacobian(q).unwrap();
    let eps = 1e-6;
    for k in 0..q.len() {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[k] += eps;
        qm[k] -= eps;
        let (pp, pm) = (
            arm.forward_kinematics(&qp).unwrap(),
            arm.forward_kinematics(&qm).unwrap(),
        );
        let p0 = arm.forward_kinematics(q).unwrap();
        for i in 0..3 {
            let fd = (pp.translation[i] - pm.translation[i]) / (2.0 * eps);
            assert!(
                (fd - jac[k][i]).abs() < 1e-6,
                "{} joint {k} linear {i}: fd {fd} vs {}",
                arm.name(),
                jac[k][i]
            );
        }
        // Angular part: rotation from p0 to pp over eps.
        let w = p0.rotation_error_to(&pp);
        for i in 0..3 {
            let fd = w[i] / eps;
            assert!(
                (fd - jac[k][3 + i]).abs() < 1e-4,
                "{} joint {k} angular {i}: fd {fd} vs {}",
                arm.name(),
                jac[k][3 + i]
            );
        }
    }
}

#[test]
fn jacobians_match_finite_differences() {
    let q = [-0.3, 0.4, -1.2, -1.1, 0.7, -0.8, 0.5];
    check_jacobian(&pr2().unwrap(), &q);
    check_jacobian(&sawyer().unwrap(), &[0.2, -0.7, 0.3, 1.4, -0.4, 0.9, 1.0]);
    check_jacobian(
        &human_arm(&HumanArmDims::default()).unwrap(),
        &[0.1, 0.5, 0.2, -1.0, 0.3, 0.2, 0.1],
    );
}

#[allow(clippy::needless_range_loop)]
fn reach_with_resolved_rate(arm: &dyn Embodiment, offset: [f64; 3]) {
    let q0 = arm.home_configuration();
    let start = arm.forward_kinematics(&q0).unwrap();
    let mut target = start;
    for i in 0..3 {
        target.translation[i] += offset[i];
    }
    let mut q = q0;
    for _ in 0..80 {
        let pose = arm.forward_kinematics(&q).unwrap();
        let twist = pose_error_twist(&pose, &target, 2.0, 0.3, 1.0);
        q = resolved_rate_step(arm, &q, &twist, 0.1, 0.02).unwrap().0;
        for (v, l) in q.iter().zip(arm.joint_limits()) {
            assert!(*v >= l.lower && *v <= l.upper);
        }
    }
    let pose = arm.forward_kinematics(&q).unwrap();
    let err: f64 = (0..3)
        .map(|i| (pose.translation[i] - target.translation[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let rot = pose.rotation_error_to(&target);
    let rot_err = (rot[0] * rot[0] + rot[1] * rot[1] + rot[2] * rot[2]).sqrt();
    assert!(
        err < 2e-3,
        "{}: offset {offset:?}: position error {err}, q {q:?}",
        arm.name()
    );
    assert!(rot_err < 1e-2, "{}: rotation error {rot_err}", arm.name());
}

#[test]
fn resolved_rate_control_reaches_targets() {
    let pr2 = pr2().unwrap();
    let sawyer = sawyer().unwrap();
    let human = human_arm(&HumanArmDims::default()).unwrap();
    for offset in [[-0.1, 0.0, 0.05], [0.0, 0.15, -0.05], [-0.05, -0.1, 0.1]] {
        reach_with_resolved_rate(&pr2, offset);
        reach_with_resolved_rate(&sawyer, offset);
        reach_with_resolved_rate(&human, offset);
    }
}

#[test]
fn inverse_kinematics_recovers_a_reachable_pose() {
    let arm = pr2().unwrap();
    let q_true = [-0.6, 0.5, -1.3, -1.2, 0.4, -0.9, 0.3];
    let target = arm.forward_kinematics(&q_true).unwrap();
    let sol = solve_ik(
        &arm,
        &target,
        &arm.home_configuration(),
        &IkOptions::default(),
    )
    .unwrap();
    assert!(sol.converged, "{sol:?}");
    let p = arm.forward_kinematics(&sol.q).unwrap();
    assert_close(p.translation, target.translation, 2e-4, "ik");
}

#[test]
fn velocity_limits_bound_the_commanded_joint_speeds() {
    let arm = pr2().unwrap();
    let q = arm.home_configuration();
    let fast = daml_core::Twist {
        linear: [5.0, -5.0, 5.0],
        angular: [3.0, 0.0, 0.0],
    };
    let qdot = arm.twist_to_joint_velocities(&q, &fast, 0.02).unwrap();
    for (v, l) in qdot.iter().zip(arm.joint_limits()) {
        assert!(v.abs() <= l.velocity + 1e-9);
    }
}

#[test]
fn gripper_points_are_three_non_collinear_points() {
    let arm = pr2().unwrap();
    let pts = arm.gripper_points(&arm.home_configuration()).unwrap();
    let a = [pts[3] - pts[0], pts[4] - pts[1], pts[5] - pts[2]];
    let b = [pts[6] - pts[0], pts[7] - pts[1], pts[8] - pts[2]];
    let cross = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    assert!(cross.iter().map(|c| c * c).sum::<f32>() > 1e-6);
}

#[test]
fn link_shapes_follow_the_joints_and_fingers_open() {
    let arm = pr2().unwrap();
    let q = arm.home_configuration();
    let shapes = arm.link_shapes(&q, 0.0).unwrap();
    assert!(shapes.len() >= 10, "{}", shapes.len());
    let closed = arm.end_effector_shapes(0.0);
    let open = arm.end_effector_shapes(1.0);
    let finger = |s: &[daml_robots::LinkShape]| {
        s.iter()
            .find(|x| x.link == "r_gripper_l_finger_tip_link")
            .unwrap()
            .pose
            .translation[1]
    };
    // The left finger tip moves toward +y of the tool frame as the gripper opens.
    assert!(
        finger(&open) > finger(&closed) + 0.02,
        "{} vs {}",
        finger(&open),
        finger(&closed)
    );
    let sawyer = sawyer().unwrap();
    let f = |s: &[daml_robots::LinkShape]| {
        s.iter()
            .find(|x| x.link == "right_gripper_l_finger")
            .unwrap()
            .pose
            .translation[1]
    };
    assert!(
        (f(&sawyer.end_effector_shapes(1.0)) - f(&sawyer.end_effector_shapes(0.0)) - 0.041667)
            .abs()
            < 1e-9
    );
}
