//! The synthetic "go to the goal" meta-learning problem: each task is a goal position that
//! only the action-free "human" video shows (a dot moving to the goal); the robot demo's
//! frames are blank and its actions point from the robot state to the goal. Only the human
//! video can tell a policy where to go.

use daml_core::{DataShapes, Frames, MetaBatch, TaskDemos};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Image size.
pub const SIZE: usize = 8;
/// Frames per demo.
pub const T: usize = 10;

fn pixel(v: f32) -> usize {
    (((v + 1.0) / 2.0 * (SIZE - 1) as f32).round() as usize).min(SIZE - 1)
}

/// One task, drawn from `rng`.
pub fn task(rng: &mut ChaCha8Rng, id: usize) -> TaskDemos {
    let goal = [
        rng.random_range(-0.8f32..0.8),
        rng.random_range(-0.8f32..0.8),
    ];
    let start = [
        rng.random_range(-1.0f32..1.0),
        rng.random_range(-1.0f32..1.0),
    ];
    let mut frames = Frames::zeros(T, 3, SIZE, SIZE);
    for t in 0..T {
        let a = t as f32 / (T - 1) as f32;
        let (x, y) = (
            pixel(start[0] + a * (goal[0] - start[0])),
            pixel(start[1] + a * (goal[1] - start[1])),
        );
        for c in 0..3 {
            frames.data[((t * 3 + c) * SIZE + y) * SIZE + x] = 1.0;
        }
    }
    let states: Vec<f32> = (0..T * 2).map(|_| rng.random_range(-1.0f32..1.0)).collect();
    let actions: Vec<f32> = (0..T * 2).map(|i| goal[i % 2] - states[i]).collect();
    super::synthetic_task(
        format!("goal-{id}"),
        frames,
        Frames::zeros(T, 3, SIZE, SIZE),
        states,
        actions,
    )
}

/// A meta-batch of `n` tasks.
pub fn batch(rng: &mut ChaCha8Rng, n: usize) -> MetaBatch {
    MetaBatch {
        tasks: (0..n).map(|i| task(rng, i)).collect(),
    }
}

/// The held-out tasks of seed `seed`.
pub fn held_out(seed: u64, n: usize) -> MetaBatch {
    batch(&mut ChaCha8Rng::seed_from_u64(seed), n)
}

/// The data shapes of these tasks, for a learner fitted to them.
pub fn shapes() -> DataShapes {
    DataShapes {
        scene: "synthetic".into(),
        image_height: SIZE,
        image_width: SIZE,
        depth: false,
        state_dim: 2,
        action_dim: 2,
        gripper: false,
        final_pose_dim: 0,
        contact_pose: false,
    }
}
