//! Pick-and-place (RGB-D): pick the object and place it into the target container among two
//! distractors.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::containers::{container_outcome, item_spec, lay_out_containers};
use crate::demonstrators::Demonstrator;
use crate::expert::{Phase, SceneExpert};
use crate::layout::{Layout, SceneLayout};
use crate::objects::ObjectSet;
use crate::outcome::{Outcome, SceneOutcome};
use crate::scene::{Scene, StateLayout};
use crate::task::{SceneTask, Targets, TaskSpec};
use crate::view::SceneView;
use crate::world::World;
use crate::Result;

/// Pick-and-place: the grip point must be this close to the item's centre for the closing
/// fingers to catch it.
pub const GRASP_RADIUS: f64 = 0.035;

/// Pick-and-place: an item that has moved this far on the table when the gripper first
/// closes was pushed there by the open fingers (the failure "the open gripper knocked it
/// away", not "closed away from it").
pub const KNOCKED_AWAY: f64 = 0.02;

/// The pick-and-place scene.
#[derive(Debug, Clone, Copy, Default)]
pub struct PickPlace;

impl Scene for PickPlace {
    fn name(&self) -> &'static str {
        "pick-place"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["pick-and-place"]
    }

    fn episode_steps(&self) -> usize {
        90
    }

    fn has_gripper_action(&self) -> bool {
        true
    }

    /// The gripper points and the gripper's opening (10; see
    /// [`SceneKind::state_dim`](crate::SceneKind::state_dim)).
    fn state_layout(&self) -> StateLayout {
        StateLayout {
            joints: 0,
            opening: true,
        }
    }
}

impl SceneTask for PickPlace {
    fn objects_per_task(&self) -> usize {
        3
    }

    fn targets(&self) -> Targets {
        Targets::Containers
    }

    fn default_object_set(&self) -> ObjectSet {
        ObjectSet::PickPlace
    }
}

impl SceneLayout for PickPlace {
    /// The containers around x = 0.56, the item on the table in front of them.
    fn lay_out(
        &self,
        task: &TaskSpec,
        rng: &mut ChaCha8Rng,
        layout: &mut Layout<'_>,
    ) -> Result<()> {
        lay_out_containers(task, 0.56, rng, layout);
        let item = item_spec(task)?;
        let pos = [
            0.36 + rng.random_range(-0.02..0.02),
            rng.random_range(-0.22..0.22),
        ];
        layout.place_object(item, pos, rng.random_range(-0.4..0.4));
        Ok(())
    }

    fn start_position(&self, human: bool) -> [f64; 3] {
        if human {
            [0.6, 0.05, 0.22]
        } else {
            [0.36, 0.0, 0.2]
        }
    }

    fn start_opening(&self, _human: bool) -> f64 {
        1.0
    }

    fn grasps_between_fingers(&self) -> bool {
        true
    }
}

impl SceneView for PickPlace {
    fn has_depth(&self) -> bool {
        true
    }
}

impl SceneExpert for PickPlace {
    /// Above the item, down, close, lift, over the target container, down to just above its
    /// walls, open, lift.
    fn phase(
        &self,
        world: &World,
        _tool: [f64; 3],
        _human: Option<&Demonstrator>,
        index: usize,
    ) -> Option<Phase> {
        let (c, spec) = world.container(0);
        let h = world.object_spec(0).shape.half_height();
        // While held, the item sits at the grip point, so it is always the reference.
        let item = world.object_pose(0).translation;
        let grip_z = item[2].max(0.03);
        let g = |pos, close, speed, tol| Phase::new(pos, Some(close), speed, tol).for_grip();
        let drop = [c[0], c[1], spec.wall_height + h + 0.03];
        match index {
            0 => Some(g([item[0], item[1], 0.16], false, 0.2, 0.015)),
            1 => Some(g([item[0], item[1], grip_z], false, 0.12, 0.006)),
            2 => Some(Phase {
                hold: 3,
                ..g([item[0], item[1], grip_z], true, 0.05, 1.0)
            }),
            3 => Some(g([item[0], item[1], 0.18], true, 0.15, 0.03)),
            4 => Some(Phase {
                lifts: true,
                ..g([c[0], c[1], 0.18], true, 0.2, 0.015)
            }),
            5 => Some(g(drop, true, 0.15, 0.01)),
            6 => Some(Phase {
                hold: 4,
                ..g(drop, false, 0.1, 1.0)
            }),
            7 => Some(Phase {
                hold: usize::MAX,
                ..g([c[0], c[1], 0.22], false, 0.15, 0.02)
            }),
            _ => None,
        }
    }
}

impl SceneOutcome for PickPlace {
    fn outcome(&self, world: &World) -> Outcome {
        container_outcome(world, true)
    }
}
