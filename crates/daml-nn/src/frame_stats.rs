//! Per-frame statistics of `[N, C, T, H, W]` activations as fused linear ops with exact
//! adjoints, for the policy's layer normalisation.
//!
//! Layer norm over `(C, H, W)` written with burn's ops costs three `mean_dim`s per mean,
//! a broadcasting subtraction and a broadcasting division, and the backward of each
//! broadcast is a chain of `sum_dim`s. On the 2-core CPU that was about 40 % of a
//! second-order meta-training step (docs/PERFORMANCE.md). [`FrameStatsBackend`] instead
//! provides three linear ops over the groups `(n, t)` (each group is the `C * H * W`
//! values of one frame):
//!
//! * [`frame_sum`]: `[N, C, T, H, W] -> [N, 1, T, 1, 1]`, the sum of each group;
//! * [`frame_expand`]: `[N, 1, T, 1, 1] -> [N, C, T, H, W]`, each group's value repeated,
//!   the adjoint of `frame_sum`;
//! * [`frame_center`]: `x - mean` of each group, a projection, so its own adjoint.
//!
//! On `Autodiff<B>` the backward of `frame_sum` is `B::frame_expand`, the backward of
//! `frame_expand` is `B::frame_sum` and the backward of `frame_center` is
//! `B::frame_center`. All three are linear, so, as for `im2col` in [`crate::patches`],
//! nested autodiff through them is exact at every order. [`crate::ops::layer_norm_frames`]
//! builds the normalisation from them and elementwise products of full-size tensors (no
//! broadcasting of a full-size operand).
//!
//! The trait's default bodies use burn tensor ops only, so any backend joins with
//! `impl FrameStatsBackend for X {}`; `NdArray` has direct loops over the data.
//! `crates/daml-nn/tests/f64/frame_stats.rs` checks the loops against the default
//! bodies and the layer norm built from them against the composed one
//! ([`crate::ops::layer_norm_frames_reference`]): values, first- and second-order
//! gradients.

use burn_autodiff::{
    checkpoint::{base::Checkpointer, strategy::CheckpointStrategy},
    grads::Gradients,
    ops::{unary, Backward, Ops, OpsKind},
    Autodiff,
};
use burn_ndarray::{
    FloatNdArrayElement, IntNdArrayElement, NdArray, NdArrayTensor, QuantElement, SharedArray,
};
use burn_tensor::{backend::Backend, ops::FloatTensor, DType, Tensor, TensorData, TensorPrimitive};

/// The shape of a frame batch `[N, C, T, H, W]`; the groups are `(n, t)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSpec {
    /// Demos.
    pub n: usize,
    /// Channels.
    pub c: usize,
    /// Frames per demo.
    pub t: usize,
    /// Height.
    pub h: usize,
    /// Width.
    pub w: usize,
}

impl FrameSpec {
    /// The spec of a frame batch.
    pub fn of<B: Backend>(x: &Tensor<B, 5>) -> Self {
        let [n, c, t, h, w] = x.dims();
        FrameSpec { n, c, t, h, w }
    }

    /// `[N, C, T, H, W]`.
    pub fn frames_shape(&self) -> [usize; 5] {
        [self.n, self.c, self.t, self.h, self.w]
    }

    /// `[N, 1, T, 1, 1]`: one value per group.
    pub fn groups_shape(&self) -> [usize; 5] {
        [self.n, 1, self.t, 1, 1]
    }

    /// Values per group, `C * H * W`.
    pub fn group_len(&self) -> usize {
        self.c * self.h * self.w
    }

    /// Calls `f(group, offset)` for every contiguous run of `H * W` values: the run at
    /// `offset` belongs to `group = n * T + t`. Runs come in memory order.
    fn for_each_run(&self, mut f: impl FnMut(usize, usize)) {
        let hw = self.h * self.w;
        for n in 0..self.n {
            for c in 0..self.c {
                for t in 0..self.t {
                    f(n * self.t + t, ((n * self.c + c) * self.t + t) * hw);
                }
            }
        }
    }
}

/// Backends with the fused per-frame statistics; see the module docs.
pub trait FrameStatsBackend: Backend {
    /// Sum of each group: `[N, C, T, H, W] -> [N, 1, T, 1, 1]`.
    fn frame_sum(x: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        frame_sum_reference::<Self>(float(x), spec)
            .into_primitive()
            .tensor()
    }

    /// Each group's value repeated over the group: `[N, 1, T, 1, 1] -> [N, C, T, H, W]`.
    fn frame_expand(s: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        frame_expand_reference::<Self>(float(s), spec)
            .into_primitive()
            .tensor()
    }

    /// Each group minus its mean.
    fn frame_center(x: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        frame_center_reference::<Self>(float(x), spec)
            .into_primitive()
            .tensor()
    }
}

/// [`FrameStatsBackend::frame_sum`] on tensors.
pub fn frame_sum<B: FrameStatsBackend>(x: Tensor<B, 5>) -> Tensor<B, 5> {
    let spec = FrameSpec::of(&x);
    float(B::frame_sum(x.into_primitive().tensor(), spec))
}

/// [`FrameStatsBackend::frame_expand`] on tensors: `s` (`[N, 1, T, 1, 1]`) over `spec`.
pub fn frame_expand<B: FrameStatsBackend>(s: Tensor<B, 5>, spec: FrameSpec) -> Tensor<B, 5> {
    debug_assert_eq!(s.dims(), spec.groups_shape());
    float(B::frame_expand(s.into_primitive().tensor(), spec))
}

/// [`FrameStatsBackend::frame_center`] on tensors.
pub fn frame_center<B: FrameStatsBackend>(x: Tensor<B, 5>) -> Tensor<B, 5> {
    let spec = FrameSpec::of(&x);
    float(B::frame_center(x.into_primitive().tensor(), spec))
}

fn float<B: Backend, const D: usize>(t: FloatTensor<B>) -> Tensor<B, D> {
    Tensor::from_primitive(TensorPrimitive::Float(t))
}

/// The default body of [`FrameStatsBackend::frame_sum`], from burn tensor ops.
pub fn frame_sum_reference<B: Backend>(x: Tensor<B, 5>, spec: FrameSpec) -> Tensor<B, 5> {
    debug_assert_eq!(x.dims(), spec.frames_shape());
    x.sum_dim(1).sum_dim(3).sum_dim(4)
}

/// The default body of [`FrameStatsBackend::frame_expand`], from burn tensor ops.
pub fn frame_expand_reference<B: Backend>(s: Tensor<B, 5>, spec: FrameSpec) -> Tensor<B, 5> {
    debug_assert_eq!(s.dims(), spec.groups_shape());
    s.repeat(&[1, spec.c, 1, spec.h, spec.w])
}

/// The default body of [`FrameStatsBackend::frame_center`], from burn tensor ops.
pub fn frame_center_reference<B: Backend>(x: Tensor<B, 5>, spec: FrameSpec) -> Tensor<B, 5> {
    let mean = frame_sum_reference(x.clone(), spec).div_scalar(spec.group_len() as f64);
    x - frame_expand_reference(mean, spec)
}

/// The float types the host loops run in. Group sums accumulate in f64 whatever the
/// data's precision (a frame at 64 x 64 with 16 channels is 16,384 values).
trait HostFloat: Copy + Default + std::ops::Sub<Output = Self> {
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
}

impl HostFloat for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

impl HostFloat for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn from_f64(v: f64) -> Self {
        v
    }
}

/// The sum of `xs` in f64, in eight interleaved partial sums (so that it vectorises) added
/// in a fixed order at the end.
fn sum_f64<E: HostFloat>(xs: &[E]) -> f64 {
    let mut lanes = [0.0f64; 8];
    let chunks = xs.chunks_exact(8);
    let tail: f64 = chunks.remainder().iter().map(|v| v.to_f64()).sum();
    for chunk in chunks {
        for (lane, v) in lanes.iter_mut().zip(chunk) {
            *lane += v.to_f64();
        }
    }
    lanes.iter().sum::<f64>() + tail
}

/// One of the three fused ops.
#[derive(Debug, Clone, Copy)]
enum FrameOp {
    Sum,
    Expand,
    Center,
}

impl FrameOp {
    /// The op whose matrix is this one's transpose.
    fn adjoint(self) -> FrameOp {
        match self {
            FrameOp::Sum => FrameOp::Expand,
            FrameOp::Expand => FrameOp::Sum,
            FrameOp::Center => FrameOp::Center,
        }
    }

    /// The op on backend `B`.
    fn apply<B: FrameStatsBackend>(self, x: FloatTensor<B>, spec: FrameSpec) -> FloatTensor<B> {
        match self {
            FrameOp::Sum => B::frame_sum(x, spec),
            FrameOp::Expand => B::frame_expand(x, spec),
            FrameOp::Center => B::frame_center(x, spec),
        }
    }

    fn input_shape(self, spec: &FrameSpec) -> [usize; 5] {
        self.adjoint().output_shape(spec)
    }

    fn output_shape(self, spec: &FrameSpec) -> [usize; 5] {
        match self {
            FrameOp::Sum => spec.groups_shape(),
            FrameOp::Expand | FrameOp::Center => spec.frames_shape(),
        }
    }

    /// The op on host data, in the data's own precision, in a fixed order.
    fn run<E: HostFloat>(self, input: &[E], spec: &FrameSpec) -> Vec<E> {
        let hw = spec.h * spec.w;
        let group_sums = |x: &[E]| {
            let mut sums = vec![0.0f64; spec.n * spec.t];
            spec.for_each_run(|g, at| {
                sums[g] += sum_f64(&x[at..at + hw]);
            });
            sums
        };
        match self {
            FrameOp::Sum => group_sums(input).into_iter().map(E::from_f64).collect(),
            FrameOp::Expand => {
                let mut out = vec![E::default(); spec.frames_shape().iter().product()];
                spec.for_each_run(|g, at| out[at..at + hw].fill(input[g]));
                out
            }
            FrameOp::Center => {
                let m = spec.group_len() as f64;
                let means: Vec<E> = group_sums(input)
                    .into_iter()
                    .map(|s| E::from_f64(s / m))
                    .collect();
                let mut out = input.to_vec();
                spec.for_each_run(|g, at| {
                    for v in &mut out[at..at + hw] {
                        *v = *v - means[g];
                    }
                });
                out
            }
        }
    }
}

/// A fused op through host memory: for CPU backends the data itself.
fn host_frame_op<B: Backend>(
    input: FloatTensor<B>,
    spec: FrameSpec,
    op: FrameOp,
) -> FloatTensor<B> {
    let device = B::float_device(&input);
    let len = op.input_shape(&spec).iter().product();
    let flat = B::float_reshape(input, burn_tensor::Shape::new([len]));
    let data = float::<B, 1>(flat).into_data();
    let shape = op.output_shape(&spec).to_vec();
    let out = match data.dtype {
        DType::F64 => TensorData::new(
            op.run(data.as_slice::<f64>().expect("f64 data"), &spec),
            shape,
        ),
        DType::F32 => TensorData::new(
            op.run(data.as_slice::<f32>().expect("f32 data"), &spec),
            shape,
        ),
        _ => {
            let values = data.convert::<f32>();
            TensorData::new(
                op.run(values.as_slice::<f32>().expect("f32 data"), &spec),
                shape,
            )
        }
    };
    B::float_from_data(out, &device)
}

impl<E: FloatNdArrayElement, I: IntNdArrayElement, Q: QuantElement> FrameStatsBackend
    for NdArray<E, I, Q>
where
    NdArrayTensor: From<SharedArray<E>>,
    NdArrayTensor: From<SharedArray<I>>,
{
    fn frame_sum(x: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        host_frame_op::<Self>(x, spec, FrameOp::Sum)
    }

    fn frame_expand(s: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        host_frame_op::<Self>(s, spec, FrameOp::Expand)
    }

    fn frame_center(x: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        host_frame_op::<Self>(x, spec, FrameOp::Center)
    }
}

/// The backward of a fused op: its adjoint, applied to the incoming gradient.
#[derive(Debug)]
struct AdjointBackward;

impl<B: FrameStatsBackend> Backward<B, 1> for AdjointBackward {
    type State = (FrameSpec, FrameOp);

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let (spec, op) = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| {
            op.adjoint().apply::<B>(grad, spec)
        });
    }
}

/// `B`'s `op` of `input`, recorded with the op's adjoint as its backward.
fn tracked<B: FrameStatsBackend, C: CheckpointStrategy>(
    input: FloatTensor<Autodiff<B, C>>,
    spec: FrameSpec,
    op: FrameOp,
) -> FloatTensor<Autodiff<B, C>> {
    let out = op.apply::<B>(input.primitive.clone(), spec);
    match AdjointBackward
        .prepare::<C>([input.node.clone()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => prep.finish((spec, op), out),
        OpsKind::UnTracked(prep) => prep.finish(out),
    }
}

impl<B: FrameStatsBackend, C: CheckpointStrategy> FrameStatsBackend for Autodiff<B, C> {
    fn frame_sum(x: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        tracked::<B, C>(x, spec, FrameOp::Sum)
    }

    fn frame_expand(s: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        tracked::<B, C>(s, spec, FrameOp::Expand)
    }

    fn frame_center(x: FloatTensor<Self>, spec: FrameSpec) -> FloatTensor<Self> {
        tracked::<B, C>(x, spec, FrameOp::Center)
    }
}

/// burn-wgpu's default backend (`wgpu` feature): the tensor-op default bodies.
#[cfg(feature = "wgpu")]
impl FrameStatsBackend for burn_wgpu::Wgpu {}
