//! Problems shared by the learner tests and examples.

#![allow(dead_code)]

pub mod goal;
pub mod which_object;

use daml_core::{DemoMeta, Frames, HumanDemo, RobotDemo, Sequence, TaskDemos, TaskInfo};

/// A synthetic task: an action-free video for the inner step and a robot demo with 2-D
/// states and actions (one row of each per frame) for the outer loss.
pub fn synthetic_task(
    id: String,
    human: Frames,
    robot: Frames,
    states: Vec<f32>,
    actions: Vec<f32>,
) -> TaskDemos {
    let t = robot.t;
    let sequence = |data| Sequence { t, dim: 2, data };
    TaskDemos {
        task: TaskInfo {
            id,
            scene: "synthetic".into(),
            objects: vec![],
        },
        human: HumanDemo {
            frames: human,
            depth: None,
            meta: DemoMeta::default(),
        },
        robot: RobotDemo {
            frames: robot,
            depth: None,
            states: sequence(states),
            actions: sequence(actions),
            gripper: vec![],
            final_pose: vec![],
            contact_pose: None,
            meta: DemoMeta::default(),
        },
        inner_actions: None,
    }
}
