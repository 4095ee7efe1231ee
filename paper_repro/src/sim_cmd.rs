//! `paper_repro sim`: look at the simulated world and measure its demonstrators.
//!
//! * `sim render --scene S --domain D --seed N --out frame.png` writes the first frame of a
//!   seeded episode (RGB, with depth beside it for pick-place).
//! * `sim expert --scene S --episodes N [--seed S] [--robot pr2|sawyer]
//!   [--demonstrator robot|human] [--domain D] [--split train|val|test] [--urdf FILE]` runs
//!   the scripted expert (or the human motion generator) and prints one JSON line with the
//!   success rate and the outcome split.

use std::path::PathBuf;

use anyhow::{bail, Context};
use daml_sim::{
    demonstrator, demonstrator_pool, run_expert, sample_task, ActorSpec, Domain, ObjectSet,
    OutcomeCounts, SceneKind, SimConfig, Split, World,
};

/// Arguments of `paper_repro sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Debug, clap::Subcommand)]
enum SimCommand {
    /// Render the first frame of a seeded episode to a PNG.
    Render(RenderArgs),
    /// Run the scripted demonstrator for many episodes and print the outcome split as JSON.
    Expert(ExpertArgs),
}

#[derive(Debug, clap::Args)]
struct Common {
    /// Scene: pushing, placing, pick-place, sim-push.
    #[arg(long, default_value = "pushing")]
    scene: String,
    /// Robot whose scene it is: pr2 or sawyer.
    #[arg(long, default_value = "pr2")]
    robot: String,
    /// Load the robot arm from this URDF instead (same link names as --robot's URDF).
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Object split the task is drawn from: train, val, test.
    #[arg(long, default_value = "train")]
    split: String,
    /// Image width (default 64).
    #[arg(long, default_value_t = 64)]
    width: usize,
    /// Image height (default 64).
    #[arg(long, default_value_t = 64)]
    height: usize,
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    #[command(flatten)]
    common: Common,
    /// Domain: robot, human (same view), human-other-room[:N].
    #[arg(long, default_value = "robot")]
    domain: String,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Render the frame after this many expert steps instead of the first one.
    #[arg(long, default_value_t = 0)]
    after_steps: usize,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, clap::Args)]
struct ExpertArgs {
    #[command(flatten)]
    common: Common,
    /// Number of episodes.
    #[arg(long, default_value_t = 50)]
    episodes: u64,
    /// First seed; episode i uses seed + i.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Who demonstrates: robot or human.
    #[arg(long, default_value = "robot")]
    demonstrator: String,
    /// Domain for human demonstrators: human (same view) or human-other-room[:N].
    #[arg(long)]
    domain: Option<String>,
    /// Gaussian noise (m/s, per axis) on the velocity a robot expert executes, as a dataset
    /// with `[data] expert_noise` records it (default 0; human demonstrators ignore it).
    #[arg(long, default_value_t = 0.0)]
    expert_noise: f64,
    /// Apply that noise only in the expert's first N task phases (`[data]
    /// expert_noise_phases`; default every phase).
    #[arg(long)]
    expert_noise_phases: Option<usize>,
}

fn object_set(scene: SceneKind, robot: &str) -> ObjectSet {
    if scene == SceneKind::Placing && robot == "sawyer" {
        ObjectSet::SawyerPlacing
    } else {
        scene.default_object_set()
    }
}

fn config(c: &Common) -> SimConfig {
    SimConfig {
        resolution: daml_render::Resolution {
            width: c.width,
            height: c.height,
        },
        ..Default::default()
    }
}

fn robot_actor(c: &Common) -> anyhow::Result<ActorSpec> {
    let arm = match &c.urdf {
        Some(path) => Some(
            daml_robots::robot_from_file(path, &c.robot)
                .with_context(|| format!("loading --urdf {}", path.display()))?,
        ),
        None => None,
    };
    if !daml_robots::ROBOT_NAMES.contains(&c.robot.as_str()) {
        bail!(
            "unknown robot '{}'; expected one of {}",
            c.robot,
            daml_robots::ROBOT_NAMES.join(", ")
        );
    }
    Ok(ActorSpec::Robot {
        name: c.robot.clone(),
        arm,
    })
}

/// Runs `paper_repro sim`.
pub fn run(args: SimArgs) -> anyhow::Result<()> {
    match args.command {
        SimCommand::Render(a) => render(a),
        SimCommand::Expert(a) => expert(a),
    }
}

fn render(a: RenderArgs) -> anyhow::Result<()> {
    let scene = SceneKind::parse(&a.common.scene)?;
    let domain = Domain::parse(&a.domain)?;
    let split = Split::parse(&a.common.split)?;
    let task = sample_task(scene, object_set(scene, &a.common.robot), split, a.seed)?;
    let actor = if domain.is_human() {
        let pool = demonstrator_pool(split);
        ActorSpec::Human {
            demonstrator: demonstrator(pool[(a.seed % pool.len() as u64) as usize]),
            robot: a.common.robot.clone(),
        }
    } else {
        robot_actor(&a.common)?
    };
    let mut world = World::new(&task, domain, actor, &config(&a.common), a.seed)?;
    let mut expert = daml_sim::Expert::for_world(&world);
    for _ in 0..a.after_steps.min(world.episode_steps()) {
        let c = expert.command(&mut world)?;
        world.step_twist(&c.twist, c.gripper_close)?;
    }
    let img = world.render()?;
    img.write_png(&a.out)?;
    paper_repro::outln!(
        "{}",
        serde_json::json!({"out": a.out.display().to_string(), "scene": scene.name(), "domain": a.domain, "seed": a.seed, "task": task.id(), "digest": format!("{:#018x}", img.digest())})
    );
    Ok(())
}

fn expert(a: ExpertArgs) -> anyhow::Result<()> {
    let scene = SceneKind::parse(&a.common.scene)?;
    let split = Split::parse(&a.common.split)?;
    let human = match a.demonstrator.as_str() {
        "robot" => false,
        "human" => true,
        other => bail!("unknown demonstrator '{other}'; expected robot or human"),
    };
    let domain = match (&a.domain, human) {
        (Some(d), _) => Domain::parse(d)?,
        (None, true) => Domain::HumanSameView,
        (None, false) => Domain::Robot,
    };
    if domain.is_human() != human {
        bail!(
            "--domain {} does not fit --demonstrator {}",
            domain.name(),
            a.demonstrator
        );
    }
    let robot = robot_actor(&a.common)?;
    let config = SimConfig {
        expert_noise: a.expert_noise,
        expert_noise_phases: a.expert_noise_phases,
        ..config(&a.common)
    };
    config
        .validate()
        .context("--expert-noise, --expert-noise-phases")?;
    let pool = demonstrator_pool(split);
    let mut counts = OutcomeCounts::default();
    let start = std::time::Instant::now();
    for i in 0..a.episodes {
        let seed = a.seed + i;
        let task = sample_task(scene, object_set(scene, &a.common.robot), split, seed)?;
        let actor = if human {
            ActorSpec::Human {
                demonstrator: demonstrator(pool[(i % pool.len() as u64) as usize]),
                robot: a.common.robot.clone(),
            }
        } else {
            robot.clone()
        };
        let mut world = World::new(&task, domain, actor, &config, seed)?;
        counts.add(&run_expert(&mut world)?);
    }
    paper_repro::outln!(
        "{}",
        serde_json::json!({
            "scene": scene.name(),
            "robot": a.common.robot,
            "demonstrator": a.demonstrator,
            "domain": domain.name(),
            "split": a.common.split,
            "expert_noise": a.expert_noise,
            "expert_noise_phases": a.expert_noise_phases,
            "episodes": counts.episodes,
            "success_rate": counts.success_rate(),
            "success": counts.success,
            "misidentified_task": counts.misidentified_task,
            "control_failure": counts.control_failure,
            "seconds": start.elapsed().as_secs_f64(),
        })
    );
    Ok(())
}
