//! The learner registry: learners chosen by name (`daml`, or a user's own), like the loss
//! registry of `daml-losses`.
//!
//! A learner plugin is one constructor, a [`LearnerConstructor`], that reads its options
//! (a JSON value with `deny_unknown_fields` semantics, `null` for its defaults), the data
//! shapes, the seed and the loss registry from a [`LearnerSpec`], and returns a
//! `Box<dyn MetaLearner>`. Registering it is one line:
//!
//! ```ignore
//! learners.register("my-learner", "what it does", build_my_learner::<B>)?;
//! ```

use daml_core::{AuxPose, DataShapes, MetaLearner, Registry};
use daml_losses::LossConstructor;
use daml_nn::{PatchBackend, PolicyConfig};
use serde::de::DeserializeOwned;

use crate::{build_contextual, build_da_lstm, Daml, DamlConfig, LearnerError};

/// What a learner's constructor gets.
pub struct LearnerSpec<'a, B: burn_tensor::backend::Backend> {
    /// The learner's options (`null`: its defaults).
    pub options: &'a serde_json::Value,
    /// The data shapes to fit the learner to (`None`: keep the sizes its options give,
    /// e.g. when rebuilding from a checkpoint whose options were fitted already).
    pub shapes: Option<&'a DataShapes>,
    /// Seed of the parameter initialisation and of test-time sampling.
    pub seed: u64,
    /// Adaptation losses by name, for learners that take one.
    pub losses: &'a Registry<LossConstructor<B>>,
    /// Where the learner's tensors live.
    pub device: &'a B::Device,
}

impl<B: burn_tensor::backend::Backend> LearnerSpec<'_, B> {
    /// Parses the options as `T` (`null` gives `T::default()`); `learner` names it in the
    /// error. Use a `deny_unknown_fields` struct so that a misspelt option is refused.
    pub fn parse<T: DeserializeOwned + Default>(&self, learner: &str) -> Result<T, LearnerError> {
        if self.options.is_null() {
            return Ok(T::default());
        }
        T::deserialize(self.options)
            .map_err(|e| LearnerError::Config(format!("options of learner '{learner}': {e}")))
    }
}

/// A learner constructor, as registered.
pub type LearnerConstructor<B> =
    fn(&LearnerSpec<'_, B>) -> Result<Box<dyn MetaLearner>, LearnerError>;

/// The built-in learners' names and descriptions, in registration order: what
/// [`builtin_learners`] registers, readable without naming a backend. Code that only needs
/// the names (a config check) reads them here, because building the registry instantiates
/// every learner for its backend, the whole training stack, in the crate that asks.
pub const BUILTIN_LEARNERS: [(&str, &str); 3] = [
    (
        "daml",
        "domain-adaptive meta-learning: MAML with a learned adaptation loss on the human video, exact second order",
    ),
    (
        "contextual",
        "Table 1 baseline: feedforward on the robot observation and the human demo's final image (3 x 100 FC)",
    ),
    (
        "da-lstm",
        "Table 1 baseline: an LSTM (512 units) reads the human video, then acts from the robot observation",
    ),
];

/// The built-in learners: `daml`, `contextual` and `da-lstm`.
pub fn builtin_learners<B: PatchBackend>() -> Registry<LearnerConstructor<B>> {
    let mut r = Registry::new("learner");
    register_builtin(&mut r);
    r
}

/// Registers the built-in learners: each one's row in [`BUILTIN_LEARNERS`] with its
/// constructor here, in the same order.
pub fn register_builtin<B: PatchBackend>(r: &mut Registry<LearnerConstructor<B>>) {
    let constructors: [LearnerConstructor<B>; BUILTIN_LEARNERS.len()] =
        [build_daml::<B>, build_contextual::<B>, build_da_lstm::<B>];
    for ((name, description), build) in BUILTIN_LEARNERS.into_iter().zip(constructors) {
        r.register(name, description, build)
            .expect("built-in learner names are distinct");
    }
}

/// Builds DAML from its options (a [`DamlConfig`], the `daml` table of a run config).
pub fn build_daml<B: PatchBackend>(
    spec: &LearnerSpec<'_, B>,
) -> Result<Box<dyn MetaLearner>, LearnerError> {
    let mut config: DamlConfig = spec.parse("daml")?;
    config.seed = spec.seed;
    if let Some(shapes) = spec.shapes {
        fit_policy(&mut config.policy, shapes)?;
    }
    Ok(Box::new(Daml::<B>::new_with_losses(
        config,
        spec.losses,
        spec.device,
    )?))
}

/// Sets a policy's input and output sizes (image size, depth, state, action and gripper)
/// from the data; a policy that predicts a contact pose the data lacks is an error.
pub fn fit_policy(policy: &mut PolicyConfig, shapes: &DataShapes) -> Result<(), LearnerError> {
    policy.image_height = shapes.image_height;
    policy.image_width = shapes.image_width;
    policy.depth = shapes.depth;
    policy.state_dim = shapes.state_dim;
    policy.action_dim = shapes.action_dim;
    policy.gripper = shapes.gripper;
    if policy.aux_poses.contains(&AuxPose::Contact) && !shapes.contact_pose {
        return Err(LearnerError::Config(format!(
            "the policy predicts a contact pose but the {} demos have none (remove 'contact' from aux_poses)",
            shapes.scene
        )));
    }
    policy.validate()?;
    Ok(())
}

/// The data shapes a policy config works on.
pub fn policy_shapes(policy: &PolicyConfig) -> DataShapes {
    DataShapes {
        scene: String::new(),
        image_height: policy.image_height,
        image_width: policy.image_width,
        depth: policy.depth,
        state_dim: policy.state_dim,
        action_dim: policy.action_dim,
        gripper: policy.gripper,
        final_pose_dim: if policy.aux_poses.is_empty() {
            0
        } else {
            policy.pose_dim
        },
        contact_pose: policy.aux_poses.contains(&AuxPose::Contact),
    }
}
