//! The experiment runner of the paper's tables: an experiment crate (Table 1, ...) gives its
//! presets, scenes, paper numbers and caption through [`Experiment`]; the runner does the
//! rest, for every cell (column x row) of a preset. A table's columns are its scenes
//! (Table 1), or the preset's `[[columns]]` ([`ColumnConfig`], Table 2): evaluations of a
//! scene's model that differ only in their eval settings, so the cells of one row in the
//! columns of one scene share their dataset and meta-training run ([`CellPlan::run_name`],
//! [`CellPlan::run_fingerprint`]) and differ in their evaluation. For every cell:
//!
//! 1. generate the scene's dataset (cached in `OUT/data/<scene>-<hash of the data settings>`;
//!    an existing dataset is completed, not regenerated),
//! 2. meta-train (`OUT/runs/<scene>__<row>`; a killed run resumes from its checkpoint; once
//!    for all the columns of a scene),
//! 3. evaluate on the held-out objects (`OUT/runs/<scene>__<row>/eval`, or `eval-<column>`
//!    for a `[[columns]]` column),
//! 4. copy its learning curve to `OUT/curves/` and its rollout GIFs to `OUT/rollouts/`,
//! 5. record the cell in `OUT/cells/<column>__<row>.json` (a scene column's key is the
//!    scene) with a fingerprint of its settings
//!    (data, train and eval, the world revision and the backend); a finished cell with the
//!    same fingerprint is reused, so a killed run continues where it stopped,
//!
//! and writes the table as `OUT/<id>.json` and `OUT/<id>.md` ([`Experiment::ID`]).
//!
//! Every dataset the remaining cells need is made first; the training runs (each with the
//! evaluations of its cells) then run one after another, or [`RunOptions::jobs`] at a time,
//! each on one thread (bitwise the same results; runs with curriculum stages first, see
//! [`StageConfig`]).
//!
//! A row's learner is built by name from a learner registry (`daml_learners::builtin_learners`:
//! `daml`, `contextual`, `da-lstm`; or [`run_with`] with a user's own learners registered in
//! it). Rows whose learner is not registered are listed in the table as not implemented, with
//! the paper's number beside them and no measured value. Every row is evaluated with the same
//! controls (unadapted, shuffled, oracle) when the eval settings ask for them.
//!
//! The baselines share DAML's architecture: a row with `policy_from_daml = true` gets the
//! cell's resolved `train.daml.policy` table as its `learner_options.<learner>.policy` (under any
//! `[train.learner_options.<learner>]` table of the preset, which may change single fields
//! and sets the learner's own options: `hidden` of `contextual`, `lstm_hidden` of `da-lstm`).
//!
//! Config resolution: each cell's `data`, `train` and `eval` tables are the preset's base
//! tables, deep-merged with the scene's `[scene.<name>.*]` overrides (and a column's `eval`
//! overrides) and then the row's `loss`; the result is checked against the [`DataConfig`] and the pipeline's
//! `deny_unknown_fields` configs before anything runs.
//!
//! A preset file may build on another: `extends = "other.toml"` (a path relative to the
//! file) takes the other file's settings and deep-merges this file's on top, tables key by
//! key, any other value (arrays such as `[[rows]]` included) replacing the inherited one. So
//! a recipe that changes three settings of another is those three lines.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use daml_core::{Registry, WarmStartParts};
use daml_data::{generate, GenerateConfig, TaskLimits};
use daml_losses::LossConstructor;
use daml_nn::PatchBackend;
use daml_pipeline::{
    build_learner, builtin_learners, read_run_config, CpuBackend, EvalConfig, LearnerConstructor,
    TrainConfig, BUILTIN_LEARNERS,
};
use daml_render::Resolution;
use daml_sim::{SceneKind, SimConfig, SimSource, SimSourceConfig, TrainingTasks};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

mod cells;
mod error;
mod extends;
mod table;

pub use error::{Result, RunnerError};
pub use table::{CellResult, Table};

/// The data domains, re-exported for the experiment crates' presets and tests.
pub use daml_data::Domain as DataDomain;

/// What an experiment crate gives the runner: its presets, its scenes (the table's columns,
/// unless a preset gives `[[columns]]`), the paper's numbers and the table's caption. Implemented by a unit struct
/// (`#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]`) that names the experiment in
/// [`ExperimentConfig`] and [`Table`].
pub trait Experiment: std::fmt::Debug + Clone + PartialEq + 'static {
    /// Short name: the stem of the table's files (`OUT/<id>.json`, `OUT/<id>.md`) and the
    /// name of its configs in errors (`table1`).
    const ID: &'static str;
    /// The table's name in messages (`Table 1`).
    const NAME: &'static str;
    /// The shipped presets, `(name, TOML text)`, embedded with `include_str!`.
    const PRESETS: &'static [(&'static str, &'static str)];
    /// The scenes a preset may use, in the table's column order (`daml_sim::SceneKind` names).
    const SCENES: &'static [&'static str];
    /// The paper's number for a row key and column key (a scene, or a `[[columns]]` key), in
    /// percent.
    fn paper_number(row_key: &str, column: &str) -> Option<f64>;
    /// The paper's failure split for a row key and column key, `(task identification,
    /// control)` failures, printed beside the measured one (default: none, the paper gives
    /// no split).
    fn paper_failures(_row_key: &str, _column: &str) -> Option<(u32, u32)> {
        None
    }
    /// The first line of the markdown table (what is measured, under which preset and seed).
    fn caption(preset: &str, seed: u64) -> String;
    /// The domain of the conditioning demo that the caption describes (default
    /// `human-same-view`, Table 1's). A cell evaluated on another one (a config's
    /// `eval.domain`) is named under the table, so its caption does not mislead.
    fn caption_domain() -> DataDomain {
        DataDomain::HumanSameView
    }
}

/// Dataset settings of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// Image width (default 64).
    pub width: usize,
    /// Image height (default 64).
    pub height: usize,
    /// Robot demos per task and as many human demos (default 5).
    pub demos_per_task: u32,
    /// Training tasks (default `None`: one per training object of the library).
    pub train_tasks: Option<usize>,
    /// Validation tasks (default `None`: all).
    pub validation_tasks: Option<usize>,
    /// Held-out tasks recorded in the dataset (default `None`: all; evaluation records its
    /// own human demos, so these are only for inspection).
    pub held_out_tasks: Option<usize>,
    /// Human domains (default `[human-same-view]`: humans filmed from the robot's view).
    pub human_domains: Vec<DataDomain>,
    /// Base seed of the dataset (default 0).
    pub seed: u64,
    /// How the meta-training tasks are drawn (default `per_target`; `role_rotations`: every
    /// training scene with each of its objects as the target, see
    /// [`daml_sim::TrainingTasks`]). Left out of the serialised settings when the default, so
    /// dataset hashes and cell fingerprints made before the option existed stay valid.
    #[serde(skip_serializing_if = "TrainingTasks::is_per_target")]
    pub training_tasks: TrainingTasks,
    /// The robot whose demos are recorded (default `pr2`, teleoperated; `sawyer`:
    /// kinesthetic, see `daml_sim::SimSource`). Left out of the serialised settings when the
    /// default, so dataset hashes and cell fingerprints made before the option existed stay
    /// valid.
    #[serde(skip_serializing_if = "is_default_robot")]
    pub robot: String,
    /// Noise on the velocity the expert executes while recording the robot demos, m/s per
    /// axis (default 0; see [`SimConfig::expert_noise`]). Left out of the serialised settings
    /// when 0, so dataset hashes and cell fingerprints made before the option existed stay
    /// valid.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub expert_noise: f64,
    /// The expert's first task phases in which that noise applies (default `None`: every
    /// phase; see [`SimConfig::expert_noise_phases`]). Left out of the serialised settings
    /// when `None`, so earlier dataset hashes stay valid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expert_noise_phases: Option<usize>,
}

/// The robot of [`DataConfig::default`].
pub const DEFAULT_ROBOT: &str = "pr2";

fn is_default_robot(robot: &str) -> bool {
    robot == DEFAULT_ROBOT
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            width: 64,
            height: 64,
            demos_per_task: 5,
            train_tasks: None,
            validation_tasks: None,
            held_out_tasks: None,
            human_domains: vec![DataDomain::HumanSameView],
            seed: 0,
            training_tasks: TrainingTasks::PerTarget,
            robot: DEFAULT_ROBOT.into(),
            expert_noise: 0.0,
            expert_noise_phases: None,
        }
    }
}

/// One row of a table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowConfig {
    /// Short key (`daml-temporal`, `daml-linear`, `da-lstm`, `contextual`; used in paths and
    /// to find the paper's number).
    pub key: String,
    /// Label printed in the table.
    pub label: String,
    /// Learner name in the learner registry (`daml`, `contextual`, `da-lstm`, or a user's
    /// own).
    pub learner: String,
    /// Adaptation loss of the DAML rows (any registered loss).
    #[serde(default)]
    pub loss: Option<String>,
    /// Give the row's learner the cell's resolved `train.daml.policy` table as its
    /// `learner_options.<learner>.policy` (default false; set for the baselines, which share
    /// DAML's conv stack, soft-argmax and heads). Left out of the serialised row when false,
    /// so the fingerprints of cells made before the option existed stay valid.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub policy_from_daml: bool,
    /// A curriculum (`[[rows.stages]]`, default none): training runs made, in order, before
    /// the row's own, each warm-starting from the model the one before selected, and the
    /// row's run from the last one's (see [`StageConfig`]). Left out of the serialised row
    /// when empty, so the fingerprints of cells made before stages existed stay valid.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageConfig>,
}

/// A stage of a row's curriculum: a training run in `OUT/runs/<scene>__<key>-<hash>` with
/// the cell's train settings and the stage's overrides, made before the row's own run. A
/// stage after the first warm-starts from the one before (`TrainConfig::warm_start`), and
/// the row's run from the last stage, each taking what the stage before `passes` from its
/// selected model (`best.json`; `checkpoint.json` for a run without validation). A
/// `warm_start` in the cell's train settings is the first stage's. Stages are trained, not
/// evaluated; a finished stage is reused and a killed one resumes.
///
/// The hash is of the stage's dataset, resolved train settings and the stage it starts from,
/// so stages that are the same run in several rows (a `mil` stage before a temporal and a
/// linear row) are trained once, by the first row that needs them. With `--jobs`, runs with
/// stages start first, and a worker whose next run needs a stage another worker is
/// training starts a run that does not, if one is left; otherwise it waits for the stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageConfig {
    /// Short key (a plain name): in the stage's run folder. Unique among the row's stages
    /// that train in one scene; two stages of a row may share it when their `scenes` do
    /// not overlap (a `mil` stage whose settings differ between placing and
    /// pick-and-place).
    pub key: String,
    /// The scenes whose cells train the stage (default: every scene); in the others the row
    /// runs without it. Scene names of the experiment.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scenes: Vec<String>,
    /// The stage's adaptation loss (default: the row's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<String>,
    /// Overrides of the cell's train settings, deep-merged over them (default none), e.g.
    /// `{ iterations = 1000, sampler = { inner = "robot" } }`.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub train: toml::Table,
    /// What the next run takes from this stage's selected model (default `policy`;
    /// `policy_and_loss` also passes the learned loss, which the next run must share).
    #[serde(default, skip_serializing_if = "daml_core::is_default")]
    pub passes: WarmStartParts,
}

impl StageConfig {
    /// Whether the cells of `scene` train this stage ([`StageConfig::scenes`]).
    pub fn trains_in(&self, scene: &str) -> bool {
        self.scenes.is_empty() || self.scenes.iter().any(|s| s == scene)
    }
}

/// A stage of a cell's plan: its resolved train settings (without the warm start from the
/// stage before, which the runner sets, since it names a folder under the output folder).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StagePlan {
    /// The stage's key.
    pub key: String,
    /// Its train settings.
    pub train: TrainConfig,
    /// What the next run takes from it.
    pub passes: WarmStartParts,
}

/// Per-scene overrides, deep-merged into the base tables.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneOverrides {
    /// Overrides of [`DataConfig`].
    pub data: toml::Table,
    /// Overrides of the pipeline's `TrainConfig`.
    pub train: toml::Table,
    /// Overrides of the pipeline's `EvalConfig`.
    pub eval: toml::Table,
}

/// A column that is an evaluation variant of a scene's model (`[[columns]]` of a preset): the
/// cells of a row in the columns of one scene share their dataset and training run, and
/// differ only in the evaluation settings `eval`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnConfig {
    /// Short key (`seen-bg`; used in paths, cell names and to find the paper's number).
    pub key: String,
    /// Label printed in the table's header.
    pub label: String,
    /// The scene whose model the column evaluates (one of the preset's `scenes`).
    pub scene: String,
    /// Overrides of the pipeline's `EvalConfig`, deep-merged over the preset's `[eval]` and
    /// the scene's `[scene.<name>.eval]` (default: none).
    #[serde(default)]
    pub eval: toml::Table,
}

/// A preset of experiment `E`: its scenes, rows and the settings of every cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound = "")]
pub struct ExperimentConfig<E> {
    /// Preset name.
    pub preset: String,
    /// Seed of every training run (written into each run's config and the results).
    pub seed: u64,
    /// Scenes (columns), out of the experiment's [`Experiment::SCENES`].
    pub scenes: Vec<String>,
    /// Rows.
    pub rows: Vec<RowConfig>,
    /// Base dataset settings ([`DataConfig`]).
    #[serde(default)]
    pub data: toml::Table,
    /// Base meta-training settings (the pipeline's `TrainConfig`).
    #[serde(default)]
    pub train: toml::Table,
    /// Base evaluation settings (the pipeline's `EvalConfig`).
    #[serde(default)]
    pub eval: toml::Table,
    /// Per-scene overrides.
    #[serde(default)]
    pub scene: BTreeMap<String, SceneOverrides>,
    /// The table's columns when they are not its scenes (default: none, a column per scene):
    /// evaluations of the scenes' models ([`ColumnConfig`]). Left out of the written config
    /// when empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub columns: Vec<ColumnConfig>,
    /// The experiment (not part of the file).
    #[serde(skip)]
    pub experiment: PhantomData<fn() -> E>,
}

/// The fully resolved settings of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellPlan {
    /// Scene.
    pub scene: String,
    /// The `[[columns]]` key of the cell's column (`None`: the column is the scene). Left
    /// out of the serialised plan when `None`, so the fingerprints of scene columns' cells
    /// made before columns existed stay valid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub column: Option<String>,
    /// The row.
    pub row: RowConfig,
    /// Whether the row's learner is registered.
    pub implemented: bool,
    /// Dataset.
    pub data: DataConfig,
    /// Meta-training.
    pub train: TrainConfig,
    /// Evaluation.
    pub eval: EvalConfig,
    /// The row's curriculum, resolved ([`RowConfig::stages`]; empty without one).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StagePlan>,
}

impl CellPlan {
    /// The key of the cell's column: its `[[columns]]` key, or the scene.
    pub fn column_key(&self) -> &str {
        self.column.as_deref().unwrap_or(&self.scene)
    }

    /// `column__row`: the cell file's name (`scene__row` for a scene column).
    pub fn name(&self) -> String {
        format!("{}__{}", self.column_key(), self.row.key)
    }

    /// `scene__row`: the training run's folder, shared by the cells of the row in every
    /// column of the scene.
    pub fn run_name(&self) -> String {
        format!("{}__{}", self.scene, self.row.key)
    }

    /// The evaluation's output folder inside the run: `eval`, or `eval-<column>` for a
    /// `[[columns]]` column.
    pub fn eval_dir_name(&self) -> String {
        match &self.column {
            Some(c) => format!("eval-{c}"),
            None => "eval".into(),
        }
    }

    /// The cache key of the cell's training run: its scene, row, data and train settings,
    /// the world revision and the backend (not the eval settings: the columns of a scene
    /// share it).
    pub fn run_fingerprint(&self, backend: &str) -> Result<String> {
        let key = (
            &self.scene,
            &self.row,
            &self.data,
            &self.train,
            daml_sim::WORLD_REVISION,
            backend,
        );
        short_hash(&key, 8, "a run plan")
    }
}

fn plain_name(key: &str) -> bool {
    !key.is_empty()
        && key
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// For a row with `policy_from_daml` whose learner is not DAML: `learner_options.<learner>.policy` set to the
/// cell's resolved `daml.policy` table (the preset's base and scene overrides), so that a
/// baseline shares DAML's conv stack, soft-argmax, heads and sizes, scene by scene. It is
/// merged *under* the preset's own tables, so a preset's `[train.learner_options.<learner>.policy]`
/// still overrides single fields. Empty for DAML rows and when no `daml.policy` is given.
fn shared_policy(learner: &str, train: &[&toml::Table]) -> toml::Table {
    let mut merged = toml::Table::new();
    for t in train {
        merge(&mut merged, t);
    }
    let policy = merged
        .get("daml")
        .and_then(|d| d.get("policy"))
        .and_then(|p| p.as_table());
    let mut shared = toml::Table::new();
    if let (false, Some(policy)) = (learner == "daml", policy) {
        let mut options = toml::Table::new();
        options.insert("policy".into(), policy.clone().into());
        let mut by_name = toml::Table::new();
        by_name.insert(learner.into(), options.into());
        shared.insert("learner_options".into(), by_name.into());
    }
    shared
}

fn resolve<T: serde::de::DeserializeOwned>(
    tables: &[&toml::Table],
    what: &str,
    origin: &str,
) -> Result<T> {
    let mut t = toml::Table::new();
    for o in tables {
        merge(&mut t, o);
    }
    toml::Value::Table(t)
        .try_into()
        .map_err(|source| RunnerError::Toml {
            context: format!("{origin}: invalid {what} settings"),
            source: Box::new(source),
        })
}

/// The text of a file.
fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| RunnerError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn config_error(message: String) -> RunnerError {
    RunnerError::Config(message)
}

impl<E: Experiment> ExperimentConfig<E> {
    /// A shipped preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        let text = E::PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                let names: Vec<&str> = E::PRESETS.iter().map(|p| p.0).collect();
                config_error(format!(
                    "unknown {} preset '{name}' (available: {})",
                    E::ID,
                    names.join(", ")
                ))
            })?;
        Self::parse(text, &format!("preset {name}"))
    }

    /// Reads a preset file, resolving its `extends` chain (see the crate docs).
    pub fn from_file(path: &Path) -> Result<Self> {
        let origin = path.display().to_string();
        let text = read_text(path)?;
        match text.parse::<toml::Table>() {
            Ok(own) if own.contains_key(extends::EXTENDS) => {
                Self::from_table(extends::resolved_table(path, own)?, &origin)
            }
            // Parsed from the text, so that errors point at the line.
            _ => Self::parse(&text, &origin),
        }
    }

    /// Parses and checks a preset (against the built-in learners); `origin` names it in
    /// errors. `extends` is a key of preset files only ([`ExperimentConfig::from_file`]).
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let c: Self = toml::from_str(text).map_err(|source| RunnerError::Toml {
            context: format!("{origin}: invalid {} config", E::ID),
            source: Box::new(source),
        })?;
        c.plan(origin)?;
        Ok(c)
    }

    /// A preset from an `extends` chain's merged table.
    fn from_table(table: toml::Table, origin: &str) -> Result<Self> {
        let c: Self = toml::Value::Table(table)
            .try_into()
            .map_err(|source| RunnerError::Toml {
                context: format!("{origin}: invalid {} config", E::ID),
                source: Box::new(source),
            })?;
        c.plan(origin)?;
        Ok(c)
    }

    /// Keeps only the given scenes (columns), for example to run the pushing cells alone.
    pub fn only_scenes(mut self, scenes: &[String]) -> Result<Self> {
        for s in scenes {
            if !self.scenes.contains(s) {
                return Err(config_error(format!(
                    "scene '{s}' is not in preset {} ({})",
                    self.preset,
                    self.scenes.join(", ")
                )));
            }
        }
        self.scenes.retain(|s| scenes.contains(s));
        self.scene.retain(|k, _| scenes.contains(k));
        self.columns.retain(|c| scenes.contains(&c.scene));
        Ok(self)
    }

    /// Replaces the DAML rows by one DAML row with adaptation loss `loss`. It keeps the
    /// first DAML row's stages (named in its label): those without a loss of their own then
    /// use `loss` too.
    pub fn with_loss(mut self, loss: &str) -> Self {
        let stages = self
            .rows
            .iter()
            .find(|r| r.learner == "daml")
            .map(|r| r.stages.clone())
            .unwrap_or_default();
        self.rows.retain(|r| r.learner != "daml");
        let after = if stages.is_empty() {
            String::new()
        } else {
            // Stages of different scenes may share a key: each key is named once.
            let mut keys: Vec<&str> = Vec::new();
            for stage in &stages {
                if !keys.contains(&stage.key.as_str()) {
                    keys.push(&stage.key);
                }
            }
            format!(", after stages {}", keys.join(", "))
        };
        self.rows.push(RowConfig {
            key: format!("daml-{loss}"),
            label: format!("DAML, {loss} loss{after}"),
            learner: "daml".into(),
            loss: Some(loss.into()),
            policy_from_daml: false,
            stages,
        });
        self
    }

    /// Keeps only the rows of learner `learner` (`paper_repro table1 --learner`).
    pub fn only_learner(mut self, learner: &str) -> Result<Self> {
        self.rows.retain(|r| r.learner == learner);
        if self.rows.is_empty() {
            return Err(config_error(format!(
                "preset {} has no row with learner '{learner}'",
                self.preset
            )));
        }
        Ok(self)
    }

    /// Resolves every cell's settings, with the built-in learners as the implemented ones
    /// (errors name the preset and the section).
    pub fn plan(&self, origin: &str) -> Result<Vec<CellPlan>> {
        let learners: Vec<&str> = BUILTIN_LEARNERS.iter().map(|(name, _)| *name).collect();
        self.plan_with(origin, &learners)
    }

    /// Resolves every cell's settings; rows whose learner is in `learners` are implemented.
    pub fn plan_with(&self, origin: &str, learners: &[&str]) -> Result<Vec<CellPlan>> {
        if self.scenes.is_empty() || self.rows.is_empty() {
            return Err(config_error(format!(
                "{origin}: scenes and rows must not be empty"
            )));
        }
        for s in &self.scenes {
            if !E::SCENES.contains(&s.as_str()) {
                return Err(config_error(format!(
                    "{origin}: scene '{s}' is not a {} scene ({})",
                    E::NAME,
                    E::SCENES.join(", ")
                )));
            }
        }
        for k in self.scene.keys() {
            if !self.scenes.contains(k) {
                return Err(config_error(format!(
                    "{origin}: [scene.{k}] overrides a scene that is not in `scenes`"
                )));
            }
        }
        let mut keys = std::collections::BTreeSet::new();
        for r in &self.rows {
            if !keys.insert(&r.key) || !plain_name(&r.key) {
                return Err(config_error(format!(
                    "{origin}: row key '{}' is empty, repeated or not a plain name",
                    r.key
                )));
            }
        }
        for r in &self.rows {
            for stage in &r.stages {
                if let Some(s) = stage
                    .scenes
                    .iter()
                    .find(|s| !E::SCENES.contains(&s.as_str()))
                {
                    return Err(config_error(format!(
                        "{origin}: row {}, stage {}: scene '{s}' is not a {} scene ({})",
                        r.key,
                        stage.key,
                        E::NAME,
                        E::SCENES.join(", ")
                    )));
                }
            }
        }
        let mut keys = std::collections::BTreeSet::new();
        for c in &self.columns {
            if !keys.insert(&c.key) || !plain_name(&c.key) {
                return Err(config_error(format!(
                    "{origin}: column key '{}' is empty, repeated or not a plain name",
                    c.key
                )));
            }
            if !self.scenes.contains(&c.scene) {
                return Err(config_error(format!(
                    "{origin}: column '{}' evaluates scene '{}', which is not in `scenes`",
                    c.key, c.scene
                )));
            }
        }
        let empty = SceneOverrides::default();
        let no_overrides = toml::Table::new();
        // (column key, scene, the column's eval overrides): the scenes themselves, unless
        // the preset gives its columns.
        let columns: Vec<(Option<&str>, &String, &toml::Table)> = if self.columns.is_empty() {
            self.scenes
                .iter()
                .map(|s| (None, s, &no_overrides))
                .collect()
        } else {
            self.columns
                .iter()
                .map(|c| (Some(c.key.as_str()), &c.scene, &c.eval))
                .collect()
        };
        let mut plans = Vec::new();
        for (column, scene, column_eval) in columns {
            let o = self.scene.get(scene).unwrap_or(&empty);
            let data: DataConfig = resolve(&[&self.data, &o.data], "data", origin)?;
            let eval_origin = match column {
                Some(c) => format!("{origin}: column {c}"),
                None => origin.to_string(),
            };
            let eval: EvalConfig =
                resolve(&[&self.eval, &o.eval, column_eval], "eval", &eval_origin)?;
            for row in &self.rows {
                let mut row_t = toml::Table::new();
                row_t.insert("learner".into(), row.learner.clone().into());
                row_t.insert("seed".into(), toml::Value::Integer(self.seed as i64));
                if let Some(l) = &row.loss {
                    merge(&mut row_t, &loss_table(l));
                }
                let implemented = learners.contains(&row.learner.as_str());
                let shared = if row.policy_from_daml {
                    shared_policy(&row.learner, &[&self.train, &o.train])
                } else {
                    toml::Table::new()
                };
                let cell = format!("{origin}: scene {scene}, row {}", row.key);
                let base: [&toml::Table; 4] = [&shared, &self.train, &o.train, &row_t];
                let mut train = cell_train(&base, &[], row, implemented, &cell)?;
                let stages = stage_plans(&base, row, scene, implemented, &cell)?;
                if !stages.is_empty() {
                    // The runner sets it: the row's run starts from its last stage (a
                    // `warm_start` of the cell's settings is the first stage's).
                    train.warm_start = None;
                }
                // The cell's row names only the stages of its scene, so a stage added for
                // another scene leaves this cell's fingerprint as it was.
                let mut cell_row = row.clone();
                cell_row.stages.retain(|s| s.trains_in(scene));
                plans.push(CellPlan {
                    scene: scene.clone(),
                    column: column.map(str::to_string),
                    row: cell_row,
                    implemented,
                    data: data.clone(),
                    train,
                    eval: eval.clone(),
                    stages,
                });
            }
        }
        Ok(plans)
    }
}

/// The train table `{ daml = { loss = { name = loss } } }`.
fn loss_table(loss: &str) -> toml::Table {
    let mut name = toml::Table::new();
    name.insert("name".into(), loss.into());
    let mut daml = toml::Table::new();
    daml.insert("loss".into(), name.into());
    let mut train = toml::Table::new();
    train.insert("daml".into(), daml.into());
    train
}

/// A cell's (or a stage's) train settings: `base` and then `over` merged, with only the
/// row's learner's options kept, checked when the learner is registered.
fn cell_train(
    base: &[&toml::Table],
    over: &[&toml::Table],
    row: &RowConfig,
    implemented: bool,
    origin: &str,
) -> Result<TrainConfig> {
    let tables: Vec<&toml::Table> = base.iter().chain(over).copied().collect();
    let mut train: TrainConfig = resolve(&tables, "train", origin)?;
    // Only the row's own learner reads its entry: the others' are left out, so a DAML
    // cell's config (and its cache fingerprint) does not change when a preset configures
    // the baselines.
    train.learner_options.retain(|name, _| *name == row.learner);
    if implemented {
        train.validate().map_err(|source| RunnerError::Pipeline {
            context: origin.to_string(),
            source: Box::new(source),
        })?;
    }
    Ok(train)
}

/// The row's stages in `scene`, resolved over the cell's train tables `base` (see
/// [`StageConfig`]).
fn stage_plans(
    base: &[&toml::Table],
    row: &RowConfig,
    scene: &str,
    implemented: bool,
    cell: &str,
) -> Result<Vec<StagePlan>> {
    let mut keys = std::collections::BTreeSet::new();
    let mut plans: Vec<StagePlan> = Vec::with_capacity(row.stages.len());
    for stage in row.stages.iter().filter(|s| s.trains_in(scene)) {
        let origin = format!("{cell}, stage {}", stage.key);
        if !keys.insert(&stage.key) || !plain_name(&stage.key) {
            return Err(config_error(format!(
                "{cell}: stage key '{}' is empty, repeated or not a plain name",
                stage.key
            )));
        }
        if !plans.is_empty() && stage.train.contains_key("warm_start") {
            return Err(config_error(format!(
                "{origin}: a stage after the first warm-starts from the stage before; it must not set warm_start"
            )));
        }
        let loss_t = stage.loss.as_deref().map(loss_table).unwrap_or_default();
        let mut train = cell_train(base, &[&stage.train, &loss_t], row, implemented, &origin)?;
        if !plans.is_empty() {
            train.warm_start = None;
        }
        plans.push(StagePlan {
            key: stage.key.clone(),
            train,
            passes: stage.passes,
        });
    }
    Ok(plans)
}

/// Options of [`run`].
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Progress bars on stderr (shown only while one cell runs at a time).
    pub progress: bool,
    /// Cells meta-trained and evaluated at the same time (1: one after another). With more
    /// than one, each cell runs on one thread (its own rayon pool of one thread; also set
    /// `MATMUL_NUM_THREADS=1` before the process's first matrix product, as `paper_repro
    /// table1 --jobs` does, or the cells' matrix products share one pool of all cores). The
    /// results are bitwise those of a sequential run.
    pub jobs: usize,
}

/// Version of what a cached cell holds and how it was measured: bumped when a cell of the
/// same settings would come out differently (2: evaluation controls, per-episode choice, the
/// evidence-based misidentification rule), so older cells are recomputed.
const CELL_FORMAT: u32 = 2;

fn serialise_error(what: &'static str) -> impl FnOnce(serde_json::Error) -> RunnerError {
    move |e| RunnerError::Serialise {
        what,
        reason: e.to_string(),
    }
}

/// A cell's cache key: its plan (data, train and eval settings), the world revision, the
/// cell format and the backend that trains and evaluates it (runs on another backend are not
/// bitwise the same).
pub fn fingerprint(plan: &CellPlan, backend: &str) -> Result<String> {
    let key = (plan, daml_sim::WORLD_REVISION, CELL_FORMAT, backend);
    short_hash(&key, 8, "a cell plan")
}

/// The first `bytes` bytes of the SHA-256 of `value`'s JSON, in hex: the runner's cache keys.
fn short_hash(value: &impl Serialize, bytes: usize, what: &'static str) -> Result<String> {
    let json = serde_json::to_vec(value).map_err(serialise_error(what))?;
    let d = Sha256::digest(json);
    Ok(d.iter().take(bytes).map(|b| format!("{b:02x}")).collect())
}

/// The dataset folder of a scene, `OUT/data/<scene>-<hash>`: keyed by the data settings and
/// the world's revision, so a dataset the simulator would now generate differently is not
/// reused.
pub fn data_dir(out: &Path, scene: &str, data: &DataConfig) -> Result<PathBuf> {
    let h = short_hash(&(data, daml_sim::WORLD_REVISION), 4, "data settings")?;
    Ok(out.join("data").join(format!("{scene}-{h}")))
}

/// Where a cell's result is cached.
fn out_cell_path(out: &Path, name: &str) -> PathBuf {
    out.join("cells").join(format!("{name}.json"))
}

/// The cached result of a cell, when one with the plan's fingerprint exists.
fn cached_cell<B: PatchBackend>(
    cell_path: &Path,
    plan: &CellPlan,
    device: &B::Device,
) -> Result<Option<CellResult>> {
    let fp = fingerprint(plan, &B::name(device))?;
    Ok(std::fs::read(cell_path)
        .ok()
        .and_then(|bytes| serde_json::from_slice::<CellResult>(&bytes).ok())
        .filter(|c| c.fingerprint == fp))
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    daml_data::hash::write_atomic(path, bytes).map_err(|source| RunnerError::Data {
        context: format!("writing {}", path.display()),
        source: Box::new(source),
    })
}

/// Generates (or completes) a scene's dataset; returns its directory.
pub fn ensure_dataset(
    out: &Path,
    scene: &str,
    data: &DataConfig,
    progress: bool,
) -> Result<PathBuf> {
    let dir = data_dir(out, scene, data)?;
    let sim_error = |source| RunnerError::Sim {
        context: format!("the {scene} dataset"),
        source: Box::new(source),
    };
    let source = SimSource::new(SimSourceConfig {
        scene: SceneKind::parse(scene).map_err(sim_error)?,
        robot: data.robot.clone(),
        sim: SimConfig {
            resolution: Resolution {
                width: data.width,
                height: data.height,
            },
            expert_noise: data.expert_noise,
            expert_noise_phases: data.expert_noise_phases,
            ..SimConfig::default()
        },
        human_domains: Some(data.human_domains.clone()),
        training_tasks: data.training_tasks,
        ..Default::default()
    })
    .map_err(sim_error)?;
    let config = GenerateConfig {
        seed: data.seed,
        demos_per_task: data.demos_per_task,
        tasks: TaskLimits {
            train: data.train_tasks,
            validation: data.validation_tasks,
            held_out: data.held_out_tasks,
        },
        human_domains: data.human_domains.clone(),
        progress,
    };
    let report = generate(&source, &config, &dir).map_err(|source| RunnerError::Data {
        context: format!("generating the {scene} dataset in {}", dir.display()),
        source: Box::new(source),
    })?;
    if !report.failures.is_empty() {
        let first = report.failures[0].to_string();
        return Err(config_error(format!(
            "{}: {} demos could not be generated (first: {first}); rerun to retry",
            dir.display(),
            report.failures.len()
        )));
    }
    if report.written > 0 {
        eprintln!(
            "  data: {} demos written, {} kept, {:.0} frames/s -> {}",
            report.written,
            report.skipped,
            report.frames_per_second(),
            dir.display()
        );
    }
    Ok(dir)
}

/// Runs (or completes) the table with the built-in adaptation losses on the CPU backend.
pub fn run<E: Experiment>(config: &ExperimentConfig<E>, options: &RunOptions) -> Result<Table<E>> {
    run_on::<CpuBackend, E>(config, options)
}

/// Runs (or completes) the table with the built-in adaptation losses on backend `B`
/// (its default device), for example `daml_pipeline::WgpuBackend` (`paper_repro table1
/// --backend wgpu`). A cell is reused only by a run on the backend that made it.
pub fn run_on<B: PatchBackend, E: Experiment>(
    config: &ExperimentConfig<E>,
    options: &RunOptions,
) -> Result<Table<E>> {
    run_with_losses(config, options, &daml_losses::builtin_losses::<B>())
}

/// Runs (or completes) the table with the built-in learners, building DAML's adaptation
/// losses from `losses` (the built-in registry plus a user's own; see CONTRIBUTING.md); the
/// backend is the registry's, on its default device.
pub fn run_with_losses<B: PatchBackend, E: Experiment>(
    config: &ExperimentConfig<E>,
    options: &RunOptions,
    losses: &Registry<LossConstructor<B>>,
) -> Result<Table<E>> {
    run_with(config, options, &builtin_learners::<B>(), losses)
}

/// Runs (or completes) the table with the learners of `learners` (the built-in registry
/// plus a user's own; a row whose learner is not registered is listed as not implemented)
/// and the adaptation losses of `losses`; the backend is the registries', on its default
/// device. A cell's learner is built from its options (fitted to the cell's dataset) before
/// its meta-training starts, so a bad option or an unknown loss stops the table there, with
/// the cell named; before anything runs, the learner of every finished cell that would be
/// reused is rebuilt from its run's resolved config, so a table is never completed from
/// cells whose learner or loss is not registered.
pub fn run_with<B: PatchBackend, E: Experiment>(
    config: &ExperimentConfig<E>,
    options: &RunOptions,
    learners: &Registry<LearnerConstructor<B>>,
    losses: &Registry<LossConstructor<B>>,
) -> Result<Table<E>> {
    let plans = config.plan_with(&format!("preset {}", config.preset), &learners.names())?;
    let device = B::Device::default();
    for plan in plans.iter().filter(|p| p.implemented) {
        let name = plan.name();
        if cached_cell::<B>(out_cell_path(&options.out, &name).as_path(), plan, &device)?.is_some()
        {
            let run_dir = options.out.join("runs").join(plan.run_name());
            let resolved = read_run_config(&run_dir).map_err(|source| RunnerError::Pipeline {
                context: format!("finished cell {name}: reading its run config"),
                source: Box::new(source),
            })?;
            build_learner(&resolved, None, learners, losses, &device).map_err(|source| {
                RunnerError::Pipeline {
                    context: format!(
                        "finished cell {name} (learner '{}'): its learner cannot be rebuilt",
                        plan.row.learner
                    ),
                    source: Box::new(source),
                }
            })?;
        }
    }
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(|source| RunnerError::Io {
        path: out.clone(),
        source,
    })?;
    let config_text = toml::to_string(config).map_err(|e| RunnerError::Serialise {
        what: "the config",
        reason: e.to_string(),
    })?;
    write_atomic(&out.join("config.toml"), config_text.as_bytes())?;
    let mut table = Table::<E> {
        preset: config.preset.clone(),
        seed: config.seed,
        scenes: config.scenes.clone(),
        columns: config
            .columns
            .iter()
            .map(|c| (c.key.clone(), c.label.clone()))
            .collect(),
        rows: config
            .rows
            .iter()
            .map(|r| (r.key.clone(), r.label.clone()))
            .collect(),
        cells: Vec::new(),
        experiment: PhantomData,
    };
    // Finished and unimplemented cells first; the others are run below, at most
    // `options.jobs` at a time, after every dataset they need exists.
    let mut slots: Vec<Option<CellResult>> = Vec::with_capacity(plans.len());
    let mut todo = Vec::new();
    for (i, plan) in plans.iter().enumerate() {
        let name = plan.name();
        let fp = fingerprint(plan, &B::name(&device))?;
        let cell_path = out_cell_path(out, &name);
        let paper = E::paper_number(&plan.row.key, plan.column_key());
        let header = format!(
            "[{}/{}] {} / {}",
            i + 1,
            plans.len(),
            plan.column_key(),
            plan.row.label
        );
        if !plan.implemented {
            eprintln!(
                "{header}\n  learner '{}' is not registered",
                plan.row.learner
            );
            slots.push(Some(CellResult {
                scene: plan.scene.clone(),
                column: plan.column.clone(),
                row: plan.row.key.clone(),
                label: plan.row.label.clone(),
                status: "not-implemented".into(),
                success_percent: None,
                counts: None,
                controls: BTreeMap::new(),
                paper_percent: paper,
                iterations: None,
                selected: None,
                seconds: None,
                run_dir: None,
                fingerprint: fp,
                eval: None,
            }));
            continue;
        }
        if let Some(c) = cached_cell::<B>(&cell_path, plan, &device)? {
            eprintln!(
                "{header}\n  finished earlier: {:.1}%",
                c.success_percent.unwrap_or(f64::NAN)
            );
            slots.push(Some(c));
            continue;
        }
        slots.push(None);
        let cell = cells::PendingCell {
            slot: i,
            header,
            name,
            plan,
            fingerprint: fp,
            paper,
        };
        // The cells of one scene and row share their training run (the columns of a scene
        // differ only in their eval settings).
        let run_name = plan.run_name();
        match todo
            .iter_mut()
            .find(|r: &&mut cells::PendingRun<'_>| r.name == run_name)
        {
            Some(run) => {
                let first = run.cells[0].plan;
                if (&first.data, &first.train, &first.stages)
                    != (&plan.data, &plan.train, &plan.stages)
                {
                    return Err(config_error(format!(
                        "cells {} and {} share the run {run_name} but not its data, train settings and stages",
                        run.cells[0].name, cell.name
                    )));
                }
                run.cells.push(cell);
            }
            None => todo.push(cells::PendingRun {
                name: run_name,
                data_dir: PathBuf::new(),
                cells: vec![cell],
            }),
        }
    }
    for run in &mut todo {
        let plan = run.cells[0].plan;
        run.data_dir = ensure_dataset(out, &plan.scene, &plan.data, options.progress)?;
    }
    let finished = cells::run_cells(
        &todo,
        &cells::CellContext {
            out,
            progress: options.progress,
            learners,
            losses,
            stage_locks: std::sync::Mutex::default(),
        },
        options.jobs,
    )?;
    for (run, results) in todo.iter().zip(finished) {
        for (cell, result) in run.cells.iter().zip(results) {
            slots[cell.slot] = Some(result);
        }
    }
    table.cells = slots.into_iter().flatten().collect();
    write_atomic(
        &out.join(format!("{}.json", E::ID)),
        &serde_json::to_vec_pretty(&table).map_err(serialise_error("the table"))?,
    )?;
    write_atomic(
        &out.join(format!("{}.md", E::ID)),
        table.markdown().as_bytes(),
    )?;
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use daml_pipeline::ConditionSummary;
    use daml_sim::OutcomeCounts;

    /// A two-scene experiment with one paper number.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
    struct Toy;

    impl Experiment for Toy {
        const ID: &'static str = "toy";
        const NAME: &'static str = "Toy table";
        const PRESETS: &'static [(&'static str, &'static str)] = &[(
            "tiny",
            "preset = \"tiny\"\nseed = 3\nscenes = [\"pushing\"]\n\n[[rows]]\nkey = \"daml-temporal\"\nlabel = \"DAML\"\nlearner = \"daml\"\nloss = \"temporal\"\n\n[data]\nwidth = 32\n",
        )];
        const SCENES: &'static [&'static str] = &["placing", "pushing"];

        fn paper_number(row_key: &str, scene: &str) -> Option<f64> {
            match (row_key, scene) {
                ("daml-temporal", "pushing") => Some(88.9),
                ("da-lstm", _) => Some(33.3),
                _ => None,
            }
        }

        fn caption(preset: &str, seed: u64) -> String {
            format!("Toy (preset `{preset}`, seed {seed})")
        }
    }

    fn counts(episodes: usize, success: usize, misidentified_task: usize) -> OutcomeCounts {
        OutcomeCounts {
            episodes,
            success,
            misidentified_task,
            control_failure: episodes - success - misidentified_task,
        }
    }

    fn measured(counts: OutcomeCounts, controls: BTreeMap<String, ConditionSummary>) -> CellResult {
        CellResult {
            scene: "pushing".into(),
            column: None,
            row: "daml-temporal".into(),
            label: "DAML, temporal loss".into(),
            status: "measured".into(),
            success_percent: Some(100.0 * counts.success_rate()),
            counts: Some(counts),
            controls,
            paper_percent: Some(88.9),
            iterations: Some(1),
            selected: None,
            seconds: None,
            run_dir: None,
            fingerprint: String::new(),
            eval: None,
        }
    }

    #[test]
    fn a_preset_file_extends_another_and_is_checked_as_a_whole() {
        let dir =
            std::env::temp_dir().join(format!("daml-runner-from-file-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("base.toml"), Toy::PRESETS[0].1).unwrap();
        std::fs::write(
            dir.join("child.toml"),
            "extends = \"base.toml\"\nseed = 9\n[data]\nheight = 16\n",
        )
        .unwrap();
        let c = ExperimentConfig::<Toy>::from_file(&dir.join("child.toml")).unwrap();
        assert_eq!((c.seed, c.rows.len()), (9, 1));
        assert_eq!(c.data["width"].as_integer(), Some(32));
        assert_eq!(c.data["height"].as_integer(), Some(16));
        std::fs::write(dir.join("bad.toml"), "extends = \"base.toml\"\nsed = 9\n").unwrap();
        let e = ExperimentConfig::<Toy>::from_file(&dir.join("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml") && e.contains("sed"), "{e}");
    }

    #[test]
    fn presets_resolve_and_are_checked_against_the_experiment() {
        let c = ExperimentConfig::<Toy>::preset("tiny").unwrap();
        let plans = c.plan("tiny").unwrap();
        assert_eq!(plans.len(), 1);
        assert_eq!((plans[0].data.width, plans[0].train.seed), (32, 3));
        assert_eq!(plans[0].name(), "pushing__daml-temporal");
        let e = ExperimentConfig::<Toy>::preset("huge")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown toy preset 'huge'") && e.contains("tiny"),
            "{e}"
        );
        let text = Toy::PRESETS[0].1.replace("\"pushing\"", "\"pick-place\"");
        let e = ExperimentConfig::<Toy>::parse(&text, "p.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("not a Toy table scene (placing, pushing)"),
            "{e}"
        );
        let text = Toy::PRESETS[0].1.replace("width", "widht");
        let e = ExperimentConfig::<Toy>::parse(&text, "w.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("w.toml: invalid data settings") && e.contains("widht"),
            "{e}"
        );
        // The experiment marker is not part of the file.
        let back: ExperimentConfig<Toy> = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn a_rows_stages_resolve_over_its_cells_settings() {
        let text = "preset = \"tiny\"\nseed = 3\nscenes = [\"pushing\"]\n\n\
            [[rows]]\nkey = \"daml-temporal\"\nlabel = \"DAML\"\nlearner = \"daml\"\nloss = \"temporal\"\n\n\
            [[rows.stages]]\nkey = \"mil\"\nloss = \"bc\"\ntrain = { iterations = 7, sampler = { inner = \"robot\" } }\n\n\
            [[rows.stages]]\nkey = \"robot-video\"\npasses = \"policy_and_loss\"\ntrain = { sampler = { inner = \"robot\" } }\n\n\
            [train]\niterations = 5\n";
        let c = ExperimentConfig::<Toy>::parse(text, "s.toml").unwrap();
        let plan = &c.plan("s.toml").unwrap()[0];
        let stages: Vec<_> = plan
            .stages
            .iter()
            .map(|s| {
                (
                    s.key.as_str(),
                    s.train.iterations,
                    s.train.daml.loss.name.as_str(),
                    s.train.sampler.inner,
                    s.passes,
                )
            })
            .collect();
        use daml_data::InnerDemo;
        assert_eq!(
            stages,
            [
                ("mil", 7, "bc", InnerDemo::Robot, WarmStartParts::Policy),
                (
                    "robot-video",
                    5,
                    "temporal",
                    InnerDemo::Robot,
                    WarmStartParts::PolicyAndLoss
                ),
            ]
        );
        // The row's own run keeps the cell's settings.
        assert_eq!(plan.train.sampler.inner, InnerDemo::Human);
        assert_eq!(plan.train.iterations, 5);
        // `--loss` keeps the stages; those without a loss follow the new one.
        let linear = c.clone().with_loss("linear");
        assert_eq!(
            linear.rows[0].label,
            "DAML, linear loss, after stages mil, robot-video"
        );
        let plan = &linear.plan("s.toml").unwrap()[0];
        assert_eq!(plan.stages[0].train.daml.loss.name, "bc");
        assert_eq!(plan.stages[1].train.daml.loss.name, "linear");
        // Stage keys are plain and unique, and only the first stage may set a warm start.
        for (bad, says) in [
            (
                text.replace("\"robot-video\"", "\"mil\""),
                "stage key 'mil'",
            ),
            (
                text.replace(
                    "passes = \"policy_and_loss\"\ntrain = {",
                    "passes = \"policy_and_loss\"\ntrain = { warm_start = \"x.json\",",
                ),
                "must not set warm_start",
            ),
            (text.replace("passes", "pases"), "pases"),
        ] {
            let e = ExperimentConfig::<Toy>::parse(&bad, "s.toml")
                .and_then(|c| c.plan("s.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(says), "{e}");
        }
        // The cell's warm start is the first stage's; the runner sets the others'.
        let warm = text.replace(
            "iterations = 5\n",
            "iterations = 5\nwarm_start = \"x.json\"\n",
        );
        let plan = &ExperimentConfig::<Toy>::parse(&warm, "s.toml")
            .unwrap()
            .plan("s.toml")
            .unwrap()[0];
        assert!(plan.stages[0].train.warm_start.is_some());
        assert!(plan.stages[1].train.warm_start.is_none());
        assert!(plan.train.warm_start.is_none());
        // A stage limited to other scenes is not part of this scene's curriculum (the
        // warm-start rule counts the stages the cell trains); a scene the experiment does
        // not have is refused.
        let placing_only =
            warm.replace("key = \"mil\"\n", "key = \"mil\"\nscenes = [\"placing\"]\n");
        let plan = &ExperimentConfig::<Toy>::parse(&placing_only, "s.toml")
            .unwrap()
            .plan("s.toml")
            .unwrap()[0];
        let keys: Vec<&str> = plan.stages.iter().map(|s| s.key.as_str()).collect();
        assert_eq!(keys, ["robot-video"]);
        assert!(plan.stages[0].train.warm_start.is_some());
        let e = ExperimentConfig::<Toy>::parse(
            &placing_only.replace("[\"placing\"]", "[\"plaing\"]"),
            "s.toml",
        )
        .and_then(|c| c.plan("s.toml"))
        .unwrap_err()
        .to_string();
        assert!(e.contains("stage mil: scene 'plaing'"), "{e}");
        // Two stages may share a key when they train in different scenes: each scene's
        // cell trains its own.
        let per_scene = text
            .replace(
                "scenes = [\"pushing\"]",
                "scenes = [\"placing\", \"pushing\"]",
            )
            .replace(
                "[[rows.stages]]\nkey = \"mil\"\n",
                "[[rows.stages]]\nkey = \"mil\"\nscenes = [\"placing\"]\n",
            )
            .replace(
                "[[rows.stages]]\nkey = \"robot-video\"",
                "[[rows.stages]]\nkey = \"mil\"\nscenes = [\"pushing\"]\nloss = \"bc\"\n\
                 train = { iterations = 9, sampler = { inner = \"robot\" } }\n\n\
                 [[rows.stages]]\nkey = \"robot-video\"",
            );
        let per_scene_config = ExperimentConfig::<Toy>::parse(&per_scene, "s.toml").unwrap();
        let plans = per_scene_config.plan("s.toml").unwrap();
        let mil: Vec<(&str, u64, usize)> = plans
            .iter()
            .map(|p| {
                (
                    p.scene.as_str(),
                    p.stages[0].train.iterations,
                    p.stages.len(),
                )
            })
            .collect();
        assert_eq!(mil, [("placing", 7, 2), ("pushing", 9, 2)]);
        let temporal = per_scene_config.with_loss("temporal");
        assert_eq!(
            temporal.rows[0].label,
            "DAML, temporal loss, after stages mil, robot-video"
        );
        let e = ExperimentConfig::<Toy>::parse(
            &per_scene.replace("scenes = [\"pushing\"]\nloss", "loss"),
            "s.toml",
        )
        .and_then(|c| c.plan("s.toml"))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("stage key 'mil'") && e.contains("repeated"),
            "{e}"
        );
        // A row without stages serialises as before (cell fingerprints stay valid).
        let plain = ExperimentConfig::<Toy>::preset("tiny")
            .unwrap()
            .plan("tiny")
            .unwrap();
        assert!(!serde_json::to_string(&plain[0]).unwrap().contains("stages"));
    }

    #[test]
    fn columns_are_evaluations_of_one_run() {
        let base = Toy::PRESETS[0].1;
        // Scene columns: the plan serialises as before columns existed.
        let plain = ExperimentConfig::<Toy>::preset("tiny").unwrap();
        let plan = &plain.plan("tiny").unwrap()[0];
        assert_eq!(
            (plan.column_key(), plan.eval_dir_name().as_str()),
            ("pushing", "eval")
        );
        assert!(!serde_json::to_string(plan).unwrap().contains("column"));
        assert!(!toml::to_string(&plain).unwrap().contains("columns"));
        let text = format!(
            "{base}\n[eval]\ndomain = \"human-other-room\"\n\n[[columns]]\nkey = \"seen-bg\"\nlabel = \"seen bg\"\nscene = \"pushing\"\neval = {{ background = \"seen\" }}\n\n[[columns]]\nkey = \"novel-bg-1\"\nlabel = \"novel bg 1\"\nscene = \"pushing\"\neval = {{ background = \"novel-1\", trials = 2 }}\n"
        );
        let c = ExperimentConfig::<Toy>::parse(&text, "c.toml").unwrap();
        let plans = c.plan("c").unwrap();
        assert_eq!(plans.len(), 2);
        let (a, b) = (&plans[0], &plans[1]);
        assert_eq!(
            (a.name(), b.name()),
            (
                "seen-bg__daml-temporal".to_string(),
                "novel-bg-1__daml-temporal".to_string()
            )
        );
        assert_eq!(a.run_name(), b.run_name());
        assert_eq!(
            a.run_fingerprint("x").unwrap(),
            b.run_fingerprint("x").unwrap()
        );
        assert_ne!(fingerprint(a, "x").unwrap(), fingerprint(b, "x").unwrap());
        assert_eq!((a.eval.trials, b.eval.trials), (3, 2));
        assert_eq!(b.eval_dir_name(), "eval-novel-bg-1");
        // A column of a scene that is not in `scenes`, or a repeated key, is refused.
        let e = ExperimentConfig::<Toy>::parse(
            &text.replace(
                "scene = \"pushing\"\neval = { background = \"seen\"",
                "scene = \"placing\"\neval = { background = \"seen\"",
            ),
            "d.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("column 'seen-bg' evaluates scene 'placing'"),
            "{e}"
        );
        let e = ExperimentConfig::<Toy>::parse(
            &text.replace("novel-bg-1\"\nlabel", "seen-bg\"\nlabel"),
            "r.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("column key 'seen-bg'"), "{e}");
        // The table's header has the columns' labels, its cells are found by column key.
        let mut cell = measured(counts(3, 1, 1), BTreeMap::new());
        cell.column = Some("novel-bg-1".into());
        let t = Table::<Toy> {
            preset: "x".into(),
            seed: 0,
            scenes: vec!["pushing".into()],
            columns: vec![
                ("seen-bg".into(), "seen bg".into()),
                ("novel-bg-1".into(), "novel bg 1".into()),
            ],
            rows: vec![("daml-temporal".into(), "DAML".into())],
            cells: vec![cell],
            experiment: PhantomData,
        };
        let md = t.markdown();
        assert!(md.contains("| method | seen bg | novel bg 1 |"), "{md}");
        assert!(
            md.contains("| DAML | not run (paper: n/a) | 33.3% 1/3"),
            "{md}"
        );
        assert!(
            md.contains(
                "novel bg 1 / DAML, temporal loss: 1 misidentified task, 1 control failure"
            ),
            "{md}"
        );
        assert!(t.cell("novel-bg-1", "daml-temporal").is_some());
        assert!(t.cell("pushing", "daml-temporal").is_none());
    }

    #[test]
    fn the_robot_is_a_data_setting_left_out_at_its_default() {
        let default = DataConfig::default();
        assert_eq!(default.robot, "pr2");
        let json = serde_json::to_string(&default).unwrap();
        assert!(!json.contains("robot"), "{json}");
        let sawyer: DataConfig = toml::from_str("robot = \"sawyer\"").unwrap();
        assert!(serde_json::to_string(&sawyer)
            .unwrap()
            .contains("\"robot\":\"sawyer\""));
        let out = Path::new("out");
        assert_ne!(
            data_dir(out, "placing", &default).unwrap(),
            data_dir(out, "placing", &sawyer).unwrap()
        );
        assert!(toml::from_str::<DataConfig>("robott = \"pr2\"").is_err());
    }

    #[test]
    fn markdown_has_every_cell_and_the_paper_numbers() {
        let t = Table::<Toy> {
            preset: "x".into(),
            seed: 0,
            scenes: Toy::SCENES.iter().map(|s| s.to_string()).collect(),
            columns: Vec::new(),
            rows: vec![
                ("da-lstm".into(), "DA-LSTM".into()),
                ("daml-temporal".into(), "DAML, temporal loss".into()),
            ],
            cells: vec![measured(counts(4, 2, 1), BTreeMap::new())],
            experiment: PhantomData,
        };
        let md = t.markdown();
        assert!(md.starts_with("Toy (preset `x`, seed 0)\n\n| method | placing | pushing |\n"));
        assert!(
            md.contains("50.0% 2/4 (1 misidentified, 1 control) (paper 88.9%)"),
            "{md}"
        );
        assert!(md.contains("not run (paper 33.3%)"), "{md}");
        assert!(md.contains("not run (paper: n/a)"), "{md}");
        assert_eq!(md.lines().filter(|l| l.starts_with("| ")).count(), 3);
        assert!(!md.contains("Conditioning demo"), "{md}");
    }

    /// A table of one pushing cell in the DAML temporal row.
    fn pushing_table(cell: CellResult) -> Table<Toy> {
        Table::<Toy> {
            preset: "x".into(),
            seed: 0,
            scenes: vec!["pushing".into()],
            columns: Vec::new(),
            rows: vec![("daml-temporal".into(), "DAML, temporal loss".into())],
            cells: vec![cell],
            experiment: PhantomData,
        }
    }

    #[test]
    fn markdown_names_a_conditioning_demo_other_than_the_captions() {
        let evaluated = |domain| {
            let mut cell = measured(counts(4, 2, 1), BTreeMap::new());
            cell.eval = Some(daml_pipeline::EvalSummary {
                scene: "pushing".into(),
                robot: "pr2".into(),
                run_dir: "r".into(),
                checkpoint: "best".into(),
                iteration: 1,
                config: daml_pipeline::EvalConfig {
                    domain,
                    ..Default::default()
                },
                tasks: 2,
                counts: counts(4, 2, 1),
                success_rate: 0.5,
                controls: BTreeMap::new(),
            });
            pushing_table(cell).markdown()
        };
        assert!(!evaluated(DataDomain::HumanSameView).contains("Conditioning demo"));
        let md = evaluated(DataDomain::Robot);
        assert!(
            md.contains(
                "Conditioning demo other than the caption's (human-same-view): pushing / DAML, temporal loss: robot\n"
            ),
            "{md}"
        );
    }

    #[test]
    fn markdown_prints_the_controls_beside_the_main_number() {
        let summary = |n: OutcomeCounts, chosen, chosen_target| ConditionSummary {
            counts: n,
            success_rate: n.success_rate(),
            chosen,
            chosen_target,
            chosen_target_rate: (chosen > 0).then(|| chosen_target as f64 / chosen as f64),
            ..ConditionSummary::default()
        };
        let paired = |s: ConditionSummary, paired, same| ConditionSummary {
            paired_with_adapted: paired,
            same_choice_as_adapted: same,
            ..s
        };
        let adapted = counts(24, 15, 3);
        let controls: BTreeMap<String, ConditionSummary> = [
            ("adapted", summary(adapted, 20, 17)),
            (
                "unadapted",
                paired(summary(counts(24, 10, 4), 16, 8), 14, 9),
            ),
            ("shuffled", paired(summary(counts(24, 2, 18), 22, 3), 19, 2)),
            ("oracle", summary(counts(24, 18, 1), 0, 0)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        let t = pushing_table(measured(adapted, controls));
        let md = t.markdown();
        assert!(
            md.contains(
                "62.5% 15/24 (shuffled 8.3%, unadapted 41.7%, oracle 75.0%; 3 misidentified, 6 control) (paper 88.9%)"
            ),
            "{md}"
        );
        assert!(
            md.contains(
                "pushing / DAML, temporal loss: adapted 85%, unadapted 50%, shuffled 14%, oracle -"
            ),
            "{md}"
        );
        assert!(
            md.contains("pushing / DAML, temporal loss: unadapted 9/14, shuffled 2/19\n"),
            "{md}"
        );
        // No grasping scene, no line on reaching the item.
        assert!(!md.contains("within 3.5 cm of the item"), "{md}");
        // The controls survive a round trip through the table's JSON.
        let back: Table<Toy> = serde_json::from_str(&serde_json::to_string(&t).unwrap()).unwrap();
        assert_eq!(back, t);

        // Pick-and-place cells say in how many episodes the arm reached the item.
        let mut grasping = t;
        for (k, n) in [("adapted", 6), ("unadapted", 0)] {
            grasping.cells[0].controls.get_mut(k).unwrap().reached_item = Some(n);
        }
        let md = grasping.markdown();
        assert!(
            md.contains(
                "before any grasp (the grasp radius; in the other episodes the arm never reached the item): pushing / DAML, temporal loss: adapted 6/24, unadapted 0/24\n"
            ),
            "{md}"
        );
    }

    #[test]
    fn a_worker_starts_a_run_that_waits_on_no_stage() {
        let stages =
            "[[rows.stages]]\nkey = \"mil\"\nloss = \"bc\"\ntrain = { iterations = 7 }\n\n";
        let text = format!(
            "preset = \"tiny\"\nseed = 3\nscenes = [\"pushing\"]\n\n\
            [[rows]]\nkey = \"contextual\"\nlabel = \"C\"\nlearner = \"contextual\"\n\n\
            [[rows]]\nkey = \"daml-linear\"\nlabel = \"L\"\nlearner = \"daml\"\nloss = \"linear\"\n\n{stages}\
            [[rows]]\nkey = \"daml-temporal\"\nlabel = \"T\"\nlearner = \"daml\"\nloss = \"temporal\"\n\n{stages}"
        );
        let c = ExperimentConfig::<Toy>::parse(&text, "s.toml").unwrap();
        let plans = c.plan("s.toml").unwrap();
        let runs: Vec<cells::PendingRun<'_>> = plans
            .iter()
            .enumerate()
            .map(|(slot, plan)| cells::PendingRun {
                name: plan.name(),
                data_dir: PathBuf::from("data/pushing-0"),
                cells: vec![cells::PendingCell {
                    slot,
                    header: String::new(),
                    name: plan.name(),
                    plan,
                    fingerprint: String::new(),
                    paper: None,
                }],
            })
            .collect();
        let (learners, losses) = (
            builtin_learners::<CpuBackend>(),
            daml_losses::builtin_losses::<CpuBackend>(),
        );
        let ctx = cells::CellContext {
            out: Path::new("out"),
            progress: false,
            learners: &learners,
            losses: &losses,
            stage_locks: std::sync::Mutex::default(),
        };
        // The two DAML rows share their stage's folder.
        let names: Vec<_> = runs
            .iter()
            .map(|r| cells::stage_run_names(r.cells[0].plan, &r.data_dir).unwrap())
            .collect();
        assert!(names[0].is_empty());
        assert_eq!(names[1], names[2]);
        assert_eq!(names[1].len(), 1);
        // Runs with stages are taken first.
        let queue = std::sync::Mutex::new(cells::run_queue(&runs));
        assert_eq!(*queue.lock().unwrap(), [1, 2, 0]);
        // The first DAML row trains the shared stage ...
        assert_eq!(cells::next_run(&queue, &runs, &ctx).unwrap(), Some(1));
        let lock = cells::stage_lock(&ctx, &Path::new("out/runs").join(&names[1][0])).unwrap();
        let held = lock.lock().unwrap();
        // ... so the next worker skips the row that waits on it ...
        assert_eq!(cells::next_run(&queue, &runs, &ctx).unwrap(), Some(0));
        // ... and, with nothing else left, takes it and waits.
        assert_eq!(cells::next_run(&queue, &runs, &ctx).unwrap(), Some(2));
        assert_eq!(cells::next_run(&queue, &runs, &ctx).unwrap(), None);
        drop(held);
    }
}
