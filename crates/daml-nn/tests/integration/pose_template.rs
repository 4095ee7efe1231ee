//! The pose heads' template: an adapted `[C1]` vector on the first conv layer's activations
//! whose spatial soft-argmax is the one point the auxiliary poses are read from.

use burn_ndarray::NdArray;
use burn_tensor::{Tensor, TensorData};
use daml_core::{ParamSet, Policy};
use daml_nn::{template_point, AdaptedParams, ConvLayerConfig, ConvPolicy, PolicyConfig};

use crate::support::{adapted_names, clip, pose_head_policy};

type B = NdArray<f32>;

fn config(adapted_params: AdaptedParams) -> PolicyConfig {
    let layer = |filters, stride| ConvLayerConfig {
        filters,
        kernel: 3,
        stride,
    };
    PolicyConfig {
        pose_template: true,
        ..pose_head_policy(vec![layer(3, 1), layer(5, 2)], adapted_params)
    }
}

/// Two channels on a 4x4 map, each lit at one pixel: the template picks whose pixel the
/// point goes to.
#[test]
fn the_point_goes_where_the_features_match_the_template() {
    let device = Default::default();
    let (h, w) = (4, 4);
    let mut data = vec![0.0f32; 2 * h * w];
    data[w + 1] = 1.0; // channel 0 at row 1, column 1
    data[h * w + 3 * w + 2] = 1.0; // channel 1 at row 3, column 2
    let x = Tensor::<B, 5>::from_data(TensorData::new(data, [1, 2, 1, h, w]), &device);
    let point = |t: [f32; 2]| -> Vec<f32> {
        let template = Tensor::<B, 2>::from_data(TensorData::new(t.to_vec(), [1, 2]), &device);
        template_point(x.clone(), template)
            .into_data()
            .to_vec()
            .unwrap()
    };
    let zero = point([0.0, 0.0]);
    let first = point([40.0, 0.0]);
    let second = point([0.0, 40.0]);
    // A zero template weighs every pixel alike: the centre.
    assert!(zero.iter().all(|v| v.abs() < 1e-5), "{zero:?}");
    // Column 1 and row 1 of 4 lie left of and above the centre; column 2 and row 3 right
    // of and below it.
    assert!(first[0] < 0.0 && first[1] < 0.0, "{first:?}");
    assert!(second[0] > 0.0 && second[1] > 0.0, "{second:?}");
    assert!(
        second[1] > -first[1],
        "row 3 is further from the centre: {second:?}"
    );
}

#[test]
fn the_template_has_one_value_per_first_layer_channel_and_feeds_the_pose() {
    let p = ConvPolicy::new(config(AdaptedParams::All)).unwrap();
    let specs = p.specs();
    let index = |name: &str| specs.iter().position(|s| s.name == name).unwrap();
    let (template, weight, bias) = (
        index("pose.template"),
        index("pose.final.weight"),
        index("pose.final.bias"),
    );
    assert_eq!(
        specs[template].shape,
        vec![3],
        "the first layer's 3 channels"
    );
    assert!(specs[template].adapt);
    assert_eq!(
        specs[weight].shape,
        vec![2, 2],
        "the pose head reads one point"
    );
    let device = Default::default();
    let mut values = p.init_values(3).unwrap();
    values.values[template] = vec![2.0, -1.0, 0.5];
    values.values[weight] = vec![1.0, 0.0, 0.0, 1.0];
    values.values[bias] = vec![0.0, 0.0];
    let params: ParamSet<B> = values.to_param_set(&device);
    let out = p.forward(&params, &clip());
    let attended: Vec<f32> = out
        .attended_point
        .expect("the template point is the attended point")
        .into_data()
        .to_vec()
        .unwrap();
    let pose: Vec<f32> = out.poses[0].clone().into_data().to_vec().unwrap();
    assert_eq!(attended.len(), 4, "[1, 2 frames, 2]");
    for (a, b) in attended.iter().zip(&pose) {
        assert!((a - b).abs() < 1e-6, "identity head: {attended:?} {pose:?}");
    }
    assert!(out.attention.is_none());
}

#[test]
fn adapting_only_the_template_and_bad_combinations() {
    let p = ConvPolicy::new(config(AdaptedParams::PoseTemplate)).unwrap();
    let adapted = adapted_names(&p);
    assert_eq!(adapted, ["pose.template"]);
    let refused = |c: PolicyConfig, needle: &str| {
        let err = ConvPolicy::new(c).expect_err(needle).to_string();
        assert!(err.contains(needle), "{err}");
    };
    refused(
        PolicyConfig {
            pose_template: false,
            ..config(AdaptedParams::PoseTemplate)
        },
        "pose_template = true",
    );
    refused(
        PolicyConfig {
            aux_poses: Vec::new(),
            ..config(AdaptedParams::All)
        },
        "aux_poses",
    );
    refused(
        PolicyConfig {
            pose_attention: true,
            ..config(AdaptedParams::All)
        },
        "exclude each other",
    );
}
