//! A running episode: the rapier world of one scene, the actor, the camera, and the
//! bookkeeping that decides the outcome.

use daml_core::{Embodiment, Pose, Twist};
use daml_render::{
    render, Camera, Image, Lighting, Material, Placement, RenderScene, SceneObject, Shape,
};
use daml_robots::{Geometry, UrdfArm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::actor::{human_hand_down, robot_profile, Actor, ActorKind};
use crate::config::SimConfig;
use crate::domain::{lighting, room, Domain, Room};
use crate::math::{from_rapier, planar_distance, render_rotation, render_translation, to_rapier};
use crate::objects::{ContainerSpec, ObjectShape, ObjectSpec};
use crate::outcome::{Outcome, OutcomeKind};
use crate::task::{SceneKind, TaskSpec};
use crate::{Result, SimError};

/// y of the robot's resting left forearm and gripper, the pushing goal.
pub const LEFT_GRIPPER_Y: f64 = 0.27;
/// Radius of the left forearm capsule.
pub const LEFT_GRIPPER_RADIUS: f64 = 0.03;
/// Pushing succeeds when the target's edge is within this distance of the left gripper.
pub const PUSH_GOAL_DISTANCE: f64 = 0.05;
/// The sim-push goal position on the table.
pub const SIM_PUSH_GOAL: [f64; 3] = [0.4, 0.2, 0.0];
/// Sim-push success: squared planar distance below this (the MIL benchmark's 0.017).
pub const SIM_PUSH_GOAL_SQ: f64 = 0.017;
/// Sim-push success: steps inside the goal region needed.
pub const SIM_PUSH_GOAL_STEPS: usize = 10;
/// Planar displacement from its start beyond which an object counts as moved by the actor
/// (the first one moved is the one [`World::chosen`] reports in the pushing scenes).
pub const CHOSEN_DISPLACEMENT: f64 = 0.01;
/// An object whose centre is this far below the table top has fallen off the table.
pub const FELL_OFF_DEPTH: f64 = 0.05;
/// Pick-and-place: the grip point must be this close to the item's centre for the closing
/// fingers to catch it.
pub const GRASP_RADIUS: f64 = 0.035;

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

#[derive(Debug)]
pub(crate) struct SimObject {
    pub spec: ObjectSpec,
    pub body: RigidBodyHandle,
    pub start: [f64; 3],
}

#[derive(Debug, Clone)]
pub(crate) struct SimContainer {
    pub spec: ContainerSpec,
    pub centre: [f64; 2],
}

/// The state of an episode.
pub struct World {
    pub(crate) scene: SceneKind,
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
    pub(crate) seed: u64,
    /// The tool orientation the scene starts with (pointing down at the table).
    pub(crate) down: [[f64; 3]; 3],
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("scene", &self.scene)
            .field("task", &self.task)
            .field("domain", &self.domain)
            .field("steps", &self.steps)
            .finish()
    }
}

fn object_collider(spec: &ObjectSpec) -> ColliderBuilder {
    let b = match spec.shape {
        ObjectShape::Box { half_extents: h } => {
            ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32)
        }
        ObjectShape::Cylinder {
            radius,
            half_height,
        } => {
            let turn =
                Pose::from_axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2, [0.0; 3]);
            ColliderBuilder::cylinder(half_height as f32, radius as f32).position(to_rapier(&turn))
        }
    };
    b.friction(spec.friction as f32).mass(spec.mass as f32)
}

/// The container's solids (floor and four walls) as (centre, half extents), world frame.
pub(crate) fn container_parts(c: &SimContainer) -> Vec<([f64; 3], [f64; 3])> {
    let s = &c.spec;
    let (x, y) = (c.centre[0], c.centre[1]);
    let t = s.wall_thickness / 2.0;
    let o = s.half_outer();
    let h = s.wall_height / 2.0;
    vec![
        ([x, y, t], [o, o, t]),
        ([x + o - t, y, h], [t, o, h]),
        ([x - o + t, y, h], [t, o, h]),
        ([x, y + o - t, h], [o - 2.0 * t, t, h]),
        ([x, y - o + t, h], [o - 2.0 * t, t, h]),
    ]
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
        let scene = task.scene;
        if scene == SceneKind::SimPush && !matches!(actor, ActorSpec::Robot { .. }) {
            return Err(SimError::Unsupported(
                "sim-push has robot demonstrations only (no domain shift)".into(),
            ));
        }
        if domain.is_human() != matches!(actor, ActorSpec::Human { .. }) {
            return Err(SimError::Unsupported(format!(
                "domain {} needs a {} actor",
                domain.name(),
                if domain.is_human() { "human" } else { "robot" }
            )));
        }
        let mut phys = PhysicsWorld::new();
        phys.gravity = Vector::new(0.0, 0.0, -9.81);
        phys.integration_parameters.dt = (config.control_dt() / config.substeps as f64) as f32;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1a70_0000);

        // Table (top at z = 0) and, for pushing, the robot's resting left arm.
        phys.colliders.insert(
            ColliderBuilder::cuboid(0.45, 0.65, 0.02)
                .translation(Vector::new(0.55, 0.0, -0.02))
                .friction(0.5)
                .build(),
        );
        if scene == SceneKind::Pushing {
            phys.colliders.insert(
                ColliderBuilder::capsule_x(0.22, LEFT_GRIPPER_RADIUS as f32)
                    .translation(Vector::new(
                        0.53,
                        LEFT_GRIPPER_Y as f32,
                        LEFT_GRIPPER_RADIUS as f32,
                    ))
                    .friction(0.5)
                    .build(),
            );
        }

        // Objects and containers.
        let mut objects = Vec::new();
        let mut containers = Vec::new();
        let place_object = |phys: &mut PhysicsWorld, spec: ObjectSpec, pos: [f64; 2], yaw: f64| {
            let z = spec.shape.half_height() + 0.001;
            let pose = Pose::from_axis_angle([0.0, 0.0, 1.0], yaw, [pos[0], pos[1], z]);
            let body = phys.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(to_rapier(&pose))
                    .can_sleep(false)
                    .linear_damping(0.5)
                    .angular_damping(3.0)
                    .build(),
            );
            phys.colliders.insert_with_parent(
                object_collider(&spec).build(),
                body,
                &mut phys.bodies,
            );
            SimObject {
                spec,
                body,
                start: [pos[0], pos[1], z],
            }
        };
        match scene {
            SceneKind::Pushing => {
                let specs = task.objects();
                let lanes = if rng.random_bool(0.5) {
                    [0.4, 0.58]
                } else {
                    [0.58, 0.4]
                };
                for (i, spec) in specs.into_iter().enumerate() {
                    let pos = [
                        lanes[i % 2] + rng.random_range(-0.02..0.02),
                        rng.random_range(-0.14..-0.08),
                    ];
                    objects.push(place_object(
                        &mut phys,
                        spec,
                        pos,
                        rng.random_range(-0.3..0.3),
                    ));
                }
            }
            SceneKind::SimPush => {
                let specs = task.objects();
                let mut placed: Vec<[f64; 2]> = Vec::new();
                for spec in specs {
                    let pos = loop {
                        let p = [rng.random_range(0.45..0.62), rng.random_range(-0.15..0.05)];
                        if placed
                            .iter()
                            .all(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() > 0.13)
                        {
                            break p;
                        }
                    };
                    placed.push(pos);
                    objects.push(place_object(
                        &mut phys,
                        spec,
                        pos,
                        rng.random_range(-0.5..0.5),
                    ));
                }
            }
            SceneKind::Placing | SceneKind::PickPlace => {
                let specs = task.containers();
                let mut slots = [-0.2, 0.0, 0.2];
                for i in (1..3).rev() {
                    slots.swap(i, rng.random_range(0..=i));
                }
                let x = if scene == SceneKind::Placing {
                    0.52
                } else {
                    0.56
                };
                for (spec, y) in specs.into_iter().zip(slots) {
                    let c = SimContainer {
                        spec,
                        centre: [
                            x + rng.random_range(-0.03..0.03),
                            y + rng.random_range(-0.02..0.02),
                        ],
                    };
                    for (centre, half) in container_parts(&c) {
                        phys.colliders.insert(
                            ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, half[2] as f32)
                                .translation(Vector::new(
                                    centre[0] as f32,
                                    centre[1] as f32,
                                    centre[2] as f32,
                                ))
                                .friction(0.6)
                                .build(),
                        );
                    }
                    containers.push(c);
                }
                let item = crate::objects::object_spec(task.item.ok_or_else(|| {
                    SimError::Unsupported(format!("{} task without an item", scene.name()))
                })?);
                let pos = if scene == SceneKind::PickPlace {
                    [
                        0.36 + rng.random_range(-0.02..0.02),
                        rng.random_range(-0.22..0.22),
                    ]
                } else {
                    [0.35, 0.0]
                };
                objects.push(place_object(
                    &mut phys,
                    item,
                    pos,
                    rng.random_range(-0.4..0.4),
                ));
            }
        }

        // The actor, its start pose and the camera.
        let jitter = [
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.02..0.02),
        ];
        let start_position = match scene {
            SceneKind::Pushing if matches!(actor, ActorSpec::Human { .. }) => [0.6, -0.25, 0.22],
            SceneKind::Pushing => [0.5, -0.28, 0.14],
            SceneKind::Placing | SceneKind::PickPlace
                if matches!(actor, ActorSpec::Human { .. }) =>
            {
                [0.6, 0.05, 0.22]
            }
            SceneKind::Placing => [0.38, 0.0, 0.2],
            SceneKind::PickPlace => [0.36, 0.0, 0.2],
            SceneKind::SimPush => [0.4, -0.25, 0.12],
        };
        let start_position = [
            start_position[0] + jitter[0],
            start_position[1] + jitter[1],
            start_position[2] + jitter[2],
        ];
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
        let human = matches!(kind, ActorKind::Human(_));
        let opening = match scene {
            SceneKind::Pushing if human => 1.0,
            SceneKind::Pushing | SceneKind::SimPush => 0.0,
            SceneKind::Placing => 0.25,
            SceneKind::PickPlace => 1.0,
        };
        let start = Pose {
            translation: start_position,
            rotation,
        };
        let solid_hand = matches!(scene, SceneKind::Pushing | SceneKind::SimPush);
        let actor = Actor::new(kind, arm, &start, opening, solid_hand, &mut phys)?;
        let rotation = if human {
            actor.tool_pose()?.rotation
        } else {
            rotation
        };
        let camera = match (&actor.kind, domain) {
            (_, Domain::HumanOtherRoom { .. }) => Camera {
                eye: [0.55, -0.95, 0.6],
                target: [0.55, 0.0, 0.0],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 48.0,
                near: 0.1,
                far: 3.5,
            },
            _ if scene == SceneKind::SimPush => Camera {
                eye: [0.05, -0.05, 0.95],
                target: [0.55, 0.02, 0.0],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 45.0,
                near: 0.1,
                far: 3.0,
            },
            (ActorKind::Robot(p) | ActorKind::Kinesthetic(p, _), _) => p.camera,
            (ActorKind::Human(_), _) => robot_profile(&scene_robot).camera,
        };
        let mut world = World {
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
            last_gripper_close: scene == SceneKind::Placing,
            ever_closed: false,
            seed,
            down: rotation,
        };
        if scene == SceneKind::Placing {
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
        self.scene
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

    /// What the actor chose first, as an index (0 = the target): in pushing and sim-push the
    /// first object moved more than [`CHOSEN_DISPLACEMENT`] from its start, in placing and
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

    /// The robot state vector (zeros for a human actor).
    pub fn state(&self) -> Result<Vec<f32>> {
        let dim = self.scene.state_dim();
        if self.is_human() {
            return Ok(vec![0.0; dim]);
        }
        let mut s = Vec::with_capacity(dim);
        if self.scene == SceneKind::SimPush {
            s.extend(self.actor.q.iter().map(|v| *v as f32));
            s.extend(self.actor.qdot.iter().map(|v| *v as f32));
        }
        s.extend_from_slice(&self.gripper_points()?);
        if self.scene == SceneKind::PickPlace {
            s.push(self.actor.opening as f32);
        }
        if s.len() != dim {
            return Err(SimError::Unsupported(format!(
                "{} has {} joints; sim-push needs 7",
                self.actor.arm.name(),
                self.actor.q.len()
            )));
        }
        Ok(s)
    }

    /// Renders the current frame (depth where the scene is RGB-D).
    pub fn render(&self) -> Result<Image> {
        Ok(render(
            &self.render_scene()?,
            &self.camera,
            self.config.resolution,
            self.scene.has_depth(),
        )?)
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

    /// Everything visible, as a render scene.
    pub fn render_scene(&self) -> Result<RenderScene> {
        let mut objs = Vec::with_capacity(32);
        let r = &self.room;
        objs.push(SceneObject {
            shape: Shape::Cuboid {
                half_extents: [0.45, 0.65, 0.02],
            },
            placement: Placement::at([0.55, 0.0, -0.02]),
            material: r.table,
        });
        objs.push(SceneObject {
            shape: Shape::Cuboid {
                half_extents: [3.0, 3.0, 0.01],
            },
            placement: Placement::at([0.5, 0.0, -0.76]),
            material: r.floor,
        });
        objs.push(SceneObject {
            shape: Shape::Cuboid {
                half_extents: [0.02, 3.0, 1.6],
            },
            placement: Placement::at([1.7, 0.0, 0.2]),
            material: r.wall,
        });
        if let Domain::HumanOtherRoom { .. } = self.domain {
            objs.push(SceneObject {
                shape: Shape::Cuboid {
                    half_extents: [3.0, 0.02, 1.6],
                },
                placement: Placement::at([0.5, 1.2, 0.2]),
                material: r.wall,
            });
        }
        match self.scene {
            SceneKind::Pushing => {
                let grey = Material::solid([0.78, 0.78, 0.8]);
                let x_axis = Placement {
                    translation: [0.53, LEFT_GRIPPER_Y as f32, LEFT_GRIPPER_RADIUS as f32],
                    rotation: [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]],
                };
                objs.push(SceneObject {
                    shape: Shape::Capsule {
                        radius: LEFT_GRIPPER_RADIUS as f32,
                        half_length: 0.22,
                    },
                    placement: x_axis,
                    material: grey,
                });
                objs.push(SceneObject {
                    shape: Shape::Cuboid {
                        half_extents: [0.045, 0.035, 0.025],
                    },
                    placement: Placement::at([0.8, LEFT_GRIPPER_Y as f32, 0.025]),
                    material: Material::solid([0.25, 0.25, 0.27]),
                });
            }
            SceneKind::SimPush => {
                let g = SIM_PUSH_GOAL;
                objs.push(SceneObject {
                    shape: Shape::Cylinder {
                        radius: 0.05,
                        half_length: 0.002,
                    },
                    placement: Placement::at([g[0] as f32, g[1] as f32, 0.002]),
                    material: Material::solid([0.9, 0.9, 0.9]),
                });
            }
            _ => {}
        }
        for c in &self.containers {
            for (centre, half) in container_parts(c) {
                objs.push(SceneObject {
                    shape: Shape::Cuboid {
                        half_extents: [half[0] as f32, half[1] as f32, half[2] as f32],
                    },
                    placement: Placement::at([
                        centre[0] as f32,
                        centre[1] as f32,
                        centre[2] as f32,
                    ]),
                    material: c.spec.material,
                });
            }
        }
        for o in &self.objects {
            let pose = from_rapier(self.phys.bodies[o.body].position());
            let shape = match o.spec.shape {
                ObjectShape::Box { half_extents: h } => Shape::Cuboid {
                    half_extents: [h[0] as f32, h[1] as f32, h[2] as f32],
                },
                ObjectShape::Cylinder {
                    radius,
                    half_height,
                } => Shape::Cylinder {
                    radius: radius as f32,
                    half_length: half_height as f32,
                },
            };
            objs.push(SceneObject {
                shape,
                placement: Placement {
                    translation: render_translation(&pose),
                    rotation: render_rotation(&pose),
                },
                material: o.spec.material,
            });
        }
        for s in self.actor.world_shapes()? {
            let shape = match s.geometry {
                Geometry::Box { half_extents: h } => Shape::Cuboid {
                    half_extents: [h[0] as f32, h[1] as f32, h[2] as f32],
                },
                Geometry::Sphere { radius } => Shape::Ball {
                    radius: radius as f32,
                },
                Geometry::Capsule {
                    radius,
                    half_length,
                } => Shape::Capsule {
                    radius: radius as f32,
                    half_length: half_length as f32,
                },
                Geometry::Cylinder {
                    radius,
                    half_length,
                } => Shape::Cylinder {
                    radius: radius as f32,
                    half_length: half_length as f32,
                },
            };
            let material = Material::solid(s.rgb.unwrap_or([0.6, 0.6, 0.62]));
            objs.push(SceneObject {
                shape,
                placement: Placement {
                    translation: render_translation(&s.pose),
                    rotation: render_rotation(&s.pose),
                },
                material,
            });
        }
        Ok(RenderScene {
            objects: objs,
            background: r.sky,
            lighting: self.lighting,
        })
    }

    /// Applies a policy's action: a 6-D world-frame gripper twist `[v; w]` (pushing, placing,
    /// pick-place) or 7 joint velocities (sim-push), plus the gripper command where the scene
    /// has one, and advances one control step.
    pub fn apply(&mut self, action: &daml_core::Action) -> Result<()> {
        let dim = self.scene.action_dim();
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
        if self.scene == SceneKind::SimPush {
            self.step_joint_velocities(&c)
        } else {
            let twist = Twist {
                linear: [c[0], c[1], c[2]],
                angular: [c[3], c[4], c[5]],
            };
            self.step_twist(&twist, action.gripper_close)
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
        if self.scene != SceneKind::PickPlace
            || self.held.is_some()
            || !self.last_gripper_close
            || self.actor.opening <= self.grasp_opening(0)
        {
            return Ok(());
        }
        let tool = self.actor.tool_pose()?;
        let grip = self.actor.grip_point(&tool);
        let d = crate::math::norm(crate::math::sub(self.object_pose(0).translation, grip));
        if d < GRASP_RADIUS {
            self.grasp(0, false)?;
        }
        Ok(())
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

    fn track(&mut self) -> Result<()> {
        let pushing = matches!(self.scene, SceneKind::Pushing | SceneKind::SimPush);
        if self.chosen.is_none() {
            if pushing {
                // The object moved furthest, if any moved past the threshold this step.
                self.chosen = (0..self.objects.len())
                    .map(|i| {
                        let p = self.object_pose(i).translation;
                        (i, planar_distance(p, self.objects[i].start))
                    })
                    .filter(|(_, d)| *d > CHOSEN_DISPLACEMENT)
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(i, _)| i);
            } else if self.held.is_none() && !self.objects.is_empty() {
                self.chosen = self.container_at(self.object_pose(0).translation);
            }
        }
        for i in 0..self.objects.len() {
            let p = self.object_pose(i).translation;
            if i == 0
                && self.contact_pose.is_none()
                && matches!(self.scene, SceneKind::Pushing | SceneKind::SimPush)
                && planar_distance(p, self.objects[0].start) > 0.005
            {
                self.contact_pose = Some(self.gripper_points()?);
            }
        }
        if self.scene == SceneKind::SimPush {
            let p = self.object_pose(0).translation;
            let sq = (p[0] - SIM_PUSH_GOAL[0]).powi(2) + (p[1] - SIM_PUSH_GOAL[1]).powi(2);
            if sq < SIM_PUSH_GOAL_SQ {
                self.steps_in_goal += 1;
            }
        }
        Ok(())
    }

    /// Distance from object `i`'s edge (toward +y) to the left gripper (pushing).
    pub fn gap_to_left_gripper(&self, i: usize) -> f64 {
        let p = self.object_pose(i).translation;
        (LEFT_GRIPPER_Y - LEFT_GRIPPER_RADIUS) - (p[1] + self.objects[i].spec.shape.half_width_y())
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
        let moved =
            |i: usize| planar_distance(self.object_pose(i).translation, self.objects[i].start);
        let (kind, reason) = match self.scene {
            SceneKind::Pushing => {
                let two = self.objects.len() > 1;
                let target_in =
                    !self.fell_off(0) && self.gap_to_left_gripper(0) <= PUSH_GOAL_DISTANCE;
                let distractor_in =
                    two && !self.fell_off(1) && self.gap_to_left_gripper(1) <= PUSH_GOAL_DISTANCE;
                let distractor_moved = two && moved(1) > 0.03;
                if target_in && !distractor_in {
                    (
                        OutcomeKind::Success,
                        "target pushed to the left gripper".to_string(),
                    )
                } else if distractor_in || distractor_moved || self.chosen == Some(1) {
                    // Evidence that the distractor was chosen; hovering near it is not.
                    (
                        OutcomeKind::MisidentifiedTask,
                        if self.fell_off(1) {
                            "distractor pushed off the table".to_string()
                        } else if distractor_in {
                            "distractor pushed to the left gripper".to_string()
                        } else {
                            format!("distractor moved {:.3} m", moved(1))
                        },
                    )
                } else {
                    (
                        OutcomeKind::ControlFailure,
                        if self.chosen.is_none() {
                            "no object moved".to_string()
                        } else if self.fell_off(0) {
                            "target pushed off the table".to_string()
                        } else {
                            format!(
                                "target {:.3} m short of the goal",
                                self.gap_to_left_gripper(0) - PUSH_GOAL_DISTANCE
                            )
                        },
                    )
                }
            }
            SceneKind::Placing | SceneKind::PickPlace => {
                let p = self.object_pose(0).translation;
                let in_container = if self.held.is_some() {
                    None
                } else {
                    self.container_at(p)
                };
                let released_over = self
                    .release_point
                    .and_then(|r| self.container_at([r[0], r[1], 0.0]));
                match (in_container, released_over) {
                    (Some(0), _) => (
                        OutcomeKind::Success,
                        "object in the target container".into(),
                    ),
                    (Some(i), _) => (
                        OutcomeKind::MisidentifiedTask,
                        format!("object in distractor container {i}"),
                    ),
                    (None, Some(i)) if i != 0 => (
                        OutcomeKind::MisidentifiedTask,
                        format!("released over distractor container {i}"),
                    ),
                    _ => (
                        OutcomeKind::ControlFailure,
                        if self.held.is_some() {
                            "object still held".into()
                        } else if self.scene == SceneKind::PickPlace && self.contact_pose.is_none()
                        {
                            if self.ever_closed {
                                "object never picked up: the gripper closed away from it".into()
                            } else {
                                "object never picked up: the gripper never closed".into()
                            }
                        } else {
                            "object missed the containers".into()
                        },
                    ),
                }
            }
            SceneKind::SimPush => {
                if self.steps_in_goal >= SIM_PUSH_GOAL_STEPS {
                    (
                        OutcomeKind::Success,
                        format!("target in the goal region for {} steps", self.steps_in_goal),
                    )
                } else if self.objects.len() > 1 && moved(1) > 0.03 && moved(1) > moved(0) {
                    (
                        OutcomeKind::MisidentifiedTask,
                        if self.fell_off(1) {
                            "distractor pushed off the table".to_string()
                        } else {
                            format!("distractor moved {:.3} m", moved(1))
                        },
                    )
                } else {
                    (
                        OutcomeKind::ControlFailure,
                        if self.chosen.is_none() {
                            "no object moved".to_string()
                        } else if self.fell_off(0) {
                            "target pushed off the table".to_string()
                        } else {
                            format!("target in the goal region for {} steps", self.steps_in_goal)
                        },
                    )
                }
            }
        };
        Outcome { kind, reason }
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
        let mut w = pick_place_world();
        w.track().unwrap();
        assert_eq!(
            w.outcome().reason,
            "object never picked up: the gripper never closed"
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
