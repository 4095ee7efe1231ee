//! The pose heads' attention: adapted `[C]` logits that choose which channel's feature
//! point the auxiliary poses are read from.

use crate::support::{adapted_names, clip, pose_head_policy};
use burn_ndarray::NdArray;
use daml_core::{ParamSet, Policy};
use daml_nn::{AdaptedParams, ConvLayerConfig, ConvPolicy, PolicyConfig};

type B = NdArray<f32>;

fn config(adapted_params: AdaptedParams) -> PolicyConfig {
    let conv = vec![ConvLayerConfig {
        filters: 3,
        kernel: 3,
        stride: 1,
    }];
    PolicyConfig {
        pose_attention: true,
        ..pose_head_policy(conv, adapted_params)
    }
}

#[test]
fn a_peaked_attention_reads_the_pose_from_one_channel() {
    let p = ConvPolicy::new(config(AdaptedParams::All)).unwrap();
    let device = Default::default();
    let specs = p.specs();
    let index = |name: &str| specs.iter().position(|s| s.name == name).unwrap();
    let (logits, weight, bias) = (
        index("pose.attention"),
        index("pose.final.weight"),
        index("pose.final.bias"),
    );
    assert_eq!(specs[logits].shape, vec![3]);
    assert!(specs[logits].adapt);
    // The pose head reads a 2-D point.
    assert_eq!(specs[weight].shape, vec![2, 2]);
    let mut values = p.init_values(3).unwrap();
    values.values[logits] = vec![-30.0, 30.0, -30.0];
    values.values[weight] = vec![1.0, 0.0, 0.0, 1.0];
    values.values[bias] = vec![0.0, 0.0];
    let params: ParamSet<B> = values.to_param_set(&device);
    let out = p.forward(&params, &clip());
    let f: Vec<f32> = out.features.into_data().to_vec().unwrap();
    let pose: Vec<f32> = out.poses[0].clone().into_data().to_vec().unwrap();
    // [N, T, 2C] laid out [x_1..x_C, y_1..y_C]: channel 1 is (f[1], f[4]) in frame 0.
    for t in 0..2 {
        assert!((pose[2 * t] - f[6 * t + 1]).abs() < 1e-5, "frame {t} x");
        assert!((pose[2 * t + 1] - f[6 * t + 4]).abs() < 1e-5, "frame {t} y");
    }
}

#[test]
fn adapting_only_the_attention_leaves_the_rest_to_meta_training() {
    let p = ConvPolicy::new(config(AdaptedParams::PoseAttention)).unwrap();
    let adapted = adapted_names(&p);
    assert_eq!(adapted, ["pose.attention"]);
    let err = ConvPolicy::new(PolicyConfig {
        pose_attention: false,
        ..config(AdaptedParams::PoseAttention)
    })
    .expect_err("attention-only adaptation without the attention must be refused");
    assert!(err.to_string().contains("pose_attention = true"), "{err}");
    let err = ConvPolicy::new(PolicyConfig {
        aux_poses: Vec::new(),
        ..config(AdaptedParams::All)
    })
    .expect_err("an attention without a pose head must be refused");
    assert!(err.to_string().contains("aux_poses"), "{err}");
}

/// The conv layers' first weight gets a gradient from the final pose unless the attention
/// holds the points; the attention logits get one either way. On two autodiff levels, as
/// in meta-training: the holding must cut the level the meta-gradient flows at too.
#[test]
fn holding_the_points_keeps_the_pose_loss_out_of_the_conv_layers() {
    use burn_autodiff::Autodiff;
    use burn_tensor::Tensor;
    type Inner = Autodiff<B>;
    type Outer = Autodiff<Inner>;
    for hold in [false, true] {
        let p = ConvPolicy::new(PolicyConfig {
            pose_attention_holds_points: hold,
            ..config(AdaptedParams::PoseAttention)
        })
        .unwrap();
        let device = Default::default();
        let specs = p.specs();
        let index = |name: &str| specs.iter().position(|s| s.name == name).unwrap();
        let (logits, conv) = (index("pose.attention"), index("conv.0.weight"));
        // Tracked at the inner level (the meta-gradient's), then lifted to the outer one.
        let inner: ParamSet<Inner> = p.init_values(3).unwrap().to_param_set(&device);
        let tracked: Vec<Tensor<Inner, 2>> = inner
            .tensors()
            .iter()
            .map(|t| t.clone().require_grad())
            .collect();
        let outer = ParamSet::new(
            specs.clone(),
            tracked
                .iter()
                .map(|t| Tensor::<Outer, 2>::from_inner(t.clone()))
                .collect(),
        );
        let pose = p.forward(&outer, &clip::<Outer>()).poses[0].clone();
        let grads = pose.sum().inner().backward();
        assert!(
            tracked[logits].grad(&grads).is_some(),
            "hold {hold}: logits"
        );
        let conv_grad = tracked[conv]
            .grad(&grads)
            .map(|g| g.abs().sum().into_scalar())
            .unwrap_or(0.0);
        if hold {
            assert_eq!(
                conv_grad, 0.0,
                "the held points pass no gradient to the conv"
            );
        } else {
            assert!(
                conv_grad > 0.0,
                "without holding, the pose reaches the conv"
            );
        }
    }
}
