//! Closed-loop evaluation of a meta-trained run on held-out objects (the paper's protocol).
//!
//! For each held-out task (one per novel target object) the evaluation records **one** human
//! demo by a demonstrator of the evaluation pool (never seen in meta-training), adapts the
//! selected model to it once (Algorithm 2), and runs `trials` closed-loop rollouts of the
//! adapted policy at the scene's control rate from different initial object placements. Each
//! episode is judged by the scene's success criterion; a failure is either a *misidentified
//! task* (the gripper went for or moved a distractor) or a *control failure* (right object,
//! task not done).
//!
//! The human demo is subsampled to the training frame count and, like the policy's
//! observations, quantised to 8 bits exactly as the dataset stores images; robot states are
//! normalised with the training-split statistics saved in the checkpoint.
//!
//! The policy's action drives the world through the `daml_sim::ActionInterface` of the
//! dataset's robot demos: a teleoperated robot's (PR2) action is the scene's control and is
//! applied as it is; a kinesthetically taught robot's (Sawyer) action is a commanded tool pose
//! (9-D gripper points), run under the appendix's protocol (`daml_sim::pose_control`: the
//! first frame's predicted final pose is reached, the predicted poses are followed, the
//! gripper opens; [`EvalConfig::pose_control`]). The same holds for closed-loop validation
//! during meta-training (with the default protocol).
//!
//! With [`EvalConfig::controls`] (the default) every task is also evaluated under three
//! control [`Condition`]s, from the same initial placements (paired trials):
//!
//! * `unadapted`: theta without any inner step (how much does the demo help?);
//! * `shuffled`: adapted to a human demo of the *mirrored* task (target and first distractor
//!   swapped) and scored against the original task: a policy that follows the video mostly
//!   fails as *misidentified*, one that ignores it scores about chance;
//! * `oracle`: adapted to a robot-domain demo of the same task (no domain shift).
//!
//! **Conditioned on a robot demo** (`domain = "robot"`, Table 3: no domain shift): the
//! conditioning demo of every condition is a robot demo of the task recorded by the scripted
//! expert, given to the learner *with* its states and actions through
//! [`MetaLearner::adapt_on_robot_demo`]. A learner that adapts on videos only (the default
//! of that method; DAML with the linear or temporal loss, the baselines) sees its frames:
//! the paper's video-only conditioning. DAML with the behavioural-cloning inner loss (`bc`,
//! MIL with actions) clones its actions. The demo is subsampled to the training frame count
//! like a video, its images quantised and its states normalised as the sampler's are.
//! `shuffled` is the mirrored task's robot demo; `oracle`, which elsewhere takes the domain
//! shift away, has no shift to take away here: it is a *second* robot demo of the task
//! (another seed, the oracle's seed of the other domains), through the same method, so the
//! gap between `adapted` and `oracle` is the spread between two demos of one task.
//!
//! Every episode records which object (pushing) or container (placing) the arm chose first
//! ([`EpisodeResult::chosen`]; the target is index 0), and each condition's summary the
//! fraction of choosing episodes that chose the target.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use daml_core::{
    Action, AdaptedPolicy, DemoMeta, Frames, HumanDemo, MetaLearner, Registry, RobotDemo, Sequence,
};
use daml_data::file::{dequantise, quantise};
use daml_data::{
    write_demo_file, Demo, Domain as DataDomain, Manifest, StateNormalization, StoredDemo,
};
use daml_learners::LearnerConstructor;
use daml_losses::LossConstructor;
use daml_nn::PatchBackend;
use daml_render::Resolution;
use daml_sim::{
    rollout, ActionInterface, ActorSpec, Controller, Domain, Observation, OutcomeCounts,
    OutcomeKind, PoseProtocol, SceneKind, SimConfig, SimSource, SimSourceConfig, Split, TaskSpec,
    World,
};
use serde::{Deserialize, Serialize};

use crate::io::{progress_bar, read_json, write_json};
use crate::train::{load_learner, read_checkpoint, Checkpoint};
use crate::{PipelineError, Result};

/// Settings of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Rollouts per held-out object (default 3, the paper's).
    pub trials: u32,
    /// Held-out tasks to evaluate (default `None`: all, i.e. 12 pushing, 15 placing, 15
    /// pick-and-place objects).
    pub max_tasks: Option<usize>,
    /// Domain of the conditioning demo (default `human-same-view`, Table 1;
    /// `human-other-room`, Table 2; `robot`: a robot demo with its actions, Table 3, see
    /// the module docs for what each condition then adapts on).
    pub domain: DataDomain,
    /// Which checkpoint: `best` (model selection by validation loss, default) or `last`.
    pub checkpoint: String,
    /// Rollouts to record (default 4): an MCAP file each, and a GIF side by side with the
    /// human demo.
    pub gifs: usize,
    /// Seed of the human demos and initial placements (default 1000, distinct from the
    /// training data seeds).
    pub seed: u64,
    /// Also evaluate the control conditions `unadapted`, `shuffled` and `oracle` (default
    /// true; false evaluates the adapted policy only, a quarter of the rollouts).
    pub controls: bool,
    /// Length of each closed-loop episode in control steps (default `None`: the scene's own,
    /// which is also the length of its demos: pushing 60, placing 40, pick-and-place 90).
    /// A longer episode tells a policy that is slower than the expert from one that goes
    /// to the wrong place; every condition gets the same length.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episode_steps: Option<usize>,
    /// The other room's background of the conditioning human demos (default `split`: the
    /// simulator's rule, a novel background 11 or 12 from the demo's seed; `seen`: a
    /// training background; `novel-1`, `novel-2`: background 11, 12; see
    /// [`EvalBackground`]). Only for `domain = "human-other-room"`. Left out of the
    /// serialised settings at its default, so the fingerprints of cells made before the
    /// option existed stay valid.
    #[serde(skip_serializing_if = "EvalBackground::is_split")]
    pub background: EvalBackground,
    /// The test protocol of a policy whose action is a commanded tool pose (a dataset of
    /// kinesthetic robot demos, `robot = "sawyer"`): reach the predicted final pose, follow
    /// the predicted poses, open the gripper (`daml_sim::PoseProtocol`, defaults there: 1 cm
    /// and 0.1 rad, 20 reach steps, 15 follow steps). Unused for teleoperated demos, whose
    /// actions are the scene's own control. Left out of the serialised settings at its
    /// default, so the fingerprints of cells made before the option existed stay valid.
    #[serde(skip_serializing_if = "PoseProtocol::is_default")]
    pub pose_control: PoseProtocol,
    /// For teleoperated demos' policies: the arm first goes to the pose the policy predicts
    /// on the first frame with its first auxiliary pose head (placing: the final pose), as
    /// `pose_control`'s reach stage with the gripper closed, then the policy's own actions
    /// drive it (`daml_sim::ActionInterface::ReachThenNative`; a policy without a pose head
    /// starts with its own actions). The paper's Sawyer protocol begins this way; its PR2
    /// rows do not, so this is a diagnostic of how many failures are control on the way to
    /// a correctly predicted place. Default false (left out of the serialised settings).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reach_final_pose: bool,
    /// Draws of the held-out textures per held-out object in a textured scene (sim-push;
    /// default 1: each held-out task as the simulator lists it). With `n`, the held-out
    /// tasks are the simulator's, then the same objects with each object's texture drawn
    /// again from the held-out textures, `n - 1` times ([`texture_draws`]), draw by draw, so
    /// that `max_tasks` keeps every object about equally often (the paper's 74 sim-push tasks
    /// from 11 meshes: 7 draws, `max_tasks = 74`). Left out of the serialised settings at its
    /// default, so earlier cells' fingerprints stay valid.
    #[serde(skip_serializing_if = "is_one")]
    pub texture_draws: u32,
    /// Parameters the inner step leaves at theta in this evaluation, on top of the run's
    /// own `daml.policy.frozen_in_inner_step` (names or dotted prefixes, as there; DAML runs
    /// only; default empty). With one inner step each parameter moves by its own gradient
    /// at theta, so this shows what the left-out updates did to the trained policy: the
    /// conditions' episodes without them, every other update unchanged. A diagnostic, not
    /// the paper's protocol. Left out of the serialised settings when empty, so earlier
    /// cells' fingerprints stay valid.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frozen_in_inner_step: Vec<String>,
}

fn is_one(v: &u32) -> bool {
    *v == 1
}

/// Which background of the other room (`human-other-room`) the evaluation's human demos are
/// filmed on (Table 2's columns: one seen and two novel backgrounds).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EvalBackground {
    /// The simulator's rule for held-out tasks: novel background 11 or 12, from the demo's
    /// seed (`daml_sim::SimSource::sim_domain`).
    #[default]
    Split,
    /// A background of meta-training: `daml_sim::TRAIN_BACKGROUNDS[seed % 10]` of the demo's
    /// seed (so 1..=10, spread over the tasks).
    Seen,
    /// The first novel background (11).
    #[serde(rename = "novel-1")]
    Novel1,
    /// The second novel background (12).
    #[serde(rename = "novel-2")]
    Novel2,
}

impl EvalBackground {
    /// Whether this is the default ([`EvalBackground::Split`]).
    pub fn is_split(&self) -> bool {
        *self == EvalBackground::Split
    }

    /// The background of a demo recorded from `seed` (`None`: the simulator's rule).
    pub fn background(self, seed: u64) -> Option<u32> {
        match self {
            EvalBackground::Split => None,
            EvalBackground::Seen => Some(daml_sim::train_background(seed)),
            EvalBackground::Novel1 => Some(daml_sim::NOVEL_BACKGROUNDS[0]),
            EvalBackground::Novel2 => Some(daml_sim::NOVEL_BACKGROUNDS[1]),
        }
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            trials: 3,
            max_tasks: None,
            domain: DataDomain::HumanSameView,
            checkpoint: "best".into(),
            gifs: 4,
            seed: 1000,
            controls: true,
            episode_steps: None,
            background: EvalBackground::Split,
            pose_control: PoseProtocol::default(),
            reach_final_pose: false,
            texture_draws: 1,
            frozen_in_inner_step: Vec::new(),
        }
    }
}

/// What conditions the policy of an episode.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// Adapted to one human demo of the task (the main number).
    #[default]
    Adapted,
    /// Theta with no inner step.
    Unadapted,
    /// Adapted to a human demo of the mirrored task (target and first distractor swapped),
    /// scored against the original task.
    Shuffled,
    /// Adapted to a robot-domain demo of the task (no domain shift).
    Oracle,
}

impl Condition {
    /// Every condition, the adapted one first.
    pub const ALL: [Condition; 4] = [
        Condition::Adapted,
        Condition::Unadapted,
        Condition::Shuffled,
        Condition::Oracle,
    ];

    /// Its name in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Adapted => "adapted",
            Condition::Unadapted => "unadapted",
            Condition::Shuffled => "shuffled",
            Condition::Oracle => "oracle",
        }
    }
}

/// The results of one condition over all episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ConditionSummary {
    /// Outcome counts.
    pub counts: OutcomeCounts,
    /// Success rate in [0, 1].
    pub success_rate: f64,
    /// Episodes in which the arm chose an object or container ([`EpisodeResult::chosen`]).
    pub chosen: usize,
    /// Of those, the episodes that chose the target.
    pub chosen_target: usize,
    /// `chosen_target / chosen` (`None` when no episode chose anything).
    pub chosen_target_rate: Option<f64>,
    /// Episodes in which this condition and the adapted policy, from the same task, trial
    /// and placements, both chose an object or container (0 for `adapted` itself).
    #[serde(default)]
    pub paired_with_adapted: usize,
    /// Of those, the episodes in which both chose the same one. A policy that reads the
    /// video changes its choice with the video: after the shuffled (mirrored) demo it
    /// chooses the other object, so few are the same; a policy whose choice the video does
    /// not touch chooses the same in all of them, whatever its success rate.
    #[serde(default)]
    pub same_choice_as_adapted: usize,
    /// Pick-and-place: the episodes in which the grip point came within the grasp radius
    /// (3.5 cm) of the item before any grasp ([`EpisodeResult::closest_approach`]); `None`
    /// in scenes without grasping. Of the grasp failures, the others never reached the item.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reached_item: Option<usize>,
}

impl ConditionSummary {
    fn add(
        &mut self,
        outcome: &daml_sim::Outcome,
        chosen: Option<usize>,
        reached_item: Option<bool>,
    ) {
        if let Some(reached) = reached_item {
            *self.reached_item.get_or_insert(0) += usize::from(reached);
        }
        self.counts.add(outcome);
        self.success_rate = self.counts.success_rate();
        if let Some(c) = chosen {
            self.chosen += 1;
            if c == TARGET_INDEX {
                self.chosen_target += 1;
            }
        }
        self.chosen_target_rate =
            (self.chosen > 0).then(|| self.chosen_target as f64 / self.chosen as f64);
    }
}

/// Index of the target object (pushing) or container (placing) in a scene.
pub const TARGET_INDEX: usize = 0;

/// One evaluated episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Held-out task id.
    pub task_id: String,
    /// What conditioned the policy (`adapted`, `unadapted`, `shuffled`, `oracle`).
    #[serde(default)]
    pub condition: Condition,
    /// Trial number (0-based).
    pub trial: u32,
    /// Seed of the episode's initial state (the same for every condition of a trial).
    pub seed: u64,
    /// Demonstrator of the conditioning demo (`none` for the unadapted policy).
    pub demonstrator: String,
    /// Index of the target object or container (always 0).
    #[serde(default)]
    pub target_index: usize,
    /// Index of the object the arm moved first (pushing) or of the container the item was
    /// first released over or landed in (placing, pick-place); `None`: nothing chosen.
    #[serde(default)]
    pub chosen: Option<usize>,
    /// Library id of the chosen object or container.
    #[serde(default)]
    pub chosen_id: Option<u32>,
    /// Where the target stood at the start, on the table (metres; x away from the robot,
    /// y to its left): the target container's centre, or the target object's start. Splits
    /// the failures by the target's place in the scene.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_start: Option<[f64; 2]>,
    /// Pick-and-place: the item's centre minus the grip point (metres; x away from the
    /// robot, y to its left, z up) where they came closest before the first grasp; a grasp
    /// needs them within 3.5 cm as the fingers close ([`World::closest_approach`]). Tells
    /// an arm that never reached the item from a gripper that closed too early or never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closest_approach: Option<[f64; 3]>,
    /// Pick-and-place: the item's centre minus the grip point (metres, as
    /// `closest_approach`) when the gripper was first commanded closed
    /// ([`World::first_close`]). Tells a gripper that closed too high above the item (large
    /// negative z) from one that closed beside it (large x or y); absent where it never
    /// closed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_close: Option<[f64; 3]>,
    /// Pick-and-place: the control step of the first close command.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_close_step: Option<usize>,
    /// Pick-and-place: how far the item had moved on the table from its start at the first
    /// close command (metres): an item the open fingers knocked away before they closed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_close_item_moved: Option<f64>,
    /// Pick-and-place: the item's centre at the start (metres, as `closest_approach`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub item_start: Option<[f64; 3]>,
    /// The pose heads' predictions on the episode's first frame (9-D gripper points each,
    /// in the order of the policy's `aux_poses`; empty without pose heads). With
    /// `item_start`, they tell whether the feature points found the item.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub first_poses: Vec<Vec<f32>>,
    /// `success`, `misidentified-task` or `control-failure`.
    pub outcome: String,
    /// What the success check measured.
    pub reason: String,
    /// Control steps run.
    pub steps: usize,
    /// GIF of the episode beside the human demo, when one was written (an MCAP file of the
    /// rollout with the same stem is written beside it).
    pub gif: Option<String>,
}

/// The result of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Scene.
    pub scene: String,
    /// Robot.
    pub robot: String,
    /// Run directory.
    pub run_dir: PathBuf,
    /// Checkpoint evaluated (`best` or `last`) and its iteration.
    pub checkpoint: String,
    /// Iterations of meta-training of the evaluated model.
    pub iteration: u64,
    /// The settings.
    pub config: EvalConfig,
    /// Held-out tasks evaluated.
    pub tasks: usize,
    /// Outcome counts over the episodes of the adapted policy.
    pub counts: OutcomeCounts,
    /// Success rate of the adapted policy in [0, 1].
    pub success_rate: f64,
    /// Every evaluated condition by name (`adapted`, and with controls `unadapted`,
    /// `shuffled`, `oracle`).
    #[serde(default)]
    pub controls: BTreeMap<String, ConditionSummary>,
}

impl EvalSummary {
    /// The summary of a condition, when it was evaluated.
    pub fn condition(&self, c: Condition) -> Option<&ConditionSummary> {
        self.controls.get(c.name())
    }
}

/// The adapted policy as a controller: normalises states, quantises images like the dataset.
struct NormalisedController {
    policy: Box<dyn AdaptedPolicy>,
    normalization: Option<StateNormalization>,
    /// The pose heads' predictions on the first frame since the last [`Self::reset`].
    first_poses: Option<Vec<Vec<f32>>>,
}

impl NormalisedController {
    /// A new episode: the policy's recurrent state and the first frame's poses cleared.
    fn reset(&mut self) {
        self.policy.reset();
        self.first_poses = None;
    }
}

fn quantised(v: &[f32]) -> Vec<f32> {
    v.iter().map(|x| dequantise(quantise(*x))).collect()
}

impl Controller for NormalisedController {
    fn act(&mut self, obs: &Observation) -> daml_sim::Result<Action> {
        let mut state = obs.state.clone();
        if let Some(n) = &self.normalization {
            for (k, v) in state.iter_mut().enumerate() {
                if let (Some(m), Some(s)) = (n.mean.get(k), n.std.get(k)) {
                    *v = (*v - m) / s;
                }
            }
        }
        let rgb = quantised(&obs.rgb);
        let action = self.policy.act(&rgb, obs.depth.as_deref(), &state)?;
        self.first_poses.get_or_insert_with(|| action.poses.clone());
        Ok(action)
    }
}

/// `t` evenly spaced steps of a demo of `len` steps, the first and the last included.
fn even_indices(len: usize, t: usize) -> Vec<usize> {
    if t <= 1 || len <= 1 {
        vec![0; t.max(1)]
    } else {
        (0..t)
            .map(|i| ((i as f64) * (len - 1) as f64 / (t - 1) as f64).round() as usize)
            .collect()
    }
}

/// `t` evenly spaced frames of a demo, quantised like stored images.
fn subsample(demo: &HumanDemo, t: usize) -> Result<HumanDemo> {
    let idx = even_indices(demo.frames.t, t);
    let pick = |f: &Frames, q: bool| -> Result<Frames> {
        let n = f.channels * f.height * f.width;
        let mut data = Vec::with_capacity(idx.len() * n);
        for &i in &idx {
            let s = &f.data[i * n..(i + 1) * n];
            if q {
                data.extend(quantised(s));
            } else {
                data.extend_from_slice(s);
            }
        }
        Ok(Frames::new(idx.len(), f.channels, f.height, f.width, data)?)
    };
    Ok(HumanDemo {
        frames: pick(&demo.frames, true)?,
        depth: demo.depth.as_ref().map(|d| pick(d, false)).transpose()?,
        meta: demo.meta.clone(),
    })
}

/// The target's start on the table ([`EpisodeResult::target_start`]): container 0 where
/// the scene has containers, else object 0.
fn target_start(world: &World) -> [f64; 2] {
    if world.container_count() > 0 {
        world.container(0).0
    } else {
        let p = world.object_start(0);
        [p[0], p[1]]
    }
}

/// A closed-loop episode that also records what a robot demo holds (frames, depth, states,
/// actions, gripper commands, poses), so it can be written as an MCAP file. The loop is the
/// one of `daml_sim::rollout`, so the outcome is the same.
fn recorded_rollout(
    world: &mut World,
    controller: &mut dyn Controller,
    robot: &str,
) -> Result<(daml_sim::Outcome, usize, RobotDemo)> {
    let total = world.episode_steps();
    let (mut rgb, mut depth, mut states, mut actions, mut gripper) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut h, mut w, mut t, mut action_dim) = (0, 0, 0, 0);
    let state_dim = world.scene().state_dim();
    while world.steps() < total {
        let obs = world.observe()?;
        let res = world.config().resolution;
        (h, w) = (res.height, res.width);
        rgb.extend_from_slice(&obs.rgb);
        if let Some(d) = &obs.depth {
            depth.extend_from_slice(d);
        }
        states.extend_from_slice(&obs.state);
        let action = controller.act(&obs)?;
        action_dim = action.command.len();
        actions.extend_from_slice(&action.command);
        if let Some(c) = action.gripper_close {
            gripper.push(if c { 1.0 } else { 0.0 });
        }
        world.apply(&action)?;
        t += 1;
    }
    let task = world.task();
    let demo = RobotDemo {
        frames: Frames::new(t, 3, h, w, rgb)?,
        depth: if depth.is_empty() {
            None
        } else {
            Some(Frames::new(t, 1, h, w, depth)?)
        },
        states: Sequence::new(t, state_dim, states)?,
        actions: Sequence::new(t, action_dim, actions)?,
        gripper,
        final_pose: world.gripper_points()?.to_vec(),
        contact_pose: world.contact_pose().map(|p| p.to_vec()),
        meta: DemoMeta {
            scene: world.scene().name().into(),
            task_id: task.id(),
            domain: "robot".into(),
            demonstrator: "adapted-policy".into(),
            kind: "policy-rollout".into(),
            background: 0,
            seed: world.seed(),
            robot: robot.into(),
            objects: task.object_ids(),
            generator: concat!("daml-pipeline ", env!("CARGO_PKG_VERSION")).into(),
        },
    };
    Ok((world.outcome(), world.steps(), demo))
}

/// The seed of task `task`'s trial `trial` (`u64::MAX`: its human demo, `u64::MAX - 1`: the
/// human demo of its mirrored task, `u64::MAX - 2`: its robot demo); splitmix64 of the three,
/// kept as it was when the README's numbers were measured.
fn episode_seed(base: u64, task: usize, trial: u64) -> u64 {
    let mut z = base
        ^ (task as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ trial.wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The mirrored task: the same objects with the roles of the target and the first distractor
/// swapped (textures too, in sim-push), and the same item.
pub fn mirrored_task(task: &TaskSpec) -> Result<TaskSpec> {
    let Some((&first, rest)) = task.distractors.split_first() else {
        return Err(PipelineError::Config(format!(
            "task {} has no distractor to swap with the target",
            task.id()
        )));
    };
    let mut distractors = vec![task.target];
    distractors.extend_from_slice(rest);
    let mut textures = task.textures.clone();
    if textures.len() >= 2 {
        textures.swap(0, 1);
    }
    Ok(TaskSpec {
        target: first,
        distractors,
        textures,
        ..task.clone()
    })
}

/// `tasks` followed by `draws - 1` copies in which every object's texture is drawn again
/// from `textures` (deterministically from the target, the draw and the object's place);
/// tasks without textures are refused when `draws > 1`.
pub fn texture_draws(tasks: &[TaskSpec], draws: u32, textures: &[u32]) -> Result<Vec<TaskSpec>> {
    if draws == 0 {
        return Err(PipelineError::Config(
            "texture_draws must be at least 1".into(),
        ));
    }
    if draws > 1 && (textures.is_empty() || tasks.iter().any(|t| t.textures.is_empty())) {
        return Err(PipelineError::Config(format!(
            "texture_draws = {draws}: only a textured scene (sim-push) has textures to draw"
        )));
    }
    let mut out = tasks.to_vec();
    for draw in 1..u64::from(draws) {
        out.extend(tasks.iter().map(|t| {
            TaskSpec {
                textures: (0..t.textures.len())
                    .map(|k| {
                        let pick = episode_seed(u64::from(t.target), k, draw);
                        textures[(pick % textures.len() as u64) as usize]
                    })
                    .collect(),
                ..t.clone()
            }
        }));
    }
    Ok(out)
}

/// A human demo of `task` recorded by `source`, on the background `background` picks.
fn human_demo(
    source: &SimSource,
    task: &TaskSpec,
    domain: DataDomain,
    background: EvalBackground,
    index: u32,
    seed: u64,
) -> Result<HumanDemo> {
    match source.record_spec_on(task, domain, index, seed, background.background(seed))? {
        Demo::Human(h) => Ok(h),
        Demo::Robot(_) => Err(PipelineError::Config("expected a human demo".into())),
    }
}

/// A robot-domain demo of `task` as a conditioning video (its frames, depth and metadata, the
/// way the sampler feeds robot inner demos).
fn robot_video(source: &SimSource, task: &TaskSpec, index: u32, seed: u64) -> Result<HumanDemo> {
    match source.record_spec(task, DataDomain::Robot, index, seed)? {
        Demo::Robot(r) => Ok(HumanDemo {
            frames: r.frames,
            depth: r.depth,
            meta: r.meta,
        }),
        Demo::Human(_) => Err(PipelineError::Config("expected a robot demo".into())),
    }
}

/// A robot-domain demo of `task` with its states and actions (the conditioning demo of the
/// evaluation's `domain = "robot"`).
fn robot_demo(source: &SimSource, task: &TaskSpec, index: u32, seed: u64) -> Result<RobotDemo> {
    match source.record_spec(task, DataDomain::Robot, index, seed)? {
        Demo::Robot(r) => Ok(r),
        Demo::Human(_) => Err(PipelineError::Config("expected a robot demo".into())),
    }
}

/// `t` evenly spaced steps of a robot demo as meta-training's sampler gives them: images
/// quantised like stored ones, states normalised with the training statistics.
fn subsample_robot(
    demo: &RobotDemo,
    t: usize,
    normalization: Option<&StateNormalization>,
) -> Result<RobotDemo> {
    let mut r = demo.select(&even_indices(demo.frames.t, t));
    r.frames.data = quantised(&r.frames.data);
    if let Some(n) = normalization {
        n.apply(&mut r.states)?;
    }
    Ok(r)
}

/// What conditions the policy of one condition of a task.
enum Conditioning {
    /// Nothing: the unadapted policy.
    Nothing,
    /// A video (a human demo, or a robot demo's frames), through [`MetaLearner::adapt`].
    Video(HumanDemo),
    /// A robot demo with its actions, through [`MetaLearner::adapt_on_robot_demo`].
    Robot(RobotDemo),
}

impl Conditioning {
    /// The conditioning demo of `condition` for task number `ti` (see [`EvalConfig::domain`]):
    /// with a human `domain`, human videos (the oracle: a robot demo's frames); with
    /// `robot`, robot demos with their actions (the oracle: another robot demo of the task).
    fn of(
        source: &SimSource,
        task: &TaskSpec,
        condition: Condition,
        trials: &Trials<'_>,
        ti: usize,
    ) -> Result<Conditioning> {
        let index = ti as u32;
        let seed = |k: u64| episode_seed(trials.seed, ti, u64::MAX - k);
        let human = |task: &TaskSpec, k: u64| {
            human_demo(
                source,
                task,
                trials.domain,
                trials.background,
                index,
                seed(k),
            )
        };
        let robot = trials.domain == DataDomain::Robot;
        Ok(match (condition, robot) {
            (Condition::Unadapted, _) => Conditioning::Nothing,
            (Condition::Adapted, false) => Conditioning::Video(human(task, 0)?),
            (Condition::Shuffled, false) => Conditioning::Video(human(&mirrored_task(task)?, 1)?),
            (Condition::Oracle, false) => {
                Conditioning::Video(robot_video(source, task, index, seed(2))?)
            }
            (Condition::Adapted, true) => {
                Conditioning::Robot(robot_demo(source, task, index, seed(0))?)
            }
            (Condition::Shuffled, true) => {
                Conditioning::Robot(robot_demo(source, &mirrored_task(task)?, index, seed(1))?)
            }
            (Condition::Oracle, true) => {
                Conditioning::Robot(robot_demo(source, task, index, seed(2))?)
            }
        })
    }

    /// The demo's frames as a video (for the rollout GIFs), when there is a demo.
    fn video(&self) -> Option<HumanDemo> {
        match self {
            Conditioning::Nothing => None,
            Conditioning::Video(v) => Some(v.clone()),
            Conditioning::Robot(r) => Some(r.video()),
        }
    }

    /// The policy it gives: adapted on `frames` evenly spaced steps of the demo (states
    /// normalised with `normalization`), or theta; and who made the demo (`none`).
    fn adapt(
        &self,
        learner: &dyn MetaLearner,
        frames: usize,
        normalization: Option<&StateNormalization>,
    ) -> Result<(Box<dyn AdaptedPolicy>, String)> {
        Ok(match self {
            Conditioning::Nothing => (learner.unadapted()?, "none".to_string()),
            Conditioning::Video(v) => (
                learner.adapt(&subsample(v, frames)?)?,
                v.meta.demonstrator.clone(),
            ),
            Conditioning::Robot(r) => (
                learner.adapt_on_robot_demo(&subsample_robot(r, frames, normalization)?)?,
                r.meta.demonstrator.clone(),
            ),
        })
    }
}

#[derive(Deserialize)]
struct RunInfoView {
    data_dir: PathBuf,
}

/// The evaluation protocol's world: the simulator source that records the conditioning
/// demos, the robot and the rollouts' settings. [`evaluate`] runs it on the held-out objects;
/// meta-training runs it on the validation objects (`TrainConfig::rollouts`).
pub(crate) struct ClosedLoop {
    source: SimSource,
    robot: String,
    rollout_sim: SimConfig,
    /// Frames of a conditioning video (the training frame count).
    frames: usize,
    /// How the policy's action drives the world, from how the robot demos were recorded
    /// (`daml_sim::ActionInterface::for_demos`: the Sawyer's kinesthetic demos command poses).
    actions: ActionInterface,
}

/// What [`ClosedLoop::run`] runs for every task: the conditions, rollouts per condition, the
/// conditioning demos' domain and the seed of demos and placements.
pub(crate) struct Trials<'a> {
    pub(crate) conditions: &'a [Condition],
    pub(crate) trials: u32,
    pub(crate) domain: DataDomain,
    /// The other room's background of the human demos.
    pub(crate) background: EvalBackground,
    pub(crate) seed: u64,
}

/// Where [`ClosedLoop::run`] writes the MCAP files and GIFs of the first adapted rollouts.
pub(crate) struct Recording<'a> {
    pub(crate) dir: &'a Path,
    pub(crate) gifs: usize,
}

impl ClosedLoop {
    /// The world of `scene` with `robot`, rendered at the learner's image size; episodes of
    /// `episode_steps` control steps (`None`: the scene's own).
    pub(crate) fn new(
        scene: SceneKind,
        robot: &str,
        shapes: &daml_core::DataShapes,
        frames: usize,
        episode_steps: Option<usize>,
    ) -> Result<Self> {
        let sim = SimConfig {
            resolution: Resolution {
                width: shapes.image_width,
                height: shapes.image_height,
            },
            ..SimConfig::default()
        };
        let source = SimSource::new(SimSourceConfig {
            scene,
            robot: robot.into(),
            sim,
            ..Default::default()
        })?;
        // The rollouts' world; the demos keep the scene's length.
        let rollout_sim = SimConfig {
            episode_steps: episode_steps.or(source.config().sim.episode_steps),
            ..source.config().sim
        };
        let actions = ActionInterface::for_demos(source.demo_kind(), PoseProtocol::default());
        Ok(ClosedLoop {
            source,
            robot: robot.into(),
            rollout_sim,
            frames,
            actions,
        })
    }

    /// The same world with `protocol` for pose actions (the default one otherwise), and with
    /// `reach_first`, a teleoperated policy's actions after the protocol's reach stage
    /// ([`EvalConfig::reach_final_pose`]).
    pub(crate) fn with_pose_protocol(self, protocol: PoseProtocol, reach_first: bool) -> Self {
        let actions = match ActionInterface::for_demos(self.source.demo_kind(), protocol) {
            ActionInterface::Native if reach_first => ActionInterface::ReachThenNative(protocol),
            other => other,
        };
        ClosedLoop { actions, ..self }
    }

    /// The tasks of `split` (at most `max_tasks`); an error when there are none.
    pub(crate) fn tasks(&self, split: Split, max_tasks: Option<usize>) -> Result<Vec<TaskSpec>> {
        let mut tasks = self.source.task_specs(split)?;
        if let Some(n) = max_tasks {
            tasks.truncate(n);
        }
        if tasks.is_empty() {
            let which = match split {
                Split::Train => "training",
                Split::Validation => "validation",
                Split::Test => "held-out",
            };
            return Err(PipelineError::Config(format!(
                "scene {} has no {which} objects",
                self.source.config().scene.name()
            )));
        }
        Ok(tasks)
    }

    /// Runs `trials.trials` rollouts of every task under every condition of
    /// `trials.conditions`, from the same placements (paired trials): each task's
    /// conditioning demo is recorded once (seeds from `trials.seed`), the learner adapted to
    /// it once, and its policy reset before every trial.
    pub(crate) fn run(
        &self,
        learner: &dyn MetaLearner,
        normalization: Option<&StateNormalization>,
        tasks: &[TaskSpec],
        trials: &Trials<'_>,
        mut recording: Option<Recording<'_>>,
        bar: &indicatif::ProgressBar,
    ) -> Result<(BTreeMap<Condition, ConditionSummary>, Vec<EpisodeResult>)> {
        let source = &self.source;
        let (conditions, seed) = (trials.conditions, trials.seed);
        let mut summaries: BTreeMap<Condition, ConditionSummary> = BTreeMap::new();
        let mut episodes = Vec::new();
        for (ti, task) in tasks.iter().enumerate() {
            // The demo of the adapted condition, shown beside its recorded rollouts.
            let mut shown: Option<HumanDemo> = None;
            for &condition in conditions {
                let conditioning = Conditioning::of(source, task, condition, trials, ti)?;
                if condition == Condition::Adapted {
                    shown = conditioning.video();
                }
                let (policy, demonstrator) =
                    conditioning.adapt(learner, self.frames, normalization)?;
                let mut controller = NormalisedController {
                    policy,
                    normalization: normalization.cloned(),
                    first_poses: None,
                };
                let summary = summaries.entry(condition).or_default();
                for trial in 0..trials.trials {
                    // The same placements for every condition: the trials are paired.
                    let episode = episode_seed(seed, ti, u64::from(trial));
                    // Nothing carries over from the previous trial (a recurrent state).
                    controller.reset();
                    let mut world = World::new(
                        task,
                        Domain::Robot,
                        ActorSpec::Robot {
                            name: self.robot.clone(),
                            arm: None,
                        },
                        &self.rollout_sim,
                        episode,
                    )?;
                    let target_start = target_start(&world);
                    let item_start = world
                        .closest_approach()
                        .is_some()
                        .then(|| world.object_pose(0).translation);
                    let record = condition == Condition::Adapted
                        && recording.as_ref().is_some_and(|r| r.gifs > 0);
                    let shown = shown.as_ref().filter(|_| record);
                    let mut driver = self.actions.drive(&mut controller, &world);
                    let (outcome, steps, gif) = if let Some(shown) = shown {
                        let (o, n, demo) = recorded_rollout(&mut world, &mut driver, &self.robot)?;
                        let gif = match recording.as_mut() {
                            Some(r) => {
                                r.gifs -= 1;
                                let stem = format!("rollout-{}-trial{trial}", task.id());
                                Some(write_rollout(r.dir, &stem, trial, shown, &demo)?)
                            }
                            None => None,
                        };
                        (o, n, gif)
                    } else {
                        let r = rollout(&mut world, &mut driver, false)?;
                        (r.outcome, r.steps, None)
                    };
                    let chosen = world.chosen();
                    let first_close = world.first_close();
                    summary.add(&outcome, chosen, world.reached_item());
                    episodes.push(EpisodeResult {
                        task_id: task.id(),
                        condition,
                        trial,
                        seed: episode,
                        demonstrator: demonstrator.clone(),
                        target_index: TARGET_INDEX,
                        chosen,
                        chosen_id: world.chosen_id(),
                        target_start: Some(target_start),
                        closest_approach: world.closest_approach(),
                        first_close: first_close.map(|c| c.offset),
                        first_close_step: first_close.map(|c| c.step),
                        first_close_item_moved: first_close.map(|c| c.item_moved),
                        item_start,
                        first_poses: controller.first_poses.take().unwrap_or_default(),
                        outcome: match outcome.kind {
                            OutcomeKind::Success => "success",
                            OutcomeKind::MisidentifiedTask => "misidentified-task",
                            OutcomeKind::ControlFailure => "control-failure",
                        }
                        .into(),
                        reason: outcome.reason.clone(),
                        steps,
                        gif,
                    });
                    bar.inc(1);
                    bar.set_message(format!(
                        "{}: {}/{} successes",
                        condition.name(),
                        summary.counts.success,
                        summary.counts.episodes
                    ));
                }
            }
        }
        pair_with_adapted(&mut summaries, &episodes);
        Ok((summaries, episodes))
    }
}

/// Fills in [`ConditionSummary::paired_with_adapted`] and
/// [`ConditionSummary::same_choice_as_adapted`] of every condition but `adapted` from the
/// episodes (paired by task and trial).
fn pair_with_adapted(
    summaries: &mut BTreeMap<Condition, ConditionSummary>,
    episodes: &[EpisodeResult],
) {
    let adapted: BTreeMap<(&str, u32), usize> = episodes
        .iter()
        .filter(|e| e.condition == Condition::Adapted)
        .filter_map(|e| Some(((e.task_id.as_str(), e.trial), e.chosen?)))
        .collect();
    for e in episodes
        .iter()
        .filter(|e| e.condition != Condition::Adapted)
    {
        let (Some(chosen), Some(&first)) = (e.chosen, adapted.get(&(e.task_id.as_str(), e.trial)))
        else {
            continue;
        };
        if let Some(summary) = summaries.get_mut(&e.condition) {
            summary.paired_with_adapted += 1;
            summary.same_choice_as_adapted += usize::from(chosen == first);
        }
    }
}

/// Writes a recorded rollout as `DIR/STEM.mcap` (open it in Foxglove) and as `DIR/STEM.gif`
/// beside the human demo that conditioned it; returns the GIF's file name.
fn write_rollout(
    dir: &Path,
    stem: &str,
    trial: u32,
    human: &HumanDemo,
    demo: &RobotDemo,
) -> Result<String> {
    let stored = StoredDemo::from_demo(&Demo::Robot(demo.clone()), trial)?;
    write_demo_file(&dir.join(format!("{stem}.mcap")), &stored)?;
    let name = format!("{stem}.gif");
    daml_report::write_side_by_side_gif(
        &dir.join(&name),
        &[
            daml_report::GifPanel {
                label: format!(
                    "{} demo",
                    if human.meta.domain == "robot" {
                        "robot"
                    } else {
                        "human"
                    }
                ),
                frames: &human.frames,
            },
            daml_report::GifPanel {
                label: "robot rollout".into(),
                frames: &demo.frames,
            },
        ],
        3,
        10,
    )?;
    Ok(name)
}

/// Adds `frozen` ([`EvalConfig::frozen_in_inner_step`]) to the checkpoint's policy options;
/// the policy built from them then checks the names.
fn freeze_in_inner_step(ckpt: &mut Checkpoint, frozen: &[String]) -> Result<()> {
    if frozen.is_empty() {
        return Ok(());
    }
    if ckpt.config.learner != "daml" {
        return Err(PipelineError::Config(format!(
            "frozen_in_inner_step: only a DAML run's inner step updates parameters (this run's learner is '{}')",
            ckpt.config.learner
        )));
    }
    let list = &mut ckpt.config.daml.policy.frozen_in_inner_step;
    for name in frozen {
        if !list.contains(name) {
            list.push(name.clone());
        }
    }
    Ok(())
}

/// Evaluates the run in `run_dir` on the held-out objects of its scene and writes
/// `summary.json`, `episodes.json` and GIFs into `out_dir` (default `RUN_DIR/eval`).
///
/// With `config.controls`, each task's trials are run under every [`Condition`] from the
/// same placements; `summary.counts` and `summary.success_rate` stay the adapted numbers and
/// `summary.controls` holds every condition. GIFs are written for the adapted policy only.
///
/// The run's learner is rebuilt from `learners` by the name in its config, with adaptation
/// losses from `losses`; the adapted policy is [`AdaptedPolicy::reset`] before every trial.
pub fn evaluate<B: PatchBackend>(
    run_dir: &Path,
    config: &EvalConfig,
    out_dir: Option<&Path>,
    progress: bool,
    learners: &Registry<LearnerConstructor<B>>,
    losses: &Registry<LossConstructor<B>>,
    device: &B::Device,
) -> Result<EvalSummary> {
    if config.trials == 0 {
        return Err(PipelineError::Config("trials must be at least 1".into()));
    }
    if config.max_tasks == Some(0) {
        return Err(PipelineError::Config("max_tasks must be at least 1".into()));
    }
    if config.episode_steps == Some(0) {
        return Err(PipelineError::Config(
            "episode_steps must be at least 1".into(),
        ));
    }
    if !config.background.is_split() && config.domain != DataDomain::HumanOtherRoom {
        return Err(PipelineError::Config(format!(
            "background {:?}: only human-other-room demos have a background to choose (domain is {})",
            config.background, config.domain
        )));
    }
    config
        .pose_control
        .validate()
        .map_err(|e| PipelineError::Config(format!("pose_control: {e}")))?;
    let ckpt_path = match config.checkpoint.as_str() {
        "best" => run_dir.join("best.json"),
        "last" => run_dir.join("checkpoint.json"),
        other => {
            return Err(PipelineError::Config(format!(
                "checkpoint '{other}': expected best or last"
            )))
        }
    };
    let mut ckpt: Checkpoint = read_checkpoint(&ckpt_path)?;
    freeze_in_inner_step(&mut ckpt, &config.frozen_in_inner_step)?;
    let info: RunInfoView = read_json(&run_dir.join("config.json"))?;
    let manifest = Manifest::read(&info.data_dir)?;
    let scene = SceneKind::parse(&manifest.scene)?;
    let learner = load_learner(&ckpt, learners, losses, device)?;
    let world = ClosedLoop::new(
        scene,
        &manifest.robot,
        &learner.shapes(),
        ckpt.config.sampler.frames,
        config.episode_steps,
    )?
    .with_pose_protocol(config.pose_control, config.reach_final_pose);
    let mut tasks = texture_draws(
        &world.tasks(Split::Test, None)?,
        config.texture_draws,
        &daml_sim::objects::sim_push_texture_ids(Split::Test),
    )?;
    if let Some(n) = config.max_tasks {
        tasks.truncate(n);
    }
    let out = out_dir.map_or_else(|| run_dir.join("eval"), Path::to_path_buf);
    std::fs::create_dir_all(&out).map_err(|source| PipelineError::Io {
        path: out.clone(),
        source,
    })?;

    let conditions: &[Condition] = if config.controls {
        &Condition::ALL
    } else {
        &Condition::ALL[..1]
    };
    let total = tasks.len() as u64 * u64::from(config.trials) * conditions.len() as u64;
    let bar = progress_bar(
        total,
        progress,
        "{elapsed_precise} [{wide_bar}] {pos}/{len} episodes, ETA {eta} {msg}",
    );
    let (summaries, episodes) = world.run(
        &*learner,
        ckpt.normalization.as_ref(),
        &tasks,
        &Trials {
            conditions,
            trials: config.trials,
            domain: config.domain,
            background: config.background,
            seed: config.seed,
        },
        Some(Recording {
            dir: &out,
            gifs: config.gifs,
        }),
        &bar,
    )?;
    bar.finish_and_clear();
    let adapted = summaries
        .get(&Condition::Adapted)
        .copied()
        .unwrap_or_default();
    let summary = EvalSummary {
        scene: scene.name().into(),
        robot: manifest.robot.clone(),
        run_dir: run_dir.to_path_buf(),
        checkpoint: config.checkpoint.clone(),
        iteration: ckpt.iteration,
        config: config.clone(),
        tasks: tasks.len(),
        counts: adapted.counts,
        success_rate: adapted.counts.success_rate(),
        controls: summaries
            .into_iter()
            .map(|(c, s)| (c.name().to_string(), s))
            .collect(),
    };
    write_json(&out.join("episodes.json"), &episodes)?;
    write_json(&out.join("summary.json"), &summary)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use daml_sim::ObjectSet;

    #[test]
    fn reached_item_counts_the_episodes_that_reached_the_item() {
        let missed = daml_sim::Outcome {
            kind: OutcomeKind::ControlFailure,
            reason: "object never picked up: the gripper closed away from it".into(),
        };
        let mut pushing = ConditionSummary::default();
        pushing.add(&missed, None, None);
        assert_eq!(pushing.reached_item, None);
        let mut picking = ConditionSummary::default();
        for reached in [true, false, false] {
            picking.add(&missed, None, Some(reached));
        }
        assert_eq!(picking.reached_item, Some(1));
        assert_eq!(picking.counts.control_failure, 3);
    }

    /// The simulator source of `scene` rendering 16x16 frames.
    fn small_source(scene: SceneKind) -> SimSource {
        SimSource::new(SimSourceConfig {
            scene,
            sim: SimConfig {
                resolution: Resolution {
                    width: 16,
                    height: 16,
                },
                ..SimConfig::default()
            },
            ..Default::default()
        })
        .unwrap()
    }

    #[test]
    fn the_chosen_background_reaches_the_recorded_demo() {
        let source = small_source(SceneKind::Pushing);
        let task = source.task_specs(Split::Test).unwrap().remove(0);
        let seed = 7;
        let background = |b: EvalBackground| {
            human_demo(&source, &task, DataDomain::HumanOtherRoom, b, 0, seed)
                .unwrap()
                .meta
        };
        let seen = background(EvalBackground::Seen);
        assert_eq!(seen.domain, "human-other-room");
        assert_eq!(
            seen.background,
            daml_sim::TRAIN_BACKGROUNDS[(seed % 10) as usize]
        );
        assert_eq!(background(EvalBackground::Novel1).background, 11);
        assert_eq!(background(EvalBackground::Novel2).background, 12);
        // The default is the simulator's rule for held-out tasks: a novel background.
        assert!([11, 12].contains(&background(EvalBackground::Split).background));
        // Other domains have no background to choose.
        assert!(human_demo(
            &source,
            &task,
            DataDomain::HumanSameView,
            EvalBackground::Novel1,
            0,
            seed
        )
        .is_err());
        // The option is left out of the serialised settings at its default, and parsed by
        // name.
        let json = serde_json::to_string(&EvalConfig::default()).unwrap();
        assert!(!json.contains("background"), "{json}");
        let c: EvalConfig = serde_json::from_str(r#"{"background": "novel-2"}"#).unwrap();
        assert_eq!(c.background, EvalBackground::Novel2);
        assert!(serde_json::from_str::<EvalConfig>(r#"{"background": "novel-3"}"#).is_err());
    }

    #[test]
    fn pose_actions_are_chosen_by_the_robot_demos_and_configured_in_the_eval() {
        let shapes = daml_core::DataShapes {
            scene: "placing".into(),
            image_height: 16,
            image_width: 16,
            depth: false,
            state_dim: 9,
            action_dim: 9,
            gripper: true,
            final_pose_dim: 9,
            contact_pose: false,
        };
        let world = |robot: &str| {
            ClosedLoop::new(SceneKind::Placing, robot, &shapes, 4, None)
                .unwrap()
                .actions
        };
        assert_eq!(world("pr2"), ActionInterface::Native);
        assert_eq!(
            world("sawyer"),
            ActionInterface::GripperPointPoses(PoseProtocol::default())
        );
        let custom = PoseProtocol {
            reach_steps: 5,
            ..PoseProtocol::default()
        };
        let configured = ClosedLoop::new(SceneKind::Placing, "sawyer", &shapes, 4, None)
            .unwrap()
            .with_pose_protocol(custom, true);
        assert_eq!(
            configured.actions,
            ActionInterface::GripperPointPoses(custom),
            "a pose-action policy keeps its protocol"
        );
        let reaching = ClosedLoop::new(SceneKind::Placing, "pr2", &shapes, 4, None)
            .unwrap()
            .with_pose_protocol(custom, true);
        assert_eq!(reaching.actions, ActionInterface::ReachThenNative(custom));
        // Left out of the serialised settings at its default; parsed with its defaults.
        let json = serde_json::to_string(&EvalConfig::default()).unwrap();
        assert!(!json.contains("pose_control"), "{json}");
        let c: EvalConfig =
            serde_json::from_str(r#"{"pose_control": {"reach_steps": 5}}"#).unwrap();
        assert_eq!(c.pose_control, custom);
        assert!(serde_json::from_str::<EvalConfig>(r#"{"pose_control": {"steps": 5}}"#).is_err());
    }

    #[test]
    fn a_robot_domain_conditions_every_condition_on_a_robot_demo() {
        let source = small_source(SceneKind::SimPush);
        let task = source.task_specs(Split::Test).unwrap().remove(0);
        let trials = Trials {
            conditions: &Condition::ALL,
            trials: 1,
            domain: DataDomain::Robot,
            background: EvalBackground::Split,
            seed: 1000,
        };
        let of = |c: Condition| Conditioning::of(&source, &task, c, &trials, 0).unwrap();
        let robot = |c: Condition| match of(c) {
            Conditioning::Robot(r) => r,
            _ => panic!("{c:?}: not a robot demo"),
        };
        assert!(matches!(of(Condition::Unadapted), Conditioning::Nothing));
        let (adapted, shuffled, oracle) = (
            robot(Condition::Adapted),
            robot(Condition::Shuffled),
            robot(Condition::Oracle),
        );
        for r in [&adapted, &shuffled, &oracle] {
            assert_eq!(r.meta.domain, "robot");
            assert_eq!((r.states.dim, r.actions.dim), (23, 7));
            assert_eq!(r.frames.t, 100);
        }
        // The mirrored task's demo, and a second demo of the task for the oracle.
        assert_eq!(adapted.meta.task_id, task.id());
        assert_eq!(shuffled.meta.task_id, mirrored_task(&task).unwrap().id());
        assert_eq!(oracle.meta.task_id, task.id());
        assert_ne!(oracle.meta.seed, adapted.meta.seed);
        // Subsampled like a video, with the actions of the kept steps.
        let norm = StateNormalization {
            mean: vec![1.0; 23],
            std: vec![2.0; 23],
            samples: 1,
        };
        let short = subsample_robot(&adapted, 10, Some(&norm)).unwrap();
        assert_eq!(
            (short.frames.t, short.states.t, short.actions.t),
            (10, 10, 10)
        );
        assert_eq!(short.actions.row(9), adapted.actions.row(99));
        assert_eq!(
            short.states.row(0)[0],
            (adapted.states.row(0)[0] - 1.0) / 2.0
        );
        assert_eq!(
            short.frames.frame(0).to_vec(),
            quantised(adapted.frames.frame(0))
        );
        // The same tasks in a human domain: sim-push has no human demonstrator.
        let human = Trials {
            domain: DataDomain::HumanSameView,
            ..trials
        };
        assert!(Conditioning::of(&source, &task, Condition::Adapted, &human, 0).is_err());
    }

    #[test]
    fn texture_draws_repeat_the_tasks_with_other_held_out_textures() {
        let source = SimSource::new(SimSourceConfig {
            scene: SceneKind::SimPush,
            ..Default::default()
        })
        .unwrap();
        let tasks = source.task_specs(Split::Test).unwrap();
        let textures = daml_sim::objects::sim_push_texture_ids(Split::Test);
        assert_eq!(texture_draws(&tasks, 1, &textures).unwrap(), tasks);
        let drawn = texture_draws(&tasks, 7, &textures).unwrap();
        assert_eq!(drawn.len(), 7 * tasks.len());
        assert_eq!(&drawn[..tasks.len()], &tasks[..]);
        let ids: std::collections::BTreeSet<String> = drawn.iter().map(|t| t.id()).collect();
        assert_eq!(ids.len(), drawn.len(), "every draw is another task");
        for (i, t) in drawn.iter().enumerate() {
            let base = &tasks[i % tasks.len()];
            assert_eq!((t.target, &t.distractors), (base.target, &base.distractors));
            assert!(t.textures.iter().all(|x| textures.contains(x)));
        }
        // Untextured tasks have nothing to draw; zero draws are refused.
        let pushing = SimSource::new(SimSourceConfig::default())
            .unwrap()
            .task_specs(Split::Test)
            .unwrap();
        assert!(texture_draws(&pushing, 2, &textures).is_err());
        assert_eq!(texture_draws(&pushing, 1, &textures).unwrap(), pushing);
        assert!(texture_draws(&tasks, 0, &textures).is_err());
        // Left out of the serialised settings at its default.
        let json = serde_json::to_string(&EvalConfig::default()).unwrap();
        assert!(!json.contains("texture_draws"), "{json}");
        assert!(!json.contains("\"robot\""), "{json}");
    }

    #[test]
    fn controls_count_the_paired_episodes_that_chose_as_the_adapted_policy() {
        let episode = |condition, task: &str, trial, chosen| EpisodeResult {
            task_id: task.into(),
            condition,
            trial,
            seed: 0,
            demonstrator: String::new(),
            target_index: TARGET_INDEX,
            chosen,
            chosen_id: None,
            target_start: None,
            closest_approach: None,
            first_close: None,
            first_close_step: None,
            first_close_item_moved: None,
            item_start: None,
            first_poses: Vec::new(),
            outcome: String::new(),
            reason: String::new(),
            steps: 0,
            gif: None,
        };
        use Condition::{Adapted, Shuffled, Unadapted};
        let episodes = vec![
            episode(Adapted, "a", 0, Some(0)),
            episode(Adapted, "a", 1, Some(1)),
            episode(Adapted, "b", 0, None),
            episode(Shuffled, "a", 0, Some(1)),
            episode(Shuffled, "a", 1, Some(1)),
            episode(Shuffled, "b", 0, Some(0)),
            episode(Unadapted, "a", 0, None),
            episode(Unadapted, "a", 1, Some(1)),
        ];
        let mut summaries: BTreeMap<Condition, ConditionSummary> = [Adapted, Shuffled, Unadapted]
            .into_iter()
            .map(|c| (c, ConditionSummary::default()))
            .collect();
        pair_with_adapted(&mut summaries, &episodes);
        // Trial a/0 differs, a/1 is the same, b/0 has no adapted choice to compare.
        assert_eq!(summaries[&Shuffled].paired_with_adapted, 2);
        assert_eq!(summaries[&Shuffled].same_choice_as_adapted, 1);
        assert_eq!(summaries[&Unadapted].paired_with_adapted, 1);
        assert_eq!(summaries[&Unadapted].same_choice_as_adapted, 1);
        assert_eq!(summaries[&Adapted].paired_with_adapted, 0);
        // Summaries written before the fields existed still parse.
        let old = r#"{"counts":{"episodes":0,"success":0,"misidentified_task":0,"control_failure":0},"success_rate":0.0,"chosen":0,"chosen_target":0,"chosen_target_rate":null}"#;
        let parsed: ConditionSummary = serde_json::from_str(old).unwrap();
        assert_eq!(parsed.same_choice_as_adapted, 0);
    }

    #[test]
    fn the_mirrored_task_swaps_target_and_first_distractor() {
        let task = TaskSpec {
            scene: SceneKind::Placing,
            object_set: ObjectSet::Placing,
            target: 5,
            distractors: vec![7, 9],
            item: Some(3),
            textures: Vec::new(),
        };
        let m = mirrored_task(&task).unwrap();
        assert_eq!((m.target, m.distractors.clone()), (7, vec![5, 9]));
        assert_eq!(
            (m.item, m.scene, m.object_set),
            (Some(3), task.scene, task.object_set)
        );
        assert_eq!(mirrored_task(&m).unwrap(), task);
        let sim_push = TaskSpec {
            scene: SceneKind::SimPush,
            object_set: ObjectSet::SimPush,
            target: 1,
            distractors: vec![2],
            item: None,
            textures: vec![10, 20],
        };
        assert_eq!(mirrored_task(&sim_push).unwrap().textures, vec![20, 10]);
        let alone = TaskSpec {
            distractors: Vec::new(),
            ..task
        };
        assert!(matches!(
            mirrored_task(&alone),
            Err(PipelineError::Config(_))
        ));
    }
}
