//! Domain-adaptive meta-learning (Algorithms 1 and 2 of the paper).

use std::sync::Arc;

use burn_autodiff::Autodiff;
use burn_tensor::{activation, backend::AutodiffBackend, backend::Backend, Tensor, TensorData};
use daml_core::{
    state_from_json, state_to_json, Action, AdaptationLoss, AdaptedPolicy, AuxPose, CoreError,
    DataShapes, HumanDemo, LossInput, MetaBatch, MetaLearner, MetaStepStats, Observations,
    ParamSet, ParamSpec, ParamValues, Policy, PolicyOutput, Registry, RobotDemo, Targets,
    WarmStartParts,
};
use daml_losses::{builtin_losses, LossConstructor, LossSpec, NestedLoss};
use daml_nn::{ActionHeadConfig, ConvPolicy, PolicyConfig};
use serde::{Deserialize, Serialize};

use crate::{Adam, AdamConfig, AdamState, LearnerError, NestedPolicy};

/// Which adaptation loss to use, by registry name, with its own options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossSelection {
    /// Registry name (`temporal`, `linear`, `bc`, or a user-registered loss).
    pub name: String,
    /// The loss's options (omitted: its defaults).
    #[serde(default)]
    pub options: serde_json::Value,
}

impl Default for LossSelection {
    fn default() -> Self {
        LossSelection {
            name: "temporal".into(),
            options: serde_json::Value::Null,
        }
    }
}

/// DAML hyper-parameters. Defaults are the `small` preset of the JAX reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DamlConfig {
    /// The policy architecture.
    pub policy: PolicyConfig,
    /// The adaptation loss.
    pub loss: LossSelection,
    /// Inner gradient steps K (paper: 5 for the PR2 experiments; reference: 1).
    pub inner_steps: usize,
    /// Inner step size alpha (paper: 0.01 placing, 0.005 pushing and pick-and-place).
    pub inner_lr: f32,
    /// Meta-learn alpha (a scalar) together with theta and psi.
    pub learn_inner_lr: bool,
    /// Clip inner gradients elementwise to `[-c, c]` (paper: 30; `null` disables).
    pub inner_grad_clip: Option<f32>,
    /// Weight of the auxiliary gripper-pose loss in the meta-objective.
    pub aux_weight: f32,
    /// Supervise the auxiliary poses on the first frame of each outer demo only (default
    /// false: every frame). With the sampler's `include_first_step`, that frame is the
    /// demo's first step, where the arm has not moved yet: the pose head must then locate
    /// the target from what the adaptation made of the video, as the Sawyer experiment
    /// predicts the final pose from the first image. On later frames the arm's own position
    /// gives the pose away.
    pub aux_first_frame_only: bool,
    /// Keep psi at its initial value (an ablation: only theta is meta-learned).
    pub freeze_loss: bool,
    /// The outer optimiser.
    pub adam: AdamConfig,
    /// Seed of the parameter initialisation and of test-time action sampling.
    pub seed: u64,
    /// Split each meta-batch into this many parts of consecutive tasks, computed side by
    /// side on their own threads (one rayon thread each), and combine their meta-gradients
    /// weighted by their task counts (default 1: the whole batch in one graph). The
    /// gradient is the same up to the order of floating-point sums, so a run's bits depend
    /// on this number, never on the machine's core count. One training run on 2 cores is
    /// about twice as fast with 2 (docs/PERFORMANCE.md); cells run side by side
    /// (`table1 --jobs 2`) gain nothing. Not in the paper. Left out of the serialised config
    /// when 1, so the cache keys of runs made before the option existed stay valid.
    #[serde(skip_serializing_if = "is_one")]
    pub task_threads: usize,
    /// Feed a zero robot state to the inner step when its demo is a robot demo with actions
    /// (MIL, the `bc` loss), as a human video's inner step always is (the authors'
    /// `--zero_state`): the behavioural-cloning loss of the inner demo can then not be
    /// lowered through the state input, only through what the policy sees. Default false
    /// (the demo's own states; left out of the serialised config, so earlier cache keys stay
    /// valid).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub zero_inner_state: bool,
    /// The fraction of meta-training steps in which the policy's action layers read the
    /// outer demos' true auxiliary poses instead of the pose heads' predictions (teacher
    /// forcing, [`daml_core::Policy::forward_with_given_poses`]); the heads are still
    /// supervised by the auxiliary loss in those steps. The forced steps are spread evenly
    /// (step `s` is forced when `floor((s + 1) f) > floor(s f)`), so a run stays
    /// deterministic. Validation and evaluation never force. Not in the paper: it teaches
    /// the action to follow the pose input before the adaptation has learned to predict
    /// the pose from the video. Default 0 (left out of the serialised config, so earlier
    /// cache keys stay valid); needs an auxiliary pose head.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub pose_teacher_forcing: f32,
    /// The meta-training step from which [`DamlConfig::pose_teacher_forcing`] applies
    /// (default 0: from the start). Before it no step is forced; from it on the steps are
    /// chosen by the same rule on the step count, so a run forced from step `s` takes the
    /// same steps as one trained unforced to `s` and resumed with forcing. Not in the
    /// paper. Left out of the serialised config when 0.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub pose_teacher_forcing_from: u64,
    /// Weight of the auxiliary pose loss of the *unadapted* policy (theta, no inner step)
    /// on the outer demos, added to the meta-objective (default 0: none). Supervised on the
    /// first step only when [`DamlConfig::aux_first_frame_only`], on every outer frame
    /// otherwise. Not in the paper. Where a pose does not depend on the task, such as the
    /// pick-and-place contact pose (the scene has one item), theta can locate it without
    /// the video; meta-training without this term left theta's contact head blind to the
    /// item (slope 0.02-0.08 on its lateral position) and the adapted one following it
    /// only half-way; with it both follow the item (slope 0.93-0.97; README, issue 9,
    /// twenty-sixth and twenty-seventh sessions). The term is part of a training step's
    /// `meta_loss`, not of its `aux_loss` nor of the validation loss. Left out of the
    /// serialised config at 0, so earlier cache keys stay valid; needs an auxiliary pose
    /// head.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub unadapted_aux_weight: f32,
    /// The pose heads that [`DamlConfig::unadapted_aux_weight`]'s loss supervises (default
    /// empty: every head of `policy.aux_poses`). A pose that depends on the task, such as
    /// pick-and-place's final pose (the container the video shows), cannot be known before
    /// the inner step, so supervising theta on it teaches its head the average over the
    /// tasks, the middle container; `["contact"]` keeps the term to the pose theta can see.
    /// (On pick-and-place's first curriculum stage this did not make the adapted final head
    /// read the container: README, issue 9, thirty-third session.) Not in the paper. Left
    /// out of the serialised config when empty, so earlier cache keys stay valid; each kind
    /// must be one of `policy.aux_poses`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub unadapted_aux_poses: Vec<AuxPose>,
    /// The pose heads whose error on the inner demo an adaptation loss that asks for it
    /// (`bc` with a `pose_weight`) adds to the inner step (default empty: every head of
    /// `policy.aux_poses`). A pose that does not depend on the task, such as
    /// pick-and-place's contact pose (the scene has one item), tells the inner step
    /// nothing about the task; `["final"]` keeps the term to the pose the demo shows.
    /// (In pick-and-place's first curriculum stage with a robot demo, `["final"]` scored
    /// 22.2 % against a shuffled 4.4 %, where both poses scored 13.3 % against 13.3 %; the
    /// cell after stages 2 and 3 scored 11.1 % against 15.6 % with both. README, issue 9,
    /// thirty-fifth session.) Not in the paper. Left out of the serialised config when empty, so
    /// earlier cache keys stay valid; each kind must be one of `policy.aux_poses`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub inner_aux_poses: Vec<AuxPose>,
}

/// `targets` with only the poses of the heads `kinds` names; an empty list names every
/// head (the default of [`DamlConfig::inner_aux_poses`] and
/// [`DamlConfig::unadapted_aux_poses`]).
fn poses_of_heads<B: Backend>(targets: Targets<B>, kinds: &[AuxPose]) -> Targets<B> {
    if kinds.is_empty() {
        targets
    } else {
        targets.with_poses_of(kinds)
    }
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

impl Default for DamlConfig {
    fn default() -> Self {
        DamlConfig {
            policy: PolicyConfig::small(),
            loss: LossSelection::default(),
            inner_steps: 1,
            inner_lr: 0.01,
            learn_inner_lr: false,
            inner_grad_clip: Some(30.0),
            aux_weight: 1.0,
            aux_first_frame_only: false,
            freeze_loss: false,
            adam: AdamConfig::default(),
            seed: 0,
            task_threads: 1,
            zero_inner_state: false,
            pose_teacher_forcing: 0.0,
            pose_teacher_forcing_from: 0,
            unadapted_aux_weight: 0.0,
            unadapted_aux_poses: Vec::new(),
            inner_aux_poses: Vec::new(),
        }
    }
}

impl DamlConfig {
    /// Whether a state saved under `other` can be loaded under these options: every option
    /// equal but the policy's `frozen_in_inner_step`, which changes what an inner step
    /// updates, not what is stored ([`daml_nn::PolicyConfig::same_network`]).
    pub fn same_learner(&self, other: &DamlConfig) -> bool {
        self.policy.same_network(&other.policy)
            && DamlConfig {
                policy: other.policy.clone(),
                ..self.clone()
            } == *other
    }

    /// Checks that every pose kind of the option `field` is a head of `policy.aux_poses`.
    fn check_pose_heads(&self, field: &str, kinds: &[AuxPose]) -> Result<(), LearnerError> {
        match kinds.iter().find(|k| !self.policy.aux_poses.contains(k)) {
            Some(kind) => Err(LearnerError::Config(format!(
                "{field} names {kind:?}, which is not a head of policy.aux_poses ({:?})",
                self.policy.aux_poses
            ))),
            None => Ok(()),
        }
    }

    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), LearnerError> {
        self.policy.validate()?;
        if self.inner_steps == 0 {
            return Err(LearnerError::Config(
                "inner_steps must be at least 1".into(),
            ));
        }
        if !(self.inner_lr.is_finite() && self.inner_lr > 0.0) {
            return Err(LearnerError::Config(format!(
                "inner_lr must be positive, got {}",
                self.inner_lr
            )));
        }
        if let Some(c) = self.inner_grad_clip {
            if !(c.is_finite() && c > 0.0) {
                return Err(LearnerError::Config(format!(
                    "inner_grad_clip must be positive, got {c}"
                )));
            }
        }
        if self.task_threads == 0 {
            return Err(LearnerError::Config(
                "task_threads must be at least 1, got 0".into(),
            ));
        }
        let f = self.pose_teacher_forcing;
        if !(0.0..=1.0).contains(&f) {
            return Err(LearnerError::Config(format!(
                "pose_teacher_forcing must be a fraction in [0, 1], got {f}"
            )));
        }
        if f == 0.0 && self.pose_teacher_forcing_from > 0 {
            return Err(LearnerError::Config(format!(
                "pose_teacher_forcing_from = {} without pose_teacher_forcing (a fraction above 0)",
                self.pose_teacher_forcing_from
            )));
        }
        if f > 0.0 && self.policy.aux_poses.is_empty() {
            return Err(LearnerError::Config(
                "pose_teacher_forcing needs an auxiliary pose head (policy.aux_poses)".into(),
            ));
        }
        let u = self.unadapted_aux_weight;
        if !(u.is_finite() && u >= 0.0) {
            return Err(LearnerError::Config(format!(
                "unadapted_aux_weight must be non-negative, got {u}"
            )));
        }
        if u > 0.0 && self.policy.aux_poses.is_empty() {
            return Err(LearnerError::Config(
                "unadapted_aux_weight needs an auxiliary pose head (policy.aux_poses)".into(),
            ));
        }
        self.check_pose_heads("unadapted_aux_poses", &self.unadapted_aux_poses)?;
        self.check_pose_heads("inner_aux_poses", &self.inner_aux_poses)?;
        if u == 0.0 && !self.unadapted_aux_poses.is_empty() {
            return Err(LearnerError::Config(
                "unadapted_aux_poses without unadapted_aux_weight (a weight above 0)".into(),
            ));
        }
        if !(self.adam.lr.is_finite() && self.adam.lr > 0.0) {
            return Err(LearnerError::Config(format!(
                "adam.lr must be positive, got {}",
                self.adam.lr
            )));
        }
        self.adam
            .schedule
            .validate("adam.schedule")
            .map_err(LearnerError::Config)?;
        Ok(())
    }
}

/// Everything needed to resume or reuse a meta-trained learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DamlState {
    /// The config it was trained with.
    pub config: DamlConfig,
    /// Policy initialisation theta.
    pub theta: ParamValues,
    /// Loss parameters psi.
    pub psi: ParamValues,
    /// Inner step size alpha.
    pub inner_lr: f32,
    /// Optimiser state.
    pub adam: AdamState,
    /// Meta-training steps taken.
    pub step: u64,
}

/// Meta-gradients of one batch, before the optimiser step.
#[derive(Debug, Clone)]
pub struct MetaGradients<B: Backend> {
    /// The losses of the batch.
    pub stats: MetaStepStats,
    /// d meta-loss / d theta, one `[1, numel]` tensor per policy parameter.
    pub theta: Vec<Tensor<B, 2>>,
    /// d meta-loss / d psi.
    pub psi: Vec<Tensor<B, 2>>,
    /// d meta-loss / d alpha, when alpha is learned.
    pub inner_lr: Option<Tensor<B, 2>>,
}

/// The weighted sum of the meta-gradients and losses of the parts of one meta-batch (each
/// loss is a mean over its part's tasks, so weights proportional to the task counts give the
/// whole batch's mean).
fn combine_meta_gradients<B: Backend>(
    (first, w0): (MetaGradients<B>, f64),
    rest: impl Iterator<Item = (MetaGradients<B>, f64)>,
) -> MetaGradients<B> {
    let weigh = |ts: Vec<Tensor<B, 2>>, w: f64| -> Vec<Tensor<B, 2>> {
        ts.into_iter().map(|t| t.mul_scalar(w)).collect()
    };
    let add = |a: Vec<Tensor<B, 2>>, b: Vec<Tensor<B, 2>>| -> Vec<Tensor<B, 2>> {
        a.into_iter().zip(b).map(|(x, y)| x + y).collect()
    };
    let mut stats = MetaStepStats {
        meta_loss: first.stats.meta_loss * w0,
        bc_loss: first.stats.bc_loss * w0,
        aux_loss: first.stats.aux_loss * w0,
        inner_loss: first.stats.inner_loss * w0,
        grad_norm: None,
    };
    let mut theta = weigh(first.theta, w0);
    let mut psi = weigh(first.psi, w0);
    let mut inner_lr = first.inner_lr.map(|t| t.mul_scalar(w0));
    for (part, w) in rest {
        stats.meta_loss += part.stats.meta_loss * w;
        stats.bc_loss += part.stats.bc_loss * w;
        stats.aux_loss += part.stats.aux_loss * w;
        stats.inner_loss += part.stats.inner_loss * w;
        theta = add(theta, weigh(part.theta, w));
        psi = add(psi, weigh(part.psi, w));
        inner_lr = inner_lr
            .zip(part.inner_lr)
            .map(|(a, b)| a + b.mul_scalar(w));
    }
    MetaGradients {
        stats,
        theta,
        psi,
        inner_lr,
    }
}

/// The DAML meta-learner over a base backend `B` (e.g. `NdArray`).
pub struct Daml<B: Backend, P: NestedPolicy<B> = ConvPolicy> {
    config: DamlConfig,
    policy: P,
    loss: Box<dyn NestedLoss<B>>,
    theta_specs: Arc<[ParamSpec]>,
    psi_specs: Arc<[ParamSpec]>,
    /// theta, psi and (when learned) alpha, in that order, each `[1, numel]`.
    params: Vec<Tensor<B, 2>>,
    adam: Adam<B>,
    step: u64,
    device: B::Device,
}

/// The step size, fixed or a tracked scalar.
enum StepSize<B: Backend> {
    Fixed(f32),
    Learned(Tensor<B, 2>),
}

/// The inner loop (used by meta-training on `AB = Autodiff<Autodiff<B>>` and by
/// adaptation/validation on `AB = Autodiff<B>`): K steps of
/// `phi <- phi - alpha * clip(grad_phi L_psi(phi, demo))` from `theta`.
///
/// `theta` has shared rows; the adapted parameters of the result have one row per demo
/// of `obs` (`[N, numel]`), the others stay shared. Returns the adapted set and the mean
/// inner loss before the first step.
#[allow(clippy::too_many_arguments)]
fn inner_adapt<AB, P>(
    policy: &P,
    loss: &dyn AdaptationLoss<AB>,
    theta: &ParamSet<AB::InnerBackend>,
    psi: &ParamSet<AB::InnerBackend>,
    alpha: &StepSize<AB::InnerBackend>,
    obs: &Observations<AB::InnerBackend>,
    targets: Option<&Targets<AB::InnerBackend>>,
    steps: usize,
    clip: Option<f32>,
    first_frame_poses: bool,
) -> daml_core::Result<(ParamSet<AB::InnerBackend>, f64)>
where
    AB: AutodiffBackend,
    P: Policy<AB>,
{
    let (n, _) = obs.batch_dims();
    let lift5 = |t: &Tensor<AB::InnerBackend, 5>| Tensor::<AB, 5>::from_inner(t.clone());
    let obs_ab = Observations {
        rgb: lift5(&obs.rgb),
        depth: obs.depth.as_ref().map(lift5),
        state: Tensor::from_inner(obs.state.clone()),
    };
    let targets_ab = targets.map(|t| Targets {
        actions: Tensor::from_inner(t.actions.clone()),
        gripper: t.gripper.clone().map(Tensor::from_inner),
        final_pose: t.final_pose.clone().map(Tensor::from_inner),
        contact_pose: t.contact_pose.clone().map(Tensor::from_inner),
    });
    let psi_ab = psi.map(|_, t| Tensor::<AB, 2>::from_inner(t));
    let specs = theta.specs().clone();
    let mut phi: Vec<Tensor<AB::InnerBackend, 2>> = theta
        .tensors()
        .iter()
        .zip(specs.iter())
        .map(|(t, s)| {
            if s.adapt && t.dims()[0] == 1 && n > 1 {
                t.clone().repeat_dim(0, n)
            } else {
                t.clone()
            }
        })
        .collect();
    let mut first_loss = f64::NAN;
    for k in 0..steps {
        let lifted = ParamSet::new(
            specs.clone(),
            phi.iter()
                .zip(specs.iter())
                .map(|(t, s)| {
                    let t = Tensor::<AB, 2>::from_inner(t.clone());
                    if s.adapt {
                        t.require_grad()
                    } else {
                        t
                    }
                })
                .collect(),
        );
        let out = policy.forward(&lifted, &obs_ab);
        let behaviour_cloning = match (&targets_ab, loss.needs_actions()) {
            (Some(t), true) => Some(policy.behaviour_cloning_loss(&out, t)),
            _ => None,
        };
        let pose_error = match (&targets_ab, loss.needs_actions() && loss.needs_poses()) {
            (Some(t), true) => Some(inner_pose_error(policy, &out, t, first_frame_poses)),
            _ => None,
        };
        let l = loss.loss(
            &psi_ab,
            &LossInput {
                features: if loss.holds_features() {
                    Tensor::from_inner(out.features.inner().detach())
                } else {
                    out.features
                },
                hidden: out.hidden,
                behaviour_cloning,
                pose_error,
                attended_point: out.attended_point,
                attention: out.attention,
                attended_map: out.attended_map,
            },
        )?;
        let total = l.sum();
        if k == 0 {
            first_loss = total.clone().inner().into_scalar().elem::<f64>() / n as f64;
            if !first_loss.is_finite() {
                return Err(CoreError::NonFinite {
                    what: format!("inner adaptation loss '{}'", loss.name()),
                    value: first_loss,
                });
            }
        }
        let grads = total.backward();
        for (i, s) in specs.iter().enumerate() {
            if !s.adapt {
                continue;
            }
            // A parameter the loss does not reach (e.g. the action head) has no gradient.
            if let Some(g) = lifted.tensors()[i].grad(&grads) {
                let g = match clip {
                    Some(c) => g.clamp(-c, c),
                    None => g,
                };
                let step = match alpha {
                    StepSize::Fixed(a) => g.mul_scalar(*a),
                    StepSize::Learned(a) => g * a.clone(),
                };
                phi[i] = phi[i].clone() - step;
            }
        }
    }
    Ok((ParamSet::new(specs, phi), first_loss))
}

/// The policy's auxiliary pose loss on the inner demo (its first step only with
/// `first_frame`, as [`DamlConfig::aux_first_frame_only`] does for the outer demos).
fn inner_pose_error<AB: Backend, P: Policy<AB>>(
    policy: &P,
    out: &PolicyOutput<AB>,
    targets: &Targets<AB>,
    first_frame: bool,
) -> Tensor<AB, 1> {
    if !first_frame {
        return policy.auxiliary_loss(out, targets);
    }
    policy.auxiliary_loss(&out.clone().with_first_step_poses(), targets)
}

use burn_tensor::ElementConversion;

type Inner<B> = Autodiff<B>;
type Outer<B> = Autodiff<Autodiff<B>>;

impl<B: daml_nn::PatchBackend> Daml<B, ConvPolicy> {
    /// Builds DAML with the paper's [`ConvPolicy`] and a loss from the built-in registry.
    pub fn new(config: DamlConfig, device: &B::Device) -> Result<Self, LearnerError> {
        Self::new_with_losses(config, &builtin_losses::<B>(), device)
    }

    /// Builds DAML with the paper's [`ConvPolicy`] and a loss from `losses` (the built-in
    /// registry plus, for example, a user's own losses registered under new names).
    pub fn new_with_losses(
        config: DamlConfig,
        losses: &Registry<LossConstructor<B>>,
        device: &B::Device,
    ) -> Result<Self, LearnerError> {
        config.validate()?;
        let policy = ConvPolicy::new(config.policy.clone())?;
        let ctor = losses.get(&config.loss.name)?;
        let loss = ctor(&LossSpec {
            feature_dim: config.policy.feature_dim(),
            hidden_dim: config.policy.hidden_dim(),
            options: &config.loss.options,
        })?;
        let theta = policy.init_values(config.seed)?;
        Self::with_parts(config, policy, loss, theta, device)
    }

    /// Restores a learner from a checkpointed state.
    pub fn from_state(state: &DamlState, device: &B::Device) -> Result<Self, LearnerError> {
        Self::from_state_with_losses(state, &builtin_losses::<B>(), device)
    }

    /// Restores a learner whose loss comes from `losses`.
    pub fn from_state_with_losses(
        state: &DamlState,
        losses: &Registry<LossConstructor<B>>,
        device: &B::Device,
    ) -> Result<Self, LearnerError> {
        let mut learner = Self::new_with_losses(state.config.clone(), losses, device)?;
        learner.load_state(state)?;
        Ok(learner)
    }
}

impl<B: Backend, P: NestedPolicy<B>> Daml<B, P> {
    /// Builds DAML from a policy, a loss and initial policy values (for custom plugins).
    pub fn with_parts(
        config: DamlConfig,
        policy: P,
        loss: Box<dyn NestedLoss<B>>,
        theta: ParamValues,
        device: &B::Device,
    ) -> Result<Self, LearnerError> {
        config.validate()?;
        let theta_specs: Arc<[ParamSpec]> = Policy::<B>::param_specs(&policy).to_vec().into();
        theta.check_specs(&theta_specs, "policy initialisation")?;
        theta.validate()?;
        let psi_specs: Arc<[ParamSpec]> = AdaptationLoss::<B>::param_specs(&*loss).to_vec().into();
        let psi = ParamValues::init(&psi_specs, config.seed.wrapping_add(1));
        let mut params: Vec<Tensor<B, 2>> = theta.to_param_set::<B>(device).into_tensors();
        params.extend(psi.to_param_set::<B>(device).into_tensors());
        if config.learn_inner_lr {
            params.push(Tensor::from_data(
                TensorData::new(vec![config.inner_lr], [1, 1]),
                device,
            ));
        }
        let adam = Adam::new(config.adam.clone(), &params);
        Ok(Daml {
            config,
            policy,
            loss,
            theta_specs,
            psi_specs,
            params,
            adam,
            step: 0,
            device: device.clone(),
        })
    }

    /// The config.
    pub fn config(&self) -> &DamlConfig {
        &self.config
    }

    /// The policy.
    pub fn policy(&self) -> &P {
        &self.policy
    }

    /// Meta-training steps taken.
    pub fn steps_taken(&self) -> u64 {
        self.step
    }

    /// The raw parameter tensors: theta, then psi, then alpha when learned (for tests and
    /// tools that perturb or inspect them).
    pub fn params_mut(&mut self) -> &mut [Tensor<B, 2>] {
        &mut self.params
    }

    /// Number of theta tensors (the first entries of [`Daml::params_mut`]).
    pub fn theta_len(&self) -> usize {
        self.theta_specs.len()
    }

    fn split<BB: Backend>(
        &self,
        all: Vec<Tensor<BB, 2>>,
    ) -> (ParamSet<BB>, ParamSet<BB>, Option<Tensor<BB, 2>>) {
        let mut it = all.into_iter();
        let theta = (&mut it).take(self.theta_specs.len()).collect();
        let psi = (&mut it).take(self.psi_specs.len()).collect();
        (
            ParamSet::new(self.theta_specs.clone(), theta),
            ParamSet::new(self.psi_specs.clone(), psi),
            it.next(),
        )
    }

    fn step_size<BB: Backend>(&self, learned: Option<Tensor<BB, 2>>) -> StepSize<BB> {
        match learned {
            Some(a) => StepSize::Learned(a),
            None => StepSize::Fixed(self.config.inner_lr),
        }
    }

    /// The inner demos' observations and (for losses that need actions) targets.
    fn inner_data<BB: Backend<Device = B::Device>>(
        &self,
        batch: &MetaBatch,
    ) -> daml_core::Result<(Observations<BB>, Option<Targets<BB>>)> {
        if AdaptationLoss::<B>::needs_actions(&*self.loss) {
            let demos = batch.inner_robot_demos().ok_or_else(|| {
                CoreError::Unsupported(format!(
                    "adaptation loss '{}' needs inner demos with actions",
                    AdaptationLoss::<B>::name(&*self.loss)
                ))
            })?;
            let mut observations = daml_core::robot_observations(&demos, &self.device);
            if self.config.zero_inner_state {
                observations.state = observations.state.zeros_like();
            }
            Ok((
                observations,
                Some(self.inner_targets(daml_core::robot_targets(&demos, &self.device))),
            ))
        } else {
            Ok((
                batch.human_observations(self.config.policy.state_dim, &self.device),
                None,
            ))
        }
    }

    /// An inner robot demo's targets with only the poses of
    /// [`DamlConfig::inner_aux_poses`] (all of them when it is empty).
    fn inner_targets<BB: Backend>(&self, targets: Targets<BB>) -> Targets<BB> {
        poses_of_heads(targets, &self.config.inner_aux_poses)
    }

    /// Whether the current meta-training step teaches the action layers with the true
    /// poses ([`DamlConfig::pose_teacher_forcing`]).
    fn pose_teacher_forced(&self) -> bool {
        if self.step < self.config.pose_teacher_forcing_from {
            return false;
        }
        let f = f64::from(self.config.pose_teacher_forcing);
        let s = self.step as f64;
        ((s + 1.0) * f).floor() > (s * f).floor()
    }

    /// The meta-objective on the outer demos' observations and targets; with
    /// `teacher_forced`, the action layers read the demos' true auxiliary poses.
    fn outer_loss<BB: Backend<Device = B::Device>>(
        &self,
        phi: &ParamSet<BB>,
        obs: &Observations<BB>,
        targets: &Targets<BB>,
        teacher_forced: bool,
    ) -> (Tensor<BB, 1>, Tensor<BB, 1>, Tensor<BB, 1>)
    where
        P: Policy<BB>,
    {
        let given: Vec<Tensor<BB, 2>> = if teacher_forced {
            Policy::<BB>::aux_poses(&self.policy)
                .iter()
                .map_while(|kind| targets.pose(*kind).cloned())
                .collect()
        } else {
            Vec::new()
        };
        let mut out = self.policy.forward_with_given_poses(phi, obs, &given);
        let bc = self.policy.behaviour_cloning_loss(&out, targets).mean();
        if self.config.aux_first_frame_only {
            out = out.with_first_step_poses();
        }
        let aux = self.policy.auxiliary_loss(&out, targets).mean();
        let meta = bc.clone() + aux.clone().mul_scalar(self.config.aux_weight);
        (meta, bc, aux)
    }

    /// The auxiliary pose loss of the unadapted policy `theta` on the outer demos (their
    /// first step only with [`DamlConfig::aux_first_frame_only`]).
    fn unadapted_aux_loss<BB: Backend<Device = B::Device>>(
        &self,
        theta: &ParamSet<BB>,
        obs: &Observations<BB>,
        targets: &Targets<BB>,
    ) -> Tensor<BB, 1>
    where
        P: Policy<BB>,
    {
        let out = if self.config.aux_first_frame_only {
            self.policy.forward(theta, &obs.first_step())
        } else {
            self.policy.forward(theta, obs)
        };
        let targets = poses_of_heads(targets.clone(), &self.config.unadapted_aux_poses);
        self.policy.auxiliary_loss(&out, &targets).mean()
    }

    fn check_batch(&self, batch: &MetaBatch) -> daml_core::Result<()> {
        batch.validate()?;
        let p = &self.config.policy;
        let first = &batch.tasks[0];
        let expect = [
            ("frame height", p.image_height, first.robot.frames.height),
            ("frame width", p.image_width, first.robot.frames.width),
            ("robot state dim", p.state_dim, first.robot.states.dim),
            ("robot action dim", p.action_dim, first.robot.actions.dim),
        ];
        for (what, want, got) in expect {
            if want != got {
                return Err(CoreError::shape(format!("meta-batch {what}"), want, got));
            }
        }
        if p.depth != first.robot.depth.is_some() || p.depth != first.human.depth.is_some() {
            return Err(CoreError::shape(
                "meta-batch depth frames",
                if p.depth { "present" } else { "absent" },
                "the opposite",
            ));
        }
        if p.gripper && first.robot.gripper.is_empty() {
            return Err(CoreError::shape(
                "meta-batch gripper commands",
                "present (the policy has a gripper head)",
                "absent",
            ));
        }
        if first.robot.final_pose.len() != p.pose_dim && !p.aux_poses.is_empty() {
            return Err(CoreError::shape(
                "meta-batch final pose",
                p.pose_dim,
                first.robot.final_pose.len(),
            ));
        }
        if p.aux_poses.contains(&daml_core::AuxPose::Contact) && first.robot.contact_pose.is_none()
        {
            return Err(CoreError::shape(
                "meta-batch contact pose",
                "present (the policy predicts a contact pose)",
                "absent",
            ));
        }
        Ok(())
    }

    /// The meta-loss of a batch and its exact second-order gradients, without updating:
    /// in one graph, or in [`DamlConfig::task_threads`] parts side by side.
    pub fn meta_gradients(&self, batch: &MetaBatch) -> daml_core::Result<MetaGradients<B>> {
        let parts = self.config.task_threads.min(batch.tasks.len());
        if parts <= 1 {
            return self.meta_gradients_in_one_graph(batch);
        }
        self.check_batch(batch)?;
        let n = batch.tasks.len();
        let batches: Vec<MetaBatch> = (0..parts)
            .map(|i| MetaBatch {
                tasks: batch.tasks[i * n / parts..(i + 1) * n / parts].to_vec(),
            })
            .collect();
        let results: Vec<daml_core::Result<MetaGradients<B>>> = std::thread::scope(|scope| {
            let handles: Vec<_> = batches
                .iter()
                .map(|part| scope.spawn(move || self.meta_gradients_on_one_thread(part)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(CoreError::Unsupported(
                            "a meta-gradient thread panicked".into(),
                        ))
                    })
                })
                .collect()
        });
        let weights: Vec<f64> = batches
            .iter()
            .map(|b| b.tasks.len() as f64 / n as f64)
            .collect();
        let mut parts = results
            .into_iter()
            .collect::<daml_core::Result<Vec<_>>>()?
            .into_iter()
            .zip(weights);
        let first = parts
            .next()
            .ok_or_else(|| CoreError::Unsupported("a split meta-batch without parts".into()))?;
        Ok(combine_meta_gradients(first, parts))
    }

    /// [`Self::meta_gradients_in_one_graph`] inside a one-thread rayon pool, so parts running
    /// side by side do not share the global pool.
    fn meta_gradients_on_one_thread(
        &self,
        batch: &MetaBatch,
    ) -> daml_core::Result<MetaGradients<B>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| CoreError::Unsupported(format!("building a rayon pool: {e}")))?;
        pool.install(|| self.meta_gradients_in_one_graph(batch))
    }

    /// The meta-loss of a batch and its exact second-order gradients, in one graph.
    fn meta_gradients_in_one_graph(
        &self,
        batch: &MetaBatch,
    ) -> daml_core::Result<MetaGradients<B>> {
        self.check_batch(batch)?;
        let tracked: Vec<Tensor<Inner<B>, 2>> = self
            .params
            .iter()
            .map(|p| Tensor::from_inner(p.clone()).require_grad())
            .collect();
        let (theta, psi, alpha) = self.split(tracked.clone());
        let (obs, targets) = self.inner_data::<Inner<B>>(batch)?;
        let (phi, inner_loss) = inner_adapt::<Outer<B>, P>(
            &self.policy,
            &*self.loss,
            &theta,
            &psi,
            &self.step_size(alpha),
            &obs,
            targets.as_ref(),
            self.config.inner_steps,
            self.config.inner_grad_clip,
            self.config.aux_first_frame_only,
        )?;
        let outer_obs = batch.robot_observations::<Inner<B>>(&self.device);
        let outer_targets = batch.robot_targets::<Inner<B>>(&self.device);
        let (mut meta, bc, aux) =
            self.outer_loss(&phi, &outer_obs, &outer_targets, self.pose_teacher_forced());
        if self.config.unadapted_aux_weight > 0.0 {
            meta = meta
                + self
                    .unadapted_aux_loss(&theta, &outer_obs, &outer_targets)
                    .mul_scalar(self.config.unadapted_aux_weight);
        }
        let stats = MetaStepStats {
            meta_loss: meta.clone().into_scalar().elem::<f64>(),
            bc_loss: bc.into_scalar().elem::<f64>(),
            aux_loss: aux.into_scalar().elem::<f64>(),
            inner_loss,
            grad_norm: None,
        };
        if !stats.meta_loss.is_finite() {
            return Err(CoreError::NonFinite {
                what: "meta-loss".into(),
                value: stats.meta_loss,
            });
        }
        let grads = meta.backward();
        let mut all: Vec<Tensor<B, 2>> = tracked
            .iter()
            .map(|t| {
                t.grad(&grads)
                    .unwrap_or_else(|| Tensor::zeros(t.dims(), &self.device))
            })
            .collect();
        if self.config.freeze_loss {
            for g in &mut all[self.theta_specs.len()..self.theta_specs.len() + self.psi_specs.len()]
            {
                *g = g.zeros_like();
            }
        }
        let (theta, psi, alpha) = self.split(all);
        Ok(MetaGradients {
            stats,
            theta: theta.into_tensors(),
            psi: psi.into_tensors(),
            inner_lr: alpha,
        })
    }

    /// Applies one Adam step with the given gradients; non-finite gradients are refused
    /// and leave the parameters untouched.
    pub fn apply(&mut self, grads: MetaGradients<B>) -> daml_core::Result<()> {
        let mut all = grads.theta;
        let psi_start = all.len();
        all.extend(grads.psi);
        all.extend(grads.inner_lr);
        let total: f64 = all
            .iter()
            .map(|g| g.clone().powi_scalar(2).sum().into_scalar().elem::<f64>())
            .sum();
        if !total.is_finite() {
            return Err(CoreError::NonFinite {
                what: "meta-gradient norm".into(),
                value: total,
            });
        }
        let frozen: Vec<Tensor<B, 2>> = if self.config.freeze_loss {
            self.params[psi_start..psi_start + self.psi_specs.len()].to_vec()
        } else {
            Vec::new()
        };
        self.adam.step(&mut self.params, all);
        for (i, p) in frozen.into_iter().enumerate() {
            self.params[psi_start + i] = p;
        }
        if self.config.learn_inner_lr {
            // alpha stays positive.
            let last = self.params.len() - 1;
            self.params[last] = self.params[last].clone().clamp_min(1e-6);
        }
        self.step += 1;
        Ok(())
    }

    /// The learner's current parameters and optimiser state.
    pub fn state(&self) -> DamlState {
        let (theta, psi, alpha) = self.split(self.params.clone());
        DamlState {
            config: self.config.clone(),
            theta: theta.to_values(),
            psi: psi.to_values(),
            inner_lr: alpha.map_or(self.config.inner_lr, |a| a.into_scalar().elem::<f32>()),
            adam: self.adam.state(),
            step: self.step,
        }
    }

    /// Replaces parameters and optimiser state with a checkpointed state.
    pub fn load_state(&mut self, state: &DamlState) -> Result<(), LearnerError> {
        state
            .theta
            .check_specs(&self.theta_specs, "checkpoint theta")?;
        state.psi.check_specs(&self.psi_specs, "checkpoint psi")?;
        state.theta.validate()?;
        state.psi.validate()?;
        let mut params = state.theta.to_param_set::<B>(&self.device).into_tensors();
        params.extend(state.psi.to_param_set::<B>(&self.device).into_tensors());
        if self.config.learn_inner_lr {
            params.push(Tensor::from_data(
                TensorData::new(vec![state.inner_lr], [1, 1]),
                &self.device,
            ));
        }
        self.adam =
            Adam::from_state(self.config.adam.clone(), &state.adam, &params).ok_or_else(|| {
                LearnerError::Config(
                    "checkpoint optimiser state does not fit the parameters".into(),
                )
            })?;
        self.params = params;
        self.step = state.step;
        Ok(())
    }

    /// The policy parameters adapted to a batch of inner demos (one row per task), on `B`.
    pub fn adapt_batch(&self, batch: &MetaBatch) -> daml_core::Result<ParamSet<B>> {
        let (obs, targets) = self.inner_data::<B>(batch)?;
        let (phi, _) = self.adapt_untracked(&obs, targets.as_ref())?;
        Ok(phi)
    }

    /// The meta-objective of a batch evaluated with given policy parameters (rows 1 or N),
    /// e.g. the unadapted theta as a baseline.
    pub fn outer_objective(
        &self,
        phi: &ParamSet<B>,
        batch: &MetaBatch,
    ) -> daml_core::Result<MetaStepStats> {
        self.check_batch(batch)?;
        let obs = batch.robot_observations::<B>(&self.device);
        let targets = batch.robot_targets::<B>(&self.device);
        let (meta, bc, aux) = self.outer_loss(phi, &obs, &targets, false);
        Ok(MetaStepStats {
            meta_loss: meta.into_scalar().elem::<f64>(),
            bc_loss: bc.into_scalar().elem::<f64>(),
            aux_loss: aux.into_scalar().elem::<f64>(),
            inner_loss: f64::NAN,
            grad_norm: None,
        })
    }

    /// The unadapted initialisation theta (shared rows).
    pub fn theta(&self) -> ParamSet<B> {
        self.split(self.params.clone()).0
    }

    /// The policy with theta and no inner step: what [`MetaLearner::adapt`] returns, without
    /// the adaptation (a control: how much does the demo help?).
    pub fn unadapted(&self) -> AdaptedDaml<B, P> {
        self.with_params(self.theta())
    }

    /// The policy with parameters `phi` (one row), acting like an adapted one.
    fn with_params(&self, phi: ParamSet<B>) -> AdaptedDaml<B, P> {
        let p = &self.config.policy;
        let samples = match p.action_head {
            ActionHeadConfig::Mixture { test_samples, .. } => test_samples,
            ActionHeadConfig::Regression { .. } => 1,
        };
        AdaptedDaml {
            policy: self.policy.clone(),
            phi,
            config: p.clone(),
            samples,
            seed: self.config.seed,
            calls: 0,
            device: self.device.clone(),
        }
    }

    /// The inner loop on `Autodiff<B>` from the current parameters, untracked beyond it
    /// (adaptation at test time, validation).
    fn adapt_untracked(
        &self,
        obs: &Observations<B>,
        targets: Option<&Targets<B>>,
    ) -> daml_core::Result<(ParamSet<B>, f64)> {
        let (theta, psi, alpha) = self.split(self.params.clone());
        inner_adapt::<Inner<B>, P>(
            &self.policy,
            &*self.loss,
            &theta,
            &psi,
            &self.step_size(alpha),
            obs,
            targets,
            self.config.inner_steps,
            self.config.inner_grad_clip,
            self.config.aux_first_frame_only,
        )
    }
}

impl<B: Backend, P: NestedPolicy<B> + 'static> MetaLearner for Daml<B, P> {
    fn name(&self) -> &str {
        "daml"
    }

    /// Computes the exact meta-gradients, refuses a step whose losses or gradient norm are
    /// not finite (nothing is applied), then takes the Adam step.
    fn meta_train_step(&mut self, batch: &MetaBatch) -> daml_core::Result<MetaStepStats> {
        let grads = self.meta_gradients(batch)?;
        let grad_norm = grads
            .theta
            .iter()
            .chain(&grads.psi)
            .chain(&grads.inner_lr)
            .map(|g| g.clone().powf_scalar(2.0).sum().into_scalar().elem::<f64>())
            .sum::<f64>()
            .sqrt();
        let mut stats = grads.stats.clone();
        for (what, value) in [
            ("meta-loss", stats.meta_loss),
            ("behaviour-cloning loss", stats.bc_loss),
            ("adaptation loss", stats.inner_loss),
            ("auxiliary loss", stats.aux_loss),
            ("meta-gradient norm", grad_norm),
        ] {
            if !value.is_finite() {
                return Err(CoreError::NonFinite {
                    what: what.into(),
                    value,
                });
            }
        }
        stats.grad_norm = Some(grad_norm);
        self.apply(grads)?;
        Ok(stats)
    }

    fn evaluate(&self, batch: &MetaBatch) -> daml_core::Result<MetaStepStats> {
        self.check_batch(batch)?;
        let (obs, targets) = self.inner_data::<B>(batch)?;
        let (phi, inner_loss) = self.adapt_untracked(&obs, targets.as_ref())?;
        let mut stats = self.outer_objective(&phi, batch)?;
        stats.inner_loss = inner_loss;
        Ok(stats)
    }

    fn adapt(&self, demo: &HumanDemo) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        Ok(Box::new(self.adapt_to(demo)?))
    }

    /// With an adaptation loss that needs actions (`bc`: MIL), behavioural cloning on the
    /// demo's actions ([`Daml::adapt_to_robot_demo`]); otherwise its frames as a video.
    fn adapt_on_robot_demo(&self, demo: &RobotDemo) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        Ok(Box::new(self.adapt_to_robot_demo(demo)?))
    }

    fn unadapted(&self) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        Ok(Box::new(self.with_params(self.theta())))
    }

    fn shapes(&self) -> DataShapes {
        crate::policy_shapes(&self.config.policy)
    }

    fn options_json(&self) -> daml_core::Result<serde_json::Value> {
        state_to_json(&self.config)
    }

    fn state_json(&self) -> daml_core::Result<serde_json::Value> {
        state_to_json(&self.state())
    }

    fn load_state_json(&mut self, state: &serde_json::Value) -> daml_core::Result<()> {
        let state: DamlState = state_from_json(state, "checkpoint DAML state")?;
        if !state.config.same_learner(&self.config) {
            return Err(CoreError::config(
                "checkpoint DAML state",
                "it was saved by a DAML learner with other options than this run's `daml` table",
            ));
        }
        Ok(self.load_state(&state)?)
    }

    /// theta (and psi with [`WarmStartParts::PolicyAndLoss`]) from the source state; alpha,
    /// Adam and the step count stay as built. The source must have this run's policy options
    /// (the same network, read the same way), and its loss options when psi is taken.
    fn warm_start_json(
        &mut self,
        state: &serde_json::Value,
        take: WarmStartParts,
    ) -> daml_core::Result<()> {
        let source: DamlState = state_from_json(state, "warm-start DAML state")?;
        if !source.config.policy.same_network(&self.config.policy) {
            return Err(CoreError::config(
                "warm-start DAML state",
                "it was saved by a DAML learner with other policy options than this run's \
                 `daml.policy` table",
            ));
        }
        let mut fresh = self.state();
        fresh.theta = source.theta;
        if take == WarmStartParts::PolicyAndLoss {
            if source.config.loss != self.config.loss {
                return Err(CoreError::config(
                    "warm-start DAML state",
                    "it was saved by a DAML learner with other adaptation-loss options than this \
                     run's `daml.loss` table",
                ));
            }
            fresh.psi = source.psi;
        }
        Ok(self.load_state(&fresh)?)
    }

    /// theta under the policy's parameter names (`conv.0.weight`, `fc.0.weight`, ...) and
    /// psi prefixed `loss.`.
    fn named_params(&self) -> daml_core::Result<ParamValues> {
        let s = self.state();
        let mut specs: Vec<ParamSpec> = s.theta.specs;
        specs.extend(s.psi.specs.iter().map(|p| ParamSpec {
            name: format!("loss.{}", p.name),
            ..p.clone()
        }));
        let mut values = s.theta.values;
        values.extend(s.psi.values);
        Ok(ParamValues { specs, values })
    }
}

impl<B: Backend, P: NestedPolicy<B>> Daml<B, P> {
    /// Algorithm 2 on a human demo: the policy adapted to it, as its concrete type
    /// ([`MetaLearner::adapt`] boxes it).
    pub fn adapt_to(&self, demo: &HumanDemo) -> daml_core::Result<AdaptedDaml<B, P>> {
        if AdaptationLoss::<B>::needs_actions(&*self.loss) {
            return Err(CoreError::Unsupported(format!(
                "adaptation loss '{}' needs a demo with actions, not a human video",
                AdaptationLoss::<B>::name(&*self.loss)
            )));
        }
        demo.validate()?;
        self.check_frames(&demo.frames, demo.depth.is_some(), "human demo")?;
        let p = &self.config.policy;
        let t = demo.frames.t;
        let to5 = |f: &daml_core::Frames| {
            Tensor::<B, 5>::from_data(
                TensorData::new(f.data.clone(), [1, t, f.channels, f.height, f.width]),
                &self.device,
            )
        };
        let obs = Observations {
            rgb: to5(&demo.frames),
            depth: demo.depth.as_ref().map(to5),
            state: Tensor::zeros([1, t, p.state_dim], &self.device),
        };
        let (phi, _) = self.adapt_untracked(&obs, None)?;
        Ok(self.with_params(phi))
    }

    /// Algorithm 2 on a robot demo with its actions, as its concrete type
    /// ([`MetaLearner::adapt_on_robot_demo`] boxes it). With an adaptation loss that needs
    /// actions (`bc`), the inner step sees the demo as meta-training's robot inner demos are
    /// seen (its states, or a zero state with `zero_inner_state`) and its actions as
    /// targets; with any other loss it is [`Daml::adapt_to`] on the demo's frames.
    pub fn adapt_to_robot_demo(&self, demo: &RobotDemo) -> daml_core::Result<AdaptedDaml<B, P>> {
        if !AdaptationLoss::<B>::needs_actions(&*self.loss) {
            return self.adapt_to(&demo.video());
        }
        demo.validate()?;
        self.check_frames(&demo.frames, demo.depth.is_some(), "robot demo")?;
        let p = &self.config.policy;
        if demo.states.dim != p.state_dim || demo.actions.dim != p.action_dim {
            return Err(CoreError::shape(
                "robot demo state and action dims",
                format!("{} and {}", p.state_dim, p.action_dim),
                format!("{} and {}", demo.states.dim, demo.actions.dim),
            ));
        }
        let mut obs = daml_core::robot_observations::<B>(&[demo], &self.device);
        if self.config.zero_inner_state {
            obs.state = obs.state.zeros_like();
        }
        let targets = self.inner_targets(daml_core::robot_targets::<B>(&[demo], &self.device));
        let (phi, _) = self.adapt_untracked(&obs, Some(&targets))?;
        Ok(self.with_params(phi))
    }

    /// Checks that a demo's frames (and depth) have the policy's image shape.
    fn check_frames(
        &self,
        frames: &daml_core::Frames,
        depth: bool,
        what: &str,
    ) -> daml_core::Result<()> {
        let p = &self.config.policy;
        if frames.height != p.image_height || frames.width != p.image_width || frames.channels != 3
        {
            return Err(CoreError::shape(
                format!("{what} frames"),
                format!("[T, 3, {}, {}]", p.image_height, p.image_width),
                format!("{:?}", frames.frame_shape()),
            ));
        }
        if p.depth != depth {
            return Err(CoreError::shape(
                format!("{what} depth"),
                if p.depth { "present" } else { "absent" },
                "the opposite",
            ));
        }
        Ok(())
    }
}

/// A policy adapted by DAML to one task: `phi` plus the architecture.
///
/// It is feedforward, so [`AdaptedPolicy::reset`] keeps the default no-op: the counter that
/// seeds test-time sampling of a mixture head runs on across trials, as it did when the
/// README's numbers were measured (resetting it would change them).
pub struct AdaptedDaml<B: Backend, P> {
    policy: P,
    phi: ParamSet<B>,
    config: PolicyConfig,
    samples: usize,
    seed: u64,
    calls: u64,
    device: B::Device,
}

impl<B: Backend, P: Policy<B>> AdaptedDaml<B, P> {
    /// The adapted parameters.
    pub fn params(&self) -> &ParamSet<B> {
        &self.phi
    }
}

impl<B: Backend, P: Policy<B>> AdaptedPolicy for AdaptedDaml<B, P> {
    fn act(
        &mut self,
        rgb: &[f32],
        depth: Option<&[f32]>,
        state: &[f32],
    ) -> daml_core::Result<Action> {
        let c = &self.config;
        let obs =
            crate::observation::one_step_observations::<B>(c, rgb, depth, state, &self.device)?;
        let out = self.policy.forward(&self.phi, &obs);
        self.calls += 1;
        let command =
            self.policy
                .select_actions(&out, self.samples, self.seed.wrapping_add(self.calls))?;
        let gripper_close = out
            .gripper_logit
            .as_ref()
            .map(|l| activation::sigmoid(l.clone()).into_scalar().elem::<f32>() > 0.5);
        let poses = out
            .poses
            .iter()
            .map(|p| {
                p.clone()
                    .into_data()
                    .convert::<f32>()
                    .to_vec::<f32>()
                    .map_err(|e| CoreError::Unsupported(format!("{e:?}")))
            })
            .collect::<Result<_, _>>()?;
        Ok(Action {
            command,
            gripper_close,
            poses,
        })
    }
}
