//! The [`MetaLearner`] trait (the paper's Algorithms 1 and 2) and adapted policies.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::{CoreError, HumanDemo, MetaBatch, ParamValues, Result, RobotDemo};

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
    /// Norm of the gradient of the update (from [`MetaLearner::meta_train_step`]; `None`
    /// for validation, or where the learner has no gradient).
    #[serde(default)]
    pub grad_norm: Option<f64>,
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

    /// Forgets what the policy carried over from earlier steps (a recurrent state), so that
    /// one trial cannot leak into the next. Evaluation calls it before every trial; the
    /// default does nothing (a feedforward policy has nothing to forget).
    fn reset(&mut self) {}
}

impl<P: AdaptedPolicy + ?Sized> AdaptedPolicy for Box<P> {
    fn act(&mut self, rgb: &[f32], depth: Option<&[f32]>, state: &[f32]) -> Result<Action> {
        (**self).act(rgb, depth, state)
    }

    fn reset(&mut self) {
        (**self).reset()
    }
}

/// The sizes of the data a learner is built for, read from a dataset's robot demos (the
/// pipeline passes them to the learner's constructor when `fit_policy_to_data` is set).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataShapes {
    /// Scene the data comes from (in messages; empty when not known).
    pub scene: String,
    /// Image height in pixels.
    pub image_height: usize,
    /// Image width in pixels.
    pub image_width: usize,
    /// Whether the demos have depth frames `[1, H, W]` beside the RGB ones.
    pub depth: bool,
    /// Robot state dimension.
    pub state_dim: usize,
    /// Action (command) dimension.
    pub action_dim: usize,
    /// Whether the robot demos carry gripper commands.
    pub gripper: bool,
    /// Length of the final gripper pose of a robot demo (0: none).
    pub final_pose_dim: usize,
    /// Whether the robot demos carry a contact pose.
    pub contact_pose: bool,
}

/// A meta-learner, usable as `Box<dyn MetaLearner>` so that the pipeline trains, validates,
/// adapts, checkpoints and exports any registered learner without knowing which one it is.
///
/// The backend and the architecture are the implementation's business; everything that
/// crosses the trait is host data. The state of a checkpoint is JSON
/// ([`MetaLearner::state_json`]): each learner chooses its own layout (see
/// [`state_to_json`] for keeping `f32` values short and exact).
pub trait MetaLearner {
    /// Registry name.
    fn name(&self) -> &str;

    /// One outer update from a meta-batch (Algorithm 1, one iteration). A step whose losses
    /// or gradients are NaN or infinite is refused with [`crate::CoreError::NonFinite`] and
    /// leaves the learner unchanged. The returned stats carry the update's gradient norm
    /// where the learner has one.
    fn meta_train_step(&mut self, batch: &MetaBatch) -> Result<MetaStepStats>;

    /// The meta-objective on a batch without updating anything (validation).
    fn evaluate(&self, batch: &MetaBatch) -> Result<MetaStepStats>;

    /// Adapts to a new task from one human demo (Algorithm 2).
    fn adapt(&self, demo: &HumanDemo) -> Result<Box<dyn AdaptedPolicy>>;

    /// Adapts to a new task from one robot demo, actions included (MIL's conditioning: the
    /// evaluation's `domain = "robot"`, Table 3). The default adapts on the demo's frames as
    /// a video ([`RobotDemo::video`] through [`MetaLearner::adapt`]): a learner whose
    /// adaptation reads no actions ignores them. A learner that can use the actions (DAML
    /// with the behavioural-cloning inner loss) overrides it.
    fn adapt_on_robot_demo(&self, demo: &RobotDemo) -> Result<Box<dyn AdaptedPolicy>> {
        self.adapt(&demo.video())
    }

    /// The policy without any demo (the `unadapted` control of the evaluation: how much
    /// does the demo help?).
    fn unadapted(&self) -> Result<Box<dyn AdaptedPolicy>>;

    /// The sizes of the observations and actions the learner works on (the evaluation
    /// renders its observations at this image size).
    fn shapes(&self) -> DataShapes;

    /// The learner's resolved options (defaults filled in, data shapes fitted, seed set),
    /// in the form its constructor reads them: the run's config records them, so a resumed
    /// run is checked against what was actually built.
    fn options_json(&self) -> Result<serde_json::Value>;

    /// Everything a checkpoint needs to resume the learner bit for bit (parameters,
    /// optimiser state, step count).
    fn state_json(&self) -> Result<serde_json::Value>;

    /// Replaces the learner's state with one from [`MetaLearner::state_json`] of a learner
    /// built with the same options; a state that does not fit is a clear error.
    fn load_state_json(&mut self, state: &serde_json::Value) -> Result<()>;

    /// Starts from the parameters in `state` (a [`MetaLearner::state_json`] of a learner of
    /// the same kind, with the same policy) that `take` names, keeping everything else as
    /// built: the optimiser and the step count always start fresh. This is a run's warm start
    /// (for example meta-training a learned loss on a policy that behavioural-cloning
    /// adaptation trained). A state that does not fit is a clear error and changes nothing.
    /// The default refuses: a learner opts in.
    fn warm_start_json(&mut self, state: &serde_json::Value, take: WarmStartParts) -> Result<()> {
        let _ = (state, take);
        Err(CoreError::Unsupported(format!(
            "learner '{}' cannot start its policy from another run's checkpoint (warm start)",
            self.name()
        )))
    }

    /// The parameters to export (safetensors), under their names (`conv.0.weight`, ...).
    fn named_params(&self) -> Result<ParamValues>;
}

/// What a warm start ([`MetaLearner::warm_start_json`]) takes from another run's state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmStartParts {
    /// The policy's parameters only (default); the adaptation loss starts fresh.
    #[default]
    Policy,
    /// The policy's and the learned adaptation loss's parameters (the other run must have
    /// the same loss options). The inner step size stays as configured.
    PolicyAndLoss,
}

/// A serialisable value as JSON for [`MetaLearner::state_json`], through its text, so that
/// `f32` values keep their shortest decimal form (`serde_json::to_value` would widen them to
/// `f64` digits) and parse back to the same bits.
pub fn state_to_json<T: Serialize>(value: &T) -> Result<serde_json::Value> {
    let text = serde_json::to_string(value)
        .map_err(|e| CoreError::config("learner state", e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| CoreError::config("learner state", e.to_string()))
}

/// The typed state back from [`state_to_json`]; `what` names it in the error.
pub fn state_from_json<T: DeserializeOwned>(value: &serde_json::Value, what: &str) -> Result<T> {
    T::deserialize(value).map_err(|e| CoreError::config(what, e.to_string()))
}
