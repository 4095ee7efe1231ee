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
    generate, read_demo_file, write_demo_gif, Domain, GenerateConfig, Manifest, RandomSource,
    RandomSourceConfig, TaskLimits,
};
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
    /// Synthetic demos (a coloured square moving over a gradient), with the scene's image
    /// size, depth and gripper channels: for testing the pipeline.
    Random,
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
    /// Training tasks (default 8; `--tasks 64 --demos-per-task 10` gives the paper's 640
    /// pushing robot demos).
    #[arg(long, default_value_t = 8)]
    tasks: usize,
    /// Validation tasks and held-out tasks, each (default 2).
    #[arg(long, default_value_t = 2)]
    eval_tasks: usize,
    /// Robot demos per task, and as many human demos per human domain (default 10, the
    /// paper's "around 10 trials" per object).
    #[arg(long, default_value_t = 10)]
    demos_per_task: u32,
    /// Human domains (repeat or comma-separate): human-same-view, human-other-room. Default:
    /// both for pushing, human-same-view otherwise.
    #[arg(long, value_delimiter = ',')]
    domain: Vec<String>,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image size WIDTHxHEIGHT (default: the paper's, 100x90 pushing/placing, 110x90
    /// pick-place, 100x100 Sawyer, 125x125 sim-push).
    #[arg(long)]
    size: Option<String>,
    /// Demo source.
    #[arg(long, value_enum, default_value = "random")]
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
    let (width, height) = match &a.size {
        Some(s) => parse_size(s)?,
        None => match (a.scene, a.robot) {
            (Scene::SimPush, _) => (125, 125),
            (_, Robot::Sawyer) => (100, 100),
            (Scene::PickPlace, _) => (110, 90),
            _ => (100, 90),
        },
    };
    let domains: Vec<Domain> = if a.domain.is_empty() {
        match a.scene {
            Scene::Pushing => vec![Domain::HumanSameView, Domain::HumanOtherRoom],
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
    let source = match a.source {
        Source::Random => RandomSource::new(RandomSourceConfig {
            scene: a.scene.name().into(),
            robot: robot.into(),
            tasks: [a.tasks, a.eval_tasks, a.eval_tasks],
            height,
            width,
            depth: a.scene == Scene::PickPlace,
            gripper: matches!(a.scene, Scene::PickPlace | Scene::Placing),
            action_dim: if a.scene == Scene::SimPush { 7 } else { 6 },
            human_domains: domains.clone(),
            ..Default::default()
        })?,
    };
    let config = GenerateConfig {
        seed: a.seed,
        demos_per_task: a.demos_per_task,
        tasks: TaskLimits {
            train: Some(a.tasks),
            validation: Some(a.eval_tasks),
            held_out: Some(a.eval_tasks),
        },
        human_domains: domains,
        progress: !a.quiet,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("building the thread pool")?;
    let report = pool.install(|| generate(&source, &config, &a.out))?;
    let secs = report.elapsed.as_secs_f64();
    println!(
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
    println!("{}", manifest.summary());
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
        println!(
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
    println!(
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
