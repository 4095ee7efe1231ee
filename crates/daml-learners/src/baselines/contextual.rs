//! The contextual baseline of Table 1: "a feedforward network that takes as input the
//! robot's observation and the final image of the human demo (to indicate the task), and
//! outputs the predicted action", with "3 fully connected layers with size 100" (appendix A).
//!
//! Choices the paper leaves open, and why:
//! - **How the final image enters**: it goes through the *same* conv stack and spatial
//!   soft-argmax as the robot's observation (shared weights), and its feature points are
//!   concatenated with the observation's feature points, the robot state and the predicted
//!   poses at the input of the fully connected layers. The paper says all baselines use
//!   DAML's conv layers; sharing them keeps the input 3-channel (so the conv stack, the
//!   colour-opponent or file initialisation of the first layer and the depth stream are
//!   DAML's), and the feature points of the final image say where things ended up, which is
//!   what tells the task apart (the target object moved, or the item in its container).
//!   Stacking the two images channel-wise (early fusion) would change the first layer.
//! - **Which frame is final**: the last frame of the demo the learner is given. At evaluation
//!   that is the video's last frame (evaluation adapts on evenly spaced frames that include
//!   the first and the last). In training it is the latest of the sampler's `frames` steps of
//!   the human video: the video's last step with `sampler.human_frames = "spread"`, a step
//!   near the end with the default random sampling (the same frames DAML's inner step sees).
//! - **Without a demo** (`unadapted`, the evaluation's control): the final image is a blank
//!   frame (all zeros, and zero depth), so the network sees no task.
//! - DAML-only parts of the shared `policy` table are not used: `hidden` (the contextual
//!   network's layers are its own `hidden`), `bias_transform_dim` and `feature_gate` (they
//!   exist for DAML's inner gradient step).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{activation, Tensor};
use burn_autodiff::Autodiff;
use daml_core::{MetaLearner, Observations, PolicyOutput};
use daml_nn::{PatchBackend, PolicyConfig};
use serde::{Deserialize, Serialize};

use super::encoder::Encoder;
use super::heads::Heads;
use super::learner::{resolved_options, Baseline, BaselineAdamConfig, BaselineCommon, BaselineNet};
use crate::{fit_policy, LearnerError, LearnerSpec};

/// Options of the contextual learner (`[learner_options.contextual]`). Defaults are the
/// paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContextualConfig {
    /// The shared architecture: conv stack, soft-argmax, action head, gripper and pose
    /// heads, data sizes (DAML's policy table; Table 1 presets copy `train.daml.policy`
    /// here). Default: DAML's default policy.
    pub policy: PolicyConfig,
    /// Fully connected layers (default `[100, 100, 100]`, the paper's).
    pub hidden: Vec<usize>,
    /// Weight of the auxiliary pose loss (default 1, as DAML's).
    pub aux_weight: f32,
    /// The optimiser (default: Adam's default settings).
    pub adam: BaselineAdamConfig,
    /// Seed of the initialisation and of test-time sampling (the run's seed replaces it).
    pub seed: u64,
}

impl Default for ContextualConfig {
    fn default() -> Self {
        ContextualConfig {
            policy: PolicyConfig::default(),
            hidden: vec![100; 3],
            aux_weight: 1.0,
            adam: BaselineAdamConfig::default(),
            seed: 0,
        }
    }
}

/// The contextual network.
#[derive(Module, Debug)]
pub struct ContextualNet<B: PatchBackend> {
    /// Conv stack and soft-argmax, shared by the observation and the demo's final image.
    pub encoder: Encoder<B>,
    /// The fully connected layers.
    pub fc: Vec<Linear<B>>,
    /// Pose, action and gripper heads.
    pub heads: Heads<B>,
}

impl<B: PatchBackend> ContextualNet<B> {
    /// The network for a validated config.
    pub fn new(c: &ContextualConfig, device: &B::Device) -> Self {
        let p = &c.policy;
        let mut width = 2 * p.feature_dim() + p.state_dim + Heads::<B>::pose_width(p);
        let mut fc = Vec::new();
        for &h in &c.hidden {
            fc.push(LinearConfig::new(width, h).init(device));
            width = h;
        }
        ContextualNet {
            encoder: Encoder::new(p, device),
            fc,
            heads: Heads::new(p, width, device),
        }
    }
}

impl<B: PatchBackend> BaselineNet<B> for ContextualNet<B> {
    /// Feature points of the demo's final frame `[N, F]`.
    type Context = Tensor<B, 2>;

    fn context(
        &self,
        policy: &PolicyConfig,
        demo: Option<&Observations<B>>,
        n: usize,
        device: &B::Device,
    ) -> Tensor<B, 2> {
        let (h, w) = (policy.image_height, policy.image_width);
        let (rgb, depth) = match demo {
            Some(d) => {
                let (_, t) = d.batch_dims();
                (
                    d.rgb.clone().narrow(1, t - 1, 1),
                    d.depth.clone().map(|x| x.narrow(1, t - 1, 1)),
                )
            }
            None => (
                Tensor::zeros([n, 1, 3, h, w], device),
                policy.depth.then(|| Tensor::zeros([n, 1, 1, h, w], device)),
            ),
        };
        let f = self.encoder.forward(rgb, depth);
        let [n, _, d] = f.dims();
        f.reshape([n, d])
    }

    fn forward(
        &self,
        policy: &PolicyConfig,
        context: &Tensor<B, 2>,
        obs: &Observations<B>,
    ) -> PolicyOutput<B> {
        let (n, t) = obs.batch_dims();
        let features = self.encoder.forward(obs.rgb.clone(), obs.depth.clone());
        let poses = self.heads.poses(features.clone());
        let [_, d] = context.dims();
        let goal = context.clone().reshape([n, 1, d]).expand([n, t, d]);
        let mut parts = vec![features.clone(), obs.state.clone()];
        parts.extend(poses.iter().cloned());
        parts.push(goal);
        let mut z = daml_core::concat::cat(parts, 2);
        for layer in &self.fc {
            z = activation::relu(layer.forward(z));
        }
        self.heads.output(policy, features, z, poses)
    }
}

/// Builds the contextual learner from its options (a [`ContextualConfig`]).
pub fn build_contextual<B: PatchBackend>(
    spec: &LearnerSpec<'_, B>,
) -> Result<Box<dyn MetaLearner>, LearnerError> {
    let mut config: ContextualConfig = spec.parse("contextual")?;
    config.seed = spec.seed;
    if let Some(shapes) = spec.shapes {
        fit_policy(&mut config.policy, shapes)?;
    }
    config.policy.validate()?;
    if config.hidden.is_empty() || config.hidden.contains(&0) {
        return Err(LearnerError::Config(format!(
            "options of learner 'contextual': hidden needs at least one positive layer size, got {:?}",
            config.hidden
        )));
    }
    let common = BaselineCommon {
        name: "contextual",
        policy: config.policy.clone(),
        aux_weight: config.aux_weight,
        adam: config.adam.clone(),
        seed: config.seed,
        options: resolved_options(&config)?,
    };
    let net = ContextualNet::<Autodiff<B>>::new(&config, spec.device);
    Ok(Box::new(Baseline::<B, _>::new(common, net, spec.device)?))
}
