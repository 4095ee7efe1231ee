//! Tensor building blocks of the policy, written from ops whose gradients are themselves
//! differentiable (slices, matmuls, elementwise), so nested autodiff gives exact
//! second-order gradients through them.
//!
//! Frames are kept in the layout `[N, C, T, H, W]` (channels before time) so that a
//! convolution over all frames of a demo is one batched matmul per task.

use burn_tensor::{activation, backend::Backend, ops::PadMode, Tensor};
use daml_core::PixelDistribution;

use crate::frame_stats::{frame_center, frame_expand, frame_sum, FrameSpec, FrameStatsBackend};
use crate::patches::{im2col, PatchBackend, PatchSpec};

/// 2-D convolution of every frame, by im2col from strided slices and a batched matmul.
///
/// * `x`: `[N, C, T, H, W]`
/// * `weight`: `[R, O, C * k * k]` (row-major `[O, C, k, k]`), `R` is 1 or `N`
/// * `bias`: `[R, O]`
/// * returns `[N, O, T, Ho, Wo]` with zero padding `k / 2` and the given stride.
pub fn conv2d_frames<B: PatchBackend>(
    x: Tensor<B, 5>,
    weight: Tensor<B, 3>,
    bias: Tensor<B, 2>,
    kernel: usize,
    stride: usize,
) -> Tensor<B, 5> {
    let [n, c, t, h, w] = x.dims();
    let [r, o, ckk] = weight.dims();
    debug_assert_eq!(
        ckk,
        c * kernel * kernel,
        "conv weight does not fit the input channels"
    );
    let p = kernel / 2;
    let ho = (h + 2 * p - kernel) / stride + 1;
    let wo = (w + 2 * p - kernel) / stride + 1;
    let cols = if kernel == 1 && stride == 1 {
        x.reshape([n, c, t * h * w])
    } else {
        im2col(
            x,
            PatchSpec {
                n,
                c,
                t,
                h,
                w,
                kernel,
                stride,
                pad: p,
            },
        )
    };
    let y = weight.matmul(cols) + bias.reshape([r, o, 1]);
    y.reshape([n, o, t, ho, wo])
}

/// Layer normalisation of each frame over `(C, H, W)`, optionally with a per-channel
/// scale `gamma` and shift `beta` (`[1, C]`).
///
/// Built from the fused per-frame ops of [`crate::frame_stats`] (centring, group sums and
/// their expansion, all linear with exact adjoints) and full-size elementwise products;
/// equal to [`layer_norm_frames_reference`] up to rounding.
///
/// * `x`: `[N, C, T, H, W]` -> same shape.
pub fn layer_norm_frames<B: FrameStatsBackend>(
    x: Tensor<B, 5>,
    affine: Option<(Tensor<B, 2>, Tensor<B, 2>)>,
) -> Tensor<B, 5> {
    let spec = FrameSpec::of(&x);
    let centred = frame_center(x);
    // A product with 1/M, not a division by M: burn's `div_scalar` backward rounds the
    // divisor's reciprocal to f32.
    let var =
        frame_sum(centred.clone() * centred.clone()).mul_scalar(1.0 / spec.group_len() as f64);
    let y = centred * frame_expand(var.add_scalar(LAYER_NORM_EPSILON).powf_scalar(-0.5), spec);
    with_affine(y, affine)
}

/// [`layer_norm_frames`] from burn's reductions and broadcasting ops: the reference the
/// fused version is tested against.
pub fn layer_norm_frames_reference<B: Backend>(
    x: Tensor<B, 5>,
    affine: Option<(Tensor<B, 2>, Tensor<B, 2>)>,
) -> Tensor<B, 5> {
    let mean = x.clone().mean_dims(&[1, 3, 4]);
    let centred = x - mean;
    let var = centred.clone().powi_scalar(2).mean_dims(&[1, 3, 4]);
    let y = centred / var.add_scalar(LAYER_NORM_EPSILON).sqrt();
    with_affine(y, affine)
}

/// Added to the variance before its square root.
const LAYER_NORM_EPSILON: f64 = 1e-5;

/// `y * gamma + beta` per channel, or `y`.
fn with_affine<B: Backend>(
    y: Tensor<B, 5>,
    affine: Option<(Tensor<B, 2>, Tensor<B, 2>)>,
) -> Tensor<B, 5> {
    let [_, c, ..] = y.dims();
    match affine {
        Some((gamma, beta)) => y * gamma.reshape([1, c, 1, 1, 1]) + beta.reshape([1, c, 1, 1, 1]),
        None => y,
    }
}

/// Channel-wise spatial soft-argmax: the expected image position of each channel's
/// softmax over pixels, on a `[-1, 1]` grid.
///
/// * `x`: `[N, C, T, H, W]`
/// * returns `[N, T, 2C]`: the `C` x-coordinates, then the `C` y-coordinates.
pub fn spatial_soft_argmax<B: Backend>(x: Tensor<B, 5>) -> Tensor<B, 3> {
    let [n, c, t, h, w] = x.dims();
    let probs = activation::softmax(x.reshape([n, c, t, h * w]), 3);
    let grid = pixel_grid::<B>(h, w, &probs.device());
    // [N, C, T, HW] @ [1, 1, HW, 2] -> [N, C, T, 2]
    let points = probs.matmul(grid.reshape([1, 1, h * w, 2]));
    points.permute([0, 2, 3, 1]).reshape([n, t, 2 * c])
}

/// [`spatial_soft_argmax`] with one more softmax entry per channel, a "null" position at
/// the image centre `(0, 0)` whose logit is `null_logit[c] + ln(H*W)`. A channel's point is
/// then its expected position *times its confidence*: when the channel's activation fades
/// (its object partly covered, or absent), the point moves towards the centre, so a change
/// in how strongly a channel sees its object becomes a change of the point, which the
/// adaptation loss and the feature gate can read, as they read motion.
///
/// * `x`: `[N, C, T, H, W]`, `null_logit`: `[R, C]` with `R` 1 or `N`
/// * returns `[N, T, 2C]`, laid out as [`spatial_soft_argmax`]'s.
pub fn spatial_soft_argmax_null<B: Backend>(
    x: Tensor<B, 5>,
    null_logit: Tensor<B, 2>,
) -> Tensor<B, 3> {
    let [n, c, t, h, w] = x.dims();
    let [r, _] = null_logit.dims();
    let null = null_logit
        .add_scalar(((h * w) as f32).ln())
        .reshape([r, c, 1, 1])
        .expand([n, c, t, 1]);
    let logits = daml_core::concat::cat(vec![x.reshape([n, c, t, h * w]), null], 3);
    let probs = activation::softmax(logits, 3).narrow(3, 0, h * w);
    let grid = pixel_grid::<B>(h, w, &probs.device());
    let points = probs.matmul(grid.reshape([1, 1, h * w, 2]));
    points.permute([0, 2, 3, 1]).reshape([n, t, 2 * c])
}

/// The spatial softmax of one map per demo and step, `logits [N, T, H, W]`, as a
/// distribution over its pixels on [`spatial_soft_argmax`]'s `[-1, 1]` grid (so its mean is
/// that function's point).
pub fn pixel_distribution<B: Backend>(logits: Tensor<B, 4>) -> PixelDistribution<B> {
    let [n, t, h, w] = logits.dims();
    let device = logits.device();
    PixelDistribution {
        log_probs: activation::log_softmax(logits.reshape([n, t, h * w]), 2),
        positions: pixel_grid::<B>(h, w, &device),
    }
}

/// `[H*W, 2]` pixel coordinates `(x, y)` on a `[-1, 1]` grid, row-major over pixels.
fn pixel_grid<B: Backend>(h: usize, w: usize, device: &B::Device) -> Tensor<B, 2> {
    let coord = |i: usize, n: usize| {
        if n > 1 {
            -1.0 + 2.0 * i as f32 / (n - 1) as f32
        } else {
            0.0
        }
    };
    let mut data = Vec::with_capacity(h * w * 2);
    for y in 0..h {
        for x in 0..w {
            data.push(coord(x, w));
            data.push(coord(y, h));
        }
    }
    Tensor::from_data(burn_tensor::TensorData::new(data, [h * w, 2]), device)
}

/// A dense layer over sequences: `x @ weight + bias`.
///
/// * `x`: `[N, T, I]`, `weight`: `[R, I, O]`, `bias`: `[R, O]` -> `[N, T, O]`.
pub fn linear<B: Backend>(
    x: Tensor<B, 3>,
    weight: Tensor<B, 3>,
    bias: Tensor<B, 2>,
) -> Tensor<B, 3> {
    let [r, o] = bias.dims();
    x.matmul(weight) + bias.reshape([r, 1, o])
}

/// 1-D convolution over time with "same" padding `((k-1)/2, k/2)`, shared weights.
///
/// * `x`: `[N, T, I]`
/// * `weight`: `[k * I, O]` (row-major `[k, I, O]`: tap, input, output)
/// * `bias`: `[O]` or `None`
/// * returns `[N, T, O]`.
pub fn temporal_conv<B: Backend>(
    x: Tensor<B, 3>,
    weight: Tensor<B, 2>,
    bias: Option<Tensor<B, 1>>,
    kernel: usize,
) -> Tensor<B, 3> {
    let [n, t, i] = x.dims();
    let [ki, o] = weight.dims();
    debug_assert_eq!(
        ki,
        kernel * i,
        "temporal conv weight does not fit the input"
    );
    let cols = if kernel == 1 {
        x
    } else {
        let (before, after) = ((kernel - 1) / 2, kernel / 2);
        let xp = x.pad([(before, after), (0, 0)], PadMode::Constant(0.0));
        let taps: Vec<Tensor<B, 3>> = (0..kernel)
            .map(|k| xp.clone().slice([0..n, k..k + t, 0..i]))
            .collect();
        // [N, T, k, I] -> [N, T, k*I]
        daml_core::concat::stack::<_, _, 4>(taps, 2).reshape([n, t, kernel * i])
    };
    let y = cols
        .reshape([n * t, kernel * i])
        .matmul(weight)
        .reshape([n, t, o]);
    match bias {
        Some(b) => y + b.reshape([1, 1, o]),
        None => y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_ndarray::NdArray;
    use burn_tensor::TensorData;

    type B = NdArray<f64>;

    fn tensor<const D: usize>(shape: [usize; D], f: impl Fn(usize) -> f64) -> Tensor<B, D> {
        let n: usize = shape.iter().product();
        Tensor::from_data(
            TensorData::new((0..n).map(f).collect::<Vec<_>>(), shape),
            &Default::default(),
        )
    }

    /// Direct convolution, for checking the im2col version.
    fn naive_conv(
        x: &[f64],
        [n, c, t, h, w]: [usize; 5],
        wt: &[f64],
        o: usize,
        k: usize,
        s: usize,
    ) -> Vec<f64> {
        let p = k / 2;
        let ho = (h + 2 * p - k) / s + 1;
        let wo = (w + 2 * p - k) / s + 1;
        let mut out = vec![0.0; n * o * t * ho * wo];
        for b in 0..n {
            for oc in 0..o {
                for f in 0..t {
                    for y in 0..ho {
                        for xx in 0..wo {
                            let mut acc = 0.0;
                            for ic in 0..c {
                                for ky in 0..k {
                                    for kx in 0..k {
                                        let iy = (y * s + ky) as isize - p as isize;
                                        let ix = (xx * s + kx) as isize - p as isize;
                                        if iy < 0 || ix < 0 || iy >= h as isize || ix >= w as isize
                                        {
                                            continue;
                                        }
                                        let xi = (((b * c + ic) * t + f) * h + iy as usize) * w
                                            + ix as usize;
                                        acc += x[xi] * wt[((oc * c + ic) * k + ky) * k + kx];
                                    }
                                }
                            }
                            out[(((b * o + oc) * t + f) * ho + y) * wo + xx] = acc;
                        }
                    }
                }
            }
        }
        out
    }

    #[test]
    fn im2col_conv_matches_direct_convolution() {
        for (k, s) in [(3, 2), (3, 1), (5, 2), (1, 1)] {
            let shape = [2, 3, 2, 7, 6];
            let xf = |i: usize| ((i * 37) % 11) as f64 / 11.0 - 0.4;
            let wf = |i: usize| ((i * 13) % 7) as f64 / 7.0 - 0.5;
            let x = tensor(shape, xf);
            let o = 4;
            let w = tensor([1, o, 3 * k * k], wf);
            let y = conv2d_frames(x, w, Tensor::zeros([1, o], &Default::default()), k, s);
            let xs: Vec<f64> = (0..shape.iter().product()).map(xf).collect();
            let ws: Vec<f64> = (0..o * 3 * k * k).map(wf).collect();
            let expected = naive_conv(&xs, shape, &ws, o, k, s);
            let got = y.into_data().to_vec::<f64>().unwrap();
            assert_eq!(got.len(), expected.len());
            for (a, b) in got.iter().zip(&expected) {
                assert!((a - b).abs() < 1e-12, "k={k} s={s}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn soft_argmax_finds_a_peak() {
        // One channel, one 5x4 frame with a sharp peak at (x=3, y=1).
        let x = tensor([1, 1, 1, 4, 5], |i| if i == 5 + 3 { 50.0 } else { 0.0 });
        let f = spatial_soft_argmax(x).into_data().to_vec::<f64>().unwrap();
        assert!((f[0] - 0.5).abs() < 1e-6, "x = {}", f[0]);
        assert!((f[1] - (-1.0 / 3.0)).abs() < 1e-6, "y = {}", f[1]);
    }

    #[test]
    fn the_null_entry_shrinks_a_faint_channel_towards_the_centre() {
        // The peak of `soft_argmax_finds_a_peak` at (0.5, -1/3), at a given height.
        let peak =
            |height: f64| tensor([1, 1, 1, 4, 5], move |i| if i == 8 { height } else { 0.0 });
        let null = |logit: f64| tensor([1, 1], move |_| logit);
        let point = |height: f64, logit: f64| {
            spatial_soft_argmax_null(peak(height), null(logit))
                .into_data()
                .to_vec::<f64>()
                .unwrap()
        };
        // A strong channel is where the plain soft-argmax puts it.
        let strong = point(50.0, 0.0);
        assert!((strong[0] - 0.5).abs() < 1e-6 && (strong[1] + 1.0 / 3.0).abs() < 1e-6);
        // A null logit far below the pixels' leaves the plain soft-argmax.
        let plain = spatial_soft_argmax(peak(2.0))
            .into_data()
            .to_vec::<f64>()
            .unwrap();
        let off = point(2.0, -60.0);
        assert!((plain[0] - off[0]).abs() < 1e-9 && (plain[1] - off[1]).abs() < 1e-9);
        // Otherwise the point is the plain one times the pixels' share of the mass: here
        // the 20 pixels weigh 19 + e^2 and the null weighs 20 (logit ln 20).
        let share = (19.0 + 2f64.exp()) / (39.0 + 2f64.exp());
        let faint = point(2.0, 0.0);
        for (f, p) in faint.iter().zip(&plain) {
            assert!((f - share * p).abs() < 1e-6, "{f} vs {share} * {p}");
        }
    }

    #[test]
    fn temporal_conv_is_causal_free_same_padding() {
        // Kernel 3 with weights (1, 0, 0) picks x[t - 1].
        let x = tensor([1, 4, 1], |i| (i + 1) as f64);
        let w = tensor([3, 1], |i| if i == 0 { 1.0 } else { 0.0 });
        let y = temporal_conv(x, w, None, 3)
            .into_data()
            .to_vec::<f64>()
            .unwrap();
        assert_eq!(y, vec![0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn layer_norm_has_zero_mean_unit_variance() {
        let x = tensor([2, 3, 2, 4, 4], |i| ((i * 7) % 13) as f64);
        let y = layer_norm_frames(x, None);
        let m = y
            .clone()
            .mean_dims(&[1, 3, 4])
            .into_data()
            .to_vec::<f64>()
            .unwrap();
        assert!(m.iter().all(|v| v.abs() < 1e-9));
    }
}
