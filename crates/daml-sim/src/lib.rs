//! The simulated world of the DAML reproduction.
//!
//! Four rapier3d scenes stand in for the paper's experiments: **pushing** (a target and a
//! distractor; push the target to the robot's resting left gripper), **placing** (drop the
//! held object into the target container among two distractors), **pick-place** (RGB-D; pick
//! the object, place it into the target container) and **sim-push** (Table 3: a 7-DoF arm
//! pushes the target onto a fixed goal with joint-velocity actions). Control runs at 10 Hz
//! over physics sub-steps; an episode is deterministic for its seed.
//!
//! The actor's end effector is a kinematic body that follows the forward kinematics of a
//! `daml-robots` arm after resolved-rate control, so the same code drives the PR2, the
//! Sawyer, a URDF from a file, or a human arm; the arm itself is drawn from the same
//! kinematics by `daml-render`.
//!
//! * [`Scene`]: what makes a scene (layout, expert phases, outcome, render choices); the four
//!   scenes are in [`scenes`], one file each, and [`SceneKind::scene`] is their registry.
//! * [`objects`]: the procedural object and container library with fixed splits.
//! * [`domain`]: robot / human-same-view / human-other-room, backgrounds, lighting.
//! * [`demonstrators`]: the human pool (training and held-out evaluation demonstrators).
//! * [`World`]: one episode; [`World::observe`] and [`World::apply`] are the policy interface.
//! * [`expert`]: scripted robot expert and the human motion generator.
//! * [`record_robot_demo`], [`record_human_demo`]: `daml_core` demos of a task.
//! * [`rollout`]: closed-loop evaluation of any [`Controller`] (e.g. an adapted policy).
//! * [`pose_control`]: driving a policy whose action is a commanded tool pose (the Sawyer's
//!   kinesthetic demos) through twists, with the appendix's test protocol.
//! * [`SimSource`]: the world as a `daml-data` demo source (`paper_repro data generate`).
//! * [`Outcome`]: success, misidentified task, or control failure.

pub mod actor;
pub mod config;
pub mod demonstrators;
pub mod domain;
pub mod error;
pub mod expert;
pub mod layout;
mod math;
pub mod objects;
pub mod outcome;
pub mod pose_control;
pub mod record;
pub mod scene;
pub mod scenes;
pub mod source;
pub mod task;
pub mod view;
pub mod world;

/// Revision of what the world generates for the same settings and seeds. Bump it with any
/// change to the scenes, experts, task sampling or rendering that changes recorded demos (the
/// golden digests in `tests/integration/scenes.rs` pin the rollouts and name the revision
/// they were recorded at). It is part of [`SimSource`]'s generator name and of the experiment caches'
/// keys, so a dataset or trained cell from another revision is not reused.
///
/// History: 1, the first world; 2, a task's objects and containers at least
/// [`source::MIN_TASK_HUE_DISTANCE`] of hue apart (was 0.1 turn); 3, pick-and-place items
/// 5.6-7.2 cm across instead of 3.6-5.2 cm (placing's items are unchanged).
pub const WORLD_REVISION: u32 = 3;

/// The generator name written into every demo and dataset manifest, for example
/// `daml-sim 0.1.0 world r3`.
pub fn generator_name() -> String {
    format!(
        "daml-sim {} world r{WORLD_REVISION}",
        env!("CARGO_PKG_VERSION")
    )
}

pub use actor::{robot_profile, RobotProfile};
pub use config::SimConfig;
pub use demonstrators::{
    demonstrator, demonstrator_pool, Demonstrator, EVAL_DEMONSTRATORS, TRAIN_DEMONSTRATORS,
};
pub use domain::{train_background, Domain, NOVEL_BACKGROUNDS, TRAIN_BACKGROUNDS};
pub use error::{Result, SimError};
pub use expert::{Expert, ExpertCommand, Phase, SceneExpert};
pub use layout::{Layout, SceneLayout};
pub use objects::{
    container_spec, object_spec, ContainerSpec, ObjectSet, ObjectShape, ObjectSpec, Split,
    SplitSizes,
};
pub use outcome::{Outcome, OutcomeCounts, OutcomeKind, SceneOutcome};
pub use pose_control::{
    pose_from_gripper_points, twist_toward, ActionInterface, Driver, PoseFollower, PoseProtocol,
    PoseStage,
};
pub use record::{
    record_human_demo, record_robot_demo, record_robot_demo_in, rollout, run_expert, Controller,
    PolicyController, RobotDemoKind, Rollout,
};
pub use scene::{Control, Scene, StateLayout};
pub use source::{SimSource, SimSourceConfig, TrainingTasks};
pub use task::{sample_task, SceneKind, SceneTask, Targets, TaskSpec};
pub use view::SceneView;
pub use world::{ActorSpec, FirstClose, Observation, World};
