//! Fixtures shared by the integration tests.

use burn_tensor::{backend::Backend, Tensor, TensorData};
use daml_core::{AuxPose, Observations};
use daml_nn::{AdaptedParams, ConvLayerConfig, ConvPolicy, PolicyConfig};

/// Two frames of an 8x8 RGB clip with a fixed pattern and a zero 2-D state.
pub fn clip<B: Backend>() -> Observations<B> {
    let device = Default::default();
    let data: Vec<f32> = (0..2 * 3 * 64)
        .map(|i| ((i * 37) % 11) as f32 / 11.0)
        .collect();
    Observations {
        rgb: Tensor::from_data(TensorData::new(data, [1, 2, 3, 8, 8]), &device),
        depth: None,
        state: Tensor::zeros([1, 2, 2], &device),
    }
}

/// A policy for [`clip`]'s 8x8 frames with one final-pose head (2 values) and these conv
/// layers; the tests set how the pose head reads its point.
pub fn pose_head_policy(conv: Vec<ConvLayerConfig>, adapted_params: AdaptedParams) -> PolicyConfig {
    PolicyConfig {
        image_height: 8,
        image_width: 8,
        conv,
        hidden: vec![4],
        action_dim: 2,
        state_dim: 2,
        bias_transform_dim: 0,
        aux_poses: vec![AuxPose::Final],
        pose_dim: 2,
        adapted_params,
        ..Default::default()
    }
}

/// The names of the parameters the inner step adapts.
pub fn adapted_names(policy: &ConvPolicy) -> Vec<String> {
    policy
        .specs()
        .iter()
        .filter(|s| s.adapt)
        .map(|s| s.name.clone())
        .collect()
}
