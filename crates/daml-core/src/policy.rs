//! The [`Policy`] trait and the tensors that flow through it.
//!
//! Shapes use `N` for tasks (the meta-batch), `T` for time steps of a demo and `R` for
//! the parameter rows (`1` shared or `N` per task, see [`crate::ParamSet`]).

use burn_tensor::{backend::Backend, Tensor};

use serde::{Deserialize, Serialize};

use crate::{ParamSet, ParamSpec, Result};

/// Auxiliary gripper poses a policy may predict from its feature points (supervised in the
/// meta-objective only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AuxPose {
    /// Pose at the end of the demo (placing, pick-and-place).
    Final,
    /// Pose when the gripper first contacts the object (pushing, pick-and-place).
    Contact,
}

/// Observations of `N` demos of `T` steps.
#[derive(Debug, Clone)]
pub struct Observations<B: Backend> {
    /// RGB frames `[N, T, 3, H, W]`, values in `[0, 1]`.
    pub rgb: Tensor<B, 5>,
    /// Depth frames `[N, T, 1, H, W]` where the scene is RGB-D.
    pub depth: Option<Tensor<B, 5>>,
    /// Robot state `[N, T, S]` (zeros for human demos).
    pub state: Tensor<B, 3>,
}

impl<B: Backend> Observations<B> {
    /// `(N, T)`.
    pub fn batch_dims(&self) -> (usize, usize) {
        let [n, t, ..] = self.rgb.dims();
        (n, t)
    }

    /// The first step of every demo: `T = 1`.
    pub fn first_step(&self) -> Self {
        Observations {
            rgb: self.rgb.clone().narrow(1, 0, 1),
            depth: self.depth.clone().map(|d| d.narrow(1, 0, 1)),
            state: self.state.clone().narrow(1, 0, 1),
        }
    }
}

/// The distribution over the continuous action.
#[derive(Debug, Clone)]
pub enum ActionDistribution<B: Backend> {
    /// A point prediction `[N, T, A]` trained by regression.
    Regression {
        /// Predicted action `[N, T, A]`.
        mean: Tensor<B, 3>,
    },
    /// A mixture density network with `M` isotropic-per-dimension Gaussian modes.
    Mixture {
        /// Unnormalised log mixture weights `[N, T, M]`.
        logits: Tensor<B, 3>,
        /// Mode means `[N, T, M, A]`.
        means: Tensor<B, 4>,
        /// Mode log standard deviations `[N, T, M, A]`.
        log_stds: Tensor<B, 4>,
    },
}

/// A distribution over the pixels of a feature map, one per demo and step: what a spatial
/// softmax puts where, before its expected position (a feature point) is taken.
#[derive(Debug, Clone)]
pub struct PixelDistribution<B: Backend> {
    /// Log-probabilities `[N, T, P]` over the map's `P` pixels (row-major).
    pub log_probs: Tensor<B, 3>,
    /// Each pixel's position `[P, 2]` as `(x, y)`, in the feature points' coordinates
    /// (`[-1, 1]` across the image).
    pub positions: Tensor<B, 2>,
}

impl<B: Backend> PixelDistribution<B> {
    /// The expected position `[N, T, 2]`.
    pub fn mean(&self) -> Tensor<B, 3> {
        let [n, t, p] = self.log_probs.dims();
        self.log_probs
            .clone()
            .exp()
            .reshape([n * t, p])
            .matmul(self.positions.clone())
            .reshape([n, t, 2])
    }
}

/// Everything a policy computes for `N` demos of `T` steps.
#[derive(Debug, Clone)]
pub struct PolicyOutput<B: Backend> {
    /// Feature points `f` from the spatial soft-argmax `[N, T, F]`.
    pub features: Tensor<B, 3>,
    /// Last hidden layer `h` `[N, T, H]`.
    pub hidden: Tensor<B, 3>,
    /// The continuous action distribution.
    pub action: ActionDistribution<B>,
    /// Gripper close logit `[N, T, 1]`, where the policy has a gripper head.
    pub gripper_logit: Option<Tensor<B, 3>>,
    /// Auxiliary gripper-pose predictions `[N, T, P]`, in the order of
    /// [`Policy::aux_poses`].
    pub poses: Vec<Tensor<B, 3>>,
    /// The one feature point `[N, T, 2]` the pose heads read, where they attend to a
    /// channel (daml-nn's `pose_attention`); `None` otherwise.
    pub attended_point: Option<Tensor<B, 3>>,
    /// The weights `[R, C]` over the channels that make
    /// [`attended_point`](Self::attended_point) (`R` = 1 or `N`); `None` without it.
    pub attention: Option<Tensor<B, 2>>,
    /// The distribution over pixels whose mean is
    /// [`attended_point`](Self::attended_point), where the point comes from a spatial
    /// softmax of its own (daml-nn's `pose_template`); `None` otherwise.
    pub attended_map: Option<PixelDistribution<B>>,
}

impl<B: Backend> PolicyOutput<B> {
    /// The output with each pose prediction cut to its first step (`[N, 1, P]`), for an
    /// auxiliary pose loss on the first step only.
    pub fn with_first_step_poses(mut self) -> Self {
        self.poses = self.poses.into_iter().map(|p| p.narrow(1, 0, 1)).collect();
        self
    }
}

/// Supervision from robot demos.
#[derive(Debug, Clone)]
pub struct Targets<B: Backend> {
    /// Actions `[N, T, A]`.
    pub actions: Tensor<B, 3>,
    /// Gripper command `[N, T, 1]` (1 = close), where recorded.
    pub gripper: Option<Tensor<B, 3>>,
    /// Gripper pose at the end of each demo `[N, P]`.
    pub final_pose: Option<Tensor<B, 2>>,
    /// Gripper pose when it first contacted the object `[N, P]`, where the demos record one.
    pub contact_pose: Option<Tensor<B, 2>>,
}

impl<B: Backend> Targets<B> {
    /// The target of one kind of auxiliary pose, where the demos have it.
    pub fn pose(&self, kind: AuxPose) -> Option<&Tensor<B, 2>> {
        match kind {
            AuxPose::Final => self.final_pose.as_ref(),
            AuxPose::Contact => self.contact_pose.as_ref(),
        }
    }

    /// These targets with the auxiliary poses of `kinds` only: the others are dropped, so
    /// [`Policy::auxiliary_loss`] leaves their heads out.
    pub fn with_poses_of(&self, kinds: &[AuxPose]) -> Self {
        let keep = |kind: AuxPose, pose: &Option<Tensor<B, 2>>| {
            pose.clone().filter(|_| kinds.contains(&kind))
        };
        Targets {
            actions: self.actions.clone(),
            gripper: self.gripper.clone(),
            final_pose: keep(AuxPose::Final, &self.final_pose),
            contact_pose: keep(AuxPose::Contact, &self.contact_pose),
        }
    }
}

/// A policy written functionally: the architecture lives in `self`, the parameters are
/// passed to [`Policy::forward`]. Implement it generically (`impl<B: Backend> Policy<B>`)
/// so the meta-learner can run it on both levels of nested autodiff.
pub trait Policy<B: Backend> {
    /// The parameters this policy needs, in a fixed order.
    fn param_specs(&self) -> &[ParamSpec];

    /// Maps observations to activations and the action distribution.
    ///
    /// `params` rows are either `1` (shared) or `N` (one row per demo of `obs`).
    fn forward(&self, params: &ParamSet<B>, obs: &Observations<B>) -> PolicyOutput<B>;

    /// [`Policy::forward`] with the action layers reading `given` (one `[N, P]` per entry of
    /// [`Policy::aux_poses`], in that order) in place of the auxiliary pose predictions:
    /// teacher forcing of the pose inputs in meta-training. The pose heads still predict
    /// from what the policy sees, into [`PolicyOutput::poses`]. Default: a policy whose
    /// action layers read no predicted poses has nothing to replace and ignores `given`.
    fn forward_with_given_poses(
        &self,
        params: &ParamSet<B>,
        obs: &Observations<B>,
        given: &[Tensor<B, 2>],
    ) -> PolicyOutput<B> {
        let _ = given;
        self.forward(params, obs)
    }

    /// Behavioural-cloning loss per demo `[N]` (negative log-likelihood or regression
    /// loss, plus gripper cross-entropy), averaged over time.
    fn behaviour_cloning_loss(
        &self,
        output: &PolicyOutput<B>,
        targets: &Targets<B>,
    ) -> Tensor<B, 1>;

    /// The auxiliary poses this policy predicts, in the order of [`PolicyOutput::poses`]
    /// (default none).
    fn aux_poses(&self) -> &[AuxPose] {
        &[]
    }

    /// The elementwise error `[N, T, P]` of an auxiliary pose's residual (prediction minus
    /// target) that [`auxiliary_loss`](Self::auxiliary_loss) averages (default: its square).
    fn pose_error(&self, residual: Tensor<B, 3>) -> Tensor<B, 3> {
        residual.powi_scalar(2)
    }

    /// Auxiliary pose loss per demo `[N]`: the mean [`pose_error`](Self::pose_error) of
    /// each prediction in [`PolicyOutput::poses`] against the target of its kind (a kind
    /// the demos lack adds nothing; the learner checks batches beforehand). Part of the
    /// meta-objective only; never used by the inner step.
    fn auxiliary_loss(&self, output: &PolicyOutput<B>, targets: &Targets<B>) -> Tensor<B, 1> {
        let [n, ..] = output.hidden.dims();
        let mut total = Tensor::zeros([n], &output.hidden.device());
        let pairs = output
            .poses
            .iter()
            .zip(self.aux_poses())
            .filter_map(|(pred, kind)| targets.pose(*kind).map(|t| (pred, t)));
        for (pred, target) in pairs {
            let [_, t, p] = pred.dims();
            let target: Tensor<B, 3> = target.clone().reshape([n, 1, p]);
            let err = self
                .pose_error(pred.clone() - target)
                .sum_dim(2)
                .sum_dim(1)
                .reshape([n]);
            total = total + err.div_scalar((t * p) as f32);
        }
        total
    }

    /// Picks one action per demo and step from the distribution: the regression mean, or
    /// for a mixture the most probable of `samples` draws. Returns `[N * T * A]` values.
    fn select_actions(
        &self,
        output: &PolicyOutput<B>,
        samples: usize,
        seed: u64,
    ) -> Result<Vec<f32>>;
}
