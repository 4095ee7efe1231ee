//! What the pose heads' template (`PolicyConfig::pose_template`) does on a dataset's
//! validation tasks: does the inner step on the human video move the template's point to
//! the video's end point, and does the adapted template then find the target in the robot's
//! scene better than a template adapted on another task's video?
//!
//! For each validation task (its first human demo and first robot demo, and the first human
//! demo of the next validation task as the *other* video) it prints:
//! * in the human video: the distance of the template's last-frame point from the video's
//!   motion-weighted end point `r` (sharpness `sharpness`, as the `end-point` and `end-map`
//!   losses find it), with the initial parameters `theta` and after the step, and the
//!   template map's largest pixel probability (mean over frames; uniform is 1/pixels);
//! * in the robot demo's first frame: the template's point after adapting on the task's
//!   own video, on the other video and unadapted, the final-pose head's squared error
//!   against the demo's final gripper pose for each, the lateral y of the predicted and the
//!   demo's final pose, and whether the point stands in the target's slot: the placing
//!   scenes' containers stand in three lateral rows (y = -0.2, 0, 0.2 m), which the
//!   robot's camera shows in the image's thirds across, in the order the final-pose head's
//!   weights give (the sign of its lateral y per unit of image x); the same for the own
//!   template's point at the demo's middle and last steps.
//!
//! ```text
//! cargo run --release -p daml-pipeline --features diagnostics --example template_map -- RUN_DIR DATA_DIR \
//!     [checkpoint=checkpoint|best|init] [tasks=12] [sharpness=20]
//! ```

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use burn::tensor::Tensor;
use daml_core::{
    robot_observations, AuxPose, HumanDemo, Observations, ParamSet, Policy, RobotDemo,
};
use daml_data::{Dataset, DatasetOptions, Demo, Split};
use daml_learners::Daml;

mod support;
use support::{
    load_daml, motion, motion_weights, spread, video_observations, weighted_end_point, B,
};

/// What the template gives on one demo under one parameter set.
struct TemplateView {
    /// The template's point `[T, 2]`.
    points: Vec<[f32; 2]>,
    /// The map's largest pixel probability, mean over frames.
    peak: f32,
    /// The final-pose prediction at the first frame.
    final_pose: Vec<f32>,
    /// The feature points `[T, 2, C]`.
    features: Tensor<B, 3>,
}

fn view(learner: &Daml<B>, params: &ParamSet<B>, obs: &Observations<B>) -> Result<TemplateView> {
    let out = learner.policy().forward(params, obs);
    let map = out
        .attended_map
        .context("the run's policy has no template map (pose_template = false)")?;
    let [_, t, _] = map.log_probs.dims();
    let peak = map.log_probs.clone().exp().max_dim(2).mean().into_scalar();
    let points: Vec<f32> = map.mean().into_data().to_vec()?;
    let final_index = Policy::<B>::aux_poses(learner.policy())
        .iter()
        .position(|p| *p == AuxPose::Final)
        .context("the run's policy has no final-pose head")?;
    let pose = out.poses[final_index].clone();
    let [_, _, p] = pose.dims();
    let final_pose: Vec<f32> = pose.narrow(1, 0, 1).reshape([p]).into_data().to_vec()?;
    let [_, _, f] = out.features.dims();
    Ok(TemplateView {
        points: points.chunks(2).map(|c| [c[0], c[1]]).collect(),
        peak,
        final_pose,
        features: out.features.reshape([t, 2, f / 2]),
    })
}

/// The motion-weighted end point of feature points `[T, 2, C]` (the `end-point` loss's).
fn end_point(points: &Tensor<B, 3>, sharpness: f32) -> Result<[f32; 2]> {
    let weights = motion_weights(motion(points), spread(points), sharpness);
    let r: Vec<f32> = weighted_end_point(points, weights).into_data().to_vec()?;
    Ok([r[0], r[1]])
}

fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The container slot (`-1`, `0`, `1`: the placing scenes' lateral rows at y = -0.2, 0 and
/// 0.2 m) nearest a final pose's gripper points (`[x, y, z]` three times).
fn slot(pose: &[f32]) -> i32 {
    (lateral(pose) / 0.2).round().clamp(-1.0, 1.0) as i32
}

/// The mean y of a pose's three gripper points.
fn lateral(pose: &[f32]) -> f32 {
    (pose[1] + pose[4] + pose[7]) / 3.0
}

/// The slot a template point in the robot's image stands for: the image's thirds across,
/// ordered as the final-pose head orders them (`gain`, the head's change of the predicted
/// lateral y per unit of image x).
fn column_slot(point: [f32; 2], gain: f32) -> i32 {
    let third = if point[0] < -1.0 / 3.0 {
        -1
    } else if point[0] > 1.0 / 3.0 {
        1
    } else {
        0
    };
    if gain < 0.0 {
        -third
    } else {
        third
    }
}

/// The final-pose head's change of the predicted lateral y per unit of image x (the mean
/// over its three y outputs of the x input's weight).
fn lateral_gain(theta: &ParamSet<B>) -> Result<f32> {
    let i = theta
        .index_of("pose.final.weight")
        .context("the run's policy has no final-pose head")?;
    let w: Vec<f32> = theta.get::<3>(i).into_data().to_vec()?; // [1, 2, P]: x's row first
    if w.len() != 18 {
        bail!("the final-pose head is not [2 -> 9] (a template point to gripper points)");
    }
    Ok((w[1] + w[4] + w[7]) / 3.0)
}

fn squared_error(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}

fn human_demo(dataset: &Dataset, index: usize) -> Result<HumanDemo> {
    match dataset.demo(index)?.to_demo() {
        Demo::Human(d) => Ok(d),
        _ => bail!("demo {index} of a human list is not a human demo"),
    }
}

fn robot_demo(dataset: &Dataset, index: usize) -> Result<RobotDemo> {
    match dataset.demo(index)?.to_demo() {
        Demo::Robot(d) => Ok(d),
        _ => bail!("demo {index} of a robot list is not a robot demo"),
    }
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: template_map RUN_DIR DATA_DIR [checkpoint=checkpoint|best|init] \
                 [tasks=12] [sharpness=20]";
    let run = PathBuf::from(args.next().context(usage)?);
    let data = PathBuf::from(args.next().context(usage)?);
    let (mut which, mut tasks, mut sharpness) = ("checkpoint".to_string(), 12usize, 20f32);
    for arg in args {
        let (k, v) = arg
            .split_once('=')
            .with_context(|| format!("argument '{arg}' is not key=value"))?;
        let bad = || format!("bad value '{v}' for {k}");
        match k {
            "checkpoint" => which = v.to_string(),
            "tasks" => tasks = v.parse().with_context(bad)?,
            "sharpness" => sharpness = v.parse().with_context(bad)?,
            _ => bail!("unknown key '{k}'"),
        }
    }
    let (learner, state, iteration) = load_daml(&run, &which)?;
    println!("{} ({which}, iteration {iteration})", run.display());
    let dataset = Dataset::open(&data, &DatasetOptions::default())
        .with_context(|| format!("opening dataset {}", data.display()))?;
    let state_dim = state.config.policy.state_dim;
    let theta = learner.theta();
    let demos: Vec<(String, usize, usize)> = dataset
        .tasks_in(Split::Validation)
        .filter_map(|t| Some((t.task.id.clone(), t.human.first()?.1, *t.robot.first()?)))
        .take(tasks)
        .collect();
    if demos.len() < 2 {
        bail!("too few validation tasks with human and robot demos");
    }
    let gain = lateral_gain(&theta)?;
    let (mut wins, mut sums, mut slots) = (0usize, [0f32; 5], [0usize; 5]);
    for (i, (id, human, robot)) in demos.iter().enumerate() {
        let own = human_demo(&dataset, *human)?;
        let other = human_demo(&dataset, demos[(i + 1) % demos.len()].1)?;
        let robot = robot_demo(&dataset, *robot)?;
        let phi_own = learner.adapt_to(&own)?.params().clone();
        let phi_other = learner.adapt_to(&other)?.params().clone();
        let video = video_observations(&own.frames, state_dim);
        let before = view(&learner, &theta, &video)?;
        let after = view(&learner, &phi_own, &video)?;
        let r = end_point(&before.features, sharpness)?;
        let last = |v: &TemplateView| v.points[v.points.len() - 1];
        let scene = robot_observations::<B>(&[&robot], &Default::default());
        let [own_r, other_r, unadapted_r] = [&phi_own, &phi_other, &theta]
            .map(|p| view(&learner, p, &scene))
            .map(|v| v.expect("the robot demo's view"));
        let error = |v: &TemplateView| squared_error(&v.final_pose, &robot.final_pose);
        let (e_own, e_other, e_none) = (error(&own_r), error(&other_r), error(&unadapted_r));
        wins += usize::from(e_own < e_other);
        let target = slot(&robot.final_pose);
        let picked = [&own_r, &other_r, &unadapted_r].map(|v| column_slot(v.points[0], gain));
        // The own template's point later in the robot demo (the arm carrying the item).
        let steps = own_r.points.len();
        let later = [steps / 2, steps - 1].map(|k| column_slot(own_r.points[k], gain));
        for (count, p) in slots.iter_mut().zip(picked.into_iter().chain(later)) {
            *count += usize::from(p == target);
        }
        for (s, v) in sums.iter_mut().zip([
            distance(last(&before), r),
            distance(last(&after), r),
            e_own,
            e_other,
            e_none,
        ]) {
            *s += v;
        }
        println!(
            "{id:<32} video: r ({:+.2}, {:+.2}), point to r {:.3} -> {:.3}, peak {:.4} -> {:.4} | \
             robot frame 1: point own ({:+.2}, {:+.2}) other ({:+.2}, {:+.2}) unadapted ({:+.2}, \
             {:+.2}), peak own {:.4}; final-pose error own {:.4} other {:.4} unadapted {:.4}; \
             target y {:+.3} (slot {target:+}), predicted y own {:+.3} other {:+.3} unadapted {:+.3}, \
             point's slot own {:+} other {:+} unadapted {:+}; own at the middle and last steps \
             ({:+.2}, {:+.2}) {:+}, ({:+.2}, {:+.2}) {:+}",
            r[0],
            r[1],
            distance(last(&before), r),
            distance(last(&after), r),
            before.peak,
            after.peak,
            own_r.points[0][0],
            own_r.points[0][1],
            other_r.points[0][0],
            other_r.points[0][1],
            unadapted_r.points[0][0],
            unadapted_r.points[0][1],
            own_r.peak,
            e_own,
            e_other,
            e_none,
            lateral(&robot.final_pose),
            lateral(&own_r.final_pose),
            lateral(&other_r.final_pose),
            lateral(&unadapted_r.final_pose),
            picked[0],
            picked[1],
            picked[2],
            own_r.points[steps / 2][0],
            own_r.points[steps / 2][1],
            later[0],
            own_r.points[steps - 1][0],
            own_r.points[steps - 1][1],
            later[1],
        );
    }
    let n = demos.len() as f32;
    println!(
        "mean over {} tasks: video point to r {:.3} -> {:.3}; final-pose error own {:.4}, other \
         {:.4}, unadapted {:.4}; own below other in {wins}/{}; the point in the target's slot \
         (the image's thirds across): own {}, other {}, unadapted {} of {}; own at the middle \
         step {}, at the last {}",
        demos.len(),
        sums[0] / n,
        sums[1] / n,
        sums[2] / n,
        sums[3] / n,
        sums[4] / n,
        demos.len(),
        slots[0],
        slots[1],
        slots[2],
        demos.len(),
        slots[3],
        slots[4]
    );
    Ok(())
}
