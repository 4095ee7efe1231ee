//! `paper_repro bench`: timing of the meta-training step against the JAX reference.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use daml_core::dummy::{dummy_meta_batch_shaped, DummyBatchShape};
use daml_core::MetaLearner;
use daml_learners::{Daml, DamlConfig};
use daml_nn::PatchBackend;

use paper_repro::backend::{BackendKind, OnBackend};

/// Arguments of `paper_repro bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchWhat,
}

#[derive(Debug, clap::Subcommand)]
enum BenchWhat {
    /// One full DAML meta-training step (inner step, second-order outer gradient, Adam)
    /// on the shapes of `shared/reference/daml_ref_jax.py`; prints one JSON line.
    MetaStep(MetaStep),
}

/// The meta-step benchmark's settings, run on the chosen backend.
#[derive(Debug, clap::Args)]
struct MetaStep {
    /// Size preset: `small` is the reference's computation (4 tasks x 20 frames); `paper`
    /// the DAML temporal pushing cell of Table 1's paper preset (5 conv layers of 64
    /// filters on 90x100 images, 5 inner steps, 20-mode mixture head, gripper and
    /// contact-pose heads; 10 tasks x 40 frames).
    #[arg(long, default_value = "small")]
    preset: String,
    /// Timed steps (after two warm-up steps).
    #[arg(long, default_value_t = 20)]
    steps: usize,
    /// Tasks per meta-batch (default: the preset's).
    #[arg(long)]
    tasks: Option<usize>,
    /// Frames per demo (default: the preset's).
    #[arg(long)]
    frames: Option<usize>,
    /// Split each meta-batch into this many parts on as many threads
    /// (`DamlConfig::task_threads`; default 1). Above 1, matrixmultiply keeps to one
    /// thread per part (`MATMUL_NUM_THREADS=1` unless set), as in `train` and `table1`.
    #[arg(long, default_value_t = 1)]
    task_threads: usize,
    /// Backend: ndarray (CPU) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value = "ndarray")]
    backend: BackendKind,
}

impl OnBackend for MetaStep {
    type Output = ();

    fn run<B: PatchBackend>(self) -> Result<()> {
        meta_step::<B>(&self)
    }
}

/// Runs the benchmark.
pub fn run(args: BenchArgs) -> Result<()> {
    match args.what {
        BenchWhat::MetaStep(m) => {
            if m.task_threads > 1 {
                crate::run_cmd::one_matmul_thread_per_worker();
            }
            m.backend.run(m)
        }
    }
}

/// The learner's settings and the batch shape of a bench preset (`tasks`, `frames`: the
/// preset's unless given).
fn bench_setup(
    preset: &str,
    tasks: Option<usize>,
    frames: Option<usize>,
) -> Result<(DamlConfig, DummyBatchShape)> {
    let (config, default_tasks, default_frames) = match preset {
        "small" => (DamlConfig::default(), 4, 20),
        "paper" => {
            let table = table1::Table1Config::preset("paper")?;
            let cell = table
                .plan("preset paper")?
                .into_iter()
                .find(|p| p.scene == "pushing" && p.row.key == "daml-temporal")
                .context("the paper preset has no pushing DAML temporal cell")?;
            // The policy fitted to the data the cell trains on, as training fits it.
            let scene = daml_sim::SceneKind::Pushing;
            let mut daml = cell.train.daml.clone();
            daml_learners::fit_policy(
                &mut daml.policy,
                &daml_core::DataShapes {
                    scene: scene.name().into(),
                    image_height: cell.data.height,
                    image_width: cell.data.width,
                    depth: false,
                    state_dim: scene.state_dim(),
                    action_dim: scene.action_dim(),
                    gripper: scene.has_gripper_action(),
                    final_pose_dim: 9,
                    contact_pose: true,
                },
            )?;
            let s = &cell.train.sampler;
            (daml, s.tasks_per_batch, s.frames)
        }
        other => bail!("unknown bench preset '{other}' (available: small, paper)"),
    };
    let p = &config.policy;
    let shape = DummyBatchShape {
        tasks: tasks.unwrap_or(default_tasks),
        frames: frames.unwrap_or(default_frames),
        height: p.image_height,
        width: p.image_width,
        state_dim: p.state_dim,
        action_dim: p.action_dim,
        gripper: p.gripper,
        contact_pose: p.aux_poses.contains(&daml_nn::AuxPose::Contact),
    };
    Ok((config, shape))
}

fn meta_step<B: PatchBackend>(m: &MetaStep) -> Result<()> {
    let (preset, steps) = (m.preset.as_str(), m.steps);
    let (mut config, shape) = bench_setup(preset, m.tasks, m.frames)?;
    config.task_threads = m.task_threads;
    let (tasks, frames) = (shape.tasks, shape.frames);
    if steps == 0 || tasks == 0 || frames == 0 {
        bail!("--steps, --tasks and --frames must be positive");
    }
    let device = Default::default();
    let mut learner = Daml::<B>::new(config.clone(), &device).context("building the learner")?;
    let batch = dummy_meta_batch_shaped(&shape, 0);
    for _ in 0..2 {
        learner.meta_train_step(&batch)?;
    }
    let mut times = Vec::with_capacity(steps);
    let mut loss = 0.0;
    for _ in 0..steps {
        let t0 = Instant::now();
        loss = learner.meta_train_step(&batch)?.meta_loss;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if steps % 2 == 1 {
        sorted[steps / 2]
    } else {
        0.5 * (sorted[steps / 2 - 1] + sorted[steps / 2])
    };
    let line = serde_json::json!({
        "bench": "meta-step",
        "preset": preset,
        "backend": m.backend.name(),
        "tasks": tasks,
        "frames": frames,
        "image": [shape.height, shape.width],
        "inner_steps": config.inner_steps,
        "steps": steps,
        "threads": rayon::current_num_threads(),
        "task_threads": config.task_threads,
        "ms_per_step_median": (median * 10.0).round() / 10.0,
        "ms_min": (sorted[0] * 10.0).round() / 10.0,
        "loss": loss,
    });
    paper_repro::outln!("{line}");
    Ok(())
}
