//! Meta-learners: the paper's Algorithms 1 and 2.
//!
//! [`Daml`] is MAML with a learned adaptation loss: the inner step differentiates a
//! [`daml_core::AdaptationLoss`] of the policy's activations on a human video (no
//! actions, state zero), the outer loss is behavioural cloning on a robot demo, and the
//! meta-gradient is exact second order: the inner step runs on `Autodiff<Autodiff<B>>`
//! whose gradients are themselves tracked on `Autodiff<B>`.
//!
//! The baselines of Table 1 ([`baselines`]: `contextual` and `da-lstm`) share DAML's conv
//! layers and heads as burn modules, trained by behavioural cloning with burn's Adam.
//!
//! Tasks of a meta-batch are batched: the adapted parameters carry one row per task
//! (see [`daml_core::ParamSet`]), so a meta-batch is one forward pass per level.

mod adam;
pub mod baselines;
mod daml;
mod lr_schedule;
mod observation;
mod registry;

pub use adam::{Adam, AdamConfig, AdamState};
pub use baselines::contextual::{build_contextual, ContextualConfig};
pub use baselines::da_lstm::{build_da_lstm, DaLstmConfig};
pub use baselines::learner::{BaselineAdamConfig, BaselineState};
pub use daml::{AdaptedDaml, Daml, DamlConfig, DamlState, LossSelection, MetaGradients};
pub use lr_schedule::{LrSchedule, LrStep};
pub use registry::{
    build_daml, builtin_learners, fit_policy, policy_shapes, register_builtin, LearnerConstructor,
    LearnerSpec, BUILTIN_LEARNERS,
};

use burn_autodiff::Autodiff;
use burn_tensor::backend::Backend;
use daml_core::Policy;

/// A policy usable at every autodiff level the meta-learner needs; implemented
/// automatically for any policy written generically over the backend. `Send + Sync`
/// because the parts of a meta-batch may be computed on several threads at once
/// ([`DamlConfig::task_threads`]); a policy is its architecture (the parameters are passed
/// in), so plain data satisfies it.
pub trait NestedPolicy<B: Backend>:
    Policy<B> + Policy<Autodiff<B>> + Policy<Autodiff<Autodiff<B>>> + Clone + Send + Sync
{
}

impl<B: Backend, T> NestedPolicy<B> for T where
    T: Policy<B> + Policy<Autodiff<B>> + Policy<Autodiff<Autodiff<B>>> + Clone + Send + Sync
{
}

/// Errors of the learner crate.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    /// The learner config is inconsistent.
    #[error("invalid learner config: {0}")]
    Config(String),
    /// A loss could not be built.
    #[error(transparent)]
    Loss(#[from] daml_losses::LossError),
    /// The policy could not be built.
    #[error(transparent)]
    Policy(#[from] daml_nn::NnError),
    /// A core error (shapes, non-finite values, unsupported requests).
    #[error(transparent)]
    Core(#[from] daml_core::CoreError),
}

impl From<LearnerError> for daml_core::CoreError {
    fn from(e: LearnerError) -> Self {
        match e {
            LearnerError::Core(c) => c,
            other => daml_core::CoreError::config("learner", other),
        }
    }
}
