//! A running episode: the rapier world of one scene, the actor, the camera, and the
//! bookkeeping that decides the outcome.

use daml_core::{Embodiment, Pose, Twist};
use daml_render::{Camera, Lighting};
use daml_robots::UrdfArm;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::actor::{human_hand_down, robot_profile, Actor, ActorKind};
use crate::config::SimConfig;
use crate::domain::{lighting, room, Domain, Room};
use crate::layout::{Layout, SimContainer, SimObject};
use crate::math::{from_rapier, planar_distance, to_rapier};
use crate::objects::{ContainerSpec, ObjectSpec};
use crate::outcome::Outcome;
use crate::scene::{Control, Scene};
use crate::task::{SceneKind, Targets, TaskSpec};
use crate::{Result, SimError};

pub use crate::scenes::{
    GRASP_RADIUS, KNOCKED_AWAY, LEFT_GRIPPER_RADIUS, LEFT_GRIPPER_Y, PUSH_GOAL_DISTANCE,
    SIM_PUSH_CHOSEN_DISPLACEMENT, SIM_PUSH_GOAL, SIM_PUSH_GOAL_SQ, SIM_PUSH_GOAL_STEPS,
};

/// Planar displacement from its start beyond which an object counts as moved by the actor
/// (the first one moved is the one [`World::chosen`] reports in the pushing scenes; a scene
/// may set its own, [`SceneOutcome::chosen_displacement`](crate::SceneOutcome::chosen_displacement):
/// sim-push 3 cm).
pub const CHOSEN_DISPLACEMENT: f64 = 0.01;
/// An object whose centre is this far below the table top has fallen off the table.
pub const FELL_OFF_DEPTH: f64 = 0.05;

/// Who acts.
#[derive(Debug, Clone)]
pub enum ActorSpec {
    /// A robot by name (`pr2`, `sawyer`), optionally with its arm loaded from another URDF.
    Robot {
        /// Robot name, selecting its scene profile.
        name: String,
        /// An arm to use instead of the built-in URDF.
        arm: Option<UrdfArm>,
    },
    /// A robot guided kinesthetically by a human demonstrator.
    Kinesthetic {
        /// Robot name.
        name: String,
        /// The guiding demonstrator.
        demonstrator: crate::demonstrators::Demonstrator,
    },
    /// A human demonstrator in the scene of robot `robot` (whose camera the same-view
    /// domain uses).
    Human {
        /// The demonstrator.
        demonstrator: crate::demonstrators::Demonstrator,
        /// The robot whose scene it is.
        robot: String,
    },
}

/// One observation: what a policy sees.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// RGB `[3, H, W]` in `[0, 1]`.
    pub rgb: Vec<f32>,
    /// Depth `[1, H, W]` in `[0, 1]` where the scene is RGB-D.
    pub depth: Option<Vec<f32>>,
    /// Robot state (see [`SceneKind::state_dim`]); zeros for a human actor.
    pub state: Vec<f32>,
}

/// Pick-and-place: the item and the grip point when the gripper was first commanded closed
/// ([`World::first_close`]). It tells a gripper that closed too high above the item (a
/// large negative `offset[2]`) from one that closed beside it, and one that knocked the
/// item away before closing (`item_moved`) from one that missed where it stood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstClose {
    /// The item's centre minus the grip point (metres, world frame).
    pub offset: [f64; 3],
    /// The control step of the close command.
    pub step: usize,
    /// How far the item had moved on the table from its start ([`World::moved`]).
    pub item_moved: f64,
}

/// The state of an episode.
pub struct World {
    pub(crate) kind: SceneKind,
    pub(crate) scene: &'static dyn Scene,
    pub(crate) task: TaskSpec,
    pub(crate) domain: Domain,
    pub(crate) config: SimConfig,
    pub(crate) phys: PhysicsWorld,
    pub(crate) objects: Vec<SimObject>,
    pub(crate) containers: Vec<SimContainer>,
    pub(crate) actor: Actor,
    pub(crate) room: Room,
    pub(crate) lighting: Lighting,
    pub(crate) camera: Camera,
    pub(crate) steps: usize,
    /// Index of the held object and its pose in the tool frame.
    pub(crate) held: Option<(usize, Pose)>,
    /// Tool position when an object was last released.
    pub(crate) release_point: Option<[f64; 3]>,
    /// What the actor chose first: the object it moved (pushing, sim-push) or the container
    /// the item was released over or landed in (placing, pick-place); see [`World::chosen`].
    pub(crate) chosen: Option<usize>,
    pub(crate) steps_in_goal: usize,
    pub(crate) contact_pose: Option<[f32; 9]>,
    pub(crate) last_gripper_close: bool,
    /// Whether the gripper was ever commanded closed (pick-and-place's failure split).
    pub(crate) ever_closed: bool,
    /// Pick-and-place: the item's centre minus the grip point when they were closest before
    /// the first grasp ([`World::closest_approach`]).
    pub(crate) closest_approach: Option<[f64; 3]>,
    /// Pick-and-place: where the item and the grip point were when the gripper was first
    /// commanded closed ([`World::first_close`]).
    pub(crate) first_close: Option<FirstClose>,
    pub(crate) seed: u64,
    /// The tool orientation the scene starts with (pointing down at the table).
    pub(crate) down: [[f64; 3]; 3],
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("scene", &self.kind)
            .field("task", &self.task)
            .field("domain", &self.domain)
            .field("steps", &self.steps)
            .finish()
    }
}

impl World {
    /// A new episode of `task` in `domain` with `actor`, laid out deterministically from `seed`.
    pub fn new(
        task: &TaskSpec,
        domain: Domain,
        actor: ActorSpec,
        config: &SimConfig,
        seed: u64,
    ) -> Result<World> {
        config.validate()?;
        let kind = task.scene;
        let scene = kind.scene();
        check_actor(scene, domain, &actor)?;
        let mut phys = table(config);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1a70_0000);
        let mut layout = Layout::new(&mut phys);
        scene.lay_out(task, &mut rng, &mut layout)?;
        let Layout {
            objects,
            containers,
            ..
        } = layout;
        let (actor, down, scene_robot) = start_actor(scene, actor, &mut rng, &mut phys)?;
        let camera = camera(scene, &actor.kind, domain, &scene_robot);
        let mut world = World {
            kind,
            scene,
            task: task.clone(),
            domain,
            config: *config,
            phys,
            objects,
            containers,
            actor,
            room: room(domain.background()),
            lighting: lighting(&domain, seed, config.lighting_noise),
            camera,
            steps: 0,
            held: None,
            release_point: None,
            chosen: None,
            steps_in_goal: 0,
            contact_pose: None,
            last_gripper_close: scene.starts_holding(),
            ever_closed: false,
            closest_approach: None,
            first_close: None,
            seed,
            down,
        };
        if scene.starts_holding() {
            world.grasp(0, true)?;
        }
        // Let the objects settle on the table.
        for _ in 0..5 {
            world.phys.step();
        }
        world.track()?;
        Ok(world)
    }

    /// The scene.
    pub fn scene(&self) -> SceneKind {
        self.kind
    }

    /// The task.
    pub fn task(&self) -> &TaskSpec {
        &self.task
    }

    /// The domain.
    pub fn domain(&self) -> Domain {
        self.domain
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The seed the episode was laid out from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Control steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The episode length for this scene and config.
    pub fn episode_steps(&self) -> usize {
        self.config
            .episode_steps
            .unwrap_or(self.scene.episode_steps())
    }

    /// The camera in use.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Whether the actor is a human arm.
    pub fn is_human(&self) -> bool {
        matches!(self.actor.kind, ActorKind::Human(_))
    }

    /// The acting arm.
    pub fn arm(&self) -> &UrdfArm {
        &self.actor.arm
    }

    /// Joint positions of the acting arm.
    pub fn joint_positions(&self) -> &[f64] {
        &self.actor.q
    }

    /// Joint velocities applied in the last step.
    pub fn joint_velocities(&self) -> &[f64] {
        &self.actor.qdot
    }

    /// The tool pose in the world.
    pub fn tool_pose(&self) -> Result<Pose> {
        self.actor.tool_pose()
    }

    /// The 9-D gripper points of the actor in world coordinates.
    pub fn gripper_points(&self) -> Result<[f32; 9]> {
        let pose = self.actor.tool_pose()?;
        let mut out = [0.0f32; 9];
        for (i, p) in self.actor.arm.gripper_point_offsets().iter().enumerate() {
            let w = pose.transform_point(*p);
            out[3 * i..3 * i + 3].copy_from_slice(&[w[0] as f32, w[1] as f32, w[2] as f32]);
        }
        Ok(out)
    }

    /// The gripper points at the first contact with the manipulated object, if it happened.
    pub fn contact_pose(&self) -> Option<[f32; 9]> {
        self.contact_pose
    }

    /// Pick-and-place: the item's centre minus the grip point (metres, world frame) where
    /// they came closest up to the first grasp, measured wherever the grasp rule measures
    /// (a grasp needs them within [`GRASP_RADIUS`] while the fingers close). `None` in
    /// scenes without grasping.
    pub fn closest_approach(&self) -> Option<[f64; 3]> {
        self.closest_approach
    }

    /// Pick-and-place: the item and the grip point when the gripper was first commanded
    /// closed. `None` in scenes without grasping and while the gripper never closed.
    pub fn first_close(&self) -> Option<FirstClose> {
        self.first_close
    }

    /// Pick-and-place: whether the grip point came within [`GRASP_RADIUS`] of the item before
    /// the first grasp ([`World::closest_approach`]); `None` in scenes without grasping.
    pub fn reached_item(&self) -> Option<bool> {
        self.closest_approach
            .map(|offset| crate::math::norm(offset) < GRASP_RADIUS)
    }

    /// What the actor chose first, as an index (0 = the target): in pushing and sim-push the
    /// first object moved more than the scene's
    /// [`SceneOutcome::chosen_displacement`](crate::SceneOutcome::chosen_displacement) from
    /// its start ([`CHOSEN_DISPLACEMENT`], sim-push 3 cm), in placing and
    /// pick-place the container the item was first released over or landed in. `None` while
    /// nothing was chosen.
    pub fn chosen(&self) -> Option<usize> {
        self.chosen
    }

    /// The library id of [`World::chosen`] (an object id, or a container id in placing and
    /// pick-place).
    pub fn chosen_id(&self) -> Option<u32> {
        self.chosen
            .and_then(|i| self.task.object_ids().get(i).copied())
    }

    /// Whether object `i` has fallen off the table.
    pub fn fell_off(&self, i: usize) -> bool {
        self.object_pose(i).translation[2] < -FELL_OFF_DEPTH
    }

    /// Planar distance object `i` has moved from its start.
    pub fn moved(&self, i: usize) -> f64 {
        planar_distance(self.object_pose(i).translation, self.objects[i].start)
    }

    /// Control steps the target spent in the scene's goal region (sim-push; see
    /// [`SceneOutcome::in_goal`](crate::outcome::SceneOutcome::in_goal)).
    pub fn steps_in_goal(&self) -> usize {
        self.steps_in_goal
    }

    /// Gripper opening in `[0, 1]`.
    pub fn gripper_opening(&self) -> f64 {
        self.actor.opening
    }

    /// Whether an object is held.
    pub fn is_holding(&self) -> bool {
        self.held.is_some()
    }

    /// World pose of object `i` (0 = target or item).
    pub fn object_pose(&self, i: usize) -> Pose {
        from_rapier(self.phys.bodies[self.objects[i].body].position())
    }

    /// Start position of object `i`.
    pub fn object_start(&self, i: usize) -> [f64; 3] {
        self.objects[i].start
    }

    /// The library spec of object `i`.
    pub fn object_spec(&self, i: usize) -> &ObjectSpec {
        &self.objects[i].spec
    }

    /// Number of objects.
    pub fn object_count(&self) -> usize {
        self.objects.len()
    }

    /// Centre and spec of container `i` (0 = target).
    pub fn container(&self, i: usize) -> ([f64; 2], &ContainerSpec) {
        (self.containers[i].centre, &self.containers[i].spec)
    }

    /// Number of containers.
    pub fn container_count(&self) -> usize {
        self.containers.len()
    }

    /// The robot state vector (zeros for a human actor); see [`Scene::state_layout`].
    pub fn state(&self) -> Result<Vec<f32>> {
        let layout = self.scene.state_layout();
        let dim = layout.dim();
        if self.is_human() {
            return Ok(vec![0.0; dim]);
        }
        let mut s = Vec::with_capacity(dim);
        if layout.joints > 0 {
            s.extend(self.actor.q.iter().map(|v| *v as f32));
            s.extend(self.actor.qdot.iter().map(|v| *v as f32));
        }
        s.extend_from_slice(&self.gripper_points()?);
        if layout.opening {
            s.push(self.actor.opening as f32);
        }
        if s.len() != dim {
            return Err(SimError::Unsupported(format!(
                "{} has {} joints; {} needs {}",
                self.actor.arm.name(),
                self.actor.q.len(),
                self.scene.name(),
                layout.joints
            )));
        }
        Ok(s)
    }

    /// The current observation.
    pub fn observe(&self) -> Result<Observation> {
        let img = self.render()?;
        Ok(Observation {
            rgb: img.rgb,
            depth: img.depth,
            state: self.state()?,
        })
    }

    /// Applies a policy's action: a 6-D world-frame gripper twist `[v; w]` (pushing, placing,
    /// pick-place) or 7 joint velocities (sim-push), plus the gripper command where the scene
    /// has one, and advances one control step.
    pub fn apply(&mut self, action: &daml_core::Action) -> Result<()> {
        let dim = self.scene.control().dim();
        if action.command.len() != dim {
            return Err(SimError::InvalidAction {
                scene: self.scene.name().into(),
                reason: format!(
                    "command has {} values, expected {dim}",
                    action.command.len()
                ),
            });
        }
        if let Some(v) = action.command.iter().find(|v| !v.is_finite()) {
            return Err(SimError::InvalidAction {
                scene: self.scene.name().into(),
                reason: format!("non-finite command value {v}"),
            });
        }
        let c: Vec<f64> = action.command.iter().map(|v| f64::from(*v)).collect();
        match self.scene.control() {
            Control::JointVelocities => self.step_joint_velocities(&c),
            Control::Twist => {
                let twist = Twist {
                    linear: [c[0], c[1], c[2]],
                    angular: [c[3], c[4], c[5]],
                };
                self.step_twist(&twist, action.gripper_close)
            }
        }
    }

    /// One control step driven by a world-frame tool twist (clamped to the configured speeds).
    pub fn step_twist(&mut self, twist: &Twist, gripper_close: Option<bool>) -> Result<()> {
        let mut t = *twist;
        clamp_norm(&mut t.linear, self.config.max_linear_speed);
        clamp_norm(&mut t.angular, self.config.max_angular_speed);
        let qdot = self.actor.joint_velocities_for(&t, self.config.damping)?;
        self.step_joints(qdot, gripper_close)
    }

    /// One control step driven by joint velocities (clamped to the joint limits).
    pub fn step_joint_velocities(&mut self, qdot: &[f64]) -> Result<()> {
        if qdot.len() != self.actor.q.len() {
            return Err(SimError::InvalidAction {
                scene: self.scene.name().into(),
                reason: format!(
                    "{} joint velocities for {} joints",
                    qdot.len(),
                    self.actor.q.len()
                ),
            });
        }
        let limited: Vec<f64> = qdot
            .iter()
            .zip(self.actor.arm.joint_limits())
            .map(|(v, l)| v.clamp(-l.velocity, l.velocity))
            .collect();
        self.step_joints(limited, None)
    }

    /// Moves a human demonstrator's shoulder toward where the hand is going (leaning).
    pub(crate) fn lean_toward(&mut self, target: [f64; 3]) {
        let step = 0.3 * self.config.control_dt();
        self.actor.lean_toward(target, step);
    }

    fn step_joints(&mut self, qdot: Vec<f64>, gripper_close: Option<bool>) -> Result<()> {
        let dt = self.config.control_dt();
        let q_next = self.actor.arm.integrate(&self.actor.q, &qdot, dt);
        let poses = self
            .actor
            .interpolated_tool_poses(&q_next, self.config.substeps)?;
        if let Some(close) = gripper_close {
            self.set_gripper(close)?;
        }
        let sub_dt = dt / self.config.substeps as f64;
        for pose in &poses {
            self.actor.update_opening(sub_dt, &mut self.phys);
            self.track_approach()?;
            self.grasp_if_between_fingers()?;
            let rp = to_rapier(pose);
            if let Some(b) = self.phys.bodies.get_mut(self.actor.body) {
                b.set_next_kinematic_position(rp);
            }
            if let Some((i, offset)) = self.held {
                let target = pose.compose(&offset);
                if let Some(b) = self.phys.bodies.get_mut(self.objects[i].body) {
                    b.set_next_kinematic_position(to_rapier(&target));
                }
            }
            self.phys.step();
        }
        self.actor.qdot = q_next
            .iter()
            .zip(&self.actor.q)
            .map(|(a, b)| (a - b) / dt)
            .collect();
        self.actor.q = q_next;
        self.actor.update_guide()?;
        self.steps += 1;
        self.track()
    }

    fn set_gripper(&mut self, close: bool) -> Result<()> {
        let was = self.last_gripper_close;
        self.last_gripper_close = close;
        self.actor.opening_target = if close { 0.0 } else { 1.0 };
        if close && !was {
            if !self.ever_closed && self.scene.grasps_between_fingers() {
                self.first_close = Some(FirstClose {
                    offset: self.item_minus_grip()?,
                    step: self.steps,
                    item_moved: self.moved(0),
                });
            }
            self.ever_closed = true;
            self.grasp_if_between_fingers()?;
        }
        if !close && was {
            if let Some((i, _)) = self.held.take() {
                let tool = self.actor.tool_pose()?;
                self.release_point = Some(tool.translation);
                if self.chosen.is_none() {
                    let r = tool.translation;
                    self.chosen = self.container_at([r[0], r[1], 0.0]);
                }
                self.actor.opening_min = 0.0;
                if let Some(b) = self.phys.bodies.get_mut(self.objects[i].body) {
                    b.set_body_type(RigidBodyType::Dynamic, true);
                    b.set_linvel(Vector::ZERO, true);
                    b.set_angvel(Vector::ZERO, true);
                }
            }
        }
        Ok(())
    }

    /// Pick-and-place: grasps the item if it is between the closing fingers, that is while the
    /// gripper is commanded closed, its fingers are still wider apart than the item, and the
    /// item's centre is within [`GRASP_RADIUS`] of the grip point. Checked when the close
    /// command comes and at every physics substep after it, so a gripper that closes while
    /// still descending onto the item catches it, as a real one would (the fingers take about
    /// half a second to close).
    fn grasp_if_between_fingers(&mut self) -> Result<()> {
        if !self.scene.grasps_between_fingers()
            || self.held.is_some()
            || !self.last_gripper_close
            || self.actor.opening <= self.grasp_opening(0)
        {
            return Ok(());
        }
        if crate::math::norm(self.item_minus_grip()?) < GRASP_RADIUS {
            self.grasp(0, false)?;
        }
        Ok(())
    }

    /// Pick-and-place: the item's centre minus the grip point (metres, world frame), what
    /// the grasp rule, the closest approach and the first close measure.
    fn item_minus_grip(&self) -> Result<[f64; 3]> {
        let grip = self.actor.grip_point(&self.actor.tool_pose()?);
        Ok(crate::math::sub(self.object_pose(0).translation, grip))
    }

    /// The finger opening at which the fingers touch object `i` (the human hand: a fixed one).
    fn grasp_opening(&self, i: usize) -> f64 {
        if self.is_human() {
            0.35
        } else {
            (self.objects[i].spec.shape.footprint_radius() / 0.06).clamp(0.1, 0.9)
        }
    }

    /// Attaches object `i` to the tool. With `place`, first puts it between the fingers.
    fn grasp(&mut self, i: usize, place: bool) -> Result<()> {
        let tool = self.actor.tool_pose()?;
        let offset = if place {
            // Upright, centred on the grip point.
            let centre = Pose::from_translation(self.actor.grip_point(&tool));
            tool.inverse().compose(&centre)
        } else {
            tool.inverse().compose(&self.object_pose(i))
        };
        if let Some(b) = self.phys.bodies.get_mut(self.objects[i].body) {
            b.set_body_type(RigidBodyType::KinematicPositionBased, true);
            b.set_position(to_rapier(&tool.compose(&offset)), true);
        }
        // Fingers stop at the object's width.
        self.actor.opening_min = self.grasp_opening(i);
        self.actor.opening = self.actor.opening.max(self.actor.opening_min);
        self.held = Some((i, offset));
        if self.contact_pose.is_none() && !place {
            self.contact_pose = Some(self.gripper_points()?);
        }
        Ok(())
    }

    /// Bookkeeping after every step: what was chosen, the first contact, the goal region.
    fn track(&mut self) -> Result<()> {
        let pushing = self.scene.targets() == Targets::Objects;
        if self.chosen.is_none() {
            if pushing {
                // The object moved furthest, if any moved past the threshold this step.
                let threshold = self.scene.chosen_displacement();
                self.chosen = (0..self.objects.len())
                    .map(|i| (i, self.moved(i)))
                    .filter(|(_, d)| *d > threshold)
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(i, _)| i);
            } else if self.held.is_none() && !self.objects.is_empty() {
                self.chosen = self.container_at(self.object_pose(0).translation);
            }
        }
        if pushing
            && !self.objects.is_empty()
            && self.contact_pose.is_none()
            && self.moved(0) > 0.005
        {
            self.contact_pose = Some(self.gripper_points()?);
        }
        self.track_approach()?;
        if self.scene.in_goal(self) {
            self.steps_in_goal += 1;
        }
        Ok(())
    }

    /// Keeps [`World::closest_approach`] up to date (scenes that grasp, until the first
    /// grasp).
    fn track_approach(&mut self) -> Result<()> {
        if !self.scene.grasps_between_fingers() || self.contact_pose.is_some() {
            return Ok(());
        }
        let offset = self.item_minus_grip()?;
        let d = crate::math::norm(offset);
        if self
            .closest_approach
            .is_none_or(|c| d < crate::math::norm(c))
        {
            self.closest_approach = Some(offset);
        }
        Ok(())
    }

    /// Index of the container whose footprint holds point `p`, if any (with a 1 cm margin).
    pub fn container_at(&self, p: [f64; 3]) -> Option<usize> {
        self.containers.iter().position(|c| {
            let h = c.spec.half_outer() + 0.01;
            (p[0] - c.centre[0]).abs() < h
                && (p[1] - c.centre[1]).abs() < h
                && p[2] < c.spec.wall_height + 0.08
        })
    }

    /// The outcome of the episode so far.
    pub fn outcome(&self) -> Outcome {
        self.scene.outcome(self)
    }
}

/// Refuses an actor the scene or the domain does not take.
fn check_actor(scene: &dyn Scene, domain: Domain, actor: &ActorSpec) -> Result<()> {
    if scene.robot_only() && !matches!(actor, ActorSpec::Robot { .. }) {
        return Err(SimError::Unsupported(format!(
            "{} has robot demonstrations only (no domain shift)",
            scene.name()
        )));
    }
    if domain.is_human() != matches!(actor, ActorSpec::Human { .. }) {
        return Err(SimError::Unsupported(format!(
            "domain {} needs a {} actor",
            domain.name(),
            if domain.is_human() { "human" } else { "robot" }
        )));
    }
    Ok(())
}

/// A physics world at the configured substep with the table (top at z = 0) in it.
fn table(config: &SimConfig) -> PhysicsWorld {
    let mut phys = PhysicsWorld::new();
    phys.gravity = Vector::new(0.0, 0.0, -9.81);
    phys.integration_parameters.dt = (config.control_dt() / config.substeps as f64) as f32;
    phys.colliders.insert(
        ColliderBuilder::cuboid(0.45, 0.65, 0.02)
            .translation(Vector::new(0.55, 0.0, -0.02))
            .friction(0.5)
            .build(),
    );
    phys
}

/// The actor at the scene's (jittered) start pose, with the tool orientation the experts
/// keep and the name of the robot whose scene it is.
fn start_actor(
    scene: &dyn Scene,
    actor: ActorSpec,
    rng: &mut ChaCha8Rng,
    phys: &mut PhysicsWorld,
) -> Result<(Actor, [[f64; 3]; 3], String)> {
    let human = matches!(actor, ActorSpec::Human { .. });
    let translation = jittered(scene.start_position(human), rng);
    let (kind, arm, scene_robot) = match actor {
        ActorSpec::Robot { name, arm } => (ActorKind::Robot(robot_profile(&name)), arm, name),
        ActorSpec::Kinesthetic { name, demonstrator } => (
            ActorKind::Kinesthetic(robot_profile(&name), demonstrator),
            None,
            name,
        ),
        ActorSpec::Human {
            demonstrator,
            robot,
        } => (ActorKind::Human(demonstrator), None, robot),
    };
    let rotation = match &kind {
        ActorKind::Robot(p) | ActorKind::Kinesthetic(p, _) => p.down,
        ActorKind::Human(_) => human_hand_down(),
    };
    let start = Pose {
        translation,
        rotation,
    };
    let opening = scene.start_opening(human);
    let actor = Actor::new(kind, arm, &start, opening, scene.solid_hand(), phys)?;
    // A human wrist takes the orientation its arm allows; the expert keeps that one.
    let down = if human {
        actor.tool_pose()?.rotation
    } else {
        rotation
    };
    Ok((actor, down, scene_robot))
}

/// `p` moved by the episode's start jitter (3 draws from `rng`: ±3 cm in x and y, ±2 cm in z).
fn jittered(p: [f64; 3], rng: &mut ChaCha8Rng) -> [f64; 3] {
    let jitter = [
        rng.random_range(-0.03..0.03),
        rng.random_range(-0.03..0.03),
        rng.random_range(-0.02..0.02),
    ];
    [p[0] + jitter[0], p[1] + jitter[1], p[2] + jitter[2]]
}

/// The camera of an episode: the other room's own camera, else the scene's, else the robot's
/// (for a human actor, the robot whose scene it is).
fn camera(scene: &dyn Scene, actor: &ActorKind, domain: Domain, scene_robot: &str) -> Camera {
    if let Domain::HumanOtherRoom { .. } = domain {
        return Camera {
            eye: [0.55, -0.95, 0.6],
            target: [0.55, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            fov_y_deg: 48.0,
            near: 0.1,
            far: 3.5,
        };
    }
    if let Some(c) = scene.camera() {
        return c;
    }
    match actor {
        ActorKind::Robot(p) | ActorKind::Kinesthetic(p, _) => p.camera,
        ActorKind::Human(_) => robot_profile(scene_robot).camera,
    }
}

fn clamp_norm(v: &mut [f64; 3], max: f64) {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n > max {
        v.iter_mut().for_each(|x| *x *= max / n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::Split;
    use crate::outcome::OutcomeKind;
    use crate::task::sample_task;

    /// The PR2 in a held-out task of `scene` (its default object set), task and world seeded
    /// with `seed`.
    fn robot_world(scene: SceneKind, seed: u64) -> World {
        let task = sample_task(scene, scene.default_object_set(), Split::Test, seed).unwrap();
        let robot = ActorSpec::Robot {
            name: "pr2".into(),
            arm: None,
        };
        World::new(&task, Domain::Robot, robot, &SimConfig::default(), seed).unwrap()
    }

    fn pushing_world() -> World {
        robot_world(SceneKind::Pushing, 3)
    }

    /// Puts object `i` below the table, as if it had been pushed off.
    fn drop_off(world: &mut World, i: usize) {
        let mut pose = world.object_pose(i);
        pose.translation = [pose.translation[0], pose.translation[1] - 3.0, -1.5];
        let body = world.objects[i].body;
        world.phys.bodies[body].set_position(to_rapier(&pose), true);
    }

    fn pick_place_world() -> World {
        robot_world(SceneKind::PickPlace, 4)
    }

    /// Steers the grip point to `goal` (gripper command `close`) for at most `steps` steps or
    /// until it is within 5 mm; returns whether the item is held afterwards.
    fn steer_grip(world: &mut World, goal: [f64; 3], close: bool, steps: usize) -> bool {
        for _ in 0..steps {
            let tool = world.tool_pose().unwrap();
            let e = crate::math::sub(goal, world.actor.grip_point(&tool));
            if crate::math::norm(e) < 0.005 {
                break;
            }
            let twist = Twist {
                linear: crate::math::scale(e, 3.0),
                angular: [0.0; 3],
            };
            world.step_twist(&twist, Some(close)).unwrap();
        }
        world.held.is_some()
    }

    #[test]
    fn closing_fingers_catch_the_item_on_the_way_down_but_not_from_far_above() {
        // The gripper closes 5 cm above the item and keeps descending: the fingers are still
        // open when the grip point reaches it, so they catch it (the old rule, which checked
        // only at the close command, missed it).
        let mut w = pick_place_world();
        let item = w.object_pose(0).translation;
        let grip_z = item[2].max(0.03);
        let above = [item[0], item[1], grip_z + 0.05];
        assert!(!steer_grip(&mut w, above, false, 40));
        assert!(steer_grip(&mut w, [item[0], item[1], grip_z], true, 10));
        assert!(w.contact_pose().is_some());
        let caught = w.closest_approach().expect("a pick-and-place world");
        assert!(crate::math::norm(caught) < GRASP_RADIUS, "{caught:?}");
        assert_eq!(w.reached_item(), Some(true));
        // The close command came 5 cm above the grip height, after the 40 steps of the
        // descent at most.
        let closed = w.first_close().expect("the gripper closed");
        let offset = closed.offset;
        assert!(
            (offset[2] - (item[2] - above[2])).abs() < 0.01,
            "{closed:?}"
        );
        assert!(offset[0].hypot(offset[1]) < 0.01, "{closed:?}");
        assert!((1..=40).contains(&closed.step), "{closed:?}");
        assert!(closed.item_moved < 0.001, "{closed:?}");

        // Closed 15 cm above it, the fingers shut before the item is between them.
        let mut w = pick_place_world();
        let item = w.object_pose(0).translation;
        let high = [item[0], item[1], grip_z + 0.15];
        assert!(!steer_grip(&mut w, high, false, 40));
        assert!(!steer_grip(&mut w, high, true, 8));
        assert!(!steer_grip(&mut w, [item[0], item[1], grip_z], true, 20));
        w.track().unwrap();
        assert_eq!(
            w.outcome().reason,
            "object never picked up: the gripper closed away from it"
        );
        // The closed fingers came down right above it and stopped on it, never grasping.
        let missed = w.closest_approach().expect("a pick-and-place world");
        assert!(missed[0].hypot(missed[1]) < 0.01, "{missed:?}");
        assert!(missed[2] < 0.0, "{missed:?}");
        assert!(w.contact_pose().is_none());
        // What tells it from a grasp beside the item: it closed 15 cm too high.
        let closed = w.first_close().expect("the gripper closed").offset;
        assert!((closed[2] - (item[2] - high[2])).abs() < 0.01, "{closed:?}");
        // Standing still at the start: as far away as it started.
        let mut w = pick_place_world();
        let start = crate::math::sub(
            w.object_pose(0).translation,
            w.actor.grip_point(&w.tool_pose().unwrap()),
        );
        w.track().unwrap();
        assert_eq!(w.closest_approach(), Some(start));
        assert_eq!(w.first_close(), None);
        assert_eq!(
            w.outcome().reason,
            "object never picked up: the gripper never closed"
        );
    }

    #[test]
    fn an_item_the_open_fingers_push_away_is_named_knocked_away() {
        // The open gripper comes down 4 cm behind the item (nearer the robot):
        // a finger lands on it and pushes it along the table before the gripper closes.
        let mut w = pick_place_world();
        let item = w.object_pose(0).translation;
        let grip_z = item[2].max(0.03);
        assert!(!steer_grip(
            &mut w,
            [item[0] - 0.04, item[1], 0.12],
            false,
            40
        ));
        assert!(!steer_grip(
            &mut w,
            [item[0] - 0.04, item[1], grip_z],
            false,
            30
        ));
        for _ in 0..8 {
            w.step_twist(&Twist::default(), Some(true)).unwrap();
        }
        w.track().unwrap();
        let closed = w.first_close().expect("the gripper closed");
        assert!(closed.item_moved > KNOCKED_AWAY, "{closed:?}");
        assert_eq!(
            w.outcome().reason,
            "object never picked up: the open gripper knocked it away"
        );
    }

    #[test]
    fn an_object_off_the_table_is_named_so() {
        for (i, kind, reason) in [
            (
                1,
                OutcomeKind::MisidentifiedTask,
                "distractor pushed off the table",
            ),
            (
                0,
                OutcomeKind::ControlFailure,
                "target pushed off the table",
            ),
        ] {
            let mut w = pushing_world();
            drop_off(&mut w, i);
            w.track().unwrap();
            let o = w.outcome();
            assert_eq!(o.kind, kind, "{o:?}");
            assert_eq!(o.reason, reason);
            assert_eq!(w.chosen(), Some(i));
        }
    }
}
