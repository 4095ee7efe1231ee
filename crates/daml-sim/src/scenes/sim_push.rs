//! Sim-push (Table 3): a 7-DoF arm pushes the target onto a fixed goal among one distractor,
//! with joint-velocity actions; robot demonstrations only.

use daml_data::Domain as DataDomain;
use daml_render::{Camera, Material, Placement, SceneObject, Shape};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::demonstrators::Demonstrator;
use crate::expert::{Phase, SceneExpert};
use crate::layout::{Layout, SceneLayout};
use crate::math::{add, norm, planar_distance, scale, sub};
use crate::objects::ObjectSet;
use crate::outcome::{Outcome, OutcomeKind, SceneOutcome};
use crate::scene::{Control, Scene, StateLayout};
use crate::task::{SceneTask, TaskSpec};
use crate::view::SceneView;
use crate::world::World;
use crate::Result;

/// The sim-push goal position on the table.
pub const SIM_PUSH_GOAL: [f64; 3] = [0.4, 0.2, 0.0];
/// Sim-push success: squared planar distance below this (the MIL benchmark's 0.017).
pub const SIM_PUSH_GOAL_SQ: f64 = 0.017;
/// Sim-push success: steps inside the goal region needed.
pub const SIM_PUSH_GOAL_STEPS: usize = 10;
/// Sim-push: an object moved this far (planar, from its start) counts as chosen
/// ([`World::chosen`]); also the distance a distractor must move for a misidentified task.
pub const SIM_PUSH_CHOSEN_DISPLACEMENT: f64 = 0.03;

/// The sim-push scene.
#[derive(Debug, Clone, Copy, Default)]
pub struct SimPush;

impl Scene for SimPush {
    fn name(&self) -> &'static str {
        "sim-push"
    }

    fn episode_steps(&self) -> usize {
        100
    }

    fn control(&self) -> Control {
        Control::JointVelocities
    }

    /// The 7 joint angles and 7 joint velocities before the gripper points (23).
    fn state_layout(&self) -> StateLayout {
        StateLayout {
            joints: 7,
            opening: false,
        }
    }

    fn robot_only(&self) -> bool {
        true
    }

    fn human_domains(&self) -> Vec<DataDomain> {
        Vec::new()
    }
}

impl SceneTask for SimPush {
    fn objects_per_task(&self) -> usize {
        2
    }

    fn textured(&self) -> bool {
        true
    }

    fn default_object_set(&self) -> ObjectSet {
        ObjectSet::SimPush
    }
}

impl SceneLayout for SimPush {
    /// The objects anywhere in the start region, at least 13 cm apart.
    fn lay_out(
        &self,
        task: &TaskSpec,
        rng: &mut ChaCha8Rng,
        layout: &mut Layout<'_>,
    ) -> Result<()> {
        let mut placed: Vec<[f64; 2]> = Vec::new();
        for spec in task.objects() {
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
            layout.place_object(spec, pos, rng.random_range(-0.5..0.5));
        }
        Ok(())
    }

    fn start_position(&self, _human: bool) -> [f64; 3] {
        [0.4, -0.25, 0.12]
    }

    fn solid_hand(&self) -> bool {
        true
    }
}

impl SceneView for SimPush {
    /// Above and behind the arm's base, looking at the table.
    fn camera(&self) -> Option<Camera> {
        Some(Camera {
            eye: [0.05, -0.05, 0.95],
            target: [0.55, 0.02, 0.0],
            up: [0.0, 0.0, 1.0],
            fov_y_deg: 45.0,
            near: 0.1,
            far: 3.0,
        })
    }

    /// The goal marker.
    fn props(&self) -> Vec<SceneObject> {
        let g = SIM_PUSH_GOAL;
        vec![SceneObject {
            shape: Shape::Cylinder {
                radius: 0.05,
                half_length: 0.002,
            },
            placement: Placement::at([g[0] as f32, g[1] as f32, 0.002]),
            material: Material::solid([0.9, 0.9, 0.9]),
        }]
    }
}

impl SceneExpert for SimPush {
    /// Behind the target on the line to the goal, down, push it to within 2 cm of the goal,
    /// back off.
    fn phase(
        &self,
        world: &World,
        tool: [f64; 3],
        _human: Option<&Demonstrator>,
        index: usize,
    ) -> Option<Phase> {
        let o = world.object_pose(0).translation;
        let r = world.object_spec(0).shape.footprint_radius();
        let d = sub(SIM_PUSH_GOAL, [o[0], o[1], SIM_PUSH_GOAL[2]]);
        let n = norm(d).max(1e-6);
        let dir = [d[0] / n, d[1] / n, 0.0];
        let behind = |k: f64, z: f64| [o[0] - dir[0] * k, o[1] - dir[1] * k, z];
        match index {
            0 => Some(Phase::new(behind(r + 0.08, 0.1), None, 0.2, 0.02)),
            1 => Some(Phase::new(behind(r + 0.08, 0.03), None, 0.15, 0.012)),
            2 => {
                let mut p = Phase::new(
                    add(behind(r + 0.015, 0.03), scale(dir, 0.04)),
                    None,
                    0.12,
                    0.0,
                );
                p.done = planar_distance(o, SIM_PUSH_GOAL) < 0.02;
                Some(p)
            }
            3 => Some(Phase {
                hold: usize::MAX,
                ..Phase::new(
                    [tool[0] - dir[0] * 0.05, tool[1] - dir[1] * 0.05, 0.1],
                    None,
                    0.1,
                    0.02,
                )
            }),
            _ => None,
        }
    }
}

impl SceneOutcome for SimPush {
    /// Success: the target in the goal region for [`SIM_PUSH_GOAL_STEPS`] steps.
    /// Misidentified: the distractor moved more than 3 cm and more than the target.
    fn outcome(&self, world: &World) -> Outcome {
        let moved = |i: usize| world.moved(i);
        let steps = world.steps_in_goal();
        let (kind, reason) = if steps >= SIM_PUSH_GOAL_STEPS {
            (
                OutcomeKind::Success,
                format!("target in the goal region for {steps} steps"),
            )
        } else if world.object_count() > 1
            && moved(1) > SIM_PUSH_CHOSEN_DISPLACEMENT
            && moved(1) > moved(0)
        {
            (
                OutcomeKind::MisidentifiedTask,
                if world.fell_off(1) {
                    "distractor pushed off the table".to_string()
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
                    format!("target in the goal region for {steps} steps")
                },
            )
        };
        Outcome { kind, reason }
    }

    /// 3 cm, the distance of the scene's misidentification rule, so that an episode is
    /// never "distractor chosen first" for a nudge that the outcome does not count as going
    /// for the distractor. On the expert's episodes it chooses as 1 cm does (the scenes test
    /// `the_sim_push_expert_mostly_chooses_the_target_first`).
    fn chosen_displacement(&self) -> f64 {
        SIM_PUSH_CHOSEN_DISPLACEMENT
    }

    /// The target's centre within `sqrt(SIM_PUSH_GOAL_SQ)` of the goal (planar).
    fn in_goal(&self, world: &World) -> bool {
        let p = world.object_pose(0).translation;
        let sq = (p[0] - SIM_PUSH_GOAL[0]).powi(2) + (p[1] - SIM_PUSH_GOAL[1]).powi(2);
        sq < SIM_PUSH_GOAL_SQ
    }
}
