//! Episode outcomes: success, or a failure split into misidentified task (went for or moved a
//! distractor) and control failure (right object, task not done), as Table 2 reports.

use serde::{Deserialize, Serialize};

use crate::world::World;

/// How a scene judges an episode.
pub trait SceneOutcome {
    /// The outcome of the episode so far, with its reason.
    fn outcome(&self, world: &World) -> Outcome;

    /// Whether the task's goal region holds the target now; counted once per control step
    /// into [`World::steps_in_goal`] (sim-push).
    fn in_goal(&self, _world: &World) -> bool {
        false
    }

    /// Planar displacement from its start beyond which an object counts as chosen by the
    /// actor in a scene whose targets are objects ([`World::chosen`]; default
    /// [`crate::world::CHOSEN_DISPLACEMENT`], 1 cm).
    fn chosen_displacement(&self) -> f64 {
        crate::world::CHOSEN_DISPLACEMENT
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutcomeKind {
    /// The task was done.
    Success,
    /// The actor went for or moved a distractor (the task was misidentified).
    MisidentifiedTask,
    /// The right object was addressed but the task was not done.
    ControlFailure,
}

/// The outcome of an episode with a short reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Outcome {
    /// Which of the three.
    pub kind: OutcomeKind,
    /// What was measured, in words.
    pub reason: String,
}

impl Outcome {
    /// Whether the episode succeeded.
    pub fn success(&self) -> bool {
        self.kind == OutcomeKind::Success
    }
}

/// Counts of outcomes over many episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutcomeCounts {
    /// Episodes counted.
    pub episodes: usize,
    /// Successes.
    pub success: usize,
    /// Failures from task identification.
    pub misidentified_task: usize,
    /// Failures from control.
    pub control_failure: usize,
}

impl OutcomeCounts {
    /// Adds one outcome.
    pub fn add(&mut self, o: &Outcome) {
        self.episodes += 1;
        match o.kind {
            OutcomeKind::Success => self.success += 1,
            OutcomeKind::MisidentifiedTask => self.misidentified_task += 1,
            OutcomeKind::ControlFailure => self.control_failure += 1,
        }
    }

    /// Fraction of successes (0 when empty).
    pub fn success_rate(&self) -> f64 {
        if self.episodes == 0 {
            0.0
        } else {
            self.success as f64 / self.episodes as f64
        }
    }
}
