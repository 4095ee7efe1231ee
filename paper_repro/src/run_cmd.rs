//! `paper_repro train`, `eval`, `export` and the tables (`table1`, `table2`, `sawyer`, `table3`): meta-training runs, their
//! evaluation on held-out objects, and the paper's tables (one code path for every
//! experiment crate, generic over `daml_runner::Experiment`).

use std::marker::PhantomData;
use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use daml_core::WarmStartParts;
use daml_nn::PatchBackend;
use daml_pipeline::train::TrainOptions;
use daml_pipeline::{
    builtin_learners, evaluate, export_safetensors, load_learner, read_checkpoint, read_run_config,
    train, Condition, CpuBackend, EvalBackground, EvalConfig, TrainConfig, WarmStartConfig,
};
use daml_runner::{Experiment, ExperimentConfig, RunOptions};
use table1::Table1Config;

use paper_repro::backend::{BackendKind, OnBackend};

/// Size presets of `train` (the settings of Table 1's presets for a scene).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Tiny sizes: the whole pipeline in about a minute (CI).
    Smoke,
    /// DAML (temporal loss) on pushing with its controls, in 11-14 minutes on 2 cores: the
    /// README's main command.
    Quick,
    /// The CPU reproduction (18-22 minutes per cell, pick-and-place longer, 6 DAML cells, on 2 cores).
    Cpu,
    /// The paper's sizes (days on a CPU).
    Paper,
}

impl Preset {
    fn name(self) -> &'static str {
        match self {
            Preset::Smoke => "smoke",
            Preset::Quick => "quick",
            Preset::Cpu => "cpu",
            Preset::Paper => "paper",
        }
    }
}

/// Arguments of `paper_repro train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Scene of the dataset (placing, pushing, pick-place; selects the preset's settings).
    #[arg(long)]
    scene: String,
    /// Learner, by its registry name (built in: daml).
    #[arg(long, default_value = "daml")]
    learner: String,
    /// Adaptation loss (any registered loss: temporal, linear, ...).
    #[arg(long, default_value = "temporal")]
    loss: String,
    /// Settings preset (the Table 1 preset's settings for this scene).
    #[arg(long, value_enum, default_value = "cpu")]
    preset: Preset,
    /// A TrainConfig TOML file used instead of the preset (with --resume and no --config:
    /// the run's own settings, OUT/config.json).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Dataset directory (from `paper_repro data generate`).
    #[arg(long)]
    data: PathBuf,
    /// Run directory.
    #[arg(long)]
    out: PathBuf,
    /// Seed (default: the preset's).
    #[arg(long)]
    seed: Option<u64>,
    /// Meta-training iterations (default: the preset's).
    #[arg(long)]
    iterations: Option<u64>,
    /// Start the policy from another run's checkpoint (its best.json or checkpoint.json; the
    /// same learner and policy): the adaptation loss, step size and optimiser start fresh
    /// (`TrainConfig::warm_start`).
    #[arg(long)]
    warm_start: Option<PathBuf>,
    /// With --warm-start, also take the learned adaptation loss (the same loss options).
    #[arg(long, requires = "warm_start")]
    warm_start_loss: bool,
    /// Continue a run from its checkpoint (`--iterations N` to take it further). Without
    /// --config it continues with the settings the run wrote (OUT/config.json), whatever
    /// the preset, --learner and --loss say.
    #[arg(long)]
    resume: bool,
    /// Backend: ndarray (CPU) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value = "ndarray")]
    backend: BackendKind,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Arguments of `paper_repro eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Run directory (from `paper_repro train`).
    #[arg(long)]
    run: PathBuf,
    /// Scene (must be the run's).
    #[arg(long)]
    scene: Option<String>,
    /// Rollouts per held-out object.
    #[arg(long, default_value_t = 3)]
    trials: u32,
    /// Evaluate only the first N held-out objects.
    #[arg(long)]
    max_tasks: Option<usize>,
    /// `best` (selected by validation loss) or `last`.
    #[arg(long, default_value = "best")]
    checkpoint: String,
    /// Rollout GIFs to write.
    #[arg(long, default_value_t = 4)]
    gifs: usize,
    /// Seed of the evaluation demos and placements.
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Evaluate the adapted policy only, without the unadapted, shuffled-demo and
    /// robot-demo (oracle) controls (a quarter of the rollouts).
    #[arg(long)]
    no_controls: bool,
    /// Control steps per episode (default: the scene's, the length of its demos).
    #[arg(long)]
    episode_steps: Option<usize>,
    /// A diagnostic, not the paper's PR2 protocol: the arm first goes to the final pose the
    /// adapted policy predicts on the first frame, then the policy's own actions drive it
    /// (needs a final-pose head; teleoperated demos' policies).
    #[arg(long)]
    reach_final_pose: bool,
    /// Domain of the conditioning demo: human-same-view (Table 1), human-other-room (Table
    /// 2), robot (Table 3: a robot demo, whose actions only a learner with the bc loss reads).
    #[arg(long, default_value = "human-same-view")]
    domain: daml_data::Domain,
    /// Background of the other room's demos (`--domain human-other-room`): split (the
    /// simulator's rule for held-out tasks), seen, novel-1, novel-2 (Table 2's columns).
    #[arg(long, default_value = "split", value_parser = parse_background)]
    background: EvalBackground,
    /// Draws of the held-out textures per held-out object (sim-push; Table 3's paper preset
    /// uses 7 with `--max-tasks 74`).
    #[arg(long, default_value_t = 1)]
    texture_draws: u32,
    /// A diagnostic, not the paper's protocol: parameters the inner step leaves at theta,
    /// comma-separated names or dotted prefixes (`conv.1,pose.contact`), on top of the
    /// run's own `frozen_in_inner_step` (DAML runs only).
    #[arg(long, value_delimiter = ',')]
    frozen_in_inner_step: Vec<String>,
    /// Output folder (default RUN/eval).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Backend: ndarray (CPU) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value = "ndarray")]
    backend: BackendKind,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `--background`: the names of [`EvalBackground`] (as in a preset's `[eval] background`).
fn parse_background(name: &str) -> Result<EvalBackground, String> {
    serde_json::from_value(serde_json::Value::String(name.into()))
        .map_err(|_| format!("unknown background '{name}' (split, seen, novel-1, novel-2)"))
}

/// Arguments of `paper_repro export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Run directory.
    #[arg(long)]
    run: PathBuf,
    /// `best` or `last`.
    #[arg(long, default_value = "best")]
    checkpoint: String,
    /// Output `.safetensors` file.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `paper_repro plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run directory (also while it is training).
    #[arg(long)]
    run: PathBuf,
}

/// Runs `paper_repro plot`: redraws `RUN/learning_curve.png` from `RUN/metrics.jsonl`.
pub fn run_plot(a: PlotArgs) -> anyhow::Result<()> {
    let path = daml_pipeline::train::plot_learning_curve(&a.run)?;
    paper_repro::outln!("{}", path.display());
    Ok(())
}

/// Arguments of `paper_repro table1`, `table2` and the other tables.
#[derive(Debug, Args)]
pub struct TableArgs {
    /// Preset: smoke (tiny sizes, about a minute), cpu (the CPU reproduction), paper (the
    /// paper's sizes), and for table1 quick (the README's main command).
    #[arg(long, default_value = "cpu")]
    preset: String,
    /// A preset file used instead of a shipped preset (`extends = "other.toml"` in it builds
    /// on another file, its tables merged over the other's).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder (default out/<table>-<preset>, e.g. out/table1-cpu); an earlier run
    /// there is continued.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Use this registered adaptation loss for the DAML row instead of the linear and temporal rows.
    #[arg(long)]
    loss: Option<String>,
    /// Run only the rows of this learner (by registry name, e.g. daml).
    #[arg(long)]
    learner: Option<String>,
    /// Run only these scenes (repeat or comma-separate; default: all of the preset's).
    #[arg(long, value_delimiter = ',')]
    scene: Vec<String>,
    /// Backend: ndarray (CPU) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value = "ndarray")]
    backend: BackendKind,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Cells run at the same time, each on one thread (default 1: one after another, on
    /// every core). On the small presets one thread trains a cell as fast as two, so
    /// `--jobs 2` on 2 cores runs two cells in the time of one; results are bitwise the same.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    jobs: u16,
}

fn preset_train_config(
    preset: Preset,
    scene: &str,
    learner: &str,
    loss: &str,
) -> anyhow::Result<TrainConfig> {
    let c = Table1Config::preset(preset.name())?.with_loss(loss);
    let plans = c.plan(preset.name())?;
    let plan = plans
        .iter()
        .find(|p| p.scene == scene && p.row.learner == learner)
        .with_context(|| {
            format!(
                "preset {} has no {learner} settings for scene '{scene}' (scenes: {}); pass --config FILE",
                preset.name(),
                c.scenes.join(", ")
            )
        })?;
    Ok(plan.train.clone())
}

/// Where cells (`table1 --jobs N`) or the parts of a meta-batch (`task_threads`) already
/// run side by side, one per core, the matrix products' own pool (sized on first use, still
/// single-threaded here) must not spread each of them over all cores: with two parts on two
/// cores it made the training loop 1.7 times slower (docs/PERFORMANCE.md). A value the user
/// set is kept.
pub(crate) fn one_matmul_thread_per_worker() {
    if std::env::var_os("MATMUL_NUM_THREADS").is_none() {
        std::env::set_var("MATMUL_NUM_THREADS", "1");
    }
}

/// Runs `paper_repro train` on the chosen backend.
pub fn run_train(a: TrainArgs) -> anyhow::Result<()> {
    a.backend.run(a)
}

impl OnBackend for TrainArgs {
    type Output = ();

    fn run<B: PatchBackend>(self) -> anyhow::Result<()> {
        let a = self;
        let run_config = a.out.join("config.json");
        let mut config = match &a.config {
            Some(path) => daml_core::read_toml_config::<TrainConfig>(path)?,
            None if a.resume && run_config.exists() => read_run_config(&a.out)
                .with_context(|| format!("reading the run's settings {}", run_config.display()))?,
            None => preset_train_config(a.preset, &a.scene, &a.learner, &a.loss)?,
        };
        if a.config.is_some() {
            config.learner = a.learner.clone();
            config.daml.loss.name = a.loss.clone();
        }
        if let Some(s) = a.seed {
            config.seed = s;
        }
        if let Some(n) = a.iterations {
            config.iterations = n;
        }
        if let Some(p) = &a.warm_start {
            config.warm_start = Some(WarmStartConfig {
                from: p.clone(),
                take: if a.warm_start_loss {
                    WarmStartParts::PolicyAndLoss
                } else {
                    WarmStartParts::Policy
                },
            });
        }
        if config.daml.task_threads > 1 {
            one_matmul_thread_per_worker();
        }
        let manifest = daml_data::Manifest::read(&a.data)?;
        if manifest.scene != a.scene {
            bail!(
                "{} holds a {} dataset, not {}",
                a.data.display(),
                manifest.scene,
                a.scene
            );
        }
        let learners = builtin_learners::<B>();
        let losses = daml_losses::builtin_losses::<B>();
        let report = train(
            &config,
            &a.data,
            &a.out,
            TrainOptions {
                resume: a.resume,
                progress: !a.quiet,
            },
            &learners,
            &losses,
            &Default::default(),
        )?;
        paper_repro::outln!(
            "{}: {} iterations ({} this call, {:.2} it/s), last training loss {}, selected {}",
            a.out.display(),
            report.iterations,
            report.iterations_run,
            report.iterations_per_second,
            report
                .last_train_loss
                .map_or_else(|| "-".into(), |l| format!("{l:.4}")),
            report.best.map_or_else(
                || "the last model".into(),
                |b| format!(
                    "iteration {} (validation loss {:.4})",
                    b.iteration, b.val_loss
                )
            )
        );
        Ok(())
    }
}

/// Runs `paper_repro eval` on the chosen backend.
pub fn run_eval(a: EvalArgs) -> anyhow::Result<()> {
    a.backend.run(a)
}

impl OnBackend for EvalArgs {
    type Output = ();

    fn run<B: PatchBackend>(self) -> anyhow::Result<()> {
        let a = self;
        let config = EvalConfig {
            trials: a.trials,
            max_tasks: a.max_tasks,
            checkpoint: a.checkpoint.clone(),
            gifs: a.gifs,
            seed: a.seed,
            controls: !a.no_controls,
            episode_steps: a.episode_steps,
            reach_final_pose: a.reach_final_pose,
            domain: a.domain,
            background: a.background,
            texture_draws: a.texture_draws,
            frozen_in_inner_step: a.frozen_in_inner_step.clone(),
            ..Default::default()
        };
        let learners = builtin_learners::<B>();
        let losses = daml_losses::builtin_losses::<B>();
        let s = evaluate(
            &a.run,
            &config,
            a.out.as_deref(),
            !a.quiet,
            &learners,
            &losses,
            &Default::default(),
        )?;
        if let Some(scene) = &a.scene {
            if *scene != s.scene {
                bail!(
                    "the run in {} is a {} run, not {scene}",
                    a.run.display(),
                    s.scene
                );
            }
        }
        let c = s.counts;
        paper_repro::outln!(
        "{} ({}, iteration {}): {}/{} successes ({:.1}%) over {} held-out objects x {} trials; failures: {} misidentified task, {} control failure",
        s.scene,
        a.run.display(),
        s.iteration,
        c.success,
        c.episodes,
        100.0 * s.success_rate,
        s.tasks,
        a.trials,
        c.misidentified_task,
        c.control_failure
    );
        for condition in Condition::ALL {
            let Some(r) = s.condition(condition) else {
                continue;
            };
            let n = r.counts;
            paper_repro::outln!(
            "  {:<9} {}/{} successes ({:.1}%), {} misidentified task, {} control failure; target chosen first in {}",
            condition.name(),
            n.success,
            n.episodes,
            100.0 * r.success_rate,
            n.misidentified_task,
            n.control_failure,
            r.chosen_target_rate.map_or_else(
                || "no episode (nothing chosen)".to_string(),
                |t| format!("{}/{} choosing episodes ({:.0}%)", r.chosen_target, r.chosen, 100.0 * t)
            )
        );
            if let Some(reached) = r.reached_item {
                paper_repro::outln!(
                    "            the grip point within {:.1} cm of the item before any grasp in {reached}/{} episodes",
                    100.0 * daml_sim::world::GRASP_RADIUS,
                    n.episodes
                );
            }
            if r.paired_with_adapted > 0 {
                paper_repro::outln!(
                    "            the same object or container as the adapted policy in {}/{} paired episodes",
                    r.same_choice_as_adapted, r.paired_with_adapted
                );
            }
        }
        Ok(())
    }
}

/// Runs `paper_repro export`.
pub fn run_export(a: ExportArgs) -> anyhow::Result<()> {
    let file = match a.checkpoint.as_str() {
        "best" => "best.json",
        "last" => "checkpoint.json",
        other => bail!("--checkpoint '{other}': expected best or last"),
    };
    let ckpt = read_checkpoint(&a.run.join(file))?;
    // The learner is rebuilt on the CPU backend by the name in the run's config.
    let learner = load_learner::<CpuBackend>(
        &ckpt,
        &builtin_learners(),
        &daml_losses::builtin_losses(),
        &Default::default(),
    )?;
    export_safetensors(&*learner, &a.out)?;
    paper_repro::outln!(
        "{} (iteration {}) -> {}",
        a.run.join(file).display(),
        ckpt.iteration,
        a.out.display()
    );
    Ok(())
}

/// Runs a table command (`table1`, `table2`, `sawyer`, `table3`: experiment `E`) on the chosen backend.
pub fn run_table<E: Experiment>(a: TableArgs) -> anyhow::Result<()> {
    table_markdown::<E>(a).map(|_| ())
}

/// Runs a table command of experiment `E` (printing the table and where its results are)
/// and returns the table's markdown.
pub(crate) fn table_markdown<E: Experiment>(a: TableArgs) -> anyhow::Result<String> {
    let backend = a.backend;
    backend.run(TableJob::<E> {
        args: a,
        experiment: PhantomData,
    })
}

/// A table command of experiment `E`, to run on a backend.
struct TableJob<E> {
    args: TableArgs,
    experiment: PhantomData<fn() -> E>,
}

impl<E: Experiment> OnBackend for TableJob<E> {
    type Output = String;

    fn run<B: PatchBackend>(self) -> anyhow::Result<String> {
        table_on::<B, E>(self.args)
    }
}

impl TableArgs {
    /// The arguments of one table of `paper_repro all`: the shipped preset `preset`, written
    /// to `out`, every row and scene.
    pub(crate) fn for_all(
        preset: &str,
        out: PathBuf,
        backend: BackendKind,
        quiet: bool,
        jobs: u16,
    ) -> TableArgs {
        TableArgs {
            preset: preset.to_string(),
            config: None,
            out: Some(out),
            loss: None,
            learner: None,
            scene: Vec::new(),
            backend,
            quiet,
            jobs,
        }
    }
}

/// The table config `a` asks for: the preset or file, narrowed to its loss, learner and scenes.
pub(crate) fn table_config<E: Experiment>(a: &TableArgs) -> anyhow::Result<ExperimentConfig<E>> {
    let mut config = match &a.config {
        Some(p) => ExperimentConfig::<E>::from_file(p)?,
        None => ExperimentConfig::<E>::preset(&a.preset)?,
    };
    if let Some(loss) = &a.loss {
        config = config.with_loss(loss);
    }
    if let Some(learner) = &a.learner {
        config = config.only_learner(learner)?;
    }
    if !a.scene.is_empty() {
        config = config.only_scenes(&a.scene)?;
    }
    Ok(config)
}

fn table_on<B: PatchBackend, E: Experiment>(a: TableArgs) -> anyhow::Result<String> {
    let config = table_config::<E>(&a)?;
    let task_threads = config
        .plan(&config.preset)?
        .iter()
        .any(|c| c.train.daml.task_threads > 1);
    if a.jobs > 1 || task_threads {
        one_matmul_thread_per_worker();
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/{}-{}", E::ID, config.preset)));
    let table = daml_runner::run_on::<B, E>(
        &config,
        &RunOptions {
            out: out.clone(),
            progress: !a.quiet,
            jobs: usize::from(a.jobs),
        },
    )?;
    let markdown = table.markdown();
    paper_repro::outln!("{markdown}");
    paper_repro::outln!(
        "results: {} ({id}.md, {id}.json, cells/, curves/*.png, rollouts/*.gif, runs/*/eval*/ with rollout MCAP files)",
        out.display(),
        id = E::ID
    );
    Ok(markdown)
}
