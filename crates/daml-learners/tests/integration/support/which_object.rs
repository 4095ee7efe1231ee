//! The synthetic "which object?" problem, shared by `tests/integration/which_object.rs` and
//! `examples/which_object.rs`: task identification, the decision Table 1 turns on, without
//! a simulator or a renderer.
//!
//! Each task has two coloured squares, a target and a distractor (from a palette of six
//! colours, or random hues a set distance apart). The robot demo's frames show both
//! squares at random places; its actions point from the robot state to the target. The
//! action-free human video shows the same two squares at other places and a white hand
//! moving onto the target. Only the video says which square is the target, so the policy
//! can only lower its loss below the two-way average by reading it.

use burn_ndarray::NdArray;
use daml_core::{Frames, MetaBatch, MetaLearner, TaskDemos};
use daml_learners::{AdamConfig, Daml, DamlConfig, LossSelection};
use daml_nn::{ActionHeadConfig, ConvLayerConfig, PolicyConfig, RegressionLoss};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The base backend.
pub type B = NdArray<f32>;

const T: usize = 10;
const PALETTE: [[f32; 3]; 6] = [
    [1.0, 0.1, 0.1],
    [0.1, 0.9, 0.1],
    [0.2, 0.3, 1.0],
    [1.0, 0.9, 0.1],
    [0.9, 0.1, 0.9],
    [0.1, 0.9, 0.9],
];

/// The problem and learner settings.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Adaptation loss, by registry name (`temporal`, `linear`, `end-point`, ...).
    pub loss: String,
    /// Initial inner step size (meta-learned).
    pub alpha: f32,
    /// Inner steps.
    pub steps: usize,
    /// Filters per conv layer.
    pub filters: usize,
    /// Image side in pixels.
    pub size: usize,
    /// Seed of the learner and of the training tasks.
    pub seed: u64,
    /// `PolicyConfig::feature_gate`.
    pub gate: bool,
    /// Colours: `None` the six-colour palette, `Some(d)` random hues at least `d` turns apart
    /// (in the placing analog, every two of the three). With random hues the held-out tasks'
    /// colours are new, as the scenes' held-out objects are.
    pub hue_distance: Option<f32>,
    /// The placing analog's training tasks draw their colours from this many fixed triples
    /// (each with a random one of its colours as the target), as the placing scene's draw
    /// their containers from 43 groups of 3; `None`: fresh colours for every task.
    pub groups: Option<usize>,
    /// Robot frames show the arm moving along a straight path to the target (in the
    /// placing analog: a grey gripper holding the white item, as in the placing scene).
    pub arm: bool,
    /// The placing analog's human video shows a forearm (a skin-coloured strip from the
    /// image's bottom edge to the item) carrying the item, as the placing scene's human
    /// demonstrator does.
    pub human_arm: bool,
    /// A 20-mode mixture action head instead of regression.
    pub mixture: bool,
    /// Three 3x3 conv layers with these strides (the cpu preset's are 2, 2, 1) instead of
    /// two stride-1 layers.
    pub strides: Option<[usize; 3]>,
    /// The placing analog: three static squares (containers) and, in the human video, a
    /// small white item carried from the bottom centre onto the target's centre, where it
    /// covers only the middle of the square. No square moves, and the target's visible
    /// pixels keep their centroid, so only the relation "the item ends on this square" marks
    /// the target (as in the placing scene, where the container stays still).
    pub placing: bool,
    /// `PolicyConfig::soft_argmax_null`.
    pub null: bool,
    /// The temporal loss's `pairwise_distances` option.
    pub pairwise: bool,
    /// `PolicyConfig::adapted_params`.
    pub adapted: daml_nn::AdaptedParams,
    /// A final-pose head (the target's centre, 2 values) reading one attended feature point
    /// (`PolicyConfig::pose_attention`), whose logits are all the inner step adapts; the
    /// prediction is fed to the action layers as in the scenes' policies.
    pub pose_attention: bool,
    /// A final-pose head as with `pose_attention`, reading the point of an adapted template
    /// on the first conv layer's activations (`PolicyConfig::pose_template`) instead, which
    /// is all the inner step adapts.
    pub pose_template: bool,
    /// The `end-point` loss's `hold_features` option.
    pub hold_features: bool,
    /// The `temporal` and `linear` losses' `template_mass` option (default radius).
    pub template_mass: bool,
    /// The `temporal` loss's `bias` option (learned biases in its convolutions).
    pub loss_bias: bool,
    /// A final-pose head (the target's centre) on all the feature points, supervised on the
    /// first frame with weight 5 and fed to the action layers, as in the placing scene's
    /// policy (`aux_poses = ["final"]`, `aux_weight = 5`, `aux_first_frame_only`).
    pub final_pose: bool,
    /// Meta-learn the inner step size (`DamlConfig::learn_inner_lr`); false keeps `alpha`.
    pub learn_alpha: bool,
}

impl Default for Problem {
    /// Six colours, 16x16 pixels, two stride-1 conv layers of 8 filters, temporal loss.
    fn default() -> Self {
        Problem {
            loss: "temporal".into(),
            alpha: 0.1,
            steps: 1,
            filters: 8,
            size: 16,
            seed: 1,
            gate: false,
            hue_distance: None,
            groups: None,
            arm: false,
            human_arm: false,
            mixture: false,
            strides: None,
            placing: false,
            null: false,
            pairwise: false,
            adapted: daml_nn::AdaptedParams::All,
            pose_attention: false,
            pose_template: false,
            hold_features: false,
            template_mass: false,
            loss_bias: false,
            final_pose: false,
            learn_alpha: true,
        }
    }
}

/// Side of a square in pixels: an eighth of the image, at least 2.
fn side(size: usize) -> usize {
    (size / 8).max(2)
}

/// Two non-overlapping square positions (top-left pixels).
fn places(rng: &mut ChaCha8Rng, size: usize) -> [[usize; 2]; 2] {
    let q = side(size);
    loop {
        let mut p = || {
            [
                rng.random_range(0..=size - q),
                rng.random_range(0..=size - q),
            ]
        };
        let (a, b) = (p(), p());
        if a[0].abs_diff(b[0]) > q + 1 || a[1].abs_diff(b[1]) > q + 1 {
            return [a, b];
        }
    }
}

fn paint(frames: &mut Frames, t: usize, at: [usize; 2], colour: [f32; 3]) {
    let s = frames.width;
    let q = side(s);
    for (c, v) in colour.iter().enumerate() {
        for dy in 0..q {
            for dx in 0..q {
                frames.data[((t * 3 + c) * s + at[1] + dy) * s + at[0] + dx] = *v;
            }
        }
    }
}

fn scene(size: usize, at: [[usize; 2]; 2], colours: [[f32; 3]; 2]) -> Frames {
    let mut f = Frames::zeros(T, 3, size, size);
    f.data.iter_mut().for_each(|v| *v = 0.3);
    for t in 0..T {
        for k in 0..2 {
            paint(&mut f, t, at[k], colours[k]);
        }
    }
    f
}

/// Image position in [-1, 1] of a square's centre.
fn centre(at: [usize; 2], size: usize) -> [f32; 2] {
    let q = side(size) as f32;
    at.map(|p| (p as f32 + q / 2.0) / size as f32 * 2.0 - 1.0)
}

pub fn task(rng: &mut ChaCha8Rng, o: &Problem, colours: [[f32; 3]; 2]) -> TaskDemos {
    let size = o.size;
    // Human video: squares elsewhere, a white hand moving onto the target.
    let human_at = places(rng, size);
    let mut human = scene(size, human_at, colours);
    let q = side(size);
    let start = [
        rng.random_range(0..=size - q),
        rng.random_range(0..=size - q),
    ];
    for t in 0..T {
        let a = t as f32 / (T - 1) as f32;
        let hand = [0, 1].map(|i| {
            (start[i] as f32 + a * (human_at[0][i] as f32 - start[i] as f32)).round() as usize
        });
        paint(&mut human, t, hand, [1.0, 1.0, 1.0]);
    }
    // Robot demo: the squares, and actions from the state to the target.
    let robot_at = places(rng, size);
    let goal = centre(robot_at[0], size);
    let mut robot = scene(size, robot_at, colours);
    let states: Vec<f32> = if o.arm {
        arm_path(rng, &mut robot, goal, false)
    } else {
        (0..T * 2).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    };
    let actions: Vec<f32> = (0..T * 2).map(|i| goal[i % 2] - states[i]).collect();
    super::synthetic_task("which".into(), human, robot, states, actions)
}

/// `n` pairwise non-overlapping square positions (top-left pixels).
fn places_n(rng: &mut ChaCha8Rng, size: usize, n: usize) -> Vec<[usize; 2]> {
    let q = side(size);
    'retry: loop {
        let mut at: Vec<[usize; 2]> = Vec::with_capacity(n);
        for _ in 0..n {
            let p = [
                rng.random_range(0..=size - q),
                rng.random_range(0..=size - q - q / 2 - 1),
            ];
            if !at
                .iter()
                .all(|a| a[0].abs_diff(p[0]) > q + 1 || a[1].abs_diff(p[1]) > q + 1)
            {
                continue 'retry;
            }
            at.push(p);
        }
        return at;
    }
}

/// A small square (half a container's side) centred on `centre` pixels.
fn paint_item(frames: &mut Frames, t: usize, centre: [f32; 2]) {
    let s = frames.width;
    let q = (side(s) / 2).max(1);
    let at = centre.map(|c| (c - q as f32 / 2.0).round().clamp(0.0, (s - q) as f32) as usize);
    for c in 0..3 {
        for dy in 0..q {
            for dx in 0..q {
                frames.data[((t * 3 + c) * s + at[1] + dy) * s + at[0] + dx] = 1.0;
            }
        }
    }
}

/// A skin-coloured strip, a container's side wide, from the middle of the image's bottom
/// edge up to `centre` pixels: the forearm of [`Problem::human_arm`].
fn paint_forearm(frames: &mut Frames, t: usize, centre: [f32; 2]) {
    const SKIN: [f32; 3] = [0.9, 0.7, 0.55];
    let s = frames.width;
    let radius = side(s) as f32 / 2.0;
    let bottom = [s as f32 / 2.0, s as f32];
    let d = [centre[0] - bottom[0], centre[1] - bottom[1]];
    let len2 = (d[0] * d[0] + d[1] * d[1]).max(1e-6);
    for y in 0..s {
        for x in 0..s {
            let p = [x as f32 + 0.5 - bottom[0], y as f32 + 0.5 - bottom[1]];
            let u = ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0);
            let off = [p[0] - u * d[0], p[1] - u * d[1]];
            if off[0] * off[0] + off[1] * off[1] <= radius * radius {
                for (c, v) in SKIN.iter().enumerate() {
                    frames.data[((t * 3 + c) * s + y) * s + x] = *v;
                }
            }
        }
    }
}

/// [`Problem::arm`]: robot states on a straight path from a random start to 0.8 of the way
/// to `goal`, each frame showing a grey arm there, holding the white item at its centre if
/// `holding` (the placing analog). Returns the states (x, y per frame).
fn arm_path(rng: &mut ChaCha8Rng, robot: &mut Frames, goal: [f32; 2], holding: bool) -> Vec<f32> {
    let size = robot.width;
    let q = side(size);
    let start = [
        rng.random_range(-1.0f32..1.0),
        rng.random_range(-1.0f32..1.0),
    ];
    let mut states = Vec::with_capacity(T * 2);
    for t in 0..T {
        let a = 0.8 * t as f32 / (T - 1) as f32;
        let p = [0, 1].map(|i| start[i] + a * (goal[i] - start[i]));
        let px = p.map(|v| (((v + 1.0) / 2.0) * (size - q) as f32).round() as usize);
        paint(robot, t, px, [0.6, 0.6, 0.6]);
        if holding {
            paint_item(robot, t, px.map(|v| v as f32 + q as f32 / 2.0));
        }
        states.extend(p);
    }
    states
}

/// The placing analog's task (see [`Problem::placing`]); `colours[0]` is the target.
pub fn placing_task(rng: &mut ChaCha8Rng, o: &Problem, colours: &[[f32; 3]]) -> TaskDemos {
    let size = o.size;
    let q = side(size) as f32;
    let paint_all = |f: &mut Frames, at: &[[usize; 2]]| {
        for t in 0..T {
            for (p, c) in at.iter().zip(colours) {
                paint(f, t, *p, *c);
            }
        }
    };
    let fresh = || {
        let mut f = Frames::zeros(T, 3, size, size);
        f.data.iter_mut().for_each(|v| *v = 0.3);
        f
    };
    // Human video: the item goes from the bottom centre onto the target's centre.
    let human_at = places_n(rng, size, colours.len());
    let mut human = fresh();
    paint_all(&mut human, &human_at);
    let start = [size as f32 / 2.0, size as f32 - q / 2.0];
    let end = human_at[0].map(|p| p as f32 + q / 2.0);
    for t in 0..T {
        let a = (t as f32 / (T - 2) as f32).min(1.0);
        let at = [0, 1].map(|i| start[i] + a * (end[i] - start[i]));
        if o.human_arm {
            paint_forearm(&mut human, t, at);
        }
        paint_item(&mut human, t, at);
    }
    // Robot demo: the squares elsewhere, and actions from the state to the target.
    let robot_at = places_n(rng, size, colours.len());
    let goal = centre(robot_at[0], size);
    let mut robot = fresh();
    paint_all(&mut robot, &robot_at);
    let states: Vec<f32> = if o.arm {
        arm_path(rng, &mut robot, goal, true)
    } else {
        (0..T * 2).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    };
    let actions: Vec<f32> = (0..T * 2).map(|i| goal[i % 2] - states[i]).collect();
    let mut task = super::synthetic_task("placing".into(), human, robot, states, actions);
    task.robot.final_pose = goal.to_vec();
    task
}

/// Three colours for a placing analog task, `[0]` the target: distinct palette colours, or
/// random hues every two at least [`Problem::hue_distance`] apart.
pub fn placing_colours(rng: &mut ChaCha8Rng, o: &Problem) -> [[f32; 3]; 3] {
    if let Some(d) = o.hue_distance {
        let hues = loop {
            let h: [f32; 3] = std::array::from_fn(|_| rng.random_range(0.0f32..1.0));
            let apart = |a: f32, b: f32| (a - b).abs().min(1.0 - (a - b).abs()) >= d;
            if apart(h[0], h[1]) && apart(h[0], h[2]) && apart(h[1], h[2]) {
                break h;
            }
        };
        return hues.map(hsv);
    }
    let a = rng.random_range(0..PALETTE.len());
    let b = (a + rng.random_range(1..PALETTE.len())) % PALETTE.len();
    let c = loop {
        let c = rng.random_range(0..PALETTE.len());
        if c != a && c != b {
            break c;
        }
    };
    [PALETTE[a], PALETTE[b], PALETTE[c]]
}

/// The [`Problem::groups`] fixed colour triples of the placing analog's training tasks,
/// from their own seed.
fn colour_groups(o: &Problem, n: usize) -> Vec<[[f32; 3]; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed.wrapping_add(7_000));
    (0..n).map(|_| placing_colours(&mut rng, o)).collect()
}

/// One of `groups` with a random one of its colours as the target (moved to `[0]`).
fn group_colours(rng: &mut ChaCha8Rng, groups: &[[[f32; 3]; 3]]) -> [[f32; 3]; 3] {
    let mut c = groups[rng.random_range(0..groups.len())];
    c.swap(0, rng.random_range(0..3));
    c
}

fn hsv(h: f32) -> [f32; 3] {
    let (s, v) = (0.8f32, 0.9f32);
    let k = |n: f32| {
        let k = (n + h * 6.0) % 6.0;
        v - v * s * k.min(4.0 - k).clamp(0.0, 1.0)
    };
    [k(5.0), k(3.0), k(1.0)]
}

pub fn colours(rng: &mut ChaCha8Rng, o: &Problem) -> [[f32; 3]; 2] {
    match o.hue_distance {
        None => {
            let a = rng.random_range(0..PALETTE.len());
            let b = (a + rng.random_range(1..PALETTE.len())) % PALETTE.len();
            [PALETTE[a], PALETTE[b]]
        }
        Some(d) => loop {
            let (a, b) = (rng.random_range(0.0f32..1.0), rng.random_range(0.0f32..1.0));
            let dist = (a - b).abs().min(1.0 - (a - b).abs());
            if dist >= d {
                return [hsv(a), hsv(b)];
            }
        },
    }
}

pub fn config(o: &Problem) -> DamlConfig {
    DamlConfig {
        policy: PolicyConfig {
            image_height: o.size,
            image_width: o.size,
            conv: if let Some(strides) = o.strides {
                strides
                    .map(|stride| ConvLayerConfig {
                        filters: o.filters,
                        kernel: 3,
                        stride,
                    })
                    .to_vec()
            } else {
                vec![
                    ConvLayerConfig {
                        filters: o.filters,
                        kernel: 3,
                        stride: 1,
                    };
                    2
                ]
            },
            state_dim: 2,
            bias_transform_dim: 8,
            hidden: vec![32, 32],
            action_dim: 2,
            soft_argmax_scale: Some(4.0),
            feature_gate: o.gate,
            soft_argmax_null: o.null,
            adapted_params: if o.pose_attention {
                daml_nn::AdaptedParams::PoseAttention
            } else if o.pose_template {
                daml_nn::AdaptedParams::PoseTemplate
            } else {
                o.adapted
            },
            pose_attention: o.pose_attention,
            pose_template: o.pose_template,
            aux_poses: if o.pose_attention || o.pose_template || o.final_pose {
                vec![daml_core::AuxPose::Final]
            } else {
                Vec::new()
            },
            pose_dim: 2,
            action_head: if o.mixture {
                ActionHeadConfig::Mixture {
                    modes: 20,
                    test_samples: 1,
                }
            } else {
                ActionHeadConfig::Regression {
                    loss: RegressionLoss::Mse,
                }
            },
            ..PolicyConfig::default()
        },
        loss: LossSelection {
            name: o.loss.clone(),
            options: {
                let mut options = serde_json::Map::new();
                if o.pairwise {
                    options.insert("pairwise_distances".into(), true.into());
                }
                if o.hold_features {
                    options.insert("hold_features".into(), true.into());
                }
                if o.template_mass {
                    options.insert("template_mass".into(), serde_json::json!({}));
                }
                if o.loss_bias {
                    options.insert("bias".into(), true.into());
                }
                if options.is_empty() {
                    serde_json::Value::Null
                } else {
                    options.into()
                }
            },
        },
        inner_lr: o.alpha,
        learn_inner_lr: o.learn_alpha,
        aux_weight: if o.final_pose {
            5.0
        } else {
            DamlConfig::default().aux_weight
        },
        aux_first_frame_only: o.final_pose,
        inner_steps: o.steps,
        adam: AdamConfig {
            lr: 2e-3,
            ..AdamConfig::default()
        },
        seed: o.seed,
        ..DamlConfig::default()
    }
}

/// One held-out task and its mirrored twin (the same squares, roles swapped).
pub struct HeldOut {
    /// The task.
    pub own: TaskDemos,
    /// The mirrored task, whose human video is the shuffled control.
    pub mirrored: TaskDemos,
}

/// `n` held-out tasks from their own seed.
pub fn held_out(o: &Problem, n: usize) -> Vec<HeldOut> {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    (0..n)
        .map(|_| {
            if o.placing {
                let c = placing_colours(&mut rng, o);
                let own = placing_task(&mut rng, o, &c);
                let mirrored = placing_task(&mut rng, o, &[c[1], c[0], c[2]]);
                return HeldOut { own, mirrored };
            }
            let c = colours(&mut rng, o);
            let own = task(&mut rng, o, c);
            let mirrored = task(&mut rng, o, [c[1], c[0]]);
            HeldOut { own, mirrored }
        })
        .collect()
}

/// A meta-batch of `n` fresh training tasks.
pub fn training_batch(rng: &mut ChaCha8Rng, o: &Problem, n: usize) -> MetaBatch {
    let groups = o.groups.map(|g| colour_groups(o, g));
    MetaBatch {
        tasks: (0..n)
            .map(|_| {
                if o.placing {
                    let c = match &groups {
                        Some(groups) => group_colours(rng, groups),
                        None => placing_colours(rng, o),
                    };
                    return placing_task(rng, o, &c);
                }
                let c = colours(rng, o);
                task(rng, o, c)
            })
            .collect(),
    }
}

/// Mean held-out behavioural-cloning losses and the identification rate.
#[derive(Debug, Clone, Copy)]
pub struct Measure {
    /// After adapting on the task's own video.
    pub own: f64,
    /// After adapting on the mirrored task's video.
    pub mirrored: f64,
    /// Theta, no inner step.
    pub unadapted: f64,
    /// Share of tasks where the own video gives the lower loss (chance 0.5).
    pub identification: f64,
}

fn single(t: TaskDemos) -> MetaBatch {
    MetaBatch { tasks: vec![t] }
}

/// Measures `learner` on the held-out tasks.
pub fn measure(learner: &Daml<B>, test: &[HeldOut]) -> Measure {
    let theta = learner.theta();
    let (mut own, mut mirrored, mut unadapted, mut wins) = (0.0, 0.0, 0.0, 0);
    for t in test {
        let own_batch = single(t.own.clone());
        let a = learner.evaluate(&own_batch).unwrap().bc_loss;
        let swapped = TaskDemos {
            human: t.mirrored.human.clone(),
            ..t.own.clone()
        };
        let m = learner.evaluate(&single(swapped)).unwrap().bc_loss;
        let u = learner.outer_objective(&theta, &own_batch).unwrap().bc_loss;
        own += a;
        mirrored += m;
        unadapted += u;
        wins += usize::from(a < m);
    }
    let n = test.len() as f64;
    Measure {
        own: own / n,
        mirrored: mirrored / n,
        unadapted: unadapted / n,
        identification: wins as f64 / n,
    }
}
