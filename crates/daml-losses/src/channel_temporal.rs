//! A temporal adaptation loss whose feature head is shared across the feature channels
//! (`channel-temporal`; not in the paper).
//!
//! The paper's temporal loss runs one stack of 1-D convolutions over the concatenated
//! feature points `f = [x_1..x_C, y_1..y_C]`, so each channel has weights of its own. What
//! a channel stands for depends on the colours of a task's objects, and in placing the
//! target is marked by a *relation*: the item ends in one container, whose own point does
//! not move. To read that for any channel, the paper's loss must learn the same relation
//! once per channel. A supervised probe on the placing data
//! (`daml-pipeline/examples/container_matching.rs`) shows what that costs: a network without
//! weights shared across channels memorises the training objects and barely generalises.
//!
//! Here the feature head is applied to every channel with the same weights (the channels
//! are a batch axis). Its input for channel `c` at time `t` is the channel's point, its
//! offset from a learned reference point `r(t) = sum_d softmax(v)_d f_d(t)` (the weights
//! `v` are learned, so the reference can become the hand, the item, or the mean point), and
//! a learned projection of the last hidden layer `h(t)` (the same for every channel). The
//! output's L2 norm over channels and time is added to the paper's head on `h`. The loss is
//! then equivariant to the order of the channels, and its gradient on a channel's feature
//! gate is the same function of that channel's trajectory for every channel.

use burn_tensor::{activation, backend::Backend, Tensor};
use daml_core::{AdaptationLoss, Init, LossInput, ParamSet, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::conv_stack::{check_layers, push_layer_specs, run_layers, LayerParams};
use crate::temporal::{TemporalLayerConfig, TemporalLoss, TemporalLossConfig};
use crate::{l2_norm_per_task, LossError, LossSpec, NestedLoss};

/// Options of the `channel-temporal` loss. Default: the temporal loss's layers on each
/// channel, a 4-D projection of `h` as context, and the paper's head on `h`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelTemporalLossConfig {
    /// Layers of the per-channel head, ReLU between them, none after the last.
    pub layers: Vec<TemporalLayerConfig>,
    /// Dimension of the projection of `h` given to every channel (0: none).
    pub context_dim: usize,
    /// Also apply the paper's temporal head on `h` (its `layers` and no biases).
    pub on_hidden: bool,
    /// Learned biases in the per-channel convolutions.
    pub bias: bool,
}

impl Default for ChannelTemporalLossConfig {
    fn default() -> Self {
        ChannelTemporalLossConfig {
            layers: TemporalLossConfig::default().layers,
            context_dim: 4,
            on_hidden: true,
            bias: true,
        }
    }
}

/// The per-channel head plus (optionally) the paper's head on `h`.
#[derive(Debug, Clone)]
pub struct ChannelTemporalLoss {
    config: ChannelTemporalLossConfig,
    specs: Vec<ParamSpec>,
    /// The head on `h` (its parameters come first in `specs`).
    hidden: Option<TemporalLoss>,
    channels: usize,
    /// Index of the reference logits `[C]`.
    reference: usize,
    /// Index of the context projection `[H, context_dim]`.
    context: Option<usize>,
    /// The per-channel layers' (weight, bias) indices.
    layers: Vec<LayerParams>,
}

/// Inputs per channel and time step besides the context: the point and its offset from the
/// reference point.
const POINT_INPUTS: usize = 4;

impl ChannelTemporalLoss {
    /// Builds the loss for activations of the given dimensions.
    pub fn new(
        config: ChannelTemporalLossConfig,
        feature_dim: usize,
        hidden_dim: usize,
    ) -> Result<Self, LossError> {
        check_layers("channel-temporal", &config.layers)?;
        if feature_dim == 0 || !feature_dim.is_multiple_of(2) {
            return Err(LossError::Options {
                loss: "channel-temporal".into(),
                reason: "the policy's feature points must be (x, y) per channel".into(),
            });
        }
        let hidden = config
            .on_hidden
            .then(|| {
                TemporalLoss::new(
                    TemporalLossConfig {
                        layers: config.layers.clone(),
                        on_features: false,
                        on_hidden: true,
                        bias: false,
                        pairwise_distances: false,
                        template_mass: None,
                    },
                    feature_dim,
                    hidden_dim,
                )
            })
            .transpose()?;
        let mut specs: Vec<ParamSpec> = hidden
            .as_ref()
            .map(|h| h.specs().to_vec())
            .unwrap_or_default();
        let channels = feature_dim / 2;
        specs.push(ParamSpec::new(
            "channel.reference",
            &[channels],
            false,
            Init::Zeros,
        ));
        let reference = specs.len() - 1;
        let context = (config.context_dim > 0).then(|| {
            specs.push(ParamSpec::new(
                "channel.context",
                &[hidden_dim, config.context_dim],
                false,
                Init::Normal {
                    std: (1.0 / hidden_dim.max(1) as f32).sqrt(),
                },
            ));
            specs.len() - 1
        });
        let layers = push_layer_specs(
            &mut specs,
            "channel",
            &config.layers,
            POINT_INPUTS + config.context_dim,
            config.bias,
        );
        Ok(ChannelTemporalLoss {
            config,
            specs,
            hidden,
            channels,
            reference,
            context,
            layers,
        })
    }

    /// The per-channel head's input `[N * C, T, 4 + context_dim]`.
    fn channel_inputs<B: Backend>(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> Tensor<B, 3> {
        let [n, t, _] = input.features.dims();
        let c = self.channels;
        // [N, T, 2, C] -> [N, C, T, 2]
        let points = input
            .features
            .clone()
            .reshape([n, t, 2, c])
            .permute([0, 3, 1, 2]);
        let weights = activation::softmax(psi.tensors()[self.reference].clone().reshape([1, c]), 1)
            .reshape([1, c, 1, 1]);
        let reference = (points.clone() * weights).sum_dim(1); // [N, 1, T, 2]
        let offsets = points.clone() - reference;
        let mut parts = vec![points, offsets];
        if let Some(i) = self.context {
            let k = self.config.context_dim;
            let h = input.hidden.dims()[2];
            let projection = psi.tensors()[i].clone().reshape([1, h, k]);
            let context = input.hidden.clone().matmul(projection); // [N, T, k]
            parts.push(context.reshape([n, 1, t, k]).expand([n, c, t, k]));
        }
        let d = POINT_INPUTS + self.config.context_dim;
        daml_core::concat::cat(parts, 3).reshape([n * c, t, d])
    }
}

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(ChannelTemporalLoss::new(
        spec.parse("channel-temporal")?,
        spec.feature_dim,
        spec.hidden_dim,
    )?))
}

impl<B: Backend> AdaptationLoss<B> for ChannelTemporalLoss {
    fn name(&self) -> &str {
        "channel-temporal"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let [n, t, _] = input.features.dims();
        let x = run_layers(
            psi,
            &self.layers,
            &self.config.layers,
            self.channel_inputs(psi, input),
        );
        let f = x.dims()[2];
        let per_channel = l2_norm_per_task(x.reshape([n, self.channels * t, f]));
        match &self.hidden {
            Some(h) => Ok(per_channel + h.loss(psi, input)?),
            None => Ok(per_channel),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_ndarray::NdArray;
    use daml_core::ParamValues;

    type B = NdArray;

    fn loss_of(loss: &ChannelTemporalLoss, psi: &ParamSet<B>, features: Vec<f32>) -> f32 {
        let device = Default::default();
        let input = LossInput {
            features: Tensor::<B, 1>::from_floats(features.as_slice(), &device).reshape([2, 8, 6]),
            hidden: Tensor::<B, 1>::from_floats(
                (0..2 * 8 * 5)
                    .map(|i| (i as f32 * 0.37).sin())
                    .collect::<Vec<_>>()
                    .as_slice(),
                &device,
            )
            .reshape([2, 8, 5]),
            behaviour_cloning: None,
            pose_error: None,
            attended_point: None,
            attention: None,
            attended_map: None,
        };
        let l: Vec<f32> = AdaptationLoss::<B>::loss(loss, psi, &input)
            .unwrap()
            .into_data()
            .to_vec()
            .unwrap();
        l.iter().sum()
    }

    /// The per-channel head does not care which channel is which: swapping two channels'
    /// points (x and y) leaves the loss unchanged, while moving one channel's point
    /// changes it.
    #[test]
    fn the_loss_is_the_same_for_any_order_of_the_channels() {
        let loss = ChannelTemporalLoss::new(
            ChannelTemporalLossConfig {
                on_hidden: false,
                ..Default::default()
            },
            6,
            5,
        )
        .unwrap();
        let psi = ParamValues::init(AdaptationLoss::<B>::param_specs(&loss), 3)
            .to_param_set::<B>(&Default::default());
        // [N=2, T=8, (x_0, x_1, x_2, y_0, y_1, y_2)]
        let features: Vec<f32> = (0..2 * 8 * 6).map(|i| (i as f32 * 0.91).cos()).collect();
        let mut swapped = features.clone();
        for row in swapped.chunks_mut(6) {
            row.swap(0, 2);
            row.swap(3, 5);
        }
        let mut moved = features.clone();
        moved[0] += 0.5;
        let (a, b, c) = (
            loss_of(&loss, &psi, features),
            loss_of(&loss, &psi, swapped),
            loss_of(&loss, &psi, moved),
        );
        assert!((a - b).abs() < 1e-4 * a.abs().max(1.0), "{a} against {b}");
        assert!((a - c).abs() > 1e-3, "{a} against {c}");
    }
}
