//! The DA-LSTM baseline of Table 1: "a recurrent network that directly ingests the human
//! demonstration video and the current robot observation, and outputs the predicted robot
//! action", the domain-adaptive version of Duan et al.'s one-shot imitation, with "512 LSTM
//! hidden units" (appendix A).
//!
//! The network is burn's [`Lstm`] over DAML's conv stack and spatial soft-argmax. Each input
//! step is the feature points of one frame, the robot state and the predicted poses.
//!
//! Choices the paper leaves open, and why:
//! - **Which frames it reads**: the frames of the human demo the learner is given, in order:
//!   the sampler's `frames` frames of the video in training (the same frames DAML's inner
//!   step sees), and the same subsampling of the video at evaluation. The state is zero on
//!   these steps, as in DAML's inner step (a human demo has no robot state).
//! - **How it acts**: after the demo, the LSTM takes **one more step** on the current robot
//!   observation, from the state the demo left, and the action heads read that step's
//!   output. Every robot observation is such a step of its own: the robot's observations
//!   are not chained into one sequence. In training the robot demo's steps are sampled
//!   keyframes, not consecutive steps, so a chain over them would be a different sequence
//!   from the closed loop's 30-90 consecutive steps; this way the same computation is
//!   trained and run. (Duan et al.'s network also acts from the demo's summary and the
//!   current observation only.)
//! - **Recurrent state at test time**: the adapted policy keeps only the demo's final LSTM
//!   state; nothing is carried from one control step to the next, and `reset` restarts the
//!   sampling counter of a mixture head, so a trial cannot leak into the next.
//! - **Without a demo** (`unadapted`): the LSTM starts from the zero state, as if it had
//!   read an empty video.
//! - DAML-only parts of the shared `policy` table are not used: `hidden` (the heads read the
//!   LSTM's output), `bias_transform_dim` and `feature_gate`.

use burn::module::Module;
use burn::nn::{Lstm, LstmConfig, LstmState};
use burn::tensor::Tensor;
use burn_autodiff::Autodiff;
use daml_core::{MetaLearner, Observations, PolicyOutput};
use daml_nn::{PatchBackend, PolicyConfig};
use serde::{Deserialize, Serialize};

use super::encoder::Encoder;
use super::heads::Heads;
use super::learner::{resolved_options, Baseline, BaselineAdamConfig, BaselineCommon, BaselineNet};
use crate::{fit_policy, LearnerError, LearnerSpec};

/// Options of the DA-LSTM learner (`[learner_options.da-lstm]`). Defaults are the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaLstmConfig {
    /// The shared architecture: conv stack, soft-argmax, action head, gripper and pose
    /// heads, data sizes (DAML's policy table; Table 1 presets copy `train.daml.policy`
    /// here). Default: DAML's default policy.
    pub policy: PolicyConfig,
    /// LSTM hidden units (default 512, the paper's).
    pub lstm_hidden: usize,
    /// Weight of the auxiliary pose loss (default 1, as DAML's).
    pub aux_weight: f32,
    /// The optimiser (default: Adam's default settings).
    pub adam: BaselineAdamConfig,
    /// Seed of the initialisation and of test-time sampling (the run's seed replaces it).
    pub seed: u64,
}

impl Default for DaLstmConfig {
    fn default() -> Self {
        DaLstmConfig {
            policy: PolicyConfig::default(),
            lstm_hidden: 512,
            aux_weight: 1.0,
            adam: BaselineAdamConfig::default(),
            seed: 0,
        }
    }
}

/// The DA-LSTM network.
#[derive(Module, Debug)]
pub struct DaLstmNet<B: PatchBackend> {
    /// Conv stack and soft-argmax, shared by the demo's frames and the observation.
    pub encoder: Encoder<B>,
    /// The recurrent layer.
    pub lstm: Lstm<B>,
    /// Pose, action and gripper heads.
    pub heads: Heads<B>,
}

impl<B: PatchBackend> DaLstmNet<B> {
    /// The network for a validated config.
    pub fn new(c: &DaLstmConfig, device: &B::Device) -> Self {
        let p = &c.policy;
        let input = p.feature_dim() + p.state_dim + Heads::<B>::pose_width(p);
        DaLstmNet {
            encoder: Encoder::new(p, device),
            lstm: LstmConfig::new(input, c.lstm_hidden, true).init(device),
            heads: Heads::new(p, c.lstm_hidden, device),
        }
    }

    /// One LSTM input per step: feature points, state and predicted poses.
    fn inputs(&self, obs: &Observations<B>) -> (Tensor<B, 3>, Tensor<B, 3>, Vec<Tensor<B, 3>>) {
        let features = self.encoder.forward(obs.rgb.clone(), obs.depth.clone());
        let poses = self.heads.poses(features.clone());
        let mut parts = vec![features.clone(), obs.state.clone()];
        parts.extend(poses.iter().cloned());
        (daml_core::concat::cat(parts, 2), features, poses)
    }
}

/// The LSTM state after the demo, cell and hidden, `[N, H]` each.
#[derive(Debug, Clone)]
pub struct DemoState<B: PatchBackend> {
    /// Cell state.
    pub cell: Tensor<B, 2>,
    /// Hidden state.
    pub hidden: Tensor<B, 2>,
}

impl<B: PatchBackend> BaselineNet<B> for DaLstmNet<B> {
    type Context = DemoState<B>;

    fn context(
        &self,
        _policy: &PolicyConfig,
        demo: Option<&Observations<B>>,
        n: usize,
        device: &B::Device,
    ) -> DemoState<B> {
        match demo {
            Some(d) => {
                let (x, ..) = self.inputs(d);
                let (_, state) = self.lstm.forward(x, None);
                DemoState {
                    cell: state.cell,
                    hidden: state.hidden,
                }
            }
            None => {
                let h = self.lstm.d_hidden;
                DemoState {
                    cell: Tensor::zeros([n, h], device),
                    hidden: Tensor::zeros([n, h], device),
                }
            }
        }
    }

    fn forward(
        &self,
        policy: &PolicyConfig,
        context: &DemoState<B>,
        obs: &Observations<B>,
    ) -> PolicyOutput<B> {
        let (n, t) = obs.batch_dims();
        let (x, features, poses) = self.inputs(obs);
        let [_, _, d] = x.dims();
        let h = self.lstm.d_hidden;
        // Every observation is one step from the demo's state: a batch of N * T sequences
        // of length 1.
        let per_step = |s: &Tensor<B, 2>| {
            s.clone()
                .reshape([n, 1, h])
                .expand([n, t, h])
                .reshape([n * t, h])
        };
        let state = LstmState::new(per_step(&context.cell), per_step(&context.hidden));
        let (out, _) = self.lstm.forward(x.reshape([n * t, 1, d]), Some(state));
        let hidden = out.reshape([n, t, h]);
        self.heads.output(policy, features, hidden, poses)
    }
}

/// Builds the DA-LSTM learner from its options (a [`DaLstmConfig`]).
pub fn build_da_lstm<B: PatchBackend>(
    spec: &LearnerSpec<'_, B>,
) -> Result<Box<dyn MetaLearner>, LearnerError> {
    let mut config: DaLstmConfig = spec.parse("da-lstm")?;
    config.seed = spec.seed;
    if let Some(shapes) = spec.shapes {
        fit_policy(&mut config.policy, shapes)?;
    }
    config.policy.validate()?;
    if config.lstm_hidden == 0 {
        return Err(LearnerError::Config(
            "options of learner 'da-lstm': lstm_hidden must be positive".into(),
        ));
    }
    let common = BaselineCommon {
        name: "da-lstm",
        policy: config.policy.clone(),
        aux_weight: config.aux_weight,
        adam: config.adam.clone(),
        seed: config.seed,
        options: resolved_options(&config)?,
    };
    let net = DaLstmNet::<Autodiff<B>>::new(&config, spec.device);
    Ok(Box::new(Baseline::<B, _>::new(common, net, spec.device)?))
}
