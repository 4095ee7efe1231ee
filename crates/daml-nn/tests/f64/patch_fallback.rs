//! The generic tensor-op fallback of `PatchBackend` (`im2col_reference`,
//! `col2im_reference`: the default bodies any backend without its own loops gets) agrees
//! with the fast `NdArray` op: values, first-order gradients, and second-order gradients
//! through `Autodiff<Autodiff<NdArray>>`.
//!
//! A new backend `X` runs `X::im2col = im2col_reference` and `X::col2im =
//! col2im_reference` inside the `Autodiff<X>` impl, which only ever calls those two, so
//! agreeing values on the inner backend mean `Autodiff<Autodiff<X>>` computes what
//! `Autodiff<Autodiff<NdArray>>` computes. The gradient checks below also differentiate
//! the reference functions themselves with burn's autodiff (pad, stepped slices, stack,
//! slice_assign), so they are exact when called directly on an autodiff backend too.

use burn_autodiff::Autodiff;
use burn_ndarray::NdArray;
use burn_tensor::{backend::Backend, ElementConversion, Tensor, TensorData};
use daml_nn::patches::{col2im, im2col, PatchBackend, PatchSpec};
use daml_nn::{col2im_reference, im2col_reference};

type B = NdArray<f64>;

/// Geometries: strides 1 and 2, kernels 1, 2, 3 and 5, with and without padding, sizes
/// where the last window does not reach the border (7 x 6 with stride 2).
fn specs() -> Vec<PatchSpec> {
    [
        (3, 2, 1),
        (3, 1, 1),
        (5, 2, 2),
        (2, 2, 0),
        (1, 1, 0),
        (3, 2, 0),
    ]
    .into_iter()
    .map(|(kernel, stride, pad)| PatchSpec {
        n: 2,
        c: 2,
        t: 2,
        h: 7,
        w: 6,
        kernel,
        stride,
        pad,
    })
    .collect()
}

/// Deterministic values in about [-0.5, 0.5].
fn tensor<BB: Backend, const D: usize>(shape: [usize; D], salt: usize) -> Tensor<BB, D> {
    let n: usize = shape.iter().product();
    let data: Vec<f64> = (0..n)
        .map(|i| ((i * 37 + salt * 11) % 23) as f64 / 23.0 - 0.5)
        .collect();
    Tensor::from_data(TensorData::new(data, shape), &Default::default())
}

fn values<BB: Backend, const D: usize>(t: Tensor<BB, D>) -> Vec<f64> {
    t.into_data().convert::<f64>().to_vec::<f64>().unwrap()
}

/// `got == want` to rounding (relative to the largest value), and not all zero.
fn assert_close(what: &str, got: &[f64], want: &[f64]) {
    assert_close_to(what, got, want, 1e-12);
}

/// `got == want` within `tol` relative to the largest value, and not all zero.
fn assert_close_to(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 1e-6, "{what}: all (near) zero, nothing compared");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * scale.max(1.0),
            "{what}[{i}]: {g} vs {w}"
        );
    }
}

/// Which im2col to run: the backend op (on `NdArray` and its autodiff wrappers, the fast
/// loops with their adjoint backward) or the tensor-op fallback.
#[derive(Debug, Clone, Copy)]
enum Path {
    Fast,
    Reference,
}

fn patches<BB: PatchBackend>(path: Path, x: Tensor<BB, 5>, spec: PatchSpec) -> Tensor<BB, 3> {
    match path {
        Path::Fast => im2col(x, spec),
        Path::Reference => im2col_reference(x, spec),
    }
}

#[test]
fn fallback_values_match_the_fast_op() {
    for spec in specs() {
        let x = tensor::<B, 5>(spec.frames_shape(), 1);
        let cols = tensor::<B, 3>(spec.cols_shape(), 2);
        assert_close(
            &format!("im2col {spec:?}"),
            &values(im2col_reference(x.clone(), spec)),
            &values(im2col(x.clone(), spec)),
        );
        assert_close(
            &format!("col2im {spec:?}"),
            &values(col2im_reference(cols.clone(), spec)),
            &values(col2im(cols.clone(), spec)),
        );
        // The fallback pair is adjoint on its own: <im2col x, c> = <x, col2im c>.
        let lhs = (im2col_reference(x.clone(), spec) * cols.clone())
            .sum()
            .into_scalar();
        let rhs = (x * col2im_reference(cols, spec)).sum().into_scalar();
        assert!((lhs - rhs).abs() < 1e-12, "{spec:?}: {lhs} vs {rhs}");
    }
}

/// The gradients of a one-step MAML-like objective through a convolution `w * im2col(x)`:
/// the inner step differentiates `sum(r * tanh(w * im2col(x)))` on `AA` with respect to
/// `x` and `w` (first order), takes a step, and the outer loss of the stepped values is
/// differentiated on `A` (second order, through the inner gradients). Returns the inner
/// gradients, the outer gradients, and the outer loss.
struct Grads {
    inner_x: Vec<f64>,
    inner_w: Vec<f64>,
    outer_x: Vec<f64>,
    outer_w: Vec<f64>,
    outer_loss: f64,
}

fn maml_grads<Base: PatchBackend>(path: Path, spec: PatchSpec) -> Grads {
    type A<X> = Autodiff<X>;
    type AA<X> = Autodiff<Autodiff<X>>;
    let o = 3;
    let ckk = spec.c * spec.kernel * spec.kernel;
    let l = spec.t * spec.ho() * spec.wo();
    let x = tensor::<A<Base>, 5>(spec.frames_shape(), 3).require_grad();
    let w = tensor::<A<Base>, 3>([1, o, ckk], 4).require_grad();
    let r = tensor::<AA<Base>, 3>([spec.n, o, l], 5);
    let q = tensor::<A<Base>, 3>([spec.n, o, l], 6);

    // Inner level (AA): first-order gradients, tracked on A.
    let x_in = Tensor::<AA<Base>, 5>::from_inner(x.clone()).require_grad();
    let w_in = Tensor::<AA<Base>, 3>::from_inner(w.clone()).require_grad();
    let y = w_in.clone().matmul(patches(path, x_in.clone(), spec));
    let inner = (y.tanh() * r).sum();
    let g = inner.backward();
    let gx = x_in.grad(&g).expect("inner gradient of x");
    let gw = w_in.grad(&g).expect("inner gradient of w");

    // Outer level (A): the stepped values' loss, differentiated through gx and gw.
    let x1 = x.clone() - gx.clone().mul_scalar(0.5);
    let w1 = w.clone() - gw.clone().mul_scalar(0.5);
    let y1 = w1.matmul(patches(path, x1, spec));
    let outer = (y1.tanh() * q).sum() + gx.clone().powi_scalar(2).sum().mul_scalar(0.1);
    let outer_loss = outer.clone().into_scalar().elem::<f64>();
    let h = outer.backward();
    Grads {
        inner_x: values(gx),
        inner_w: values(gw),
        outer_x: values(x.grad(&h).expect("outer gradient of x")),
        outer_w: values(w.grad(&h).expect("outer gradient of w")),
        outer_loss,
    }
}

#[test]
fn fallback_first_and_second_order_gradients_match_the_fast_op() {
    for spec in specs() {
        let fast = maml_grads::<B>(Path::Fast, spec);
        let reference = maml_grads::<B>(Path::Reference, spec);
        assert!(
            (fast.outer_loss - reference.outer_loss).abs() <= 1e-12 * fast.outer_loss.abs(),
            "{spec:?}: outer loss {} vs {}",
            reference.outer_loss,
            fast.outer_loss
        );
        assert_close(
            &format!("first-order d/dx {spec:?}"),
            &reference.inner_x,
            &fast.inner_x,
        );
        assert_close(
            &format!("first-order d/dw {spec:?}"),
            &reference.inner_w,
            &fast.inner_w,
        );
        assert_close(
            &format!("second-order d/dx {spec:?}"),
            &reference.outer_x,
            &fast.outer_x,
        );
        assert_close(
            &format!("second-order d/dw {spec:?}"),
            &reference.outer_w,
            &fast.outer_w,
        );
    }
}

/// The production path of a backend without its own loops: `Autodiff<Autodiff<Wgpu>>`
/// runs the `Autodiff` impl, whose forward and backward ops are Wgpu's default (fallback)
/// bodies. Compared, in f32, with `NdArray<f64>`'s fast op. Needs a GPU adapter (any
/// Vulkan/Metal/DX12 one, a software one such as Mesa's lavapipe included):
/// `cargo test -p daml-nn --features wgpu --test f64 patch_fallback:: -- --ignored`.
#[cfg(feature = "wgpu")]
#[test]
#[ignore = "needs a wgpu adapter; run with --features wgpu -- --ignored"]
fn wgpu_fallback_matches_ndarray_to_second_order() {
    for spec in specs() {
        let gpu = maml_grads::<burn_wgpu::Wgpu>(Path::Fast, spec);
        let cpu = maml_grads::<B>(Path::Fast, spec);
        let tol = 1e-4;
        assert!(
            (gpu.outer_loss - cpu.outer_loss).abs() <= tol * cpu.outer_loss.abs().max(1.0),
            "{spec:?}: outer loss {} vs {}",
            gpu.outer_loss,
            cpu.outer_loss
        );
        for (what, g, c) in [
            ("first-order d/dx", &gpu.inner_x, &cpu.inner_x),
            ("first-order d/dw", &gpu.inner_w, &cpu.inner_w),
            ("second-order d/dx", &gpu.outer_x, &cpu.outer_x),
            ("second-order d/dw", &gpu.outer_w, &cpu.outer_w),
        ] {
            assert_close_to(&format!("wgpu {what} {spec:?}"), g, c, tol);
        }
    }
}
