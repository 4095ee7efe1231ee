//! [`RandomSource`]: a [`DemoSource`] of synthetic demos, for tests and throughput runs.
//!
//! Each demo shows a coloured square (the target object's colour) moving from a random start
//! to a random goal over a smooth gradient background; human demos add a skin-coloured
//! "hand" disc that follows the square. Robot states are 9-D (three gripper points) moving
//! along the same path, actions are their velocity, and the gripper closes halfway. All of it
//! is a deterministic function of the seed.

use daml_core::{DemoMeta, Frames, HumanDemo, RobotDemo, Sequence, TaskInfo};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::generate::DemoSource;
use crate::{DataError, Demo, Domain, Result, Split};

/// Settings of the synthetic source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomSourceConfig {
    /// Scene name written into the demos (default `random`).
    pub scene: String,
    /// Robot name (default `pr2`).
    pub robot: String,
    /// Tasks per split `[train, validation, held-out]` (default `[8, 2, 2]`).
    pub tasks: [usize; 3],
    /// Image height (default 32).
    pub height: usize,
    /// Image width (default 32).
    pub width: usize,
    /// Whether demos have depth (default false).
    pub depth: bool,
    /// Whether robot demos have a gripper command (default true).
    pub gripper: bool,
    /// Shortest demo in steps (default 30: 3 s at 10 Hz).
    pub min_frames: usize,
    /// Longest demo in steps (default 80: 8 s at 10 Hz).
    pub max_frames: usize,
    /// Action dimension (default 6, an end-effector twist).
    pub action_dim: usize,
    /// Human domains recorded by default (default `[human-same-view]`).
    pub human_domains: Vec<Domain>,
}

impl Default for RandomSourceConfig {
    fn default() -> Self {
        RandomSourceConfig {
            scene: "random".into(),
            robot: "pr2".into(),
            tasks: [8, 2, 2],
            height: 32,
            width: 32,
            depth: false,
            gripper: true,
            min_frames: 30,
            max_frames: 80,
            action_dim: 6,
            human_domains: vec![Domain::HumanSameView],
        }
    }
}

/// The synthetic demo source.
#[derive(Debug, Clone)]
pub struct RandomSource {
    /// Its settings.
    pub config: RandomSourceConfig,
}

impl RandomSource {
    /// A source with the given settings.
    pub fn new(config: RandomSourceConfig) -> Result<Self> {
        let c = &config;
        if c.height == 0
            || c.width == 0
            || c.min_frames == 0
            || c.min_frames > c.max_frames
            || c.action_dim == 0
        {
            return Err(DataError::Config(format!(
                "random source: invalid sizes {c:?}"
            )));
        }
        Ok(RandomSource { config })
    }
}

fn split_index(split: Split) -> usize {
    match split {
        Split::Train => 0,
        Split::Validation => 1,
        Split::HeldOut => 2,
    }
}

impl DemoSource for RandomSource {
    fn scene(&self) -> &str {
        &self.config.scene
    }

    fn robot(&self) -> &str {
        &self.config.robot
    }

    fn generator(&self) -> String {
        format!("daml-data random source {}", env!("CARGO_PKG_VERSION"))
    }

    fn tasks(&self, split: Split) -> Result<Vec<TaskInfo>> {
        let s = split_index(split);
        let first: usize = self.config.tasks[..s].iter().sum();
        Ok((0..self.config.tasks[s])
            .map(|i| {
                let k = (first + i) as u32;
                TaskInfo {
                    id: format!("{}-{k:03}", self.config.scene),
                    scene: self.config.scene.clone(),
                    objects: vec![2 * k, 2 * k + 1],
                }
            })
            .collect())
    }

    fn default_human_domains(&self) -> Vec<Domain> {
        self.config.human_domains.clone()
    }

    fn record(&self, task: &TaskInfo, domain: Domain, demo_index: u32, seed: u64) -> Result<Demo> {
        let c = &self.config;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = rng.random_range(c.min_frames..=c.max_frames);
        let (h, w) = (c.height, c.width);
        let target = task.objects.first().copied().unwrap_or(0);
        let colour = [
            ((target * 37) % 200) as f32 / 255.0 + 0.1,
            ((target * 91) % 200) as f32 / 255.0 + 0.1,
            ((target * 53) % 200) as f32 / 255.0 + 0.1,
        ];
        let start: [f32; 2] = [rng.random_range(0.1..0.4), rng.random_range(0.1..0.9)];
        let goal: [f32; 2] = [rng.random_range(0.6..0.9), rng.random_range(0.1..0.9)];
        let tint: [f32; 3] = [
            rng.random_range(0.2..0.6),
            rng.random_range(0.2..0.6),
            rng.random_range(0.2..0.6),
        ];
        let background = if domain == Domain::HumanOtherRoom {
            rng.random_range(1..=10)
        } else {
            0
        };
        let half = (h.min(w) as f32 * 0.12).max(1.0);
        let mut rgb = Vec::with_capacity(t * 3 * h * w);
        let mut depth = Vec::with_capacity(if c.depth { t * h * w } else { 0 });
        let mut points = Vec::with_capacity(t * 9);
        for step in 0..t {
            let a = step as f32 / (t - 1).max(1) as f32;
            let p = [
                start[0] + a * (goal[0] - start[0]),
                start[1] + a * (goal[1] - start[1]),
            ];
            let (cy, cx) = (p[0] * h as f32, p[1] * w as f32);
            for ch in 0..3 {
                for y in 0..h {
                    for x in 0..w {
                        let (fy, fx) = (y as f32, x as f32);
                        let inside = (fy - cy).abs() <= half && (fx - cx).abs() <= half;
                        let hand = domain.is_human()
                            && ((fy - cy + 2.0 * half).powi(2) + (fx - cx).powi(2)).sqrt() <= half;
                        let v = if inside {
                            colour[ch]
                        } else if hand {
                            [0.9, 0.7, 0.6][ch]
                        } else {
                            tint[ch] * (0.6 + 0.4 * (fy / h as f32)) + 0.1 * (fx / w as f32)
                        };
                        rgb.push(v.clamp(0.0, 1.0));
                    }
                }
            }
            if c.depth {
                for y in 0..h {
                    for x in 0..w {
                        let inside = (y as f32 - cy).abs() <= half && (x as f32 - cx).abs() <= half;
                        depth.push(if inside {
                            0.4
                        } else {
                            0.8 - 0.2 * (y as f32 / h as f32)
                        });
                    }
                }
            }
            for k in 0..3 {
                points.extend_from_slice(&[p[0], p[1], 0.05 * k as f32]);
            }
        }
        let frames = Frames::new(t, 3, h, w, rgb).map_err(|e| DataError::Config(e.to_string()))?;
        let depth = if c.depth {
            Some(Frames {
                t,
                channels: 1,
                height: h,
                width: w,
                data: depth,
            })
        } else {
            None
        };
        let meta = DemoMeta {
            scene: c.scene.clone(),
            task_id: task.id.clone(),
            domain: domain.as_str().into(),
            demonstrator: if domain.is_human() {
                format!("human-{}", demo_index % 4)
            } else {
                c.robot.clone()
            },
            kind: if domain.is_human() {
                "human".into()
            } else {
                "teleoperated".into()
            },
            background,
            seed,
            robot: c.robot.clone(),
            objects: task.objects.clone(),
            generator: self.generator(),
        };
        if domain.is_human() {
            return Ok(Demo::Human(HumanDemo {
                frames,
                depth,
                meta,
            }));
        }
        let mut actions = Vec::with_capacity(t * c.action_dim);
        for step in 0..t {
            let next = (step + 1).min(t - 1);
            for d in 0..c.action_dim {
                let v = if d < 2 {
                    (points[next * 9 + d] - points[step * 9 + d]) * crate::file::RATE_HZ as f32
                } else {
                    0.0
                };
                actions.push(v);
            }
        }
        let final_pose = points[(t - 1) * 9..t * 9].to_vec();
        let contact = points[(t / 2) * 9..(t / 2) * 9 + 9].to_vec();
        Ok(Demo::Robot(RobotDemo {
            frames,
            depth,
            states: Sequence {
                t,
                dim: 9,
                data: points,
            },
            actions: Sequence {
                t,
                dim: c.action_dim,
                data: actions,
            },
            gripper: if c.gripper {
                (0..t).map(|s| if s >= t / 2 { 1.0 } else { 0.0 }).collect()
            } else {
                Vec::new()
            },
            final_pose,
            contact_pose: Some(contact),
            meta,
        }))
    }
}
