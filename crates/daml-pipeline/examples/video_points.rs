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
//! Then it asks whether a channel names the same container in the human video and in the
//! robot demos of a task, which the end-point rule needs (the channel that the human video's
//! motion ends at must be the one that finds the target in the robot's scene). In each
//! video (the human demo, and `robot` robot demos of every validation task) the *end
//! channel* is the still channel (squared motion at most the median's) whose last point is
//! nearest the motion-weighted end point: the container the item ended in, if channels track
//! containers. It prints how often the human video's end channel is a robot demo's, for the
//! task's own robot demos and for the next validation task's (shuffled: the same rate means
//! channel identity does not carry the container from one video to the other), and how often
//! two robot demos of one task agree.
//!
//! ```text
//! cargo run --release -p daml-pipeline --features diagnostics --example video_points -- RUN_DIR DATA_DIR \
//!     [checkpoint=checkpoint|best|init] [videos=12] [sharpness=20] [robot=5]
//! ```

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use burn::tensor::Tensor;
use daml_core::{Frames, ParamSet, Policy};
use daml_data::{Dataset, DatasetOptions, Demo, Split};
use daml_learners::Daml;

mod support;
use support::{
    load_daml, motion, motion_weights, spread, video_observations, weighted_end_point, B,
};

/// The policy's feature points `[T, 2, C]` of a video.
fn video_points(
    learner: &Daml<B>,
    theta: &ParamSet<B>,
    f: &Frames,
    state_dim: usize,
) -> Tensor<B, 3> {
    let obs = video_observations(f, state_dim);
    let points = learner.policy().forward(theta, &obs).features; // [1, T, 2C]
    let [_, t, d] = points.dims();
    points.reshape([t, 2, d / 2])
}

/// The end channel: among the channels that move at most as much as the median one, the one
/// whose last point is nearest the end point.
fn end_channel(points: &Tensor<B, 3>, sharpness: f32) -> Result<usize> {
    let [t, _, c] = points.dims();
    let motion = motion(points);
    let m: Vec<f32> = motion.clone().into_data().to_vec()?;
    let mut sorted = m.clone();
    sorted.sort_by(f32::total_cmp);
    let median = sorted[c / 2];
    let end = weighted_end_point(points, motion_weights(motion, spread(points), sharpness));
    let last = points.clone().narrow(0, t - 1, 1).reshape([2, c]);
    let d: Vec<f32> = (last - end)
        .powi_scalar(2)
        .sum_dim(0)
        .into_data()
        .to_vec()?;
    (0..c)
        .filter(|&i| m[i] <= median)
        .min_by(|&a, &b| d[a].total_cmp(&d[b]))
        .context("no channel")
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: video_points RUN_DIR DATA_DIR [checkpoint=checkpoint|best|init] \
                 [videos=12] [sharpness=20] [robot=5]";
    let run = PathBuf::from(args.next().context(usage)?);
    let data = PathBuf::from(args.next().context(usage)?);
    let (mut which, mut videos, mut sharpness, mut robot) =
        ("checkpoint".to_string(), 12usize, 20f32, 5usize);
    for arg in args {
        let (k, v) = arg
            .split_once('=')
            .with_context(|| format!("argument '{arg}' is not key=value"))?;
        let bad = || format!("bad value '{v}' for {k}");
        match k {
            "checkpoint" => which = v.to_string(),
            "videos" => videos = v.parse().with_context(bad)?,
            "sharpness" => sharpness = v.parse().with_context(bad)?,
            "robot" => robot = v.parse().with_context(bad)?,
            _ => bail!("unknown key '{k}'"),
        }
    }
    let (learner, state, iteration) = load_daml(&run, &which)?;
    println!("{} ({}, iteration {iteration})", run.display(), which);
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
        let points = video_points(&learner, &theta, &demo.frames, state_dim);
        let c = points.dims()[2];
        let spread = spread(&points);
        let motion = motion(&points);
        let mut m: Vec<f32> = (motion.clone() / spread).into_data().to_vec()?;
        let weights = motion_weights(motion, spread, sharpness);
        let top: f32 = weights.clone().max().into_scalar();
        let end = weighted_end_point(&points, weights).reshape([1, 2, 1]);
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
    end_channel_agreement(&learner, &theta, &dataset, state_dim, sharpness, robot)
}

/// The end channels of every validation task's first human demo and of its first `robot`
/// robot demos, and how often they agree (see the module docs).
fn end_channel_agreement(
    learner: &Daml<B>,
    theta: &ParamSet<B>,
    dataset: &Dataset,
    state_dim: usize,
    sharpness: f32,
    robot: usize,
) -> Result<()> {
    let end_of = |index: usize| -> Result<usize> {
        let demo = dataset.demo(index)?.to_demo();
        end_channel(
            &video_points(learner, theta, demo.frames(), state_dim),
            sharpness,
        )
    };
    let mut tasks = Vec::new();
    for task in dataset.tasks_in(Split::Validation) {
        let Some(&(_, human)) = task.human.first() else {
            continue;
        };
        let robots = task
            .robot
            .iter()
            .take(robot)
            .map(|&i| end_of(i))
            .collect::<Result<Vec<_>>>()?;
        let human = end_of(human)?;
        println!(
            "{:<28} end channel: human {human}, robot {robots:?}",
            task.task.id
        );
        tasks.push((human, robots));
    }
    if tasks.len() < 2 {
        bail!("too few validation tasks with human and robot demos");
    }
    let share = |pairs: &mut dyn Iterator<Item = bool>| {
        let (mut yes, mut all) = (0usize, 0usize);
        for p in pairs {
            yes += usize::from(p);
            all += 1;
        }
        (yes, all)
    };
    let n = tasks.len();
    let own = share(
        &mut tasks
            .iter()
            .flat_map(|(h, r)| r.iter().map(move |x| x == h)),
    );
    let shuffled = share(&mut (0..n).flat_map(|i| {
        let human = tasks[i].0;
        tasks[(i + 1) % n].1.iter().map(move |x| *x == human)
    }));
    let robot_pairs = share(&mut tasks.iter().flat_map(|(_, r)| {
        r.iter()
            .enumerate()
            .flat_map(move |(a, x)| r[a + 1..].iter().map(move |y| x == y))
    }));
    let pct = |(y, a): (usize, usize)| 100.0 * y as f64 / a.max(1) as f64;
    println!(
        "end channel, human video = robot demo: own task {:.1} % ({}/{}), shuffled {:.1} % \
         ({}/{}); two robot demos of a task {:.1} % ({}/{})",
        pct(own),
        own.0,
        own.1,
        pct(shuffled),
        shuffled.0,
        shuffled.1,
        pct(robot_pairs),
        robot_pairs.0,
        robot_pairs.1
    );
    Ok(())
}
