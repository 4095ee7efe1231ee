//! The linear adaptation objective: one linear layer per time step.

use burn_tensor::{backend::Backend, Tensor};
use daml_core::{AdaptationLoss, Init, LossInput, ParamSet, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::{LossError, LossSpec, NestedLoss, TemplateMassConfig};

/// Options of the `linear` loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearLossConfig {
    /// Output dimension of the linear layer (default 16).
    pub outputs: usize,
    /// Also read the log of the template map's mass around each channel's feature point
    /// (`C` more inputs per time step; [`TemplateMassConfig`], as the `temporal` loss's
    /// option of the same name). Not in the paper; default off (and then left out of the
    /// serialised options).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub template_mass: Option<TemplateMassConfig>,
}

impl Default for LinearLossConfig {
    fn default() -> Self {
        LinearLossConfig {
            outputs: 16,
            template_mass: None,
        }
    }
}

/// `L = mean_t || W [f_t, h_t] + b ||_2`: no coupling between time steps.
#[derive(Debug, Clone)]
pub struct LinearLoss {
    specs: Vec<ParamSpec>,
    outputs: usize,
    template_mass: Option<TemplateMassConfig>,
}

impl LinearLoss {
    /// Builds the loss for activations of the given dimensions.
    pub fn new(
        config: LinearLossConfig,
        feature_dim: usize,
        hidden_dim: usize,
    ) -> Result<Self, LossError> {
        if config.outputs == 0 {
            return Err(LossError::Options {
                loss: "linear".into(),
                reason: "outputs must be positive".into(),
            });
        }
        let mass_inputs = match &config.template_mass {
            Some(mass) => mass.inputs("linear", feature_dim)?,
            None => 0,
        };
        let inputs = feature_dim + mass_inputs + hidden_dim;
        let specs = vec![
            ParamSpec::new(
                "linear.weight",
                &[inputs, config.outputs],
                false,
                Init::Normal {
                    std: (1.0 / inputs as f32).sqrt(),
                },
            ),
            ParamSpec::new("linear.bias", &[config.outputs], false, Init::Zeros),
        ];
        Ok(LinearLoss {
            specs,
            outputs: config.outputs,
            template_mass: config.template_mass,
        })
    }
}

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(LinearLoss::new(
        spec.parse("linear")?,
        spec.feature_dim,
        spec.hidden_dim,
    )?))
}

impl<B: Backend> AdaptationLoss<B> for LinearLoss {
    fn name(&self) -> &str {
        "linear"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let [n, t, _] = input.features.dims();
        let mut parts = vec![input.features.clone()];
        if let Some(mass) = &self.template_mass {
            parts.push(mass.of("linear", input)?);
        }
        parts.push(input.hidden.clone());
        let z = daml_core::concat::cat(parts, 2);
        let [_, _, i] = z.dims();
        let w = psi.tensors()[0].clone().reshape([i, self.outputs]);
        let b = psi.tensors()[1].clone().reshape([1, self.outputs]);
        let y = z.reshape([n * t, i]).matmul(w) + b;
        let per_step = y.powi_scalar(2).sum_dim(1).add_scalar(1e-8).sqrt();
        Ok(per_step.reshape([n, t]).mean_dim(1).reshape([n]))
    }
}
