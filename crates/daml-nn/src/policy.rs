//! [`ConvPolicy`]: the paper's policy (Network Architectures section and appendix A).
//!
//! `rgb [N,T,3,H,W]` -> conv (+ depth stream) with layer norm and ReLU -> spatial
//! soft-argmax `f [N,T,2C]` -> auxiliary poses (linear in `f`) -> `[f, state, bias
//! transformation, poses]` -> fully connected ReLU layers -> `h` -> action head (MDN or
//! regression) and gripper head.
//!
//! Inner-step parameters: every conv, fc, head and bias-transformation parameter is
//! adapted; the layer-norm scale and shift (when `layer_norm_affine`) are not, following
//! the MIL code. [`ParamSpec::adapt`] records this per parameter.

use std::sync::Arc;

use burn_tensor::{activation, backend::Backend, Tensor};
use daml_core::{
    ActionDistribution, CoreError, Init, Observations, ParamSet, ParamSpec, ParamValues,
    PixelDistribution, Policy, PolicyOutput, Targets,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::ops::{
    conv2d_frames, layer_norm_frames, linear, pixel_distribution, spatial_soft_argmax,
    spatial_soft_argmax_null,
};
use crate::patches::{detach_all_levels, PatchBackend};
use crate::{ActionHeadConfig, AdaptedParams, AuxPose, NnError, PolicyConfig, RegressionLoss};

/// Lowest and highest log standard deviation of a mixture mode.
const LOG_STD_RANGE: (f32, f32) = (-6.0, 3.0);

/// Indices of a conv layer's parameters in the spec list.
#[derive(Debug, Clone, Copy)]
struct ConvIdx {
    weight: usize,
    bias: usize,
    norm: Option<(usize, usize)>,
    kernel: usize,
    stride: usize,
}

#[derive(Debug, Clone)]
enum HeadIdx {
    Regression {
        weight: usize,
        bias: usize,
        loss: RegressionLoss,
    },
    Mixture {
        logits: (usize, usize),
        means: (usize, usize),
        log_stds: (usize, usize),
        modes: usize,
    },
}

/// The DAML policy network, generic over any burn backend.
#[derive(Debug, Clone)]
pub struct ConvPolicy {
    config: PolicyConfig,
    specs: Arc<[ParamSpec]>,
    conv: Vec<ConvIdx>,
    depth: Option<ConvIdx>,
    bias_transform: Option<usize>,
    soft_argmax_scale: Option<usize>,
    feature_gate: Option<usize>,
    soft_argmax_null: Option<usize>,
    /// The pose heads' attention logits `[C]` ([`PolicyConfig::pose_attention`]).
    pose_attention: Option<usize>,
    /// The pose heads' template `[C1]` ([`PolicyConfig::pose_template`]).
    pose_template: Option<usize>,
    poses: Vec<(usize, usize)>,
    fc: Vec<(usize, usize)>,
    head: HeadIdx,
    gripper: Option<(usize, usize)>,
}

/// The point `sum_c w_c (x_c, y_c)` of feature points `[N, T, 2C]` laid out
/// `[x_1..x_C, y_1..y_C]`, with weights `[R, C]` (`R` = 1 or `N`): `[N, T, 2]`.
pub fn attended_point<B: Backend>(features: Tensor<B, 3>, weights: Tensor<B, 2>) -> Tensor<B, 3> {
    let [n, t, f] = features.dims();
    let [r, c] = weights.dims();
    let weights = weights.reshape([r, 1, c]);
    let x = features.clone().slice([0..n, 0..t, 0..c]);
    let y = features.slice([0..n, 0..t, c..f]);
    daml_core::concat::cat(
        vec![(x * weights.clone()).sum_dim(2), (y * weights).sum_dim(2)],
        2,
    )
}

/// The spatial softmax of activations `x [N, C, T, H, W]` projected on a template `[R, C]`
/// (`R` = 1 or `N`): a distribution over the pixels where `sum_c t_c x_c` is high
/// ([`PolicyConfig::pose_template`]).
pub fn template_map<B: Backend>(x: Tensor<B, 5>, template: Tensor<B, 2>) -> PixelDistribution<B> {
    let [n, _, t, h, w] = x.dims();
    let [r, c] = template.dims();
    let logits = (x * template.reshape([r, c, 1, 1, 1])).sum_dim(1);
    pixel_distribution(logits.reshape([n, t, h, w]))
}

/// The spatial soft-argmax `[N, T, 2]` of [`template_map`]: the one point where
/// `sum_c t_c x_c` is high.
pub fn template_point<B: Backend>(x: Tensor<B, 5>, template: Tensor<B, 2>) -> Tensor<B, 3> {
    template_map(x, template).mean()
}

fn he(fan_in: usize) -> Init {
    Init::Normal {
        std: (2.0 / fan_in as f32).sqrt(),
    }
}

fn glorot(fan_in: usize) -> Init {
    Init::Normal {
        std: (1.0 / fan_in as f32).sqrt(),
    }
}

struct SpecList(Vec<ParamSpec>);

impl SpecList {
    fn push(&mut self, name: String, shape: &[usize], adapt: bool, init: Init) -> usize {
        self.0.push(ParamSpec::new(name, shape, adapt, init));
        self.0.len() - 1
    }

    fn conv(
        &mut self,
        prefix: &str,
        c_in: usize,
        c: &crate::ConvLayerConfig,
        affine: bool,
    ) -> ConvIdx {
        let fan_in = c_in * c.kernel * c.kernel;
        let weight = self.push(
            format!("{prefix}.weight"),
            &[c.filters, c_in, c.kernel, c.kernel],
            true,
            he(fan_in),
        );
        let bias = self.push(format!("{prefix}.bias"), &[c.filters], true, Init::Zeros);
        let norm = affine.then(|| {
            let norm = prefix.replace("conv", "norm");
            (
                self.push(format!("{norm}.gamma"), &[c.filters], false, Init::Ones),
                self.push(format!("{norm}.beta"), &[c.filters], false, Init::Zeros),
            )
        });
        ConvIdx {
            weight,
            bias,
            norm,
            kernel: c.kernel,
            stride: c.stride,
        }
    }

    fn dense(&mut self, prefix: &str, i: usize, o: usize, init: Init) -> (usize, usize) {
        (
            self.push(format!("{prefix}.weight"), &[i, o], true, init),
            self.push(format!("{prefix}.bias"), &[o], true, Init::Zeros),
        )
    }
}

/// Marks the parameters that `frozen` names ([`PolicyConfig::frozen_in_inner_step`]) as
/// not adapted; an entry that names no adapted parameter is an error listing the ones it
/// could name.
fn freeze_in_inner_step(specs: &mut [ParamSpec], frozen: &[String]) -> Result<(), NnError> {
    for entry in frozen {
        let names = |spec: &ParamSpec| {
            spec.name == *entry
                || spec
                    .name
                    .strip_prefix(entry.as_str())
                    .is_some_and(|rest| rest.starts_with('.'))
        };
        let mut matched = false;
        for spec in specs.iter_mut().filter(|spec| spec.adapt && names(spec)) {
            spec.adapt = false;
            matched = true;
        }
        if !matched {
            let adapted: Vec<&str> = specs
                .iter()
                .filter(|spec| spec.adapt)
                .map(|spec| spec.name.as_str())
                .collect();
            return Err(NnError::Config(format!(
                "frozen_in_inner_step: '{entry}' names no parameter the inner step updates (those are: {})",
                adapted.join(", ")
            )));
        }
    }
    Ok(())
}

impl ConvPolicy {
    /// Builds the policy from a validated config.
    pub fn new(config: PolicyConfig) -> Result<Self, NnError> {
        config.validate()?;
        let mut s = SpecList(Vec::new());
        let mut conv = Vec::new();
        let mut depth = None;
        let mut c_in = 3;
        // The first layer's channels, the depth stream's included: what a template weighs.
        let mut first_channels = 0;
        for (i, layer) in config.conv.iter().enumerate() {
            conv.push(s.conv(&format!("conv.{i}"), c_in, layer, config.layer_norm_affine));
            c_in = layer.filters;
            if i == 0 && config.depth {
                let d = crate::ConvLayerConfig {
                    filters: config.depth_filters,
                    kernel: 3,
                    stride: layer.stride,
                };
                depth = Some(s.conv("depth_conv", 1, &d, config.layer_norm_affine));
                c_in += config.depth_filters;
            }
            if i == 0 {
                first_channels = c_in;
            }
        }
        let f = config.feature_dim();
        let soft_argmax_scale = config.soft_argmax_scale.map(|scale| {
            s.push(
                "soft_argmax.log_scale".into(),
                &[1],
                false,
                Init::Constant { value: scale.ln() },
            )
        });
        let feature_gate = config
            .feature_gate
            .then(|| s.push("feature_gate".into(), &[f / 2], true, Init::Ones));
        let soft_argmax_null = config.soft_argmax_null.then(|| {
            s.push(
                "soft_argmax.null_logit".into(),
                &[f / 2],
                false,
                Init::Zeros,
            )
        });
        let bias_transform = (config.bias_transform_dim > 0).then(|| {
            s.push(
                "bias_transform".into(),
                &[config.bias_transform_dim],
                true,
                Init::Zeros,
            )
        });
        let pose_attention = config
            .pose_attention
            .then(|| s.push("pose.attention".into(), &[f / 2], true, Init::Zeros));
        let pose_template = config
            .pose_template
            .then(|| s.push("pose.template".into(), &[first_channels], true, Init::Zeros));
        let pose_inputs = if config.pose_attention || config.pose_template {
            2
        } else {
            f
        };
        let poses = config
            .aux_poses
            .iter()
            .map(|p| {
                let name = match p {
                    AuxPose::Final => "pose.final",
                    AuxPose::Contact => "pose.contact",
                };
                s.dense(name, pose_inputs, config.pose_dim, glorot(pose_inputs))
            })
            .collect();
        let mut width = f
            + config.state_dim
            + config.bias_transform_dim
            + config.aux_poses.len() * config.pose_dim;
        let mut fc = Vec::new();
        for (i, &h) in config.hidden.iter().enumerate() {
            fc.push(s.dense(&format!("fc.{i}"), width, h, he(width)));
            width = h;
        }
        let a = config.action_dim;
        let head = match config.action_head {
            ActionHeadConfig::Regression { loss } => {
                let (weight, bias) = s.dense("action", width, a, glorot(width));
                HeadIdx::Regression { weight, bias, loss }
            }
            ActionHeadConfig::Mixture { modes, .. } => HeadIdx::Mixture {
                logits: s.dense("mdn.logits", width, modes, glorot(width)),
                means: s.dense("mdn.means", width, modes * a, glorot(width)),
                log_stds: s.dense("mdn.log_stds", width, modes * a, Init::Normal { std: 0.01 }),
                modes,
            },
        };
        let gripper = config
            .gripper
            .then(|| s.dense("gripper", width, 1, glorot(width)));
        let only_adapted = match config.adapted_params {
            AdaptedParams::All => None,
            AdaptedParams::FeatureGate => Some(feature_gate),
            AdaptedParams::PoseAttention => Some(pose_attention),
            AdaptedParams::PoseTemplate => Some(pose_template),
        };
        if let Some(adapted) = only_adapted {
            for (i, spec) in s.0.iter_mut().enumerate() {
                spec.adapt = Some(i) == adapted;
            }
        }
        freeze_in_inner_step(&mut s.0, &config.frozen_in_inner_step)?;
        Ok(ConvPolicy {
            config,
            specs: s.0.into(),
            conv,
            depth,
            bias_transform,
            soft_argmax_scale,
            feature_gate,
            soft_argmax_null,
            pose_attention,
            pose_template,
            poses,
            fc,
            head,
            gripper,
        })
    }

    /// The config it was built from.
    pub fn config(&self) -> &PolicyConfig {
        &self.config
    }

    /// The parameter specs, shared.
    pub fn specs(&self) -> Arc<[ParamSpec]> {
        self.specs.clone()
    }

    /// Initial parameter values for `seed`; the first conv layer comes from
    /// `first_conv_weights` when configured.
    pub fn init_values(&self, seed: u64) -> Result<ParamValues, NnError> {
        let mut values = ParamValues::init(&self.specs, seed);
        if self.config.first_conv_init == crate::FirstConvInit::ColourOpponent {
            let layer = &self.config.conv[0];
            let i = self.conv[0].weight;
            values.values[i] =
                crate::colour_filters::colour_opponent_bank(layer.filters, layer.kernel);
        }
        if let Some(path) = &self.config.first_conv_weights {
            crate::weights::load_first_conv(path, &mut values)?;
        }
        Ok(values)
    }

    fn conv_block<B: PatchBackend>(
        params: &ParamSet<B>,
        x: Tensor<B, 5>,
        idx: &ConvIdx,
    ) -> Tensor<B, 5> {
        let w = &params.tensors()[idx.weight];
        let spec = &params.specs()[idx.weight];
        let [r, _] = w.dims();
        let weight = w
            .clone()
            .reshape([r, spec.shape[0], spec.numel() / spec.shape[0]]);
        let y = conv2d_frames(
            x,
            weight,
            params.tensors()[idx.bias].clone(),
            idx.kernel,
            idx.stride,
        );
        let affine = idx
            .norm
            .map(|(g, b)| (params.tensors()[g].clone(), params.tensors()[b].clone()));
        activation::relu(layer_norm_frames(y, affine))
    }

    fn dense<B: Backend>(
        params: &ParamSet<B>,
        x: Tensor<B, 3>,
        (w, b): (usize, usize),
    ) -> Tensor<B, 3> {
        linear(x, params.get::<3>(w), params.tensors()[b].clone())
    }
}

impl<B: PatchBackend> Policy<B> for ConvPolicy {
    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn aux_poses(&self) -> &[AuxPose] {
        &self.config.aux_poses
    }

    fn forward(&self, params: &ParamSet<B>, obs: &Observations<B>) -> PolicyOutput<B> {
        self.forward_with_given_poses(params, obs, &[])
    }

    fn forward_with_given_poses(
        &self,
        params: &ParamSet<B>,
        obs: &Observations<B>,
        given: &[Tensor<B, 2>],
    ) -> PolicyOutput<B> {
        let (n, t) = obs.batch_dims();
        let mut x = obs.rgb.clone().permute([0, 2, 1, 3, 4]);
        let mut template_map = None;
        for (i, idx) in self.conv.iter().enumerate() {
            x = Self::conv_block(params, x, idx);
            if i == 0 {
                if let (Some(d), Some(depth)) = (&self.depth, &obs.depth) {
                    let dx = Self::conv_block(params, depth.clone().permute([0, 2, 1, 3, 4]), d);
                    x = daml_core::concat::cat(vec![x, dx], 1);
                }
                template_map = self
                    .pose_template
                    .map(|t| self::template_map(x.clone(), params.tensors()[t].clone()));
            }
        }
        if let Some(i) = self.soft_argmax_scale {
            x = x * params.tensors()[i].clone().exp().reshape([1, 1, 1, 1, 1]);
        }
        let mut features = match self.soft_argmax_null {
            Some(i) => spatial_soft_argmax_null(x, params.tensors()[i].clone()),
            None => spatial_soft_argmax(x),
        };
        if let Some(g) = self.feature_gate {
            // [R, C] -> [R, 1, 2C]: the same gate on a channel's x and y.
            let gate = params.tensors()[g].clone();
            let [r, c] = gate.dims();
            features = features
                * daml_core::concat::cat(vec![gate.clone(), gate], 1).reshape([r, 1, 2 * c]);
        }
        let attention = self
            .pose_attention
            .map(|i| activation::softmax(params.tensors()[i].clone(), 1));
        let attended = attention.clone().map(|w| {
            let points = if self.config.pose_attention_holds_points {
                detach_all_levels(features.clone())
            } else {
                features.clone()
            };
            attended_point(points, w)
        });
        let attended = attended.or_else(|| template_map.as_ref().map(PixelDistribution::mean));
        let pose_input = attended.clone().unwrap_or_else(|| features.clone());
        let poses: Vec<Tensor<B, 3>> = self
            .poses
            .iter()
            .map(|&p| Self::dense(params, pose_input.clone(), p))
            .collect();
        let mut parts = vec![features.clone(), obs.state.clone()];
        if let Some(bt) = self.bias_transform {
            let b = params.tensors()[bt].clone();
            let [r, d] = b.dims();
            parts.push(b.reshape([r, 1, d]).expand([n, t, d]));
        }
        // The action layers read the given poses where there are (teacher forcing), else
        // the heads' predictions.
        parts.extend(poses.iter().enumerate().map(|(i, predicted)| {
            given.get(i).map_or_else(
                || predicted.clone(),
                |g| {
                    let [_, p] = g.dims();
                    g.clone().reshape([n, 1, p]).expand([n, t, p])
                },
            )
        }));
        let mut z = daml_core::concat::cat(parts, 2);
        for &layer in &self.fc {
            z = activation::relu(Self::dense(params, z, layer));
        }
        let hidden = z;
        let a = self.config.action_dim;
        let action = match &self.head {
            HeadIdx::Regression { weight, bias, .. } => ActionDistribution::Regression {
                mean: Self::dense(params, hidden.clone(), (*weight, *bias)),
            },
            HeadIdx::Mixture {
                logits,
                means,
                log_stds,
                modes,
            } => ActionDistribution::Mixture {
                logits: Self::dense(params, hidden.clone(), *logits),
                means: Self::dense(params, hidden.clone(), *means).reshape([n, t, *modes, a]),
                log_stds: Self::dense(params, hidden.clone(), *log_stds)
                    .reshape([n, t, *modes, a])
                    .clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1),
            },
        };
        let gripper_logit = self.gripper.map(|g| Self::dense(params, hidden.clone(), g));
        PolicyOutput {
            features,
            hidden,
            action,
            gripper_logit,
            poses,
            attended_point: attended,
            attention,
            attended_map: template_map,
        }
    }

    fn pose_error(&self, residual: Tensor<B, 3>) -> Tensor<B, 3> {
        regression_error(residual, self.config.pose_loss)
    }

    fn behaviour_cloning_loss(
        &self,
        output: &PolicyOutput<B>,
        targets: &Targets<B>,
    ) -> Tensor<B, 1> {
        let [n, t, _] = output.hidden.dims();
        let a = self.config.action_dim;
        let per_demo = |x: Tensor<B, 3>, count: usize| -> Tensor<B, 1> {
            x.sum_dim(2)
                .sum_dim(1)
                .reshape([n])
                .div_scalar(count as f32)
        };
        let mut loss = match &output.action {
            ActionDistribution::Regression { mean } => {
                let diff = mean.clone() - targets.actions.clone();
                let loss = match &self.head {
                    HeadIdx::Regression { loss, .. } => *loss,
                    HeadIdx::Mixture { .. } => RegressionLoss::Mse,
                };
                per_demo(regression_error(diff, loss), t * a)
            }
            ActionDistribution::Mixture {
                logits,
                means,
                log_stds,
            } => {
                let [_, _, m, _] = means.dims();
                let target: Tensor<B, 4> = targets.actions.clone().reshape([n, t, 1, a]);
                let z = (target - means.clone()) * log_stds.clone().neg().exp();
                let log_norm = 0.5 * (a as f32) * (2.0 * std::f32::consts::PI).ln();
                let comp: Tensor<B, 3> = (z.powi_scalar(2).mul_scalar(-0.5) - log_stds.clone())
                    .sum_dim(3)
                    .reshape([n, t, m])
                    .sub_scalar(log_norm);
                let joint = activation::log_softmax(logits.clone(), 2) + comp;
                let shift = joint.clone().detach().max_dim(2);
                let lse = (joint - shift.clone()).exp().sum_dim(2).log() + shift;
                per_demo(lse.neg(), t)
            }
        };
        if let (Some(logit), Some(y)) = (&output.gripper_logit, &targets.gripper) {
            // Numerically stable binary cross-entropy with logits.
            let bce = activation::relu(logit.clone()) - logit.clone() * y.clone()
                + logit.clone().abs().neg().exp().log1p();
            loss = loss + per_demo(bce, t);
        }
        loss
    }

    fn select_actions(
        &self,
        output: &PolicyOutput<B>,
        samples: usize,
        seed: u64,
    ) -> daml_core::Result<Vec<f32>> {
        let host = |x: Tensor<B, 3>| {
            x.into_data()
                .convert::<f32>()
                .to_vec::<f32>()
                .map_err(|e| CoreError::Unsupported(format!("{e:?}")))
        };
        match &output.action {
            ActionDistribution::Regression { mean } => host(mean.clone()),
            ActionDistribution::Mixture {
                logits,
                means,
                log_stds,
            } => {
                let [n, t, m, a] = means.dims();
                let logits = host(logits.clone())?;
                let means = host(means.clone().reshape([n, t, m * a]))?;
                let log_stds = host(log_stds.clone().reshape([n, t, m * a]))?;
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut out = Vec::with_capacity(n * t * a);
                for step in 0..n * t {
                    let w = &logits[step * m..(step + 1) * m];
                    let mu = &means[step * m * a..(step + 1) * m * a];
                    let ls = &log_stds[step * m * a..(step + 1) * m * a];
                    out.extend(most_probable_sample(w, mu, ls, a, samples, &mut rng));
                }
                Ok(out)
            }
        }
    }
}

/// The elementwise error of a regression residual `diff` under `loss`.
fn regression_error<B: Backend>(diff: Tensor<B, 3>, loss: RegressionLoss) -> Tensor<B, 3> {
    match loss {
        RegressionLoss::Mse => diff.powi_scalar(2),
        RegressionLoss::L1L2 => diff.clone().abs() + diff.powi_scalar(2).div_scalar(100.0),
    }
}

/// Draws `samples` actions from a mixture (`logits [M]`, `means`, `log_stds [M * A]`) and
/// returns the one with the highest mixture density (the paper's test-time rule).
pub fn most_probable_sample(
    logits: &[f32],
    means: &[f32],
    log_stds: &[f32],
    a: usize,
    samples: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    let m = logits.len();
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let weights: Vec<f64> = logits.iter().map(|l| ((l - max) as f64).exp()).collect();
    let total: f64 = weights.iter().sum();
    let log_density = |x: &[f32]| -> f64 {
        let terms: Vec<f64> = (0..m)
            .map(|k| {
                let mut lp = (weights[k] / total).ln();
                for d in 0..a {
                    let s = (log_stds[k * a + d] as f64).exp();
                    let z = (x[d] as f64 - means[k * a + d] as f64) / s;
                    lp += -0.5 * z * z - s.ln();
                }
                lp
            })
            .collect();
        let mx = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        mx + terms.iter().map(|v| (v - mx).exp()).sum::<f64>().ln()
    };
    let mut best = (f64::NEG_INFINITY, vec![0.0; a]);
    for _ in 0..samples.max(1) {
        let mut u = rng.random::<f64>() * total;
        let mut k = 0;
        while k + 1 < m && u > weights[k] {
            u -= weights[k];
            k += 1;
        }
        let x: Vec<f32> = (0..a)
            .map(|d| {
                let (u1, u2): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random());
                let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                means[k * a + d] + (log_stds[k * a + d] as f64).exp() as f32 * g as f32
            })
            .collect();
        let lp = log_density(&x);
        if lp > best.0 {
            best = (lp, x);
        }
    }
    best.1
}
