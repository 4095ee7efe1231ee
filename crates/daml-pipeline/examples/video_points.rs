//! What a DAML policy's feature points do on the human videos of a dataset: do any of them
//! follow the hand or the item from the first frame to the last?
//!
//! The `end-point` adaptation loss (and any loss that reads the video's motion) needs
//! channels whose points move over the video. This reads a run's checkpoint (or, with
//! `init`, the same config's initial parameters), runs the policy on the human demos of the
//! validation tasks, and prints per video the spread of the points (`s^2`, the mean squared
//! distance from each frame's mean point), the largest and median squared motion of a
//! channel between the first and the last frame in units of `s^2`, the share of the
//! motion-weighted end point's weight on its top channel (the loss's sharpness `k`), and the
//! end-point loss under a uniform attention.
//!
//! ```text
//! cargo run --release -p daml-pipeline --example video_points -- RUN_DIR DATA_DIR \
//!     [checkpoint=checkpoint|best|init] [videos=12] [sharpness=20]
//! ```

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use burn::tensor::{activation, Tensor, TensorData};
use daml_core::{Observations, Policy};
use daml_data::{Dataset, DatasetOptions, Demo, Split};
use daml_learners::{Daml, DamlState};
use daml_pipeline::read_checkpoint;

type B = burn_ndarray::NdArray<f32>;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: video_points RUN_DIR DATA_DIR [checkpoint=checkpoint|best|init] \
                 [videos=12] [sharpness=20]";
    let run = PathBuf::from(args.next().context(usage)?);
    let data = PathBuf::from(args.next().context(usage)?);
    let (mut which, mut videos, mut sharpness) = ("checkpoint".to_string(), 12usize, 20f32);
    for arg in args {
        let (k, v) = arg
            .split_once('=')
            .with_context(|| format!("argument '{arg}' is not key=value"))?;
        let bad = || format!("bad value '{v}' for {k}");
        match k {
            "checkpoint" => which = v.to_string(),
            "videos" => videos = v.parse().with_context(bad)?,
            "sharpness" => sharpness = v.parse().with_context(bad)?,
            _ => bail!("unknown key '{k}'"),
        }
    }
    let file = match which.as_str() {
        "best" => "best.json",
        "checkpoint" | "init" => "checkpoint.json",
        _ => bail!("checkpoint must be checkpoint, best or init, not '{which}'"),
    };
    let path = run.join(file);
    let checkpoint =
        read_checkpoint(&path).with_context(|| format!("reading checkpoint {}", path.display()))?;
    let state: DamlState = serde_json::from_value(checkpoint.learner.clone())
        .with_context(|| format!("{}: not a DAML learner's state", path.display()))?;
    let device = Default::default();
    let learner = if which == "init" {
        Daml::<B>::new(state.config.clone(), &device)?
    } else {
        Daml::<B>::from_state(&state, &device)?
    };
    println!(
        "{} ({}, iteration {})",
        run.display(),
        which,
        if which == "init" {
            0
        } else {
            checkpoint.iteration
        }
    );
    let dataset = Dataset::open(&data, &DatasetOptions::default())
        .with_context(|| format!("opening dataset {}", data.display()))?;
    let theta = learner.theta();
    let state_dim = state.config.policy.state_dim;
    let mut shown = 0;
    for task in dataset.tasks_in(Split::Validation) {
        let Some(&(_, index)) = task.human.first() else {
            continue;
        };
        let Demo::Human(demo) = dataset.demo(index)?.to_demo() else {
            bail!("demo {index} of the human list is not a human demo");
        };
        let f = &demo.frames;
        let rgb =
            Tensor::<B, 1>::from_data(TensorData::new(f.data.clone(), [f.data.len()]), &device)
                .reshape([1, f.t, f.channels, f.height, f.width]);
        let obs = Observations {
            rgb,
            depth: None,
            state: Tensor::zeros([1, f.t, state_dim], &device),
        };
        let points = learner.policy().forward(&theta, &obs).features; // [1, T, 2C]
        let [_, t, d] = points.dims();
        let c = d / 2;
        let points = points.reshape([t, 2, c]);
        let centred = points.clone() - points.clone().mean_dim(2);
        let spread: f32 = centred
            .powi_scalar(2)
            .sum_dim(1)
            .mean()
            .into_scalar()
            .max(1e-6);
        let first = points.clone().narrow(0, 0, 1).reshape([2, c]);
        let last = points.clone().narrow(0, t - 1, 1).reshape([2, c]);
        let motion = (last.clone() - first)
            .powi_scalar(2)
            .sum_dim(0)
            .reshape([c])
            / spread;
        let mut m: Vec<f32> = motion.clone().into_data().to_vec()?;
        let weights = activation::softmax(motion.mul_scalar(sharpness), 0);
        let top: f32 = weights.clone().max().into_scalar();
        let end = (last * weights.reshape([1, c]))
            .sum_dim(1)
            .reshape([1, 2, 1]);
        let uniform = points.mean_dim(2); // [T, 2, 1]
        let loss: f32 = (uniform - end)
            .powi_scalar(2)
            .sum_dim(1)
            .mean()
            .into_scalar()
            / spread;
        m.sort_by(|a, b| b.total_cmp(a));
        println!(
            "{:<28} spread {:.4}  motion top {:.3} second {:.3} median {:.4}  top weight {:.2}  \
             uniform-attention loss {:.4}",
            task.task.id,
            spread,
            m[0],
            m.get(1).copied().unwrap_or(0.0),
            m[c / 2],
            top,
            loss
        );
        shown += 1;
        if shown == videos {
            break;
        }
    }
    Ok(())
}
