//! What placing and pick-and-place share: three containers in shuffled slots, the item, and
//! the outcome of where the item ended.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::layout::Layout;
use crate::objects::{object_spec, ObjectSpec};
use crate::outcome::{Outcome, OutcomeKind};
use crate::task::TaskSpec;
use crate::world::{World, KNOCKED_AWAY};
use crate::{Result, SimError};

/// Places the task's containers in three slots 20 cm apart along y (shuffled), around
/// `x`, each jittered.
pub(super) fn lay_out_containers(
    task: &TaskSpec,
    x: f64,
    rng: &mut ChaCha8Rng,
    layout: &mut Layout<'_>,
) {
    let mut slots = [-0.2, 0.0, 0.2];
    for i in (1..3).rev() {
        slots.swap(i, rng.random_range(0..=i));
    }
    for (spec, y) in task.containers().into_iter().zip(slots) {
        let centre = [
            x + rng.random_range(-0.03..0.03),
            y + rng.random_range(-0.02..0.02),
        ];
        layout.place_container(spec, centre);
    }
}

/// The task's item, an error for a task without one.
pub(super) fn item_spec(task: &TaskSpec) -> Result<ObjectSpec> {
    let id = task.item.ok_or_else(|| {
        SimError::Unsupported(format!("{} task without an item", task.scene.name()))
    })?;
    Ok(object_spec(id))
}

/// Success: the item in the target container. Misidentified: in a distractor, or released
/// over one. Else a control failure; with `picks`, one that never picked the item up says
/// why.
pub(super) fn container_outcome(world: &World, picks: bool) -> Outcome {
    let p = world.object_pose(0).translation;
    let in_container = if world.is_holding() {
        None
    } else {
        world.container_at(p)
    };
    let released_over = world
        .release_point
        .and_then(|r| world.container_at([r[0], r[1], 0.0]));
    let (kind, reason) = match (in_container, released_over) {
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
            if world.is_holding() {
                "object still held".into()
            } else if picks && world.contact_pose().is_none() {
                if world
                    .first_close()
                    .is_some_and(|c| c.item_moved > KNOCKED_AWAY)
                {
                    "object never picked up: the open gripper knocked it away".into()
                } else if world.ever_closed {
                    "object never picked up: the gripper closed away from it".into()
                } else {
                    "object never picked up: the gripper never closed".into()
                }
            } else {
                "object missed the containers".into()
            },
        ),
    };
    Outcome { kind, reason }
}
