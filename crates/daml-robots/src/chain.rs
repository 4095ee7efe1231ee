//! A serial arm read from URDF: the joint chain from a base link to a tool link, forward
//! kinematics, the geometric Jacobian and the posed link geometry.

use std::collections::HashMap;
use std::path::Path;

use daml_core::{CoreError, Embodiment, JointLimit, Pose};
use serde::{Deserialize, Serialize};

use crate::geometry::{Geometry, LinkShape};
use crate::{Result, RobotError};

/// Which part of a URDF forms the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// Name of the arm (defaults to the URDF robot name when empty).
    #[serde(default)]
    pub name: String,
    /// Link whose frame is the arm's base frame.
    pub base_link: String,
    /// Link whose frame is the tool (end-effector) frame.
    pub tool_link: String,
    /// Home configuration; the middle of each joint range when absent.
    #[serde(default)]
    pub home: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Fixed,
    Revolute,
    Prismatic,
}

#[derive(Debug, Clone)]
struct JointStep {
    origin: Pose,
    motion: Motion,
    axis: [f64; 3],
    /// Range used for gripper joints (off the chain): opening 0 maps to `range.0`.
    range: (f64, f64),
}

impl JointStep {
    fn transform(&self, value: f64) -> Pose {
        match self.motion {
            Motion::Fixed => self.origin,
            Motion::Revolute => self
                .origin
                .compose(&Pose::from_axis_angle(self.axis, value, [0.0; 3])),
            Motion::Prismatic => {
                let a = self.axis;
                self.origin.compose(&Pose::from_translation([
                    a[0] * value,
                    a[1] * value,
                    a[2] * value,
                ]))
            }
        }
    }
}

#[derive(Debug, Clone)]
struct LinkVisual {
    link: String,
    /// Chain frame the link hangs from (0 = base).
    frame: usize,
    /// Joints from that frame to the link (empty for links on the chain).
    steps: Vec<JointStep>,
    origin: Pose,
    geometry: Geometry,
    rgb: Option<[f32; 3]>,
}

/// A serial arm from URDF, implementing [`Embodiment`].
#[derive(Debug, Clone)]
pub struct UrdfArm {
    name: String,
    origin: String,
    chain: Vec<JointStep>,
    /// For each chain joint, its index among the actuated joints.
    actuated: Vec<Option<usize>>,
    joint_names: Vec<String>,
    limits: Vec<JointLimit>,
    home: Vec<f64>,
    visuals: Vec<LinkVisual>,
    /// Chain frame index of the child of the last actuated joint.
    end_effector_frame: usize,
    skipped_meshes: usize,
}

fn vec3(v: &urdf_rs::Vec3) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    Pose::from_rpy(vec3(&p.rpy), vec3(&p.xyz))
}

fn convert_geometry(g: &urdf_rs::Geometry) -> Option<Geometry> {
    match g {
        urdf_rs::Geometry::Box { size } => Some(Geometry::Box {
            half_extents: [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0],
        }),
        urdf_rs::Geometry::Cylinder { radius, length } => Some(Geometry::Cylinder {
            radius: *radius,
            half_length: length / 2.0,
        }),
        urdf_rs::Geometry::Capsule { radius, length } => Some(Geometry::Capsule {
            radius: *radius,
            half_length: length / 2.0,
        }),
        urdf_rs::Geometry::Sphere { radius } => Some(Geometry::Sphere { radius: *radius }),
        urdf_rs::Geometry::Mesh { .. } => None,
    }
}

fn material_rgb(robot: &urdf_rs::Robot, m: &Option<urdf_rs::Material>) -> Option<[f32; 3]> {
    let m = m.as_ref()?;
    let c = m.color.as_ref().or_else(|| {
        robot
            .materials
            .iter()
            .find(|x| x.name == m.name)
            .and_then(|x| x.color.as_ref())
    })?;
    Some([c.rgba[0] as f32, c.rgba[1] as f32, c.rgba[2] as f32])
}

impl UrdfArm {
    /// Loads an arm from a URDF file.
    pub fn from_file(path: &Path, spec: &ArmSpec) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&text, &path.display().to_string(), spec)
    }

    /// Loads an arm from URDF text; `origin` names the file or preset in errors.
    pub fn from_urdf_str(text: &str, origin: &str, spec: &ArmSpec) -> Result<Self> {
        // The XML parser is not ours: never let a panic inside it escape as a crash.
        let parsed =
            std::panic::catch_unwind(|| urdf_rs::read_from_string(text)).map_err(|_| {
                RobotError::Malformed {
                    origin: origin.into(),
                    reason: "the URDF parser failed".into(),
                }
            })?;
        let robot = parsed.map_err(|e| RobotError::Malformed {
            origin: origin.into(),
            reason: e.to_string(),
        })?;
        Self::from_robot(&robot, origin, spec)
    }

    fn from_robot(robot: &urdf_rs::Robot, origin: &str, spec: &ArmSpec) -> Result<Self> {
        for link in [&spec.base_link, &spec.tool_link] {
            if !robot.links.iter().any(|l| &l.name == link) {
                return Err(RobotError::MissingLink {
                    origin: origin.into(),
                    link: link.clone(),
                });
            }
        }
        let by_child: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        // Walk up from the tool to the base.
        let mut path = Vec::new();
        let mut link = spec.tool_link.as_str();
        while link != spec.base_link {
            let joint = by_child.get(link).ok_or_else(|| RobotError::NoChain {
                origin: origin.into(),
                base: spec.base_link.clone(),
                tool: spec.tool_link.clone(),
            })?;
            path.push(*joint);
            link = joint.parent.link.as_str();
            if path.len() > robot.joints.len() {
                return Err(RobotError::NoChain {
                    origin: origin.into(),
                    base: spec.base_link.clone(),
                    tool: spec.tool_link.clone(),
                });
            }
        }
        path.reverse();

        let mut chain = Vec::new();
        let mut actuated = Vec::new();
        let mut joint_names = Vec::new();
        let mut limits = Vec::new();
        for j in &path {
            let step = joint_step(j, origin)?;
            if step.motion == Motion::Fixed {
                actuated.push(None);
            } else {
                actuated.push(Some(joint_names.len()));
                joint_names.push(j.name.clone());
                limits.push(joint_limit(j, origin)?);
            }
            chain.push(step);
        }
        if joint_names.is_empty() {
            return Err(RobotError::BadJoint {
                origin: origin.into(),
                joint: spec.tool_link.clone(),
                reason: "the chain has no movable joint".into(),
            });
        }

        // Link -> chain frame index; then the off-chain links hanging from chain links.
        let mut frame_of: HashMap<&str, usize> = HashMap::new();
        frame_of.insert(spec.base_link.as_str(), 0);
        for (k, j) in path.iter().enumerate() {
            frame_of.insert(j.child.link.as_str(), k + 1);
        }
        let mut placement: HashMap<String, (usize, Vec<JointStep>)> = frame_of
            .iter()
            .map(|(l, f)| (l.to_string(), (*f, Vec::new())))
            .collect();
        let mut frontier: Vec<String> = frame_of.keys().map(|s| s.to_string()).collect();
        while let Some(parent) = frontier.pop() {
            for j in robot.joints.iter().filter(|j| j.parent.link == parent) {
                if placement.contains_key(&j.child.link) {
                    continue;
                }
                let (frame, mut steps) = placement[&parent].clone();
                steps.push(joint_step(j, origin)?);
                placement.insert(j.child.link.clone(), (frame, steps));
                frontier.push(j.child.link.clone());
            }
        }
        let mut visuals = Vec::new();
        let mut skipped_meshes = 0;
        for l in &robot.links {
            let Some((frame, steps)) = placement.get(&l.name) else {
                continue;
            };
            for v in &l.visual {
                match convert_geometry(&v.geometry) {
                    Some(geometry) => visuals.push(LinkVisual {
                        link: l.name.clone(),
                        frame: *frame,
                        steps: steps.clone(),
                        origin: urdf_pose(&v.origin),
                        geometry,
                        rgb: material_rgb(robot, &v.material),
                    }),
                    None => skipped_meshes += 1,
                }
            }
        }
        let last_actuated = actuated.iter().rposition(Option::is_some).unwrap_or(0);
        let home = match &spec.home {
            Some(h) => {
                if h.len() != joint_names.len() {
                    return Err(RobotError::BadConfiguration {
                        arm: origin.into(),
                        reason: format!(
                            "home has {} values for {} joints",
                            h.len(),
                            joint_names.len()
                        ),
                    });
                }
                h.iter()
                    .zip(&limits)
                    .map(|(q, l)| q.clamp(l.lower, l.upper))
                    .collect()
            }
            None => limits
                .iter()
                .map(|l| {
                    if l.lower.is_finite() && l.upper.is_finite() {
                        0.5 * (l.lower + l.upper)
                    } else {
                        0.0
                    }
                })
                .collect(),
        };
        let name = if spec.name.is_empty() {
            robot.name.clone()
        } else {
            spec.name.clone()
        };
        Ok(UrdfArm {
            name,
            origin: origin.into(),
            chain,
            actuated,
            joint_names,
            limits,
            home,
            visuals,
            end_effector_frame: last_actuated + 1,
            skipped_meshes,
        })
    }

    /// Where the arm was loaded from (a path or a preset name).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Number of actuated joints.
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// Number of mesh visuals skipped (only primitives are rendered).
    pub fn skipped_meshes(&self) -> usize {
        self.skipped_meshes
    }

    fn check_q(&self, q: &[f64]) -> daml_core::Result<()> {
        if q.len() != self.dof() {
            return Err(CoreError::shape(
                format!("{} joint vector", self.name),
                self.dof(),
                q.len(),
            ));
        }
        if let Some(v) = q.iter().find(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite {
                what: format!("{} joint vector", self.name),
                value: *v,
            });
        }
        Ok(())
    }

    /// Poses of every chain frame in the base frame: index 0 is the base, `k + 1` the child
    /// of chain joint `k` (fixed joints included); the last is the tool frame.
    pub fn frames(&self, q: &[f64]) -> daml_core::Result<Vec<Pose>> {
        self.check_q(q)?;
        let mut frames = Vec::with_capacity(self.chain.len() + 1);
        let mut t = Pose::IDENTITY;
        frames.push(t);
        for (step, act) in self.chain.iter().zip(&self.actuated) {
            let value = act.map_or(0.0, |i| q[i]);
            t = t.compose(&step.transform(value));
            frames.push(t);
        }
        Ok(frames)
    }

    fn place_visual(&self, frames: &[Pose], v: &LinkVisual, opening: f64) -> Pose {
        let mut t = frames[v.frame];
        for s in &v.steps {
            let value = s.range.0 + opening * (s.range.1 - s.range.0);
            t = t.compose(&s.transform(value));
        }
        t.compose(&v.origin)
    }

    /// Every primitive visual of the arm posed in the base frame; joints off the chain
    /// (gripper fingers) are set to `opening` in `[0, 1]` of their range.
    pub fn link_shapes(&self, q: &[f64], opening: f64) -> daml_core::Result<Vec<LinkShape>> {
        let frames = self.frames(q)?;
        let opening = opening.clamp(0.0, 1.0);
        Ok(self
            .visuals
            .iter()
            .map(|v| LinkShape {
                link: v.link.clone(),
                pose: self.place_visual(&frames, v, opening),
                geometry: v.geometry,
                rgb: v.rgb,
            })
            .collect())
    }

    /// The visuals that move rigidly with the tool (everything after the last actuated
    /// joint, gripper fingers at `opening`), posed in the tool frame. Independent of `q`.
    pub fn end_effector_shapes(&self, opening: f64) -> Vec<LinkShape> {
        let q = self.home.clone();
        let Ok(frames) = self.frames(&q) else {
            return Vec::new();
        };
        let tool_inv = frames[frames.len() - 1].inverse();
        let opening = opening.clamp(0.0, 1.0);
        self.visuals
            .iter()
            .filter(|v| v.frame >= self.end_effector_frame)
            .map(|v| LinkShape {
                link: v.link.clone(),
                pose: tool_inv.compose(&self.place_visual(&frames, v, opening)),
                geometry: v.geometry,
                rgb: v.rgb,
            })
            .collect()
    }

    /// The visuals of the moving arm before the tool (links between the first and the last
    /// actuated joint), posed in the base frame: what a renderer draws as the arm.
    pub fn arm_shapes(&self, q: &[f64]) -> daml_core::Result<Vec<LinkShape>> {
        let frames = self.frames(q)?;
        Ok(self
            .visuals
            .iter()
            .filter(|v| v.frame < self.end_effector_frame)
            .map(|v| LinkShape {
                link: v.link.clone(),
                pose: self.place_visual(&frames, v, 0.0),
                geometry: v.geometry,
                rgb: v.rgb,
            })
            .collect())
    }
}

fn joint_step(j: &urdf_rs::Joint, origin: &str) -> Result<JointStep> {
    let motion = match j.joint_type {
        urdf_rs::JointType::Fixed => Motion::Fixed,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Motion::Revolute,
        urdf_rs::JointType::Prismatic => Motion::Prismatic,
        ref other => {
            return Err(RobotError::UnsupportedJoint {
                origin: origin.into(),
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            })
        }
    };
    let a = vec3(&j.axis.xyz);
    let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if motion != Motion::Fixed && !(norm > 1e-9 && norm.is_finite()) {
        return Err(RobotError::BadJoint {
            origin: origin.into(),
            joint: j.name.clone(),
            reason: "zero or non-finite axis".into(),
        });
    }
    let axis = if norm > 1e-9 {
        [a[0] / norm, a[1] / norm, a[2] / norm]
    } else {
        [1.0, 0.0, 0.0]
    };
    let range = if j.joint_type == urdf_rs::JointType::Continuous {
        (0.0, 0.0)
    } else {
        (j.limit.lower, j.limit.upper)
    };
    let o = urdf_pose(&j.origin);
    if o.translation
        .iter()
        .chain(o.rotation.iter().flatten())
        .any(|v| !v.is_finite())
    {
        return Err(RobotError::BadJoint {
            origin: origin.into(),
            joint: j.name.clone(),
            reason: "non-finite origin".into(),
        });
    }
    Ok(JointStep {
        origin: o,
        motion,
        axis,
        range,
    })
}

fn joint_limit(j: &urdf_rs::Joint, origin: &str) -> Result<JointLimit> {
    let bad = |reason: &str| RobotError::BadJoint {
        origin: origin.into(),
        joint: j.name.clone(),
        reason: reason.into(),
    };
    if !(j.limit.velocity > 0.0 && j.limit.velocity.is_finite()) {
        return Err(bad("velocity limit must be positive"));
    }
    let (lower, upper) = if j.joint_type == urdf_rs::JointType::Continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        if j.limit
            .lower
            .partial_cmp(&j.limit.upper)
            .is_none_or(|o| o == std::cmp::Ordering::Greater)
        {
            return Err(bad("lower limit above upper limit"));
        }
        (j.limit.lower, j.limit.upper)
    };
    Ok(JointLimit {
        lower,
        upper,
        velocity: j.limit.velocity,
    })
}

impl Embodiment for UrdfArm {
    fn name(&self) -> &str {
        &self.name
    }

    fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    fn joint_limits(&self) -> &[JointLimit] {
        &self.limits
    }

    fn home_configuration(&self) -> Vec<f64> {
        self.home.clone()
    }

    fn forward_kinematics(&self, q: &[f64]) -> daml_core::Result<Pose> {
        let frames = self.frames(q)?;
        Ok(frames[frames.len() - 1])
    }

    fn jacobian(&self, q: &[f64]) -> daml_core::Result<Vec<[f64; 6]>> {
        self.check_q(q)?;
        let mut cols = Vec::with_capacity(self.dof());
        let mut t = Pose::IDENTITY;
        let mut axes = Vec::with_capacity(self.dof());
        for (step, act) in self.chain.iter().zip(&self.actuated) {
            let value = act.map_or(0.0, |i| q[i]);
            let joint_frame = t.compose(&step.origin);
            if act.is_some() {
                axes.push((
                    step.motion,
                    joint_frame.rotate(step.axis),
                    joint_frame.translation,
                ));
            }
            t = t.compose(&step.transform(value));
        }
        let p = t.translation;
        for (motion, z, o) in axes {
            let col = match motion {
                Motion::Revolute => {
                    let r = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
                    let v = [
                        z[1] * r[2] - z[2] * r[1],
                        z[2] * r[0] - z[0] * r[2],
                        z[0] * r[1] - z[1] * r[0],
                    ];
                    [v[0], v[1], v[2], z[0], z[1], z[2]]
                }
                _ => [z[0], z[1], z[2], 0.0, 0.0, 0.0],
            };
            cols.push(col);
        }
        Ok(cols)
    }
}
