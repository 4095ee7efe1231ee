//! `Tensor::cat` and `Tensor::stack` that keep their inputs referenced until the result
//! exists.
//!
//! burn-autodiff 0.21's `float_cat` drops each input tensor's reference count before it
//! computes and registers the result. For that while, an input that nothing else refers
//! to looks unused, and a `backward()` on another thread sweeps it away with its
//! autodiff step (tracel-ai/burn#5573, fixed after 0.21 by tracel-ai/burn#5647); the
//! gradient through it is then silently lost. Holding a clone of every input across the
//! call closes that window. `stack` is `cat` of unsqueezed inputs, as in burn.
//!
//! Use these instead of `Tensor::cat` and `Tensor::stack` on tensors that may be tracked
//! (`clippy.toml` disallows the two).

use burn_tensor::backend::Backend;
use burn_tensor::Tensor;

/// `Tensor::cat(tensors, dim)`, with the inputs kept alive until the result is registered.
#[allow(clippy::disallowed_methods)]
pub fn cat<B: Backend, const D: usize>(tensors: Vec<Tensor<B, D>>, dim: usize) -> Tensor<B, D> {
    let kept = tensors.clone();
    let joined = Tensor::cat(tensors, dim);
    drop(kept);
    joined
}

/// `Tensor::stack(tensors, dim)` (a new axis `dim`), with the inputs kept alive until the
/// result is registered.
pub fn stack<B: Backend, const D: usize, const D2: usize>(
    tensors: Vec<Tensor<B, D>>,
    dim: usize,
) -> Tensor<B, D2> {
    cat(
        tensors
            .into_iter()
            .map(|t| t.unsqueeze_dim::<D2>(dim))
            .collect(),
        dim,
    )
}
