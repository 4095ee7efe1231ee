//! The learned temporal adaptation objective (paper, "Learned Temporal Adaptation
//! Objectives" and "Learned Adaptation Objective Architecture").

use burn_tensor::{backend::Backend, Tensor};
use daml_core::{AdaptationLoss, LossInput, ParamSet, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::conv_stack::{check_layers, push_layer_specs, run_layers, LayerParams};
use crate::{l2_norm_per_task, LossError, LossSpec, NestedLoss, TemplateMassConfig};

/// One temporal convolution layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemporalLayerConfig {
    /// Output channels.
    pub filters: usize,
    /// Kernel length in time steps.
    pub kernel: usize,
}

/// Options of the `temporal` loss. Default: the paper's / reference's two `10x1` layers of
/// 32 filters and a `1x1` layer of 16, on both `f` and `h`, without biases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TemporalLossConfig {
    /// Layers, ReLU between them, none after the last.
    pub layers: Vec<TemporalLayerConfig>,
    /// Apply a loss head on the feature points `f`.
    pub on_features: bool,
    /// Apply a loss head on the last hidden layer `h`.
    pub on_hidden: bool,
    /// Learned biases in the temporal convolutions.
    pub bias: bool,
    /// Also feed the feature head the squared distance between every two channels' feature
    /// points at each time step (`C^2` more inputs for `C` channels). Not in the paper: it
    /// lets the loss read a relation between objects, such as the item that ends in one
    /// still container, which a stack of linear maps of the positions followed by an L2
    /// norm can only form through products of its outputs. Default false (and then left out
    /// of the serialised options, so earlier runs' cache keys stay valid).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub pairwise_distances: bool,
    /// Also feed the feature head the log of the template map's mass around each channel's
    /// feature point at each time step (`C` more inputs; [`TemplateMassConfig`]). Not in
    /// the paper: with a policy whose inner step adapts only its pose heads' template, it
    /// is the one way a loss of the policy's activations reaches the template other than
    /// through the map's mean point. Default off (and then left out of the serialised
    /// options).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub template_mass: Option<TemplateMassConfig>,
}

impl Default for TemporalLossConfig {
    fn default() -> Self {
        TemporalLossConfig {
            layers: vec![
                TemporalLayerConfig {
                    filters: 32,
                    kernel: 10,
                },
                TemporalLayerConfig {
                    filters: 32,
                    kernel: 10,
                },
                TemporalLayerConfig {
                    filters: 16,
                    kernel: 1,
                },
            ],
            on_features: true,
            on_hidden: true,
            bias: false,
            pairwise_distances: false,
            template_mass: None,
        }
    }
}

/// `L_psi1(f) + L_psi2(h)`, each `|| conv1d stack ||_2`.
#[derive(Debug, Clone)]
pub struct TemporalLoss {
    config: TemporalLossConfig,
    specs: Vec<ParamSpec>,
    /// For each head (f, h): its layers' parameter indices.
    heads: Vec<(Head, Vec<LayerParams>)>,
}

#[derive(Debug, Clone, Copy)]
enum Head {
    Features,
    Hidden,
}

impl TemporalLoss {
    /// Builds the loss for activations of the given dimensions.
    pub fn new(
        config: TemporalLossConfig,
        feature_dim: usize,
        hidden_dim: usize,
    ) -> Result<Self, LossError> {
        let bad = |reason: &str| {
            Err(LossError::Options {
                loss: "temporal".into(),
                reason: reason.into(),
            })
        };
        check_layers("temporal", &config.layers)?;
        if !config.on_features && !config.on_hidden {
            return bad("at least one of on_features and on_hidden must be true");
        }
        if config.pairwise_distances && (!config.on_features || !feature_dim.is_multiple_of(2)) {
            return bad(
                "pairwise_distances needs on_features and feature points (x, y) per channel",
            );
        }
        let channels = feature_dim / 2;
        let mut features_in = if config.pairwise_distances {
            feature_dim + channels * channels
        } else {
            feature_dim
        };
        if let Some(mass) = &config.template_mass {
            if !config.on_features {
                return bad("template_mass needs on_features");
            }
            features_in += mass.inputs("temporal", feature_dim)?;
        }
        let mut specs = Vec::new();
        let mut heads = Vec::new();
        for (head, name, dim, on) in [
            (Head::Features, "features", features_in, config.on_features),
            (Head::Hidden, "hidden", hidden_dim, config.on_hidden),
        ] {
            if !on {
                continue;
            }
            let layers = push_layer_specs(&mut specs, name, &config.layers, dim, config.bias);
            heads.push((head, layers));
        }
        Ok(TemporalLoss {
            config,
            specs,
            heads,
        })
    }
}

impl TemporalLoss {
    /// Its parameter specs, for a loss that embeds it (`channel-temporal`).
    pub(crate) fn specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    /// The feature head's input: `f`, and the options' extra inputs after it.
    fn feature_inputs<B: Backend>(&self, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 3>> {
        let f = input.features.clone();
        let mut parts = vec![f.clone()];
        if self.config.pairwise_distances {
            parts.push(pairwise_squared_distances(f));
        }
        if let Some(mass) = &self.config.template_mass {
            parts.push(mass.of("temporal", input)?);
        }
        Ok(if parts.len() == 1 {
            parts.remove(0)
        } else {
            daml_core::concat::cat(parts, 2)
        })
    }
}

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(TemporalLoss::new(
        spec.parse("temporal")?,
        spec.feature_dim,
        spec.hidden_dim,
    )?))
}

/// `[N, T, 2C]` feature points laid out `[x_1..x_C, y_1..y_C]` -> `[N, T, C*C]`, the squared
/// distance between the points of every two channels (tensor ops only, so exact at every
/// autodiff level).
fn pairwise_squared_distances<B: Backend>(features: Tensor<B, 3>) -> Tensor<B, 3> {
    let [n, t, f] = features.dims();
    let c = f / 2;
    // [N, T, 2, C]: axis 2 is the coordinate.
    let points = features.reshape([n, t, 2, c]);
    let rows: Tensor<B, 5> = points.clone().unsqueeze_dim::<5>(4);
    let cols: Tensor<B, 5> = points.unsqueeze_dim::<5>(3);
    // [N, T, 2, C, C] -> sum over the coordinate -> [N, T, C*C].
    (rows - cols)
        .powi_scalar(2)
        .sum_dim(2)
        .reshape([n, t, c * c])
}

impl<B: Backend> AdaptationLoss<B> for TemporalLoss {
    fn name(&self) -> &str {
        "temporal"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let mut total: Option<Tensor<B, 1>> = None;
        for (head, layers) in &self.heads {
            let mut x = match head {
                Head::Features => self.feature_inputs(input)?,
                Head::Hidden => input.hidden.clone(),
            };
            x = run_layers(psi, layers, &self.config.layers, x);
            let norm = l2_norm_per_task(x);
            total = Some(match total {
                Some(t) => t + norm,
                None => norm,
            });
        }
        Ok(total.expect("at least one head"))
    }
}
