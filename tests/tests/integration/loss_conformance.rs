//! Conformance suite over every registered adaptation loss: each one meta-trains DAML
//! without error, changes the policy, lowers the meta-loss on a fixed batch, and adapts
//! from a demo of the kind it accepts.

use burn_ndarray::NdArray;
use daml_core::{dummy::dummy_meta_batch, MetaBatch, MetaLearner};
use daml_core::{AdaptationLoss, AuxPose};
use daml_learners::{Daml, DamlConfig, LossSelection};
use daml_losses::{builtin_losses, LossSpec};
use daml_nn::{ConvLayerConfig, PolicyConfig};

type B = NdArray<f32>;

fn tiny(loss: &str) -> DamlConfig {
    DamlConfig {
        policy: PolicyConfig {
            image_height: 8,
            image_width: 8,
            conv: vec![ConvLayerConfig {
                filters: 4,
                kernel: 3,
                stride: 2,
            }],
            hidden: vec![16],
            // Every loss must work with a policy whose pose head reads the point of a
            // template map (the `end-point` loss needs the point, `end-map` the map).
            aux_poses: vec![AuxPose::Final],
            pose_template: true,
            ..PolicyConfig::small()
        },
        loss: LossSelection {
            name: loss.into(),
            options: serde_json::Value::Null,
        },
        adam: daml_learners::AdamConfig {
            lr: 1e-2,
            ..Default::default()
        },
        ..DamlConfig::default()
    }
}

fn batch_for(needs_actions: bool) -> MetaBatch {
    let mut batch = dummy_meta_batch(3, 12, 8, 9, 7, 4);
    if needs_actions {
        for t in &mut batch.tasks {
            t.inner_actions = Some(t.robot.clone());
        }
    }
    batch
}

#[test]
fn every_registered_loss_meta_trains_and_adapts() {
    let registry = builtin_losses::<B>();
    assert!(registry.names().len() >= 3);
    for name in registry.names() {
        let mut learner = Daml::<B>::new(tiny(name), &Default::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let loss = (registry.get(name).unwrap())(&LossSpec {
            feature_dim: 8,
            hidden_dim: 16,
            options: &serde_json::Value::Null,
        })
        .unwrap();
        let needs_actions = AdaptationLoss::<B>::needs_actions(&*loss);
        let batch = batch_for(needs_actions);
        let before = learner
            .evaluate(&batch)
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .meta_loss;
        for _ in 0..15 {
            learner
                .meta_train_step(&batch)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        let after = learner.evaluate(&batch).unwrap().meta_loss;
        assert!(
            after.is_finite() && after < before,
            "{name}: meta-loss {before} -> {after}"
        );
        let demo = &batch.tasks[0].human;
        match learner.adapt(demo) {
            Ok(mut adapted) => {
                assert!(
                    !needs_actions,
                    "{name} adapted from a video although it needs actions"
                );
                let action = daml_core::AdaptedPolicy::act(
                    &mut adapted,
                    demo.frames.frame(0),
                    None,
                    &[0.0; 9],
                )
                .unwrap();
                assert_eq!(action.command.len(), 7, "{name}");
            }
            Err(e) => assert!(needs_actions, "{name}: {e}"),
        }
    }
}
