//! Closed-loop control of a policy whose action is a commanded tool pose (the Sawyer
//! experiment), and the appendix's test protocol.
//!
//! The Sawyer robot demos are kinesthetic ([`RobotDemoKind::Kinesthetic`]): their action at
//! step `t` is the tool pose the arm was guided to, recorded as the 9-D gripper points after
//! the step (three points of the tool frame, `Embodiment::gripper_point_offsets`, in world
//! coordinates). [`World::apply`] takes the scene's control, a 6-D world-frame tool twist for
//! placing, so a policy trained on those demos is driven through an [`ActionInterface`]
//! chosen by the data ([`ActionInterface::for_demos`]): teleoperated demos' actions are
//! applied as they are, kinesthetic demos' actions go through a [`PoseFollower`].
//!
//! **Pose to twist** ([`twist_toward`]): the goal pose is fitted to the three predicted
//! points ([`pose_from_gripper_points`]: the frame of the triangle they span, so the rotation
//! comes from all three and a prediction that is not exactly rigid still gives a rotation),
//! and the twist is the one that moves the tool there in one control step, `(p* - p) / dt`
//! and `log(R* R^T) / dt`, each clamped to the configured speeds (`SimConfig`'s
//! `max_linear_speed` and `max_angular_speed`) exactly as [`World::step_twist`] clamps any
//! twist. It is zero at the goal. The current pose comes from the gripper points in the
//! observation's robot state (what a policy sees), not from privileged simulator state.
//!
//! **The protocol** (appendix, "Sawyer Robot Experiments": "the first image frame is used to
//! predict the final end-effector pose of the robot. After the robot reaches the predicted
//! gripper pose, the robot is controlled using the prediction actions ... At this point the
//! gripper is opened and the robot drops the held item"), in three stages:
//!
//! 1. **Reach**: on the first step the policy's first auxiliary pose (the `final` pose head:
//!    placing demos carry no contact pose, so a placing policy's only auxiliary pose is the
//!    final one) is taken as the goal, from the first frame only, and the arm is driven to
//!    it with the gripper closed on the item, until it is within
//!    [`PoseProtocol::reach_tolerance`] (default 1 cm) and
//!    [`PoseProtocol::reach_angle_tolerance`] (default 0.1 rad) of it or
//!    [`PoseProtocol::reach_steps`] (default 20 steps, 2 s: the 0.3 m/s speed limit covers
//!    60 cm, more than any container is from the start pose) have been spent. A policy
//!    without a pose head starts at stage 2.
//! 2. **Follow**: every step the policy's action (the commanded pose of the next step) is
//!    turned into a twist, gripper still closed, until the policy's gripper head commands
//!    *open* (the kinesthetic demos record the demonstrator's gripper commands) or
//!    [`PoseProtocol::follow_steps`] (default 15 steps, 1.5 s: the placing expert's descent
//!    from the final pose's height to the drop height and its wait take about 10) have been
//!    spent.
//! 3. **Release**: the gripper opens and the arm holds still (zero twist) for the rest of the
//!    episode, so the item drops where the arm is. The paper does not say what the arm does
//!    after the release; holding still keeps a late motion from being scored.
//!
//! The whole protocol fits the placing episode (40 steps): at most 20 + 15 steps before the
//! release, 5 or more for the item to fall (0.2 s from 0.2 m).

use daml_core::{Action, Embodiment, Pose, Twist};
use serde::{Deserialize, Serialize};

use crate::math::{norm, scale, sub};
use crate::record::{Controller, RobotDemoKind};
use crate::world::{Observation, World};
use crate::{Result, SimError};

/// Settings of the pose-action protocol (see the module docs); every field has a default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseProtocol {
    /// Distance (m) of the tool from the predicted final pose at which it counts as reached
    /// (default 0.01).
    pub reach_tolerance: f64,
    /// Rotation (rad) from the predicted final pose at which it counts as reached (default
    /// 0.1).
    pub reach_angle_tolerance: f64,
    /// Most control steps spent reaching the predicted final pose (default 20).
    pub reach_steps: usize,
    /// Most control steps spent following the predicted pose actions before the gripper
    /// opens (default 15); the policy's gripper head may open it earlier.
    pub follow_steps: usize,
}

impl Default for PoseProtocol {
    fn default() -> Self {
        PoseProtocol {
            reach_tolerance: 0.01,
            reach_angle_tolerance: 0.1,
            reach_steps: 20,
            follow_steps: 15,
        }
    }
}

impl PoseProtocol {
    /// Whether this is [`PoseProtocol::default`].
    pub fn is_default(&self) -> bool {
        *self == PoseProtocol::default()
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.reach_tolerance > 0.0 && self.reach_angle_tolerance > 0.0) {
            return Err(SimError::InvalidConfig(format!(
                "pose protocol tolerances must be positive, got {} m and {} rad",
                self.reach_tolerance, self.reach_angle_tolerance
            )));
        }
        Ok(())
    }
}

/// How a policy's action drives the world, chosen by how its robot demos were recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActionInterface {
    /// The action is the scene's own control (a twist or joint velocities; teleoperated
    /// demos): applied as it is.
    Native,
    /// The action is a commanded tool pose as 9-D gripper points (kinesthetic demos): driven
    /// by a [`PoseFollower`] under the protocol.
    GripperPointPoses(PoseProtocol),
    /// The scene's own control (teleoperated demos) after the protocol's reach stage: the
    /// arm first goes to the final pose the policy predicted on the first frame, then the
    /// policy's actions are applied as they are ([`PoseFollower::then_native`]). Not in the
    /// paper for the PR2; a test of how much of a policy's failure is control on the way to
    /// the place it has identified.
    ReachThenNative(PoseProtocol),
}

impl ActionInterface {
    /// The interface for a policy trained on robot demos of `kind`.
    pub fn for_demos(kind: RobotDemoKind, protocol: PoseProtocol) -> Self {
        match kind {
            RobotDemoKind::Teleoperated => ActionInterface::Native,
            RobotDemoKind::Kinesthetic => ActionInterface::GripperPointPoses(protocol),
        }
    }

    /// `policy` as a controller of `world`'s new episode (a fresh protocol state, so one
    /// episode cannot leak into the next).
    pub fn drive<'a>(&self, policy: &'a mut dyn Controller, world: &World) -> Driver<'a> {
        Driver {
            policy,
            follower: match self {
                ActionInterface::Native => None,
                ActionInterface::GripperPointPoses(p) => Some(PoseFollower::new(world, *p)),
                ActionInterface::ReachThenNative(p) => {
                    Some(PoseFollower::new(world, *p).then_native())
                }
            },
        }
    }
}

/// A policy driving a world through an [`ActionInterface`] ([`ActionInterface::drive`]).
pub struct Driver<'a> {
    policy: &'a mut dyn Controller,
    follower: Option<PoseFollower>,
}

impl Controller for Driver<'_> {
    fn act(&mut self, obs: &Observation) -> Result<Action> {
        let action = self.policy.act(obs)?;
        match &mut self.follower {
            None => Ok(action),
            Some(f) => f.act(obs, &action),
        }
    }
}

/// Where an episode of the protocol is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseStage {
    /// Going to the predicted final pose.
    Reach,
    /// Following the predicted pose actions.
    Follow,
    /// The gripper is open; the arm holds still.
    Release,
}

/// Turns the pose actions of a policy into twists under the [`PoseProtocol`] (module docs).
#[derive(Debug, Clone)]
pub struct PoseFollower {
    protocol: PoseProtocol,
    offsets: [[f64; 3]; 3],
    /// Where the gripper points start in the robot state.
    points_at: usize,
    gripper: bool,
    dt: f64,
    max_linear: f64,
    max_angular: f64,
    stage: PoseStage,
    goal: Option<Pose>,
    steps_in_stage: usize,
    /// After the reach stage, pass the policy's actions through unchanged.
    native_after_reach: bool,
}

impl PoseFollower {
    /// A follower for a new episode of `world`: its arm's gripper points, its state layout,
    /// control rate and speed limits.
    pub fn new(world: &World, protocol: PoseProtocol) -> Self {
        let config = world.config();
        PoseFollower {
            protocol,
            offsets: world.arm().gripper_point_offsets(),
            points_at: 2 * world.scene().scene().state_layout().joints,
            gripper: world.scene().scene().has_gripper_action(),
            dt: config.control_dt(),
            max_linear: config.max_linear_speed,
            max_angular: config.max_angular_speed,
            stage: PoseStage::Reach,
            goal: None,
            steps_in_stage: 0,
            native_after_reach: false,
        }
    }

    /// The same follower for a policy whose actions are the scene's own control: after the
    /// reach stage its actions are applied as they are ([`ActionInterface::ReachThenNative`]).
    pub fn then_native(self) -> Self {
        PoseFollower {
            native_after_reach: true,
            ..self
        }
    }

    /// The stage the next step is in.
    pub fn stage(&self) -> PoseStage {
        self.stage
    }

    /// The twist action for this observation, from the policy's `action`.
    pub fn act(&mut self, obs: &Observation, action: &Action) -> Result<Action> {
        if self.native_after_reach && self.stage != PoseStage::Reach {
            return Ok(action.clone());
        }
        let points = obs
            .state
            .get(self.points_at..self.points_at + 9)
            .ok_or_else(|| {
                SimError::Unsupported(format!(
                    "a robot state of {} values has no gripper points at {}",
                    obs.state.len(),
                    self.points_at
                ))
            })?;
        let current = pose_from_gripper_points(points, &self.offsets)?;
        if self.stage == PoseStage::Reach {
            if self.goal.is_none() {
                self.goal = action
                    .poses
                    .first()
                    .map(|p| pose_from_gripper_points(p, &self.offsets))
                    .transpose()?;
            }
            match self.goal {
                Some(goal)
                    if self.steps_in_stage < self.protocol.reach_steps
                        && !self.reached(&current, &goal) =>
                {
                    self.steps_in_stage += 1;
                    return Ok(self.step_toward(&current, &goal));
                }
                _ => self.next_stage(PoseStage::Follow),
            }
        }
        // The step on which the reach ended: the policy's action already.
        if self.native_after_reach {
            return Ok(action.clone());
        }
        if self.stage == PoseStage::Follow {
            let opens = action.gripper_close == Some(false);
            if !opens && self.steps_in_stage < self.protocol.follow_steps {
                self.steps_in_stage += 1;
                let goal = pose_from_gripper_points(&action.command, &self.offsets)?;
                return Ok(self.step_toward(&current, &goal));
            }
            self.next_stage(PoseStage::Release);
        }
        Ok(Action {
            command: vec![0.0; 6],
            gripper_close: self.gripper.then_some(false),
            poses: Vec::new(),
        })
    }

    fn next_stage(&mut self, stage: PoseStage) {
        self.stage = stage;
        self.steps_in_stage = 0;
    }

    fn reached(&self, current: &Pose, goal: &Pose) -> bool {
        norm(sub(goal.translation, current.translation)) < self.protocol.reach_tolerance
            && norm(current.rotation_error_to(goal)) < self.protocol.reach_angle_tolerance
    }

    /// The action that moves the tool from `current` toward `goal` in one step, the
    /// gripper closed on the item.
    fn step_toward(&self, current: &Pose, goal: &Pose) -> Action {
        self.twist_action(twist_toward(
            current,
            goal,
            self.dt,
            self.max_linear,
            self.max_angular,
        ))
    }

    /// A twist with the gripper closed on the item.
    fn twist_action(&self, t: Twist) -> Action {
        Action {
            command: t.to_array().iter().map(|v| *v as f32).collect(),
            gripper_close: self.gripper.then_some(true),
            poses: Vec::new(),
        }
    }
}

/// The tool pose whose gripper points (`offsets` in the tool frame, as
/// `Embodiment::gripper_point_offsets`) are nearest the 9 values of `points` (three world
/// points): the rotation maps the orthonormal frame of the offsets' triangle (first edge,
/// then the second edge made orthogonal to it) onto that of the points' triangle, and the
/// translation maps the offsets' centroid onto the points'. Exact for rigid points; an error
/// when the points (or offsets) are not 9 finite values spanning a triangle.
pub fn pose_from_gripper_points(points: &[f32], offsets: &[[f64; 3]; 3]) -> Result<Pose> {
    let bad = |reason: String| SimError::InvalidAction {
        scene: "pose action".into(),
        reason,
    };
    if points.len() != 9 || points.iter().any(|v| !v.is_finite()) {
        return Err(bad(format!(
            "a gripper-point pose needs 9 finite values, got {points:?}"
        )));
    }
    let w: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|k| f64::from(points[3 * i + k])));
    let world_frame = triangle_frame(&w)
        .ok_or_else(|| bad(format!("the gripper points {points:?} span no triangle")))?;
    let tool_frame = triangle_frame(offsets)
        .ok_or_else(|| bad("the arm's gripper-point offsets span no triangle".into()))?;
    // R = W T^T, with the frames' axes as columns.
    let mut rotation = [[0.0; 3]; 3];
    for (i, row) in rotation.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| world_frame[k][i] * tool_frame[k][j]).sum();
        }
    }
    let centroid = |p: &[[f64; 3]; 3]| -> [f64; 3] {
        std::array::from_fn(|k| (p[0][k] + p[1][k] + p[2][k]) / 3.0)
    };
    let rotated = Pose {
        translation: [0.0; 3],
        rotation,
    }
    .rotate(centroid(offsets));
    Ok(Pose {
        translation: sub(centroid(&w), rotated),
        rotation,
    })
}

/// The orthonormal axes `[e1, e2, e3]` of a triangle `p0 p1 p2`: `e1` along `p1 - p0`, `e2`
/// along the part of `p2 - p0` orthogonal to it, `e3 = e1 x e2`; `None` for a degenerate one.
fn triangle_frame(p: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let a = sub(p[1], p[0]);
    let b = sub(p[2], p[0]);
    let na = norm(a);
    if na < 1e-9 {
        return None;
    }
    let e1 = scale(a, 1.0 / na);
    let along = e1[0] * b[0] + e1[1] * b[1] + e1[2] * b[2];
    let c = sub(b, scale(e1, along));
    let nc = norm(c);
    if nc < 1e-6 * na.max(norm(b)) {
        return None;
    }
    let e2 = scale(c, 1.0 / nc);
    let e3 = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    Some([e1, e2, e3])
}

/// The world-frame tool twist that moves the tool from `current` to `goal` in one control
/// step of `dt` seconds, `(p* - p) / dt` and the rotation error over `dt`, each clamped to
/// its speed limit (m/s, rad/s). Zero at the goal.
pub fn twist_toward(
    current: &Pose,
    goal: &Pose,
    dt: f64,
    max_linear: f64,
    max_angular: f64,
) -> Twist {
    let clamped = |v: [f64; 3], max: f64| {
        let n = norm(v);
        if n > max {
            scale(v, max / n)
        } else {
            v
        }
    };
    Twist {
        linear: clamped(
            scale(sub(goal.translation, current.translation), 1.0 / dt),
            max_linear,
        ),
        angular: clamped(
            scale(current.rotation_error_to(goal), 1.0 / dt),
            max_angular,
        ),
    }
}
