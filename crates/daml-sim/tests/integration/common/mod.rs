//! Actors shared by the scene tests.

use daml_sim::{demonstrator, ActorSpec};

/// The PR2 with its own arm.
pub fn robot() -> ActorSpec {
    ActorSpec::Robot {
        name: "pr2".into(),
        arm: None,
    }
}

/// Demonstrator `id` in a PR2 scene.
pub fn human(id: u32) -> ActorSpec {
    ActorSpec::Human {
        demonstrator: demonstrator(id),
        robot: "pr2".into(),
    }
}
