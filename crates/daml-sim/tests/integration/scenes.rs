//! Scenes: seeded rollouts are deterministic and match their golden digests; the experts and
//! the human demonstrators succeed; demos have the shapes the data pipeline expects.

use daml_core::Action;
use daml_render::fnv1a64;
use daml_sim::*;

use crate::common;

use common::{human, robot};

/// Digest of the object poses and joint positions after every step of an expert episode.
fn rollout_digest(scene: SceneKind, seed: u64) -> u64 {
    let task = sample_task(scene, scene.default_object_set(), Split::Train, seed).unwrap();
    let mut world = World::new(&task, Domain::Robot, robot(), &SimConfig::default(), seed).unwrap();
    let mut expert = Expert::for_world(&world);
    let mut bytes = Vec::new();
    for _ in 0..world.episode_steps() {
        let c = expert.command(&mut world).unwrap();
        if scene == SceneKind::SimPush {
            let qdot: Vec<f64> = world
                .arm()
                .twist_to_joint_velocities_world(&world, &c.twist);
            world.step_joint_velocities(&qdot).unwrap();
        } else {
            world.step_twist(&c.twist, c.gripper_close).unwrap();
        }
        for i in 0..world.object_count() {
            for v in world.object_pose(i).translation {
                bytes.extend_from_slice(&((v * 1e5).round() as i64).to_le_bytes());
            }
        }
        for v in world.joint_positions() {
            bytes.extend_from_slice(&((v * 1e5).round() as i64).to_le_bytes());
        }
    }
    fnv1a64(&bytes)
}

trait WorldTwist {
    fn twist_to_joint_velocities_world(&self, world: &World, twist: &daml_core::Twist) -> Vec<f64>;
}

impl WorldTwist for daml_robots::UrdfArm {
    fn twist_to_joint_velocities_world(&self, world: &World, twist: &daml_core::Twist) -> Vec<f64> {
        use daml_core::Embodiment;
        // The PR2's base is not rotated in the scenes, so the world twist is the base twist.
        self.twist_to_joint_velocities(world.joint_positions(), twist, world.config().damping)
            .unwrap()
    }
}

#[test]
fn seeded_rollouts_are_deterministic_and_match_golden_digests() {
    let golden = [
        (SceneKind::Pushing, GOLDEN[0]),
        (SceneKind::Placing, GOLDEN[1]),
        (SceneKind::PickPlace, GOLDEN[2]),
        (SceneKind::SimPush, GOLDEN[3]),
    ];
    assert_eq!(
        GOLDEN_REVISION,
        daml_sim::WORLD_REVISION,
        "the golden digests were recorded at another world revision: record them anew"
    );
    let mut got = Vec::new();
    for (scene, _) in golden {
        let a = rollout_digest(scene, 7);
        assert_eq!(
            a,
            rollout_digest(scene, 7),
            "{} is not deterministic",
            scene.name()
        );
        got.push(a);
    }
    for ((scene, want), have) in golden.iter().zip(&got) {
        assert_eq!(
            *have,
            *want,
            "{} digest {have:#x} (all: {got:#x?})",
            scene.name()
        );
    }
}

/// The world revision the digests below were recorded at. A change of the digests means the
/// simulation changed: bump `daml_sim::WORLD_REVISION` (so cached datasets are regenerated),
/// then record the new digests and this revision together.
const GOLDEN_REVISION: u32 = 3;

/// Digests recorded from the rollouts above at [`GOLDEN_REVISION`].
const GOLDEN: [u64; 4] = [
    0x1e7a_b5b8_dcc8_01d3,
    0x37a6_4807_7257_f78e,
    0xc0ae_416f_28f9_95f4,
    0xf86f_7084_bf92_917b,
];

fn success_rate(
    scene: SceneKind,
    domain: Domain,
    episodes: u64,
    human_actor: bool,
) -> OutcomeCounts {
    let mut counts = OutcomeCounts::default();
    for seed in 0..episodes {
        let task =
            sample_task(scene, scene.default_object_set(), Split::Train, 1000 + seed).unwrap();
        let actor = if human_actor {
            human((seed % 8) as u32)
        } else {
            robot()
        };
        let mut world =
            World::new(&task, domain, actor, &SimConfig::default(), 1000 + seed).unwrap();
        counts.add(&run_expert(&mut world).unwrap());
    }
    counts
}

#[test]
fn robot_experts_succeed_on_at_least_95_percent() {
    for scene in SceneKind::ALL {
        let c = success_rate(scene, Domain::Robot, 20, false);
        assert!(c.success_rate() >= 0.95, "{}: {c:?}", scene.name());
    }
}

#[test]
fn human_demonstrators_succeed_on_at_least_95_percent() {
    for scene in [SceneKind::Pushing, SceneKind::Placing, SceneKind::PickPlace] {
        let c = success_rate(scene, Domain::HumanSameView, 20, true);
        assert!(c.success_rate() >= 0.95, "{}: {c:?}", scene.name());
    }
    let c = success_rate(
        SceneKind::Pushing,
        Domain::HumanOtherRoom { background: 3 },
        10,
        true,
    );
    assert!(c.success_rate() >= 0.9, "other room: {c:?}");
}

#[test]
fn doing_nothing_fails_and_pushing_the_distractor_is_misidentification() {
    let task = sample_task(SceneKind::Pushing, ObjectSet::Pushing, Split::Test, 3).unwrap();
    let mut world = World::new(&task, Domain::Robot, robot(), &SimConfig::default(), 3).unwrap();
    let mut idle = |_: &Observation| -> Result<Action> {
        Ok(Action {
            command: vec![0.0; 6],
            gripper_close: None,
            poses: Vec::new(),
        })
    };
    let r = rollout(&mut world, &mut idle, false).unwrap();
    assert_eq!(
        r.outcome.kind,
        OutcomeKind::ControlFailure,
        "{:?}",
        r.outcome
    );
    assert_eq!(r.outcome.reason, "no object moved");
    assert_eq!(world.chosen(), None);
    assert_eq!(r.steps, 60);

    // A controller that pushes the distractor instead, steering by the tool position in the
    // state (the first gripper point is the tool point).
    let mut world = World::new(&task, Domain::Robot, robot(), &SimConfig::default(), 3).unwrap();
    let d = world.object_pose(1).translation;
    let mut phase = 0;
    let mut wrong = move |obs: &Observation| -> Result<Action> {
        let p = [
            f64::from(obs.state[0]),
            f64::from(obs.state[1]),
            f64::from(obs.state[2]),
        ];
        let goal = match phase {
            0 => [d[0], d[1] - 0.1, 0.1],
            1 => [d[0], d[1] - 0.1, 0.035],
            _ => [d[0], d[1] + 0.3, 0.035],
        };
        let e = [goal[0] - p[0], goal[1] - p[1], goal[2] - p[2]];
        if (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() < 0.015 {
            phase += 1;
        }
        let v: Vec<f32> = e
            .iter()
            .map(|x| (3.0 * x).clamp(-0.15, 0.15) as f32)
            .collect();
        Ok(Action {
            command: vec![v[0], v[1], v[2], 0.0, 0.0, 0.0],
            gripper_close: None,
            poses: Vec::new(),
        })
    };
    let r = rollout(&mut world, &mut wrong, false).unwrap();
    assert_eq!(
        r.outcome.kind,
        OutcomeKind::MisidentifiedTask,
        "{:?}",
        r.outcome
    );
    assert_eq!(world.chosen(), Some(1));
    assert_eq!(world.chosen_id(), Some(task.distractors[0]));
}

/// A proportional controller steering the tool (the first gripper point in the state) to
/// `goal(phase)`, moving to the next phase when within 1.5 cm.
fn steer(goal: impl Fn(usize) -> [f64; 3]) -> impl FnMut(&Observation) -> Result<Action> {
    let mut phase = 0;
    move |obs: &Observation| -> Result<Action> {
        let p = [
            f64::from(obs.state[0]),
            f64::from(obs.state[1]),
            f64::from(obs.state[2]),
        ];
        let g = goal(phase);
        let e = [g[0] - p[0], g[1] - p[1], g[2] - p[2]];
        if (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() < 0.015 {
            phase += 1;
        }
        let v: Vec<f32> = e
            .iter()
            .map(|x| (3.0 * x).clamp(-0.15, 0.15) as f32)
            .collect();
        Ok(Action {
            command: vec![v[0], v[1], v[2], 0.0, 0.0, 0.0],
            gripper_close: None,
            poses: Vec::new(),
        })
    }
}

#[test]
fn experts_choose_the_target_object_or_container() {
    for scene in SceneKind::ALL {
        let task = sample_task(scene, scene.default_object_set(), Split::Train, 11).unwrap();
        let mut world =
            World::new(&task, Domain::Robot, robot(), &SimConfig::default(), 11).unwrap();
        assert_eq!(world.chosen(), None, "{} before acting", scene.name());
        let outcome = run_expert(&mut world).unwrap();
        assert!(outcome.success(), "{}: {outcome:?}", scene.name());
        assert_eq!(world.chosen(), Some(0), "{}", scene.name());
        assert_eq!(world.chosen_id(), Some(task.target), "{}", scene.name());
    }
}

#[test]
fn hovering_by_the_distractor_without_moving_anything_is_a_control_failure() {
    // The tool comes down beside the distractor, much closer to it than to the target, and
    // stays there: no object moves, so nothing says the distractor was chosen (the old rule
    // called this a misidentified task because the tool passed closer to the distractor).
    let task = sample_task(SceneKind::Pushing, ObjectSet::Pushing, Split::Test, 3).unwrap();
    let mut world = World::new(&task, Domain::Robot, robot(), &SimConfig::default(), 3).unwrap();
    let (t, d) = (
        world.object_pose(0).translation,
        world.object_pose(1).translation,
    );
    // Closest planar approach of the tool, low over the table, to the target and distractor.
    let closest = std::rc::Rc::new(std::cell::Cell::new([f64::INFINITY; 2]));
    let mut steer_to = steer(move |_| [d[0], d[1] - 0.12, 0.05]);
    let seen = closest.clone();
    let mut hover = move |obs: &Observation| -> Result<Action> {
        let p = [f64::from(obs.state[0]), f64::from(obs.state[1])];
        let planar = |o: [f64; 3]| ((o[0] - p[0]).powi(2) + (o[1] - p[1]).powi(2)).sqrt();
        if obs.state[2] < 0.12 {
            let c = seen.get();
            seen.set([c[0].min(planar(t)), c[1].min(planar(d))]);
        }
        steer_to(obs)
    };
    let r = rollout(&mut world, &mut hover, false).unwrap();
    let [to_target, to_distractor] = closest.get();
    assert!(
        to_distractor < 0.15 && to_distractor < to_target,
        "the tool should pass closer to the distractor: {to_distractor} vs {to_target}"
    );
    assert_eq!(world.chosen(), None);
    assert_eq!(
        r.outcome.kind,
        OutcomeKind::ControlFailure,
        "{:?}",
        r.outcome
    );
    assert_eq!(r.outcome.reason, "no object moved");
}

#[test]
fn the_first_object_moved_is_the_one_chosen() {
    // Pushing the target a few centimetres (not to the goal) chooses the target.
    let task = sample_task(SceneKind::Pushing, ObjectSet::Pushing, Split::Test, 3).unwrap();
    let mut world = World::new(&task, Domain::Robot, robot(), &SimConfig::default(), 3).unwrap();
    let t = world.object_pose(0).translation;
    let mut nudge = steer(move |phase| match phase {
        0 => [t[0], t[1] - 0.1, 0.1],
        1 => [t[0], t[1] - 0.1, 0.035],
        _ => [t[0], t[1], 0.035],
    });
    let r = rollout(&mut world, &mut nudge, false).unwrap();
    assert_eq!(world.chosen(), Some(0), "{:?}", r.outcome);
    assert_eq!(world.chosen_id(), Some(task.target));
    assert_ne!(
        r.outcome.kind,
        OutcomeKind::MisidentifiedTask,
        "{:?}",
        r.outcome
    );
}

#[test]
fn recorded_demos_have_consistent_shapes() {
    let config = SimConfig::default();
    for scene in SceneKind::ALL {
        let task = sample_task(scene, scene.default_object_set(), Split::Train, 5).unwrap();
        let (demo, outcome) =
            record_robot_demo(&task, "pr2", RobotDemoKind::Teleoperated, &config, 5).unwrap();
        demo.validate().unwrap();
        assert!(outcome.success(), "{}: {outcome:?}", scene.name());
        assert_eq!(demo.len(), scene.episode_steps());
        assert_eq!(demo.frames.frame_shape(), [3, 64, 64]);
        assert_eq!(demo.states.dim, scene.state_dim());
        assert_eq!(demo.actions.dim, scene.action_dim());
        assert_eq!(demo.depth.is_some(), scene.has_depth());
        assert_eq!(demo.gripper.is_empty(), !scene.has_gripper_action());
        // Every scene with an object to touch records the gripper pose at first contact.
        assert_eq!(
            demo.contact_pose.is_some(),
            matches!(
                scene,
                SceneKind::PickPlace | SceneKind::Pushing | SceneKind::SimPush
            )
        );
        assert_eq!(demo.final_pose.len(), 9);
        assert_eq!(demo.meta.scene, scene.name());
        assert_eq!(demo.meta.objects, task.object_ids());
        if scene != SceneKind::SimPush {
            let (h, o) =
                record_human_demo(&task, Domain::HumanSameView, 2, "pr2", &config, 5).unwrap();
            h.validate().unwrap();
            assert!(o.success(), "human {}: {o:?}", scene.name());
            assert_eq!(h.depth.is_some(), scene.has_depth());
            assert_eq!(h.meta.domain, "human-same-view");
        }
    }
}

#[test]
fn kinesthetic_sawyer_demo_shows_the_guiding_human() {
    let task = sample_task(
        SceneKind::Placing,
        ObjectSet::SawyerPlacing,
        Split::Train,
        4,
    )
    .unwrap();
    let config = SimConfig::default();
    let (kin, outcome) =
        record_robot_demo(&task, "sawyer", RobotDemoKind::Kinesthetic, &config, 4).unwrap();
    kin.validate().unwrap();
    assert!(outcome.success(), "{outcome:?}");
    assert_eq!(kin.actions.dim, 9);
    assert_eq!(kin.meta.kind, "kinesthetic");
    let (tele, _) =
        record_robot_demo(&task, "sawyer", RobotDemoKind::Teleoperated, &config, 4).unwrap();
    // Same task and seed; only the guiding arm differs, so the first frames differ.
    assert_ne!(kin.frames.frame(0), tele.frames.frame(0));
}

#[test]
fn expert_noise_perturbs_the_recorded_path_and_is_seeded() {
    let task = sample_task(SceneKind::Placing, ObjectSet::Placing, Split::Train, 5).unwrap();
    let record = |noise: f64| {
        let config = SimConfig {
            expert_noise: noise,
            ..SimConfig::default()
        };
        record_robot_demo(&task, "pr2", RobotDemoKind::Teleoperated, &config, 5).unwrap()
    };
    let (clean, _) = record(0.0);
    let (noisy, outcome) = record(0.04);
    assert!(outcome.success(), "{outcome:?}");
    assert_eq!(record(0.04).0, noisy, "seeded by the episode");
    // The same start, then another path.
    assert_eq!(clean.states.row(0), noisy.states.row(0));
    assert_ne!(clean.states, noisy.states);
    // The recorded commands are the expert's, within its speed limit.
    let limit = SimConfig::default().max_linear_speed as f32 + 1e-5;
    for t in 0..noisy.len() {
        let v = &noisy.actions.row(t)[..3];
        assert!(
            v.iter().map(|x| x * x).sum::<f32>().sqrt() <= limit,
            "{v:?}"
        );
    }
    let bad = SimConfig {
        expert_noise: -0.1,
        ..SimConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("expert_noise"));
    let json = serde_json::to_string(&SimConfig::default()).unwrap();
    assert!(!json.contains("expert_noise"), "{json}");
}

#[test]
fn run_expert_executes_the_noise_a_recording_does() {
    let task = sample_task(SceneKind::PickPlace, ObjectSet::PickPlace, Split::Train, 7).unwrap();
    let config = SimConfig {
        expert_noise: 0.05,
        ..SimConfig::default()
    };
    let end_of_run = |config: &SimConfig| {
        let mut world = World::new(&task, Domain::Robot, robot(), config, 7).unwrap();
        run_expert(&mut world).unwrap();
        world.gripper_points().unwrap()
    };
    let (recorded, _) =
        record_robot_demo(&task, "pr2", RobotDemoKind::Teleoperated, &config, 7).unwrap();
    assert_eq!(end_of_run(&config).to_vec(), recorded.final_pose);
    assert_ne!(end_of_run(&SimConfig::default()), end_of_run(&config));
}

#[test]
fn expert_noise_phases_keeps_the_noise_to_the_first_phases() {
    let task = sample_task(SceneKind::PickPlace, ObjectSet::PickPlace, Split::Train, 3).unwrap();
    let record = |phases: Option<usize>| {
        let config = SimConfig {
            expert_noise: 0.1,
            expert_noise_phases: phases,
            ..SimConfig::default()
        };
        record_robot_demo(&task, "pr2", RobotDemoKind::Teleoperated, &config, 3).unwrap()
    };
    let (everywhere, _) = record(None);
    let (approach, outcome) = record(Some(1));
    assert!(outcome.success(), "{outcome:?}");
    // The approach to above the item (phase 0) takes more than five steps and draws the
    // same noise; the clean descent and close then take another path.
    for t in 0..5 {
        assert_eq!(everywhere.states.row(t), approach.states.row(t), "step {t}");
    }
    assert_ne!(everywhere.states, approach.states);
    let first_close = |d: &daml_core::RobotDemo| d.gripper.iter().position(|&g| g > 0.5);
    assert_ne!(first_close(&everywhere), first_close(&approach));
    let none = SimConfig {
        expert_noise: 0.1,
        expert_noise_phases: Some(0),
        ..SimConfig::default()
    };
    let err = none.validate().unwrap_err().to_string();
    assert!(err.contains("expert_noise_phases"), "{err}");
    let json = serde_json::to_string(&SimConfig::default()).unwrap();
    assert!(!json.contains("expert_noise_phases"), "{json}");
}

#[test]
fn other_room_domain_changes_camera_background_and_light() {
    let task = sample_task(SceneKind::Pushing, ObjectSet::Pushing, Split::Train, 1).unwrap();
    let config = SimConfig::default();
    let same = World::new(&task, Domain::HumanSameView, human(0), &config, 1)
        .unwrap()
        .render()
        .unwrap();
    let bg1 = World::new(
        &task,
        Domain::HumanOtherRoom { background: 1 },
        human(0),
        &config,
        1,
    )
    .unwrap()
    .render()
    .unwrap();
    let bg11 = World::new(
        &task,
        Domain::HumanOtherRoom { background: 11 },
        human(0),
        &config,
        1,
    )
    .unwrap()
    .render()
    .unwrap();
    assert_ne!(same.digest(), bg1.digest());
    assert_ne!(bg1.digest(), bg11.digest());
}

#[test]
fn policy_rollouts_take_a_controller() {
    struct Still;
    impl daml_core::AdaptedPolicy for Still {
        fn act(
            &mut self,
            rgb: &[f32],
            depth: Option<&[f32]>,
            state: &[f32],
        ) -> daml_core::Result<Action> {
            assert_eq!(rgb.len(), 3 * 64 * 64);
            assert!(depth.is_some());
            assert_eq!(state.len(), 10);
            Ok(Action {
                command: vec![0.0, 0.0, 0.05, 0.0, 0.0, 0.0],
                gripper_close: Some(false),
                poses: Vec::new(),
            })
        }
    }
    let task = sample_task(SceneKind::PickPlace, ObjectSet::PickPlace, Split::Test, 2).unwrap();
    let mut world = World::new(
        &task,
        Domain::Robot,
        robot(),
        &SimConfig {
            episode_steps: Some(5),
            ..Default::default()
        },
        2,
    )
    .unwrap();
    let r = rollout(&mut world, &mut PolicyController(Still), true).unwrap();
    assert_eq!(r.steps, 5);
    assert_eq!(r.frames.unwrap().t, 5);
    assert!(!r.outcome.success());
}

#[test]
fn bad_actions_and_requests_are_errors() {
    let task = sample_task(SceneKind::Pushing, ObjectSet::Pushing, Split::Train, 1).unwrap();
    let mut world = World::new(&task, Domain::Robot, robot(), &SimConfig::default(), 1).unwrap();
    let short = Action {
        command: vec![0.0; 3],
        gripper_close: None,
        poses: Vec::new(),
    };
    assert!(matches!(
        world.apply(&short),
        Err(SimError::InvalidAction { .. })
    ));
    let nan = Action {
        command: vec![f32::NAN; 6],
        gripper_close: None,
        poses: Vec::new(),
    };
    assert!(world.apply(&nan).is_err());
    assert!(World::new(
        &task,
        Domain::HumanSameView,
        robot(),
        &SimConfig::default(),
        1
    )
    .is_err());
    let sim_push = sample_task(SceneKind::SimPush, ObjectSet::SimPush, Split::Train, 1).unwrap();
    assert!(World::new(
        &sim_push,
        Domain::HumanSameView,
        human(1),
        &SimConfig::default(),
        1
    )
    .is_err());
    assert!(World::new(
        &task,
        Domain::Robot,
        robot(),
        &SimConfig {
            substeps: 0,
            ..Default::default()
        },
        1
    )
    .is_err());
    assert!(SceneKind::parse("juggling").is_err());
    assert!(Domain::parse("human-other-room:13").is_err());
}

#[test]
fn a_urdf_from_a_file_drives_the_scene_and_a_malformed_one_is_an_error() {
    let path = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/pr2/pr2_right_arm.urdf"
    ));
    let arm = daml_robots::robot_from_file(path, "pr2").unwrap();
    let task = sample_task(SceneKind::Pushing, ObjectSet::Pushing, Split::Train, 2).unwrap();
    let mut world = World::new(
        &task,
        Domain::Robot,
        ActorSpec::Robot {
            name: "pr2".into(),
            arm: Some(arm),
        },
        &SimConfig::default(),
        2,
    )
    .unwrap();
    assert!(run_expert(&mut world).unwrap().success());
    let dir = std::env::temp_dir().join(format!("daml-sim-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link name=\"base_link\"/></robot>").unwrap();
    let err = daml_robots::robot_from_file(&bad, "pr2").unwrap_err();
    assert!(err.to_string().contains("broken.urdf"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Sim-push's "target first" statistic on the expert's own episodes (held-out tasks): the
/// object chosen first (moved 3 cm, `daml_sim::world::SIM_PUSH_CHOSEN_DISPLACEMENT`, the
/// scene's misidentification distance) is the first one moved 1 cm as well, and it is the
/// target in 14 of these 16 episodes. In the other two (seeds 2 and 4) the arm hits the
/// distractor on its way down behind the target (in seed 2 it knocks it off the table) and
/// still pushes the target through the goal region: the statistic reports what happened,
/// and the expert's demos are not always clean (a known limitation of the scripted expert,
/// which also pushes the target on past the goal once it has crossed the goal region).
#[test]
fn the_sim_push_expert_mostly_chooses_the_target_first() {
    let kind = SceneKind::SimPush;
    let (mut episodes, mut target_first) = (0, 0);
    for seed in 0..16 {
        let task = sample_task(kind, kind.default_object_set(), Split::Test, seed).unwrap();
        let mut world =
            World::new(&task, Domain::Robot, robot(), &SimConfig::default(), seed).unwrap();
        let mut expert = Expert::for_world(&world);
        let mut first_past_1cm = None;
        for _ in 0..world.episode_steps() {
            let c = expert.command(&mut world).unwrap();
            let qdot: Vec<f64> = world
                .arm()
                .twist_to_joint_velocities_world(&world, &c.twist);
            world.step_joint_velocities(&qdot).unwrap();
            if first_past_1cm.is_none() {
                first_past_1cm = (0..world.object_count())
                    .find(|&i| world.moved(i) > daml_sim::world::CHOSEN_DISPLACEMENT);
            }
        }
        assert!(
            world.outcome().success(),
            "seed {seed}: {:?}",
            world.outcome()
        );
        assert_eq!(world.chosen(), first_past_1cm, "seed {seed}");
        episodes += 1;
        target_first += usize::from(world.chosen() == Some(0));
    }
    assert_eq!((episodes, target_first), (16, 14));
}
