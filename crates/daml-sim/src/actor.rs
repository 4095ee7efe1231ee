//! Who acts in a scene: a robot arm (teleoperated or kinesthetically guided) or a human arm,
//! with a kinematic end-effector body in the physics world that follows the arm's forward
//! kinematics.

use daml_core::{Embodiment, Pose, Twist};
use daml_render::Camera;
use daml_robots::{human_arm, Geometry, LinkShape, UrdfArm};
use rapier3d::prelude::*;

use crate::demonstrators::Demonstrator;
use crate::math::{from_columns, norm, sub, to_rapier, toward};
use crate::Result;

/// Where a robot stands and how its gripper points in the scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotProfile {
    /// Robot name (`pr2`, `sawyer`).
    pub name: String,
    /// Pose of the arm's base frame in the world (table top at z = 0).
    pub base: Pose,
    /// Tool orientation used by the experts: approach axis pointing down at the table,
    /// fingers opening along world x.
    pub down: [[f64; 3]; 3],
    /// Tool-frame axis (0 = x, 1 = y, 2 = z) pointing from the wrist to the finger tips.
    pub approach_axis: usize,
    /// The robot's own camera.
    pub camera: Camera,
}

/// The scene profile of a built-in robot (`pr2`, `sawyer`); other names get the PR2's.
pub fn robot_profile(name: &str) -> RobotProfile {
    match name {
        "sawyer" => RobotProfile {
            name: "sawyer".into(),
            base: Pose::from_translation([-0.2, -0.05, 0.0]),
            // tool z down, tool y along world x, tool x along world y.
            down: from_columns([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
            approach_axis: 2,
            camera: Camera {
                eye: [-0.25, 0.0, 0.8],
                target: [0.55, 0.0, 0.0],
                up: [0.0, 0.0, 1.0],
                fov_y_deg: 50.0,
                near: 0.1,
                far: 3.5,
            },
        },
        other => RobotProfile {
            name: if other.is_empty() {
                "pr2".into()
            } else {
                other.into()
            },
            // Shoulder 0.3 m above the table, as with the PR2's torso raised.
            base: Pose::from_translation([0.0, 0.1, -0.44]),
            // tool x down, tool y along world x, tool z along world -y.
            down: from_columns([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
            approach_axis: 0,
            // The head camera: above and left of the right shoulder, looking down at the table.
            camera: Camera {
                eye: [-0.25, 0.15, 1.05],
                target: [0.5, 0.0, 0.0],
                up: [0.0, 0.0, 1.0],
                // Narrow enough that the workspace fills the image (about 1 cm per pixel at
                // 64x64), wide enough for every scene's objects, containers and start poses.
                fov_y_deg: 28.0,
                near: 0.1,
                far: 3.5,
            },
        },
    }
}

/// Orientation of the human hand in the scenes: fingers pointing forward (world -x, toward
/// the robot), the hand on its edge with the palm facing world -y, so the back of the hand
/// sweeps objects toward +y.
pub(crate) fn human_hand_down() -> [[f64; 3]; 3] {
    from_columns([-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0])
}

/// Where a human demonstrator's shoulder rests: across the table, facing the robot.
pub(crate) fn human_anchor() -> Pose {
    Pose::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::PI, [1.02, 0.05, 0.32])
}

/// What the actor is.
#[derive(Debug, Clone)]
pub enum ActorKind {
    /// A robot driven by twists (teleoperation, a policy) or joint velocities.
    Robot(RobotProfile),
    /// A robot guided by a visible human hand holding its wrist (kinesthetic teaching).
    Kinesthetic(RobotProfile, Demonstrator),
    /// A human arm.
    Human(Demonstrator),
}

/// A human arm that only follows a target for rendering (the guiding hand of kinesthetic
/// demos).
#[derive(Debug, Clone)]
pub(crate) struct Guide {
    pub arm: UrdfArm,
    pub base: Pose,
    pub q: Vec<f64>,
}

/// An arm in the world with its kinematic end-effector body.
#[derive(Debug)]
pub(crate) struct Actor {
    pub kind: ActorKind,
    pub arm: UrdfArm,
    pub base: Pose,
    pub anchor: Pose,
    pub reach: f64,
    pub q: Vec<f64>,
    pub qdot: Vec<f64>,
    pub opening: f64,
    pub opening_target: f64,
    pub opening_min: f64,
    pub body: RigidBodyHandle,
    pub colliders: Vec<ColliderHandle>,
    pub guide: Option<Guide>,
    pub approach_axis: usize,
    /// Where a grasped object's centre sits, in the tool frame.
    pub grip_offset: [f64; 3],
}

fn collider_for(shape: &LinkShape) -> ColliderBuilder {
    let pose = shape.pose;
    match shape.geometry {
        Geometry::Box { half_extents: h } => {
            ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32)
                .position(to_rapier(&pose))
        }
        Geometry::Sphere { radius } => {
            ColliderBuilder::ball(radius as f32).position(to_rapier(&pose))
        }
        Geometry::Capsule {
            radius,
            half_length,
        } => {
            ColliderBuilder::capsule_z(half_length as f32, radius as f32).position(to_rapier(&pose))
        }
        Geometry::Cylinder {
            radius,
            half_length,
        } => {
            // Rapier's cylinder is along y; turn it onto the link's z axis.
            let p = pose.compose(&Pose::from_axis_angle(
                [1.0, 0.0, 0.0],
                std::f64::consts::FRAC_PI_2,
                [0.0; 3],
            ));
            ColliderBuilder::cylinder(half_length as f32, radius as f32).position(to_rapier(&p))
        }
    }
}

fn shape_pose(shape: &LinkShape) -> Pose {
    match shape.geometry {
        Geometry::Cylinder { .. } => shape.pose.compose(&Pose::from_axis_angle(
            [1.0, 0.0, 0.0],
            std::f64::consts::FRAC_PI_2,
            [0.0; 3],
        )),
        _ => shape.pose,
    }
}

impl Actor {
    /// Builds the actor with its tool at `start` (world pose), solving inverse kinematics from
    /// the arm's home configuration.
    /// With `solid_hand == false` a human hand's colliders are sensors (it grasps by
    /// attachment and must not shove the object it reaches for).
    pub fn new(
        kind: ActorKind,
        arm: Option<UrdfArm>,
        start: &Pose,
        opening: f64,
        solid_hand: bool,
        world: &mut PhysicsWorld,
    ) -> Result<Actor> {
        let (arm, base, approach_axis) = match &kind {
            ActorKind::Robot(p) | ActorKind::Kinesthetic(p, _) => {
                let arm = match arm {
                    Some(a) => a,
                    None => daml_robots::robot_by_name(&p.name)?,
                };
                (arm, p.base, p.approach_axis)
            }
            ActorKind::Human(d) => (human_arm(&d.arm)?, human_anchor(), 0),
        };
        let reach = match &kind {
            ActorKind::Human(d) => d.arm.reach(),
            _ => f64::INFINITY,
        };
        let grip_offset = match &kind {
            // At the finger roots, along the hand's lower edge (tool y points down).
            ActorKind::Human(d) => [
                d.arm.hand * 0.55 / 2.0 + d.arm.hand * 0.45 * 0.3,
                d.arm.hand_width / 2.0,
                0.0,
            ],
            _ => {
                let mut g = [0.0; 3];
                g[approach_axis] = -0.025;
                g
            }
        };
        let mut actor = Actor {
            kind,
            arm,
            base,
            anchor: base,
            reach,
            q: Vec::new(),
            qdot: Vec::new(),
            opening,
            opening_target: opening,
            opening_min: 0.0,
            body: RigidBodyHandle::invalid(),
            colliders: Vec::new(),
            guide: None,
            approach_axis,
            grip_offset,
        };
        if matches!(actor.kind, ActorKind::Human(_)) {
            actor.lean_toward(start.translation, f64::INFINITY);
        }
        let local = actor.base.inverse().compose(start);
        // A human's hand orientation is a preference, not a constraint: the wrist takes what
        // the arm allows (the expert then keeps the orientation it starts with).
        let is_human = matches!(actor.kind, ActorKind::Human(_));
        let rotation_weight = if is_human { 0.15 } else { 0.5 };
        let max_rotation_error = if is_human { 1.5 } else { 0.1 };
        let opts = daml_robots::IkOptions {
            max_iters: 400,
            position_tolerance: 1e-4,
            rotation_tolerance: 2e-3,
            damping: 0.05,
            rotation_weight,
        };
        let sol =
            daml_robots::solve_ik(&actor.arm, &local, &actor.arm.home_configuration(), &opts)?;
        if sol.position_error > 0.01 || sol.rotation_error > max_rotation_error {
            return Err(crate::SimError::Unsupported(format!(
                "{} cannot reach the scene's start pose {:?} (position error {:.3} m, rotation error {:.3} rad)",
                actor.arm.name(),
                start.translation,
                sol.position_error,
                sol.rotation_error
            )));
        }
        actor.q = sol.q;
        actor.qdot = vec![0.0; actor.q.len()];
        let tool = actor.tool_pose()?;
        let body = world.bodies.insert(
            RigidBodyBuilder::kinematic_position_based()
                .pose(to_rapier(&tool))
                .build(),
        );
        actor.body = body;
        for shape in actor.arm.end_effector_shapes(opening) {
            let sensor = !solid_hand && matches!(actor.kind, ActorKind::Human(_));
            let c = collider_for(&shape).friction(0.8).sensor(sensor).build();
            actor.colliders.push(
                world
                    .colliders
                    .insert_with_parent(c, body, &mut world.bodies),
            );
        }
        if let ActorKind::Kinesthetic(_, d) = &actor.kind {
            let guide_arm = human_arm(&d.arm)?;
            let q = guide_arm.home_configuration();
            actor.guide = Some(Guide {
                arm: guide_arm,
                base: Pose::IDENTITY,
                q,
            });
            actor.update_guide()?;
        }
        Ok(actor)
    }

    /// The tool pose in the world.
    pub fn tool_pose(&self) -> Result<Pose> {
        Ok(self.base.compose(&self.arm.forward_kinematics(&self.q)?))
    }

    fn tool_pose_at(&self, q: &[f64]) -> Result<Pose> {
        Ok(self.base.compose(&self.arm.forward_kinematics(q)?))
    }

    /// The grip point (where a grasped object's centre sits) in the world.
    pub fn grip_point(&self, tool: &Pose) -> [f64; 3] {
        tool.transform_point(self.grip_offset)
    }

    /// The approach axis of the tool in world coordinates.
    pub fn approach(&self, tool: &Pose) -> [f64; 3] {
        let a = self.approach_axis;
        [
            tool.rotation[0][a],
            tool.rotation[1][a],
            tool.rotation[2][a],
        ]
    }

    /// Moves a human's shoulder toward `target` when it is beyond 85 % of the arm's reach
    /// (the demonstrator leans), at most `max_step` metres.
    pub fn lean_toward(&mut self, target: [f64; 3], max_step: f64) {
        if !self.reach.is_finite() {
            return;
        }
        let anchor = self.anchor.translation;
        let d = sub(target, anchor);
        let dist = norm(d);
        let comfortable = 0.85 * self.reach;
        let wanted = if dist > comfortable {
            let horizontal = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-9);
            let shift = (dist - comfortable).min(0.4);
            [
                anchor[0] + d[0] / horizontal * shift,
                anchor[1] + d[1] / horizontal * shift,
                anchor[2],
            ]
        } else {
            anchor
        };
        self.base.translation = toward(self.base.translation, wanted, max_step);
    }

    /// Joint velocities for a world-frame twist of the tool.
    pub fn joint_velocities_for(&self, twist: &Twist, damping: f64) -> Result<Vec<f64>> {
        let inv = self.base.inverse();
        let local = Twist {
            linear: inv.rotate(twist.linear),
            angular: inv.rotate(twist.angular),
        };
        Ok(self
            .arm
            .twist_to_joint_velocities(&self.q, &local, damping)?)
    }

    /// Tool poses at the ends of `substeps` equal sub-intervals from `q` to `q_next`.
    pub fn interpolated_tool_poses(&self, q_next: &[f64], substeps: usize) -> Result<Vec<Pose>> {
        let mut out = Vec::with_capacity(substeps);
        for k in 1..=substeps {
            let f = k as f64 / substeps as f64;
            let q: Vec<f64> = self
                .q
                .iter()
                .zip(q_next)
                .map(|(a, b)| a + f * (b - a))
                .collect();
            out.push(self.tool_pose_at(&q)?);
        }
        Ok(out)
    }

    /// Moves the gripper opening toward its target (full travel in 0.5 s) and updates the
    /// finger colliders.
    pub fn update_opening(&mut self, dt: f64, world: &mut PhysicsWorld) {
        let target = self.opening_target.max(self.opening_min);
        let next = toward([self.opening, 0.0, 0.0], [target, 0.0, 0.0], 2.0 * dt)[0];
        if (next - self.opening).abs() < 1e-12 {
            return;
        }
        self.opening = next;
        for (shape, handle) in self
            .arm
            .end_effector_shapes(next)
            .iter()
            .zip(&self.colliders)
        {
            if let Some(c) = world.colliders.get_mut(*handle) {
                c.set_position_wrt_parent(to_rapier(&shape_pose(shape)));
            }
        }
    }

    /// Places the guiding human hand on the robot's wrist (kinesthetic demos).
    pub fn update_guide(&mut self) -> Result<()> {
        let Some(mut guide) = self.guide.take() else {
            return Ok(());
        };
        let tool = self.tool_pose()?;
        // The hand grips the robot's wrist from above, 0.12 m up the approach axis.
        let a = self.approach(&tool);
        let grip = [
            tool.translation[0] - 0.12 * a[0],
            tool.translation[1] - 0.12 * a[1],
            tool.translation[2] - 0.12 * a[2] + 0.03,
        ];
        let shoulder = human_anchor();
        let reach = match &self.kind {
            ActorKind::Kinesthetic(_, d) => d.arm.reach(),
            _ => 0.6,
        };
        let d = sub(grip, shoulder.translation);
        let dist = norm(d);
        let mut base = shoulder;
        if dist > 0.85 * reach {
            let h = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-9);
            let shift = (dist - 0.85 * reach).min(0.5);
            base.translation = [
                shoulder.translation[0] + d[0] / h * shift,
                shoulder.translation[1] + d[1] / h * shift,
                shoulder.translation[2],
            ];
        }
        let target = Pose {
            translation: grip,
            rotation: human_hand_down(),
        };
        let local = base.inverse().compose(&target);
        let opts = daml_robots::IkOptions {
            max_iters: 30,
            position_tolerance: 1e-3,
            rotation_tolerance: 0.05,
            damping: 0.05,
            rotation_weight: 0.2,
        };
        let sol = daml_robots::solve_ik(&guide.arm, &local, &guide.q, &opts)?;
        guide.q = sol.q;
        guide.base = base;
        self.guide = Some(guide);
        Ok(())
    }

    /// Every visual solid of the actor in world coordinates.
    pub fn world_shapes(&self) -> Result<Vec<LinkShape>> {
        let mut out = Vec::new();
        let place = |base: &Pose, s: LinkShape| LinkShape {
            pose: base.compose(&s.pose),
            ..s
        };
        for s in self.arm.arm_shapes(&self.q)? {
            out.push(place(&self.base, s));
        }
        let tool = self.tool_pose()?;
        for s in self.arm.end_effector_shapes(self.opening) {
            out.push(place(&tool, s));
        }
        let human = match (&self.kind, &self.guide) {
            (ActorKind::Human(d), _) => Some((d, self.base, None)),
            (ActorKind::Kinesthetic(_, d), Some(g)) => Some((d, g.base, Some(g))),
            _ => None,
        };
        if let Some((d, base, guide)) = human {
            if let Some(g) = guide {
                for s in g.arm.link_shapes(&g.q, 0.3)? {
                    out.push(place(&g.base, s));
                }
            }
            // Torso behind the right shoulder, head above it (the person faces the robot).
            let torso_centre = base.transform_point([-0.1, 0.17, -0.28]);
            out.push(LinkShape {
                link: "torso".into(),
                pose: Pose {
                    translation: torso_centre,
                    rotation: base.rotation,
                },
                geometry: Geometry::Box {
                    half_extents: [0.1, 0.19, 0.3],
                },
                rgb: Some(d.arm.sleeve_rgb),
            });
            out.push(LinkShape {
                link: "head".into(),
                pose: Pose::from_translation(base.transform_point([-0.1, 0.17, 0.17])),
                geometry: Geometry::Sphere { radius: 0.1 },
                rgb: Some(d.arm.skin_rgb),
            });
        }
        Ok(out)
    }
}
