//! The template map's mass around each feature point: an optional extra input of the
//! `temporal` and `linear` losses (`template_mass`; not in the paper).
//!
//! In a policy whose pose heads read a template's map (daml-nn's `pose_template = true`)
//! and whose inner step adapts only that template, the template reaches the feature points
//! `f` not at all and the last hidden layer `h` only through the map's mean point. So any
//! loss of `f` and `h` steps the template by a weighted covariance of pixel position and
//! look (the `end-point` loss's kind of step), which cannot single out the middle one of
//! three containers standing level across the image (README, issue 9). With this option the
//! loss also reads, for every channel `c` and frame `t`,
//!
//! `m_ct = log sum_j p_t(j) exp(-|pos_j - f_ct|^2 / (2 sigma^2))`,
//!
//! the log of the template map's mass in a Gaussian window of radius `sigma` around the
//! channel's feature point `f_ct` (`m <= 0`). Its gradient on the template is
//! `E_q[x] - E_p[x]`: the looks in the window minus the map's average look (`q` the map
//! restricted to the window and renormalised), the `end-map` loss's kind of step, here at
//! each channel's point and weighted as the learned loss chooses. The loss's layers are
//! unchanged; only their input grows by one value per channel.

use burn_tensor::{backend::Backend, Tensor};
use daml_core::{CoreError, LossInput, PixelDistribution};
use serde::{Deserialize, Serialize};

use crate::LossError;

/// Options of the `template_mass` input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TemplateMassConfig {
    /// The window's radius `sigma`, in the feature points' coordinates (`[-1, 1]` across
    /// the image; default 0.15, the `end-map` loss's starting radius, about 5 pixels of a
    /// 64-pixel image).
    pub radius: f32,
}

impl Default for TemplateMassConfig {
    fn default() -> Self {
        TemplateMassConfig { radius: 0.15 }
    }
}

impl TemplateMassConfig {
    /// Checks the options of loss `loss` for feature points of dimension `feature_dim`;
    /// returns the number of inputs the option adds (one per channel).
    pub(crate) fn inputs(&self, loss: &str, feature_dim: usize) -> Result<usize, LossError> {
        let bad = |reason: String| {
            Err(LossError::Options {
                loss: loss.into(),
                reason,
            })
        };
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return bad(format!(
                "template_mass.radius must be positive, got {}",
                self.radius
            ));
        }
        if feature_dim == 0 || !feature_dim.is_multiple_of(2) {
            return bad(format!(
                "template_mass needs feature points (x, y) per channel, got {feature_dim} values"
            ));
        }
        Ok(feature_dim / 2)
    }

    /// `m [N, T, C]` of the input's feature points `[N, T, 2C]` (laid out `[x_1..x_C,
    /// y_1..y_C]`) under its template map; an error names `loss` where the policy has no
    /// template map.
    pub(crate) fn of<B: Backend>(
        &self,
        loss: &str,
        input: &LossInput<B>,
    ) -> daml_core::Result<Tensor<B, 3>> {
        let map = input.attended_map.as_ref().ok_or_else(|| {
            CoreError::Unsupported(format!(
                "adaptation loss '{loss}' with template_mass needs a policy whose pose heads \
                 read a template's map (pose_template = true)"
            ))
        })?;
        Ok(mass_at_points(input.features.clone(), map, self.radius))
    }
}

/// `log sum_j p_t(j) exp(-|pos_j - f_ct|^2 / (2 sigma^2))` for feature points `[N, T, 2C]`
/// and a map over `P` pixels: `[N, T, C]` (tensor ops only, so exact at every autodiff
/// level).
fn mass_at_points<B: Backend>(
    features: Tensor<B, 3>,
    map: &PixelDistribution<B>,
    radius: f32,
) -> Tensor<B, 3> {
    let [n, t, f] = features.dims();
    let c = f / 2;
    let [p, _] = map.positions.dims();
    // [N, T, 2, C] -> [N*T*C, 2]: one row per channel's point.
    let points = features
        .reshape([n, t, 2, c])
        .swap_dims(2, 3)
        .reshape([n * t * c, 2]);
    let positions = map.positions.clone();
    // |pos - f|^2 = |pos|^2 - 2 pos . f + |f|^2, as [N*T, C, P].
    let cross = points.clone().matmul(positions.clone().transpose());
    let distance = positions.powi_scalar(2).sum_dim(1).reshape([1, p])
        + points.powi_scalar(2).sum_dim(1)
        - cross.mul_scalar(2.0);
    let log_window = distance
        .reshape([n * t, c, p])
        .div_scalar(-2.0 * radius * radius);
    let log_probs = map.log_probs.clone().reshape([n * t, 1, p]);
    crate::end_map::log_sum_exp(log_probs + log_window).reshape([n, t, c])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_autodiff::Autodiff;
    use burn_ndarray::NdArray;
    use burn_tensor::TensorData;

    type B = NdArray<f32>;
    type AB = Autodiff<B>;

    /// Three pixels at x = -0.5, 0, 0.5 (y = 0); two channels over one frame, at x = -0.5
    /// and x = 0.5 (layout `[x_0, x_1, y_0, y_1]`).
    fn input<BB: Backend>(log_probs: Tensor<BB, 3>, device: &BB::Device) -> LossInput<BB> {
        LossInput {
            features: Tensor::from_data(
                TensorData::new(vec![-0.5f32, 0.5, 0.0, 0.0], [1, 1, 4]),
                device,
            ),
            hidden: Tensor::zeros([1, 1, 3], device),
            behaviour_cloning: None,
            pose_error: None,
            attended_point: None,
            attention: None,
            attended_map: Some(PixelDistribution {
                log_probs,
                positions: Tensor::from_data(
                    TensorData::new(vec![-0.5f32, 0.0, 0.0, 0.0, 0.5, 0.0], [3, 2]),
                    device,
                ),
            }),
        }
    }

    fn values(t: Tensor<B, 3>) -> Vec<f32> {
        t.into_data().to_vec::<f32>().unwrap()
    }

    #[test]
    fn a_narrow_window_reads_the_map_at_each_channels_point() {
        let device = Default::default();
        let probs = [0.7f32, 0.2, 0.1];
        let log_probs = Tensor::<B, 3>::from_data(
            TensorData::new(probs.iter().map(|p| p.ln()).collect::<Vec<_>>(), [1, 1, 3]),
            &device,
        );
        let mass = TemplateMassConfig { radius: 0.01 }
            .of("temporal", &input(log_probs, &device))
            .unwrap();
        let got = values(mass);
        assert!((got[0] - 0.7f32.ln()).abs() < 1e-4, "{got:?}");
        assert!((got[1] - 0.1f32.ln()).abs() < 1e-4, "{got:?}");
    }

    #[test]
    fn a_wide_window_holds_all_the_mass() {
        let device = Default::default();
        let log_probs = Tensor::<B, 3>::from_data(
            TensorData::new(vec![0.5f32.ln(), 0.3f32.ln(), 0.2f32.ln()], [1, 1, 3]),
            &device,
        );
        let got = values(
            TemplateMassConfig { radius: 100.0 }
                .of("linear", &input(log_probs, &device))
                .unwrap(),
        );
        assert!(got.iter().all(|m| m.abs() < 1e-3), "{got:?}");
    }

    /// The gradient on the map's logits (the template's path) is `p - q`: raising the mass
    /// at a channel's point pulls the logits towards the pixels in its window.
    #[test]
    fn its_gradient_raises_the_logits_inside_the_window() {
        let device = Default::default();
        let logits = Tensor::<AB, 1>::from_data(TensorData::new(vec![0.0f32; 3], [3]), &device)
            .require_grad();
        let log_probs = burn_tensor::activation::log_softmax(logits.clone(), 0).reshape([1, 1, 3]);
        let mass = TemplateMassConfig { radius: 0.01 }
            .of("temporal", &input(log_probs, &device))
            .unwrap();
        // Channel 0's mass only.
        let m0 = mass.slice([0..1, 0..1, 0..1]).sum();
        let grads = m0.backward();
        let g = logits
            .grad(&grads)
            .unwrap()
            .into_data()
            .to_vec::<f32>()
            .unwrap();
        let expected = [1.0 - 1.0 / 3.0, -1.0 / 3.0, -1.0 / 3.0];
        for (a, b) in g.iter().zip(expected) {
            assert!((a - b).abs() < 1e-4, "{g:?}");
        }
    }

    #[test]
    fn bad_options_and_a_policy_without_a_map_are_errors() {
        assert!(TemplateMassConfig { radius: 0.0 }
            .inputs("temporal", 4)
            .is_err());
        assert!(TemplateMassConfig::default().inputs("temporal", 3).is_err());
        assert_eq!(
            TemplateMassConfig::default()
                .inputs("temporal", 32)
                .unwrap(),
            16
        );
        let device = Default::default();
        let mut no_map = input::<B>(Tensor::zeros([1, 1, 3], &device), &device);
        no_map.attended_map = None;
        let err = TemplateMassConfig::default()
            .of("temporal", &no_map)
            .unwrap_err();
        assert!(err.to_string().contains("pose_template"), "{err}");
    }
}
