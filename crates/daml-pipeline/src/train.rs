//! Meta-training runs: [`train`] and its files (see the crate docs for the layout).
//!
//! * **Determinism**: batch `i` of a run is `sampler.sample(Train, i)`, a pure function of the
//!   seed and `i`, and the learner state (parameters, Adam moments, step) is checkpointed in
//!   full, so a run resumed from its checkpoint produces the same parameters as one that was
//!   never interrupted.
//! * **Model selection**: every `val_every` iterations the mean meta-loss over `val_batches`
//!   fixed validation batches (objects of the validation split, no augmentation) is measured;
//!   the lowest one is kept in `best.json` and exported, as in the paper's appendix
//!   (`select_by`: by default the identification probe decides; with closed-loop validation,
//!   [`RolloutValidation`], the success of rollouts on the validation objects can).
//! * **Non-finite losses**: a meta-gradient whose losses or gradient norm are NaN or infinite
//!   is never applied; the run stops with [`PipelineError::NonFinite`] and the files on disk
//!   are the last good checkpoint.
//! * **Warm start**: a new run can take the policy, or the policy and the learned loss, from
//!   another run's checkpoint ([`WarmStartConfig`]); everything else starts fresh.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use daml_core::{
    DataShapes, MetaBatch, MetaLearner, MetaStepStats, Registry, TaskDemos, WarmStartParts,
};
use daml_data::{
    Dataset, DatasetOptions, MetaBatchSampler, SamplerConfig, Split, StateNormalization,
};
use daml_learners::{DamlConfig, LearnerConstructor, LearnerSpec};
use daml_losses::LossConstructor;
use daml_nn::PatchBackend;
use daml_sim::{SceneKind, TaskSpec};
use serde::{Deserialize, Serialize};

use crate::eval::{ClosedLoop, Condition, Trials};
use crate::io::{progress_bar, read_json, write_json};
use crate::{PipelineError, Result};

/// Settings of a meta-training run. Every field has a default, so a config names only what it
/// changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Learner, by its name in the learner registry (default `daml`; see
    /// `daml_learners::builtin_learners`, or register your own).
    pub learner: String,
    /// DAML settings: policy, adaptation loss, inner steps and step size, optimiser. These
    /// are the options of the learner `daml` (the `[daml]` table of a config).
    pub daml: DamlConfig,
    /// Options of the other learners, by learner name (`[learner_options.NAME]`; default
    /// empty: a learner without an entry gets its defaults). Only the entry of `learner` is
    /// read; DAML's options are the `daml` table, never an entry here.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub learner_options: BTreeMap<String, serde_json::Value>,
    /// Meta-batch sampling (tasks per batch, frames per demo, augmentation, normalisation).
    pub sampler: SamplerConfig,
    /// Meta-training iterations (default 1000; the paper: 50k-75k).
    pub iterations: u64,
    /// Validate every this many iterations (default 100).
    pub val_every: u64,
    /// Validation batches per validation (default 4; fixed batches, so losses are comparable).
    pub val_batches: u64,
    /// Write a checkpoint every this many iterations (default 100; also at the end).
    pub checkpoint_every: u64,
    /// How the selected model is chosen (default `identification`; `loss`: the paper's;
    /// `rollouts`: closed-loop validation, which needs [`TrainConfig::rollouts`]).
    pub select_by: ModelSelection,
    /// Closed-loop validation: rollouts of the adapted policy on the validation objects
    /// (default off). Left out of the serialised config when off, so the cache keys of runs
    /// made before it existed stay valid.
    #[serde(skip_serializing_if = "RolloutValidation::is_default")]
    pub rollouts: RolloutValidation,
    /// Set the image size, depth, state, action and gripper dimensions of the policy from the
    /// dataset (default true).
    pub fit_policy_to_data: bool,
    /// Seed of the run (default 0): it replaces `daml.seed` and `sampler.seed`.
    pub seed: u64,
    /// How the dataset is read (cache in memory when it fits; hash verification).
    pub dataset: DatasetOptions,
    /// Warm start (default none: a fresh initialisation; see [`WarmStartConfig`]). Left out
    /// of the serialised config when unset, so the cache keys of runs made before it existed
    /// stay valid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<WarmStartConfig>,
}

/// A run that starts from parameters of an earlier run (`warm_start = { from = "...",
/// take = "policy" }`, or only the path: `warm_start = "..."` takes the policy), as
/// `MetaLearner::warm_start_json` describes: the parts `take` names come from the
/// checkpoint; everything else (the inner step size, the optimiser, the iteration count, and
/// the adaptation loss unless taken) starts fresh. Only a new run reads it (a resumed run
/// continues from its own checkpoint), and the run's `config.json` records the file's
/// SHA-256. A cache key holds the path, not the file's content.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WarmStartConfig {
    /// A checkpoint of an earlier run of the same learner with the same policy (its
    /// `best.json` or `checkpoint.json`; a relative path is read from the working directory).
    pub from: PathBuf,
    /// What it takes (default `policy`; `policy_and_loss` also takes the learned adaptation
    /// loss, which then must have the same options).
    pub take: WarmStartParts,
}

/// The table form of [`WarmStartConfig`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WarmStartTable {
    from: PathBuf,
    #[serde(default)]
    take: WarmStartParts,
}

impl<'de> Deserialize<'de> for WarmStartConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = WarmStartConfig;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a checkpoint path or a table { from = PATH, take = PARTS }")
            }
            fn visit_str<E: serde::de::Error>(
                self,
                path: &str,
            ) -> std::result::Result<Self::Value, E> {
                Ok(WarmStartConfig {
                    from: path.into(),
                    take: WarmStartParts::Policy,
                })
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> std::result::Result<Self::Value, A::Error> {
                let t =
                    WarmStartTable::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(WarmStartConfig {
                    from: t.from,
                    take: t.take,
                })
            }
        }
        d.deserialize_any(Visitor)
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            learner: "daml".into(),
            daml: DamlConfig::default(),
            learner_options: BTreeMap::new(),
            sampler: SamplerConfig::default(),
            iterations: 1000,
            val_every: 100,
            val_batches: 4,
            checkpoint_every: 100,
            select_by: ModelSelection::default(),
            rollouts: RolloutValidation::default(),
            fit_policy_to_data: true,
            seed: 0,
            dataset: DatasetOptions::default(),
            warm_start: None,
        }
    }
}

impl TrainConfig {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<()> {
        if self.learner.is_empty() {
            return Err(PipelineError::Config("learner must not be empty".into()));
        }
        if self.learner_options.contains_key(DAML) {
            return Err(PipelineError::Config(
                "learner_options.daml: the options of learner 'daml' are the `daml` table".into(),
            ));
        }
        for (name, v) in [
            ("iterations", self.iterations),
            ("val_every", self.val_every),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if v == 0 {
                return Err(PipelineError::Config(format!("{name} must be at least 1")));
            }
        }
        self.rollouts.validate(self.val_every)?;
        if self.select_by.needs_rollouts() && self.rollouts.every == 0 {
            // The rule as a config names it (serde's snake_case, quoted).
            let rule = serde_json::to_string(&self.select_by).unwrap_or_default();
            return Err(PipelineError::Config(format!(
                "select_by = {rule} needs closed-loop validation: set rollouts.every"
            )));
        }
        if self.learner == DAML {
            self.daml.validate()?;
        }
        Ok(())
    }

    /// The options of the chosen learner, as its constructor reads them: the `daml` table
    /// for `daml`, `learner_options.NAME` for any other (`null` when absent: its defaults).
    pub fn learner_options_json(&self) -> Result<serde_json::Value> {
        if self.learner == DAML {
            Ok(daml_core::state_to_json(&self.daml)?)
        } else {
            Ok(self
                .learner_options
                .get(&self.learner)
                .cloned()
                .unwrap_or(serde_json::Value::Null))
        }
    }

    /// Replaces the chosen learner's options by `options` (the resolved ones a learner
    /// reports through `MetaLearner::options_json`).
    pub fn set_learner_options(&mut self, options: serde_json::Value) -> Result<()> {
        if self.learner == DAML {
            self.daml = daml_core::state_from_json(&options, "resolved options of learner 'daml'")?;
        } else {
            self.learner_options.insert(self.learner.clone(), options);
        }
        Ok(())
    }

    /// The config with the run seed written into the learner and the sampler.
    pub fn seeded(&self) -> TrainConfig {
        let mut c = self.clone();
        c.daml.seed = self.seed;
        c.sampler.seed = self.seed;
        c
    }
}

/// The name of the DAML learner, whose options are the `daml` table.
const DAML: &str = "daml";

/// Closed-loop validation during meta-training: the evaluation protocol (one human demo per
/// object, adapted once, paired rollouts) on the *validation* objects, for the adapted
/// policy and the shuffled control (the mirrored task's demo). The teacher-forced
/// validation loss hardly tracks closed-loop success; this measures it, for the learning
/// curve and for model selection (`select_by = "rollouts"`). It needs a dataset recorded
/// from the simulator (its scene and robot are read from the manifest).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RolloutValidation {
    /// Validate in closed loop every this many iterations (default 0: never); a multiple of
    /// `val_every`. The last iteration is always validated when it is on.
    pub every: u64,
    /// The first iteration to validate in closed loop (default 0: from the start; left out
    /// of the serialised settings at 0). Validations before it are skipped, so the model
    /// is then chosen among the later checkpoints only, e.g. those after a drop of the
    /// learning rate. The last iteration is validated even when it comes before `from`.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub from: u64,
    /// Rollouts per validation object (default 3).
    pub trials: u32,
    /// Validation objects to use (default `None`: all, e.g. 8 for pushing).
    pub max_tasks: Option<usize>,
    /// Seed of the demos and placements (default 2000, distinct from the evaluation's 1000).
    pub seed: u64,
    /// Domain of the conditioning demos (default `human-same-view`, Table 1; Table 2:
    /// `human-other-room`, on the training backgrounds as the validation objects' demos are
    /// recorded; `robot`: robot demos with their actions, for a learner whose inner loss
    /// needs them, as the evaluation's `domain = "robot"`). Left out of the serialised settings at its default, so the configs and
    /// fingerprints of runs made before the option existed stay valid.
    #[serde(skip_serializing_if = "is_same_view")]
    pub domain: daml_data::Domain,
    /// Roll out as the evaluation's `reach_final_pose` does: the arm first goes to the
    /// final pose the adapted policy predicts on the first frame, then the policy drives it
    /// (default false; left out of the serialised settings when false).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reach_final_pose: bool,
}

fn is_same_view(domain: &daml_data::Domain) -> bool {
    *domain == daml_data::Domain::HumanSameView
}

impl Default for RolloutValidation {
    fn default() -> Self {
        RolloutValidation {
            every: 0,
            from: 0,
            trials: 3,
            max_tasks: None,
            seed: 2000,
            domain: daml_data::Domain::HumanSameView,
            reach_final_pose: false,
        }
    }
}

impl RolloutValidation {
    fn is_default(&self) -> bool {
        *self == RolloutValidation::default()
    }

    /// Whether iteration `done` of a run of `iterations` is validated in closed loop.
    fn due(&self, done: u64, iterations: u64) -> bool {
        self.every > 0
            && (done == iterations || (done >= self.from && done.is_multiple_of(self.every)))
    }

    fn validate(&self, val_every: u64) -> Result<()> {
        if self.every > 0 && !self.every.is_multiple_of(val_every.max(1)) {
            return Err(PipelineError::Config(format!(
                "rollouts.every ({}) must be a multiple of val_every ({val_every})",
                self.every
            )));
        }
        if self.trials == 0 {
            return Err(PipelineError::Config(
                "rollouts.trials must be at least 1".into(),
            ));
        }
        if self.max_tasks == Some(0) {
            return Err(PipelineError::Config(
                "rollouts.max_tasks must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// The closed-loop validation of one model ([`RolloutValidation`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RolloutScore {
    /// Episodes per condition.
    pub episodes: usize,
    /// Success rate of the adapted policy in [0, 1].
    pub success_rate: f64,
    /// Of the adapted episodes that chose an object or container, the share that chose the
    /// target.
    pub chosen_target_rate: Option<f64>,
    /// Success rate after adapting on the mirrored task's demo (about 0 for a policy that
    /// follows the video, about chance for one that ignores it).
    pub shuffled_success_rate: f64,
    /// The shuffled control's share of choosing episodes that chose the original target.
    pub shuffled_chosen_target_rate: Option<f64>,
}

/// The data shapes of a dataset, read from its first robot demo.
pub fn dataset_shapes(dataset: &Dataset) -> Result<DataShapes> {
    let first = dataset
        .tasks()
        .iter()
        .find_map(|t| t.robot.first().copied())
        .ok_or_else(|| PipelineError::Config("the dataset has no robot demo".into()))?;
    let demo = dataset.demo(first)?;
    let h = &demo.header;
    Ok(DataShapes {
        scene: h.meta.scene.clone(),
        image_height: h.height,
        image_width: h.width,
        depth: h.depth,
        state_dim: h.state_dim,
        action_dim: h.action_dim,
        gripper: h.gripper,
        final_pose_dim: h.final_pose.len(),
        contact_pose: h.contact_pose.is_some(),
    })
}

/// Builds the learner `config.learner` from `learners` with its options (see
/// [`TrainConfig::learner_options_json`]), fitted to `shapes` when given, seeded with the
/// run's seed.
pub fn build_learner<B: PatchBackend>(
    config: &TrainConfig,
    shapes: Option<&DataShapes>,
    learners: &Registry<LearnerConstructor<B>>,
    losses: &Registry<LossConstructor<B>>,
    device: &B::Device,
) -> Result<Box<dyn MetaLearner>> {
    let build = learners.get(&config.learner)?;
    let options = config.learner_options_json()?;
    Ok(build(&LearnerSpec {
        options: &options,
        shapes,
        seed: config.seed,
        losses,
        device,
    })?)
}

/// Rebuilds a checkpoint's learner (from its run config) and loads its state.
pub fn load_learner<B: PatchBackend>(
    ckpt: &Checkpoint,
    learners: &Registry<LearnerConstructor<B>>,
    losses: &Registry<LossConstructor<B>>,
    device: &B::Device,
) -> Result<Box<dyn MetaLearner>> {
    let mut learner = build_learner(&ckpt.config, None, learners, losses, device)?;
    learner.load_state_json(&ckpt.learner)?;
    Ok(learner)
}

/// The selected model so far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BestModel {
    /// Iterations done when it was validated.
    pub iteration: u64,
    /// Its mean validation meta-loss.
    pub val_loss: f64,
    /// Its validation task-identification accuracy, where measured.
    #[serde(default)]
    pub id_accuracy: Option<f64>,
    /// Validation tasks the accuracy was measured on.
    #[serde(default)]
    pub id_tasks: Option<usize>,
    /// Its closed-loop validation success rate, where measured ([`RolloutValidation`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout_success: Option<f64>,
    /// Its shuffled control's closed-loop success rate (adapted on the mirrored task's
    /// demo), where measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout_shuffled_success: Option<f64>,
}

impl BestModel {
    /// The identification accuracy when it is above chance (1/2) by more than two standard
    /// errors of a coin flip over the measured tasks; otherwise chance itself, so that a
    /// model that does not read the video is never chosen for a lucky draw.
    pub fn significant_accuracy(&self) -> Option<f64> {
        let (a, n) = (self.id_accuracy?, self.id_tasks? as f64);
        let threshold = 0.5 + 2.0 * (0.25 / n.max(1.0)).sqrt();
        Some(if a > threshold { a } else { 0.5 })
    }

    /// How much more often the adapted policy succeeded in closed-loop validation than its
    /// shuffled control, where both were measured: the success the video itself brings.
    pub fn rollout_margin(&self) -> Option<f64> {
        Some(self.rollout_success? - self.rollout_shuffled_success?)
    }
}

/// Orders two rates where either may be unmeasured: a measured one beats an unmeasured
/// one; `None` where neither was measured or they are equal up to rounding (rates are
/// counts over the same number of episodes, so a difference below 1e-9 is a tie).
fn measured_first(candidate: Option<f64>, best: Option<f64>) -> Option<bool> {
    match (candidate, best) {
        (Some(c), Some(b)) => ((c - b).abs() > 1e-9).then_some(c > b),
        (Some(_), None) => Some(true),
        (None, Some(_)) => Some(false),
        (None, None) => None,
    }
}

/// How the model kept in `best.json` is chosen among the validated ones.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelSelection {
    /// Lowest validation meta-loss (the paper's rule).
    Loss,
    /// Highest task-identification accuracy on the validation tasks (own demo against
    /// another task's demo), counted only where it is significantly above chance (see
    /// [`BestModel::significant_accuracy`]); ties, and models at chance, are decided by the
    /// lower validation meta-loss (default: the teacher-forced loss hardly measures whether
    /// the task was read from the video).
    #[default]
    Identification,
    /// Highest closed-loop validation success ([`RolloutValidation`]); a model validated
    /// in closed loop is preferred to one that was not, and ties are decided by the lower
    /// validation meta-loss.
    Rollouts,
    /// Highest closed-loop validation success *above its shuffled control*
    /// ([`BestModel::rollout_margin`]): the model whose success the video brings, not one
    /// that succeeds as often after the mirrored task's demo. Ties are decided by the
    /// lower validation meta-loss; a model validated in closed loop is preferred to one
    /// that was not, and between checkpoints without the shuffled rate the success decides
    /// (fortieth session: on seed 1 of the cpu preset's pick-and-place curriculum,
    /// `rollouts` kept a stage-1 model at 11.1 % against its shuffled 5.6 % over one at
    /// 5.6 % against 0 % with a lower loss).
    RolloutMargin,
}

impl ModelSelection {
    /// Whether `candidate` should replace `best`.
    pub fn prefers(self, candidate: &BestModel, best: &BestModel) -> bool {
        let by_loss = candidate.val_loss < best.val_loss;
        let by_success = || measured_first(candidate.rollout_success, best.rollout_success);
        match self {
            ModelSelection::Loss => by_loss,
            ModelSelection::Identification => match (
                candidate.significant_accuracy(),
                best.significant_accuracy(),
            ) {
                (Some(c), Some(b)) if c != b => c > b,
                _ => by_loss,
            },
            ModelSelection::Rollouts => by_success().unwrap_or(by_loss),
            ModelSelection::RolloutMargin => {
                match (candidate.rollout_margin(), best.rollout_margin()) {
                    (None, None) => by_success().unwrap_or(by_loss),
                    (c, b) => measured_first(c, b).unwrap_or(by_loss),
                }
            }
        }
    }

    /// Whether the rule needs closed-loop validation (`rollouts.every`).
    pub fn needs_rollouts(self) -> bool {
        matches!(
            self,
            ModelSelection::Rollouts | ModelSelection::RolloutMargin
        )
    }
}

/// Everything needed to resume a run or use its model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// Meta-training iterations done.
    pub iteration: u64,
    /// The run's resolved config.
    pub config: TrainConfig,
    /// Learner state, as the learner writes it (`MetaLearner::state_json`); for DAML a
    /// `daml_learners::DamlState`: policy and loss parameters, inner step size, Adam
    /// moments, step (the same layout as before learners were plugins, so older
    /// checkpoints load and resume).
    pub learner: serde_json::Value,
    /// Robot-state statistics of the training split (apply them to observations at test time).
    pub normalization: Option<StateNormalization>,
    /// The best validated model so far.
    pub best: Option<BestModel>,
}

/// Reads a checkpoint file (`checkpoint.json` or `best.json`).
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    read_json(path)
}

/// One line of `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricRecord {
    /// Iterations done.
    pub iteration: u64,
    /// `train` (the batch just applied) or `validation` (mean over the validation batches).
    pub split: String,
    /// Meta-objective (behavioural cloning plus auxiliary loss after adaptation).
    pub meta_loss: f64,
    /// Behavioural-cloning part of the meta-objective.
    pub bc_loss: f64,
    /// Auxiliary pose loss part.
    pub aux_loss: f64,
    /// Adaptation loss before the inner step.
    pub inner_loss: f64,
    /// Norm of the meta-gradient (train records).
    pub grad_norm: Option<f64>,
    /// Seconds since this process started the run.
    pub elapsed_s: f64,
    /// Task identification (validation records with at least two tasks per batch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identification: Option<Identification>,
    /// The same measurement on fixed training batches (validation records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_identification: Option<Identification>,
    /// Closed-loop validation (validation records where it ran; [`RolloutValidation`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollouts: Option<RolloutScore>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Iterations done in total.
    pub iterations: u64,
    /// Iterations this call ran (0 when the run was already complete).
    pub iterations_run: u64,
    /// Training meta-loss of the last iteration run by this call.
    pub last_train_loss: Option<f64>,
    /// The selected model.
    pub best: Option<BestModel>,
    /// Iterations per second of this call.
    pub iterations_per_second: f64,
}

/// Options of one call of [`train`] that do not change the result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainOptions {
    /// Continue from `checkpoint.json` when the run directory has one.
    pub resume: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunInfo {
    config: TrainConfig,
    data_dir: PathBuf,
    data_manifest_sha256: String,
    /// SHA-256 of the warm-start checkpoint ([`TrainConfig::warm_start`]) when the run began.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    warm_start_sha256: Option<String>,
}

/// The resolved config of the run in `run_dir` (its `config.json`: learner options fitted
/// to the data and seeded, as the run's learner was built).
pub fn read_run_config(run_dir: &Path) -> Result<TrainConfig> {
    let info: RunInfo = read_json(&run_dir.join("config.json"))?;
    Ok(info.config)
}

fn file_sha256(path: &Path) -> Result<String> {
    Ok(daml_data::hash::sha256_file(path)?.0)
}

/// Starts `learner` from the parts of the checkpoint that `warm` names (see
/// [`TrainConfig::warm_start`]); `name` is the run's learner, which the checkpoint's must be.
fn warm_start(learner: &mut dyn MetaLearner, name: &str, warm: &WarmStartConfig) -> Result<()> {
    let ckpt = read_checkpoint(&warm.from)?;
    let refused = |reason: String| PipelineError::BadFile {
        path: warm.from.clone(),
        reason,
    };
    if ckpt.config.learner != name {
        return Err(refused(format!(
            "warm start: the checkpoint is of learner '{}', this run's is '{name}'",
            ckpt.config.learner
        )));
    }
    learner
        .warm_start_json(&ckpt.learner, warm.take)
        .map_err(|e| refused(format!("warm start: {e}")))
}

/// The error of a non-finite `what` at `iteration`, naming the last good checkpoint.
fn non_finite(iteration: u64, what: &str, value: f64, ckpt: &Path) -> PipelineError {
    PipelineError::NonFinite {
        iteration,
        what: what.into(),
        value,
        checkpoint: if ckpt.exists() {
            ckpt.display().to_string()
        } else {
            "none: no checkpoint was written yet".into()
        },
    }
}

fn check_finite(iteration: u64, stats: &MetaStepStats, grad_norm: f64, ckpt: &Path) -> Result<()> {
    for (what, v) in [
        ("meta-loss", stats.meta_loss),
        ("behaviour-cloning loss", stats.bc_loss),
        ("adaptation loss", stats.inner_loss),
        ("auxiliary loss", stats.aux_loss),
        ("meta-gradient norm", grad_norm),
    ] {
        if !v.is_finite() {
            return Err(non_finite(iteration, what, v, ckpt));
        }
    }
    Ok(())
}

/// Reads a run's `metrics.jsonl` (no file: no records).
pub fn read_metrics(path: &Path) -> Result<Vec<MetricRecord>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(|source| PipelineError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<MetricRecord>(line) {
            Ok(r) => out.push(r),
            // A line cut short by a kill is dropped; anything else is an error.
            Err(_) if i + 1 == text.lines().count() => break,
            Err(e) => {
                return Err(PipelineError::BadFile {
                    path: path.to_path_buf(),
                    reason: format!("line {}: {e}", i + 1),
                })
            }
        }
    }
    Ok(out)
}

fn write_metrics(path: &Path, records: &[MetricRecord]) -> Result<()> {
    let mut bytes = Vec::new();
    for r in records {
        serde_json::to_writer(&mut bytes, r).map_err(|e| PipelineError::BadFile {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        bytes.push(b'\n');
    }
    daml_data::hash::write_atomic(path, &bytes)?;
    Ok(())
}

struct MetricsLog {
    path: PathBuf,
    file: std::fs::File,
    records: Vec<MetricRecord>,
}

impl MetricsLog {
    /// Opens the log keeping the records up to `keep_until` (`None`: a fresh run, none).
    fn open(path: &Path, keep_until: Option<u64>) -> Result<Self> {
        let mut records = read_metrics(path)?;
        records.retain(|r| keep_until.is_some_and(|k| r.iteration <= k));
        write_metrics(path, &records)?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|source| PipelineError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(MetricsLog {
            path: path.to_path_buf(),
            file,
            records,
        })
    }

    fn push(&mut self, r: MetricRecord) -> Result<()> {
        let mut line = serde_json::to_vec(&r).map_err(|e| PipelineError::BadFile {
            path: self.path.clone(),
            reason: e.to_string(),
        })?;
        line.push(b'\n');
        self.file
            .write_all(&line)
            .map_err(|source| PipelineError::Io {
                path: self.path.clone(),
                source,
            })?;
        self.records.push(r);
        Ok(())
    }
}

fn record(
    iteration: u64,
    split: &str,
    s: &MetaStepStats,
    grad: Option<f64>,
    t: f64,
) -> MetricRecord {
    MetricRecord {
        identification: None,
        train_identification: None,
        rollouts: None,
        iteration,
        split: split.into(),
        meta_loss: s.meta_loss,
        bc_loss: s.bc_loss,
        aux_loss: s.aux_loss,
        inner_loss: s.inner_loss,
        grad_norm: grad,
        elapsed_s: t,
    }
}

/// Writes the learning-curve PNG of a run from its metrics (`learning_curve.png`: train and
/// validation meta-loss, and the validation meta-loss after adapting on another task's
/// demo), and where identification was measured `identification_curve.png` (the share of
/// validation tasks whose own demo scores better than another task's demo). Returns the
/// learning curve's path.
pub fn plot_learning_curve(run_dir: &Path) -> Result<PathBuf> {
    let records = read_metrics(&run_dir.join("metrics.jsonl"))?;
    let series = |split: &str, name: &str, value: &dyn Fn(&MetricRecord) -> Option<f64>| {
        daml_report::Series {
            name: name.into(),
            points: records
                .iter()
                .filter(|r| r.split == split)
                .filter_map(|r| value(r).map(|v| (r.iteration as f64, v)))
                .collect(),
        }
    };
    let run_name = run_dir
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let path = run_dir.join("learning_curve.png");
    // Log scale when every loss is positive (mixture-density losses can be negative).
    let log_y = records.iter().all(|r| {
        (r.meta_loss > 0.0 || !r.meta_loss.is_finite())
            && r.identification.is_none_or(|i| i.shuffled_loss > 0.0)
    });
    let chart = daml_report::ChartConfig {
        log_y,
        title: format!("meta-training: {run_name}"),
        x_label: "iteration".into(),
        y_label: "meta-loss".into(),
        ..Default::default()
    };
    let meta = |r: &MetricRecord| Some(r.meta_loss);
    let shuffled = |r: &MetricRecord| r.identification.map(|i| i.shuffled_loss);
    let mut curves = vec![
        series("train", "train", &meta),
        series("validation", "validation", &meta),
    ];
    let other = series("validation", "validation, other task's demo", &shuffled);
    if !other.points.is_empty() {
        curves.push(other);
    }
    daml_report::write_line_chart(&path, &chart, &curves)?;
    let accuracy = |r: &MetricRecord| r.identification.map(|i| 100.0 * i.accuracy);
    let id = series(
        "validation",
        "own demo beats another task's demo",
        &accuracy,
    );
    let success = |r: &MetricRecord| r.rollouts.map(|s| 100.0 * s.success_rate);
    let shuffled_success = |r: &MetricRecord| r.rollouts.map(|s| 100.0 * s.shuffled_success_rate);
    let curves: Vec<_> = [
        id,
        series("validation", "closed-loop success", &success),
        series(
            "validation",
            "closed-loop success, mirrored task's demo",
            &shuffled_success,
        ),
    ]
    .into_iter()
    .filter(|c| !c.points.is_empty())
    .collect();
    if !curves.is_empty() {
        let chart = daml_report::ChartConfig {
            title: format!("task identification: {run_name}"),
            x_label: "iteration".into(),
            y_label: "validation tasks or episodes (%)".into(),
            ..Default::default()
        };
        daml_report::write_line_chart(&run_dir.join("identification_curve.png"), &chart, &curves)?;
    }
    Ok(path)
}

/// Exports a learner's named parameters (`MetaLearner::named_params`; for DAML the policy's
/// theta under its parameter names such as `conv.0.weight`, `fc.0.weight`, and the
/// adaptation loss's psi prefixed `loss.`) to safetensors.
pub fn export_safetensors(learner: &dyn MetaLearner, path: &Path) -> Result<()> {
    let all = learner.named_params()?;
    Ok(daml_nn::weights::save_safetensors(&all, path)?)
}

/// Validation of the current model: the mean meta-loss statistics, and how well the
/// adaptation identifies the task from the inner video.
struct Validation {
    stats: MetaStepStats,
    id: Option<Identification>,
    train_id: Option<Identification>,
}

/// Task identification on the validation batches: every task's robot demo is scored once
/// after adapting on its own human demo (`matched`) and once after adapting on the human demo
/// of the next task of the batch (`shuffled`). A model that ignores the video scores both the
/// same; one that reads it scores its own demo better.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Identification {
    /// Fraction of validation tasks whose own demo gives the lower meta-loss.
    pub accuracy: f64,
    /// Mean meta-loss after adapting on the task's own demo.
    pub matched_loss: f64,
    /// Mean meta-loss after adapting on another task's demo.
    pub shuffled_loss: f64,
    /// Validation tasks compared.
    #[serde(default)]
    pub tasks: usize,
}

fn add_stats(sum: &mut MetaStepStats, s: &MetaStepStats) {
    sum.meta_loss += s.meta_loss;
    sum.bc_loss += s.bc_loss;
    sum.aux_loss += s.aux_loss;
    sum.inner_loss += s.inner_loss;
}

/// The mean meta-loss statistics of the first `batches` validation batches.
fn validation_stats(
    learner: &dyn MetaLearner,
    sampler: &MetaBatchSampler,
    batches: u64,
) -> Result<MetaStepStats> {
    let mut sum = MetaStepStats::default();
    for i in 0..batches {
        add_stats(
            &mut sum,
            &learner.evaluate(&sampler.sample(Split::Validation, i)?)?,
        );
    }
    let n = batches as f64;
    Ok(MetaStepStats {
        meta_loss: sum.meta_loss / n,
        bc_loss: sum.bc_loss / n,
        aux_loss: sum.aux_loss / n,
        inner_loss: sum.inner_loss / n,
        grad_norm: None,
    })
}

/// Task identification on `batches` fixed batches of `split` (see [`Identification`]);
/// `None` when no batch has two tasks to compare.
fn identification(
    learner: &dyn MetaLearner,
    sampler: &MetaBatchSampler,
    split: Split,
    batches: u64,
) -> Result<Option<Identification>> {
    let (mut wins, mut matched, mut shuffled, mut compared) = (0usize, 0.0, 0.0, 0usize);
    for i in 0..batches {
        // Training batches for this measurement come from indices training never uses.
        let index = if split == Split::Train {
            u64::MAX - i
        } else {
            i
        };
        let batch = sampler.sample(split, index)?;
        let n = batch.tasks.len();
        if n < 2 {
            continue;
        }
        for (k, task) in batch.tasks.iter().enumerate() {
            let own = MetaBatch {
                tasks: vec![task.clone()],
            };
            let other = &batch.tasks[(k + 1) % n];
            let swapped = MetaBatch {
                tasks: vec![TaskDemos {
                    human: other.human.clone(),
                    inner_actions: other.inner_actions.clone(),
                    ..task.clone()
                }],
            };
            let m = learner.evaluate(&own)?.meta_loss;
            let s = learner.evaluate(&swapped)?.meta_loss;
            wins += usize::from(m < s);
            matched += m;
            shuffled += s;
            compared += 1;
        }
    }
    Ok((compared > 0).then(|| {
        let c = compared as f64;
        Identification {
            accuracy: wins as f64 / c,
            matched_loss: matched / c,
            shuffled_loss: shuffled / c,
            tasks: compared,
        }
    }))
}

/// The world and validation objects of closed-loop validation, when `config.rollouts` is on.
fn closed_loop_validation(
    config: &TrainConfig,
    dataset: &Dataset,
    data_dir: &Path,
    learner: &dyn MetaLearner,
) -> Result<Option<(ClosedLoop, Vec<TaskSpec>)>> {
    if config.rollouts.every == 0 {
        return Ok(None);
    }
    let manifest = dataset.manifest();
    let scene = SceneKind::parse(&manifest.scene).map_err(|e| {
        PipelineError::Config(format!(
            "rollouts: closed-loop validation needs a dataset recorded from the simulator ({}): {e}",
            data_dir.display()
        ))
    })?;
    let world = ClosedLoop::new(
        scene,
        &manifest.robot,
        &learner.shapes(),
        config.sampler.frames,
        None,
    )?
    .with_pose_protocol(
        daml_sim::PoseProtocol::default(),
        config.rollouts.reach_final_pose,
    );
    let tasks = world.tasks(daml_sim::Split::Validation, config.rollouts.max_tasks)?;
    Ok(Some((world, tasks)))
}

/// Closed-loop validation of the current model: the adapted policy and the shuffled control
/// on the validation objects (see [`RolloutValidation`]).
fn rollout_score(
    world: &ClosedLoop,
    tasks: &[TaskSpec],
    learner: &dyn MetaLearner,
    normalization: Option<&StateNormalization>,
    settings: &RolloutValidation,
) -> Result<RolloutScore> {
    let trials = Trials {
        conditions: &[Condition::Adapted, Condition::Shuffled],
        trials: settings.trials,
        domain: settings.domain,
        background: crate::eval::EvalBackground::Split,
        seed: settings.seed,
    };
    let hidden = progress_bar(0, false, "");
    let (summaries, _) = world.run(learner, normalization, tasks, &trials, None, &hidden)?;
    let of = |c: Condition| summaries.get(&c).copied().unwrap_or_default();
    let (adapted, shuffled) = (of(Condition::Adapted), of(Condition::Shuffled));
    Ok(RolloutScore {
        episodes: adapted.counts.episodes,
        success_rate: adapted.success_rate,
        chosen_target_rate: adapted.chosen_target_rate,
        shuffled_success_rate: shuffled.success_rate,
        shuffled_chosen_target_rate: shuffled.chosen_target_rate,
    })
}

/// Validates the current model: the validation meta-loss and identification, and the same
/// identification on fixed training batches (a gap between the two is overfitting to the
/// training objects).
fn validate_model(
    learner: &dyn MetaLearner,
    val_sampler: &MetaBatchSampler,
    train_sampler: &MetaBatchSampler,
    batches: u64,
) -> Result<Validation> {
    Ok(Validation {
        stats: validation_stats(learner, val_sampler, batches)?,
        id: identification(learner, val_sampler, Split::Validation, batches)?,
        train_id: identification(learner, train_sampler, Split::Train, batches)?,
    })
}

/// The warm start a resumed run was started with, as `now` names it when the two differ only
/// in how they spell the source's path (relative or absolute, an output folder moved or
/// hard-linked elsewhere): a resumed run does not read the source, and where the source
/// exists its content is checked against the one the run started from.
fn same_warm_start_source(
    then: Option<WarmStartConfig>,
    now: &Option<WarmStartConfig>,
) -> Option<WarmStartConfig> {
    match (then, now) {
        (Some(t), Some(n)) if t.take == n.take && t.from.file_name() == n.from.file_name() => {
            Some(n.clone())
        }
        (then, _) => then,
    }
}

/// Meta-trains `config` on the dataset in `data_dir` into `run_dir` (see the module docs):
/// the learner `config.learner` from `learners` (for example
/// `daml_learners::builtin_learners()` plus a user's own), with adaptation losses from
/// `losses` (`daml_losses::builtin_losses()` plus a user's own).
pub fn train<B: PatchBackend>(
    config: &TrainConfig,
    data_dir: &Path,
    run_dir: &Path,
    options: TrainOptions,
    learners: &Registry<LearnerConstructor<B>>,
    losses: &Registry<LossConstructor<B>>,
    device: &B::Device,
) -> Result<TrainReport> {
    config.validate()?;
    learners.get(&config.learner)?;
    let mut config = config.seeded();
    std::fs::create_dir_all(run_dir).map_err(|source| PipelineError::Io {
        path: run_dir.to_path_buf(),
        source,
    })?;
    let dataset = Arc::new(Dataset::open(data_dir, &config.dataset)?);
    let shapes = if config.fit_policy_to_data {
        Some(dataset_shapes(&dataset)?)
    } else {
        None
    };
    // The learner as configured; its resolved options (fitted, seeded) go into the run's
    // config, which a resumed run must match.
    let mut learner = build_learner(&config, shapes.as_ref(), learners, losses, device)?;
    config.set_learner_options(learner.options_json()?)?;
    let mut info = RunInfo {
        config: config.clone(),
        data_dir: data_dir.to_path_buf(),
        data_manifest_sha256: file_sha256(&daml_data::Manifest::path(data_dir))?,
        warm_start_sha256: None,
    };
    let ckpt_path = run_dir.join("checkpoint.json");
    let best_path = run_dir.join("best.json");
    let info_path = run_dir.join("config.json");

    // Resume or start.
    let resumed: Option<Checkpoint> = if ckpt_path.exists() {
        if !options.resume {
            return Err(PipelineError::Conflict {
                path: ckpt_path,
                reason: "a run already exists here; pass --resume to continue it or choose another --out".into(),
            });
        }
        let ckpt = read_checkpoint(&ckpt_path)?;
        let old: RunInfo = read_json(&info_path)?;
        let mut a = old.config.clone();
        a.iterations = config.iterations;
        a.warm_start = same_warm_start_source(a.warm_start, &config.warm_start);
        if a != config {
            return Err(PipelineError::Conflict {
                path: info_path,
                reason: "the run was started with another config (only `iterations` may change on --resume)".into(),
            });
        }
        if old.data_manifest_sha256 != info.data_manifest_sha256 {
            return Err(PipelineError::Conflict {
                path: daml_data::Manifest::path(data_dir),
                reason: format!(
                    "the dataset changed since the run in {} started",
                    run_dir.display()
                ),
            });
        }
        if let (Some(warm), Some(sha)) = (&config.warm_start, &old.warm_start_sha256) {
            // A run resumed on top of a changed source (a stage trained again) would mix
            // two starts; the source may be gone, though (a resumed run does not read it).
            if warm.from.exists() && file_sha256(&warm.from)? != *sha {
                return Err(PipelineError::Conflict {
                    path: warm.from.clone(),
                    reason: format!(
                        "the warm-start checkpoint changed since the run in {} started; start that run again (remove it) or point warm_start at the original",
                        run_dir.display()
                    ),
                });
            }
        }
        info.warm_start_sha256 = old.warm_start_sha256;
        Some(ckpt)
    } else {
        if let Some(warm) = &config.warm_start {
            warm_start(&mut *learner, &config.learner, warm)?;
            info.warm_start_sha256 = Some(file_sha256(&warm.from)?);
        }
        None
    };
    write_json(&info_path, &info)?;

    let (normalization, start, mut best) = match &resumed {
        Some(c) => {
            learner.load_state_json(&c.learner)?;
            (c.normalization.clone(), c.iteration, c.best)
        }
        None => {
            let n = if config.sampler.normalize_states {
                Some(StateNormalization::compute(&dataset, Split::Train)?)
            } else {
                None
            };
            (n, 0, None)
        }
    };
    let sampler = MetaBatchSampler::with_normalization(
        dataset.clone(),
        config.sampler.clone(),
        normalization.clone(),
    )?;
    let val_tasks = sampler.usable_tasks(Split::Validation).len();
    let val_sampler = if val_tasks > 0 && config.val_batches > 0 {
        let mut c = config.sampler.clone();
        c.tasks_per_batch = c.tasks_per_batch.min(val_tasks);
        Some(MetaBatchSampler::with_normalization(
            dataset.clone(),
            c,
            normalization.clone(),
        )?)
    } else {
        None
    };
    let closed_loop = closed_loop_validation(&config, &dataset, data_dir, &*learner)?;
    // Fixed training batches for the identification probe: validation-sized, no augmentation.
    let train_probe = {
        let mut c = config.sampler.clone();
        c.augmentation = None;
        c.tasks_per_batch = c.tasks_per_batch.min(val_tasks.max(2));
        MetaBatchSampler::with_normalization(dataset.clone(), c, normalization.clone())?
    };
    let mut log = MetricsLog::open(
        &run_dir.join("metrics.jsonl"),
        resumed.as_ref().map(|_| start),
    )?;
    let clock = Instant::now();
    let save = |learner: &dyn MetaLearner, iteration: u64, best: Option<BestModel>, path: &Path| {
        write_json(
            path,
            &Checkpoint {
                iteration,
                config: config.clone(),
                learner: learner.state_json()?,
                normalization: normalization.clone(),
                best,
            },
        )
    };
    if start == 0 {
        if let Some(vs) = &val_sampler {
            let v = validate_model(&*learner, vs, &train_probe, config.val_batches)?;
            log.push(MetricRecord {
                identification: v.id,
                train_identification: v.train_id,
                ..record(0, "validation", &v.stats, None, 0.0)
            })?;
            best = Some(BestModel {
                iteration: 0,
                val_loss: v.stats.meta_loss,
                id_accuracy: v.id.map(|i| i.accuracy),
                id_tasks: v.id.map(|i| i.tasks),
                rollout_success: None,
                rollout_shuffled_success: None,
            });
            save(&*learner, 0, best, &best_path)?;
        }
    }

    let todo = config.iterations.saturating_sub(start);
    let bar = progress_bar(
        config.iterations,
        options.progress,
        "{elapsed_precise} [{wide_bar}] {pos}/{len} it, {per_sec}, ETA {eta} {msg}",
    );
    bar.set_position(start);
    bar.reset_eta();
    let mut last_train = None;
    let mut last_val = best.map(|b| b.val_loss);
    let mut last_id = best.and_then(|b| b.id_accuracy);
    let mut last_rollouts = best.and_then(|b| b.rollout_success);
    let mut batches = sampler.prefetch(Split::Train, start, 2);
    for it in start..config.iterations {
        let batch = batches.next().unwrap_or_else(|| {
            Err(daml_data::DataError::Config(
                "the batch sampler stopped".into(),
            ))
        })?;
        // The learner refuses a non-finite step (nothing applied); the stats are checked
        // again here so that no learner can log or checkpoint a NaN.
        let stats = match learner.meta_train_step(&batch) {
            Ok(s) => s,
            Err(daml_core::CoreError::NonFinite { what, value }) => {
                bar.abandon();
                return Err(non_finite(it + 1, &what, value, &ckpt_path));
            }
            Err(e) => return Err(e.into()),
        };
        if let Err(e) = check_finite(it + 1, &stats, stats.grad_norm.unwrap_or(0.0), &ckpt_path) {
            bar.abandon();
            return Err(e);
        }
        let done = it + 1;
        log.push(record(
            done,
            "train",
            &stats,
            stats.grad_norm,
            clock.elapsed().as_secs_f64(),
        ))?;
        last_train = Some(stats.meta_loss);
        if done % config.val_every == 0 || done == config.iterations {
            if let Some(vs) = &val_sampler {
                let v = validate_model(&*learner, vs, &train_probe, config.val_batches)?;
                let rollouts = match &closed_loop {
                    Some((world, tasks)) if config.rollouts.due(done, config.iterations) => {
                        Some(rollout_score(
                            world,
                            tasks,
                            &*learner,
                            normalization.as_ref(),
                            &config.rollouts,
                        )?)
                    }
                    _ => None,
                };
                if let Some(r) = rollouts {
                    last_rollouts = Some(r.success_rate);
                }
                log.push(MetricRecord {
                    identification: v.id,
                    train_identification: v.train_id,
                    rollouts,
                    ..record(
                        done,
                        "validation",
                        &v.stats,
                        None,
                        clock.elapsed().as_secs_f64(),
                    )
                })?;
                last_val = Some(v.stats.meta_loss);
                last_id = v.id.map(|i| i.accuracy);
                let candidate = BestModel {
                    iteration: done,
                    val_loss: v.stats.meta_loss,
                    id_accuracy: v.id.map(|i| i.accuracy),
                    id_tasks: v.id.map(|i| i.tasks),
                    rollout_success: rollouts.map(|r| r.success_rate),
                    rollout_shuffled_success: rollouts.map(|r| r.shuffled_success_rate),
                };
                if best.is_none_or(|b| config.select_by.prefers(&candidate, &b)) {
                    best = Some(candidate);
                    save(&*learner, done, best, &best_path)?;
                }
            }
        }
        if done % config.checkpoint_every == 0 || done == config.iterations {
            save(&*learner, done, best, &ckpt_path)?;
        }
        bar.set_position(done);
        bar.set_message(format!(
            "loss {:.4}{}{}{}",
            stats.meta_loss,
            last_val.map_or_else(String::new, |v| format!(", val {v:.4}")),
            last_id.map_or_else(String::new, |a| format!(", id {:.0}%", 100.0 * a)),
            last_rollouts.map_or_else(String::new, |a| format!(", val success {:.0}%", 100.0 * a))
        ));
    }
    bar.finish_and_clear();
    drop(batches);
    if todo == 0 && !ckpt_path.exists() {
        save(&*learner, start, best, &ckpt_path)?;
    }
    if val_sampler.is_none() {
        // No validation split: the selected model is the last one.
        std::fs::copy(&ckpt_path, &best_path).map_err(|source| PipelineError::Io {
            path: best_path.clone(),
            source,
        })?;
    }
    plot_learning_curve(run_dir)?;
    let selected = load_learner(&read_checkpoint(&best_path)?, learners, losses, device)?;
    export_safetensors(&*selected, &run_dir.join("policy.safetensors"))?;
    let secs = clock.elapsed().as_secs_f64();
    Ok(TrainReport {
        run_dir: run_dir.to_path_buf(),
        iterations: config.iterations.max(start),
        iterations_run: todo,
        last_train_loss: last_train,
        best,
        iterations_per_second: todo as f64 / secs.max(1e-9),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warm_start_is_a_path_or_a_table() {
        let read = |text: &str| daml_core::parse_toml_config::<TrainConfig>(text, "t.toml");
        let path = read("warm_start = \"a/best.json\"").unwrap().warm_start;
        assert_eq!(
            path,
            Some(WarmStartConfig {
                from: "a/best.json".into(),
                take: WarmStartParts::Policy,
            })
        );
        let table = read("warm_start = { from = \"b.json\", take = \"policy_and_loss\" }")
            .unwrap()
            .warm_start
            .unwrap();
        assert_eq!(table.take, WarmStartParts::PolicyAndLoss);
        // The table form round-trips through JSON (a run's config.json).
        let json = serde_json::to_value(&table).unwrap();
        assert_eq!(
            serde_json::from_value::<WarmStartConfig>(json).unwrap(),
            table
        );
        for (bad, says) in [
            (
                "warm_start = { from = \"b.json\", parts = \"policy\" }",
                "parts",
            ),
            ("warm_start = { take = \"policy\" }", "from"),
            ("warm_start = { from = \"b.json\", take = \"all\" }", "all"),
            ("warm_start = 3", "checkpoint path"),
        ] {
            let e = read(bad).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn identification_selects_first_and_the_loss_breaks_ties() {
        // 32 tasks: accuracies up to 0.5 + 2 * sqrt(0.25 / 32) = 0.677 count as chance.
        let m = |val_loss, id_accuracy| BestModel {
            iteration: 0,
            val_loss,
            id_accuracy,
            id_tasks: id_accuracy.map(|_| 32),
            rollout_success: None,
            rollout_shuffled_success: None,
        };
        let by_id = ModelSelection::Identification;
        assert!(by_id.prefers(&m(0.5, Some(0.8)), &m(0.1, Some(0.5))));
        assert!(!by_id.prefers(&m(0.1, Some(0.5)), &m(0.5, Some(0.8))));
        assert!(by_id.prefers(&m(0.5, Some(0.9)), &m(0.1, Some(0.8))));
        // At chance, a lucky 0.66 does not beat a lower loss.
        assert!(by_id.prefers(&m(0.1, Some(0.5)), &m(0.2, Some(0.66))));
        assert!(!by_id.prefers(&m(0.2, Some(0.66)), &m(0.1, Some(0.5))));
        assert!(by_id.prefers(&m(0.1, None), &m(0.2, None)));
        assert!(!ModelSelection::Loss.prefers(&m(0.5, Some(1.0)), &m(0.1, Some(0.0))));
    }

    #[test]
    fn closed_loop_success_selects_and_the_loss_breaks_ties() {
        let m = |val_loss, rollout_success| BestModel {
            iteration: 0,
            val_loss,
            id_accuracy: Some(0.9),
            id_tasks: Some(32),
            rollout_success,
            rollout_shuffled_success: rollout_success.map(|_| 0.0),
        };
        let by = ModelSelection::Rollouts;
        assert!(by.prefers(&m(0.5, Some(0.8)), &m(0.1, Some(0.5))));
        assert!(!by.prefers(&m(0.1, Some(0.5)), &m(0.5, Some(0.8))));
        // Validated in closed loop beats not validated, whatever the losses.
        assert!(by.prefers(&m(0.9, Some(0.0)), &m(0.1, None)));
        assert!(!by.prefers(&m(0.1, None), &m(0.9, Some(0.0))));
        // Equal success, or neither validated: the lower loss.
        assert!(by.prefers(&m(0.1, Some(0.5)), &m(0.2, Some(0.5))));
        assert!(!by.prefers(&m(0.2, Some(0.5)), &m(0.1, Some(0.5))));
        assert!(by.prefers(&m(0.1, None), &m(0.2, None)));
        // The other rules ignore it.
        assert!(!ModelSelection::Identification.prefers(&m(0.5, Some(1.0)), &m(0.1, Some(0.0))));
    }

    #[test]
    fn the_margin_over_the_shuffled_control_selects_and_the_loss_breaks_ties() {
        let m = |val_loss, success: Option<f64>, shuffled: Option<f64>| BestModel {
            iteration: 0,
            val_loss,
            id_accuracy: None,
            id_tasks: None,
            rollout_success: success,
            rollout_shuffled_success: shuffled,
        };
        let by = ModelSelection::RolloutMargin;
        // Seed 1's stage 1 (fortieth session): 2/36 against 0/36 and 4/36 against 2/36 are
        // the same margin, and the lower loss keeps the first; `rollouts` keeps the second.
        let (two, four) = (2.0 / 36.0, 4.0 / 36.0);
        let identifies = m(0.0485, Some(two), Some(0.0));
        let follows_any_demo = m(0.0541, Some(four), Some(two));
        assert!(!by.prefers(&follows_any_demo, &identifies));
        assert!(by.prefers(&identifies, &follows_any_demo));
        assert!(ModelSelection::Rollouts.prefers(&follows_any_demo, &identifies));
        // A larger margin wins whatever the success and the loss.
        assert!(by.prefers(&m(0.5, Some(0.5), Some(0.1)), &m(0.1, Some(0.3), Some(0.0))));
        assert!(by.prefers(&m(0.5, Some(two), Some(0.0)), &m(0.1, Some(0.5), Some(0.5))));
        assert!(!by.prefers(&m(0.1, Some(0.5), Some(0.5)), &m(0.5, Some(two), Some(0.0))));
        // Validated in closed loop beats not validated, whatever the losses and margins.
        assert!(by.prefers(&m(0.9, Some(0.0), Some(0.5)), &m(0.1, None, None)));
        assert!(!by.prefers(&m(0.1, None, None), &m(0.9, Some(0.0), Some(0.5))));
        assert!(by.prefers(&m(0.1, None, None), &m(0.2, None, None)));
        // A checkpoint written before the shuffled rate was kept: its success still counts.
        assert!(by.prefers(&m(0.5, Some(0.2), Some(0.0)), &m(0.1, Some(0.1), None)));
        assert!(!by.prefers(&m(0.1, Some(0.1), None), &m(0.5, Some(0.2), None)));
        // The name in a config.
        let read = |text: &str| daml_core::parse_toml_config::<TrainConfig>(text, "t.toml");
        let parsed =
            read("select_by = \"rollout_margin\"\nrollouts = { every = 250 }\nval_every = 250\n")
                .unwrap();
        assert_eq!(parsed.select_by, by);
        parsed.validate().unwrap();
        let without = read("select_by = \"rollout_margin\"\n").unwrap();
        let e = without.validate().unwrap_err().to_string();
        assert!(
            e.contains("\"rollout_margin\"") && e.contains("rollouts.every"),
            "{e}"
        );
    }

    #[test]
    fn closed_loop_validation_starts_at_from_and_always_takes_the_last_iteration() {
        let every = |every, from| RolloutValidation {
            every,
            from,
            ..RolloutValidation::default()
        };
        let due =
            |v: &RolloutValidation| (1..=9_000).filter(|&d| v.due(d, 9_000)).collect::<Vec<_>>();
        assert_eq!(due(&every(0, 0)), Vec::<u64>::new());
        assert_eq!(due(&every(3_000, 0)), vec![3_000, 6_000, 9_000]);
        assert_eq!(
            due(&every(250, 7_750)),
            vec![7_750, 8_000, 8_250, 8_500, 8_750, 9_000]
        );
        // `from` need not be a multiple of `every`; the last iteration is validated even
        // when it comes before `from`.
        assert_eq!(due(&every(1_000, 7_500)), vec![8_000, 9_000]);
        assert_eq!(due(&every(1_000, 10_000)), vec![9_000]);
        // Left out of the serialised settings at its default, so old fingerprints hold.
        let json = serde_json::to_string(&every(250, 0)).unwrap();
        assert!(!json.contains("from"), "{json}");
        assert!(serde_json::to_string(&every(250, 7_750))
            .unwrap()
            .contains("\"from\":7750"));
    }
}
