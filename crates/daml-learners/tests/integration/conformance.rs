//! The conformance suite of the learner registry: every registered learner, taken from the
//! registry (not by a list of names), on the synthetic "go to the goal" problem
//! (`support/goal.rs`, the problem of `synthetic.rs`):
//!
//! - after meta-training, the policy adapted to a held-out task's human video acts better
//!   than the unadapted one, by a clear margin (closed-loop `act` on the robot demo's steps);
//! - a checkpoint through JSON text resumes bit for bit, and a state of another learner or
//!   with other options is refused with a clear error;
//! - a warm start takes the policy (the unadapted actions agree), or the policy and the
//!   adaptation (the adapted actions agree too), of a trained learner of its kind and keeps
//!   its own options, or is refused by name and changes nothing; another learner's state is
//!   always refused;
//! - export names are unique and fit their values;
//! - a non-finite step is refused and changes nothing;
//! - unknown options are refused, naming the option and the learner;
//! - adapted policies reset and refuse observations of the wrong size.
//!
//! The sizes are tiny so the suite runs in seconds on two cores. A learner's tiny options are
//! given by [`tiny_options`]; a learner it does not know gets `{"policy": ...}` (the
//! convention of the built-in learners: the shared architecture under `policy`).

use crate::support;

use burn_ndarray::NdArray;
use daml_core::{CoreError, DataShapes, MetaBatch, MetaLearner, WarmStartParts};
use daml_learners::{builtin_learners, LearnerSpec};
use daml_losses::builtin_losses;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::goal::{batch, held_out, shapes, SIZE};

type B = NdArray<f32>;

fn tiny_policy() -> serde_json::Value {
    serde_json::json!({
        "conv": [{"filters": 4, "kernel": 3, "stride": 1}],
        "bias_transform_dim": 8,
        "hidden": [32, 32],
    })
}

/// Options that make learner `name` tiny (and quick to train on the goal problem).
fn tiny_options(name: &str) -> serde_json::Value {
    let policy = tiny_policy();
    match name {
        "daml" => serde_json::json!({
            "policy": policy,
            "loss": {
                "name": "temporal",
                "options": {"layers": [{"filters": 16, "kernel": 3}, {"filters": 8, "kernel": 1}]},
            },
            "inner_lr": 0.1,
            "adam": {"lr": 3e-3},
        }),
        "contextual" => serde_json::json!({
            "policy": policy,
            "hidden": [32, 32, 32],
            "adam": {"lr": 3e-3},
        }),
        "da-lstm" => serde_json::json!({
            "policy": policy,
            "lstm_hidden": 32,
            "adam": {"lr": 3e-3},
        }),
        _ => serde_json::json!({"policy": policy}),
    }
}

fn build(
    name: &str,
    options: &serde_json::Value,
    shapes: Option<&DataShapes>,
) -> Result<Box<dyn MetaLearner>, daml_learners::LearnerError> {
    let learners = builtin_learners::<B>();
    let losses = builtin_losses::<B>();
    let ctor = learners.get(name).unwrap();
    ctor(&LearnerSpec {
        options,
        shapes,
        seed: 3,
        losses: &losses,
        device: &Default::default(),
    })
}

fn names() -> Vec<String> {
    let names: Vec<String> = builtin_learners::<B>()
        .names()
        .iter()
        .map(|n| n.to_string())
        .collect();
    assert!(names.len() >= 3, "{names:?}");
    names
}

/// Mean squared action error of `act` over the robot demos' steps of `tasks`, with each
/// task's own human video (`adapted`) or no demo.
fn closed_loop_error(learner: &dyn MetaLearner, tasks: &MetaBatch, adapted: bool) -> f64 {
    let (mut total, mut count) = (0.0, 0);
    for task in &tasks.tasks {
        let mut policy = if adapted {
            learner.adapt(&task.human).unwrap()
        } else {
            learner.unadapted().unwrap()
        };
        policy.reset();
        let robot = &task.robot;
        for t in 0..robot.frames.t {
            let a = policy
                .act(robot.frames.frame(t), None, robot.states.row(t))
                .unwrap();
            for (p, y) in a.command.iter().zip(robot.actions.row(t)) {
                total += ((p - y) as f64).powi(2);
                count += 1;
            }
        }
    }
    total / count as f64
}

#[test]
fn every_learner_adapts_to_the_human_video() {
    let test = held_out(99, 32);
    for name in names() {
        let clock = std::time::Instant::now();
        let mut learner = build(&name, &tiny_options(&name), Some(&shapes())).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let before = closed_loop_error(&*learner, &test, true);
        for _ in 0..300 {
            learner.meta_train_step(&batch(&mut rng, 8)).unwrap();
        }
        let adapted = closed_loop_error(&*learner, &test, true);
        let unadapted = closed_loop_error(&*learner, &test, false);
        let validation = learner.evaluate(&test).unwrap();
        eprintln!(
            "{name}: held-out action MSE adapted {adapted:.4}, unadapted {unadapted:.4} (before training {before:.4}); validation bc {:.4}; {:.1} s",
            validation.bc_loss,
            clock.elapsed().as_secs_f64()
        );
        // With no demo the best a policy can do is the mean goal: an error of about the
        // goals' variance (0.21 per dimension).
        assert!(
            adapted < 0.25 * unadapted,
            "{name}: adapted {adapted} is not clearly below unadapted {unadapted}"
        );
        assert!(
            adapted < 0.5 * before,
            "{name}: {adapted} vs {before} before training"
        );
        assert!(validation.bc_loss.is_finite() && validation.grad_norm.is_none());
    }
}

#[test]
fn every_learner_resumes_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let batches: Vec<_> = (0..4).map(|_| batch(&mut rng, 2)).collect();
    for name in names() {
        let options = tiny_options(&name);
        let mut straight = build(&name, &options, Some(&shapes())).unwrap();
        let mut first = build(&name, &options, Some(&shapes())).unwrap();
        assert_eq!(
            straight.state_json().unwrap(),
            first.state_json().unwrap(),
            "{name}: two learners built alike differ"
        );
        for b in &batches[..2] {
            straight.meta_train_step(b).unwrap();
            first.meta_train_step(b).unwrap();
        }
        let text = serde_json::to_string(&first.state_json().unwrap()).unwrap();
        let mut resumed = build(&name, &first.options_json().unwrap(), None).unwrap();
        resumed
            .load_state_json(&serde_json::from_str(&text).unwrap())
            .unwrap();
        assert_eq!(
            resumed.options_json().unwrap(),
            first.options_json().unwrap()
        );
        for b in &batches[2..] {
            let a = straight.meta_train_step(b).unwrap();
            let r = resumed.meta_train_step(b).unwrap();
            assert_eq!(a, r, "{name}");
            assert!(a.grad_norm.is_some_and(f64::is_finite), "{name}");
        }
        assert_eq!(
            straight.state_json().unwrap(),
            resumed.state_json().unwrap(),
            "{name}"
        );
        // The adapted policies of the two act alike, bit for bit.
        let demo = &batches[0].tasks[0].human;
        let robot = &batches[0].tasks[0].robot;
        let act = |l: &dyn MetaLearner| {
            l.adapt(demo)
                .unwrap()
                .act(robot.frames.frame(0), None, robot.states.row(0))
                .unwrap()
        };
        assert_eq!(act(&*straight), act(&*resumed), "{name}");
        // A state with other options, or of another learner, is refused by name.
        let mut other_options = options.clone();
        other_options["adam"] = serde_json::json!({"lr": 1e-4});
        let mut other = build(&name, &other_options, Some(&shapes())).unwrap();
        let e = other
            .load_state_json(&straight.state_json().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("checkpoint") && e.contains("options"),
            "{name}: {e}"
        );
        for theirs in names().into_iter().filter(|n| *n != name) {
            let state = build(&theirs, &tiny_options(&theirs), Some(&shapes()))
                .unwrap()
                .state_json()
                .unwrap();
            let before = other.state_json().unwrap();
            let e = other.load_state_json(&state).unwrap_err().to_string();
            assert!(e.contains("checkpoint"), "{name} loading {theirs}: {e}");
            assert_eq!(other.state_json().unwrap(), before, "{name}");
        }
    }
}

#[test]
fn every_learner_warm_starts_or_refuses_by_name() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let batches: Vec<_> = (0..2).map(|_| batch(&mut rng, 2)).collect();
    let (human, robot) = (&batches[0].tasks[0].human, &batches[0].tasks[0].robot);
    let unadapted_action = |l: &dyn MetaLearner| {
        l.unadapted()
            .unwrap()
            .act(robot.frames.frame(0), None, robot.states.row(0))
            .unwrap()
    };
    let adapted_action = |l: &dyn MetaLearner| {
        l.adapt(human)
            .unwrap()
            .act(robot.frames.frame(0), None, robot.states.row(0))
            .unwrap()
    };
    for name in names() {
        let options = tiny_options(&name);
        let mut source = build(&name, &options, Some(&shapes())).unwrap();
        for b in &batches {
            source.meta_train_step(b).unwrap();
        }
        // Another optimiser setting: only the policy (and the loss) have to match.
        let mut target_options = options.clone();
        target_options["adam"] = serde_json::json!({"lr": 1e-4});
        for take in [WarmStartParts::Policy, WarmStartParts::PolicyAndLoss] {
            let mut target = build(&name, &target_options, Some(&shapes())).unwrap();
            assert_ne!(
                unadapted_action(&*target),
                unadapted_action(&*source),
                "{name}: training did not change the policy"
            );
            let before = target.state_json().unwrap();
            match target.warm_start_json(&source.state_json().unwrap(), take) {
                Ok(()) => {
                    assert_eq!(
                        unadapted_action(&*target),
                        unadapted_action(&*source),
                        "{name} {take:?}: the policy was not taken"
                    );
                    if take == WarmStartParts::PolicyAndLoss {
                        assert_eq!(
                            adapted_action(&*target),
                            adapted_action(&*source),
                            "{name}: the adaptation was not taken"
                        );
                    }
                    assert_eq!(
                        target.options_json().unwrap(),
                        build(&name, &target_options, Some(&shapes()))
                            .unwrap()
                            .options_json()
                            .unwrap(),
                        "{name}: a warm start changed the options"
                    );
                    let stats = target.meta_train_step(&batches[0]).unwrap();
                    assert!(stats.meta_loss.is_finite(), "{name}");
                }
                Err(CoreError::Unsupported(m)) => {
                    assert!(m.contains(&name), "{name}: {m}");
                    assert_eq!(target.state_json().unwrap(), before, "{name}");
                }
                Err(e) => panic!("{name} {take:?}: warm start from its own kind failed: {e}"),
            }
            // Another learner's state is refused and changes nothing.
            for theirs in names().into_iter().filter(|n| *n != name) {
                let state = build(&theirs, &tiny_options(&theirs), Some(&shapes()))
                    .unwrap()
                    .state_json()
                    .unwrap();
                let before = target.state_json().unwrap();
                assert!(
                    target.warm_start_json(&state, take).is_err(),
                    "{name} took {theirs}'s parameters"
                );
                assert_eq!(target.state_json().unwrap(), before, "{name}");
            }
        }
    }
}

#[test]
fn every_learner_exports_named_parameters() {
    for name in names() {
        let learner = build(&name, &tiny_options(&name), Some(&shapes())).unwrap();
        let params = learner.named_params().unwrap();
        assert!(!params.specs.is_empty(), "{name}");
        assert_eq!(params.specs.len(), params.values.len(), "{name}");
        params.validate().unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for s in &params.specs {
            assert!(!s.name.is_empty(), "{name}: an unnamed parameter");
            assert!(seen.insert(s.name.clone()), "{name}: {} twice", s.name);
        }
        assert!(
            params
                .specs
                .iter()
                .any(|s| s.name.contains("conv.0.weight")),
            "{name}: {:?}",
            seen
        );
    }
}

#[test]
fn every_learner_refuses_a_non_finite_step() {
    for name in names() {
        let mut options = tiny_options(&name);
        options["adam"] = serde_json::json!({"lr": 1e30});
        let mut learner = build(&name, &options, Some(&shapes())).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // NaN in the data is refused before anything runs.
        let mut bad = batch(&mut rng, 2);
        bad.tasks[0].robot.actions.data[0] = f32::NAN;
        let before = learner.state_json().unwrap();
        assert!(matches!(
            learner.meta_train_step(&bad),
            Err(CoreError::NonFinite { .. })
        ));
        assert_eq!(learner.state_json().unwrap(), before, "{name}");
        // Steps of 1e30 blow the parameters up; the first non-finite step is refused.
        let mut refused = false;
        for _ in 0..50 {
            let before = learner.state_json().unwrap();
            match learner.meta_train_step(&batch(&mut rng, 2)) {
                Ok(_) => continue,
                Err(CoreError::NonFinite { what, .. }) => {
                    assert!(!what.is_empty());
                    assert_eq!(learner.state_json().unwrap(), before, "{name}");
                    refused = true;
                    break;
                }
                Err(e) => panic!("{name}: unexpected error {e}"),
            }
        }
        assert!(refused, "{name}: steps of 1e30 never diverged");
    }
}

#[test]
fn every_learner_names_bad_options_and_bad_inputs() {
    for name in names() {
        let mut options = tiny_options(&name);
        options["no_such_option"] = serde_json::json!(1);
        let e = build(&name, &options, Some(&shapes()))
            .err()
            .unwrap_or_else(|| panic!("{name} accepted an unknown option"))
            .to_string();
        assert!(
            e.contains("no_such_option") && e.contains(&name),
            "{name}: {e}"
        );
        let mut options = tiny_options(&name);
        options["policy"]["conv"] = serde_json::json!([]);
        let e = build(&name, &options, Some(&shapes()))
            .err()
            .unwrap_or_else(|| panic!("{name} accepted an empty conv stack"))
            .to_string();
        assert!(e.contains("conv"), "{name}: {e}");
        // Inputs of the wrong size are errors, not panics.
        let learner = build(&name, &tiny_options(&name), Some(&shapes())).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let b = batch(&mut rng, 1);
        let mut wrong = b.clone();
        wrong.tasks[0].human.frames = daml_core::Frames::zeros(4, 3, SIZE + 2, SIZE + 2);
        assert!(learner.adapt(&wrong.tasks[0].human).is_err(), "{name}");
        let t = wrong.tasks[0].robot.frames.t;
        wrong.tasks[0].robot.frames = daml_core::Frames::zeros(t, 3, SIZE + 2, SIZE + 2);
        assert!(learner.evaluate(&wrong).is_err(), "{name}");
        let mut policy = learner.adapt(&b.tasks[0].human).unwrap();
        assert!(policy.act(&[0.0; 5], None, &[0.0, 0.0]).is_err(), "{name}");
        let rgb = b.tasks[0].robot.frames.frame(0);
        assert!(policy.act(rgb, None, &[0.0; 3]).is_err(), "{name}");
        let first = policy.act(rgb, None, &[0.1, 0.2]).unwrap();
        policy.reset();
        assert_eq!(policy.act(rgb, None, &[0.1, 0.2]).unwrap(), first, "{name}");
    }
}
