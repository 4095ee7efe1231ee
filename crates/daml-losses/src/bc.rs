//! Behavioural cloning as an adaptation loss (MIL with robot demos, Table 3).

use burn_tensor::{backend::Backend, Tensor};
use daml_core::{AdaptationLoss, CoreError, LossInput, ParamSet, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::{LossError, LossSpec, NestedLoss};

/// Options of the `bc` loss.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BehaviourCloningLossConfig {
    /// Weight of the policy's auxiliary pose loss on the inner demo's own poses, added to
    /// the behavioural-cloning loss (default 0: actions only, the MIL of the paper's
    /// Table 3). Not in the paper: with it the inner step is told where the demo's item
    /// ends (placing's final pose) as well as how the arm moved; a curriculum's first
    /// stage can use it (README, "Making one-shot imitation work").
    pub pose_weight: f32,
}

/// Uses the policy's own behavioural-cloning loss on the inner demo, plus its auxiliary
/// pose loss with [`BehaviourCloningLossConfig::pose_weight`]; no parameters.
#[derive(Debug, Clone, Default)]
pub struct BehaviourCloningLoss {
    pose_weight: f32,
}

impl BehaviourCloningLoss {
    /// Builds the loss.
    pub fn new(config: BehaviourCloningLossConfig) -> Result<Self, LossError> {
        if !(config.pose_weight.is_finite() && config.pose_weight >= 0.0) {
            return Err(LossError::Options {
                loss: "bc".into(),
                reason: format!(
                    "pose_weight must be finite and at least 0, not {}",
                    config.pose_weight
                ),
            });
        }
        Ok(BehaviourCloningLoss {
            pose_weight: config.pose_weight,
        })
    }
}

pub(crate) fn build<B: Backend>(spec: &LossSpec<'_>) -> Result<Box<dyn NestedLoss<B>>, LossError> {
    Ok(Box::new(BehaviourCloningLoss::new(spec.parse("bc")?)?))
}

impl<B: Backend> AdaptationLoss<B> for BehaviourCloningLoss {
    fn name(&self) -> &str {
        "bc"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &[]
    }

    fn loss(&self, _psi: &ParamSet<B>, input: &LossInput<B>) -> daml_core::Result<Tensor<B, 1>> {
        let actions = input.behaviour_cloning.clone().ok_or_else(|| {
            CoreError::Unsupported(
                "the 'bc' adaptation loss needs an inner demo with actions (robot demos)".into(),
            )
        })?;
        if self.pose_weight == 0.0 {
            return Ok(actions);
        }
        let poses = input.pose_error.clone().ok_or_else(|| {
            CoreError::Unsupported(
                "the 'bc' adaptation loss with a pose_weight needs the inner demo's pose error \
                 (a policy with auxiliary pose heads and an inner demo with poses)"
                    .into(),
            )
        })?;
        Ok(actions + poses.mul_scalar(self.pose_weight))
    }

    fn needs_actions(&self) -> bool {
        true
    }

    fn needs_poses(&self) -> bool {
        self.pose_weight > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn_ndarray::NdArray;
    use std::sync::Arc;

    type B = NdArray<f32>;

    fn input(pose_error: Option<[f32; 2]>) -> LossInput<B> {
        let device = Default::default();
        LossInput {
            features: Tensor::zeros([2, 3, 4], &device),
            hidden: Tensor::zeros([2, 3, 5], &device),
            behaviour_cloning: Some(Tensor::from_floats([1.0, 2.0], &device)),
            pose_error: pose_error.map(|p| Tensor::from_floats(p, &device)),
            attended_point: None,
            attention: None,
            attended_map: None,
        }
    }

    fn loss(pose_weight: f32) -> Result<BehaviourCloningLoss, LossError> {
        BehaviourCloningLoss::new(BehaviourCloningLossConfig { pose_weight })
    }

    fn values(l: &BehaviourCloningLoss, input: &LossInput<B>) -> Vec<f32> {
        let psi = ParamSet::new(Arc::from(Vec::<ParamSpec>::new()), Vec::new());
        AdaptationLoss::<B>::loss(l, &psi, input)
            .unwrap()
            .into_data()
            .to_vec()
            .unwrap()
    }

    #[test]
    fn the_pose_weight_adds_the_inner_demos_pose_error() {
        let actions_only = loss(0.0).unwrap();
        assert!(!AdaptationLoss::<B>::needs_poses(&actions_only));
        assert_eq!(values(&actions_only, &input(None)), [1.0, 2.0]);
        assert_eq!(values(&actions_only, &input(Some([5.0, 5.0]))), [1.0, 2.0]);
        let with_poses = loss(2.0).unwrap();
        assert!(AdaptationLoss::<B>::needs_poses(&with_poses));
        assert_eq!(values(&with_poses, &input(Some([0.5, 1.0]))), [2.0, 4.0]);
        let psi = ParamSet::new(Arc::from(Vec::<ParamSpec>::new()), Vec::new());
        let e = AdaptationLoss::<B>::loss(&with_poses, &psi, &input(None))
            .unwrap_err()
            .to_string();
        assert!(e.contains("pose error"), "{e}");
    }

    #[test]
    fn a_bad_pose_weight_is_refused() {
        for bad in [-1.0, f32::NAN] {
            let e = loss(bad).unwrap_err().to_string();
            assert!(e.contains("'bc'") && e.contains("pose_weight"), "{e}");
        }
        let spec = |options: &serde_json::Value| -> Result<(), LossError> {
            build::<B>(&LossSpec {
                feature_dim: 4,
                hidden_dim: 5,
                options,
            })
            .map(|_| ())
        };
        spec(&serde_json::json!({ "pose_weight": 1.0 })).unwrap();
        spec(&serde_json::json!({})).unwrap();
        let e = spec(&serde_json::json!({ "pose_wieght": 1.0 }))
            .unwrap_err()
            .to_string();
        assert!(e.contains("pose_wieght"), "{e}");
    }
}
