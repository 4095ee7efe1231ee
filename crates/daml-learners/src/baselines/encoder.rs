//! The vision layers the baselines share with DAML: the conv stack of a [`PolicyConfig`]
//! (with its depth stream, layer norm and ReLU) and the spatial soft-argmax, as burn
//! modules.
//!
//! The parameters live in burn's own [`Conv2d`] and [`LayerNorm`] modules (so they are
//! initialised, visited, recorded and optimised by burn), but the forward pass is DAML's:
//! `daml_nn::ops::conv2d_frames` (im2col from strided slices and a matmul, zero padding
//! `kernel / 2`) and `daml_nn::ops::layer_norm_frames` (each frame normalised over `(C, H,
//! W)`, the optional affine per channel). This keeps the baselines' conv layers exactly
//! DAML's computation, and avoids burn-ndarray's slow `conv_transpose2d` in the backward pass
//! of `Conv2d::forward` (see the `daml-nn` crate docs).

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{LayerNorm, LayerNormConfig, PaddingConfig2d};
use burn::tensor::{activation, Tensor};
use daml_nn::ops::{
    conv2d_frames, layer_norm_frames, spatial_soft_argmax, spatial_soft_argmax_null,
};
use daml_nn::{PatchBackend, PolicyConfig};

/// The conv stack and spatial soft-argmax of a [`PolicyConfig`]: frames `[N, T, 3, H, W]`
/// (and depth `[N, T, 1, H, W]`) to feature points `[N, T, 2C]`.
#[derive(Module, Debug)]
pub struct Encoder<B: PatchBackend> {
    /// One conv layer per entry of `PolicyConfig::conv`.
    pub conv: Vec<Conv2d<B>>,
    /// Their layer norms' affine parameters (empty unless `layer_norm_affine`).
    pub norm: Vec<LayerNorm<B>>,
    /// The depth stream (RGB-D policies), concatenated after the first conv layer.
    pub depth_conv: Option<Conv2d<B>>,
    /// Its layer norm's affine parameters (with `layer_norm_affine`).
    pub depth_norm: Option<LayerNorm<B>>,
    /// The learned log inverse temperature of the soft-argmax (`soft_argmax_scale`).
    pub log_scale: Option<Param<Tensor<B, 1>>>,
    /// The null entry's logit per channel (`soft_argmax_null`).
    pub null_logit: Option<Param<Tensor<B, 1>>>,
}

fn conv_layer<B: PatchBackend>(
    c_in: usize,
    filters: usize,
    kernel: usize,
    stride: usize,
    device: &B::Device,
) -> Conv2d<B> {
    Conv2dConfig::new([c_in, filters], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(
            kernel / 2,
            kernel / 2,
            kernel / 2,
            kernel / 2,
        ))
        .init(device)
}

impl<B: PatchBackend> Encoder<B> {
    /// The encoder of a validated policy config (parameters at burn's initialisation; the
    /// learner replaces them with its seeded ones).
    pub fn new(p: &PolicyConfig, device: &B::Device) -> Self {
        let mut conv = Vec::new();
        let mut norm = Vec::new();
        let mut c_in = 3;
        let mut depth_conv = None;
        let mut depth_norm = None;
        for (i, layer) in p.conv.iter().enumerate() {
            conv.push(conv_layer(
                c_in,
                layer.filters,
                layer.kernel,
                layer.stride,
                device,
            ));
            if p.layer_norm_affine {
                norm.push(LayerNormConfig::new(layer.filters).init(device));
            }
            c_in = layer.filters;
            if i == 0 && p.depth {
                depth_conv = Some(conv_layer(1, p.depth_filters, 3, layer.stride, device));
                if p.layer_norm_affine {
                    depth_norm = Some(LayerNormConfig::new(p.depth_filters).init(device));
                }
                c_in += p.depth_filters;
            }
        }
        let channels = p.feature_dim() / 2;
        let log_scale = p
            .soft_argmax_scale
            .map(|s| Param::from_tensor(Tensor::from_floats([s.ln()], device)));
        let null_logit = p
            .soft_argmax_null
            .then(|| Param::from_tensor(Tensor::zeros([channels], device)));
        Encoder {
            conv,
            norm,
            depth_conv,
            depth_norm,
            log_scale,
            null_logit,
        }
    }

    fn block(conv: &Conv2d<B>, norm: Option<&LayerNorm<B>>, x: Tensor<B, 5>) -> Tensor<B, 5> {
        let w = conv.weight.val();
        let [o, c, k, _] = w.dims();
        let device = w.device();
        let bias = match &conv.bias {
            Some(b) => b.val().reshape([1, o]),
            None => Tensor::zeros([1, o], &device),
        };
        let y = conv2d_frames(x, w.reshape([1, o, c * k * k]), bias, k, conv.stride[0]);
        let affine = norm.map(|n| {
            let beta = match &n.beta {
                Some(b) => b.val().reshape([1, o]),
                None => Tensor::zeros([1, o], &device),
            };
            (n.gamma.val().reshape([1, o]), beta)
        });
        activation::relu(layer_norm_frames(y, affine))
    }

    /// Feature points `[N, T, 2C]` of frames `[N, T, 3, H, W]` (and depth `[N, T, 1, H, W]`
    /// for an RGB-D encoder: the caller checks that it is there).
    pub fn forward(&self, rgb: Tensor<B, 5>, depth: Option<Tensor<B, 5>>) -> Tensor<B, 3> {
        let mut x = rgb.permute([0, 2, 1, 3, 4]);
        for (i, conv) in self.conv.iter().enumerate() {
            x = Self::block(conv, self.norm.get(i), x);
            if i == 0 {
                if let (Some(dc), Some(d)) = (&self.depth_conv, &depth) {
                    let dx = Self::block(
                        dc,
                        self.depth_norm.as_ref(),
                        d.clone().permute([0, 2, 1, 3, 4]),
                    );
                    x = daml_core::concat::cat(vec![x, dx], 1);
                }
            }
        }
        if let Some(s) = &self.log_scale {
            x = x * s.val().exp().reshape([1, 1, 1, 1, 1]);
        }
        match &self.null_logit {
            Some(n) => {
                let [c] = n.dims();
                spatial_soft_argmax_null(x, n.val().reshape([1, c]))
            }
            None => spatial_soft_argmax(x),
        }
    }
}
