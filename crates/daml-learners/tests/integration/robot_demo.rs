//! Adapting on a robot demo with its actions (`MetaLearner::adapt_on_robot_demo`, the
//! evaluation's `domain = "robot"`, Table 3): every learner adapts on one, a learner whose
//! adaptation reads no actions exactly as on the demo's frames, and DAML with the
//! behavioural-cloning inner loss (`bc`, MIL) clones the demo's actions.

use crate::support;

use burn_ndarray::NdArray;
use daml_core::{MetaLearner, RobotDemo};
use daml_learners::{builtin_learners, LearnerSpec};
use daml_losses::builtin_losses;
use support::goal::{held_out, shapes};

type B = NdArray<f32>;

fn build(name: &str, options: serde_json::Value) -> Box<dyn MetaLearner> {
    let learners = builtin_learners::<B>();
    let losses = builtin_losses::<B>();
    learners.get(name).unwrap()(&LearnerSpec {
        options: &options,
        shapes: Some(&shapes()),
        seed: 5,
        losses: &losses,
        device: &Default::default(),
    })
    .unwrap()
}

fn policy() -> serde_json::Value {
    serde_json::json!({
        "conv": [{"filters": 4, "kernel": 3, "stride": 1}],
        "bias_transform_dim": 8,
        "hidden": [16],
    })
}

fn daml(loss: &str, zero_inner_state: bool) -> Box<dyn MetaLearner> {
    build(
        "daml",
        serde_json::json!({
            "policy": policy(),
            "loss": {"name": loss},
            "inner_lr": 0.5,
            "zero_inner_state": zero_inner_state,
        }),
    )
}

/// The commands of `policy` on every step of `demo`.
fn commands(policy: &mut dyn daml_core::AdaptedPolicy, demo: &RobotDemo) -> Vec<f32> {
    policy.reset();
    (0..demo.frames.t)
        .flat_map(|t| {
            policy
                .act(demo.frames.frame(t), None, demo.states.row(t))
                .unwrap()
                .command
        })
        .collect()
}

/// A task's robot demo whose inner demo frames are the human video of the goal problem
/// (blank robot frames would give every video-only learner the same adaptation).
fn demo() -> RobotDemo {
    let task = held_out(11, 1).tasks.remove(0);
    RobotDemo {
        frames: task.human.frames.clone(),
        ..task.robot
    }
}

#[test]
fn a_learner_that_reads_no_actions_adapts_on_the_demos_frames() {
    let demo = demo();
    for name in builtin_learners::<B>().names() {
        let options = match name {
            "daml" => serde_json::json!({"policy": policy(), "inner_lr": 0.5}),
            _ => serde_json::json!({"policy": policy()}),
        };
        let learner = build(name, options);
        let on_demo = commands(&mut *learner.adapt_on_robot_demo(&demo).unwrap(), &demo);
        let on_frames = commands(&mut *learner.adapt(&demo.video()).unwrap(), &demo);
        assert_eq!(on_demo, on_frames, "{name}");
    }
}

#[test]
fn daml_with_the_bc_loss_clones_the_robot_demos_actions() {
    let demo = demo();
    let learner = daml("bc", true);
    // A video has no actions to clone.
    let e = learner.adapt(&demo.video()).err().unwrap().to_string();
    assert!(e.contains("needs a demo with actions"), "{e}");
    let adapted = commands(&mut *learner.adapt_on_robot_demo(&demo).unwrap(), &demo);
    let unadapted = commands(&mut *learner.unadapted().unwrap(), &demo);
    assert_ne!(adapted, unadapted, "the inner step changed nothing");
    // The same frames with other actions adapt differently: the actions are read.
    let mut other = demo.clone();
    for a in &mut other.actions.data {
        *a = -*a;
    }
    let other_actions = commands(&mut *learner.adapt_on_robot_demo(&other).unwrap(), &demo);
    assert_ne!(adapted, other_actions);
    // With `zero_inner_state` the demo's states do not reach the inner step; without it
    // they do.
    let mut other_states = demo.clone();
    for s in &mut other_states.states.data {
        *s += 0.5;
    }
    let moved =
        |l: &dyn MetaLearner| commands(&mut *l.adapt_on_robot_demo(&other_states).unwrap(), &demo);
    assert_eq!(moved(&*learner), adapted);
    let with_states = daml("bc", false);
    let adapted_with_states =
        commands(&mut *with_states.adapt_on_robot_demo(&demo).unwrap(), &demo);
    assert_ne!(moved(&*with_states), adapted_with_states);
}
