//! Configuration of the policy network, with the paper's presets.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::NnError;

/// One convolutional layer (square kernel, "same"-style padding `kernel / 2`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvLayerConfig {
    /// Output channels.
    pub filters: usize,
    /// Kernel size (odd).
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
}

/// The continuous action head.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActionHeadConfig {
    /// A point prediction trained by regression.
    Regression {
        /// The regression loss.
        #[serde(default)]
        loss: RegressionLoss,
    },
    /// A mixture density network (the paper: 20 modes, 100 samples at test time).
    Mixture {
        /// Number of Gaussian modes.
        modes: usize,
        /// Actions sampled at test time; the most probable is executed.
        #[serde(default = "default_samples")]
        test_samples: usize,
    },
}

fn default_samples() -> usize {
    100
}

/// Regression losses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegressionLoss {
    /// Mean squared error.
    #[default]
    Mse,
    /// `l1 + l2 / 100`, as in the placing experiment (after MIL).
    L1L2,
}

pub use daml_core::AuxPose;

/// The policy architecture. Defaults are the `small` CPU preset of
/// `shared/reference/README.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    /// Image height in pixels (default 64).
    pub image_height: usize,
    /// Image width in pixels (default 64).
    pub image_width: usize,
    /// RGB-D input: a depth stream (`depth_filters` 3x3 filters) is concatenated channel-wise
    /// after the first conv layer (default false).
    pub depth: bool,
    /// Filters of the depth stream (paper: 16).
    pub depth_filters: usize,
    /// Conv layers (default 16 s2, 16 s2, 16 s1, all 3x3).
    pub conv: Vec<ConvLayerConfig>,
    /// Learned per-channel scale and shift in each layer norm (not adapted in the inner step;
    /// default false, as in the JAX reference).
    pub layer_norm_affine: bool,
    /// Robot state dimension (default 9: three gripper points).
    pub state_dim: usize,
    /// Dimension of the learned bias transformation (paper: 20).
    pub bias_transform_dim: usize,
    /// Fully connected hidden layers (default [50, 50]); the last one is `h`.
    pub hidden: Vec<usize>,
    /// Continuous action dimension (default 7; the PR2 twist is 6).
    pub action_dim: usize,
    /// The continuous action head (default regression with MSE).
    pub action_head: ActionHeadConfig,
    /// A gripper open/close head (sigmoid + cross-entropy; default false).
    pub gripper: bool,
    /// Auxiliary poses predicted from `f` and fed back into the policy (default none).
    pub aux_poses: Vec<AuxPose>,
    /// Dimension of an auxiliary pose (default 9: three gripper points).
    pub pose_dim: usize,
    /// The auxiliary poses' loss (default MSE, the paper's squared error). `l1_l2` (`l1 +
    /// l2 / 100`) fits the conditional median rather than the mean: where the pose heads
    /// read an adapted template's point (`pose_template`) and meta-training's inner steps
    /// put that point on the wrong container in some tasks, a squared error shrinks the
    /// heads' gain towards the middle of the scene and the predicted pose falls short of
    /// the side containers (README, issue 9, twenty-fourth session), which a median fit
    /// does not while most points are right. Not in the paper; left out of the serialised
    /// config at its default.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub pose_loss: RegressionLoss,
    /// Optional safetensors file with `conv.0.weight` `[filters, 3, k, k]` (and optionally
    /// `conv.0.bias`) for the first conv layer, in place of the paper's VGG-19 weights.
    pub first_conv_weights: Option<PathBuf>,
    /// A learned inverse temperature of the spatial soft-argmax, starting at this value
    /// (`soft_argmax.log_scale`, meta-trained, not adapted). TensorFlow's `spatial_softmax`,
    /// which the MIL code uses, learns one: after layer norm the activations are O(1), so at
    /// a fixed temperature of 1 the softmax spreads most of its mass over the background
    /// and the feature points sit near the image centre. Default none: fixed at 1, as in
    /// the JAX reference.
    pub soft_argmax_scale: Option<f32>,
    /// How the first conv layer starts (default `random`; `colour_opponent`: the procedural
    /// stand-in for the paper's VGG-19 initialisation, see `colour_filters`). A
    /// `first_conv_weights` file, when given, replaces either.
    pub first_conv_init: FirstConvInit,
    /// A per-channel gate on the feature points (`feature_gate`, `[C]`, starting at 1,
    /// adapted in the inner step): `f_c <- g_c * f_c` before the pose heads and the fully
    /// connected layers. Not in the paper. It gives the inner step a direct way to pick
    /// one object's channel: the inner gradient of `g_c` depends on channel `c`'s feature
    /// points alone, whereas the adapted fully connected weights only see the *positions*
    /// of the video's objects, which differ from the robot scene's. Default false.
    pub feature_gate: bool,
    /// A "null" entry in each channel's spatial softmax (`soft_argmax.null_logit`, `[C]`,
    /// starting at 0 on top of `ln(H*W)`, meta-trained, not adapted; see
    /// `ops::spatial_soft_argmax_null`): a channel's feature point shrinks towards the image
    /// centre as its activation fades, so an object that is partly covered (the target
    /// container once the item sits in it) changes its channel's point. Not in the paper.
    /// Default false (and then left out of the serialised config, so the cache keys of
    /// runs made before the option existed stay valid).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub soft_argmax_null: bool,
    /// Which parameters the inner step updates (default `all`, as in the paper;
    /// `feature_gate`: only the feature gate, which then needs `feature_gate = true`). Not in
    /// the paper. Left out of the serialised config at its default, so the cache keys of runs
    /// made before the option existed stay valid.
    #[serde(skip_serializing_if = "AdaptedParams::is_all")]
    pub adapted_params: AdaptedParams,
    /// Parameters the inner step leaves at theta, on top of `adapted_params`: each entry is
    /// a parameter's name (`pose.contact.weight`) or a dotted prefix of names (`conv`
    /// names `conv.0.weight`, `conv.1.bias`, ...; `pose.contact` both of that head's
    /// tensors). Every entry must name at least one parameter the inner step would
    /// otherwise update. Not in the paper. With one inner step, leaving a parameter out
    /// changes no other parameter's update (each moves by its own gradient at theta), so a
    /// trained run can be evaluated with a longer list to see what the left-out updates did.
    /// Default empty (and then left out of the serialised config, so the cache keys of
    /// earlier runs stay valid).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub frozen_in_inner_step: Vec<String>,
    /// The auxiliary pose heads read one attended point instead of every feature point
    /// (`pose.attention`, `[C]` logits starting at 0, adapted in the inner step): the point
    /// `sum_c softmax(l)_c (x_c, y_c)` of the (gated) feature points, through each pose
    /// head's linear layer. Not in the paper. An inner step on the logits can only choose
    /// *which* channel's point the pose is read from, so what it learns from a video (the
    /// container the item ends in) carries to a scene where the containers stand
    /// elsewhere; the pose heads' other inputs would only carry positions. Default false
    /// (and then left out of the serialised config, so the cache keys of earlier runs stay
    /// valid).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub pose_attention: bool,
    /// With `pose_attention`: the attended point is made from the feature points cut from
    /// every gradient (`detach_all_levels`), so the pose losses train the pose heads and the
    /// attention logits but not the conv layers. Not in the paper. Without it, the
    /// auxiliary final-pose loss, read through an attention that starts uniform, made every
    /// feature point of the placing videos stand still within 100-300 iterations (README,
    /// issue 9, fourteenth session). Default false (left out of the serialised config).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub pose_attention_holds_points: bool,
    /// The auxiliary pose heads read one point made from a *template* instead of from the
    /// feature points (`pose.template`, `[C1]` starting at 0, adapted in the inner step;
    /// `C1` the first conv layer's channels, with the depth stream's): the spatial
    /// soft-argmax of `sum_c t_c x_c`, the first conv layer's activations `x` projected on
    /// the template `t`. Not in the paper. Where `pose_attention` can only choose among the
    /// channels the conv stack has (and the fifteenth session measured that no trained
    /// stack had one that follows a container from the video to the robot's scene), an
    /// inner step on the template can build the channel it needs: set to the looks of the
    /// container the item ended in, the point finds that container in the robot's scene
    /// wherever it stands. With the `end-point` loss (a squared distance of this point from
    /// the video's end point `r`) the step raises the channels whose activation covaries,
    /// under the template's softmax, with the pixels' offset towards `r`: the target's
    /// colour on the synthetic placing analog, not enough in the placing scene (README,
    /// issue 9, sixteenth session). With the `end-map` loss (the log of the template map's
    /// mass near `r`) it sets the template towards the looks at `r` minus the scene's
    /// average look. The map reaches the loss as [`daml_core::PolicyOutput::attended_map`].
    /// Excludes `pose_attention`. Default false (left out of
    /// the serialised config).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub pose_template: bool,
}

/// The parameters DAML's inner step updates ([`PolicyConfig::adapted_params`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdaptedParams {
    /// Every layer's weights, the bias transformation and the feature gate (the paper's
    /// MAML step).
    #[default]
    All,
    /// Only the per-channel feature gate: the inner step can only choose which channels'
    /// feature points count, so a step that does not identify the task cannot disturb the
    /// rest of the policy either.
    FeatureGate,
    /// Only the pose heads' attention logits (`pose_attention`, which then needs
    /// `pose_attention = true` and a pose head): the inner step can only choose which
    /// channel the auxiliary poses are read from.
    PoseAttention,
    /// Only the pose heads' template (`pose_template`, which then needs `pose_template =
    /// true`): the inner step can only change which looks the auxiliary poses are read
    /// from.
    PoseTemplate,
}

impl AdaptedParams {
    /// Whether this is the default, [`AdaptedParams::All`].
    pub fn is_all(&self) -> bool {
        *self == AdaptedParams::All
    }
}

/// The starting point of the first conv layer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FirstConvInit {
    /// He-normal random weights, like every other layer.
    #[default]
    Random,
    /// Hue-tuned colour-opponent filters and luminance edges (RGB stream only).
    ColourOpponent,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig {
            image_height: 64,
            image_width: 64,
            depth: false,
            depth_filters: 16,
            conv: vec![
                ConvLayerConfig {
                    filters: 16,
                    kernel: 3,
                    stride: 2,
                },
                ConvLayerConfig {
                    filters: 16,
                    kernel: 3,
                    stride: 2,
                },
                ConvLayerConfig {
                    filters: 16,
                    kernel: 3,
                    stride: 1,
                },
            ],
            layer_norm_affine: false,
            state_dim: 9,
            bias_transform_dim: 20,
            hidden: vec![50, 50],
            action_dim: 7,
            action_head: ActionHeadConfig::Regression {
                loss: RegressionLoss::Mse,
            },
            gripper: false,
            aux_poses: Vec::new(),
            pose_dim: 9,
            pose_loss: RegressionLoss::Mse,
            first_conv_weights: None,
            soft_argmax_scale: None,
            first_conv_init: FirstConvInit::Random,
            feature_gate: false,
            soft_argmax_null: false,
            adapted_params: AdaptedParams::All,
            frozen_in_inner_step: Vec::new(),
            pose_attention: false,
            pose_attention_holds_points: false,
            pose_template: false,
        }
    }
}

impl PolicyConfig {
    /// The `small` CPU preset (the JAX reference's computation).
    pub fn small() -> Self {
        PolicyConfig::default()
    }

    /// The paper's architecture for an experiment: `placing`, `pushing`, `pick-place`,
    /// `sawyer` or `sim-push` (appendix A).
    pub fn paper(experiment: &str) -> Result<Self, NnError> {
        let conv64 = |n: usize| {
            (0..n)
                .map(|i| ConvLayerConfig {
                    filters: 64,
                    kernel: 3,
                    stride: if i < 3 { 2 } else { 1 },
                })
                .collect::<Vec<_>>()
        };
        let mdn = ActionHeadConfig::Mixture {
            modes: 20,
            test_samples: 100,
        };
        let base = PolicyConfig {
            conv: conv64(5),
            layer_norm_affine: true,
            action_dim: 6,
            gripper: true,
            ..Default::default()
        };
        Ok(match experiment {
            "placing" => PolicyConfig {
                image_height: 90,
                image_width: 100,
                hidden: vec![100; 3],
                action_head: ActionHeadConfig::Regression { loss: RegressionLoss::L1L2 },
                aux_poses: vec![AuxPose::Final],
                ..base
            },
            "pushing" => PolicyConfig { image_height: 90, image_width: 100, hidden: vec![50; 4], action_head: mdn, aux_poses: vec![AuxPose::Contact], ..base },
            "pick-place" => PolicyConfig {
                image_height: 90,
                image_width: 110,
                depth: true,
                hidden: vec![50; 4],
                action_head: mdn,
                aux_poses: vec![AuxPose::Final, AuxPose::Contact],
                ..base
            },
            "sawyer" => PolicyConfig {
                image_height: 100,
                image_width: 100,
                hidden: vec![100; 3],
                action_head: ActionHeadConfig::Regression { loss: RegressionLoss::Mse },
                aux_poses: vec![AuxPose::Final],
                ..base
            },
            "sim-push" => PolicyConfig {
                image_height: 125,
                image_width: 125,
                conv: vec![
                    ConvLayerConfig { filters: 16, kernel: 5, stride: 2 },
                    ConvLayerConfig { filters: 16, kernel: 5, stride: 2 },
                    ConvLayerConfig { filters: 16, kernel: 5, stride: 2 },
                    ConvLayerConfig { filters: 32, kernel: 5, stride: 1 },
                ],
                // joint angles (7) + joint velocities (7) + end-effector points (9)
                state_dim: 23,
                hidden: vec![400, 400],
                action_dim: 7,
                gripper: false,
                action_head: ActionHeadConfig::Regression { loss: RegressionLoss::Mse },
                ..base
            },
            other => {
                return Err(NnError::Config(format!(
                    "unknown paper experiment '{other}' (placing, pushing, pick-place, sawyer, sim-push)"
                )))
            }
        })
    }

    /// Whether `other` builds the same network and reads it the same way: every option
    /// but [`PolicyConfig::frozen_in_inner_step`], which only changes what an inner step
    /// updates, so theta trained with one list can be evaluated or trained on with another.
    pub fn same_network(&self, other: &PolicyConfig) -> bool {
        let unfrozen = |c: &PolicyConfig| PolicyConfig {
            frozen_in_inner_step: Vec::new(),
            ..c.clone()
        };
        unfrozen(self) == unfrozen(other)
    }

    /// Checks sizes; the error says which field is wrong.
    pub fn validate(&self) -> Result<(), NnError> {
        let bad = |m: String| Err(NnError::Config(m));
        if self.conv.is_empty() {
            return bad("conv: at least one conv layer is needed".into());
        }
        for (i, c) in self.conv.iter().enumerate() {
            if c.filters == 0 || c.stride == 0 || c.kernel == 0 || c.kernel % 2 == 0 {
                return bad(format!(
                    "conv[{i}]: filters and stride must be positive and the kernel odd, got {c:?}"
                ));
            }
        }
        if self.adapted_params == AdaptedParams::FeatureGate && !self.feature_gate {
            return bad("adapted_params = \"feature_gate\" needs feature_gate = true".into());
        }
        if self.pose_attention_holds_points && !self.pose_attention {
            return bad("pose_attention_holds_points = true needs pose_attention = true".into());
        }
        if self.pose_attention && self.aux_poses.is_empty() {
            return bad("pose_attention = true needs an auxiliary pose head (aux_poses)".into());
        }
        if self.adapted_params == AdaptedParams::PoseAttention && !self.pose_attention {
            return bad("adapted_params = \"pose_attention\" needs pose_attention = true".into());
        }
        if self.pose_template && self.aux_poses.is_empty() {
            return bad("pose_template = true needs an auxiliary pose head (aux_poses)".into());
        }
        if self.pose_template && self.pose_attention {
            return bad("pose_template and pose_attention exclude each other".into());
        }
        if self.adapted_params == AdaptedParams::PoseTemplate && !self.pose_template {
            return bad("adapted_params = \"pose_template\" needs pose_template = true".into());
        }
        if let Some(scale) = self.soft_argmax_scale {
            if !(scale.is_finite() && scale > 0.0) {
                return bad(format!("soft_argmax_scale must be positive, got {scale}"));
            }
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad(format!(
                "hidden: need at least one positive layer size, got {:?}",
                self.hidden
            ));
        }
        if self.image_height == 0 || self.image_width == 0 {
            return bad("image_height and image_width must be positive".into());
        }
        if self.action_dim == 0 {
            return bad("action_dim must be positive".into());
        }
        if let ActionHeadConfig::Mixture {
            modes,
            test_samples,
        } = self.action_head
        {
            if modes == 0 || test_samples == 0 {
                return bad("action_head: modes and test_samples must be positive".into());
            }
        }
        if self.depth && self.depth_filters == 0 {
            return bad("depth_filters must be positive for an RGB-D policy".into());
        }
        let mut seen = Vec::new();
        for p in &self.aux_poses {
            if seen.contains(p) {
                return bad(format!("aux_poses: {p:?} listed twice"));
            }
            seen.push(*p);
        }
        let (h, w) = self.feature_map_size();
        if h == 0 || w == 0 {
            return bad(format!(
                "the conv stack shrinks a {}x{} image to nothing",
                self.image_height, self.image_width
            ));
        }
        Ok(())
    }

    /// Spatial size `(H, W)` of the last conv layer's output.
    pub fn feature_map_size(&self) -> (usize, usize) {
        self.conv
            .iter()
            .fold((self.image_height, self.image_width), |(h, w), c| {
                let out =
                    |x: usize| (x + 2 * (c.kernel / 2)).saturating_sub(c.kernel) / c.stride + 1;
                (out(h), out(w))
            })
    }

    /// Dimension of the feature points `f` (two per channel of the last conv layer).
    pub fn feature_dim(&self) -> usize {
        2 * self.conv.last().map_or(0, |c| c.filters)
    }

    /// Dimension of the last hidden layer `h`.
    pub fn hidden_dim(&self) -> usize {
        *self.hidden.last().unwrap_or(&0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid() {
        PolicyConfig::small().validate().unwrap();
        for e in ["placing", "pushing", "pick-place", "sawyer", "sim-push"] {
            PolicyConfig::paper(e).unwrap().validate().unwrap();
        }
        assert!(PolicyConfig::paper("juggling").is_err());
    }

    #[test]
    fn an_option_at_its_default_is_left_out_of_the_serialised_config() {
        // Cache keys hash the serialised config: a new option at its default keeps them.
        let plain = serde_json::to_string(&PolicyConfig::default()).unwrap();
        assert!(!plain.contains("soft_argmax_null"), "{plain}");
        assert!(!plain.contains("adapted_params"), "{plain}");
        let on = PolicyConfig {
            soft_argmax_null: true,
            ..PolicyConfig::default()
        };
        let text = serde_json::to_string(&on).unwrap();
        assert!(text.contains("\"soft_argmax_null\":true"), "{text}");
        assert_eq!(serde_json::from_str::<PolicyConfig>(&text).unwrap(), on);
    }

    #[test]
    fn feature_map_size_follows_strides() {
        assert_eq!(PolicyConfig::small().feature_map_size(), (16, 16));
        assert_eq!(PolicyConfig::small().feature_dim(), 32);
    }

    #[test]
    fn bad_sizes_are_named() {
        let c = PolicyConfig {
            hidden: vec![],
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("hidden"));
        let c = PolicyConfig {
            conv: vec![ConvLayerConfig {
                filters: 4,
                kernel: 2,
                stride: 1,
            }],
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("conv[0]"));
    }
}
