//! Robot and human arms for the DAML simulation, read from URDF.
//!
//! [`UrdfArm`] turns a URDF (parsed with `urdf-rs`) into a [`daml_core::Embodiment`]: the
//! joint chain from a base link to a tool link, forward kinematics, the geometric Jacobian,
//! joint limits and a home configuration; the trait's damped-least-squares resolved-rate
//! control turns the paper's action (a gripper twist) into joint motion. [`UrdfArm::link_shapes`]
//! poses the primitive link geometry for rendering, with the gripper fingers at a chosen
//! opening. [`presets`] holds the project's PR2 and Sawyer (URDF compiled in from `robots/`),
//! and [`human`] builds a human arm with parameterised dimensions and colours.
//!
//! Frames are Z-up; a [`daml_core::Pose`] maps tool-frame points into the base frame.

pub mod chain;
pub mod control;
pub mod error;
pub mod geometry;
pub mod human;
pub mod presets;

pub use chain::{ArmSpec, UrdfArm};
pub use control::{pose_error_twist, resolved_rate_step, solve_ik, IkOptions, IkSolution};
pub use error::{Result, RobotError};
pub use geometry::{Geometry, LinkShape};
pub use human::{
    human_arm, human_arm_urdf, human_arm_urdf_portable, HumanArmDims, HUMAN_BASE_LINK, HUMAN_HOME,
    HUMAN_TOOL_LINK,
};
pub use presets::{pr2, robot_by_name, robot_from_file, sawyer, ROBOT_NAMES};
