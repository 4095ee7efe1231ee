//! One control step's host observation as the batch-of-one tensors a policy reads.

use burn_tensor::{backend::Backend, Tensor, TensorData};
use daml_core::{CoreError, Observations};
use daml_nn::PolicyConfig;

/// `rgb` (`3 x H x W`), `depth` (`H x W`, when the policy has a depth stream) and `state`
/// as `[1, 1, ...]` tensors, after checking their lengths against `config`.
pub(crate) fn one_step_observations<B: Backend>(
    config: &PolicyConfig,
    rgb: &[f32],
    depth: Option<&[f32]>,
    state: &[f32],
    device: &B::Device,
) -> daml_core::Result<Observations<B>> {
    let (h, w) = (config.image_height, config.image_width);
    if rgb.len() != 3 * h * w {
        return Err(CoreError::shape("observation rgb", 3 * h * w, rgb.len()));
    }
    if state.len() != config.state_dim {
        return Err(CoreError::shape(
            "observation state",
            config.state_dim,
            state.len(),
        ));
    }
    let depth = match (config.depth, depth) {
        (true, Some(d)) if d.len() == h * w => Some(Tensor::<B, 5>::from_data(
            TensorData::new(d.to_vec(), [1, 1, 1, h, w]),
            device,
        )),
        (true, Some(d)) => return Err(CoreError::shape("observation depth", h * w, d.len())),
        (true, None) => {
            return Err(CoreError::shape(
                "observation depth",
                "a depth frame",
                "none",
            ))
        }
        (false, _) => None,
    };
    Ok(Observations {
        rgb: Tensor::from_data(TensorData::new(rgb.to_vec(), [1, 1, 3, h, w]), device),
        depth,
        state: Tensor::from_data(
            TensorData::new(state.to_vec(), [1, 1, config.state_dim]),
            device,
        ),
    })
}
