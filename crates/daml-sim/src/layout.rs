//! What a scene builds: [`SceneLayout`], and the [`Layout`] it places its fixtures, objects
//! and containers in.

use daml_core::Pose;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::math::to_rapier;
use crate::objects::{ContainerSpec, ObjectShape, ObjectSpec};
use crate::task::TaskSpec;
use crate::Result;

/// What a scene builds on the table (top at z = 0) and how the actor starts.
pub trait SceneLayout {
    /// Places the task's fixtures, objects and containers in `layout`, drawing from `rng`
    /// (every draw is part of the episode: keep their order). Object 0 is the target
    /// (pushing scenes) or the item; container 0 is the target container.
    fn lay_out(&self, task: &TaskSpec, rng: &mut ChaCha8Rng, layout: &mut Layout<'_>)
        -> Result<()>;

    /// Where the actor's tool starts, before the episode's jitter (`human`: a human arm).
    fn start_position(&self, human: bool) -> [f64; 3];

    /// The gripper's opening in `[0, 1]` at the start (`human`: a human hand).
    fn start_opening(&self, _human: bool) -> f64 {
        0.0
    }

    /// Whether a human hand is solid and shoves objects (else its colliders are sensors: it
    /// grasps by attachment and must not shove what it reaches for).
    fn solid_hand(&self) -> bool {
        false
    }

    /// Whether the item (object 0) starts in the actor's closed gripper.
    fn starts_holding(&self) -> bool {
        false
    }

    /// Whether the closing fingers grasp the item when it is between them (pick-and-place).
    fn grasps_between_fingers(&self) -> bool {
        false
    }
}

/// An object of the episode: its spec, its rapier body, and where it started.
#[derive(Debug)]
pub(crate) struct SimObject {
    pub spec: ObjectSpec,
    pub body: RigidBodyHandle,
    pub start: [f64; 3],
}

/// A container of the episode (static colliders; see [`container_parts`]).
#[derive(Debug, Clone)]
pub(crate) struct SimContainer {
    pub spec: ContainerSpec,
    pub centre: [f64; 2],
}

/// The physics world under construction and what has been placed in it.
pub struct Layout<'a> {
    phys: &'a mut PhysicsWorld,
    pub(crate) objects: Vec<SimObject>,
    pub(crate) containers: Vec<SimContainer>,
}

impl<'a> Layout<'a> {
    pub(crate) fn new(phys: &'a mut PhysicsWorld) -> Layout<'a> {
        Layout {
            phys,
            objects: Vec::new(),
            containers: Vec::new(),
        }
    }

    /// Adds a static collider (a fixture of the scene).
    pub fn add_fixture(&mut self, collider: ColliderBuilder) {
        self.phys.colliders.insert(collider.build());
    }

    /// Places a dynamic object standing on the table at `pos`, turned by `yaw` about z.
    pub fn place_object(&mut self, spec: ObjectSpec, pos: [f64; 2], yaw: f64) {
        let z = spec.shape.half_height() + 0.001;
        let pose = Pose::from_axis_angle([0.0, 0.0, 1.0], yaw, [pos[0], pos[1], z]);
        let body = self.phys.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(to_rapier(&pose))
                .can_sleep(false)
                .linear_damping(0.5)
                .angular_damping(3.0)
                .build(),
        );
        self.phys.colliders.insert_with_parent(
            object_collider(&spec).build(),
            body,
            &mut self.phys.bodies,
        );
        self.objects.push(SimObject {
            spec,
            body,
            start: [pos[0], pos[1], z],
        });
    }

    /// Places a container centred at `centre` on the table.
    pub fn place_container(&mut self, spec: ContainerSpec, centre: [f64; 2]) {
        let c = SimContainer { spec, centre };
        for (centre, half) in container_parts(&c) {
            self.phys.colliders.insert(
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
        self.containers.push(c);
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
