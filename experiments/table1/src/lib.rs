//! Table 1 of the DAML paper as an experiment: one-shot success rate of PR2 placing, pushing
//! and pick-and-place (RGB-D) from one human demo filmed from the robot's view, on held-out
//! objects and a novel demonstrator.
//!
//! A preset (`presets/{smoke,quick,cpu,paper}.toml`, embedded in the crate) says the scenes, the
//! rows (learners and adaptation losses), the dataset sizes, the meta-training settings and
//! the evaluation protocol. [`run`] does, for every cell (scene x row):
//!
//! 1. generate the scene's dataset (cached in `OUT/data/<scene>-<hash>`; an existing dataset
//!    is completed, not regenerated),
//! 2. meta-train (`OUT/runs/<scene>__<row>`; a killed run resumes from its checkpoint),
//! 3. evaluate on the held-out objects (`OUT/runs/<scene>__<row>/eval`),
//! 4. copy its learning curve to `OUT/curves/` and its rollout GIFs to `OUT/rollouts/`,
//! 5. record the cell in `OUT/cells/<scene>__<row>.json` with a fingerprint of its settings;
//!    a finished cell with the same fingerprint is reused, so a killed `table1` run
//!    continues where it stopped.
//!
//! Every dataset the remaining cells need is made first; the cells then run one after
//! another, or [`RunOptions::jobs`] at a time, each on one thread (bitwise the same results).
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
//! tables, deep-merged with the scene's `[scene.<name>.*]` overrides and then the row's
//! `loss`; the result is checked against the pipeline's `deny_unknown_fields` configs before
//! anything runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use daml_core::Registry;
use daml_data::{generate, Domain as DataDomain, GenerateConfig, TaskLimits};
use daml_losses::LossConstructor;
use daml_nn::PatchBackend;
use daml_pipeline::{
    build_learner, builtin_learners, read_run_config, Condition, ConditionSummary, CpuBackend,
    EvalConfig, EvalSummary, LearnerConstructor, TrainConfig,
};
use daml_render::Resolution;
use daml_sim::{OutcomeCounts, SceneKind, SimConfig, SimSource, SimSourceConfig, TrainingTasks};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

mod cells;

/// The presets shipped with the crate.
pub const PRESETS: [(&str, &str); 4] = [
    ("smoke", include_str!("../presets/smoke.toml")),
    ("quick", include_str!("../presets/quick.toml")),
    ("cpu", include_str!("../presets/cpu.toml")),
    ("paper", include_str!("../presets/paper.toml")),
];

/// The scenes of Table 1, in the paper's column order.
pub const SCENES: [&str; 3] = ["placing", "pushing", "pick-place"];

/// The paper's Table 1, in percent: `(row key, [placing, pushing, pick-and-place])`.
pub const PAPER_TABLE1: [(&str, [f64; 3]); 4] = [
    ("da-lstm", [33.3, 33.3, 5.6]),
    ("contextual", [36.1, 16.7, 16.7]),
    ("daml-linear", [76.7, 27.8, 11.1]),
    ("daml-temporal", [93.8, 88.9, 80.0]),
];

/// The paper's number for a row and scene, in percent.
pub fn paper_number(row_key: &str, scene: &str) -> Option<f64> {
    let col = SCENES.iter().position(|s| *s == scene)?;
    PAPER_TABLE1
        .iter()
        .find(|(k, _)| *k == row_key)
        .map(|(_, v)| v[col])
}

/// Dataset sizes of a scene.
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
    /// Human domains (default `[human-same-view]`: Table 1 films humans from the robot's view).
    pub human_domains: Vec<DataDomain>,
    /// Base seed of the dataset (default 0).
    pub seed: u64,
    /// How the meta-training tasks are drawn (default `per_target`; `role_rotations`: every
    /// training scene with each of its objects as the target, see
    /// [`daml_sim::TrainingTasks`]). Left out of the serialised settings when the default, so
    /// dataset hashes and cell fingerprints made before the option existed stay valid.
    #[serde(skip_serializing_if = "TrainingTasks::is_per_target")]
    pub training_tasks: TrainingTasks,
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
        }
    }
}

/// One row of the table.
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

/// A Table 1 preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table1Config {
    /// Preset name.
    pub preset: String,
    /// Seed of every training run (written into each run's config and the results).
    pub seed: u64,
    /// Scenes (columns), out of placing, pushing, pick-place.
    pub scenes: Vec<String>,
    /// Rows.
    pub rows: Vec<RowConfig>,
    /// Base dataset settings.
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
}

/// The fully resolved settings of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellPlan {
    /// Scene.
    pub scene: String,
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
        .with_context(|| format!("{origin}: invalid {what} settings"))
}

impl Table1Config {
    /// A shipped preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        let text = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .with_context(|| {
                format!(
                    "unknown preset '{name}' (available: {})",
                    PRESETS.map(|p| p.0).join(", ")
                )
            })?;
        Self::parse(text, &format!("preset {name}"))
    }

    /// Reads a preset file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and checks a preset (against the built-in learners); `origin` names it in
    /// errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let c: Table1Config =
            toml::from_str(text).with_context(|| format!("{origin}: invalid table1 config"))?;
        c.plan(origin)?;
        Ok(c)
    }

    /// Keeps only the given scenes (columns), for example to run the pushing cells alone.
    pub fn only_scenes(mut self, scenes: &[String]) -> Result<Self> {
        for s in scenes {
            if !self.scenes.contains(s) {
                bail!(
                    "scene '{s}' is not in preset {} ({})",
                    self.preset,
                    self.scenes.join(", ")
                );
            }
        }
        self.scenes.retain(|s| scenes.contains(s));
        self.scene.retain(|k, _| scenes.contains(k));
        Ok(self)
    }

    /// Replaces the DAML rows by one DAML row with adaptation loss `loss`.
    pub fn with_loss(mut self, loss: &str) -> Self {
        self.rows.retain(|r| r.learner != "daml");
        self.rows.push(RowConfig {
            key: format!("daml-{loss}"),
            label: format!("DAML, {loss} loss"),
            learner: "daml".into(),
            loss: Some(loss.into()),
            policy_from_daml: false,
        });
        self
    }

    /// Keeps only the rows of learner `learner` (`paper_repro table1 --learner`).
    pub fn only_learner(mut self, learner: &str) -> Result<Self> {
        self.rows.retain(|r| r.learner == learner);
        if self.rows.is_empty() {
            bail!("preset {} has no row with learner '{learner}'", self.preset);
        }
        Ok(self)
    }

    /// Resolves every cell's settings, with the built-in learners as the implemented ones
    /// (errors name the preset and the section).
    pub fn plan(&self, origin: &str) -> Result<Vec<CellPlan>> {
        self.plan_with(origin, &builtin_learners::<CpuBackend>().names())
    }

    /// Resolves every cell's settings; rows whose learner is in `learners` are implemented.
    pub fn plan_with(&self, origin: &str, learners: &[&str]) -> Result<Vec<CellPlan>> {
        if self.scenes.is_empty() || self.rows.is_empty() {
            bail!("{origin}: scenes and rows must not be empty");
        }
        for s in &self.scenes {
            if !SCENES.contains(&s.as_str()) {
                bail!(
                    "{origin}: scene '{s}' is not a Table 1 scene ({})",
                    SCENES.join(", ")
                );
            }
        }
        for k in self.scene.keys() {
            if !self.scenes.contains(k) {
                bail!("{origin}: [scene.{k}] overrides a scene that is not in `scenes`");
            }
        }
        let mut keys = std::collections::BTreeSet::new();
        for r in &self.rows {
            if !keys.insert(&r.key)
                || r.key.is_empty()
                || !r
                    .key
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
            {
                bail!(
                    "{origin}: row key '{}' is empty, repeated or not a plain name",
                    r.key
                );
            }
        }
        let empty = SceneOverrides::default();
        let mut plans = Vec::new();
        for scene in &self.scenes {
            let o = self.scene.get(scene).unwrap_or(&empty);
            let data: DataConfig = resolve(&[&self.data, &o.data], "data", origin)?;
            let eval: EvalConfig = resolve(&[&self.eval, &o.eval], "eval", origin)?;
            for row in &self.rows {
                let mut row_t = toml::Table::new();
                row_t.insert("learner".into(), row.learner.clone().into());
                row_t.insert("seed".into(), toml::Value::Integer(self.seed as i64));
                if let Some(l) = &row.loss {
                    let mut loss = toml::Table::new();
                    loss.insert("name".into(), l.clone().into());
                    let mut daml = toml::Table::new();
                    daml.insert("loss".into(), loss.into());
                    row_t.insert("daml".into(), daml.into());
                }
                let implemented = learners.contains(&row.learner.as_str());
                let shared = if row.policy_from_daml {
                    shared_policy(&row.learner, &[&self.train, &o.train])
                } else {
                    toml::Table::new()
                };
                let mut train: TrainConfig =
                    resolve(&[&shared, &self.train, &o.train, &row_t], "train", origin)
                        .with_context(|| format!("scene {scene}, row {}", row.key))?;
                // Only the row's own learner reads its entry: the others' are left out, so a
                // DAML cell's config (and its cache fingerprint) does not change when a
                // preset configures the baselines.
                train.learner_options.retain(|name, _| *name == row.learner);
                if implemented {
                    train
                        .validate()
                        .with_context(|| format!("{origin}: scene {scene}, row {}", row.key))?;
                }
                plans.push(CellPlan {
                    scene: scene.clone(),
                    row: row.clone(),
                    implemented,
                    data: data.clone(),
                    train,
                    eval: eval.clone(),
                });
            }
        }
        Ok(plans)
    }
}

/// The result of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    /// Scene.
    pub scene: String,
    /// Row key.
    pub row: String,
    /// Row label.
    pub label: String,
    /// `measured` or `not-implemented`.
    pub status: String,
    /// Measured success rate in percent.
    pub success_percent: Option<f64>,
    /// Outcome counts.
    pub counts: Option<OutcomeCounts>,
    /// The evaluated conditions by name (`adapted`, and with controls `unadapted`,
    /// `shuffled`, `oracle`): outcome counts, success rate and chosen-target rate.
    #[serde(default)]
    pub controls: BTreeMap<String, ConditionSummary>,
    /// The paper's number in percent.
    pub paper_percent: Option<f64>,
    /// Meta-training iterations.
    pub iterations: Option<u64>,
    /// Iteration of the selected model and its validation loss.
    pub selected: Option<(u64, f64)>,
    /// Seconds spent on this cell when it was computed (meta-training and evaluation; its
    /// dataset is generated before, for every cell of the scene).
    pub seconds: Option<f64>,
    /// The run directory, relative to the output folder.
    pub run_dir: Option<String>,
    /// Fingerprint of the cell's settings (a cached cell is reused only when it matches).
    pub fingerprint: String,
    /// The evaluation summary.
    pub eval: Option<EvalSummary>,
}

/// A finished (or partly finished) table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1 {
    /// Preset name.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// Scenes (columns).
    pub scenes: Vec<String>,
    /// Rows: (key, label).
    pub rows: Vec<(String, String)>,
    /// Every cell.
    pub cells: Vec<CellResult>,
}

impl Table1 {
    /// The cell of a scene and row.
    pub fn cell(&self, scene: &str, row: &str) -> Option<&CellResult> {
        self.cells.iter().find(|c| c.scene == scene && c.row == row)
    }

    /// The table in markdown, with the paper's number beside every measured one.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "Table 1 (preset `{}`, seed {}): one-shot success rate on held-out objects, human demo from the robot's view; measured (paper)\n\n",
            self.preset, self.seed
        );
        s.push_str("| method |");
        for sc in &self.scenes {
            s.push_str(&format!(" {sc} |"));
        }
        s.push_str("\n|---|");
        for _ in &self.scenes {
            s.push_str("---|");
        }
        s.push('\n');
        for (key, label) in &self.rows {
            s.push_str(&format!("| {label} |"));
            for sc in &self.scenes {
                let paper = paper_number(key, sc)
                    .map_or_else(|| "paper: n/a".to_string(), |p| format!("paper {p:.1}%"));
                let text = match self.cell(sc, key) {
                    Some(c) if c.status == "measured" => {
                        let counts = c
                            .counts
                            .map_or_else(String::new, |n| format!(" {}/{}", n.success, n.episodes));
                        format!(
                            "{:.1}%{counts}{} ({paper})",
                            c.success_percent.unwrap_or(f64::NAN),
                            c.controls_text()
                        )
                    }
                    Some(_) => format!("not yet implemented ({paper})"),
                    None => format!("not run ({paper})"),
                };
                s.push_str(&format!(" {text} |"));
            }
            s.push('\n');
        }
        let failures: Vec<String> = self
            .cells
            .iter()
            .filter_map(|c| {
                c.counts.map(|n| {
                    format!(
                        "{} / {}: {} misidentified task, {} control failure",
                        c.scene, c.label, n.misidentified_task, n.control_failure
                    )
                })
            })
            .collect();
        if !failures.is_empty() {
            s.push_str("\nFailures: ");
            s.push_str(&failures.join("; "));
            s.push('\n');
        }
        let chosen: Vec<String> = self
            .cells
            .iter()
            .filter_map(|c| {
                let rates: Vec<String> = Condition::ALL
                    .iter()
                    .filter_map(|k| {
                        let r = c.controls.get(k.name())?;
                        Some(format!(
                            "{} {}",
                            k.name(),
                            r.chosen_target_rate
                                .map_or_else(|| "-".into(), |t| format!("{:.0}%", 100.0 * t))
                        ))
                    })
                    .collect();
                (!rates.is_empty())
                    .then(|| format!("{} / {}: {}", c.scene, c.label, rates.join(", ")))
            })
            .collect();
        if !chosen.is_empty() {
            s.push_str(
                "\nControls: `shuffled` adapts to a demo of the mirrored task (target and distractor swapped), `unadapted` uses no demo, `oracle` adapts to a robot demo; same placements.\n",
            );
            s.push_str(
                "\nTarget chosen first (of the episodes that chose an object or container): ",
            );
            s.push_str(&chosen.join("; "));
            s.push('\n');
        }
        s
    }
}

impl CellResult {
    /// The controls beside the main number, e.g. ` (shuffled 8.3%, unadapted 41.7%, oracle
    /// 75.0%; 3 misidentified, 6 control)`; empty for a cell without counts.
    pub fn controls_text(&self) -> String {
        let Some(n) = self.counts else {
            return String::new();
        };
        let controls: Vec<String> = [Condition::Shuffled, Condition::Unadapted, Condition::Oracle]
            .iter()
            .filter_map(|k| {
                self.controls
                    .get(k.name())
                    .map(|c| format!("{} {:.1}%", k.name(), 100.0 * c.success_rate))
            })
            .collect();
        let failures = format!(
            "{} misidentified, {} control",
            n.misidentified_task, n.control_failure
        );
        if controls.is_empty() {
            format!(" ({failures})")
        } else {
            format!(" ({}; {failures})", controls.join(", "))
        }
    }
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

/// A cell's cache key: its plan, the world revision, the cell format and the backend that
/// trains and evaluates it (runs on another backend are not bitwise the same).
fn fingerprint(plan: &CellPlan, backend: &str) -> Result<String> {
    let bytes = serde_json::to_vec(&(plan, daml_sim::WORLD_REVISION, CELL_FORMAT, backend))?;
    let d = Sha256::digest(bytes);
    Ok(d.iter().take(8).map(|b| format!("{b:02x}")).collect())
}

/// The dataset folder of a scene: keyed by the data settings and the world's revision, so a
/// dataset the simulator would now generate differently is not reused.
fn data_dir(out: &Path, scene: &str, data: &DataConfig) -> Result<PathBuf> {
    let d = Sha256::digest(serde_json::to_vec(&(data, daml_sim::WORLD_REVISION))?);
    let h: String = d.iter().take(4).map(|b| format!("{b:02x}")).collect();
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
    daml_data::hash::write_atomic(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// Generates (or completes) a scene's dataset; returns its directory.
pub fn ensure_dataset(
    out: &Path,
    scene: &str,
    data: &DataConfig,
    progress: bool,
) -> Result<PathBuf> {
    let dir = data_dir(out, scene, data)?;
    let source = SimSource::new(SimSourceConfig {
        scene: SceneKind::parse(scene)?,
        robot: "pr2".into(),
        sim: SimConfig {
            resolution: Resolution {
                width: data.width,
                height: data.height,
            },
            ..SimConfig::default()
        },
        human_domains: Some(data.human_domains.clone()),
        training_tasks: data.training_tasks,
        ..Default::default()
    })?;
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
    let report = generate(&source, &config, &dir)
        .with_context(|| format!("generating the {scene} dataset in {}", dir.display()))?;
    if !report.failures.is_empty() {
        let first = report.failures[0].to_string();
        bail!(
            "{}: {} demos could not be generated (first: {first}); rerun to retry",
            dir.display(),
            report.failures.len()
        );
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
pub fn run(config: &Table1Config, options: &RunOptions) -> Result<Table1> {
    run_on::<CpuBackend>(config, options)
}

/// Runs (or completes) the table with the built-in adaptation losses on backend `B`
/// (its default device), for example `daml_pipeline::WgpuBackend` (`paper_repro table1
/// --backend wgpu`). A cell is reused only by a run on the backend that made it.
pub fn run_on<B: PatchBackend>(config: &Table1Config, options: &RunOptions) -> Result<Table1> {
    run_with_losses(config, options, &daml_losses::builtin_losses::<B>())
}

/// Runs (or completes) the table with the built-in learners, building DAML's adaptation
/// losses from `losses` (the built-in registry plus a user's own; see CONTRIBUTING.md); the
/// backend is the registry's, on its default device.
pub fn run_with_losses<B: PatchBackend>(
    config: &Table1Config,
    options: &RunOptions,
    losses: &Registry<LossConstructor<B>>,
) -> Result<Table1> {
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
pub fn run_with<B: PatchBackend>(
    config: &Table1Config,
    options: &RunOptions,
    learners: &Registry<LearnerConstructor<B>>,
    losses: &Registry<LossConstructor<B>>,
) -> Result<Table1> {
    let plans = config.plan_with(&format!("preset {}", config.preset), &learners.names())?;
    let device = B::Device::default();
    for plan in plans.iter().filter(|p| p.implemented) {
        let name = format!("{}__{}", plan.scene, plan.row.key);
        if cached_cell::<B>(out_cell_path(&options.out, &name).as_path(), plan, &device)?.is_some()
        {
            let run_dir = options.out.join("runs").join(&name);
            let resolved = read_run_config(&run_dir)
                .with_context(|| format!("finished cell {name}: reading its run config"))?;
            build_learner(&resolved, None, learners, losses, &device).with_context(|| {
                format!(
                    "finished cell {name} (learner '{}'): its learner cannot be rebuilt",
                    plan.row.learner
                )
            })?;
        }
    }
    let out = &options.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(
        &out.join("config.toml"),
        toml::to_string(config)
            .context("serialising the config")?
            .as_bytes(),
    )?;
    let mut table = Table1 {
        preset: config.preset.clone(),
        seed: config.seed,
        scenes: config.scenes.clone(),
        rows: config
            .rows
            .iter()
            .map(|r| (r.key.clone(), r.label.clone()))
            .collect(),
        cells: Vec::new(),
    };
    // Finished and unimplemented cells first; the others are run below, at most
    // `options.jobs` at a time, after every dataset they need exists.
    let mut slots: Vec<Option<CellResult>> = Vec::with_capacity(plans.len());
    let mut todo = Vec::new();
    for (i, plan) in plans.iter().enumerate() {
        let name = format!("{}__{}", plan.scene, plan.row.key);
        let fp = fingerprint(plan, &B::name(&device))?;
        let cell_path = out_cell_path(out, &name);
        let paper = paper_number(&plan.row.key, &plan.scene);
        let header = format!(
            "[{}/{}] {} / {}",
            i + 1,
            plans.len(),
            plan.scene,
            plan.row.label
        );
        if !plan.implemented {
            eprintln!(
                "{header}\n  learner '{}' is not registered",
                plan.row.learner
            );
            slots.push(Some(CellResult {
                scene: plan.scene.clone(),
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
        todo.push(cells::PendingCell {
            slot: i,
            header,
            name,
            plan,
            fingerprint: fp,
            paper,
            data_dir: PathBuf::new(),
        });
    }
    for cell in &mut todo {
        cell.data_dir = ensure_dataset(out, &cell.plan.scene, &cell.plan.data, options.progress)?;
    }
    let finished = cells::run_cells(
        &todo,
        &cells::CellContext {
            out,
            progress: options.progress,
            learners,
            losses,
        },
        options.jobs,
    )?;
    for (cell, result) in todo.iter().zip(finished) {
        slots[cell.slot] = Some(result);
    }
    table.cells = slots.into_iter().flatten().collect();
    write_atomic(
        &out.join("table1.json"),
        &serde_json::to_vec_pretty(&table)?,
    )?;
    write_atomic(&out.join("table1.md"), table.markdown().as_bytes())?;
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_resolves_every_cell() {
        for (name, _) in PRESETS {
            let c = Table1Config::preset(name).unwrap();
            let plans = c.plan(name).unwrap();
            assert_eq!(plans.len(), c.scenes.len() * c.rows.len(), "{name}");
            for p in plans.iter().filter(|p| p.implemented) {
                assert_eq!(p.train.seed, c.seed);
                assert!(p.train.daml.loss.name == "temporal" || p.train.daml.loss.name == "linear");
            }
        }
    }

    #[test]
    fn baseline_rows_share_the_scenes_daml_policy() {
        for preset in ["smoke", "cpu", "paper"] {
            let c = Table1Config::preset(preset).unwrap();
            let plans = c.plan(preset).unwrap();
            for scene in &c.scenes {
                let cell = |key: &str| {
                    plans
                        .iter()
                        .find(|p| &p.scene == scene && p.row.key == key)
                        .unwrap()
                };
                let daml = &cell("daml-temporal").train.daml.policy;
                for key in ["contextual", "da-lstm"] {
                    let plan = cell(key);
                    assert!(plan.implemented, "{preset} {scene} {key}");
                    assert_eq!(plan.train.learner, key);
                    let options = &plan.train.learner_options[key];
                    let policy: daml_nn::PolicyConfig =
                        serde_json::from_value(options["policy"].clone()).unwrap();
                    assert_eq!(&policy, daml, "{preset} {scene} {key}");
                }
            }
        }
        // The scene overrides reach the baselines, and a preset's own policy fields win.
        let text = include_str!("../presets/cpu.toml").replace(
            "[train.learner_options.da-lstm]",
            "[train.learner_options.da-lstm.policy]\nsoft_argmax_scale = 2.0\n\n[train.learner_options.da-lstm]",
        );
        let plans = Table1Config::parse(&text, "t.toml")
            .unwrap()
            .plan("t")
            .unwrap();
        let lstm = |scene: &str| {
            let p = plans
                .iter()
                .find(|p| p.scene == scene && p.row.key == "da-lstm")
                .unwrap();
            p.train.learner_options["da-lstm"].clone()
        };
        assert_eq!(
            lstm("placing")["policy"]["aux_poses"],
            serde_json::json!(["final"])
        );
        assert_eq!(
            lstm("pushing")["policy"]["aux_poses"],
            serde_json::json!(["contact"])
        );
        assert_eq!(lstm("pushing")["policy"]["soft_argmax_scale"], 2.0);
        assert_eq!(lstm("pushing")["lstm_hidden"], 512);
        // DAML rows are untouched (their cells' fingerprints stay valid).
        assert!(plans
            .iter()
            .filter(|p| p.row.learner == "daml")
            .all(|p| p.train.learner_options.is_empty()));
    }

    #[test]
    fn the_quick_cell_is_the_cpu_pushing_temporal_cell_shortened_on_two_cores() {
        let cell = |preset: &str| {
            Table1Config::preset(preset)
                .unwrap()
                .plan(preset)
                .unwrap()
                .into_iter()
                .find(|p| p.scene == "pushing" && p.row.key == "daml-temporal")
                .unwrap()
        };
        // The cpu cell with 3,000 iterations instead of 4,000, the meta-batch in two parts
        // (README: the quick preset fits in 15 minutes on 2 cores) and mutually exclusive
        // training tasks; nothing else differs.
        let quick = cell("quick");
        let mut cpu = cell("cpu");
        assert_ne!(quick, cpu);
        assert_eq!(
            (
                quick.train.iterations,
                quick.train.daml.task_threads,
                quick.data.training_tasks
            ),
            (3000, 2, TrainingTasks::RoleRotations)
        );
        cpu.train.iterations = 3000;
        cpu.train.daml.task_threads = 2;
        cpu.data.training_tasks = TrainingTasks::RoleRotations;
        assert_eq!(quick, cpu);
    }

    #[test]
    fn scene_overrides_and_loss_swap_apply() {
        let c = Table1Config::preset("cpu").unwrap();
        let plans = c.plan("cpu").unwrap();
        let placing = plans
            .iter()
            .find(|p| p.scene == "placing" && p.implemented)
            .unwrap();
        let pushing = plans
            .iter()
            .find(|p| p.scene == "pushing" && p.implemented)
            .unwrap();
        assert_ne!(placing.train.daml.inner_lr, pushing.train.daml.inner_lr);
        let swapped = c.with_loss("bc");
        let plans = swapped.plan("swapped").unwrap();
        assert!(plans
            .iter()
            .filter(|p| p.implemented && p.row.learner == "daml")
            .all(|p| p.train.daml.loss.name == "bc" && p.row.key == "daml-bc"));
    }

    #[test]
    fn bad_presets_name_the_problem() {
        let base = include_str!("../presets/smoke.toml");
        let typo = base.replace("iterations =", "iteratons =");
        let e = format!("{:#}", Table1Config::parse(&typo, "typo.toml").unwrap_err());
        assert!(e.contains("typo.toml") && e.contains("iteratons"), "{e}");
        let bad_scene = base.replace("\"pushing\"", "\"juggling\"");
        let e = format!(
            "{:#}",
            Table1Config::parse(&bad_scene, "s.toml").unwrap_err()
        );
        assert!(e.contains("juggling"), "{e}");
    }

    #[test]
    fn markdown_has_every_cell_and_the_paper_numbers() {
        let t = Table1 {
            preset: "x".into(),
            seed: 0,
            scenes: SCENES.iter().map(|s| s.to_string()).collect(),
            rows: vec![
                ("da-lstm".into(), "DA-LSTM".into()),
                ("daml-temporal".into(), "DAML, temporal loss".into()),
            ],
            cells: vec![CellResult {
                scene: "pushing".into(),
                row: "daml-temporal".into(),
                label: "DAML, temporal loss".into(),
                status: "measured".into(),
                success_percent: Some(50.0),
                counts: Some(OutcomeCounts {
                    episodes: 4,
                    success: 2,
                    misidentified_task: 1,
                    control_failure: 1,
                }),
                controls: BTreeMap::new(),
                paper_percent: Some(88.9),
                iterations: Some(1),
                selected: None,
                seconds: None,
                run_dir: None,
                fingerprint: String::new(),
                eval: None,
            }],
        };
        let md = t.markdown();
        assert!(
            md.contains("50.0% 2/4 (1 misidentified, 1 control) (paper 88.9%)"),
            "{md}"
        );
        assert!(md.contains("not run (paper 33.3%)"), "{md}");
        assert_eq!(md.lines().filter(|l| l.starts_with("| ")).count(), 3);
    }

    #[test]
    fn markdown_prints_the_controls_beside_the_main_number() {
        let counts = |episodes, success, misidentified_task| OutcomeCounts {
            episodes,
            success,
            misidentified_task,
            control_failure: episodes - success - misidentified_task,
        };
        let summary = |n: OutcomeCounts, chosen, chosen_target| ConditionSummary {
            counts: n,
            success_rate: n.success_rate(),
            chosen,
            chosen_target,
            chosen_target_rate: (chosen > 0).then(|| chosen_target as f64 / chosen as f64),
        };
        let adapted = counts(24, 15, 3);
        let controls: BTreeMap<String, ConditionSummary> = [
            ("adapted", summary(adapted, 20, 17)),
            ("unadapted", summary(counts(24, 10, 4), 16, 8)),
            ("shuffled", summary(counts(24, 2, 18), 22, 3)),
            ("oracle", summary(counts(24, 18, 1), 0, 0)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        let t = Table1 {
            preset: "x".into(),
            seed: 0,
            scenes: vec!["pushing".into()],
            rows: vec![("daml-temporal".into(), "DAML, temporal loss".into())],
            cells: vec![CellResult {
                scene: "pushing".into(),
                row: "daml-temporal".into(),
                label: "DAML, temporal loss".into(),
                status: "measured".into(),
                success_percent: Some(62.5),
                counts: Some(adapted),
                controls,
                paper_percent: Some(88.9),
                iterations: Some(1),
                selected: None,
                seconds: None,
                run_dir: None,
                fingerprint: String::new(),
                eval: None,
            }],
        };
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
        // The controls survive a round trip through table1.json.
        let back: Table1 = serde_json::from_str(&serde_json::to_string(&t).unwrap()).unwrap();
        assert_eq!(back, t);
    }
}
