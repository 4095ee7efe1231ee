//! A stack of 1-D temporal convolutions with ReLU between layers, the building block of the
//! `temporal` and `channel-temporal` losses: its option checks, parameter specs and forward
//! pass.

use burn_tensor::{activation, backend::Backend, Tensor};
use daml_core::{Init, ParamSet, ParamSpec};
use daml_nn::ops::temporal_conv;

use crate::temporal::TemporalLayerConfig;
use crate::LossError;

/// A layer's (weight index, bias index) in psi.
pub(crate) type LayerParams = (usize, Option<usize>);

/// An error unless `layers` is a non-empty stack of positive sizes.
pub(crate) fn check_layers(loss: &str, layers: &[TemporalLayerConfig]) -> Result<(), LossError> {
    let reason = if layers.is_empty() {
        "layers: at least one layer is needed"
    } else if layers.iter().any(|l| l.filters == 0 || l.kernel == 0) {
        "layers: filters and kernel must be positive"
    } else {
        return Ok(());
    };
    Err(LossError::Options {
        loss: loss.into(),
        reason: reason.into(),
    })
}

/// Appends the specs of a stack on `c_in` inputs (`{name}.{i}.weight`, He-initialised, and
/// `{name}.{i}.bias` with `bias`) and returns each layer's indices.
pub(crate) fn push_layer_specs(
    specs: &mut Vec<ParamSpec>,
    name: &str,
    layers: &[TemporalLayerConfig],
    mut c_in: usize,
    bias: bool,
) -> Vec<LayerParams> {
    let mut params = Vec::new();
    for (i, l) in layers.iter().enumerate() {
        let fan_in = (l.kernel * c_in) as f32;
        specs.push(ParamSpec::new(
            format!("{name}.{i}.weight"),
            &[l.kernel, c_in, l.filters],
            false,
            Init::Normal {
                std: (2.0 / fan_in).sqrt(),
            },
        ));
        let w = specs.len() - 1;
        let b = bias.then(|| {
            specs.push(ParamSpec::new(
                format!("{name}.{i}.bias"),
                &[l.filters],
                false,
                Init::Zeros,
            ));
            specs.len() - 1
        });
        params.push((w, b));
        c_in = l.filters;
    }
    params
}

/// The stack on `x` `[N, T, I]`: `[N, T, filters of the last layer]`.
pub(crate) fn run_layers<B: Backend>(
    psi: &ParamSet<B>,
    params: &[LayerParams],
    layers: &[TemporalLayerConfig],
    mut x: Tensor<B, 3>,
) -> Tensor<B, 3> {
    for (i, ((w, b), cfg)) in params.iter().zip(layers).enumerate() {
        let spec = &psi.specs()[*w];
        let weight = psi.tensors()[*w]
            .clone()
            .reshape([spec.shape[0] * spec.shape[1], spec.shape[2]]);
        let bias = b.map(|b| psi.tensors()[b].clone().reshape([cfg.filters]));
        x = temporal_conv(x, weight, bias, cfg.kernel);
        if i + 1 < params.len() {
            x = activation::relu(x);
        }
    }
    x
}
