//! Behavioural cloning as an adaptation loss (MIL with robot demos, Table 3).

use burn_tensor::{backend::Backend, Tensor};
use daml_core::{AdaptationLoss, CoreError, LossInput, ParamSet, ParamSpec};

use crate::{LossError, LossSpec, NestedLoss};

/// Uses the policy's own behavioural-cloning loss on the inner demo; no parameters.
#[derive(Debug, Clone, Default)]
pub struct BehaviourCloningLoss;

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    if !(spec.options.is_null() || spec.options.as_object().is_some_and(|o| o.is_empty())) {
        return Err(LossError::Options {
            loss: "bc".into(),
            reason: "takes no options".into(),
        });
    }
    Ok(Box::new(BehaviourCloningLoss))
}

impl<B: Backend> AdaptationLoss<B> for BehaviourCloningLoss {
    fn name(&self) -> &str {
        "bc"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &[]
    }

    fn loss(&self, _psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        input.behaviour_cloning.clone().ok_or_else(|| {
            CoreError::Unsupported(
                "the 'bc' adaptation loss needs an inner demo with actions (robot demos)".into(),
            )
        })
    }

    fn needs_actions(&self) -> bool {
        true
    }
}
