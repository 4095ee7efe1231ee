//! Bad configs and bad batches fail with clear errors, never a panic.

use burn_ndarray::NdArray;
use daml_core::{dummy::dummy_meta_batch, parse_toml_config, MetaLearner};
use daml_learners::{Daml, DamlConfig, LossSelection};
use daml_nn::PolicyConfig;

type B = NdArray<f32>;

#[test]
fn unknown_field_names_the_file_and_the_field() {
    let err = parse_toml_config::<DamlConfig>("inner_stepz = 2\n", "experiments/x.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("experiments/x.toml") && err.contains("inner_stepz"),
        "{err}"
    );
    let err = parse_toml_config::<DamlConfig>("[policy]\nhiden = [50]\n", "p.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("hiden"), "{err}");
}

#[test]
fn wrong_shapes_in_the_config_are_named() {
    let cfg: DamlConfig = parse_toml_config("[policy]\nhidden = []\n", "p.toml").unwrap();
    let err = Daml::<B>::new(cfg, &Default::default())
        .err()
        .expect("empty hidden layers must fail")
        .to_string();
    assert!(err.contains("hidden"), "{err}");
    let cfg: DamlConfig = parse_toml_config("[policy]\nimage_height = 2\nimage_width = 2\n[[policy.conv]]\nfilters = 4\nkernel = 4\nstride = 1\n", "p.toml").unwrap();
    let err = Daml::<B>::new(cfg, &Default::default())
        .err()
        .expect("an even kernel must fail")
        .to_string();
    assert!(err.contains("conv[0]"), "{err}");
    let err = parse_toml_config::<DamlConfig>("inner_steps = \"two\"\n", "p.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("inner_steps") || err.contains("invalid type"),
        "{err}"
    );
}

#[test]
fn unknown_loss_lists_the_registered_ones() {
    let cfg = DamlConfig {
        loss: LossSelection {
            name: "tempral".into(),
            options: serde_json::Value::Null,
        },
        ..DamlConfig::default()
    };
    let err = Daml::<B>::new(cfg, &Default::default())
        .err()
        .expect("unknown loss must fail")
        .to_string();
    assert!(
        err.contains("tempral")
            && err.contains(&daml_losses::builtin_losses::<B>().names().join(", ")),
        "{err}"
    );
    let cfg = DamlConfig {
        loss: LossSelection {
            name: "temporal".into(),
            options: serde_json::json!({"layerz": []}),
        },
        ..DamlConfig::default()
    };
    let err = Daml::<B>::new(cfg, &Default::default())
        .err()
        .expect("bad loss options must fail")
        .to_string();
    assert!(err.contains("layerz"), "{err}");
}

#[test]
fn a_batch_that_does_not_fit_the_policy_is_an_error() {
    let cfg = DamlConfig {
        policy: PolicyConfig {
            image_height: 8,
            image_width: 8,
            ..PolicyConfig::small()
        },
        ..DamlConfig::default()
    };
    let mut learner = Daml::<B>::new(cfg, &Default::default()).unwrap();
    let batch = dummy_meta_batch(2, 4, 12, 9, 7, 0);
    let err = learner.meta_train_step(&batch).unwrap_err().to_string();
    assert!(err.contains("frame height"), "{err}");
    let mut batch = dummy_meta_batch(2, 4, 8, 9, 7, 0);
    batch.tasks[1].robot.actions.data.pop();
    let err = learner.meta_train_step(&batch).unwrap_err().to_string();
    assert!(err.contains("robot demo actions"), "{err}");
    let mut batch = dummy_meta_batch(2, 4, 8, 9, 7, 0);
    batch.tasks[0].human.frames.data[3] = f32::NAN;
    let err = learner.meta_train_step(&batch).unwrap_err().to_string();
    assert!(err.contains("non-finite"), "{err}");
}
