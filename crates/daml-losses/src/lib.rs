//! Adaptation losses: the objective of DAML's inner step, chosen by name.
//!
//! * `temporal` ([`TemporalLoss`]): `L = L_psi1(f_1:T) + L_psi2(h_1:T)`, each a stack of
//!   1-D temporal convolutions whose output is reduced to its L2 norm (the paper's loss).
//! * `linear` ([`LinearLoss`]): one linear layer per time step on `[f_t, h_t]`, the L2
//!   norm of its output averaged over time (the paper's linear-loss ablation).
//! * `channel-temporal` ([`ChannelTemporalLoss`]): the temporal loss with its feature
//!   head shared across the feature channels (not in the paper; issue 9's placing
//!   experiment).
//! * `end-point` ([`EndPointLoss`]): the policy's attended feature point against where the
//!   video's moving things end (not in the paper; issue 9's placing experiment).
//! * `end-map` ([`EndMapLoss`]): the mass of the policy's template map near where the
//!   video's moving things end (not in the paper; issue 9's placing experiment).
//! * `bc` ([`BehaviourCloningLoss`]): behavioural cloning on an inner demo that has
//!   actions (MIL with robot demos); the option `pose_weight` adds the auxiliary pose
//!   loss on the inner demo's poses.
//!
//! `temporal` and `linear` take the option `template_mass` ([`TemplateMassConfig`], not in
//! the paper): the log of the policy's template map's mass around each feature point, as
//! more inputs.
//!
//! [`builtin_losses`] returns the registry; adding a loss is one new type implementing
//! [`daml_core::AdaptationLoss`] generically plus one `register` line (see the test
//! `a_user_loss_registers_in_one_line`).

mod bc;
mod channel_temporal;
mod conv_stack;
mod end_map;
mod end_point;
mod linear;
mod template_mass;
mod temporal;

use burn_autodiff::Autodiff;
use burn_tensor::backend::Backend;
use daml_core::{AdaptationLoss, Registry};

pub use bc::{BehaviourCloningLoss, BehaviourCloningLossConfig};
pub use channel_temporal::{ChannelTemporalLoss, ChannelTemporalLossConfig};
pub use end_map::{EndMapLoss, EndMapLossConfig};
pub use end_point::{EndPointLoss, EndPointLossConfig};
pub use linear::{LinearLoss, LinearLossConfig};
pub use template_mass::TemplateMassConfig;
pub use temporal::{TemporalLayerConfig, TemporalLoss, TemporalLossConfig};

/// Errors of the loss crate.
#[derive(Debug, thiserror::Error)]
pub enum LossError {
    /// The loss options are invalid.
    #[error("invalid options for adaptation loss '{loss}': {reason}")]
    Options {
        /// The loss name.
        loss: String,
        /// What is wrong.
        reason: String,
    },
    /// The registry failed (unknown or duplicate name).
    #[error(transparent)]
    Core(#[from] daml_core::CoreError),
}

/// A loss usable at every autodiff level the meta-learner needs: `B` (plain inference),
/// `Autodiff<B>` (adaptation, validation) and `Autodiff<Autodiff<B>>` (meta-training with
/// exact second-order gradients). Implemented automatically for any loss written
/// generically over the backend.
pub trait NestedLoss<B: Backend>:
    AdaptationLoss<B>
    + AdaptationLoss<Autodiff<B>>
    + AdaptationLoss<Autodiff<Autodiff<B>>>
    + Send
    + Sync
{
}

impl<B: Backend, T> NestedLoss<B> for T where
    T: AdaptationLoss<B>
        + AdaptationLoss<Autodiff<B>>
        + AdaptationLoss<Autodiff<Autodiff<B>>>
        + Send
        + Sync
{
}

/// What a loss constructor is told about the policy it will adapt.
#[derive(Debug, Clone, Copy)]
pub struct LossSpec<'a> {
    /// Dimension of the feature points `f`.
    pub feature_dim: usize,
    /// Dimension of the last hidden layer `h`.
    pub hidden_dim: usize,
    /// The loss's own options (a JSON/TOML table; `null` for defaults).
    pub options: &'a serde_json::Value,
}

impl LossSpec<'_> {
    /// Parses the options into a loss config (`null` gives the default).
    pub fn parse<T: serde::de::DeserializeOwned + Default>(
        &self,
        loss: &str,
    ) -> Result<T, LossError> {
        if self.options.is_null() {
            return Ok(T::default());
        }
        serde_json::from_value(self.options.clone()).map_err(|e| LossError::Options {
            loss: loss.into(),
            reason: e.to_string(),
        })
    }
}

/// A loss constructor, as stored in the registry.
pub type LossConstructor<B> = fn(&LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError>;

/// The built-in adaptation losses.
pub fn builtin_losses<B: Backend>() -> Registry<LossConstructor<B>> {
    let mut r: Registry<LossConstructor<B>> = Registry::new("adaptation loss");
    r.register(
        "temporal",
        "learned temporal-convolution loss on f and h (DAML)",
        temporal::build::<B>,
    )
    .and_then(|r| {
        r.register(
            "linear",
            "learned per-timestep linear loss on [f, h]",
            linear::build::<B>,
        )
    })
    .and_then(|r| {
        r.register(
            "channel-temporal",
            "temporal loss whose feature head is shared across channels (not in the paper)",
            channel_temporal::build::<B>,
        )
    })
    .and_then(|r| {
        r.register(
            "end-point",
            "the policy's attended point against where the video's moving things end (not in the paper)",
            end_point::build::<B>,
        )
    })
    .and_then(|r| {
        r.register(
            "end-map",
            "the mass of the policy's template map near where the video's moving things end (not in the paper)",
            end_map::build::<B>,
        )
    })
    .and_then(|r| {
        r.register(
            "bc",
            "behavioural cloning on an inner demo with actions (MIL)",
            bc::build::<B>,
        )
    })
    .expect("built-in loss names are distinct");
    r
}

/// L2 norm of each task's values: `x [N, T, D] -> [N]`, `sqrt(sum x^2 + 1e-8)`.
pub fn l2_norm_per_task<B: Backend>(x: burn_tensor::Tensor<B, 3>) -> burn_tensor::Tensor<B, 1> {
    let [n, ..] = x.dims();
    x.powi_scalar(2)
        .sum_dim(2)
        .sum_dim(1)
        .reshape([n])
        .add_scalar(1e-8)
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_ndarray::NdArray;
    use burn_tensor::Tensor;
    use daml_core::{Init, LossInput, ParamSet, ParamSpec, ParamValues};

    type B = NdArray<f32>;

    /// A user-written loss: a learned weighting of the mean square of `h`.
    struct WeightedSquare {
        specs: Vec<ParamSpec>,
    }

    impl<BB: Backend> AdaptationLoss<BB> for WeightedSquare {
        fn name(&self) -> &str {
            "weighted-square"
        }
        fn param_specs(&self) -> &[ParamSpec] {
            &self.specs
        }
        fn loss(
            &self,
            psi: &ParamSet<BB>,
            input: &LossInput<BB>,
        ) -> daml_core::Result<Tensor<BB, 1>> {
            let [n, t, h] = input.hidden.dims();
            let w: Tensor<BB, 3> = psi.get::<2>(0).reshape([1, 1, h]);
            Ok((input.hidden.clone().powi_scalar(2) * w)
                .sum_dim(2)
                .sum_dim(1)
                .reshape([n])
                .div_scalar(t as f32))
        }
    }

    fn weighted_square<BB: Backend>(
        spec: &LossSpec<'_>,
    ) -> Result<Box<dyn NestedLoss<BB>>, LossError> {
        Ok(Box::new(WeightedSquare {
            specs: vec![ParamSpec::new(
                "weight",
                &[spec.hidden_dim],
                false,
                Init::Ones,
            )],
        }))
    }

    #[test]
    fn a_user_loss_registers_in_one_line() {
        let mut registry = builtin_losses::<B>();
        registry
            .register("weighted-square", "a user loss", weighted_square::<B>)
            .unwrap();
        assert_eq!(
            registry.names(),
            [
                "temporal",
                "linear",
                "channel-temporal",
                "end-point",
                "end-map",
                "bc",
                "weighted-square"
            ]
        );
        let loss = (registry.get("weighted-square").unwrap())(&LossSpec {
            feature_dim: 4,
            hidden_dim: 3,
            options: &serde_json::Value::Null,
        })
        .unwrap();
        let psi = ParamValues::init(AdaptationLoss::<B>::param_specs(&*loss), 0)
            .to_param_set::<B>(&Default::default());
        let input = LossInput {
            features: Tensor::zeros([2, 5, 4], &Default::default()),
            hidden: Tensor::ones([2, 5, 3], &Default::default()),
            behaviour_cloning: None,
            pose_error: None,
            attended_point: None,
            attention: None,
            attended_map: None,
        };
        let l = AdaptationLoss::<B>::loss(&*loss, &psi, &input)
            .unwrap()
            .into_data()
            .to_vec::<f32>()
            .unwrap();
        assert_eq!(l, vec![3.0, 3.0]);
    }

    /// With `template_mass`, the temporal and linear losses change with the template map
    /// (they read it), and without a map they are errors naming the loss.
    #[test]
    fn template_mass_makes_temporal_and_linear_read_the_map() {
        let device = Default::default();
        let positions = Tensor::<B, 2>::from_data(
            burn_tensor::TensorData::new(vec![-0.5f32, 0.0, 0.5, 0.0], [2, 2]),
            &device,
        );
        // Two channels, two frames: points at (-0.5, 0) and (0.5, 0).
        let features = Tensor::<B, 3>::from_data(
            burn_tensor::TensorData::new(
                vec![-0.5f32, 0.5, 0.0, 0.0, -0.5, 0.5, 0.0, 0.0],
                [1, 2, 4],
            ),
            &device,
        );
        let input = |left: f32| LossInput {
            features: features.clone(),
            hidden: Tensor::ones([1, 2, 3], &device),
            behaviour_cloning: None,
            pose_error: None,
            attended_point: None,
            attention: None,
            attended_map: Some(daml_core::PixelDistribution {
                log_probs: Tensor::from_data(
                    burn_tensor::TensorData::new(
                        vec![left.ln(), (1.0 - left).ln(), left.ln(), (1.0 - left).ln()],
                        [1, 2, 2],
                    ),
                    &device,
                ),
                positions: positions.clone(),
            }),
        };
        let registry = builtin_losses::<B>();
        let options = serde_json::json!({ "template_mass": { "radius": 0.1 } });
        for name in ["temporal", "linear"] {
            let loss = (registry.get(name).unwrap())(&LossSpec {
                feature_dim: 4,
                hidden_dim: 3,
                options: &options,
            })
            .unwrap();
            let psi = ParamValues::init(AdaptationLoss::<B>::param_specs(&*loss), 0)
                .to_param_set::<B>(&device);
            let value = |left: f32| {
                AdaptationLoss::<B>::loss(&*loss, &psi, &input(left))
                    .unwrap()
                    .into_scalar()
            };
            assert!(
                (value(0.9) - value(0.1)).abs() > 1e-3,
                "{name} ignores the map"
            );
            let mut no_map = input(0.5);
            no_map.attended_map = None;
            let err = AdaptationLoss::<B>::loss(&*loss, &psi, &no_map).unwrap_err();
            assert!(err.to_string().contains(name), "{err}");
        }
    }

    #[test]
    fn builtin_losses_return_one_value_per_task() {
        let registry = builtin_losses::<B>();
        let device = Default::default();
        let input = LossInput {
            features: Tensor::ones([3, 12, 4], &device),
            hidden: Tensor::ones([3, 12, 5], &device).mul_scalar(0.5),
            behaviour_cloning: Some(Tensor::ones([3], &device)),
            pose_error: None,
            attended_point: Some(Tensor::ones([3, 12, 2], &device).mul_scalar(0.3)),
            attention: Some(Tensor::ones([3, 2], &device).mul_scalar(0.5)),
            // A uniform map over four pixels at the image's corners.
            attended_map: Some(daml_core::PixelDistribution {
                log_probs: Tensor::ones([3, 12, 4], &device).mul_scalar(-(4f32.ln())),
                positions: Tensor::from_data(
                    burn_tensor::TensorData::new(
                        vec![-1f32, -1.0, 1.0, -1.0, -1.0, 1.0, 1.0, 1.0],
                        [4, 2],
                    ),
                    &device,
                ),
            }),
        };
        for name in registry.names() {
            let loss = (registry.get(name).unwrap())(&LossSpec {
                feature_dim: 4,
                hidden_dim: 5,
                options: &serde_json::Value::Null,
            })
            .unwrap();
            let psi = ParamValues::init(AdaptationLoss::<B>::param_specs(&*loss), 0)
                .to_param_set::<B>(&device);
            let l = AdaptationLoss::<B>::loss(&*loss, &psi, &input).unwrap();
            assert_eq!(l.dims(), [3], "{name}");
            let v = l.into_data().to_vec::<f32>().unwrap();
            assert!(v.iter().all(|x| x.is_finite() && *x > 0.0), "{name}: {v:?}");
        }
    }
}
