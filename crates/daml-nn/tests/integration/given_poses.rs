//! Teacher forcing of the pose inputs: `forward_with_given_poses` makes the action layers
//! read the given poses in place of the pose heads' predictions, and leaves the
//! predictions themselves alone.

use burn_autodiff::Autodiff;
use burn_ndarray::NdArray;
use burn_tensor::{backend::Backend, Tensor, TensorData};
use daml_core::{ActionDistribution, ParamSet, Policy, PolicyOutput};
use daml_nn::{AdaptedParams, ConvLayerConfig, ConvPolicy};

use crate::support::{clip, pose_head_policy};

type B = NdArray<f32>;

fn policy() -> ConvPolicy {
    let layer = ConvLayerConfig {
        filters: 3,
        kernel: 3,
        stride: 2,
    };
    ConvPolicy::new(pose_head_policy(vec![layer], AdaptedParams::All)).unwrap()
}

fn action<BB: Backend>(out: &PolicyOutput<BB>) -> Tensor<BB, 3> {
    match &out.action {
        ActionDistribution::Regression { mean } => mean.clone(),
        ActionDistribution::Mixture { .. } => panic!("the fixture has a regression head"),
    }
}

fn values<BB: Backend, const D: usize>(t: Tensor<BB, D>) -> Vec<f32> {
    t.into_data().convert::<f32>().to_vec().unwrap()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn given_poses_replace_the_predictions_in_the_action_layers_only() {
    let p = policy();
    let device = Default::default();
    let params: ParamSet<B> = p.init_values(5).unwrap().to_param_set(&device);
    let obs = clip::<B>();
    let free = p.forward(&params, &obs);
    let given = Tensor::<B, 2>::from_data(TensorData::new(vec![0.9f32, -0.7], [1, 2]), &device);
    let forced = p.forward_with_given_poses(&params, &obs, &[given]);
    assert_eq!(
        values(free.poses[0].clone()),
        values(forced.poses[0].clone()),
        "the pose head still predicts from what the policy sees"
    );
    let (a_free, a_forced) = (values(action(&free)), values(action(&forced)));
    assert!(
        max_abs_diff(&a_free, &a_forced) > 1e-4,
        "the action reads the given pose: {a_free:?} vs {a_forced:?}"
    );
    // Given the heads' own first-frame prediction, the first frame's action is the free
    // one.
    let predicted = free.poses[0].clone().narrow(1, 0, 1).reshape([1, 2]);
    let same = values(action(&p.forward_with_given_poses(
        &params,
        &obs,
        &[predicted],
    )));
    assert!(
        max_abs_diff(&a_free[..2], &same[..2]) < 1e-5,
        "{a_free:?} vs {same:?}"
    );
    // No given poses: the free forward pass.
    let none = p.forward_with_given_poses(&params, &obs, &[]);
    assert_eq!(a_free, values(action(&none)));
}

#[test]
fn with_given_poses_the_action_loss_sends_no_gradient_to_the_pose_head() {
    type AD = Autodiff<B>;
    let p = policy();
    let device = Default::default();
    let params: ParamSet<AD> = p.init_values(5).unwrap().to_param_set(&device);
    let tracked: Vec<Tensor<AD, 2>> = params
        .tensors()
        .iter()
        .map(|t| t.clone().require_grad())
        .collect();
    let params = ParamSet::new(p.specs(), tracked.clone());
    let head = p
        .specs()
        .iter()
        .position(|s| s.name == "pose.final.weight")
        .unwrap();
    let obs = clip::<AD>();
    let head_grad = |given: &[Tensor<AD, 2>]| -> f32 {
        let out = p.forward_with_given_poses(&params, &obs, given);
        let grads = action(&out).powi_scalar(2).sum().backward();
        tracked[head]
            .grad(&grads)
            .map_or(0.0, |g| values(g.abs().sum())[0])
    };
    assert!(
        head_grad(&[]) > 0.0,
        "free: the action loss trains the head"
    );
    let given = Tensor::<AD, 2>::from_data(TensorData::new(vec![0.3f32, 0.1], [1, 2]), &device);
    assert_eq!(head_grad(&[given]), 0.0, "forced: it does not");
}
