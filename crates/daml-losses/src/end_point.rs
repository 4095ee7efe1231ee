//! An adaptation loss that asks the policy to attend to where the video ends (`end-point`;
//! not in the paper).
//!
//! In placing the target container stands still; what marks it is that the hand and the
//! item end in it. This loss finds that place in the video without labels: the channels
//! whose feature points moved most between the first and the last frame (the hand, the
//! item) give the *end point*
//!
//! `r = sum_c softmax_c(k |f_c(T) - f_c(1)|^2 / s^2) f_c(T)`,
//!
//! a softmax over channels with a learned sharpness `k` (`s^2` below), and the loss is the squared
//! distance of the policy's attended point `a(t)` (daml-nn's `pose_attention`: the one
//! feature point its pose heads read, `sum_c softmax(l)_c f_c(t)`) from it, over the
//! video's frames, in units of the spread of the feature points:
//!
//! `L = w mean_t |a(t) - r|^2 / s^2`, `s^2 = mean_{t,c} |f_c(t) - mean_c f_c(t)|^2`,
//!
//! with `r` and `s` held fixed (a stop-gradient). Soft-argmax points crowd towards the
//! image centre (a spread of a few hundredths at the start of meta-training), so without
//! the normalisation by `s^2` the motions would not stand out and the step would be
//! hundreds of times smaller there than once the points sharpen.
//!
//! Its gradient on an attention logit `l_c` is `2w/(T s^2) sum_t p_c (f_c(t) - a(t)) . (a(t) - r)`:
//! it raises the channels whose points stay near the end point through the video, the
//! still container the item ends in above all, and lowers the others. A channel stands
//! for a colour, so in the robot's scene, where the containers stand elsewhere, the adapted
//! attention reads the pose heads from the same container. Both points are in the image's
//! coordinates, so there is no offset to learn between them. It needs a policy with
//! `pose_attention = true` and the video's first and last frames among the inner demo's
//! (`human_frames = "spread"` in meta-training; evaluation always adapts on both).

use burn_tensor::{activation, backend::Backend, Tensor};
use daml_core::{AdaptationLoss, CoreError, Init, LossInput, ParamSet, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::{LossError, LossSpec, NestedLoss};

/// Options of the `end-point` loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EndPointLossConfig {
    /// Weight of the normalised squared distance (default 1). With a uniform attention over
    /// 16 channels a logit's gradient is then about a tenth of the weight; the meta-learned
    /// step size moves slowly from where it starts, so set that to match.
    pub weight: f32,
    /// The starting sharpness `k` of the softmax over the channels' squared motion in units
    /// of the points' spread (default 20: a channel that moved half the spread counts e^5
    /// times one that stood still). Meta-learned (as its logarithm).
    pub sharpness: f32,
    /// Holds the video's feature points fixed in the attended point as well (default
    /// false): the loss then depends on the policy's parameters only through the attention
    /// weights, and it asks the learner for the points cut from the meta-gradient too
    /// ([`AdaptationLoss::holds_features`]), so meta-training cannot shape the video's
    /// points through the inner step until the loss has nothing to say (with it off, the
    /// thirteenth session's placing run had an inner loss of about 0.001 from iteration 300
    /// on). The conv layers are then trained by the outer objective alone.
    pub hold_features: bool,
}

impl Default for EndPointLossConfig {
    fn default() -> Self {
        EndPointLossConfig {
            weight: 1.0,
            sharpness: 20.0,
            hold_features: false,
        }
    }
}

/// `w mean_t |a(t) - r|^2 / s^2`, `r` the motion-weighted end point of the video and `s` the
/// spread of its feature points (both fixed).
#[derive(Debug, Clone)]
pub struct EndPointLoss {
    specs: Vec<ParamSpec>,
    weight: f32,
    hold_features: bool,
    channels: usize,
}

impl EndPointLoss {
    /// Builds the loss for a policy with `feature_dim` feature points (`[x_1..x_C,
    /// y_1..y_C]`).
    pub fn new(config: EndPointLossConfig, feature_dim: usize) -> Result<Self, LossError> {
        let bad = |reason: String| {
            Err(LossError::Options {
                loss: "end-point".into(),
                reason,
            })
        };
        if !(config.weight.is_finite() && config.weight > 0.0) {
            return bad(format!("weight must be positive, got {}", config.weight));
        }
        if !(config.sharpness.is_finite() && config.sharpness > 0.0) {
            return bad(format!(
                "sharpness must be positive, got {}",
                config.sharpness
            ));
        }
        if feature_dim == 0 || !feature_dim.is_multiple_of(2) {
            return bad("the policy's feature points must be (x, y) per channel".into());
        }
        let specs = vec![ParamSpec::new(
            "end_point.log_sharpness",
            &[1],
            false,
            Init::Constant {
                value: config.sharpness.ln(),
            },
        )];
        Ok(EndPointLoss {
            specs,
            weight: config.weight,
            hold_features: config.hold_features,
            channels: feature_dim / 2,
        })
    }

    /// The loss parameters, the same at every backend (the sharpness).
    pub(crate) fn specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    /// Checks that the feature points `[N, T, F]` are the ones this loss was built for;
    /// `loss` names the loss in the error.
    pub(crate) fn check_features<B: Backend>(
        &self,
        loss: &str,
        features: &Tensor<B, 3>,
    ) -> daml_core::Result<()> {
        let [.., f] = features.dims();
        if f == 2 * self.channels {
            return Ok(());
        }
        Err(CoreError::Unsupported(format!(
            "adaptation loss '{loss}' built for {} feature points, got {f}",
            2 * self.channels
        )))
    }

    /// The end point `r [N, 2]` of feature points `[N, T, 2C]` (held fixed), given their
    /// spread `s^2 [N]`; the sharpness is `psi`'s first tensor.
    pub(crate) fn end_point<B: Backend>(
        &self,
        psi: &ParamSet<B>,
        features: &Tensor<B, 3>,
        spread: Tensor<B, 1>,
    ) -> Tensor<B, 2> {
        let [n, t, f] = features.dims();
        let c = self.channels;
        let frame = |i: usize| {
            features
                .clone()
                .slice([0..n, i..i + 1, 0..f])
                .reshape([n, 2, c])
                .detach()
        };
        let (first, last) = (frame(0), frame(t - 1));
        let motion = (last.clone() - first)
            .powi_scalar(2)
            .sum_dim(1)
            .reshape([n, c])
            / spread.reshape([n, 1]);
        let sharpness = psi.tensors()[0].clone().exp().reshape([1, 1]);
        let weights = activation::softmax(motion * sharpness, 1).reshape([n, 1, c]);
        (last * weights).sum_dim(2).reshape([n, 2])
    }

    /// The attended point `[N, T, 2]` from the policy's attention weights over the feature
    /// points held fixed (`hold_features`).
    fn attended_on_held_points<B: Backend>(
        &self,
        input: &LossInput<B>,
    ) -> daml_core::Result<Tensor<B, 3>> {
        let weights = input.attention.clone().ok_or_else(|| {
            CoreError::Unsupported(
                "adaptation loss 'end-point' with hold_features needs the policy's attention \
                 weights"
                    .into(),
            )
        })?;
        Ok(daml_nn::attended_point(
            input.features.clone().detach(),
            weights,
        ))
    }

    /// The mean squared distance `s^2 [N]` of the feature points `[N, T, 2C]` from each
    /// frame's mean point (held fixed; at least `1e-6`).
    pub(crate) fn spread<B: Backend>(&self, features: &Tensor<B, 3>) -> Tensor<B, 1> {
        let [n, t, _] = features.dims();
        let points = features.clone().detach().reshape([n, t, 2, self.channels]);
        let centred = points.clone() - points.mean_dim(3);
        centred
            .powi_scalar(2)
            .sum_dim(2)
            .mean_dim(3)
            .mean_dim(1)
            .reshape([n])
            .clamp_min(1e-6)
    }
}

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(EndPointLoss::new(
        spec.parse("end-point")?,
        spec.feature_dim,
    )?))
}

impl<B: Backend> AdaptationLoss<B> for EndPointLoss {
    fn name(&self) -> &str {
        "end-point"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn holds_features(&self) -> bool {
        self.hold_features
    }

    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let attended = input.attended_point.as_ref().ok_or_else(|| {
            CoreError::Unsupported(
                "adaptation loss 'end-point' needs a policy whose pose heads read one point \
                 (pose_attention = true or pose_template = true)"
                    .into(),
            )
        })?;
        let [n, ..] = input.features.dims();
        self.check_features("end-point", &input.features)?;
        let spread = self.spread(&input.features);
        let end = self
            .end_point(psi, &input.features, spread.clone())
            .reshape([n, 1, 2]);
        let attended = if self.hold_features {
            self.attended_on_held_points(input)?
        } else {
            attended.clone()
        };
        let distance = (attended.clone() - end).powi_scalar(2).sum_dim(2);
        Ok((distance.mean_dim(1).reshape([n]) / spread).mul_scalar(self.weight))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_autodiff::Autodiff;
    use burn_ndarray::NdArray;
    use burn_tensor::TensorData;
    use daml_core::ParamValues;

    type B = NdArray<f32>;

    /// Two channels over two frames: channel 0 stands at (0.5, 0.5); channel 1 moves
    /// from (-0.5, -0.5) to (0.4, 0.6). Layout `[x_0, x_1, y_0, y_1]` per frame.
    fn features() -> Vec<f32> {
        vec![0.5, -0.5, 0.5, -0.5, /* t = 1 */ 0.5, 0.4, 0.5, 0.6]
    }

    fn input<BB: Backend>(attended: Tensor<BB, 3>, device: &BB::Device) -> LossInput<BB> {
        LossInput {
            features: Tensor::from_data(TensorData::new(features(), [1, 2, 4]), device),
            hidden: Tensor::zeros([1, 2, 3], device),
            behaviour_cloning: None,
            pose_error: None,
            attended_point: Some(attended),
            attention: None,
            attended_map: None,
        }
    }

    fn unweighted() -> EndPointLoss {
        let config = EndPointLossConfig {
            weight: 1.0,
            sharpness: 1000.0,
            hold_features: false,
        };
        EndPointLoss::new(config, 4).unwrap()
    }

    #[test]
    fn the_end_point_is_where_the_moving_channel_ends() {
        let l = unweighted();
        let device = Default::default();
        let psi =
            ParamValues::init(AdaptationLoss::<B>::param_specs(&l), 0).to_param_set::<B>(&device);
        let at = |point: [f32; 2]| {
            let attended = Tensor::<B, 3>::from_data(
                TensorData::new([point, point].concat(), [1, 2, 2]),
                &device,
            );
            AdaptationLoss::<B>::loss(&l, &psi, &input(attended, &device))
                .unwrap()
                .into_scalar()
        };
        // The points' spread: s^2 = (0.5 + 0.005) / 2.
        assert!(at([0.4, 0.6]) < 1e-6);
        assert!((at([0.4, 0.4]) - 0.04 / 0.2525).abs() < 1e-5);
    }

    #[test]
    fn its_gradient_moves_the_attended_point_and_not_the_end_point() {
        type AB = Autodiff<B>;
        let l = unweighted();
        let device = Default::default();
        let psi =
            ParamValues::init(AdaptationLoss::<AB>::param_specs(&l), 0).to_param_set::<AB>(&device);
        let attended = Tensor::<AB, 3>::zeros([1, 2, 2], &device).require_grad();
        let features = Tensor::<AB, 3>::from_data(TensorData::new(features(), [1, 2, 4]), &device)
            .require_grad();
        let input = LossInput {
            features: features.clone(),
            ..input(attended.clone(), &device)
        };
        let grads = AdaptationLoss::<AB>::loss(&l, &psi, &input)
            .unwrap()
            .sum()
            .backward();
        assert!(features.grad(&grads).is_none());
        // d/da mean_t |a - r|^2 / s^2 = (a - r) / s^2 at each of the 2 frames: towards
        // (0.4, 0.6), s^2 = 0.2525.
        let g: Vec<f32> = attended.grad(&grads).unwrap().into_data().to_vec().unwrap();
        for t in 0..2 {
            assert!((g[2 * t] + 0.4 / 0.2525).abs() < 1e-3, "{g:?}");
            assert!((g[2 * t + 1] + 0.6 / 0.2525).abs() < 1e-3, "{g:?}");
        }
    }

    #[test]
    fn holding_the_features_leaves_the_value_and_only_the_attention_gets_a_gradient() {
        type AB = Autodiff<B>;
        let device = Default::default();
        let held = EndPointLoss::new(
            EndPointLossConfig {
                hold_features: true,
                ..EndPointLossConfig::default()
            },
            4,
        )
        .unwrap();
        let psi = ParamValues::init(AdaptationLoss::<AB>::param_specs(&held), 0)
            .to_param_set::<AB>(&device);
        let features = Tensor::<AB, 3>::from_data(TensorData::new(features(), [1, 2, 4]), &device)
            .require_grad();
        let weights =
            Tensor::<AB, 2>::from_data(TensorData::new(vec![0.25f32, 0.75], [1, 2]), &device)
                .require_grad();
        // The attended point the policy would give: 0.25 channel 0 + 0.75 channel 1.
        let attended = Tensor::<AB, 3>::from_data(
            TensorData::new(vec![-0.25f32, -0.25, 0.425, 0.575], [1, 2, 2]),
            &device,
        );
        let input = LossInput {
            features: features.clone(),
            attention: Some(weights.clone()),
            attended_map: None,
            ..input(attended, &device)
        };
        assert!(AdaptationLoss::<AB>::holds_features(&held));
        let value = AdaptationLoss::<AB>::loss(&held, &psi, &input).unwrap();
        let free = EndPointLoss::new(EndPointLossConfig::default(), 4).unwrap();
        let expected = AdaptationLoss::<AB>::loss(&free, &psi, &input).unwrap();
        let (v, e) = (value.clone().into_scalar(), expected.into_scalar());
        assert!((v - e).abs() < 1e-5, "{v} against {e}");
        let grads = value.sum().backward();
        assert!(features.grad(&grads).is_none());
        let g: Vec<f32> = weights.grad(&grads).unwrap().into_data().to_vec().unwrap();
        // Channel 0 stays near the end point through the video, channel 1 only arrives
        // there: the loss falls faster by raising channel 0 (a still container).
        assert!(g[0] < g[1], "{g:?}");
    }

    #[test]
    fn holding_the_features_needs_the_attention_weights() {
        let held = EndPointLoss::new(
            EndPointLossConfig {
                hold_features: true,
                ..EndPointLossConfig::default()
            },
            4,
        )
        .unwrap();
        let device = Default::default();
        let psi = ParamValues::init(AdaptationLoss::<B>::param_specs(&held), 0)
            .to_param_set::<B>(&device);
        let input = input(Tensor::<B, 3>::zeros([1, 2, 2], &device), &device);
        let e = AdaptationLoss::<B>::loss(&held, &psi, &input)
            .unwrap_err()
            .to_string();
        assert!(e.contains("attention weights"), "{e}");
    }

    #[test]
    fn it_needs_a_policy_with_an_attended_point() {
        let l = unweighted();
        let device = Default::default();
        let psi =
            ParamValues::init(AdaptationLoss::<B>::param_specs(&l), 0).to_param_set::<B>(&device);
        let input = LossInput {
            attended_point: None,
            ..input(Tensor::<B, 3>::zeros([1, 2, 2], &device), &device)
        };
        let e = AdaptationLoss::<B>::loss(&l, &psi, &input)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pose_attention = true"), "{e}");
    }
}
