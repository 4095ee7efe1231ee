//! The project's robots: URDF text compiled in, the chain that forms each arm and its home
//! configuration.

use std::path::Path;

use crate::chain::{ArmSpec, UrdfArm};
use crate::Result;

/// `robots/pr2/pr2_right_arm.urdf`.
pub const PR2_URDF: &str = include_str!("../../../robots/pr2/pr2_right_arm.urdf");
/// `robots/sawyer/sawyer_arm.urdf`.
pub const SAWYER_URDF: &str = include_str!("../../../robots/sawyer/sawyer_arm.urdf");

/// PR2 right arm: base `base_link`, tool `r_gripper_tool_frame` (tool x axis = approach
/// direction, fingers open along tool y).
pub fn pr2_spec() -> ArmSpec {
    ArmSpec {
        name: "pr2".into(),
        base_link: "base_link".into(),
        tool_link: "r_gripper_tool_frame".into(),
        // Elbow out to the right, gripper pointing down at the table in front (found by
        // inverse kinematics from random starts, preferring a low, outward elbow away from
        // the joint limits, so the arm hides little of the table from the head camera).
        home: Some(vec![-0.67, 0.16, -1.41, -1.9, -1.67, -1.77, -0.36]),
    }
}

/// Sawyer arm: base `base`, tool `right_gripper_tip` (tool z axis = approach direction,
/// fingers open along tool y).
pub fn sawyer_spec() -> ArmSpec {
    ArmSpec {
        name: "sawyer".into(),
        base_link: "base".into(),
        tool_link: "right_gripper_tip".into(),
        home: Some(vec![0.0, -0.6, 0.0, 1.6, 0.0, 0.6, 1.6]),
    }
}

/// The PR2 right arm.
pub fn pr2() -> Result<UrdfArm> {
    UrdfArm::from_urdf_str(PR2_URDF, "robots/pr2/pr2_right_arm.urdf", &pr2_spec())
}

/// The Sawyer arm.
pub fn sawyer() -> Result<UrdfArm> {
    UrdfArm::from_urdf_str(SAWYER_URDF, "robots/sawyer/sawyer_arm.urdf", &sawyer_spec())
}

/// Names accepted by [`robot_by_name`].
pub const ROBOT_NAMES: [&str; 2] = ["pr2", "sawyer"];

/// A built-in robot by name (`pr2` or `sawyer`).
pub fn robot_by_name(name: &str) -> Result<UrdfArm> {
    match name {
        "pr2" => pr2(),
        "sawyer" => sawyer(),
        other => Err(crate::RobotError::MissingLink {
            origin: format!("built-in robots ({})", ROBOT_NAMES.join(", ")),
            link: other.into(),
        }),
    }
}

/// A robot from a URDF file that follows the chain of the built-in robot `like`
/// (same base and tool link names, same number of joints for the home configuration;
/// the middle of the joint ranges when the count differs).
pub fn robot_from_file(path: &Path, like: &str) -> Result<UrdfArm> {
    let mut spec = match like {
        "sawyer" => sawyer_spec(),
        _ => pr2_spec(),
    };
    match UrdfArm::from_file(path, &spec) {
        Err(crate::RobotError::BadConfiguration { .. }) => {
            spec.home = None;
            UrdfArm::from_file(path, &spec)
        }
        other => other,
    }
}
