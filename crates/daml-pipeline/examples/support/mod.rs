//! What the issue-9 diagnostic examples share: a run's DAML learner from one of its
//! checkpoints, a video as policy observations, and the `end-point` loss's end point of a
//! video's feature points `[T, 2, C]`.

use std::path::Path;

use anyhow::{bail, Context, Result};
use burn::tensor::{activation, Tensor, TensorData};
use daml_core::{Frames, Observations};
use daml_learners::{Daml, DamlState};
use daml_pipeline::read_checkpoint;

/// The backend the diagnostics run on.
pub type B = burn_ndarray::NdArray<f32>;

/// A run's DAML learner as one of its checkpoints left it (`which`: `checkpoint`, `best`,
/// or `init`, the run's config with fresh initial parameters), with its iteration (0 for
/// `init`).
pub fn load_daml(run: &Path, which: &str) -> Result<(Daml<B>, DamlState, u64)> {
    let file = match which {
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
    if which == "init" {
        let learner = Daml::<B>::new(state.config.clone(), &device)?;
        return Ok((learner, state, 0));
    }
    let learner = Daml::<B>::from_state(&state, &device)?;
    Ok((learner, state, checkpoint.iteration))
}

/// A video's frames as the observations of one demo, with a zero robot state of
/// `state_dim` (as a human demo is seen).
pub fn video_observations(f: &Frames, state_dim: usize) -> Observations<B> {
    let device = Default::default();
    let rgb = Tensor::<B, 1>::from_data(TensorData::new(f.data.clone(), [f.data.len()]), &device)
        .reshape([1, f.t, f.channels, f.height, f.width]);
    Observations {
        rgb,
        depth: None,
        state: Tensor::zeros([1, f.t, state_dim], &device),
    }
}

/// The squared motion `[C]` of each channel from the first frame to the last.
pub fn motion(points: &Tensor<B, 3>) -> Tensor<B, 1> {
    let [t, _, c] = points.dims();
    let first = points.clone().narrow(0, 0, 1).reshape([2, c]);
    let last = points.clone().narrow(0, t - 1, 1).reshape([2, c]);
    (last - first).powi_scalar(2).sum_dim(0).reshape([c])
}

/// The end point's weights `softmax(k m / s^2)` `[C]` from the squared motion `m` `[C]`.
pub fn motion_weights(motion: Tensor<B, 1>, spread: f32, sharpness: f32) -> Tensor<B, 1> {
    activation::softmax(motion.mul_scalar(sharpness / spread), 0)
}

/// The motion-weighted end point `[2, 1]`: the last frame's points under `weights` `[C]`.
pub fn weighted_end_point(points: &Tensor<B, 3>, weights: Tensor<B, 1>) -> Tensor<B, 2> {
    let [t, _, c] = points.dims();
    let last = points.clone().narrow(0, t - 1, 1).reshape([2, c]);
    (last * weights.reshape([1, c])).sum_dim(1)
}

/// The mean squared distance of the points from each frame's mean point (at least 1e-6).
pub fn spread(points: &Tensor<B, 3>) -> f32 {
    let centred = points.clone() - points.clone().mean_dim(2);
    centred
        .powi_scalar(2)
        .sum_dim(1)
        .mean()
        .into_scalar()
        .max(1e-6)
}
