//! `paper_repro bench`: timing of the meta-training step against the JAX reference.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use daml_core::{dummy::dummy_meta_batch, MetaLearner};
use daml_learners::{Daml, DamlConfig};
use daml_nn::PatchBackend;

use crate::backend::{BackendKind, OnBackend};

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
    MetaStep {
        /// Size preset: `small` is the reference's computation.
        #[arg(long, default_value = "small")]
        preset: String,
        /// Timed steps (after two warm-up steps).
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// Tasks per meta-batch.
        #[arg(long, default_value_t = 4)]
        tasks: usize,
        /// Frames per demo.
        #[arg(long, default_value_t = 20)]
        frames: usize,
        /// Backend: ndarray (CPU) or wgpu (GPU; needs a build with `--features wgpu`).
        #[arg(long, value_enum, default_value = "ndarray")]
        backend: BackendKind,
    },
}

/// The meta-step benchmark's settings, run on the chosen backend.
struct MetaStep {
    preset: String,
    steps: usize,
    tasks: usize,
    frames: usize,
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
        BenchWhat::MetaStep {
            preset,
            steps,
            tasks,
            frames,
            backend,
        } => backend.run(MetaStep {
            preset,
            steps,
            tasks,
            frames,
            backend,
        }),
    }
}

fn meta_step<B: PatchBackend>(m: &MetaStep) -> Result<()> {
    let (preset, steps, tasks, frames) = (m.preset.as_str(), m.steps, m.tasks, m.frames);
    if preset != "small" {
        bail!("unknown bench preset '{preset}' (available: small)");
    }
    if steps == 0 || tasks == 0 || frames == 0 {
        bail!("--steps, --tasks and --frames must be positive");
    }
    let config = DamlConfig::default();
    let device = Default::default();
    let mut learner = Daml::<B>::new(config.clone(), &device).context("building the learner")?;
    let p = &config.policy;
    assert_eq!(p.image_height, p.image_width);
    let batch = dummy_meta_batch(tasks, frames, p.image_height, p.state_dim, p.action_dim, 0);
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
        "steps": steps,
        "threads": rayon::current_num_threads(),
        "ms_per_step_median": (median * 10.0).round() / 10.0,
        "ms_min": (sorted[0] * 10.0).round() / 10.0,
        "loss": loss,
    });
    println!("{line}");
    Ok(())
}
