//! Demonstrations, tasks and meta-batches as host data.
//!
//! Layouts are explicit and row-major: frames are `[T, C, H, W]` with values in `[0, 1]`,
//! sequences are `[T, D]`.

use burn_tensor::{backend::Backend, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::{CoreError, Observations, Result, Targets};

/// A stack of `t` image frames, row-major `[t, channels, height, width]`, values in `[0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frames {
    /// Number of frames.
    pub t: usize,
    /// Channels per frame (3 for RGB, 1 for depth).
    pub channels: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Image width in pixels.
    pub width: usize,
    /// `t * channels * height * width` values.
    pub data: Vec<f32>,
}

impl Frames {
    /// Builds frames, checking that the data length matches the shape.
    pub fn new(
        t: usize,
        channels: usize,
        height: usize,
        width: usize,
        data: Vec<f32>,
    ) -> Result<Self> {
        let frames = Frames {
            t,
            channels,
            height,
            width,
            data,
        };
        frames.validate("frames")?;
        Ok(frames)
    }

    /// All-zero frames.
    pub fn zeros(t: usize, channels: usize, height: usize, width: usize) -> Self {
        Frames {
            t,
            channels,
            height,
            width,
            data: vec![0.0; t * channels * height * width],
        }
    }

    /// Values per frame.
    pub fn frame_len(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// The data of frame `i`.
    pub fn frame(&self, i: usize) -> &[f32] {
        let n = self.frame_len();
        &self.data[i * n..(i + 1) * n]
    }

    /// The `[C, H, W]` shape of one frame.
    pub fn frame_shape(&self) -> [usize; 3] {
        [self.channels, self.height, self.width]
    }

    /// Keeps the frames at `indices` (in the given order).
    pub fn select(&self, indices: &[usize]) -> Frames {
        let mut data = Vec::with_capacity(indices.len() * self.frame_len());
        for &i in indices {
            data.extend_from_slice(self.frame(i));
        }
        Frames {
            t: indices.len(),
            data,
            ..*self
        }
    }

    /// Checks the data length and that every value is finite.
    pub fn validate(&self, what: &str) -> Result<()> {
        let expected = self.t * self.frame_len();
        if self.data.len() != expected {
            return Err(CoreError::shape(
                what,
                format!(
                    "{} values for [{}, {}, {}, {}]",
                    expected, self.t, self.channels, self.height, self.width
                ),
                self.data.len(),
            ));
        }
        if let Some(v) = self.data.iter().find(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite {
                what: what.into(),
                value: *v as f64,
            });
        }
        Ok(())
    }
}

/// A sequence of `t` vectors of dimension `dim`, row-major `[t, dim]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sequence {
    /// Number of time steps.
    pub t: usize,
    /// Dimension of each vector.
    pub dim: usize,
    /// `t * dim` values.
    pub data: Vec<f32>,
}

impl Sequence {
    /// Builds a sequence, checking the data length.
    pub fn new(t: usize, dim: usize, data: Vec<f32>) -> Result<Self> {
        let s = Sequence { t, dim, data };
        s.validate("sequence")?;
        Ok(s)
    }

    /// All-zero sequence.
    pub fn zeros(t: usize, dim: usize) -> Self {
        Sequence {
            t,
            dim,
            data: vec![0.0; t * dim],
        }
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Keeps the rows at `indices`.
    pub fn select(&self, indices: &[usize]) -> Sequence {
        let mut data = Vec::with_capacity(indices.len() * self.dim);
        for &i in indices {
            data.extend_from_slice(self.row(i));
        }
        Sequence {
            t: indices.len(),
            dim: self.dim,
            data,
        }
    }

    /// Checks the data length and finiteness.
    pub fn validate(&self, what: &str) -> Result<()> {
        if self.data.len() != self.t * self.dim {
            return Err(CoreError::shape(
                what,
                format!(
                    "{} values for [{}, {}]",
                    self.t * self.dim,
                    self.t,
                    self.dim
                ),
                self.data.len(),
            ));
        }
        if let Some(v) = self.data.iter().find(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite {
                what: what.into(),
                value: *v as f64,
            });
        }
        Ok(())
    }
}

/// Where a demo came from; written into every demo file and result.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoMeta {
    /// Scene name (pushing, placing, pick-place, sim-push, ...).
    pub scene: String,
    /// Task identifier (unique within a dataset).
    pub task_id: String,
    /// Domain: `robot`, `human-same-view`, `human-other-room`.
    pub domain: String,
    /// Demonstrator id (human pool index or robot name).
    pub demonstrator: String,
    /// Demo kind: `teleoperated`, `kinesthetic`, `human`.
    pub kind: String,
    /// Background id (0 for the robot's own room).
    pub background: u32,
    /// Seed the demo was generated from.
    pub seed: u64,
    /// Robot whose task and camera the demo belongs to (`pr2`, `sawyer`); also set for
    /// human demos, which are recorded for one robot's scene.
    #[serde(default)]
    pub robot: String,
    /// Object-library ids of the task: the target first, then the distractors.
    #[serde(default)]
    pub objects: Vec<u32>,
    /// What generated the demo, with its version (for example `daml-sim 0.1.0`).
    #[serde(default)]
    pub generator: String,
}

/// A demonstration by a human: frames only, no actions and no robot state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HumanDemo {
    /// RGB frames `[T, 3, H, W]`.
    pub frames: Frames,
    /// Optional depth frames `[T, 1, H, W]`.
    pub depth: Option<Frames>,
    /// Provenance.
    pub meta: DemoMeta,
}

/// A demonstration by the robot: frames, states, actions and gripper-pose supervision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotDemo {
    /// RGB frames `[T, 3, H, W]`.
    pub frames: Frames,
    /// Optional depth frames `[T, 1, H, W]`.
    pub depth: Option<Frames>,
    /// Robot state per step `[T, S]` (the 9-D gripper points, plus joints where a scene uses them).
    pub states: Sequence,
    /// Continuous action per step `[T, A]` (end-effector twist, or joint velocities in sim-push).
    pub actions: Sequence,
    /// Gripper command per step (1 = close, 0 = open); empty when the scene has no gripper action.
    pub gripper: Vec<f32>,
    /// Gripper pose (9-D points) at the end of the demo.
    pub final_pose: Vec<f32>,
    /// Gripper pose (9-D points) when the gripper first contacts the object, where defined.
    pub contact_pose: Option<Vec<f32>>,
    /// Provenance.
    pub meta: DemoMeta,
}

impl HumanDemo {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.t
    }

    /// True when the demo has no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.t == 0
    }

    /// Keeps the frames at `indices`.
    pub fn select(&self, indices: &[usize]) -> HumanDemo {
        HumanDemo {
            frames: self.frames.select(indices),
            depth: self.depth.as_ref().map(|d| d.select(indices)),
            meta: self.meta.clone(),
        }
    }

    /// Checks shapes and finiteness.
    pub fn validate(&self) -> Result<()> {
        self.frames.validate("human demo frames")?;
        if let Some(d) = &self.depth {
            d.validate("human demo depth")?;
            if d.t != self.frames.t {
                return Err(CoreError::shape(
                    "human demo depth frames",
                    self.frames.t,
                    d.t,
                ));
            }
        }
        Ok(())
    }
}

impl RobotDemo {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.t
    }

    /// The demo as a video: its frames, depth and provenance, without states and actions
    /// (how a robot demo conditions a learner that adapts on videos).
    pub fn video(&self) -> HumanDemo {
        HumanDemo {
            frames: self.frames.clone(),
            depth: self.depth.clone(),
            meta: self.meta.clone(),
        }
    }

    /// True when the demo has no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.t == 0
    }

    /// Keeps the time steps at `indices` (poses are kept whole).
    pub fn select(&self, indices: &[usize]) -> RobotDemo {
        RobotDemo {
            frames: self.frames.select(indices),
            depth: self.depth.as_ref().map(|d| d.select(indices)),
            states: self.states.select(indices),
            actions: self.actions.select(indices),
            gripper: if self.gripper.is_empty() {
                Vec::new()
            } else {
                indices.iter().map(|&i| self.gripper[i]).collect()
            },
            final_pose: self.final_pose.clone(),
            contact_pose: self.contact_pose.clone(),
            meta: self.meta.clone(),
        }
    }

    /// Checks that every per-step field has `T` rows and values are finite.
    pub fn validate(&self) -> Result<()> {
        let t = self.frames.t;
        self.frames.validate("robot demo frames")?;
        self.states.validate("robot demo states")?;
        self.actions.validate("robot demo actions")?;
        for (what, n) in [
            ("robot demo states", self.states.t),
            ("robot demo actions", self.actions.t),
        ] {
            if n != t {
                return Err(CoreError::shape(what, format!("{t} steps"), n));
            }
        }
        if !self.gripper.is_empty() && self.gripper.len() != t {
            return Err(CoreError::shape(
                "robot demo gripper",
                format!("{t} steps"),
                self.gripper.len(),
            ));
        }
        if let Some(d) = &self.depth {
            d.validate("robot demo depth")?;
        }
        Ok(())
    }
}

/// Identity of a task: which scene, which objects.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskInfo {
    /// Task identifier.
    pub id: String,
    /// Scene name.
    pub scene: String,
    /// Object-library ids: the target first, then the distractors.
    pub objects: Vec<u32>,
}

/// The paper's 1 + 1: one human demo (inner step) and one robot demo (outer loss) of a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskDemos {
    /// The task both demos show.
    pub task: TaskInfo,
    /// Demo used by the adaptation loss (a human video; for MIL-style learners a robot demo
    /// whose actions are ignored unless the loss asks for them).
    pub human: HumanDemo,
    /// Robot demos with actions for the meta-objective (the paper uses one; sim-push uses two).
    pub robot: RobotDemo,
    /// Optional actions for the inner demo (only when the inner demo is a robot demo, as in
    /// MIL with a behavioural-cloning adaptation loss).
    pub inner_actions: Option<RobotDemo>,
}

/// A meta-batch: several tasks, each with its inner and outer demos, all of equal shapes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetaBatch {
    /// The tasks of this batch.
    pub tasks: Vec<TaskDemos>,
}

fn stack_frames<B: Backend>(frames: &[&Frames], device: &B::Device) -> Tensor<B, 5> {
    let f0 = frames[0];
    let mut data = Vec::with_capacity(frames.len() * f0.data.len());
    for f in frames {
        data.extend_from_slice(&f.data);
    }
    Tensor::from_data(
        TensorData::new(data, [frames.len(), f0.t, f0.channels, f0.height, f0.width]),
        device,
    )
}

fn stack_sequences<B: Backend>(seqs: &[&Sequence], device: &B::Device) -> Tensor<B, 3> {
    let s0 = seqs[0];
    let mut data = Vec::with_capacity(seqs.len() * s0.data.len());
    for s in seqs {
        data.extend_from_slice(&s.data);
    }
    Tensor::from_data(TensorData::new(data, [seqs.len(), s0.t, s0.dim]), device)
}

impl MetaBatch {
    /// Number of tasks.
    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    /// True when the batch has no task.
    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }

    /// Checks that every task's demos are valid and all tasks share one shape.
    pub fn validate(&self) -> Result<()> {
        let first = self
            .tasks
            .first()
            .ok_or_else(|| CoreError::shape("meta-batch", "at least one task", 0))?;
        for (i, t) in self.tasks.iter().enumerate() {
            t.human.validate()?;
            t.robot.validate()?;
            let checks = [
                ("human frames", first.human.frames.t, t.human.frames.t),
                (
                    "human frame size",
                    first.human.frames.frame_len(),
                    t.human.frames.frame_len(),
                ),
                ("robot frames", first.robot.frames.t, t.robot.frames.t),
                (
                    "robot frame size",
                    first.robot.frames.frame_len(),
                    t.robot.frames.frame_len(),
                ),
                (
                    "robot state dim",
                    first.robot.states.dim,
                    t.robot.states.dim,
                ),
                (
                    "robot action dim",
                    first.robot.actions.dim,
                    t.robot.actions.dim,
                ),
                (
                    "final pose dim",
                    first.robot.final_pose.len(),
                    t.robot.final_pose.len(),
                ),
            ];
            for (what, a, b) in checks {
                if a != b {
                    return Err(CoreError::shape(
                        format!("meta-batch task {i} {what}"),
                        a,
                        b,
                    ));
                }
            }
            if t.robot.gripper.is_empty() != first.robot.gripper.is_empty()
                || t.robot.contact_pose.is_some() != first.robot.contact_pose.is_some()
                || t.human.depth.is_some() != first.human.depth.is_some()
                || t.robot.depth.is_some() != first.robot.depth.is_some()
            {
                return Err(CoreError::shape(
                    format!("meta-batch task {i}"),
                    "the same optional channels as task 0",
                    "different ones",
                ));
            }
        }
        Ok(())
    }

    /// Observations of the inner (human) demos, `[N, T, ...]`, with the state set to zero
    /// (`state_dim` columns), as the paper does for human demos.
    pub fn human_observations<B: Backend>(
        &self,
        state_dim: usize,
        device: &B::Device,
    ) -> Observations<B> {
        let rgb: Vec<_> = self.tasks.iter().map(|t| &t.human.frames).collect();
        let depth: Option<Vec<_>> = self.tasks.iter().map(|t| t.human.depth.as_ref()).collect();
        let t = rgb[0].t;
        Observations {
            rgb: stack_frames(&rgb, device),
            depth: depth.map(|d| stack_frames(&d, device)),
            state: Tensor::zeros([self.tasks.len(), t, state_dim], device),
        }
    }

    /// Observations of the outer (robot) demos, `[N, T, ...]`, with the robot states.
    pub fn robot_observations<B: Backend>(&self, device: &B::Device) -> Observations<B> {
        robot_observations(
            &self.tasks.iter().map(|t| &t.robot).collect::<Vec<_>>(),
            device,
        )
    }

    /// Supervision of the outer (robot) demos.
    pub fn robot_targets<B: Backend>(&self, device: &B::Device) -> Targets<B> {
        robot_targets(
            &self.tasks.iter().map(|t| &t.robot).collect::<Vec<_>>(),
            device,
        )
    }

    /// Observations and supervision of the inner demos when they carry actions.
    pub fn inner_robot_demos(&self) -> Option<Vec<&RobotDemo>> {
        self.tasks
            .iter()
            .map(|t| t.inner_actions.as_ref())
            .collect()
    }
}

/// Stacks robot demos into observations `[N, T, ...]`.
pub fn robot_observations<B: Backend>(demos: &[&RobotDemo], device: &B::Device) -> Observations<B> {
    let rgb: Vec<_> = demos.iter().map(|d| &d.frames).collect();
    let depth: Option<Vec<_>> = demos.iter().map(|d| d.depth.as_ref()).collect();
    let states: Vec<_> = demos.iter().map(|d| &d.states).collect();
    Observations {
        rgb: stack_frames(&rgb, device),
        depth: depth.map(|d| stack_frames(&d, device)),
        state: stack_sequences(&states, device),
    }
}

/// Stacks the supervision of robot demos: actions `[N, T, A]`, gripper `[N, T, 1]`, final and
/// contact poses `[N, 9]`.
pub fn robot_targets<B: Backend>(demos: &[&RobotDemo], device: &B::Device) -> Targets<B> {
    let n = demos.len();
    let t = demos[0].frames.t;
    let actions: Vec<_> = demos.iter().map(|d| &d.actions).collect();
    let gripper = if demos[0].gripper.is_empty() {
        None
    } else {
        let data: Vec<f32> = demos
            .iter()
            .flat_map(|d| d.gripper.iter().copied())
            .collect();
        Some(Tensor::from_data(TensorData::new(data, [n, t, 1]), device))
    };
    let pose = |v: Vec<f32>, dim: usize| Tensor::from_data(TensorData::new(v, [n, dim]), device);
    let final_pose = (!demos[0].final_pose.is_empty()).then(|| {
        pose(
            demos
                .iter()
                .flat_map(|d| d.final_pose.iter().copied())
                .collect(),
            demos[0].final_pose.len(),
        )
    });
    let contact_pose = demos[0].contact_pose.as_ref().map(|c| {
        let data: Vec<f32> = demos
            .iter()
            .flat_map(|d| d.contact_pose.clone().unwrap_or_else(|| vec![0.0; c.len()]))
            .collect();
        pose(data, c.len())
    });
    Targets {
        actions: stack_sequences(&actions, device),
        gripper,
        final_pose,
        contact_pose,
    }
}
