//! Fixtures shared by the integration tests.

use burn_tensor::{backend::Backend, Tensor, TensorData};
use daml_core::Observations;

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
