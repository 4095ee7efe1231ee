//! Shared vocabulary of the DAML reproduction.
//!
//! This crate is deliberately small: it defines the four plugin traits every other
//! crate implements or consumes, the plain data types that travel between them, and
//! dummy implementations for tests.
//!
//! * [`Policy`] — a functional policy: architecture in `self`, parameters passed in a
//!   [`ParamSet`], so one policy runs on the first- and second-order autodiff backends.
//! * [`AdaptationLoss`] — the (learned) inner-loop objective over policy activations.
//! * [`MetaLearner`] — Algorithm 1 (`meta_train_step`) and Algorithm 2 (`adapt`).
//! * [`Embodiment`] — a robot (or human) arm: joints, limits, kinematics, twist control.
//!
//! Demonstrations ([`HumanDemo`], [`RobotDemo`]) and meta-batches ([`MetaBatch`]) are
//! host data (`Vec<f32>` with explicit shapes) so that simulation, storage and learning
//! stay independent; [`MetaBatch::human_observations`] and friends turn them into tensors.

pub mod atomic;
pub mod concat;
pub mod config;
pub mod demo;
pub mod dummy;
pub mod embodiment;
pub mod error;
pub mod learner;
pub mod loss;
pub mod params;
pub mod policy;
pub mod registry;

pub use atomic::write_atomic;
pub use config::{is_default, parse_json_config, parse_toml_config, read_toml_config};
pub use demo::{
    robot_observations, robot_targets, DemoMeta, Frames, HumanDemo, MetaBatch, RobotDemo, Sequence,
    TaskDemos, TaskInfo,
};
pub use embodiment::{Embodiment, JointLimit, Pose, Twist};
pub use error::{CoreError, Result};
pub use learner::{
    state_from_json, state_to_json, Action, AdaptedPolicy, DataShapes, MetaLearner, MetaStepStats,
    WarmStartParts,
};
pub use loss::{AdaptationLoss, LossInput};
pub use params::{Init, ParamSet, ParamSpec, ParamValues};
pub use policy::{
    ActionDistribution, AuxPose, Observations, PixelDistribution, Policy, PolicyOutput, Targets,
};
pub use registry::Registry;

/// The burn tensor API re-exported, so plugin crates agree on one version.
pub use burn_tensor;
