//! The fused per-frame ops of `daml_nn::frame_stats` (the `NdArray` loops, and their
//! adjoints as the `Autodiff` backward) agree with burn's tensor ops, and the layer norm
//! built from them agrees with the composed one: values, first-order gradients, and
//! second-order gradients through `Autodiff<Autodiff<NdArray>>`.

use burn_autodiff::Autodiff;
use burn_ndarray::NdArray;
use burn_tensor::{backend::Backend, ElementConversion, Tensor, TensorData};
use daml_nn::frame_stats::{
    frame_center, frame_center_reference, frame_expand, frame_expand_reference, frame_sum,
    frame_sum_reference, FrameSpec,
};
use daml_nn::ops::{layer_norm_frames, layer_norm_frames_reference};
use daml_nn::PatchBackend;

type B = NdArray<f64>;

const SPEC: FrameSpec = FrameSpec {
    n: 2,
    c: 3,
    t: 2,
    h: 4,
    w: 5,
};

/// Deterministic values in about [-0.5, 0.5] (not constant over any group).
fn tensor<BB: Backend, const D: usize>(shape: [usize; D], salt: usize) -> Tensor<BB, D> {
    let n: usize = shape.iter().product();
    let data: Vec<f64> = (0..n)
        .map(|i| ((i * 37 + salt * 11) % 23) as f64 / 23.0 - 0.5 + 0.01 * (i % 7) as f64)
        .collect();
    Tensor::from_data(TensorData::new(data, shape), &Default::default())
}

fn values<BB: Backend, const D: usize>(t: Tensor<BB, D>) -> Vec<f64> {
    t.into_data().convert::<f64>().to_vec::<f64>().unwrap()
}

/// `got == want` within `tol` relative to the largest value, and not all zero.
fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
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

#[test]
fn the_loops_match_burns_ops_and_are_adjoint() {
    let x = tensor::<B, 5>(SPEC.frames_shape(), 1);
    let s = tensor::<B, 5>(SPEC.groups_shape(), 2);
    assert_close(
        "sum",
        &values(frame_sum(x.clone())),
        &values(frame_sum_reference(x.clone(), SPEC)),
        1e-12,
    );
    assert_close(
        "expand",
        &values(frame_expand(s.clone(), SPEC)),
        &values(frame_expand_reference(s.clone(), SPEC)),
        1e-12,
    );
    assert_close(
        "center",
        &values(frame_center(x.clone())),
        &values(frame_center_reference(x.clone(), SPEC)),
        1e-12,
    );
    // <sum x, s> = <x, expand s>, and <center x, y> = <x, center y>.
    let lhs = (frame_sum(x.clone()) * s.clone()).sum().into_scalar();
    let rhs = (x.clone() * frame_expand(s, SPEC)).sum().into_scalar();
    assert!((lhs - rhs).abs() < 1e-12, "sum/expand: {lhs} vs {rhs}");
    let y = tensor::<B, 5>(SPEC.frames_shape(), 3);
    let lhs = (frame_center(x.clone()) * y.clone()).sum().into_scalar();
    let rhs = (x * frame_center(y)).sum().into_scalar();
    assert!((lhs - rhs).abs() < 1e-12, "center: {lhs} vs {rhs}");
}

/// Which layer norm to run.
#[derive(Debug, Clone, Copy)]
enum Path {
    Fused,
    Reference,
}

fn norm<BB: PatchBackend>(
    path: Path,
    x: Tensor<BB, 5>,
    affine: Option<(Tensor<BB, 2>, Tensor<BB, 2>)>,
) -> Tensor<BB, 5> {
    match path {
        Path::Fused => layer_norm_frames(x, affine),
        Path::Reference => layer_norm_frames_reference(x, affine),
    }
}

struct Grads {
    value: Vec<f64>,
    inner_x: Vec<f64>,
    outer_x: Vec<f64>,
    outer_gamma: Option<Vec<f64>>,
    outer_loss: f64,
}

/// A one-step MAML-like objective through the layer norm: the inner loss
/// `sum(r * tanh(norm(x)))` is differentiated on `AA` with respect to `x`, `x` takes a
/// step, and the outer loss of the stepped input (plus a penalty on the inner gradient)
/// is differentiated on `A`, through the inner gradient.
fn maml_grads(path: Path, affine: bool) -> Grads {
    type A = Autodiff<B>;
    type AA = Autodiff<Autodiff<B>>;
    let c = SPEC.c;
    let x = tensor::<A, 5>(SPEC.frames_shape(), 4).require_grad();
    let gamma = tensor::<A, 2>([1, c], 5).add_scalar(1.0).require_grad();
    let beta = tensor::<A, 2>([1, c], 6);
    let r = tensor::<AA, 5>(SPEC.frames_shape(), 7);
    let q = tensor::<A, 5>(SPEC.frames_shape(), 8);
    let affine_of = |g: Tensor<A, 2>, b: Tensor<A, 2>| affine.then_some((g, b));

    let x_in = Tensor::<AA, 5>::from_inner(x.clone()).require_grad();
    let affine_in = affine_of(gamma.clone(), beta.clone()).map(|(g, b)| {
        (
            Tensor::<AA, 2>::from_inner(g),
            Tensor::<AA, 2>::from_inner(b),
        )
    });
    let y = norm(path, x_in.clone(), affine_in);
    let value = values(y.clone().inner());
    let g = (y.tanh() * r).sum().backward();
    let gx = x_in.grad(&g).expect("inner gradient of x");

    let x1 = x.clone() - gx.clone().mul_scalar(0.5);
    let y1 = norm(path, x1, affine_of(gamma.clone(), beta));
    let outer = (y1.tanh() * q).sum() + gx.clone().powi_scalar(2).sum().mul_scalar(0.1);
    let outer_loss = outer.clone().into_scalar().elem::<f64>();
    let h = outer.backward();
    Grads {
        value,
        inner_x: values(gx),
        outer_x: values(x.grad(&h).expect("outer gradient of x")),
        outer_gamma: affine.then(|| values(gamma.grad(&h).expect("outer gradient of gamma"))),
        outer_loss,
    }
}

#[test]
fn the_fused_layer_norm_matches_the_composed_one_to_second_order() {
    for affine in [false, true] {
        let fused = maml_grads(Path::Fused, affine);
        let reference = maml_grads(Path::Reference, affine);
        let tol = 1e-10;
        assert_close(
            &format!("value (affine {affine})"),
            &fused.value,
            &reference.value,
            tol,
        );
        assert!(
            (fused.outer_loss - reference.outer_loss).abs() <= tol * reference.outer_loss.abs(),
            "outer loss {} vs {}",
            fused.outer_loss,
            reference.outer_loss
        );
        assert_close(
            &format!("first-order d/dx (affine {affine})"),
            &fused.inner_x,
            &reference.inner_x,
            tol,
        );
        assert_close(
            &format!("second-order d/dx (affine {affine})"),
            &fused.outer_x,
            &reference.outer_x,
            tol,
        );
        if let (Some(f), Some(r)) = (&fused.outer_gamma, &reference.outer_gamma) {
            assert_close("second-order d/dgamma", f, r, tol);
        }
    }
}

#[test]
fn the_fused_layer_norm_normalises_each_frame() {
    let x = tensor::<B, 5>(SPEC.frames_shape(), 9)
        .mul_scalar(3.0)
        .add_scalar(2.0);
    let y = layer_norm_frames(x, None);
    let m = SPEC.group_len() as f64;
    let mean = values(frame_sum(y.clone()).div_scalar(m));
    let var = values(frame_sum(y.clone() * y).div_scalar(m));
    assert!(mean.iter().all(|v| v.abs() < 1e-12), "means {mean:?}");
    // Variance 1 up to the epsilon (1e-5 against a variance of about 0.75 * 9).
    assert!(
        var.iter().all(|v| (v - 1.0).abs() < 1e-4),
        "variances {var:?}"
    );
}
