//! What the baseline learners share beyond their layers: behavioural cloning of the robot
//! demo given the human video with burn's Adam, the checkpoint state, parameter export,
//! refused non-finite steps, and the adapted policy that acts in closed loop.
//!
//! A baseline is a burn module implementing [`BaselineNet`]: it turns a demo into a context
//! ([`BaselineNet::context`]) and a robot observation plus that context into a
//! [`PolicyOutput`] ([`BaselineNet::forward`]). [`Baseline`] trains it end to end (no inner
//! step, no second-order gradients): the meta-objective of a task is DAML's outer loss,
//! behavioural cloning of the robot demo plus `aux_weight` times the auxiliary pose loss,
//! with the context taken from the task's human video (state zero, as in DAML's inner step).

use burn::module::{AutodiffModule, Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::adaptor::OptimizerAdaptor;
use burn::optim::record::AdaptorRecord;
use burn::optim::{
    Adam, AdamConfig as BurnAdamConfig, AdamState, AdaptiveMomentumState, GradientsParams,
    Optimizer,
};
use burn::tensor::backend::Backend;
use burn::tensor::{activation, ElementConversion, Tensor, TensorData};
use burn_autodiff::Autodiff;
use daml_core::{
    state_from_json, state_to_json, Action, AdaptedPolicy, CoreError, DataShapes, HumanDemo, Init,
    MetaBatch, MetaLearner, MetaStepStats, Observations, ParamSpec, ParamValues, Policy,
    PolicyOutput,
};
use daml_nn::{ActionHeadConfig, ConvPolicy, FirstConvInit, PatchBackend, PolicyConfig};
use serde::{Deserialize, Serialize};

use crate::{LearnerError, LrSchedule};

/// Adam as the paper trains its baselines: "the Adam optimizer with default
/// hyperparameters" (Kingma and Ba's: learning rate 1e-3, betas 0.9 and 0.999, epsilon
/// 1e-8; burn's own default epsilon is 1e-5), no schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineAdamConfig {
    /// Learning rate (default 1e-3).
    pub lr: f64,
    /// First-moment decay (default 0.9).
    pub beta_1: f32,
    /// Second-moment decay (default 0.999).
    pub beta_2: f32,
    /// Added to the root of the second moment (default 1e-8).
    pub epsilon: f32,
    /// Later learning rates (see [`LrSchedule`]; default none: `lr` throughout).
    #[serde(skip_serializing_if = "LrSchedule::is_empty")]
    pub schedule: LrSchedule,
}

impl Default for BaselineAdamConfig {
    fn default() -> Self {
        BaselineAdamConfig {
            lr: 1e-3,
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
            schedule: LrSchedule::default(),
        }
    }
}

impl BaselineAdamConfig {
    /// Checks the values; the error names the field.
    pub fn validate(&self, learner: &str) -> Result<(), LearnerError> {
        let bad = |what: &str, v: f64| {
            Err(LearnerError::Config(format!(
                "options of learner '{learner}': adam.{what} out of range, got {v}"
            )))
        };
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", self.lr);
        }
        for (what, v) in [("beta_1", self.beta_1), ("beta_2", self.beta_2)] {
            if !(0.0..1.0).contains(&v) {
                return bad(what, v as f64);
            }
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad("epsilon", self.epsilon as f64);
        }
        self.schedule
            .validate("adam.schedule")
            .map_err(|e| LearnerError::Config(format!("options of learner '{learner}': {e}")))
    }

    fn burn(&self) -> BurnAdamConfig {
        BurnAdamConfig::new()
            .with_beta_1(self.beta_1)
            .with_beta_2(self.beta_2)
            .with_epsilon(self.epsilon)
    }
}

/// A baseline network: a burn module that reads a demo into a context and acts from a robot
/// observation and that context. Implement it generically over the backend: the learner
/// trains it on `Autodiff<B>` and acts with its inner module on `B`.
pub trait BaselineNet<B: PatchBackend>: Module<B> {
    /// What the network keeps of a demo, one row per demo.
    type Context: Clone;

    /// The context of `n` demos, `[N, T, ...]` observations with the state zeroed, or with
    /// `demo = None` the context of no demo (the `unadapted` control; each network says
    /// what that is).
    fn context(
        &self,
        policy: &PolicyConfig,
        demo: Option<&Observations<B>>,
        n: usize,
        device: &B::Device,
    ) -> Self::Context;

    /// The policy output for robot observations `[N, T, ...]` of the demos whose context is
    /// `context` (each step on its own: the output at a step depends on the demo and that
    /// step's observation only).
    fn forward(
        &self,
        policy: &PolicyConfig,
        context: &Self::Context,
        obs: &Observations<B>,
    ) -> PolicyOutput<B>;
}

/// The options every baseline learner has, borrowed from its own options struct.
#[derive(Debug, Clone)]
pub struct BaselineCommon {
    /// Registry name (`contextual`, `da-lstm`).
    pub name: &'static str,
    /// The shared conv stack, heads and data sizes (DAML's policy config).
    pub policy: PolicyConfig,
    /// Weight of the auxiliary pose loss in the objective.
    pub aux_weight: f32,
    /// The optimiser.
    pub adam: BaselineAdamConfig,
    /// Seed of the initialisation and of test-time sampling.
    pub seed: u64,
    /// The learner's resolved options (checked against a checkpoint's).
    pub options: serde_json::Value,
}

/// Adam moments of one parameter (absent before its first update).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamMoments {
    /// Updates aggregated.
    pub time: usize,
    /// First moment, flat.
    pub moment_1: Vec<f32>,
    /// Second moment, flat.
    pub moment_2: Vec<f32>,
}

/// The checkpoint state of a baseline learner: parameters under their module paths, Adam's
/// moments in the same order, the step count, and the options it was built with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineState {
    /// Registry name of the learner.
    pub learner: String,
    /// Its resolved options.
    pub options: serde_json::Value,
    /// Updates taken.
    pub step: u64,
    /// Parameters, named by module path (`encoder.conv.0.weight`, ...).
    pub params: ParamValues,
    /// Adam moments, one entry per parameter.
    pub adam: Vec<Option<AdamMoments>>,
}

/// A baseline learner over base backend `B`, training the network `M` on `Autodiff<B>`.
pub struct Baseline<B: PatchBackend, M>
where
    M: AutodiffModule<Autodiff<B>> + BaselineNet<Autodiff<B>>,
    M::InnerModule: BaselineNet<B>,
{
    common: BaselineCommon,
    /// Losses and test-time action choice of DAML's policy with the same config.
    helper: ConvPolicy,
    net: M,
    optim: OptimizerAdaptor<Adam, M, Autodiff<B>>,
    step: u64,
    device: B::Device,
}

fn host<B: Backend, const D: usize>(t: Tensor<B, D>) -> daml_core::Result<Vec<f32>> {
    t.into_data()
        .convert::<f32>()
        .to_vec::<f32>()
        .map_err(|e| CoreError::Unsupported(format!("{e:?}")))
}

/// Burn's Adam state of one parameter.
type AdamRecord<B> = AdaptorRecord<Adam, Autodiff<B>>;

/// Collects parameters (and their Adam moments) under their module paths.
struct Export<'a, B: PatchBackend> {
    path: Vec<String>,
    moments: &'a dyn Fn(&ParamId) -> Option<AdamRecord<B>>,
    specs: Vec<ParamSpec>,
    values: Vec<Vec<f32>>,
    adam: Vec<Option<AdamMoments>>,
    error: Option<CoreError>,
}

impl<B: PatchBackend> ModuleVisitor<Autodiff<B>> for Export<'_, B> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<Autodiff<B>, D>>) {
        let t = param.val();
        let shape = t.dims().to_vec();
        let name = self.path.join(".");
        let moments = (self.moments)(&param.id).map(|r| {
            let s: AdamState<B, D> = r.into_state::<D>();
            (s.momentum.time, s.momentum.moment_1, s.momentum.moment_2)
        });
        let result = (|| -> daml_core::Result<_> {
            let values = host(t)?;
            let adam = match moments {
                Some((time, m1, m2)) => Some(AdamMoments {
                    time,
                    moment_1: host(m1)?,
                    moment_2: host(m2)?,
                }),
                None => None,
            };
            Ok((values, adam))
        })();
        match result {
            Ok((values, adam)) => {
                self.specs
                    .push(ParamSpec::new(name, &shape, false, Init::Zeros));
                self.values.push(values);
                self.adam.push(adam);
            }
            Err(e) => self.error = Some(e),
        }
    }
}

/// Replaces parameters by values given in visiting order (shapes checked beforehand), and
/// collects the Adam records of the moments given.
struct Import<'a, B: PatchBackend> {
    values: &'a [Vec<f32>],
    adam: &'a [Option<AdamMoments>],
    index: usize,
    records: Vec<(ParamId, AdamRecord<B>)>,
    device: B::Device,
}

impl<B: PatchBackend> ModuleMapper<Autodiff<B>> for Import<'_, B> {
    fn map_float<const D: usize>(
        &mut self,
        param: Param<Tensor<Autodiff<B>, D>>,
    ) -> Param<Tensor<Autodiff<B>, D>> {
        let (id, tensor, mapper) = param.consume();
        let i = self.index;
        self.index += 1;
        let shape: [usize; D] = tensor.dims();
        let Some(values) = self.values.get(i) else {
            return Param::from_mapped_value(id, tensor, mapper);
        };
        let data = |v: &[f32]| TensorData::new(v.to_vec(), shape);
        let value = Tensor::<Autodiff<B>, D>::from_data(data(values), &self.device).require_grad();
        if let Some(Some(m)) = self.adam.get(i) {
            let state = AdamState::new(AdaptiveMomentumState::new(
                m.time,
                Tensor::<B, D>::from_data(data(&m.moment_1), &self.device),
                Tensor::<B, D>::from_data(data(&m.moment_2), &self.device),
            ));
            self.records.push((id, AdaptorRecord::from_state(state)));
        }
        Param::from_mapped_value(id, value, mapper)
    }
}

/// The squared norm of a step's gradients.
struct GradNorm<'a, B: PatchBackend> {
    grads: &'a GradientsParams,
    total: f64,
    _b: std::marker::PhantomData<B>,
}

impl<B: PatchBackend> ModuleVisitor<Autodiff<B>> for GradNorm<'_, B> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<Autodiff<B>, D>>) {
        if let Some(g) = self.grads.get::<B, D>(param.id) {
            self.total += g.powi_scalar(2).sum().into_scalar().elem::<f64>();
        }
    }
}

/// The initial value of a parameter by its path and shape: He-normal weights before a ReLU
/// (`std = sqrt(2 / fan_in)`, as DAML's conv and fully connected layers), LeCun-normal
/// (`sqrt(1 / fan_in)`) for the LSTM's gates and the output heads, zero biases, unit layer-norm
/// scales, the soft-argmax's temperature at `soft_argmax_scale`.
fn init_of(name: &str, shape: &[usize], policy: &PolicyConfig) -> Init {
    let last = name.rsplit('.').next().unwrap_or(name);
    match last {
        "gamma" => Init::Ones,
        "bias" | "beta" | "null_logit" => Init::Zeros,
        "log_scale" => Init::Constant {
            value: policy.soft_argmax_scale.unwrap_or(1.0).ln(),
        },
        _ => {
            let fan_in = match shape {
                [_, i, k1, k2] => i * k1 * k2,
                [i, _] => *i,
                _ => shape.iter().product(),
            }
            .max(1) as f32;
            let gain = if name.starts_with("heads.") || name.starts_with("lstm.") {
                1.0
            } else {
                2.0
            };
            Init::Normal {
                std: (gain / fan_in).sqrt(),
            }
        }
    }
}

impl<B: PatchBackend, M> Baseline<B, M>
where
    M: AutodiffModule<Autodiff<B>> + BaselineNet<Autodiff<B>> + 'static,
    M::InnerModule: BaselineNet<B> + 'static,
{
    /// Wraps a freshly built network: its parameters are set from `common.seed` (see
    /// [`init_of`]; the first conv layer from `first_conv_init` / `first_conv_weights` as
    /// DAML's), and a fresh Adam.
    pub fn new(common: BaselineCommon, net: M, device: &B::Device) -> Result<Self, LearnerError> {
        common.policy.validate()?;
        common.adam.validate(common.name)?;
        if !(common.aux_weight.is_finite() && common.aux_weight >= 0.0) {
            return Err(LearnerError::Config(format!(
                "options of learner '{}': aux_weight must be non-negative, got {}",
                common.name, common.aux_weight
            )));
        }
        let helper = ConvPolicy::new(common.policy.clone())?;
        let mut learner = Baseline {
            optim: common.adam.burn().init(),
            common,
            helper,
            net,
            step: 0,
            device: device.clone(),
        };
        let current = learner.export()?;
        let specs: Vec<ParamSpec> = current
            .params
            .specs
            .iter()
            .map(|s| ParamSpec {
                init: init_of(&s.name, &s.shape, &learner.common.policy),
                ..s.clone()
            })
            .collect();
        let mut values = ParamValues::init(&specs, learner.common.seed);
        let p = &learner.common.policy;
        if p.first_conv_init != FirstConvInit::Random || p.first_conv_weights.is_some() {
            let daml = learner.helper.init_values(learner.common.seed)?;
            for (from, to) in [
                ("conv.0.weight", "encoder.conv.0.weight"),
                ("conv.0.bias", "encoder.conv.0.bias"),
            ] {
                let src = daml.specs.iter().position(|s| s.name == from);
                let dst = values.specs.iter().position(|s| s.name == to);
                if let (Some(i), Some(j)) = (src, dst) {
                    values.values[j] = daml.values[i].clone();
                }
            }
        }
        learner.import(&values.values, &vec![None; values.values.len()]);
        Ok(learner)
    }

    /// The resolved options, the policy config and the data sizes.
    pub fn common(&self) -> &BaselineCommon {
        &self.common
    }

    /// Updates taken.
    pub fn steps_taken(&self) -> u64 {
        self.step
    }

    fn export(&self) -> daml_core::Result<BaselineState> {
        let records = self.optim.to_record();
        let lookup = |id: &ParamId| records.get(id).cloned();
        let mut v = Export::<B> {
            path: Vec::new(),
            moments: &lookup,
            specs: Vec::new(),
            values: Vec::new(),
            adam: Vec::new(),
            error: None,
        };
        self.net.visit(&mut v);
        if let Some(e) = v.error {
            return Err(e);
        }
        Ok(BaselineState {
            learner: self.common.name.to_string(),
            options: self.common.options.clone(),
            step: self.step,
            params: ParamValues {
                specs: v.specs,
                values: v.values,
            },
            adam: v.adam,
        })
    }

    /// Sets every parameter (values in visiting order, shapes already checked) and Adam's
    /// moments.
    fn import(&mut self, values: &[Vec<f32>], adam: &[Option<AdamMoments>]) {
        let mut mapper = Import::<B> {
            values,
            adam,
            index: 0,
            records: Vec::new(),
            device: self.device.clone(),
        };
        self.net = self.net.clone().map(&mut mapper);
        let mut records = self.optim.to_record();
        records.clear();
        for (id, r) in mapper.records {
            records.insert(id, r);
        }
        let optim: OptimizerAdaptor<Adam, M, Autodiff<B>> = self.common.adam.burn().init();
        self.optim = optim.load_record(records);
    }

    fn check_batch(&self, batch: &MetaBatch) -> daml_core::Result<()> {
        batch.validate()?;
        let p = &self.common.policy;
        let first = &batch.tasks[0];
        let expect = [
            (
                "robot frame height",
                p.image_height,
                first.robot.frames.height,
            ),
            ("robot frame width", p.image_width, first.robot.frames.width),
            ("robot frame channels", 3, first.robot.frames.channels),
            (
                "human frame height",
                p.image_height,
                first.human.frames.height,
            ),
            ("human frame width", p.image_width, first.human.frames.width),
            ("human frame channels", 3, first.human.frames.channels),
            ("robot state dim", p.state_dim, first.robot.states.dim),
            ("robot action dim", p.action_dim, first.robot.actions.dim),
        ];
        for (what, want, got) in expect {
            if want != got {
                return Err(CoreError::shape(format!("meta-batch {what}"), want, got));
            }
        }
        if first.human.frames.t == 0 || first.robot.frames.t == 0 {
            return Err(CoreError::shape(
                "meta-batch demos",
                "at least one frame",
                "none",
            ));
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
        for kind in &p.aux_poses {
            let len = match kind {
                daml_core::AuxPose::Final => Some(first.robot.final_pose.len()),
                daml_core::AuxPose::Contact => first.robot.contact_pose.as_ref().map(Vec::len),
            };
            if len != Some(p.pose_dim) {
                return Err(CoreError::shape(
                    format!("meta-batch {kind:?} pose"),
                    p.pose_dim,
                    len.map_or("none".to_string(), |l| l.to_string()),
                ));
            }
        }
        Ok(())
    }

    fn check_demo(&self, demo: &HumanDemo) -> daml_core::Result<()> {
        demo.validate()?;
        let p = &self.common.policy;
        if demo.frames.t == 0
            || demo.frames.height != p.image_height
            || demo.frames.width != p.image_width
            || demo.frames.channels != 3
        {
            return Err(CoreError::shape(
                "human demo frames",
                format!("[T >= 1, 3, {}, {}]", p.image_height, p.image_width),
                format!("[{}, {:?}]", demo.frames.t, demo.frames.frame_shape()),
            ));
        }
        if p.depth != demo.depth.is_some() {
            return Err(CoreError::shape(
                "human demo depth",
                if p.depth { "present" } else { "absent" },
                "the opposite",
            ));
        }
        Ok(())
    }

    fn policy_for(&self, context: Option<&HumanDemo>) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        let net = self.net.valid();
        let p = &self.common.policy;
        let obs = context.map(|demo| {
            let t = demo.frames.t;
            let to5 = |f: &daml_core::Frames| {
                Tensor::<B, 5>::from_data(
                    TensorData::new(f.data.clone(), [1, t, f.channels, f.height, f.width]),
                    &self.device,
                )
            };
            Observations {
                rgb: to5(&demo.frames),
                depth: demo.depth.as_ref().map(to5),
                state: Tensor::zeros([1, t, p.state_dim], &self.device),
            }
        });
        let context = net.context(p, obs.as_ref(), 1, &self.device);
        let samples = match p.action_head {
            ActionHeadConfig::Mixture { test_samples, .. } => test_samples,
            ActionHeadConfig::Regression { .. } => 1,
        };
        Ok(Box::new(AdaptedBaseline::<B, M::InnerModule> {
            net,
            context,
            policy: p.clone(),
            helper: self.helper.clone(),
            samples,
            seed: self.common.seed,
            calls: 0,
            device: self.device.clone(),
        }))
    }
}

/// The objective of a batch for a network on any backend: `(meta, bc, aux)`.
fn objective<BB: PatchBackend, N: BaselineNet<BB>>(
    net: &N,
    helper: &ConvPolicy,
    policy: &PolicyConfig,
    aux_weight: f32,
    batch: &MetaBatch,
    device: &BB::Device,
) -> (Tensor<BB, 1>, f64, f64) {
    let human = batch.human_observations::<BB>(policy.state_dim, device);
    let robot = batch.robot_observations::<BB>(device);
    let targets = batch.robot_targets::<BB>(device);
    let context = net.context(policy, Some(&human), batch.len(), device);
    let out = net.forward(policy, &context, &robot);
    let bc = Policy::<BB>::behaviour_cloning_loss(helper, &out, &targets).mean();
    let aux = Policy::<BB>::auxiliary_loss(helper, &out, &targets).mean();
    let stats = (
        bc.clone().into_scalar().elem::<f64>(),
        aux.clone().into_scalar().elem::<f64>(),
    );
    (bc + aux.mul_scalar(aux_weight), stats.0, stats.1)
}

fn stats(meta: f64, bc: f64, aux: f64, grad_norm: Option<f64>) -> MetaStepStats {
    MetaStepStats {
        meta_loss: meta,
        bc_loss: bc,
        aux_loss: aux,
        // No adaptation loss: the demo enters through the network's input.
        inner_loss: 0.0,
        grad_norm,
    }
}

impl<B: PatchBackend, M> MetaLearner for Baseline<B, M>
where
    M: AutodiffModule<Autodiff<B>> + BaselineNet<Autodiff<B>> + 'static,
    M::InnerModule: BaselineNet<B> + 'static,
{
    fn name(&self) -> &str {
        self.common.name
    }

    /// One Adam step on the batch's objective; a step whose losses or gradient norm are not
    /// finite is refused before anything is applied.
    fn meta_train_step(&mut self, batch: &MetaBatch) -> daml_core::Result<MetaStepStats> {
        self.check_batch(batch)?;
        let c = &self.common;
        let (meta, bc, aux) = objective(
            &self.net,
            &self.helper,
            &c.policy,
            c.aux_weight,
            batch,
            &self.device,
        );
        let meta_value = meta.clone().into_scalar().elem::<f64>();
        let grads = GradientsParams::from_grads(meta.backward(), &self.net);
        let mut norm = GradNorm::<B> {
            grads: &grads,
            total: 0.0,
            _b: std::marker::PhantomData,
        };
        self.net.visit(&mut norm);
        let grad_norm = norm.total.sqrt();
        for (what, value) in [
            ("meta-loss", meta_value),
            ("behaviour-cloning loss", bc),
            ("auxiliary loss", aux),
            ("gradient norm", grad_norm),
        ] {
            if !value.is_finite() {
                return Err(CoreError::NonFinite {
                    what: format!("{} {what}", c.name),
                    value,
                });
            }
        }
        let lr = c.adam.schedule.lr_at(c.adam.lr, self.step);
        self.net = self.optim.step(lr, self.net.clone(), grads);
        self.step += 1;
        Ok(stats(meta_value, bc, aux, Some(grad_norm)))
    }

    fn evaluate(&self, batch: &MetaBatch) -> daml_core::Result<MetaStepStats> {
        self.check_batch(batch)?;
        let c = &self.common;
        let (meta, bc, aux) = objective(
            &self.net.valid(),
            &self.helper,
            &c.policy,
            c.aux_weight,
            batch,
            &self.device,
        );
        Ok(stats(meta.into_scalar().elem::<f64>(), bc, aux, None))
    }

    fn adapt(&self, demo: &HumanDemo) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        self.check_demo(demo)?;
        self.policy_for(Some(demo))
    }

    fn unadapted(&self) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        self.policy_for(None)
    }

    fn shapes(&self) -> DataShapes {
        crate::policy_shapes(&self.common.policy)
    }

    fn options_json(&self) -> daml_core::Result<serde_json::Value> {
        Ok(self.common.options.clone())
    }

    fn state_json(&self) -> daml_core::Result<serde_json::Value> {
        state_to_json(&self.export()?)
    }

    fn load_state_json(&mut self, state: &serde_json::Value) -> daml_core::Result<()> {
        let what = format!("checkpoint {} state", self.common.name);
        let state: BaselineState = state_from_json(state, &what)?;
        if state.learner != self.common.name {
            return Err(CoreError::config(
                &what,
                format!("it was saved by learner '{}'", state.learner),
            ));
        }
        if state.options != self.common.options {
            return Err(CoreError::config(
                &what,
                format!(
                    "it was saved by a {} learner with other options than this run's",
                    self.common.name
                ),
            ));
        }
        let current = self.export()?;
        state.params.check_specs(&current.params.specs, &what)?;
        state.params.validate()?;
        if state.adam.len() != state.params.values.len() {
            return Err(CoreError::shape(
                format!("{what} Adam moments"),
                state.params.values.len(),
                state.adam.len(),
            ));
        }
        for ((spec, m), name) in state
            .params
            .specs
            .iter()
            .zip(&state.adam)
            .zip(state.params.specs.iter().map(|s| &s.name))
        {
            if let Some(m) = m {
                if m.moment_1.len() != spec.numel() || m.moment_2.len() != spec.numel() {
                    return Err(CoreError::shape(
                        format!("{what} Adam moments of {name}"),
                        spec.numel(),
                        m.moment_1.len().max(m.moment_2.len()),
                    ));
                }
            }
        }
        self.import(&state.params.values, &state.adam);
        self.step = state.step;
        Ok(())
    }

    /// The parameters under their module paths (`encoder.conv.0.weight`,
    /// `heads.action.weight`, ...).
    fn named_params(&self) -> daml_core::Result<ParamValues> {
        Ok(self.export()?.params)
    }
}

/// A baseline conditioned on one demo (or on none): the network's inner module, the demo's
/// context, and DAML's test-time action choice.
///
/// The output at a step depends on the demo and that step's observation only, so nothing
/// recurrent is carried from step to step; [`AdaptedPolicy::reset`] restarts the counter
/// that seeds the mixture head's sampling, so every trial draws the same way.
pub struct AdaptedBaseline<B: PatchBackend, N: BaselineNet<B>> {
    net: N,
    context: N::Context,
    policy: PolicyConfig,
    helper: ConvPolicy,
    samples: usize,
    seed: u64,
    calls: u64,
    device: B::Device,
}

impl<B: PatchBackend, N: BaselineNet<B>> AdaptedPolicy for AdaptedBaseline<B, N> {
    fn act(
        &mut self,
        rgb: &[f32],
        depth: Option<&[f32]>,
        state: &[f32],
    ) -> daml_core::Result<Action> {
        let c = &self.policy;
        let obs =
            crate::observation::one_step_observations::<B>(c, rgb, depth, state, &self.device)?;
        let out = self.net.forward(c, &self.context, &obs);
        self.calls += 1;
        let command = Policy::<B>::select_actions(
            &self.helper,
            &out,
            self.samples,
            self.seed.wrapping_add(self.calls),
        )?;
        let gripper_close = out
            .gripper_logit
            .as_ref()
            .map(|l| activation::sigmoid(l.clone()).into_scalar().elem::<f32>() > 0.5);
        let poses = out
            .poses
            .iter()
            .map(|p| host(p.clone()))
            .collect::<Result<_, _>>()?;
        Ok(Action {
            command,
            gripper_close,
            poses,
        })
    }

    fn reset(&mut self) {
        self.calls = 0;
    }
}

/// The options struct of a baseline as JSON, with its data sizes fitted and the seed set.
pub(crate) fn resolved_options<T: Serialize>(
    options: &T,
) -> Result<serde_json::Value, LearnerError> {
    Ok(state_to_json(options)?)
}
