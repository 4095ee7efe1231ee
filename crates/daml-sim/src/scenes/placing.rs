//! Placing: drop the held object into the target container among two distractors.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::containers::{container_outcome, item_spec, lay_out_containers};
use crate::demonstrators::Demonstrator;
use crate::expert::{Phase, SceneExpert};
use crate::layout::{Layout, SceneLayout};
use crate::objects::ObjectSet;
use crate::outcome::{Outcome, SceneOutcome};
use crate::scene::Scene;
use crate::task::{SceneTask, Targets, TaskSpec};
use crate::view::SceneView;
use crate::world::World;
use crate::Result;

/// The placing scene.
#[derive(Debug, Clone, Copy, Default)]
pub struct Placing;

impl Scene for Placing {
    fn name(&self) -> &'static str {
        "placing"
    }

    fn episode_steps(&self) -> usize {
        40
    }

    fn has_gripper_action(&self) -> bool {
        true
    }
}

impl SceneTask for Placing {
    fn objects_per_task(&self) -> usize {
        3
    }

    fn targets(&self) -> Targets {
        Targets::Containers
    }

    fn default_object_set(&self) -> ObjectSet {
        ObjectSet::Placing
    }

    fn kinesthetic_object_set(&self) -> ObjectSet {
        ObjectSet::SawyerPlacing
    }
}

impl SceneLayout for Placing {
    /// The containers around x = 0.52, the item (held from the start) at the start pose.
    fn lay_out(
        &self,
        task: &TaskSpec,
        rng: &mut ChaCha8Rng,
        layout: &mut Layout<'_>,
    ) -> Result<()> {
        lay_out_containers(task, 0.52, rng, layout);
        let item = item_spec(task)?;
        layout.place_object(item, [0.35, 0.0], rng.random_range(-0.4..0.4));
        Ok(())
    }

    fn start_position(&self, human: bool) -> [f64; 3] {
        if human {
            [0.6, 0.05, 0.22]
        } else {
            [0.38, 0.0, 0.2]
        }
    }

    fn start_opening(&self, _human: bool) -> f64 {
        0.25
    }

    fn starts_holding(&self) -> bool {
        true
    }
}

impl SceneView for Placing {}

impl SceneExpert for Placing {
    /// Over the target container, down to just above its walls, open, lift.
    fn phase(
        &self,
        world: &World,
        _tool: [f64; 3],
        _human: Option<&Demonstrator>,
        index: usize,
    ) -> Option<Phase> {
        let (c, spec) = world.container(0);
        let h = world.object_spec(0).shape.half_height();
        let g = |pos, close, speed, tol| Phase::new(pos, Some(close), speed, tol).for_grip();
        let drop = [c[0], c[1], spec.wall_height + h + 0.025];
        match index {
            0 => Some(g([c[0], c[1], 0.2], true, 0.2, 0.015)),
            1 => Some(g(drop, true, 0.15, 0.01)),
            2 => Some(Phase {
                hold: 4,
                ..g(drop, false, 0.1, 1.0)
            }),
            3 => Some(Phase {
                hold: usize::MAX,
                ..g([c[0], c[1], 0.22], false, 0.15, 0.02)
            }),
            _ => None,
        }
    }
}

impl SceneOutcome for Placing {
    fn outcome(&self, world: &World) -> Outcome {
        container_outcome(world, false)
    }
}
