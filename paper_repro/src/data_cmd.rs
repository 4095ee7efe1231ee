//! `paper_repro data`: generate, inspect and look at demonstration datasets.
//!
//! * `generate` records human and robot demos of every task into `--out` (MCAP files plus
//!   `manifest.json`), in parallel, resumable, with a progress bar.
//! * `inspect DIR` prints a summary and verifies every file's hash (exit code 1 on any
//!   mismatch; `--deep` also decodes every file).
//! * `gif FILE --out demo.gif` writes a demo's RGB frames as a GIF.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::{Args, Subcommand, ValueEnum};
use daml_data::{
    generate, read_demo_file, write_demo_gif, DemoSource, Domain, GenerateConfig, Manifest,
    RandomSource, RandomSourceConfig, TaskLimits,
};
use daml_render::Resolution;
use daml_sim::{SceneKind, SimConfig, SimSource, SimSourceConfig, TrainingTasks};
use rayon::prelude::*;

/// Arguments of `paper_repro data`.
#[derive(Debug, Args)]
pub struct DataArgs {
    #[command(subcommand)]
    command: DataCommand,
}

#[derive(Debug, Subcommand)]
enum DataCommand {
    /// Record human and robot demos of every task into a dataset directory.
    Generate(GenerateArgs),
    /// Print a dataset summary and verify every file's content hash.
    Inspect(InspectArgs),
    /// Write a demo file's RGB frames as an animated GIF.
    Gif(GifArgs),
}

/// The paper's scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Scene {
    /// PR2 pushing (Table 1, Table 2).
    Pushing,
    /// PR2 / Sawyer placing.
    Placing,
    /// PR2 pick-and-place (RGB-D).
    PickPlace,
    /// Simulated 7-DoF pushing (Table 3).
    SimPush,
}

impl Scene {
    fn name(self) -> &'static str {
        match self {
            Scene::Pushing => "pushing",
            Scene::Placing => "placing",
            Scene::PickPlace => "pick-place",
            Scene::SimPush => "sim-push",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Robot {
    Pr2,
    Sawyer,
}

/// Where demos come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Source {
    /// The simulated world: rendered scenes, scripted robot expert, human demonstrators.
    Sim,
    /// Synthetic demos (a coloured square moving over a gradient), with the scene's image
    /// size, depth and gripper channels: for testing the pipeline.
    Random,
}

/// Dataset sizes. Task counts are per split; `--tasks`, `--eval-tasks`, `--demos-per-task`
/// and `--size` override them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DataPreset {
    /// 4 training, 2 validation and 2 held-out tasks, 2 demos each, 32x32: seconds.
    Smoke,
    /// Every object of the scene's library, 5 demos per object per domain, 64x64 (the CPU
    /// reproduction; pushing: 100 tasks, 1,500 demos, about a minute on 2 cores).
    Cpu,
    /// Every object, 10 demos per object per domain (the paper's proportions), at the
    /// paper's image size.
    Paper,
}

/// [`TrainingTasks`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TrainingTasksArg {
    PerTarget,
    RoleRotations,
}

#[derive(Debug, Args)]
struct GenerateArgs {
    /// Scene of every task.
    #[arg(long, value_enum)]
    scene: Scene,
    /// Robot.
    #[arg(long, value_enum, default_value = "pr2")]
    robot: Robot,
    /// Output dataset directory (created; an existing dataset there is completed).
    #[arg(long)]
    out: PathBuf,
    /// Size preset (default cpu).
    #[arg(long, value_enum, default_value = "cpu")]
    preset: DataPreset,
    /// Training tasks (default: the preset's; the sim source has one task per object, so
    /// `--tasks 64 --demos-per-task 10` gives the paper's 640 pushing robot demos).
    #[arg(long)]
    tasks: Option<usize>,
    /// Validation tasks and held-out tasks, each (default: the preset's).
    #[arg(long)]
    eval_tasks: Option<usize>,
    /// Robot demos per task, and as many human demos per human domain (default: the
    /// preset's; the paper has "around 10 trials" per object).
    #[arg(long)]
    demos_per_task: Option<u32>,
    /// Human domains (repeat or comma-separate): human-same-view, human-other-room. Default:
    /// both for pushing, human-same-view otherwise.
    #[arg(long, value_delimiter = ',')]
    domain: Vec<String>,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How the sim source draws the training tasks: per-target (one task per training
    /// object, its distractors drawn for it) or role-rotations (the objects in groups, each
    /// member the target of one task of its group: mutually exclusive tasks).
    #[arg(long, value_enum, default_value = "per-target")]
    training_tasks: TrainingTasksArg,
    /// Image size WIDTHxHEIGHT (default: the preset's; the paper preset uses the paper's
    /// 100x90 pushing/placing, 110x90 pick-place, 100x100 Sawyer, 125x125 sim-push).
    #[arg(long)]
    size: Option<String>,
    /// Demo source.
    #[arg(long, value_enum, default_value = "sim")]
    source: Source,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Args)]
struct InspectArgs {
    /// Dataset directory.
    dir: PathBuf,
    /// Also decode every file completely (slower; catches files edited together with the
    /// manifest).
    #[arg(long)]
    deep: bool,
}

#[derive(Debug, Args)]
struct GifArgs {
    /// Demo file (`.mcap`).
    file: PathBuf,
    /// Output GIF.
    #[arg(long)]
    out: PathBuf,
    /// Pixel repetition factor.
    #[arg(long, default_value_t = 3)]
    scale: usize,
}

/// Runs `paper_repro data ...`.
pub fn run(args: DataArgs) -> anyhow::Result<()> {
    match args.command {
        DataCommand::Generate(a) => run_generate(a),
        DataCommand::Inspect(a) => run_inspect(a),
        DataCommand::Gif(a) => run_gif(a),
    }
}

fn parse_size(s: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size '{s}': expected WIDTHxHEIGHT"))?;
    let (w, h): (usize, usize) = (
        w.parse().with_context(|| format!("--size '{s}'"))?,
        h.parse().with_context(|| format!("--size '{s}'"))?,
    );
    if w == 0 || h == 0 || w > 4096 || h > 4096 {
        bail!("--size '{s}': width and height must be in 1..=4096");
    }
    Ok((w, h))
}

fn run_generate(a: GenerateArgs) -> anyhow::Result<()> {
    // (train tasks, eval tasks, demos per task, size); `None` tasks: all the library has.
    let (p_tasks, p_eval, p_demos, p_size) = match a.preset {
        DataPreset::Smoke => (Some(4), Some(2), 2, Some((32, 32))),
        DataPreset::Cpu => (None, None, 5, Some((64, 64))),
        DataPreset::Paper => (None, None, 10, None),
    };
    let (width, height) = match (&a.size, p_size) {
        (Some(s), _) => parse_size(s)?,
        (None, Some(wh)) => wh,
        (None, None) => match (a.scene, a.robot) {
            (Scene::SimPush, _) => (125, 125),
            (_, Robot::Sawyer) => (100, 100),
            (Scene::PickPlace, _) => (110, 90),
            _ => (100, 90),
        },
    };
    let tasks = a.tasks.or(p_tasks);
    let eval_tasks = a.eval_tasks.or(p_eval);
    let demos_per_task = a.demos_per_task.unwrap_or(p_demos);
    let domains: Vec<Domain> = if a.domain.is_empty() {
        match a.scene {
            Scene::Pushing => vec![Domain::HumanSameView, Domain::HumanOtherRoom],
            Scene::SimPush if a.source == Source::Sim => Vec::new(),
            _ => vec![Domain::HumanSameView],
        }
    } else {
        a.domain
            .iter()
            .map(|d| d.trim().parse::<Domain>())
            .collect::<Result<_, _>>()?
    };
    let robot = match a.robot {
        Robot::Pr2 => "pr2",
        Robot::Sawyer => "sawyer",
    };
    let source: Box<dyn DemoSource> = match a.source {
        Source::Random => Box::new(RandomSource::new(RandomSourceConfig {
            scene: a.scene.name().into(),
            robot: robot.into(),
            tasks: [
                tasks.unwrap_or(8),
                eval_tasks.unwrap_or(2),
                eval_tasks.unwrap_or(2),
            ],
            height,
            width,
            depth: a.scene == Scene::PickPlace,
            gripper: matches!(a.scene, Scene::PickPlace | Scene::Placing),
            action_dim: if a.scene == Scene::SimPush { 7 } else { 6 },
            human_domains: domains.clone(),
            ..Default::default()
        })?),
        Source::Sim => {
            let sim = SimConfig {
                resolution: Resolution { width, height },
                ..SimConfig::default()
            };
            Box::new(SimSource::new(SimSourceConfig {
                scene: SceneKind::parse(a.scene.name())?,
                robot: robot.into(),
                sim,
                human_domains: Some(domains.clone()),
                training_tasks: match a.training_tasks {
                    TrainingTasksArg::PerTarget => TrainingTasks::PerTarget,
                    TrainingTasksArg::RoleRotations => TrainingTasks::RoleRotations,
                },
                ..Default::default()
            })?)
        }
    };
    let config = GenerateConfig {
        seed: a.seed,
        demos_per_task,
        tasks: TaskLimits {
            train: tasks,
            validation: eval_tasks,
            held_out: eval_tasks,
        },
        human_domains: domains,
        progress: !a.quiet,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("building the thread pool")?;
    let report = pool.install(|| generate(source.as_ref(), &config, &a.out))?;
    let secs = report.elapsed.as_secs_f64();
    paper_repro::outln!(
        "{}: {} demos written ({} frames, {:.1} MiB), {} valid demos kept, {} failed, in {secs:.1} s ({:.0} frames/s)",
        a.out.display(),
        report.written,
        report.frames_written,
        report.bytes_written as f64 / (1024.0 * 1024.0),
        report.skipped,
        report.failures.len(),
        report.frames_per_second()
    );
    if !report.failures.is_empty() {
        for e in &report.failures {
            eprintln!("  {e}");
        }
        bail!(
            "{} demos could not be generated (the manifest lists the {} good ones; rerun to retry)",
            report.failures.len(),
            report.written + report.skipped
        );
    }
    Ok(())
}

fn run_inspect(a: InspectArgs) -> anyhow::Result<()> {
    let manifest = Manifest::read(&a.dir)?;
    paper_repro::outln!("{}", manifest.summary());
    let report = manifest.verify(&a.dir);
    let mut problems: Vec<String> = report.problems.iter().map(|e| e.to_string()).collect();
    if a.deep {
        let decoded: Vec<Option<String>> = manifest
            .demos
            .par_iter()
            .map(|d| {
                read_demo_file(&a.dir.join(&d.file))
                    .err()
                    .map(|e| e.to_string())
            })
            .collect();
        problems.extend(decoded.into_iter().flatten());
        problems.sort();
        problems.dedup();
    }
    if problems.is_empty() {
        paper_repro::outln!(
            "verified: all {} files match their sha256{}",
            report.ok,
            if a.deep { " and decode" } else { "" }
        );
        Ok(())
    } else {
        for p in &problems {
            eprintln!("  {p}");
        }
        bail!(
            "{}: {} of {} files failed verification",
            a.dir.display(),
            report.problems.len().max(problems.len()),
            manifest.demos.len()
        )
    }
}

fn run_gif(a: GifArgs) -> anyhow::Result<()> {
    let demo = read_demo_file(&a.file)?;
    write_demo_gif(&demo, a.scale, &a.out)?;
    let h = &demo.header;
    paper_repro::outln!(
        "{}: {} frames of {}x{} ({} {} #{}, {}) -> {}",
        a.file.display(),
        h.frames,
        h.width,
        h.height,
        h.meta.task_id,
        h.meta.domain,
        h.demo_index,
        h.meta.scene,
        a.out.display()
    );
    Ok(())
}
