//! Scene conformance: every registered scene (`SceneKind::ALL`) keeps the contract the rest of
//! the workspace relies on. A new scene is covered by adding it to `SceneKind::ALL`.
//!
//! For each scene: its identifier round-trips (name, serde, parse, aliases); its tasks hold
//! what its targets say; it builds for a robot and, where allowed, a human actor (and refuses
//! the actors it does not allow); observations have the declared shapes; the expert succeeds
//! on a few seeds; an idle episode fails with a reason.

use daml_core::Action;
use daml_sim::*;

use crate::common;

use common::{human, robot};

fn task(kind: SceneKind, seed: u64) -> TaskSpec {
    sample_task(kind, kind.default_object_set(), Split::Train, seed).unwrap()
}

fn world(kind: SceneKind, domain: Domain, actor: ActorSpec, seed: u64) -> World {
    World::new(
        &task(kind, seed),
        domain,
        actor,
        &SimConfig::default(),
        seed,
    )
    .unwrap()
}

#[test]
fn every_scene_is_registered_under_its_serialised_name() {
    for kind in SceneKind::ALL {
        let scene = kind.scene();
        assert_eq!(scene.name(), kind.name());
        assert_eq!(
            serde_json::to_string(&kind).unwrap(),
            format!("\"{}\"", kind.name())
        );
        assert_eq!(
            serde_json::from_str::<SceneKind>(&format!("\"{}\"", kind.name())).unwrap(),
            kind
        );
        assert_eq!(SceneKind::parse(kind.name()).unwrap(), kind);
        for alias in scene.aliases() {
            assert_eq!(SceneKind::parse(alias).unwrap(), kind, "alias {alias}");
        }
        let others = SceneKind::ALL.iter().filter(|k| **k != kind);
        for other in others {
            assert_ne!(
                other.name(),
                kind.name(),
                "two scenes named {}",
                kind.name()
            );
        }
    }
    assert!(matches!(
        SceneKind::parse("juggling"),
        Err(SimError::UnknownName { .. })
    ));
}

#[test]
fn every_scene_declares_consistent_shapes_and_tasks() {
    for kind in SceneKind::ALL {
        let scene = kind.scene();
        let name = kind.name();
        assert_eq!(kind.action_dim(), scene.control().dim(), "{name}");
        assert_eq!(kind.state_dim(), scene.state_layout().dim(), "{name}");
        assert!(kind.episode_steps() > 0, "{name}");
        let n = kind.objects_per_task();
        assert!(n >= 2, "{name}: a target and at least one distractor");
        for seed in 0..3 {
            let t = task(kind, seed);
            assert_eq!(t.scene, kind);
            assert_eq!(1 + t.distractors.len(), n, "{name}");
            assert_eq!(
                t.item.is_some(),
                scene.targets() == Targets::Containers,
                "{name}: an item exactly where the targets are containers"
            );
            let textures = if scene.textured() { n } else { 0 };
            assert_eq!(t.textures.len(), textures, "{name}");
            assert_eq!(t, task(kind, seed), "{name}: task draw is deterministic");
        }
    }
}

#[test]
fn every_scene_builds_for_the_actors_it_allows_and_refuses_the_others() {
    for kind in SceneKind::ALL {
        let scene = kind.scene();
        let name = kind.name();
        let t = task(kind, 1);
        let config = SimConfig::default();
        let mut domains = vec![(Domain::Robot, robot())];
        let humans = [
            (Domain::HumanSameView, human(1)),
            (Domain::HumanOtherRoom { background: 2 }, human(2)),
        ];
        if scene.robot_only() {
            for (domain, actor) in humans {
                assert!(
                    matches!(
                        World::new(&t, domain, actor, &config, 1),
                        Err(SimError::Unsupported(_))
                    ),
                    "{name} is robot-only"
                );
            }
            let kinesthetic = ActorSpec::Kinesthetic {
                name: "sawyer".into(),
                demonstrator: demonstrator(0),
            };
            assert!(World::new(&t, Domain::Robot, kinesthetic, &config, 1).is_err());
            assert!(scene.human_domains().is_empty(), "{name}");
        } else {
            domains.extend(humans);
        }
        for (domain, actor) in domains {
            let w = World::new(&t, domain, actor, &config, 1).unwrap();
            match scene.targets() {
                Targets::Objects => {
                    assert_eq!(w.object_count(), kind.objects_per_task(), "{name}");
                    assert_eq!(w.container_count(), 0, "{name}");
                }
                Targets::Containers => {
                    assert_eq!(w.object_count(), 1, "{name}: the item");
                    assert_eq!(w.container_count(), kind.objects_per_task(), "{name}");
                }
            }
            assert_eq!(w.is_holding(), scene.starts_holding(), "{name}");
            let obs = w.observe().unwrap();
            let res = config.resolution;
            assert_eq!(obs.rgb.len(), 3 * res.width * res.height, "{name}");
            assert_eq!(obs.depth.is_some(), kind.has_depth(), "{name}");
            assert_eq!(obs.state.len(), kind.state_dim(), "{name}");
        }
    }
}

#[test]
fn every_scene_expert_succeeds_on_a_few_seeds() {
    for kind in SceneKind::ALL {
        let name = kind.name();
        let mut actors = vec![(Domain::Robot, robot())];
        if !kind.scene().robot_only() {
            actors.push((Domain::HumanSameView, human(3)));
        }
        for (domain, actor) in actors {
            for seed in [21, 22, 23] {
                let mut w = world(kind, domain, actor.clone(), seed);
                let outcome = run_expert(&mut w).unwrap();
                assert!(
                    outcome.success(),
                    "{name} {domain:?} seed {seed}: {outcome:?}"
                );
                assert!(!outcome.reason.is_empty(), "{name}: a success says why");
                // Something was chosen (not always the target: in sim-push the arm can nudge
                // the distractor first on its way, seed 21).
                assert!(w.chosen().is_some(), "{name} {domain:?} seed {seed}");
            }
        }
    }
}

#[test]
fn every_scene_fails_an_idle_episode_with_a_reason() {
    for kind in SceneKind::ALL {
        let mut w = world(kind, Domain::Robot, robot(), 4);
        let dim = kind.action_dim();
        let mut idle = |_: &Observation| -> Result<Action> {
            Ok(Action {
                command: vec![0.0; dim],
                gripper_close: None,
                poses: Vec::new(),
            })
        };
        let r = rollout(&mut w, &mut idle, false).unwrap();
        assert_eq!(r.steps, kind.episode_steps());
        assert_eq!(
            r.outcome.kind,
            OutcomeKind::ControlFailure,
            "{}: {:?}",
            kind.name(),
            r.outcome
        );
        assert!(!r.outcome.reason.is_empty(), "{}", kind.name());
        // A command of the wrong size is an error, not a panic.
        let bad = Action {
            command: vec![0.0; dim + 1],
            gripper_close: None,
            poses: Vec::new(),
        };
        assert!(matches!(w.apply(&bad), Err(SimError::InvalidAction { .. })));
    }
}
