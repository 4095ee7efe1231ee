//! Tiny implementations of the plugin traits, for tests of code that consumes them.
//!
//! * [`DummyPolicy`]: features = mean intensity of each channel of each frame, one
//!   hidden layer, a linear regression head. Parameters: `hidden.weight`, `hidden.bias`,
//!   `action.weight`, `action.bias` (all adapted).
//! * [`DummyLoss`]: mean squared hidden activation, optionally scaled by a learned scalar.
//! * [`DummyEmbodiment`]: a planar 2-link arm in the XY plane (analytic FK and Jacobian).
//! * [`dummy_meta_batch`]: a seeded meta-batch of random demos.

use std::sync::Arc;

use burn_tensor::{activation::relu, backend::Backend, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{
    ActionDistribution, AdaptationLoss, DemoMeta, Embodiment, Frames, HumanDemo, Init, JointLimit,
    LossInput, MetaBatch, Observations, ParamSet, ParamSpec, Policy, PolicyOutput, Pose, Result,
    RobotDemo, Sequence, Targets, TaskDemos, TaskInfo,
};

/// A minimal policy for tests.
#[derive(Debug, Clone)]
pub struct DummyPolicy {
    specs: Arc<[ParamSpec]>,
    channels: usize,
    state_dim: usize,
    action_dim: usize,
}

impl DummyPolicy {
    /// A policy for `channels`-channel frames, `state_dim` state and `action_dim` actions,
    /// with `hidden` hidden units.
    pub fn new(channels: usize, state_dim: usize, hidden: usize, action_dim: usize) -> Self {
        let input = channels + state_dim;
        let specs = vec![
            ParamSpec::new(
                "hidden.weight",
                &[input, hidden],
                true,
                Init::Normal { std: 0.5 },
            ),
            ParamSpec::new("hidden.bias", &[1, hidden], true, Init::Zeros),
            ParamSpec::new(
                "action.weight",
                &[hidden, action_dim],
                true,
                Init::Normal { std: 0.5 },
            ),
            ParamSpec::new("action.bias", &[1, action_dim], true, Init::Zeros),
        ];
        DummyPolicy {
            specs: specs.into(),
            channels,
            state_dim,
            action_dim,
        }
    }

    /// The specs as a shared list.
    pub fn specs(&self) -> Arc<[ParamSpec]> {
        self.specs.clone()
    }
}

impl<B: Backend> Policy<B> for DummyPolicy {
    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn forward(&self, params: &ParamSet<B>, obs: &Observations<B>) -> PolicyOutput<B> {
        let [n, t, c, h, w] = obs.rgb.dims();
        debug_assert_eq!(c, self.channels);
        let features: Tensor<B, 3> = obs
            .rgb
            .clone()
            .reshape([n, t, c, h * w])
            .mean_dim(3)
            .reshape([n, t, c]);
        let x = crate::concat::cat(vec![features.clone(), obs.state.clone()], 2);
        debug_assert_eq!(x.dims()[2], self.channels + self.state_dim);
        let hidden = relu(x.matmul(params.get(0)) + params.get(1));
        let mean = hidden.clone().matmul(params.get(2)) + params.get(3);
        PolicyOutput {
            features,
            hidden,
            action: ActionDistribution::Regression { mean },
            gripper_logit: None,
            poses: Vec::new(),
            attended_point: None,
            attention: None,
            attended_map: None,
        }
    }

    fn behaviour_cloning_loss(
        &self,
        output: &PolicyOutput<B>,
        targets: &Targets<B>,
    ) -> Tensor<B, 1> {
        let ActionDistribution::Regression { mean } = &output.action else {
            unreachable!("dummy policy regresses")
        };
        let [n, t, a] = mean.dims();
        (mean.clone() - targets.actions.clone())
            .powi_scalar(2)
            .sum_dim(2)
            .sum_dim(1)
            .reshape([n])
            .div_scalar((t * a) as f32)
    }

    fn select_actions(
        &self,
        output: &PolicyOutput<B>,
        _samples: usize,
        _seed: u64,
    ) -> Result<Vec<f32>> {
        let ActionDistribution::Regression { mean } = &output.action else {
            unreachable!("dummy policy regresses")
        };
        debug_assert_eq!(mean.dims()[2], self.action_dim);
        Ok(mean
            .clone()
            .into_data()
            .convert::<f32>()
            .to_vec()
            .expect("f32 data"))
    }
}

/// A fixed-form loss with one learned scale: `exp(log_scale) * mean(h^2)` per task.
#[derive(Debug, Clone)]
pub struct DummyLoss {
    specs: Vec<ParamSpec>,
}

impl Default for DummyLoss {
    fn default() -> Self {
        DummyLoss {
            specs: vec![ParamSpec::new("log_scale", &[1], false, Init::Zeros)],
        }
    }
}

impl<B: Backend> AdaptationLoss<B> for DummyLoss {
    fn name(&self) -> &str {
        "dummy"
    }

    fn param_specs(&self) -> &[ParamSpec] {
        &self.specs
    }

    fn loss(&self, psi: &ParamSet<B>, input: &LossInput<B>) -> Result<Tensor<B, 1>> {
        let [n, t, h] = input.hidden.dims();
        let scale: Tensor<B, 2> = psi.get::<2>(0).exp();
        let per_task: Tensor<B, 1> = input
            .hidden
            .clone()
            .powi_scalar(2)
            .sum_dim(2)
            .sum_dim(1)
            .reshape([n])
            .div_scalar((t * h) as f32);
        Ok(per_task * scale.reshape([1]))
    }
}

/// A planar two-link arm rotating about Z, link lengths `l1`, `l2`, tool on the tip.
#[derive(Debug, Clone)]
pub struct DummyEmbodiment {
    names: Vec<String>,
    limits: Vec<JointLimit>,
    /// Link lengths in metres.
    pub lengths: [f64; 2],
}

impl Default for DummyEmbodiment {
    fn default() -> Self {
        DummyEmbodiment {
            names: vec!["shoulder".into(), "elbow".into()],
            limits: vec![
                JointLimit {
                    lower: -3.0,
                    upper: 3.0,
                    velocity: 2.0
                };
                2
            ],
            lengths: [0.4, 0.3],
        }
    }
}

impl Embodiment for DummyEmbodiment {
    fn name(&self) -> &str {
        "dummy-planar"
    }

    fn joint_names(&self) -> &[String] {
        &self.names
    }

    fn joint_limits(&self) -> &[JointLimit] {
        &self.limits
    }

    fn home_configuration(&self) -> Vec<f64> {
        vec![0.3, 0.6]
    }

    fn forward_kinematics(&self, q: &[f64]) -> Result<Pose> {
        let [l1, l2] = self.lengths;
        let (a, b) = (q[0], q[0] + q[1]);
        Ok(Pose::from_axis_angle(
            [0.0, 0.0, 1.0],
            b,
            [
                l1 * a.cos() + l2 * b.cos(),
                l1 * a.sin() + l2 * b.sin(),
                0.0,
            ],
        ))
    }

    fn jacobian(&self, q: &[f64]) -> Result<Vec<[f64; 6]>> {
        let [l1, l2] = self.lengths;
        let (a, b) = (q[0], q[0] + q[1]);
        Ok(vec![
            [
                -l1 * a.sin() - l2 * b.sin(),
                l1 * a.cos() + l2 * b.cos(),
                0.0,
                0.0,
                0.0,
                1.0,
            ],
            [-l2 * b.sin(), l2 * b.cos(), 0.0, 0.0, 0.0, 1.0],
        ])
    }
}

/// A seeded meta-batch of `tasks` tasks with random frames `[t, 3, size, size]`,
/// states of `state_dim` and actions of `action_dim` (no gripper commands, no contact pose).
pub fn dummy_meta_batch(
    tasks: usize,
    t: usize,
    size: usize,
    state_dim: usize,
    action_dim: usize,
    seed: u64,
) -> MetaBatch {
    dummy_meta_batch_shaped(
        &DummyBatchShape {
            tasks,
            frames: t,
            height: size,
            width: size,
            state_dim,
            action_dim,
            gripper: false,
            contact_pose: false,
        },
        seed,
    )
}

/// The sizes of a [`dummy_meta_batch_shaped`] batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DummyBatchShape {
    /// Tasks in the batch.
    pub tasks: usize,
    /// Frames per demo.
    pub frames: usize,
    /// Image height.
    pub height: usize,
    /// Image width.
    pub width: usize,
    /// Robot state dimension.
    pub state_dim: usize,
    /// Action dimension.
    pub action_dim: usize,
    /// Record a gripper command per robot step.
    pub gripper: bool,
    /// Record a contact pose (9 values) in each robot demo.
    pub contact_pose: bool,
}

/// A seeded meta-batch of the given shape with random frames, states, actions (and gripper
/// commands in {0, 1}); the final pose, and the contact pose when asked for, are zero.
/// Without gripper and contact pose it is [`dummy_meta_batch`]'s batch, bit for bit.
pub fn dummy_meta_batch_shaped(shape: &DummyBatchShape, seed: u64) -> MetaBatch {
    let DummyBatchShape {
        tasks,
        frames: t,
        height,
        width,
        state_dim,
        action_dim,
        gripper,
        contact_pose,
    } = *shape;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let frames = |rng: &mut ChaCha8Rng| Frames {
        t,
        channels: 3,
        height,
        width,
        data: (0..t * 3 * height * width)
            .map(|_| rng.random::<f32>())
            .collect(),
    };
    let tasks = (0..tasks)
        .map(|i| {
            let human = HumanDemo {
                frames: frames(&mut rng),
                depth: None,
                meta: DemoMeta {
                    domain: "human-same-view".into(),
                    ..Default::default()
                },
            };
            let mut robot = RobotDemo {
                frames: frames(&mut rng),
                depth: None,
                states: Sequence {
                    t,
                    dim: state_dim,
                    data: (0..t * state_dim).map(|_| rng.random::<f32>()).collect(),
                },
                actions: Sequence {
                    t,
                    dim: action_dim,
                    data: (0..t * action_dim).map(|_| rng.random::<f32>()).collect(),
                },
                gripper: Vec::new(),
                final_pose: vec![0.0; 9],
                contact_pose: None,
                meta: DemoMeta {
                    domain: "robot".into(),
                    ..Default::default()
                },
            };
            if gripper {
                robot.gripper = (0..t)
                    .map(|_| if rng.random::<bool>() { 1.0 } else { 0.0 })
                    .collect();
            }
            if contact_pose {
                robot.contact_pose = Some(vec![0.0; 9]);
            }
            TaskDemos {
                task: TaskInfo {
                    id: format!("dummy-{i}"),
                    scene: "dummy".into(),
                    objects: vec![],
                },
                human,
                robot,
                inner_actions: None,
            }
        })
        .collect();
    MetaBatch { tasks }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ParamValues;
    use burn_ndarray::NdArray;

    type B = NdArray<f32>;

    #[test]
    fn dummy_policy_and_loss_run() {
        let device = Default::default();
        let policy = DummyPolicy::new(3, 4, 8, 2);
        let batch = dummy_meta_batch(2, 5, 8, 4, 2, 7);
        batch.validate().unwrap();
        let params =
            ParamValues::init(Policy::<B>::param_specs(&policy), 1).to_param_set::<B>(&device);
        let obs = batch.robot_observations::<B>(&device);
        let out = policy.forward(&params, &obs);
        assert_eq!(out.hidden.dims(), [2, 5, 8]);
        let bc = policy.behaviour_cloning_loss(&out, &batch.robot_targets(&device));
        assert_eq!(bc.dims(), [2]);
        let loss = DummyLoss::default();
        let psi = ParamValues::init(AdaptationLoss::<B>::param_specs(&loss), 1)
            .to_param_set::<B>(&device);
        let l = loss
            .loss(
                &psi,
                &LossInput {
                    features: out.features,
                    hidden: out.hidden,
                    behaviour_cloning: None,
                    pose_error: None,
                    attended_point: None,
                    attention: None,
                    attended_map: None,
                },
            )
            .unwrap();
        assert_eq!(l.dims(), [2]);
    }

    #[test]
    fn dummy_embodiment_jacobian_matches_finite_differences() {
        let arm = DummyEmbodiment::default();
        let q = [0.4, -0.7];
        let j = arm.jacobian(&q).unwrap();
        for k in 0..2 {
            let mut qp = q;
            qp[k] += 1e-6;
            let (a, b) = (
                arm.forward_kinematics(&q).unwrap(),
                arm.forward_kinematics(&qp).unwrap(),
            );
            for (i, column) in j[k].iter().take(2).enumerate() {
                assert!(((b.translation[i] - a.translation[i]) / 1e-6 - column).abs() < 1e-5);
            }
        }
        // Resolved-rate control moves the tool in the commanded direction.
        let qdot = arm
            .twist_to_joint_velocities(
                &q,
                &crate::Twist {
                    linear: [0.05, 0.0, 0.0],
                    angular: [0.0; 3],
                },
                0.01,
            )
            .unwrap();
        let q2 = arm.integrate(&q, &qdot, 0.1);
        let (a, b) = (
            arm.forward_kinematics(&q).unwrap(),
            arm.forward_kinematics(&q2).unwrap(),
        );
        assert!(b.translation[0] > a.translation[0]);
    }
}
