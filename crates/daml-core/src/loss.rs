//! The [`AdaptationLoss`] trait: the objective of the inner (adaptation) step.

use burn_tensor::{backend::Backend, Tensor};

use crate::{ParamSet, ParamSpec, PixelDistribution, Result};

/// What an adaptation loss sees of a policy run on the inner demo.
#[derive(Debug, Clone)]
pub struct LossInput<B: Backend> {
    /// Feature points `[N, T, F]`.
    pub features: Tensor<B, 3>,
    /// Last hidden layer `[N, T, H]`.
    pub hidden: Tensor<B, 3>,
    /// Behavioural-cloning loss per demo `[N]`, present only when the inner demo has
    /// actions (MIL with robot demos); learned losses ignore it.
    pub behaviour_cloning: Option<Tensor<B, 1>>,
    /// The policy's auxiliary pose loss per demo `[N]` on the inner demo's poses, present
    /// only when the inner demo has actions and the loss asks for it
    /// ([`AdaptationLoss::needs_poses`]).
    pub pose_error: Option<Tensor<B, 1>>,
    /// The feature point `[N, T, 2]` the policy's pose heads attend to, where it has one
    /// ([`crate::PolicyOutput::attended_point`]).
    pub attended_point: Option<Tensor<B, 3>>,
    /// The weights `[R, C]` over the channels that make `attended_point`
    /// ([`crate::PolicyOutput::attention`]).
    pub attention: Option<Tensor<B, 2>>,
    /// The distribution over pixels whose mean is `attended_point`
    /// ([`crate::PolicyOutput::attended_map`]).
    pub attended_map: Option<PixelDistribution<B>>,
}

/// A (learned or fixed) objective over policy activations of one demo per task.
///
/// Its parameters psi are meta-learned together with the policy initialisation; a fixed
/// loss declares no parameters. Implement generically over `B` like [`crate::Policy`].
pub trait AdaptationLoss<B: Backend> {
    /// Registry name (`temporal`, `linear`, `bc`, ...).
    fn name(&self) -> &str;

    /// The loss parameters psi (empty for a fixed loss).
    fn param_specs(&self) -> &[ParamSpec];

    /// The loss per task `[N]`; `psi` has shared rows (`R = 1`).
    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> Result<Tensor<B, 1>>;

    /// Whether the loss needs the inner demo's actions (behavioural cloning).
    fn needs_actions(&self) -> bool {
        false
    }

    /// Whether the loss needs the policy's auxiliary pose loss on the inner demo
    /// ([`LossInput::pose_error`]; default false). Only a loss that needs actions gets it.
    fn needs_poses(&self) -> bool {
        false
    }

    /// Whether the loss takes the feature points as constants (default false). The learner
    /// then hands them over cut from every gradient: the inner step's, and the
    /// meta-gradient's through it (a stop-gradient at one level of `Autodiff<Autodiff<B>>`
    /// would still leave the second-order path to the conv layers), so meta-training cannot
    /// shape the demo's points through this loss.
    fn holds_features(&self) -> bool {
        false
    }
}
