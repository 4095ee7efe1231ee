//! The [`MetaLearner`] trait (the paper's Algorithms 1 and 2) and adapted policies.

use serde::{Deserialize, Serialize};

use crate::{HumanDemo, MetaBatch, Result};

/// Losses of one meta-training (or validation) step, averaged over the tasks.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MetaStepStats {
    /// The full meta-objective that was minimised.
    pub meta_loss: f64,
    /// Its behavioural-cloning part (after adaptation).
    pub bc_loss: f64,
    /// Its auxiliary pose part.
    pub aux_loss: f64,
    /// The inner (adaptation) loss before the first inner step.
    pub inner_loss: f64,
}

/// One action chosen by a policy for one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// Continuous command (end-effector twist, or joint velocities in sim-push).
    pub command: Vec<f32>,
    /// Close the gripper, where the policy has a gripper head.
    pub gripper_close: Option<bool>,
    /// Predicted gripper poses, in the order of the policy's [`crate::Policy::aux_poses`].
    pub poses: Vec<Vec<f32>>,
}

/// A policy adapted to one task, ready for closed-loop control.
pub trait AdaptedPolicy {
    /// Chooses the action for one observation: RGB frame `[3, H, W]` (and optional depth
    /// `[1, H, W]`) plus the robot state.
    fn act(&mut self, rgb: &[f32], depth: Option<&[f32]>, state: &[f32]) -> Result<Action>;
}

/// A meta-learner over a backend `B`.
pub trait MetaLearner {
    /// The policy it returns from [`MetaLearner::adapt`].
    type Adapted: AdaptedPolicy;

    /// Registry name.
    fn name(&self) -> &str;

    /// One outer update from a meta-batch (Algorithm 1, one iteration).
    fn meta_train_step(&mut self, batch: &MetaBatch) -> Result<MetaStepStats>;

    /// The meta-objective on a batch without updating anything (validation).
    fn evaluate(&self, batch: &MetaBatch) -> Result<MetaStepStats>;

    /// Adapts to a new task from one human demo (Algorithm 2).
    fn adapt(&self, demo: &HumanDemo) -> Result<Self::Adapted>;
}
