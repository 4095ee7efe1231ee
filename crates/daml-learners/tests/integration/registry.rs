//! The learner registry and DAML through `Box<dyn MetaLearner>`: options, data shapes,
//! checkpoint state (bitwise resume), refused non-finite steps, export names, adaptation.

use burn_ndarray::NdArray;
use daml_core::{dummy::dummy_meta_batch, CoreError, DataShapes, MetaLearner};
use daml_learners::{builtin_learners, LearnerSpec};
use daml_losses::builtin_losses;

type B = NdArray<f32>;

fn shapes() -> DataShapes {
    DataShapes {
        scene: "dummy".into(),
        image_height: 8,
        image_width: 8,
        depth: false,
        state_dim: 9,
        action_dim: 7,
        gripper: false,
        final_pose_dim: 0,
        contact_pose: false,
    }
}

/// A tiny DAML as a run config would give it: options JSON, fitted to the dummy data.
fn options(lr: f64) -> serde_json::Value {
    serde_json::json!({
        "policy": {
            "conv": [{"filters": 4, "kernel": 3, "stride": 2}],
            "hidden": [16],
            "aux_poses": [],
        },
        "adam": {"lr": lr},
    })
}

fn build(
    options: &serde_json::Value,
    shapes: Option<&DataShapes>,
) -> Result<Box<dyn MetaLearner>, daml_learners::LearnerError> {
    let learners = builtin_learners::<B>();
    let losses = builtin_losses::<B>();
    let ctor = learners.get("daml").unwrap();
    ctor(&LearnerSpec {
        options,
        shapes,
        seed: 5,
        losses: &losses,
        device: &Default::default(),
    })
}

#[test]
fn unknown_learners_and_bad_options_are_named() {
    let e = builtin_learners::<B>()
        .get("no-such-learner")
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("no-such-learner") && e.contains("daml") && e.contains("da-lstm"),
        "{e}"
    );
    let e = build(&serde_json::json!({"inner_stepz": 2}), Some(&shapes()))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("inner_stepz") && e.contains("daml"), "{e}");
    let mut with_contact = options(1e-2);
    with_contact["policy"]["aux_poses"] = serde_json::json!(["contact"]);
    let e = build(&with_contact, Some(&shapes()))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("contact pose") && e.contains("dummy"), "{e}");
}

#[test]
fn the_constructor_fits_the_shapes_and_records_the_resolved_options() {
    let learner = build(&options(1e-2), Some(&shapes())).unwrap();
    assert_eq!(learner.name(), "daml");
    let s = learner.shapes();
    assert_eq!(
        (s.image_height, s.state_dim, s.action_dim),
        (8, 9, 7),
        "{s:?}"
    );
    let resolved = learner.options_json().unwrap();
    assert_eq!(resolved["seed"], 5);
    assert_eq!(resolved["policy"]["state_dim"], 9);
    // Rebuilt from its resolved options without shapes, it is the same learner.
    let again = build(&resolved, None).unwrap();
    assert_eq!(again.state_json().unwrap(), learner.state_json().unwrap());
}

#[test]
fn state_round_trip_resumes_bit_for_bit() {
    let batches: Vec<_> = (0..4).map(|i| dummy_meta_batch(2, 4, 8, 9, 7, i)).collect();
    let mut straight = build(&options(1e-2), Some(&shapes())).unwrap();
    let mut first = build(&options(1e-2), Some(&shapes())).unwrap();
    for b in &batches[..2] {
        straight.meta_train_step(b).unwrap();
        first.meta_train_step(b).unwrap();
    }
    // Through the JSON text, as a checkpoint file holds it.
    let text = serde_json::to_string(&first.state_json().unwrap()).unwrap();
    let mut resumed = build(&first.options_json().unwrap(), None).unwrap();
    resumed
        .load_state_json(&serde_json::from_str(&text).unwrap())
        .unwrap();
    for b in &batches[2..] {
        let a = straight.meta_train_step(b).unwrap();
        let r = resumed.meta_train_step(b).unwrap();
        assert_eq!(a, r);
        assert!(a.grad_norm.is_some_and(f64::is_finite));
    }
    assert_eq!(
        straight.state_json().unwrap(),
        resumed.state_json().unwrap()
    );
    // A state of a learner with other options is refused with a clear error.
    let mut other = build(&options(1e-3), Some(&shapes())).unwrap();
    let e = other
        .load_state_json(&straight.state_json().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("checkpoint DAML state"), "{e}");
    let e = other
        .load_state_json(&serde_json::json!({"theta": 1}))
        .unwrap_err()
        .to_string();
    assert!(e.contains("checkpoint DAML state"), "{e}");
}

#[test]
fn a_non_finite_step_is_refused_and_changes_nothing() {
    let mut learner = build(&options(1e30), Some(&shapes())).unwrap();
    for i in 0..50 {
        let before = learner.state_json().unwrap();
        match learner.meta_train_step(&dummy_meta_batch(2, 4, 8, 9, 7, i)) {
            Ok(_) => continue,
            Err(CoreError::NonFinite { .. }) => {
                assert_eq!(learner.state_json().unwrap(), before);
                return;
            }
            Err(e) => panic!("unexpected error {e}"),
        }
    }
    panic!("an Adam step of 1e30 never diverged");
}

#[test]
fn export_names_and_adapted_policies() {
    let learner = build(&options(1e-2), Some(&shapes())).unwrap();
    let params = learner.named_params().unwrap();
    assert!(params.specs.iter().any(|s| s.name == "conv.0.weight"));
    assert!(params.specs.iter().any(|s| s.name.starts_with("loss.")));
    assert_eq!(params.specs.len(), params.values.len());
    let batch = dummy_meta_batch(1, 4, 8, 9, 7, 9);
    let demo = &batch.tasks[0].human;
    let (rgb, state) = (vec![0.5; 3 * 8 * 8], vec![0.0; 9]);
    for mut policy in [learner.adapt(demo).unwrap(), learner.unadapted().unwrap()] {
        let a = policy.act(&rgb, None, &state).unwrap();
        assert_eq!(a.command.len(), 7);
        policy.reset();
        assert!(policy.act(&rgb, None, &state).is_ok());
    }
    // A demo of the wrong size is an error, not a panic.
    let small = dummy_meta_batch(1, 4, 6, 9, 7, 9);
    assert!(learner.adapt(&small.tasks[0].human).is_err());
}
