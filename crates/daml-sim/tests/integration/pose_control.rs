//! Pose actions (the Sawyer's kinesthetic demos): the gripper points give back the tool pose,
//! the pose-to-twist conversion moves the tool to a pose and is zero there, and an expert's
//! kinesthetic demo replayed through the protocol places the item (scripted, no learning).

use daml_core::{Action, Pose, RobotDemo};
use daml_sim::*;

fn sawyer() -> ActorSpec {
    ActorSpec::Robot {
        name: "sawyer".into(),
        arm: None,
    }
}

/// A held-out Sawyer placing task and a fresh world of it (no rendering needed: small images).
fn sawyer_world(seed: u64) -> (TaskSpec, World) {
    let task = sample_task(
        SceneKind::Placing,
        ObjectSet::SawyerPlacing,
        Split::Test,
        seed,
    )
    .unwrap();
    let world = World::new(&task, Domain::Robot, sawyer(), &small(), seed).unwrap();
    (task, world)
}

fn small() -> SimConfig {
    SimConfig {
        resolution: daml_render::Resolution {
            width: 16,
            height: 16,
        },
        ..SimConfig::default()
    }
}

fn distance(a: &Pose, b: &Pose) -> (f64, f64) {
    let d: f64 = (0..3)
        .map(|k| (a.translation[k] - b.translation[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let r = a.rotation_error_to(b);
    (d, (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt())
}

fn offsets(world: &World) -> [[f64; 3]; 3] {
    use daml_core::Embodiment;
    world.arm().gripper_point_offsets()
}

#[test]
fn the_gripper_points_give_back_the_tool_pose() {
    let (_, world) = sawyer_world(3);
    let pose =
        pose_from_gripper_points(&world.gripper_points().unwrap(), &offsets(&world)).unwrap();
    let (d, a) = distance(&pose, &world.tool_pose().unwrap());
    assert!(d < 1e-5 && a < 1e-5, "{d} m, {a} rad");
    // Degenerate or non-finite points are refused.
    assert!(pose_from_gripper_points(&[0.0; 9], &offsets(&world)).is_err());
    assert!(pose_from_gripper_points(&[f32::NAN; 9], &offsets(&world)).is_err());
    assert!(pose_from_gripper_points(&[0.0; 6], &offsets(&world)).is_err());
}

#[test]
fn the_twist_is_zero_at_the_pose_and_moves_the_tool_toward_it() {
    let (_, mut world) = sawyer_world(5);
    let config = *world.config();
    let start = world.tool_pose().unwrap();
    let zero = twist_toward(&start, &start, config.control_dt(), 0.3, 1.0);
    assert_eq!(zero.to_array(), [0.0; 6]);
    // 12 cm forward and down, turned 0.3 rad about the vertical.
    let turn = Pose::from_axis_angle([0.0, 0.0, 1.0], 0.3, [0.0; 3]);
    let goal = Pose {
        translation: [
            start.translation[0] + 0.1,
            start.translation[1] - 0.05,
            start.translation[2] - 0.04,
        ],
        rotation: turn.compose(&start).rotation,
    };
    let (d0, a0) = distance(&start, &goal);
    let first = twist_toward(
        &start,
        &goal,
        config.control_dt(),
        config.max_linear_speed,
        config.max_angular_speed,
    );
    // Clamped to the speed limits.
    let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    assert!((n(first.linear) - config.max_linear_speed).abs() < 1e-9);
    assert!((n(first.angular) - config.max_angular_speed).abs() < 1e-9);
    let mut last = (d0, a0);
    for step in 0..15 {
        let current = world.tool_pose().unwrap();
        let t = twist_toward(
            &current,
            &goal,
            config.control_dt(),
            config.max_linear_speed,
            config.max_angular_speed,
        );
        world.step_twist(&t, Some(true)).unwrap();
        let now = distance(&world.tool_pose().unwrap(), &goal);
        if step < 3 {
            assert!(
                now.0 < last.0 && now.1 < last.1,
                "step {step}: {now:?} after {last:?}"
            );
        }
        last = now;
    }
    assert!(
        last.0 < 0.005 && last.1 < 0.02,
        "{last:?} from {d0} m, {a0} rad"
    );
}

/// A successful kinesthetic demo of `task` recorded in a world laid out from `seed` (the
/// same layout as a robot world of the seed).
fn kinesthetic_demo(task: &TaskSpec, seed: u64) -> RobotDemo {
    let (demo, outcome) =
        record_robot_demo(task, "sawyer", RobotDemoKind::Kinesthetic, &small(), seed).unwrap();
    assert!(outcome.success(), "{outcome:?}");
    assert_eq!(demo.actions.dim, 9);
    demo
}

/// A "policy" that replays a demo's commanded poses and gripper commands in order, and
/// predicts the demo's final pose (when `final_pose`).
fn replay(demo: &RobotDemo, final_pose: bool) -> impl FnMut(&Observation) -> Result<Action> + '_ {
    let mut t = 0;
    move |_obs: &Observation| {
        let i = t.min(demo.actions.t - 1);
        t += 1;
        Ok(Action {
            command: demo.actions.row(i).to_vec(),
            gripper_close: Some(demo.gripper[i] > 0.5),
            poses: if final_pose {
                vec![demo.final_pose.clone()]
            } else {
                Vec::new()
            },
        })
    }
}

#[test]
fn an_expert_pose_sequence_replayed_through_the_follower_places_the_item() {
    for seed in [1, 2, 7] {
        let (task, mut world) = sawyer_world(seed);
        let demo = kinesthetic_demo(&task, seed);
        let mut policy = replay(&demo, false);
        // No pose head: the protocol starts following at once; the follow budget is the
        // episode, so the demo's own gripper command opens the gripper.
        let interface = ActionInterface::GripperPointPoses(PoseProtocol {
            follow_steps: world.episode_steps(),
            ..PoseProtocol::default()
        });
        let mut driver = interface.drive(&mut policy, &world);
        let r = rollout(&mut world, &mut driver, false).unwrap();
        assert!(r.outcome.success(), "seed {seed}: {:?}", r.outcome);
        assert_eq!(world.chosen(), Some(0));
    }
}

#[test]
fn the_protocol_reaches_the_predicted_final_pose_then_releases_there() {
    for seed in [1, 2, 7] {
        let (task, mut world) = sawyer_world(seed);
        let demo = kinesthetic_demo(&task, seed);
        let goal = pose_from_gripper_points(&demo.final_pose, &offsets(&world)).unwrap();
        let mut follower = PoseFollower::new(&world, PoseProtocol::default());
        let mut policy = replay(&demo, true);
        let mut reach_steps = 0;
        while world.steps() < world.episode_steps() {
            let obs = world.observe().unwrap();
            let proposed = policy(&obs).unwrap();
            // The follow stage opens the gripper at once here: the replayed commands
            // open it whenever the demo did, and the demo's own steps are past by now.
            let proposed = Action {
                gripper_close: Some(false),
                ..proposed
            };
            let stage = follower.stage();
            let action = follower.act(&obs, &proposed).unwrap();
            if stage == PoseStage::Reach && follower.stage() == PoseStage::Reach {
                reach_steps += 1;
                assert_eq!(action.gripper_close, Some(true), "closed while reaching");
            }
            world.apply(&action).unwrap();
        }
        assert_eq!(follower.stage(), PoseStage::Release);
        assert!(
            (1..PoseProtocol::default().reach_steps).contains(&reach_steps),
            "seed {seed}: {reach_steps} reach steps"
        );
        // Released within the reach tolerance of the predicted pose.
        let (d, _) = distance(&world.tool_pose().unwrap(), &goal);
        assert!(d < 0.02, "seed {seed}: {d} m from the final pose");
        assert!(
            world.outcome().success(),
            "seed {seed}: {:?}",
            world.outcome()
        );
    }
}

#[test]
fn teleoperated_demos_drive_the_world_directly() {
    assert_eq!(
        ActionInterface::for_demos(RobotDemoKind::Teleoperated, PoseProtocol::default()),
        ActionInterface::Native
    );
    assert_eq!(
        ActionInterface::for_demos(RobotDemoKind::Kinesthetic, PoseProtocol::default()),
        ActionInterface::GripperPointPoses(PoseProtocol::default())
    );
    let p: PoseProtocol = serde_json::from_str(r#"{"reach_steps": 5}"#).unwrap();
    assert_eq!((p.reach_steps, p.follow_steps), (5, 15));
    assert!(serde_json::from_str::<PoseProtocol>(r#"{"reach": 5}"#).is_err());
}

#[test]
fn reach_then_native_goes_to_the_predicted_pose_then_passes_the_actions_through() {
    let seed = 3;
    let task = sample_task(SceneKind::Placing, ObjectSet::Placing, Split::Test, seed).unwrap();
    let (demo, _) =
        record_robot_demo(&task, "pr2", RobotDemoKind::Teleoperated, &small(), seed).unwrap();
    let pr2 = ActorSpec::Robot {
        name: "pr2".into(),
        arm: None,
    };
    let mut world = World::new(&task, Domain::Robot, pr2.clone(), &small(), seed).unwrap();
    let goal = pose_from_gripper_points(&demo.final_pose, &offsets(&world)).unwrap();
    let mut follower = PoseFollower::new(&world, PoseProtocol::default()).then_native();
    // A policy that predicts the demo's final pose and always commands the same twist.
    let proposed = Action {
        command: vec![0.0, 0.02, -0.01, 0.0, 0.0, 0.0],
        gripper_close: Some(false),
        poses: vec![demo.final_pose.clone()],
    };
    let mut reached_at = None;
    while world.steps() < world.episode_steps() {
        let obs = world.observe().unwrap();
        let stage = follower.stage();
        let action = follower.act(&obs, &proposed).unwrap();
        if follower.stage() == PoseStage::Reach {
            assert_ne!(action, proposed, "reaching: the follower's own twist");
            assert_eq!(action.gripper_close, Some(true), "closed while reaching");
        } else {
            if stage == PoseStage::Reach {
                reached_at = Some(distance(&world.tool_pose().unwrap(), &goal).0);
            }
            assert_eq!(
                action, proposed,
                "after the reach: the policy's action as it is"
            );
        }
        world.apply(&action).unwrap();
    }
    let d = reached_at.expect("the reach stage ended");
    assert!(
        d < 0.02,
        "{d} m from the predicted pose when the policy took over"
    );
    // The interface starts every episode with the reach.
    let fresh = World::new(&task, Domain::Robot, pr2, &small(), seed).unwrap();
    let mut policy = |_: &Observation| Ok(proposed.clone());
    let first = ActionInterface::ReachThenNative(PoseProtocol::default())
        .drive(&mut policy, &fresh)
        .act(&fresh.observe().unwrap())
        .unwrap();
    assert_eq!(first.gripper_close, Some(true));
    assert_ne!(first, proposed);
}
