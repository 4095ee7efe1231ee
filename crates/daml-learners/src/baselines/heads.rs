//! The output heads the baselines share with DAML's policy: the auxiliary gripper-pose heads
//! (read from the feature points), the continuous action head (regression or mixture, as the
//! [`PolicyConfig`] says) and the gripper head (both read from the last hidden layer), as
//! burn [`Linear`] modules.
//!
//! The outputs are a [`daml_core::PolicyOutput`], so the losses and the test-time action
//! choice are DAML's own (`daml_nn::ConvPolicy`'s behavioural-cloning, auxiliary-pose and
//! action-selection code, with the same log-std clamp of the mixture).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::Tensor;
use daml_core::{ActionDistribution, PolicyOutput};
use daml_nn::{ActionHeadConfig, PatchBackend, PolicyConfig};

/// The mixture's log standard deviations are clamped to this range, as in `ConvPolicy`.
const LOG_STD_RANGE: (f32, f32) = (-6.0, 3.0);

/// Pose, action and gripper heads.
#[derive(Module, Debug)]
pub struct Heads<B: PatchBackend> {
    /// One head per entry of `PolicyConfig::aux_poses`, from the feature points.
    pub pose: Vec<Linear<B>>,
    /// The action head: `A` outputs (regression) or `M + 2 M A` (mixture: logits, means,
    /// log standard deviations).
    pub action: Linear<B>,
    /// The gripper close logit (`PolicyConfig::gripper`).
    pub gripper: Option<Linear<B>>,
}

impl<B: PatchBackend> Heads<B> {
    /// Heads for a validated policy config whose last hidden layer has `hidden` units.
    pub fn new(p: &PolicyConfig, hidden: usize, device: &B::Device) -> Self {
        let f = p.feature_dim();
        let out = match p.action_head {
            ActionHeadConfig::Regression { .. } => p.action_dim,
            ActionHeadConfig::Mixture { modes, .. } => modes + 2 * modes * p.action_dim,
        };
        Heads {
            pose: p
                .aux_poses
                .iter()
                .map(|_| LinearConfig::new(f, p.pose_dim).init(device))
                .collect(),
            action: LinearConfig::new(hidden, out).init(device),
            gripper: p.gripper.then(|| LinearConfig::new(hidden, 1).init(device)),
        }
    }

    /// Width the predicted poses add to an input (`aux_poses.len() * pose_dim`).
    pub fn pose_width(p: &PolicyConfig) -> usize {
        p.aux_poses.len() * p.pose_dim
    }

    /// The auxiliary pose predictions `[N, T, P]` from feature points `[N, T, F]`.
    pub fn poses(&self, features: Tensor<B, 3>) -> Vec<Tensor<B, 3>> {
        self.pose
            .iter()
            .map(|l| l.forward(features.clone()))
            .collect()
    }

    /// The policy output from the feature points, the last hidden layer `[N, T, H]` and the
    /// pose predictions.
    pub fn output(
        &self,
        p: &PolicyConfig,
        features: Tensor<B, 3>,
        hidden: Tensor<B, 3>,
        poses: Vec<Tensor<B, 3>>,
    ) -> PolicyOutput<B> {
        let [n, t, _] = hidden.dims();
        let a = p.action_dim;
        let raw = self.action.forward(hidden.clone());
        let action = match p.action_head {
            ActionHeadConfig::Regression { .. } => ActionDistribution::Regression { mean: raw },
            ActionHeadConfig::Mixture { modes: m, .. } => ActionDistribution::Mixture {
                logits: raw.clone().narrow(2, 0, m),
                means: raw.clone().narrow(2, m, m * a).reshape([n, t, m, a]),
                log_stds: raw
                    .narrow(2, m + m * a, m * a)
                    .reshape([n, t, m, a])
                    .clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1),
            },
        };
        let gripper_logit = self.gripper.as_ref().map(|g| g.forward(hidden.clone()));
        PolicyOutput {
            features,
            hidden,
            action,
            gripper_logit,
            poses,
            attended_point: None,
            attention: None,
            attended_map: None,
        }
    }
}
