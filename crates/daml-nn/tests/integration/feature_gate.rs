//! The per-channel feature gate: an adapted `[C]` parameter that scales each channel's
//! feature point before the pose heads and the fully connected layers.

use crate::support::{adapted_names, clip};
use burn_ndarray::NdArray;
use daml_core::{ParamSet, Policy};
use daml_nn::{ConvLayerConfig, ConvPolicy, PolicyConfig};

type B = NdArray<f32>;

fn policy(feature_gate: bool) -> ConvPolicy {
    ConvPolicy::new(PolicyConfig {
        image_height: 8,
        image_width: 8,
        conv: vec![ConvLayerConfig {
            filters: 3,
            kernel: 3,
            stride: 1,
        }],
        hidden: vec![4],
        action_dim: 2,
        state_dim: 2,
        bias_transform_dim: 0,
        feature_gate,
        ..Default::default()
    })
    .unwrap()
}

fn features(p: &ConvPolicy, params: &ParamSet<B>) -> Vec<f32> {
    p.forward(params, &clip())
        .features
        .into_data()
        .to_vec()
        .unwrap()
}

#[test]
fn the_gate_is_one_adapted_scale_per_channel_and_starts_as_the_identity() {
    let gated = policy(true);
    let spec = gated
        .specs()
        .iter()
        .find(|s| s.name == "feature_gate")
        .cloned()
        .expect("feature_gate parameter");
    assert_eq!(spec.shape, vec![3]);
    assert!(spec.adapt, "the inner step must adapt the gate");
    assert!(policy(false)
        .specs()
        .iter()
        .all(|s| s.name != "feature_gate"));

    // With the gate at 1 the feature points are those of the ungated policy.
    let device = Default::default();
    let gated_params: ParamSet<B> = gated.init_values(5).unwrap().to_param_set(&device);
    let plain = policy(false);
    let plain_params: ParamSet<B> = plain.init_values(5).unwrap().to_param_set(&device);
    assert_eq!(
        features(&gated, &gated_params),
        features(&plain, &plain_params)
    );
}

#[test]
fn a_gate_value_scales_its_channels_x_and_y() {
    let p = policy(true);
    let device = Default::default();
    let mut values = p.init_values(5).unwrap();
    let before: ParamSet<B> = values.to_param_set(&device);
    let f0 = features(&p, &before);
    let i = p
        .specs()
        .iter()
        .position(|s| s.name == "feature_gate")
        .unwrap();
    values.values[i] = vec![1.0, 0.0, 2.0];
    let after: ParamSet<B> = values.to_param_set(&device);
    let f1 = features(&p, &after);
    // [N, T, 2C]: the C x-coordinates, then the C y-coordinates, per frame.
    for t in 0..2 {
        for (c, g) in [1.0f32, 0.0, 2.0].into_iter().enumerate() {
            for axis in 0..2 {
                let k = t * 6 + axis * 3 + c;
                assert!((f1[k] - g * f0[k]).abs() < 1e-6, "frame {t} channel {c}");
            }
        }
    }
}

#[test]
fn adapting_only_the_gate_leaves_every_other_parameter_to_meta_training() {
    let config = PolicyConfig {
        adapted_params: daml_nn::AdaptedParams::FeatureGate,
        ..policy(true).config().clone()
    };
    let gate_only = ConvPolicy::new(config.clone()).unwrap();
    let adapted = adapted_names(&gate_only);
    assert_eq!(adapted, ["feature_gate"]);
    // The default adapts the layers as well.
    let all = policy(true);
    assert!(all.specs().iter().filter(|s| s.adapt).count() > 1);
    // Without a gate there is nothing to adapt: a clear configuration error.
    let err = ConvPolicy::new(PolicyConfig {
        feature_gate: false,
        ..config
    })
    .expect_err("gate-only adaptation without a gate must be refused");
    assert!(err.to_string().contains("feature_gate = true"), "{err}");
}
