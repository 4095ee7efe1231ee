//! Pushing: push the target past or within 5 cm of the robot's resting left gripper, not the
//! distractor.

use daml_data::Domain as DataDomain;
use daml_render::{Material, Placement, SceneObject, Shape};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::demonstrators::Demonstrator;
use crate::expert::{Phase, SceneExpert};
use crate::layout::{Layout, SceneLayout};
use crate::objects::ObjectSet;
use crate::outcome::{Outcome, OutcomeKind, SceneOutcome};
use crate::scene::Scene;
use crate::task::{SceneTask, TaskSpec};
use crate::view::SceneView;
use crate::world::World;
use crate::Result;

/// y of the robot's resting left forearm and gripper, the pushing goal.
pub const LEFT_GRIPPER_Y: f64 = 0.27;
/// Radius of the left forearm capsule.
pub const LEFT_GRIPPER_RADIUS: f64 = 0.03;
/// Pushing succeeds when the target's edge is within this distance of the left gripper.
pub const PUSH_GOAL_DISTANCE: f64 = 0.05;

/// The pushing scene.
#[derive(Debug, Clone, Copy, Default)]
pub struct Pushing;

impl Scene for Pushing {
    fn name(&self) -> &'static str {
        "pushing"
    }

    fn episode_steps(&self) -> usize {
        60
    }

    fn human_domains(&self) -> Vec<DataDomain> {
        vec![DataDomain::HumanSameView, DataDomain::HumanOtherRoom]
    }
}

impl SceneTask for Pushing {
    fn objects_per_task(&self) -> usize {
        2
    }

    fn default_object_set(&self) -> ObjectSet {
        ObjectSet::Pushing
    }
}

impl SceneLayout for Pushing {
    /// The resting left arm, then the two objects in the two lanes (which lane the target
    /// takes is drawn), a little behind the start.
    fn lay_out(
        &self,
        task: &TaskSpec,
        rng: &mut ChaCha8Rng,
        layout: &mut Layout<'_>,
    ) -> Result<()> {
        layout.add_fixture(
            ColliderBuilder::capsule_x(0.22, LEFT_GRIPPER_RADIUS as f32)
                .translation(Vector::new(
                    0.53,
                    LEFT_GRIPPER_Y as f32,
                    LEFT_GRIPPER_RADIUS as f32,
                ))
                .friction(0.5),
        );
        let lanes = if rng.random_bool(0.5) {
            [0.4, 0.58]
        } else {
            [0.58, 0.4]
        };
        for (i, spec) in task.objects().into_iter().enumerate() {
            let pos = [
                lanes[i % 2] + rng.random_range(-0.02..0.02),
                rng.random_range(-0.14..-0.08),
            ];
            layout.place_object(spec, pos, rng.random_range(-0.3..0.3));
        }
        Ok(())
    }

    fn start_position(&self, human: bool) -> [f64; 3] {
        if human {
            [0.6, -0.25, 0.22]
        } else {
            [0.5, -0.28, 0.14]
        }
    }

    fn start_opening(&self, human: bool) -> f64 {
        if human {
            1.0
        } else {
            0.0
        }
    }

    fn solid_hand(&self) -> bool {
        true
    }
}

impl SceneView for Pushing {
    /// The resting left forearm and its gripper.
    fn props(&self) -> Vec<SceneObject> {
        let x_axis = Placement {
            translation: [0.53, LEFT_GRIPPER_Y as f32, LEFT_GRIPPER_RADIUS as f32],
            rotation: [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]],
        };
        vec![
            SceneObject {
                shape: Shape::Capsule {
                    radius: LEFT_GRIPPER_RADIUS as f32,
                    half_length: 0.22,
                },
                placement: x_axis,
                material: Material::solid([0.78, 0.78, 0.8]),
            },
            SceneObject {
                shape: Shape::Cuboid {
                    half_extents: [0.045, 0.035, 0.025],
                },
                placement: Placement::at([0.8, LEFT_GRIPPER_Y as f32, 0.025]),
                material: Material::solid([0.25, 0.25, 0.27]),
            },
        ]
    }
}

impl SceneExpert for Pushing {
    /// Above and behind the target, down, push it toward the left gripper until its edge is
    /// about 1 cm away, back off.
    fn phase(
        &self,
        world: &World,
        tool: [f64; 3],
        human: Option<&Demonstrator>,
        index: usize,
    ) -> Option<Phase> {
        let o = world.object_pose(0).translation;
        let w = world.object_spec(0).shape.half_width_y();
        let (face, z) = match human {
            Some(d) => (
                d.arm.hand_thickness / 2.0 + 0.004,
                d.arm.hand_width / 2.0 + 0.012,
            ),
            None => (0.012, 0.035),
        };
        let behind = o[1] - w - face - 0.06;
        // A human hand is long: push with its palm end so the fingers stay clear of the other
        // lane.
        let x = if human.is_some() { o[0] + 0.04 } else { o[0] };
        match index {
            0 => Some(Phase::new([x, behind, z + 0.07], None, 0.2, 0.02)),
            1 => Some(Phase::new([x, behind, z], None, 0.15, 0.012)),
            2 => {
                let mut p = Phase::new([x, o[1] - w - face + 0.04, z], None, 0.12, 0.0);
                p.done = world.gap_to_left_gripper(0) < 0.012;
                Some(p)
            }
            3 => Some(Phase {
                hold: usize::MAX,
                ..Phase::new([tool[0], o[1] - w - 0.08, z + 0.09], None, 0.15, 0.02)
            }),
            _ => None,
        }
    }

    fn human_sways(&self) -> bool {
        true
    }
}

impl SceneOutcome for Pushing {
    /// Success: the target at the left gripper and the distractor not. Misidentified: the
    /// distractor at the gripper, moved more than 3 cm or chosen first. Else a control
    /// failure.
    fn outcome(&self, world: &World) -> Outcome {
        let moved = |i: usize| world.moved(i);
        let two = world.object_count() > 1;
        let target_in = !world.fell_off(0) && world.gap_to_left_gripper(0) <= PUSH_GOAL_DISTANCE;
        let distractor_in =
            two && !world.fell_off(1) && world.gap_to_left_gripper(1) <= PUSH_GOAL_DISTANCE;
        let distractor_moved = two && moved(1) > 0.03;
        let (kind, reason) = if target_in && !distractor_in {
            (
                OutcomeKind::Success,
                "target pushed to the left gripper".to_string(),
            )
        } else if distractor_in || distractor_moved || world.chosen() == Some(1) {
            // Evidence that the distractor was chosen; hovering near it is not.
            (
                OutcomeKind::MisidentifiedTask,
                if world.fell_off(1) {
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
                if world.chosen().is_none() {
                    "no object moved".to_string()
                } else if world.fell_off(0) {
                    "target pushed off the table".to_string()
                } else {
                    format!(
                        "target {:.3} m short of the goal",
                        world.gap_to_left_gripper(0) - PUSH_GOAL_DISTANCE
                    )
                },
            )
        };
        Outcome { kind, reason }
    }
}

impl World {
    /// Distance from object `i`'s edge (toward +y) to the left gripper (pushing).
    pub fn gap_to_left_gripper(&self, i: usize) -> f64 {
        let p = self.object_pose(i).translation;
        (LEFT_GRIPPER_Y - LEFT_GRIPPER_RADIUS) - (p[1] + self.object_spec(i).shape.half_width_y())
    }
}
