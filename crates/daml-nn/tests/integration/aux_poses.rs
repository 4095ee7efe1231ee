//! Auxiliary pose heads are trained against the target of their own kind, whatever the order
//! of `aux_poses`.

use burn_ndarray::NdArray;
use burn_tensor::{Tensor, TensorData};
use daml_core::{AuxPose, Observations, ParamSet, Policy, Targets};
use daml_nn::{ConvLayerConfig, ConvPolicy, PolicyConfig};

type B = NdArray<f32>;

fn policy(aux: Vec<AuxPose>) -> ConvPolicy {
    ConvPolicy::new(PolicyConfig {
        image_height: 8,
        image_width: 8,
        conv: vec![ConvLayerConfig {
            filters: 2,
            kernel: 3,
            stride: 2,
        }],
        hidden: vec![4],
        action_dim: 2,
        bias_transform_dim: 0,
        aux_poses: aux,
        pose_dim: 3,
        ..Default::default()
    })
    .unwrap()
}

fn pose(v: f32) -> Tensor<B, 2> {
    Tensor::from_data(TensorData::new(vec![v; 3], [1, 3]), &Default::default())
}

/// The policy's output on a grey two-frame clip.
fn output(p: &ConvPolicy) -> daml_core::PolicyOutput<B> {
    let device = Default::default();
    let params: ParamSet<B> = p.init_values(3).unwrap().to_param_set(&device);
    let obs = Observations {
        rgb: Tensor::<B, 5>::ones([1, 2, 3, 8, 8], &device).mul_scalar(0.5),
        depth: None,
        state: Tensor::<B, 3>::zeros([1, 2, 9], &device),
    };
    p.forward(&params, &obs)
}

fn aux_loss(p: &ConvPolicy, final_pose: f32, contact_pose: f32) -> f32 {
    let device = Default::default();
    let out = output(p);
    let targets = Targets {
        actions: Tensor::zeros([1, 2, 2], &device),
        gripper: None,
        final_pose: Some(pose(final_pose)),
        contact_pose: Some(pose(contact_pose)),
    };
    p.auxiliary_loss(&out, &targets).into_scalar()
}

#[test]
fn a_contact_head_is_compared_with_the_contact_pose() {
    let p = policy(vec![AuxPose::Contact]);
    assert_eq!(Policy::<B>::aux_poses(&p), &[AuxPose::Contact]);
    let base = aux_loss(&p, 0.0, 1.0);
    assert_eq!(base, aux_loss(&p, 5.0, 1.0), "the final pose plays no part");
    assert_ne!(base, aux_loss(&p, 0.0, 2.0));
}

#[test]
fn both_heads_follow_their_kinds_in_either_order() {
    for order in [
        vec![AuxPose::Final, AuxPose::Contact],
        vec![AuxPose::Contact, AuxPose::Final],
    ] {
        let p = policy(order.clone());
        let out = output(&p);
        let (final_v, contact_v) = (0.25f32, -0.75f32);
        let expected: f32 = out
            .poses
            .iter()
            .zip(&order)
            .map(|(pred, kind)| {
                let v = match kind {
                    AuxPose::Final => final_v,
                    AuxPose::Contact => contact_v,
                };
                let pred = pred.clone().into_data().to_vec::<f32>().unwrap();
                pred.iter().map(|x| (x - v).powi(2)).sum::<f32>() / pred.len() as f32
            })
            .sum();
        let got = aux_loss(&p, final_v, contact_v);
        assert!(
            (got - expected).abs() < 1e-5,
            "{order:?}: {got} vs {expected}"
        );
    }
}

/// With `pose_loss = "l1_l2"` a head's error is `|e| + e^2 / 100` per value (a median fit),
/// not the default squared error.
#[test]
fn the_pose_loss_option_scores_the_heads_with_l1_l2() {
    let mut p = policy(vec![AuxPose::Final]);
    let squared = aux_loss(&p, 0.5, 0.0);
    p = ConvPolicy::new(PolicyConfig {
        pose_loss: daml_nn::RegressionLoss::L1L2,
        ..p.config().clone()
    })
    .unwrap();
    let out = output(&p);
    let pred = out.poses[0].clone().into_data().to_vec::<f32>().unwrap();
    let n = pred.len() as f32;
    let expected_l1_l2: f32 = pred
        .iter()
        .map(|x| (x - 0.5).abs() + (x - 0.5).powi(2) / 100.0)
        .sum::<f32>()
        / n;
    let expected_squared: f32 = pred.iter().map(|x| (x - 0.5).powi(2)).sum::<f32>() / n;
    let got = aux_loss(&p, 0.5, 0.0);
    assert!(
        (got - expected_l1_l2).abs() < 1e-5,
        "{got} vs {expected_l1_l2}"
    );
    assert!(
        (squared - expected_squared).abs() < 1e-5,
        "{squared} vs {expected_squared}"
    );
}
