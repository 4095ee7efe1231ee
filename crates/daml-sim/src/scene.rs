//! The [`Scene`] trait: everything that makes one scene differ from another.
//!
//! A scene is a stateless value (`&'static dyn Scene`, from [`SceneKind::scene`]); the
//! episode's state lives in [`World`](crate::World). What a scene decides is split into
//! small traits, each beside the machinery that asks it:
//!
//! * [`Scene`] (here): its name and the data it produces (episode length, action, state,
//!   which demonstrators can show it);
//! * [`SceneTask`]: what a task of the scene holds;
//! * [`SceneLayout`]: what it builds (objects, containers and
//!   their placement, the actor's start pose and gripper opening);
//! * [`SceneView`]: its render-related choices (camera, props,
//!   depth);
//! * [`SceneExpert`]: the scripted expert's phases;
//! * [`SceneOutcome`]: success and the failure's reason.
//!
//! Optional hooks have default methods; the scenes themselves are in [`crate::scenes`].

use daml_data::Domain as DataDomain;

use crate::expert::SceneExpert;
use crate::layout::SceneLayout;
use crate::outcome::SceneOutcome;
use crate::task::SceneTask;
use crate::view::SceneView;

#[cfg(doc)]
use crate::task::SceneKind;

/// One scene: its name and the data it produces, with the parts it is built from.
pub trait Scene:
    SceneTask + SceneLayout + SceneView + SceneExpert + SceneOutcome + Send + Sync
{
    /// The scene's name: its [`SceneKind`]'s serialised (kebab-case) name.
    fn name(&self) -> &'static str;

    /// Other names [`SceneKind::parse`] accepts.
    fn aliases(&self) -> &'static [&'static str] {
        &[]
    }

    /// Control steps of an episode at 10 Hz.
    fn episode_steps(&self) -> usize;

    /// What the actor's continuous action commands.
    fn control(&self) -> Control {
        Control::Twist
    }

    /// Whether the robot's action includes a gripper command.
    fn has_gripper_action(&self) -> bool {
        false
    }

    /// What the robot state holds.
    fn state_layout(&self) -> StateLayout {
        StateLayout::GRIPPER_POINTS
    }

    /// Whether only a teleoperated robot acts (no human demonstrator, no kinesthetic guide).
    fn robot_only(&self) -> bool {
        false
    }

    /// The human domains a dataset of the scene records by default.
    fn human_domains(&self) -> Vec<DataDomain> {
        vec![DataDomain::HumanSameView]
    }
}

/// What a scene's continuous action commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// A 6-D world-frame tool twist `[v; w]`.
    Twist,
    /// The joint velocities of a 7-DoF arm.
    JointVelocities,
}

impl Control {
    /// Dimension of the action: 6 for a twist, 7 joint velocities.
    pub fn dim(self) -> usize {
        match self {
            Control::Twist => 6,
            Control::JointVelocities => 7,
        }
    }
}

/// What the robot state vector holds, in order: the joint angles and velocities (if any),
/// the 9-D gripper points, and the gripper's opening (if it is part of the state).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateLayout {
    /// Joints whose angles and then velocities come before the gripper points (0: none).
    pub joints: usize,
    /// Whether the gripper's opening comes after the gripper points.
    pub opening: bool,
}

impl StateLayout {
    /// The 9-D gripper points alone.
    pub const GRIPPER_POINTS: StateLayout = StateLayout {
        joints: 0,
        opening: false,
    };

    /// Dimension of the state.
    pub fn dim(self) -> usize {
        2 * self.joints + 9 + usize::from(self.opening)
    }
}
