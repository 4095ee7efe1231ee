//! An adaptation loss that asks the policy's template map to put its mass where the video
//! ends (`end-map`; not in the paper).
//!
//! The `end-point` loss compares the template's *point* (the mean of its spatial softmax)
//! with the video's end point `r`. Its gradient on the template is
//! `2/s^2 mean_t (a - r) . Cov_p(pos, x_c)`: while the template is near zero its softmax
//! `p` is near uniform, so the step raises the channels that are more active on `r`'s side
//! of the image, which in the placing scene are not the looks of the container at `r`
//! (README, issue 9, sixteenth session). This loss scores the *map* instead: the
//! log-probability that the template's softmax puts on a Gaussian window of radius `sigma`
//! around `r`,
//!
//! `L = -w mean_t log sum_j p_t(j) exp(-|pos_j - r|^2 / (2 sigma^2))`,
//!
//! with `r` the `end-point` loss's motion-weighted end point of the video's feature points
//! (held fixed). `L >= 0`, and it is 0 when all the mass is at `r`. Its gradient on the
//! map's logit at pixel `j` is `w (p_t(j) - q_t(j))`, `q` the map restricted to the window
//! and renormalised, so on a template `t` (logits `sum_c t_c x_c`) it is
//! `w mean_t (E_p[x_c] - E_q[x_c])`: one step sets the template towards *the looks at `r`
//! minus the scene's average look*, a matched filter for what stands at the end point. The
//! window's radius starts at `radius` and is meta-learned (as its logarithm), as is the end
//! point's sharpness. It needs a policy whose pose heads read a template's map
//! (daml-nn's `pose_template = true`) and the video's first and last frames among the inner
//! demo's (`human_frames = "spread"` in meta-training; evaluation always adapts on both).

use burn_tensor::{backend::Backend, Tensor};
use daml_core::{AdaptationLoss, CoreError, Init, LossInput, ParamSet, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::{EndPointLoss, EndPointLossConfig, LossError, LossSpec, NestedLoss};

/// Options of the `end-map` loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EndMapLossConfig {
    /// Weight of the negative log-probability (default 1).
    pub weight: f32,
    /// The starting sharpness of the end point's softmax over the channels' motion, as the
    /// `end-point` loss's (default 20; meta-learned).
    pub sharpness: f32,
    /// The starting radius `sigma` of the window around the end point, in the feature
    /// points' coordinates (`[-1, 1]` across the image; default 0.15, about 5 pixels of a
    /// 64-pixel image; meta-learned as its logarithm).
    pub radius: f32,
}

impl Default for EndMapLossConfig {
    fn default() -> Self {
        EndMapLossConfig {
            weight: 1.0,
            sharpness: 20.0,
            radius: 0.15,
        }
    }
}

/// `-w mean_t log sum_j p_t(j) exp(-|pos_j - r|^2 / (2 sigma^2))`: the template map's mass
/// near the video's end point `r` (fixed).
#[derive(Debug, Clone)]
pub struct EndMapLoss {
    specs: Vec<ParamSpec>,
    weight: f32,
    end_point: EndPointLoss,
}

impl EndMapLoss {
    /// Builds the loss for a policy with `feature_dim` feature points (`[x_1..x_C,
    /// y_1..y_C]`), from which it finds the end point.
    pub fn new(config: EndMapLossConfig, feature_dim: usize) -> Result<Self, LossError> {
        let bad = |reason: String| {
            Err(LossError::Options {
                loss: "end-map".into(),
                reason,
            })
        };
        if !(config.weight.is_finite() && config.weight > 0.0) {
            return bad(format!("weight must be positive, got {}", config.weight));
        }
        if !(config.radius.is_finite() && config.radius > 0.0) {
            return bad(format!("radius must be positive, got {}", config.radius));
        }
        let end_point = EndPointLoss::new(
            EndPointLossConfig {
                sharpness: config.sharpness,
                ..EndPointLossConfig::default()
            },
            feature_dim,
        )
        .map_err(|e| match e {
            LossError::Options { reason, .. } => LossError::Options {
                loss: "end-map".into(),
                reason,
            },
            other => other,
        })?;
        // The end point reads its sharpness from psi's first tensor.
        let mut specs = end_point.specs().to_vec();
        specs.push(ParamSpec::new(
            "end_map.log_radius",
            &[1],
            false,
            Init::Constant {
                value: config.radius.ln(),
            },
        ));
        Ok(EndMapLoss {
            specs,
            weight: config.weight,
            end_point,
        })
    }
}

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(EndMapLoss::new(
        spec.parse("end-map")?,
        spec.feature_dim,
    )?))
}

/// `log sum_j exp(z_j)` over the last dimension of `z [N, T, P]`: `[N, T]`.
pub(crate) fn log_sum_exp<B: Backend>(z: Tensor<B, 3>) -> Tensor<B, 2> {
    let [n, t, _] = z.dims();
    // The shift cancels from the value and from every order of its gradient.
    let max = z.clone().detach().max_dim(2);
    let sum = (z - max.clone()).exp().sum_dim(2);
    (max + sum.log()).reshape([n, t])
}

impl<B: Backend> AdaptationLoss<B> for EndMapLoss {
    fn name(&self) -> &str {
        "end-map"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let map = input.attended_map.as_ref().ok_or_else(|| {
            CoreError::Unsupported(
                "adaptation loss 'end-map' needs a policy whose pose heads read a template's \
                 map (pose_template = true)"
                    .into(),
            )
        })?;
        self.end_point.check_features("end-map", &input.features)?;
        let [n, ..] = input.features.dims();
        let spread = self.end_point.spread(&input.features);
        let end = self.end_point.end_point(psi, &input.features, spread);
        let [p, _] = map.positions.dims();
        let offset = map.positions.clone().reshape([1, p, 2]) - end.reshape([n, 1, 2]);
        let distance = offset.powi_scalar(2).sum_dim(2).reshape([n, 1, p]);
        let radius = psi.tensors()[1].clone().exp().reshape([1, 1, 1]);
        let log_window = -distance / (radius.powi_scalar(2).mul_scalar(2.0));
        let log_mass = log_sum_exp(map.log_probs.clone() + log_window);
        Ok(log_mass.mean_dim(1).reshape([n]).mul_scalar(-self.weight))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_autodiff::Autodiff;
    use burn_ndarray::NdArray;
    use burn_tensor::TensorData;
    use daml_core::{ParamValues, PixelDistribution};

    type B = NdArray<f32>;
    type AB = Autodiff<B>;

    /// Two channels over two frames: channel 0 stands at (0.5, 0.5); channel 1 moves
    /// from (-0.5, -0.5) to (0.5, 0.5), so the end point is (0.5, 0.5). Layout
    /// `[x_0, x_1, y_0, y_1]` per frame.
    fn features<BB: Backend>(device: &BB::Device) -> Tensor<BB, 3> {
        let values = vec![0.5f32, -0.5, 0.5, -0.5, /* t = 1 */ 0.5, 0.5, 0.5, 0.5];
        Tensor::from_data(TensorData::new(values, [1, 2, 4]), device)
    }

    /// Three pixels: at the end point, at its mirror image, and at the centre.
    fn positions<BB: Backend>(device: &BB::Device) -> Tensor<BB, 2> {
        let values = vec![0.5f32, 0.5, -0.5, -0.5, 0.0, 0.0];
        Tensor::from_data(TensorData::new(values, [3, 2]), device)
    }

    fn input<BB: Backend>(log_probs: Tensor<BB, 3>, device: &BB::Device) -> LossInput<BB> {
        LossInput {
            features: features(device),
            hidden: Tensor::zeros([1, 2, 3], device),
            behaviour_cloning: None,
            pose_error: None,
            attended_point: None,
            attention: None,
            attended_map: Some(PixelDistribution {
                log_probs,
                positions: positions(device),
            }),
        }
    }

    fn sharp() -> EndMapLoss {
        let config = EndMapLossConfig {
            sharpness: 1000.0,
            radius: 0.1,
            ..EndMapLossConfig::default()
        };
        EndMapLoss::new(config, 4).unwrap()
    }

    fn psi<BB: Backend>(loss: &EndMapLoss, device: &BB::Device) -> ParamSet<BB> {
        ParamValues::init(AdaptationLoss::<BB>::param_specs(loss), 0).to_param_set::<BB>(device)
    }

    /// The same distribution over the three pixels at both frames.
    fn map<BB: Backend>(probs: [f32; 3], device: &BB::Device) -> Tensor<BB, 3> {
        let values: Vec<f32> = [probs, probs].concat().iter().map(|p| p.ln()).collect();
        Tensor::from_data(TensorData::new(values, [1, 2, 3]), device)
    }

    #[test]
    fn the_loss_is_the_log_mass_the_map_puts_near_the_end_point() {
        let l = sharp();
        let device = Default::default();
        let psi = psi::<B>(&l, &device);
        let at = |probs: [f32; 3]| {
            AdaptationLoss::<B>::loss(&l, &psi, &input(map(probs, &device), &device))
                .unwrap()
                .into_scalar()
        };
        // The other pixels lie 14 and 7 radii away: their window is below e^-24.
        assert!(at([1.0 - 2e-6, 1e-6, 1e-6]) < 1e-5);
        assert!((at([0.5, 0.25, 0.25]) - 2f32.ln()).abs() < 1e-4);
        assert!(at([1e-3, 0.5, 0.499]) > 6.0);
    }

    #[test]
    fn its_gradient_on_a_template_is_the_scene_average_look_minus_the_look_at_the_end_point() {
        let l = sharp();
        let device = Default::default();
        let psi = psi::<AB>(&l, &device);
        // Two channels of looks at the three pixels: channel 0 is bright at the end point,
        // channel 1 at the centre, on r's side of the mirror pixel (what the `end-point`
        // loss's gradient raises with a uniform map).
        let looks = Tensor::<AB, 2>::from_data(
            TensorData::new(vec![1f32, 0.0, 0.0, /* c = 1 */ 0.0, 0.0, 1.0], [2, 3]),
            &device,
        );
        let template = Tensor::<AB, 2>::zeros([1, 2], &device).require_grad();
        let logits = template
            .clone()
            .matmul(looks)
            .reshape([1, 1, 3])
            .expand([1, 2, 3]);
        let log_probs = burn_tensor::activation::log_softmax(logits, 2);
        let grads = AdaptationLoss::<AB>::loss(&l, &psi, &input(log_probs, &device))
            .unwrap()
            .sum()
            .backward();
        let g: Vec<f32> = template.grad(&grads).unwrap().into_data().to_vec().unwrap();
        // E_p[x] = (1/3, 1/3); E_q[x] = (1, 0): the window holds only the end-point pixel.
        assert!((g[0] - (1.0 / 3.0 - 1.0)).abs() < 1e-3, "{g:?}");
        assert!((g[1] - 1.0 / 3.0).abs() < 1e-3, "{g:?}");
    }

    #[test]
    fn the_features_get_no_gradient() {
        let l = sharp();
        let device = Default::default();
        let psi = psi::<AB>(&l, &device);
        let features = features::<AB>(&device).require_grad();
        let input = LossInput {
            features: features.clone(),
            ..input(map::<AB>([0.2, 0.3, 0.5], &device), &device)
        };
        let grads = AdaptationLoss::<AB>::loss(&l, &psi, &input)
            .unwrap()
            .sum()
            .backward();
        assert!(features.grad(&grads).is_none());
    }

    #[test]
    fn it_needs_a_policy_with_a_template_map() {
        let l = sharp();
        let device = Default::default();
        let psi = psi::<B>(&l, &device);
        let input = LossInput {
            attended_map: None,
            ..input(map::<B>([0.2, 0.3, 0.5], &device), &device)
        };
        let e = AdaptationLoss::<B>::loss(&l, &psi, &input)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pose_template = true"), "{e}");
    }

    #[test]
    fn bad_options_name_the_loss() {
        let e = EndMapLoss::new(
            EndMapLossConfig {
                radius: 0.0,
                ..EndMapLossConfig::default()
            },
            4,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("'end-map'") && e.contains("radius"), "{e}");
        let e = EndMapLoss::new(
            EndMapLossConfig {
                sharpness: -1.0,
                ..EndMapLossConfig::default()
            },
            4,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("'end-map'") && e.contains("sharpness"), "{e}");
    }
}
