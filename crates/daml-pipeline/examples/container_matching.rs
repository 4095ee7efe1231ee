//! Can the cpu preset's conv stack tell, from one frame of the human video, which container
//! of the robot's scene is the target? A supervised probe on a placing dataset, without
//! meta-learning.
//!
//! DAML has to do this matching through one gradient step: the human video's containers
//! stand in other slots than the robot's, so the video names the target only by its looks
//! (the container the item ends in), and the robot has to find those looks in its own
//! scene. This probe trains a plain feed-forward network on the same decision, with direct
//! supervision: the feature points of the human demo's last frame (the item in the target
//! container) and of the robot demo's first frame go through a small MLP to the slot (left,
//! middle, right, from the robot demo's final gripper position) of the target container in
//! the robot's scene. Chance is 33 %.
//!
//! If this probe learns the matching on the validation objects, the representation (the
//! conv stack and its soft-argmax feature points at 64x64) carries what identification
//! needs, and placing's failure is in what the inner step makes of it. If it does not, the
//! representation or the data is the bottleneck, whatever the learner.
//!
//! It reports, every `every` iterations, the validation accuracy with the task's own human
//! demo, with a *shuffled* one (the human demo of another validation task: a network that
//! reads the video falls to chance or below), and on training tasks.
//!
//! ```text
//! cargo run --release -p daml-pipeline --features diagnostics --example container_matching -- DATA_DIR \
//!     [iterations=3000] [every=250] [batch=32] [lr=0.001] [seed=0] [filters=16] \
//!     [strides=2,2,1] [human=last|none|robot] [hidden=100] [hue=0] [head=mlp|shared|end-point] \
//!     [train_tasks=N]
//! ```
//!
//! `hue=H` rotates the hue of both frames of a training pair by one draw from [-H, H] turns
//! (the sampler's shared colour augmentation, `[train.sampler] augmentation`): the same
//! task with containers of new colours, so a network cannot memorise which colour of the
//! training objects names which target.
//!
//! `head=shared` replaces the MLP on all feature points with one rule applied to every
//! channel (see [`Matcher`]); `head=end-point` is that rule with the channels scored by their
//! offsets from where the human video's motion ended (it also reads the human demo's first
//! frame): the `end-point` adaptation loss's relational rule under direct supervision.
//!
//! `train_tasks=N` keeps the first N training tasks (a multiple of 3 keeps whole
//! role-rotation groups): how validation accuracy grows with the number of training objects.
//!
//! `human=none` feeds a blank human frame: the robot's scene alone (with role-rotation
//! training tasks, every training scene is shown with each container as the target, so it
//! cannot be better than chance there).
//!
//! `human=robot` replaces the human demo's last frame with the last frame of *another robot
//! demo* of the same task (never the paired demo itself, whose layout is the robot frame's):
//! the same matching without the domain shift (demonstrator, viewpoint, background, light).
//! If it is much easier than with the human frame, the shift is what the representation
//! fails to bridge; if not, the matching itself is.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use burn::module::{AutodiffModule, Module, Param};
use burn::nn::loss::CrossEntropyLossConfig;
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, Optimizer};
use burn::tensor::backend::Backend;
use burn::tensor::{activation, ElementConversion, Int, Tensor, TensorData};
use burn_autodiff::Autodiff;
use daml_core::Frames;
use daml_data::augment::shift_hsv;
use daml_data::{Dataset, DatasetOptions, Demo, Split};
use daml_learners::baselines::encoder::Encoder;
use daml_nn::{ConvLayerConfig, PatchBackend, PolicyConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Inner = burn_ndarray::NdArray<f32>;
type Train = Autodiff<Inner>;

/// Probe settings, from `key=value` arguments.
struct Settings {
    data: PathBuf,
    iterations: usize,
    every: usize,
    batch: usize,
    lr: f64,
    seed: u64,
    filters: usize,
    strides: Vec<usize>,
    human: HumanFrame,
    hidden: usize,
    hue: f32,
    head: Head,
    train_tasks: Option<usize>,
}

fn settings() -> Result<Settings> {
    let mut args = std::env::args().skip(1);
    let data = PathBuf::from(
        args.next()
            .context("usage: container_matching DATA_DIR [key=value ...]")?,
    );
    let mut s = Settings {
        data,
        iterations: 3000,
        every: 250,
        batch: 32,
        lr: 1e-3,
        seed: 0,
        filters: 16,
        strides: vec![2, 2, 1],
        human: HumanFrame::Last,
        hidden: 100,
        hue: 0.0,
        head: Head::Mlp,
        train_tasks: None,
    };
    for arg in args {
        let (k, v) = arg
            .split_once('=')
            .with_context(|| format!("argument '{arg}' is not key=value"))?;
        let bad = || format!("bad value '{v}' for {k}");
        match k {
            "iterations" => s.iterations = v.parse().with_context(bad)?,
            "every" => s.every = v.parse().with_context(bad)?,
            "batch" => s.batch = v.parse().with_context(bad)?,
            "lr" => s.lr = v.parse().with_context(bad)?,
            "seed" => s.seed = v.parse().with_context(bad)?,
            "filters" => s.filters = v.parse().with_context(bad)?,
            "hidden" => s.hidden = v.parse().with_context(bad)?,
            "hue" => s.hue = v.parse().with_context(bad)?,
            "train_tasks" => s.train_tasks = Some(v.parse().with_context(bad)?),
            "head" => {
                s.head = match v {
                    "mlp" => Head::Mlp,
                    "shared" => Head::Shared,
                    "end-point" => Head::EndPoint,
                    _ => bail!("head must be mlp, shared or end-point, not '{v}'"),
                }
            }
            "strides" => {
                s.strides = v
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, _>>()
                    .with_context(bad)?
            }
            "human" => {
                s.human = match v {
                    "last" => HumanFrame::Last,
                    "none" => HumanFrame::None,
                    "robot" => HumanFrame::Robot,
                    _ => bail!("human must be last, none or robot, not '{v}'"),
                }
            }
            _ => bail!("unknown key '{k}'"),
        }
    }
    Ok(s)
}

/// The probe's head (see [`Matcher`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Head {
    /// An MLP on both frames' feature points.
    Mlp,
    /// One rule for every channel, offsets from a learned reference point.
    Shared,
    /// One rule for every channel, offsets from the human video's motion-weighted end point.
    EndPoint,
}

/// What stands in the probe's place of the human demo's last frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum HumanFrame {
    /// The human demo's last frame.
    Last,
    /// A blank frame: the robot's scene alone.
    None,
    /// The last frame of another robot demo of the task: no domain shift.
    Robot,
}

/// One frame `[3, H, W]` of a demo.
fn frame(demo: &Demo, index: usize) -> Vec<f32> {
    let f = demo.frames();
    let n = f.channels * f.height * f.width;
    f.data[index * n..(index + 1) * n].to_vec()
}

/// The target's slot in the robot's scene (0, 1, 2 from -y to +y: the containers stand
/// 20 cm apart along y), from the mean y of the demo's final gripper points.
fn slot(demo: &Demo) -> Result<usize> {
    let Demo::Robot(r) = demo else {
        bail!("not a robot demo")
    };
    let p = &r.final_pose;
    if p.len() != 9 {
        bail!("final pose has {} values, not 9", p.len());
    }
    let y = (p[1] + p[4] + p[7]) / 3.0;
    Ok(if y < -0.1 {
        0
    } else if y > 0.1 {
        2
    } else {
        1
    })
}

/// A frame `[3, H, W]` with its hue rotated by `dh` turns (a copy; unchanged at 0).
fn recolour(frame: &[f32], [c, h, w]: [usize; 3], dh: f32) -> Vec<f32> {
    if dh == 0.0 {
        return frame.to_vec();
    }
    let mut f = Frames::new(1, c, h, w, frame.to_vec()).expect("a frame of the dataset's shape");
    shift_hsv(&mut f, [dh, 0.0, 0.0]);
    f.data
}

/// The demos of one task the probe needs.
struct TaskFrames {
    /// Robot demos' first frames and their target slots.
    robot: Vec<(Vec<f32>, usize)>,
    /// Human demos' first and last frames (`human=robot`: the robot demos', in the order of
    /// `robot`).
    human: Vec<HumanPair>,
}

/// A human demo's first and last frame.
struct HumanPair {
    first: Vec<f32>,
    last: Vec<f32>,
}

impl HumanPair {
    fn of(demo: &Demo) -> Self {
        HumanPair {
            first: frame(demo, 0),
            last: frame(demo, demo.len() - 1),
        }
    }
}

fn load(dataset: &Dataset, split: Split, source: HumanFrame) -> Result<Vec<TaskFrames>> {
    let mut tasks = Vec::new();
    for t in dataset.tasks_in(split) {
        let mut robot = Vec::new();
        let mut human = Vec::new();
        for &i in &t.robot {
            let d = dataset.demo(i)?.to_demo();
            robot.push((frame(&d, 0), slot(&d)?));
            if source == HumanFrame::Robot {
                human.push(HumanPair::of(&d));
            }
        }
        if source != HumanFrame::Robot {
            for &(_, i) in &t.human {
                let d = dataset.demo(i)?.to_demo();
                human.push(HumanPair::of(&d));
            }
        }
        if !robot.is_empty() && !human.is_empty() {
            tasks.push(TaskFrames { robot, human });
        }
    }
    Ok(tasks)
}

/// Encoder, then one of three heads to three slot logits:
/// * `mlp`: an MLP on both frames' feature points (each channel with weights of its own);
/// * `shared`: the same small MLP on each channel `c` (its points in both frames and its
///   human point's offset from a learned reference point `sum_d softmax(v)_d f_d` of the
///   human frame) gives a score; the softmax of the scores over channels weighs the
///   channels' robot points into one predicted point, and a linear map of that point gives
///   the slot logits. This is the feature gate's way of choosing: a channel chosen by how
///   its own trajectory relates to the others', with one rule for every channel.
/// * `end-point`: the `shared` head with the reference point taken from the human video's
///   motion instead of learned: `sum_d softmax(k m_d)_d f_d` over the last frame's points,
///   `m_d` the squared motion of channel `d` from the video's first frame to its last and
///   `k` a learned sharpness. The reference is where what moved ended (the item, in the
///   target container), and a channel is scored by its offset from it: the relational rule
///   of the `end-point` adaptation loss, under direct supervision.
#[derive(Module, Debug)]
struct Matcher<B: PatchBackend> {
    encoder: Encoder<B>,
    /// `mlp` head: hidden layers, then `out`; the other heads: the per-channel MLP.
    hidden: Vec<Linear<B>>,
    out: Linear<B>,
    /// `shared` head: the reference logits `[C]`.
    reference: Option<Param<Tensor<B, 1>>>,
    /// `end-point` head: the log of the motion weights' sharpness `k`, `[1]`.
    log_sharpness: Option<Param<Tensor<B, 1>>>,
}

/// Inputs of the per-channel heads per channel: the human point, the robot point, the human
/// point's offset from the reference.
const SHARED_INPUTS: usize = 6;

/// The `end-point` head's starting sharpness (feature points span [-1, 1]; a channel that
/// moves by 0.5 gets a logit of 5).
const START_SHARPNESS: f32 = 20.0;

/// A training or probe example: a human demo's first and last frame (or their stand-ins), a
/// robot demo's first frame, and the robot's target slot.
#[derive(Clone, Copy)]
struct Example<'a> {
    first: &'a [f32],
    last: &'a [f32],
    robot: &'a [f32],
    slot: usize,
}

impl<B: PatchBackend> Matcher<B> {
    fn new(policy: &PolicyConfig, hidden: usize, head: Head, device: &B::Device) -> Self {
        let f = policy.feature_dim();
        // per channel: inputs -> hidden -> a score; the slot from the chosen 2-D point.
        let (input, last, out_in) = match head {
            Head::Mlp => (2 * f, hidden, hidden),
            Head::Shared | Head::EndPoint => (SHARED_INPUTS, 1, 2),
        };
        Matcher {
            encoder: Encoder::new(policy, device),
            hidden: vec![
                LinearConfig::new(input, hidden).init(device),
                LinearConfig::new(hidden, last).init(device),
            ],
            out: LinearConfig::new(out_in, 3).init(device),
            reference: (head == Head::Shared)
                .then(|| Param::from_tensor(Tensor::zeros([f / 2], device))),
            log_sharpness: (head == Head::EndPoint)
                .then(|| Param::from_tensor(Tensor::from_floats([START_SHARPNESS.ln()], device))),
        }
    }

    /// Feature points `[K * N, F]` of K stacks of frames `[N, 3, H, W]`.
    fn points(&self, frames: Vec<Tensor<B, 4>>) -> Vec<Tensor<B, 2>> {
        let k = frames.len();
        let [n, c, h, w] = frames[0].dims();
        let all = daml_core::concat::cat(frames, 0).reshape([k * n, 1, c, h, w]);
        let points = self.encoder.forward(all, None); // [KN, 1, F]
        let f = points.dims()[2];
        let points = points.reshape([k * n, f]);
        (0..k).map(|i| points.clone().narrow(0, i * n, n)).collect()
    }

    /// Slot logits `[N, 3]` from the human demo's first and last frames and the robot's
    /// first frame `[N, 3, H, W]` each (the first frame is read by the `end-point` head
    /// only).
    fn forward(
        &self,
        first: Tensor<B, 4>,
        last: Tensor<B, 4>,
        robot: Tensor<B, 4>,
    ) -> Tensor<B, 2> {
        let n = last.dims()[0];
        let (first, human, robot) = if self.log_sharpness.is_some() {
            let mut p = self.points(vec![first, last, robot]).into_iter();
            let first = p.next();
            (first, p.next().expect("human"), p.next().expect("robot"))
        } else {
            let mut p = self.points(vec![last, robot]).into_iter();
            (None, p.next().expect("human"), p.next().expect("robot"))
        };
        let f = human.dims()[1];
        let k = f / 2;
        // [N, 2C] laid out (x_1..x_C, y_1..y_C) -> [N, C, 2]
        let per_channel = |p: Tensor<B, 2>| p.reshape([n, 2, k]).swap_dims(1, 2);
        let hp = per_channel(human.clone());
        let weights = match (&self.reference, &self.log_sharpness, first) {
            (Some(v), _, _) => activation::softmax(v.val().reshape([1, k]), 1).reshape([1, k, 1]),
            (None, Some(log_k), Some(first)) => {
                let motion = (hp.clone() - per_channel(first))
                    .powf_scalar(2.0)
                    .sum_dim(2);
                activation::softmax(motion * log_k.val().exp().reshape([1, 1, 1]), 1)
            }
            _ => {
                let mut z = daml_core::concat::cat(vec![human, robot], 1);
                for layer in &self.hidden {
                    z = activation::relu(layer.forward(z));
                }
                return self.out.forward(z);
            }
        };
        let rp = per_channel(robot);
        let reference = (hp.clone() * weights).sum_dim(1); // [N, 1, 2]
        let offsets = hp.clone() - reference;
        let mut z = daml_core::concat::cat(vec![hp, rp.clone(), offsets], 2); // [N, C, 6]
        for (i, layer) in self.hidden.iter().enumerate() {
            z = layer.forward(z);
            if i + 1 < self.hidden.len() {
                z = activation::relu(z);
            }
        }
        let attention = activation::softmax(z, 1); // [N, C, 1]
        let point = (rp * attention).sum_dim(1).reshape([n, 2]);
        self.out.forward(point)
    }
}

/// A batch of examples as tensors: first, last and robot frames, and the slots.
fn tensors<'a, B: Backend>(
    examples: &[Example<'a>],
    shape: [usize; 3],
    device: &B::Device,
) -> (Tensor<B, 4>, Tensor<B, 4>, Tensor<B, 4>, Tensor<B, 1, Int>) {
    let n = examples.len();
    let [c, h, w] = shape;
    let stack = |part: fn(&Example<'a>) -> &'a [f32]| {
        let data: Vec<f32> = examples
            .iter()
            .flat_map(|e| part(e).iter().copied())
            .collect();
        Tensor::from_data(TensorData::new(data, [n, c, h, w]), device)
    };
    let slots: Vec<i64> = examples.iter().map(|e| e.slot as i64).collect();
    (
        stack(|e| e.first),
        stack(|e| e.last),
        stack(|e| e.robot),
        Tensor::from_data(TensorData::new(slots, [n]), device),
    )
}

/// Every (robot demo, human demo) pair of each task, the human demo taken from task
/// `(i + shift) % n` (shift 0: the task's own); with `skip_same`, the pairs of a robot
/// demo with its own frames (`human=robot`) are left out.
fn all_pairs(tasks: &[TaskFrames], shift: usize, skip_same: bool) -> Vec<Example<'_>> {
    let n = tasks.len();
    let mut pairs = Vec::new();
    for (i, t) in tasks.iter().enumerate() {
        let other = &tasks[(i + shift) % n];
        for (k, (r, slot)) in t.robot.iter().enumerate() {
            for (j, h) in other.human.iter().enumerate() {
                if !(skip_same && shift == 0 && j == k) {
                    pairs.push(Example {
                        first: &h.first,
                        last: &h.last,
                        robot: r,
                        slot: *slot,
                    });
                }
            }
        }
    }
    pairs
}

/// Share of examples whose predicted slot is the robot's target slot.
fn accuracy(
    model: &Matcher<Inner>,
    examples: &[Example],
    shape: [usize; 3],
    blank: &[f32],
    human: HumanFrame,
) -> f64 {
    let device = Default::default();
    let mut right = 0usize;
    for chunk in examples.chunks(64) {
        let chunk: Vec<Example> = chunk
            .iter()
            .map(|&e| {
                if human == HumanFrame::None {
                    Example {
                        first: blank,
                        last: blank,
                        ..e
                    }
                } else {
                    e
                }
            })
            .collect();
        let (first, last, robot, _) = tensors::<Inner>(&chunk, shape, &device);
        let pred = model
            .forward(first, last, robot)
            .argmax(1)
            .reshape([chunk.len()]);
        let pred: Vec<i64> = pred.into_data().to_vec().expect("int predictions");
        right += pred
            .iter()
            .zip(&chunk)
            .filter(|(p, e)| **p == e.slot as i64)
            .count();
    }
    right as f64 / examples.len().max(1) as f64
}

fn main() -> Result<()> {
    let s = settings()?;
    let dataset = Dataset::open(&s.data, &DatasetOptions::default())
        .with_context(|| format!("opening dataset {}", s.data.display()))?;
    if dataset.manifest().scene != "placing" {
        bail!(
            "{}: a {} dataset; the probe needs placing",
            s.data.display(),
            dataset.manifest().scene
        );
    }
    let mut train = load(&dataset, Split::Train, s.human)?;
    if let Some(n) = s.train_tasks {
        train.truncate(n);
    }
    let val = load(&dataset, Split::Validation, s.human)?;
    if train.is_empty() || val.len() < 2 {
        bail!("{}: too few training or validation tasks", s.data.display());
    }
    if s.human == HumanFrame::Robot && train.iter().chain(&val).any(|t| t.robot.len() < 2) {
        bail!(
            "{}: human=robot needs at least two robot demos per task",
            s.data.display()
        );
    }
    let shape = {
        let d = &dataset.manifest().demos[0];
        [3, d.height, d.width]
    };
    let mut counts = [0usize; 3];
    for t in &train {
        for (_, slot) in &t.robot {
            counts[*slot] += 1;
        }
    }
    println!(
        "{}: {} training tasks, {} validation tasks; training target slots {:?}",
        s.data.display(),
        train.len(),
        val.len(),
        counts
    );

    let policy = PolicyConfig {
        conv: s
            .strides
            .iter()
            .map(|&stride| ConvLayerConfig {
                filters: s.filters,
                kernel: 3,
                stride,
            })
            .collect(),
        soft_argmax_scale: Some(4.0),
        ..PolicyConfig::default()
    };
    policy.validate()?;
    let device = Default::default();
    Train::seed(&device, s.seed);
    let mut model = Matcher::<Train>::new(&policy, s.hidden, s.head, &device);
    let mut optim = AdamConfig::new().init();
    let loss_fn = CrossEntropyLossConfig::new().init(&device);
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let blank = vec![0.0f32; shape.iter().product()];

    let skip_same = s.human == HumanFrame::Robot;
    let val_own = all_pairs(&val, 0, skip_same);
    let val_shuffled = all_pairs(&val, 1, skip_same);
    let train_probe: Vec<_> = all_pairs(&train, 0, skip_same)
        .into_iter()
        .step_by(7)
        .take(600)
        .collect();
    let started = Instant::now();
    let mut running = 0.0f64;
    for it in 1..=s.iterations {
        let owned: Vec<([Vec<f32>; 3], usize)> = (0..s.batch)
            .map(|_| {
                let t = &train[rng.random_range(0..train.len())];
                let k = rng.random_range(0..t.robot.len());
                let (r, slot) = &t.robot[k];
                let (first, last) = match s.human {
                    HumanFrame::Last => {
                        let h = &t.human[rng.random_range(0..t.human.len())];
                        (&h.first, &h.last)
                    }
                    HumanFrame::None => (&blank, &blank),
                    // Another robot demo of the task: one of the other n - 1.
                    HumanFrame::Robot => {
                        let n = t.human.len();
                        let h = &t.human[(k + 1 + rng.random_range(0..n - 1)) % n];
                        (&h.first, &h.last)
                    }
                };
                let dh = if s.hue > 0.0 {
                    rng.random_range(-s.hue..=s.hue)
                } else {
                    0.0
                };
                ([first, last, r].map(|f| recolour(f, shape, dh)), *slot)
            })
            .collect();
        let batch: Vec<Example> = owned
            .iter()
            .map(|([first, last, robot], slot)| Example {
                first,
                last,
                robot,
                slot: *slot,
            })
            .collect();
        let (first, last, robot, slots) = tensors::<Train>(&batch, shape, &device);
        let loss = loss_fn.forward(model.forward(first, last, robot), slots);
        running = 0.98 * running + 0.02 * loss.clone().into_scalar().elem::<f64>();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(s.lr, model, grads);
        if it % s.every == 0 || it == s.iterations {
            let m = model.valid();
            println!(
                "it {it:>6}  loss {running:.3}  validation: own demo {:.1} %, shuffled demo {:.1} %  training tasks {:.1} %  ({:.0} s)",
                100.0 * accuracy(&m, &val_own, shape, &blank, s.human),
                100.0 * accuracy(&m, &val_shuffled, shape, &blank, s.human),
                100.0 * accuracy(&m, &train_probe, shape, &blank, s.human),
                started.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
