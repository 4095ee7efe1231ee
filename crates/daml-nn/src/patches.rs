//! Frame convolution's im2col as one differentiable op with an exact adjoint.
//!
//! burn-ndarray computes the input gradient of `conv2d` with a naive scalar loop, and
//! building im2col from nine strided slices costs a zero-filled full-size tensor per tap
//! in every backward pass. [`PatchBackend`] instead provides `im2col` and its adjoint
//! `col2im` as backend ops: on `NdArray` they are direct loops over the data; on
//! `Autodiff<B>` the backward of `im2col` is `B::col2im` and the backward of `col2im` is
//! `B::im2col`. Both are linear, so this is exact at every order of nested autodiff.
//!
//! # Any backend
//!
//! The trait's methods have default bodies, [`im2col_reference`] and [`col2im_reference`],
//! written with burn tensor ops only (zero padding, one stepped slice per kernel tap and a
//! stack for im2col; for col2im, each tap's columns added into its strided window of a
//! zero-filled padded frame with `slice_assign`, then the padding cropped). Any
//! `B: Backend` therefore joins with one line,
//!
//! ```text
//! impl daml_nn::PatchBackend for MyBackend {}
//! ```
//!
//! (which must live in this crate: the orphan rule), and `Autodiff<Autodiff<MyBackend>>`
//! works through the `Autodiff<B>` impl, whose forward and backward ops call those two
//! bodies of `MyBackend`. The `NdArray` impl keeps its direct loops (the fast op), and the
//! `wgpu` cargo feature adds burn-wgpu's `Wgpu` backend this way. The reference functions are
//! public and generic over any backend, autodiff ones included, so
//! `crates/daml-nn/tests/f64/patch_fallback.rs` compares them with the fast op on
//! `NdArray`: values, and first- and second-order gradients through
//! `Autodiff<Autodiff<NdArray>>`.

use burn_autodiff::{
    checkpoint::{base::Checkpointer, strategy::CheckpointStrategy},
    grads::Gradients,
    ops::{unary, Backward, Ops, OpsKind},
    Autodiff,
};
use burn_ndarray::{
    FloatNdArrayElement, IntNdArrayElement, NdArray, NdArrayTensor, QuantElement, SharedArray,
};
use burn_tensor::{
    backend::{AutodiffBackend, Backend},
    ops::FloatTensor,
    ops::PadMode,
    DType, Slice, Tensor, TensorCreationOptions, TensorData, TensorPrimitive,
};

/// Geometry of an im2col over frames `[N, C, T, H, W]` with square kernel `k`, stride `s`
/// and zero padding `p`; the columns are `[N, C*k*k, T*Ho*Wo]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PatchSpec {
    /// Batch (tasks).
    pub n: usize,
    /// Channels.
    pub c: usize,
    /// Frames.
    pub t: usize,
    /// Input height.
    pub h: usize,
    /// Input width.
    pub w: usize,
    /// Kernel size.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
    /// Zero padding on each side.
    pub pad: usize,
}

impl PatchSpec {
    /// Output height.
    pub fn ho(&self) -> usize {
        (self.h + 2 * self.pad - self.kernel) / self.stride + 1
    }

    /// Output width.
    pub fn wo(&self) -> usize {
        (self.w + 2 * self.pad - self.kernel) / self.stride + 1
    }

    /// Shape of the columns.
    pub fn cols_shape(&self) -> [usize; 3] {
        [
            self.n,
            self.c * self.kernel * self.kernel,
            self.t * self.ho() * self.wo(),
        ]
    }

    /// Shape of the frames.
    pub fn frames_shape(&self) -> [usize; 5] {
        [self.n, self.c, self.t, self.h, self.w]
    }

    /// Calls `f(frame_index, col_index)` for every pair of input and column positions
    /// that the im2col copies between (padding positions are skipped).
    /// Calls `f(src, dst, len)` for every run of `len` output columns `dst..dst + len`
    /// that read frame pixels `src, src + stride, ..` (one kernel tap, one output row,
    /// the columns whose pixel lies inside the frame), in a fixed order.
    fn for_each_run(&self, mut f: impl FnMut(usize, usize, usize)) {
        let (ho, wo, k, s, p) = (self.ho(), self.wo(), self.kernel, self.stride, self.pad);
        let l = self.t * ho * wo;
        for n in 0..self.n {
            for c in 0..self.c {
                for ki in 0..k {
                    for kj in 0..k {
                        // Output columns x with 0 <= x * s + kj - p < w.
                        let x0 = p.saturating_sub(kj).div_ceil(s);
                        let x1 = ((self.w + p).saturating_sub(kj)).div_ceil(s).min(wo);
                        if x0 >= x1 {
                            continue;
                        }
                        let row = (n * self.c * k * k + (c * k + ki) * k + kj) * l;
                        for t in 0..self.t {
                            let frame = ((n * self.c + c) * self.t + t) * self.h * self.w;
                            for y in 0..ho {
                                let iy = y * s + ki;
                                if iy < p || iy - p >= self.h {
                                    continue;
                                }
                                let col = row + (t * ho + y) * wo + x0;
                                let src = frame + (iy - p) * self.w + x0 * s + kj - p;
                                f(src, col, x1 - x0);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Backends with the policy's fused ops: im2col and col2im here, and the per-frame
/// statistics of [`crate::frame_stats`] that its layer norm uses.
pub trait PatchBackend: crate::frame_stats::FrameStatsBackend {
    /// `frames [N, C, T, H, W] -> cols [N, C*k*k, T*Ho*Wo]`.
    fn im2col(frames: FloatTensor<Self>, spec: PatchSpec) -> FloatTensor<Self> {
        im2col_reference::<Self>(float(frames), spec)
            .into_primitive()
            .tensor()
    }

    /// The adjoint of [`PatchBackend::im2col`]: `cols -> frames`, summing overlapping taps.
    fn col2im(cols: FloatTensor<Self>, spec: PatchSpec) -> FloatTensor<Self> {
        col2im_reference::<Self>(float(cols), spec)
            .into_primitive()
            .tensor()
    }

    /// The tensor cut from the graph of every autodiff level that tracks it. `detach` cuts
    /// only the outermost level: under `Autodiff<Autodiff<B>>` the values stay tracked one
    /// level down, where the meta-gradient flows. A backend without autodiff has nothing to
    /// cut.
    fn detach_all_levels(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        tensor
    }
}

/// [`PatchBackend::detach_all_levels`] on a tensor.
pub fn detach_all_levels<B: PatchBackend, const D: usize>(t: Tensor<B, D>) -> Tensor<B, D> {
    float(B::detach_all_levels(t.into_primitive().tensor()))
}

/// im2col on a tensor.
pub fn im2col<B: PatchBackend>(frames: Tensor<B, 5>, spec: PatchSpec) -> Tensor<B, 3> {
    debug_assert_eq!(frames.dims(), spec.frames_shape());
    float(B::im2col(frames.into_primitive().tensor(), spec))
}

/// col2im (the adjoint of [`im2col`]) on a tensor.
pub fn col2im<B: PatchBackend>(cols: Tensor<B, 3>, spec: PatchSpec) -> Tensor<B, 5> {
    debug_assert_eq!(cols.dims(), spec.cols_shape());
    float(B::col2im(cols.into_primitive().tensor(), spec))
}

/// A float primitive as a tensor.
fn float<B: Backend, const D: usize>(t: FloatTensor<B>) -> Tensor<B, D> {
    Tensor::from_primitive(TensorPrimitive::Float(t))
}

/// The `[.., .., .., rows, cols]` window of kernel tap `(ki, kj)` in the zero-padded
/// frames `[N, C, T, H + 2p, W + 2p]`: rows `ki, ki + s, ..., ki + s (Ho - 1)`, columns
/// likewise.
fn tap_window(spec: &PatchSpec, ki: usize, kj: usize) -> [Slice; 5] {
    let s = spec.stride;
    let along = |start: usize, len: usize| {
        Slice::new(
            start as isize,
            Some((start + s * (len - 1) + 1) as isize),
            s as isize,
        )
    };
    [
        Slice::full(),
        Slice::full(),
        Slice::full(),
        along(ki, spec.ho()),
        along(kj, spec.wo()),
    ]
}

/// im2col from burn tensor ops (the default [`PatchBackend::im2col`]): zero padding, one
/// stepped slice per kernel tap, stacked after the channel axis. Exact on any backend and
/// at any order of autodiff (burn differentiates pad, slice and stack).
///
/// `frames [N, C, T, H, W] -> [N, C*k*k, T*Ho*Wo]`, row `(c*k + ki)*k + kj`, column
/// `(t*Ho + y)*Wo + x`, the same layout as the `NdArray` loops.
pub fn im2col_reference<B: Backend>(frames: Tensor<B, 5>, spec: PatchSpec) -> Tensor<B, 3> {
    debug_assert_eq!(frames.dims(), spec.frames_shape());
    let p = spec.pad;
    let padded = if p > 0 {
        frames.pad([(p, p), (p, p)], PadMode::Constant(0.0))
    } else {
        frames
    };
    let k = spec.kernel;
    let taps: Vec<Tensor<B, 5>> = (0..k * k)
        .map(|tap| padded.clone().slice(tap_window(&spec, tap / k, tap % k)))
        .collect();
    // [N, C, k*k, T, Ho, Wo]
    daml_core::concat::stack::<_, _, 6>(taps, 2).reshape(spec.cols_shape())
}

/// col2im from burn tensor ops (the default [`PatchBackend::col2im`]), the adjoint of
/// [`im2col_reference`]: each tap's columns are added into its strided window of a
/// zero-filled padded frame (`slice_assign`), then the padding is cropped. Exact on any
/// backend and at any order of autodiff.
///
/// `cols [N, C*k*k, T*Ho*Wo] -> frames [N, C, T, H, W]`.
pub fn col2im_reference<B: Backend>(cols: Tensor<B, 3>, spec: PatchSpec) -> Tensor<B, 5> {
    debug_assert_eq!(cols.dims(), spec.cols_shape());
    let PatchSpec {
        n,
        c,
        t,
        h,
        w,
        kernel: k,
        pad: p,
        ..
    } = spec;
    let (ho, wo) = (spec.ho(), spec.wo());
    let options = TensorCreationOptions::new(cols.device()).with_dtype(cols.dtype());
    let taps = cols.reshape([n, c, k * k, t * ho * wo]);
    let mut padded = Tensor::<B, 5>::zeros([n, c, t, h + 2 * p, w + 2 * p], options);
    for tap in 0..k * k {
        let window = tap_window(&spec, tap / k, tap % k);
        let values = taps.clone().narrow(2, tap, 1).reshape([n, c, t, ho, wo]);
        let sum = padded.clone().slice(window) + values;
        padded = padded.slice_assign(window, sum);
    }
    if p > 0 {
        padded.slice([
            Slice::full(),
            Slice::full(),
            Slice::full(),
            Slice::from(p..p + h),
            Slice::from(p..p + w),
        ])
    } else {
        padded
    }
}

/// Copies between frames and columns on the host, in the data's own precision.
fn transfer<E: Copy + Default + std::ops::AddAssign>(
    input: &[E],
    spec: &PatchSpec,
    forward: bool,
) -> Vec<E> {
    let s = spec.stride;
    if forward {
        let mut out = vec![E::default(); spec.cols_shape().iter().product()];
        spec.for_each_run(|src, dst, len| {
            let dst = &mut out[dst..dst + len];
            if s == 1 {
                dst.copy_from_slice(&input[src..src + len]);
            } else {
                let src = &input[src..src + s * (len - 1) + 1];
                for (d, v) in dst.iter_mut().zip(src.iter().step_by(s)) {
                    *d = *v;
                }
            }
        });
        out
    } else {
        let mut out = vec![E::default(); spec.frames_shape().iter().product()];
        spec.for_each_run(|src, dst, len| {
            let cols = &input[dst..dst + len];
            let frame = &mut out[src..src + s * (len - 1) + 1];
            for (d, v) in frame.iter_mut().step_by(s).zip(cols) {
                *d += *v;
            }
        });
        out
    }
}

/// im2col (`forward`) or col2im through host memory: for CPU backends a plain copy.
fn host_patches<B: Backend>(
    input: FloatTensor<B>,
    spec: PatchSpec,
    forward: bool,
) -> FloatTensor<B> {
    let device = B::float_device(&input);
    let (in_len, out_shape): (usize, Vec<usize>) = if forward {
        (
            spec.frames_shape().iter().product(),
            spec.cols_shape().to_vec(),
        )
    } else {
        (
            spec.cols_shape().iter().product(),
            spec.frames_shape().to_vec(),
        )
    };
    let flat = B::float_reshape(input, burn_tensor::Shape::new([in_len]));
    let data = Tensor::<B, 1>::from_primitive(TensorPrimitive::Float(flat)).into_data();
    let out = match data.dtype {
        DType::F64 => TensorData::new(
            transfer(data.as_slice::<f64>().expect("f64 data"), &spec, forward),
            out_shape,
        ),
        DType::F32 => TensorData::new(
            transfer(data.as_slice::<f32>().expect("f32 data"), &spec, forward),
            out_shape,
        ),
        _ => {
            let values = data.convert::<f32>();
            TensorData::new(
                transfer(values.as_slice::<f32>().expect("f32 data"), &spec, forward),
                out_shape,
            )
        }
    };
    B::float_from_data(out, &device)
}

impl<E: FloatNdArrayElement, I: IntNdArrayElement, Q: QuantElement> PatchBackend
    for NdArray<E, I, Q>
where
    NdArrayTensor: From<SharedArray<E>>,
    NdArrayTensor: From<SharedArray<I>>,
{
    fn im2col(frames: FloatTensor<Self>, spec: PatchSpec) -> FloatTensor<Self> {
        host_patches::<Self>(frames, spec, true)
    }

    fn col2im(cols: FloatTensor<Self>, spec: PatchSpec) -> FloatTensor<Self> {
        host_patches::<Self>(cols, spec, false)
    }
}

#[derive(Debug)]
struct Im2ColBackward;

impl<B: PatchBackend> Backward<B, 1> for Im2ColBackward {
    type State = PatchSpec;

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let spec = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::col2im(grad, spec));
    }
}

#[derive(Debug)]
struct Col2ImBackward;

impl<B: PatchBackend> Backward<B, 1> for Col2ImBackward {
    type State = PatchSpec;

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let spec = ops.state;
        unary::<B, _>(ops.parents, ops.node, grads, |grad| B::im2col(grad, spec));
    }
}

impl<B: PatchBackend, C: CheckpointStrategy> PatchBackend for Autodiff<B, C> {
    fn detach_all_levels(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        <Self as AutodiffBackend>::from_inner(B::detach_all_levels(
            <Self as AutodiffBackend>::inner(tensor),
        ))
    }

    fn im2col(frames: FloatTensor<Self>, spec: PatchSpec) -> FloatTensor<Self> {
        let out = B::im2col(frames.primitive.clone(), spec);
        match Im2ColBackward
            .prepare::<C>([frames.node.clone()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish(spec, out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }

    fn col2im(cols: FloatTensor<Self>, spec: PatchSpec) -> FloatTensor<Self> {
        let out = B::col2im(cols.primitive.clone(), spec);
        match Col2ImBackward
            .prepare::<C>([cols.node.clone()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish(spec, out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }
}

/// burn-wgpu's default backend (`wgpu` feature): the tensor-op fallback of [`PatchBackend`].
#[cfg(feature = "wgpu")]
impl PatchBackend for burn_wgpu::Wgpu {}
