//! [`SimSource`]: the simulated world as a `daml-data` [`DemoSource`], so that
//! `paper_repro data generate` writes rendered human and robot demos of the scenes.
//!
//! * **Tasks**: one task per target object (pushing, sim-push) or target container (placing,
//!   pick-place) of each split, in library order. The distractors (and the held or picked
//!   item) are drawn from the same split, deterministically from the target id, so a task's
//!   objects never leak across splits and the task list does not depend on the seed.
//!   With [`TrainingTasks::RoleRotations`] the training tasks come instead in groups that
//!   share their objects, each member the target of one task of its group.
//! * **Demonstrators**: human demo `i` of a task is shown by demonstrator
//!   `pool[(i + target) % pool.len()]` of the split's pool (training and validation share
//!   the training pool; held-out tasks use the evaluation demonstrators only).
//! * **Backgrounds**: a `human-other-room` demo uses training background
//!   `1 + (seed % 10)` for training and validation tasks, and a novel background (11 or 12)
//!   for held-out tasks, unless the caller names the background
//!   ([`SimSource::record_spec_on`]: the evaluation's seen or novel background, Table 2).
//! * **Failures**: the scripted expert (and human motion) succeeds in about 98-100 % of
//!   episodes. A failed episode is re-recorded from the next attempt seed (SHA-256 of the
//!   demo seed and the attempt number) up to [`SimSourceConfig::max_attempts`] times, so a
//!   dataset holds only successful demos and stays deterministic. The demo's metadata keeps
//!   the seed the driver asked for; the attempt that produced it is a pure function of it.

use daml_core::TaskInfo;
use daml_data::{DataError, Demo, DemoSource, Domain as DataDomain, Split as DataSplit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::demonstrators::demonstrator_pool;
use crate::domain::{train_background, Domain, NOVEL_BACKGROUNDS, TRAIN_BACKGROUNDS};
use crate::objects::{
    container_spec, hue_distance, hue_of, object_spec, sim_push_texture_ids, ObjectSet, Split,
};
use crate::record::{record_human_demo, record_robot_demo, RobotDemoKind};
use crate::task::{SceneKind, Targets, TaskSpec};
use crate::{SimConfig, SimError};

/// Settings of the simulated demo source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSourceConfig {
    /// Scene (default pushing).
    pub scene: SceneKind,
    /// Robot: `pr2` (teleoperated demos) or `sawyer` (kinesthetic demos) (default `pr2`).
    pub robot: String,
    /// Object set; `None` (default) uses the scene's own set (Sawyer placing uses the Sawyer
    /// set).
    pub object_set: Option<ObjectSet>,
    /// Simulation settings (resolution, rates, episode length).
    pub sim: SimConfig,
    /// Human domains recorded by default (default: same view and other room for pushing,
    /// same view for placing and pick-place, none for sim-push).
    pub human_domains: Option<Vec<DataDomain>>,
    /// Attempts per demo before a failing episode is reported (default 8).
    pub max_attempts: u32,
    /// How the meta-training tasks are drawn (default [`TrainingTasks::PerTarget`]).
    /// Validation and held-out tasks are always one per target.
    #[serde(skip_serializing_if = "TrainingTasks::is_per_target")]
    pub training_tasks: TrainingTasks,
}

/// How the meta-training tasks of a [`SimSource`] are drawn from the training objects.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainingTasks {
    /// One task per training object as the target, with its own distractors (and item)
    /// drawn for it: a scene's set of objects then tells its task apart from every other
    /// training task, so a policy can learn which object to go for from the scene alone.
    #[default]
    PerTarget,
    /// The training objects in groups of a task's size (2 for pushing, 3 for placing and
    /// pick-and-place; hues apart as in [`MIN_TASK_HUE_DISTANCE`]), and one task per member
    /// of each group as the target, the others as distractors, with one item for the whole
    /// group. Every scene is then shown with each of its objects as the target, so only the
    /// demo tells the tasks apart: the tasks are mutually exclusive (Yin et al., ICLR 2020,
    /// "Meta-learning without memorization"). About as many tasks as objects; the one or two
    /// objects left over after the last full group are not used.
    RoleRotations,
}

impl TrainingTasks {
    /// Whether this is the default (left out of serialised settings, so dataset hashes of
    /// settings made before the option existed stay valid).
    pub fn is_per_target(&self) -> bool {
        *self == TrainingTasks::PerTarget
    }
}

impl Default for SimSourceConfig {
    fn default() -> Self {
        SimSourceConfig {
            scene: SceneKind::Pushing,
            robot: "pr2".into(),
            object_set: None,
            sim: SimConfig::default(),
            human_domains: None,
            max_attempts: 8,
            training_tasks: TrainingTasks::PerTarget,
        }
    }
}

/// The simulated world as a demo source.
#[derive(Debug, Clone)]
pub struct SimSource {
    config: SimSourceConfig,
    set: ObjectSet,
    kind: RobotDemoKind,
}

fn to_sim_split(split: DataSplit) -> Split {
    match split {
        DataSplit::Train => Split::Train,
        DataSplit::Validation => Split::Validation,
        DataSplit::HeldOut => Split::Test,
    }
}

/// Mixes a seed with a salt (splitmix64 of the pair): cheap, deterministic and well spread.
/// Used for attempt seeds here and for evaluation episode seeds.
pub fn mix_seed(seed: u64, salt: u64) -> u64 {
    let mut z = seed ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl SimSource {
    /// Checks the settings and builds the source.
    pub fn new(config: SimSourceConfig) -> crate::Result<Self> {
        config.sim.validate()?;
        let kind = match config.robot.as_str() {
            "pr2" => RobotDemoKind::Teleoperated,
            "sawyer" => RobotDemoKind::Kinesthetic,
            other => {
                return Err(SimError::UnknownName {
                    kind: "robot",
                    name: other.into(),
                    expected: "pr2, sawyer".into(),
                })
            }
        };
        let scene = config.scene.scene();
        if scene.robot_only() && kind == RobotDemoKind::Kinesthetic {
            return Err(SimError::Unsupported(format!(
                "{} demos are teleoperated (use robot pr2)",
                scene.name()
            )));
        }
        if config.max_attempts == 0 {
            return Err(SimError::InvalidConfig(
                "max_attempts must be at least 1".into(),
            ));
        }
        let set = config.object_set.unwrap_or(match kind {
            RobotDemoKind::Kinesthetic => scene.kinesthetic_object_set(),
            RobotDemoKind::Teleoperated => scene.default_object_set(),
        });
        Ok(SimSource { config, set, kind })
    }

    /// Its settings.
    pub fn config(&self) -> &SimSourceConfig {
        &self.config
    }

    /// How its robot demos are recorded (from the robot: `pr2` teleoperated, `sawyer`
    /// kinesthetic), which decides what their actions are.
    pub fn demo_kind(&self) -> RobotDemoKind {
        self.kind
    }

    /// Every task of a split, one per target id, in library order.
    pub fn task_specs(&self, split: Split) -> crate::Result<Vec<TaskSpec>> {
        let scene = self.config.scene;
        let ids = self.set.ids(split);
        let need = scene.objects_per_task();
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        if ids.len() < need {
            return Err(SimError::Unsupported(format!(
                "{:?} split {:?} has {} ids; {} needs {need}",
                self.set,
                split,
                ids.len(),
                scene.name()
            )));
        }
        let textures = if scene.scene().textured() {
            sim_push_texture_ids(split)
        } else {
            Vec::new()
        };
        if split == Split::Train && self.config.training_tasks == TrainingTasks::RoleRotations {
            return Ok(self.role_rotation_tasks(&ids));
        }
        Ok(ids
            .iter()
            .map(|&target| {
                let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(u64::from(target), 0x7a5c));
                let distractors = pick_distractors(scene, target, &ids, need - 1, &mut rng);
                let item = draw_item(scene, &ids, &mut rng);
                let textures = if textures.is_empty() {
                    Vec::new()
                } else {
                    (0..need)
                        .map(|_| textures[rng.random_range(0..textures.len())])
                        .collect()
                };
                TaskSpec {
                    scene,
                    object_set: self.set,
                    target,
                    distractors,
                    item,
                    textures,
                }
            })
            .collect())
    }

    /// [`TrainingTasks::RoleRotations`]: groups of [`SceneKind::objects_per_task`] ids (library order for each
    /// group's first member, its partners drawn from the ids not yet grouped), one task per
    /// member as the target.
    fn role_rotation_tasks(&self, ids: &[u32]) -> Vec<TaskSpec> {
        let scene = self.config.scene;
        let need = scene.objects_per_task();
        let mut free: Vec<u32> = ids.to_vec();
        let mut tasks = Vec::new();
        while free.len() >= need {
            let first = free.remove(0);
            let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(u64::from(first), 0x7a5d));
            let partners = pick_distractors(scene, first, &free, need - 1, &mut rng);
            free.retain(|id| !partners.contains(id));
            let item = draw_item(scene, ids, &mut rng);
            let group: Vec<u32> = std::iter::once(first).chain(partners).collect();
            // Sim-push: one texture per object of the group, which goes with its object
            // whatever its role (a texture that followed the role would name the target).
            let textures: Vec<u32> = if scene.scene().textured() {
                let t = sim_push_texture_ids(Split::Train);
                group
                    .iter()
                    .map(|_| t[rng.random_range(0..t.len())])
                    .collect()
            } else {
                Vec::new()
            };
            for k in 0..group.len() {
                let order: Vec<usize> = std::iter::once(k)
                    .chain((0..group.len()).filter(|&i| i != k))
                    .collect();
                tasks.push(TaskSpec {
                    scene,
                    object_set: self.set,
                    target: group[k],
                    distractors: order[1..].iter().map(|&i| group[i]).collect(),
                    item,
                    textures: order
                        .iter()
                        .filter_map(|&i| textures.get(i).copied())
                        .collect(),
                });
            }
        }
        tasks
    }

    /// The task spec behind a dataset task id.
    pub fn find_task(&self, id: &str) -> crate::Result<TaskSpec> {
        for split in Split::ALL {
            if let Some(t) = self.task_specs(split)?.into_iter().find(|t| t.id() == id) {
                return Ok(t);
            }
        }
        Err(SimError::UnknownName {
            kind: "task",
            name: id.into(),
            expected: format!(
                "a {} task of object set {:?}",
                self.config.scene.name(),
                self.set
            ),
        })
    }

    /// The split a task spec's target belongs to.
    fn split_of(&self, task: &TaskSpec) -> Split {
        self.set.split_of(task.target).unwrap_or(Split::Train)
    }

    /// The sim domain of a human demo: background chosen from the seed (see the module docs).
    pub fn sim_domain(&self, domain: DataDomain, split: Split, seed: u64) -> Domain {
        self.sim_domain_in(domain, split, seed, None)
    }

    /// [`SimSource::sim_domain`], with the other room's background `background` when given
    /// (the evaluation's seen or novel background) instead of the split's rule.
    fn sim_domain_in(
        &self,
        domain: DataDomain,
        split: Split,
        seed: u64,
        background: Option<u32>,
    ) -> Domain {
        match domain {
            DataDomain::Robot => Domain::Robot,
            DataDomain::HumanSameView => Domain::HumanSameView,
            DataDomain::HumanOtherRoom => Domain::HumanOtherRoom {
                background: background.unwrap_or_else(|| {
                    if split == Split::Test {
                        NOVEL_BACKGROUNDS[(seed % NOVEL_BACKGROUNDS.len() as u64) as usize]
                    } else {
                        train_background(seed)
                    }
                }),
            },
        }
    }

    /// Records one demo of `task`: a robot demo by the scripted expert or a human demo by a
    /// demonstrator of the task's split, re-recorded from the next attempt seed while the
    /// episode fails (see the module docs).
    pub fn record_spec(
        &self,
        task: &TaskSpec,
        domain: DataDomain,
        demo_index: u32,
        seed: u64,
    ) -> crate::Result<Demo> {
        self.record_spec_on(task, domain, demo_index, seed, None)
    }

    /// [`SimSource::record_spec`] with the other room's background `background` (1..=12)
    /// instead of the one the split's rule picks (see the module docs); `None` is
    /// [`SimSource::record_spec`]. A background is an error for the other domains, which
    /// have none to choose.
    pub fn record_spec_on(
        &self,
        task: &TaskSpec,
        domain: DataDomain,
        demo_index: u32,
        seed: u64,
        background: Option<u32>,
    ) -> crate::Result<Demo> {
        if let Some(b) = background {
            let known = TRAIN_BACKGROUNDS.contains(&b) || NOVEL_BACKGROUNDS.contains(&b);
            if domain != DataDomain::HumanOtherRoom || !known {
                return Err(SimError::Unsupported(format!(
                    "background {b} of a {domain} demo: only human-other-room demos have a background (1..=12)"
                )));
            }
        }
        let split = self.split_of(task);
        let robot = self.config.robot.as_str();
        let mut last = None;
        for attempt in 0..self.config.max_attempts {
            let s = if attempt == 0 {
                seed
            } else {
                mix_seed(seed, u64::from(attempt))
            };
            let (mut demo, outcome) = match domain {
                DataDomain::Robot => {
                    let (d, o) = record_robot_demo(task, robot, self.kind, &self.config.sim, s)?;
                    (Demo::Robot(d), o)
                }
                human => {
                    let pool = demonstrator_pool(split);
                    let who = pool[((demo_index + task.target) as usize) % pool.len()];
                    let sim_domain = self.sim_domain_in(human, split, seed, background);
                    let (d, o) =
                        record_human_demo(task, sim_domain, who, robot, &self.config.sim, s)?;
                    (Demo::Human(d), o)
                }
            };
            if outcome.success() {
                match &mut demo {
                    Demo::Robot(d) => d.meta.seed = seed,
                    Demo::Human(d) => d.meta.seed = seed,
                }
                return Ok(demo);
            }
            last = Some(outcome);
        }
        Err(SimError::Unsupported(format!(
            "{} {} demo #{demo_index} failed in all {} attempts (last outcome: {:?})",
            task.id(),
            domain,
            self.config.max_attempts,
            last.map(|o| o.kind)
        )))
    }
}

impl DemoSource for SimSource {
    fn scene(&self) -> &str {
        self.config.scene.name()
    }

    fn robot(&self) -> &str {
        &self.config.robot
    }

    fn generator(&self) -> String {
        crate::generator_name()
    }

    fn tasks(&self, split: DataSplit) -> daml_data::Result<Vec<TaskInfo>> {
        let specs = self
            .task_specs(to_sim_split(split))
            .map_err(|e| DataError::Config(e.to_string()))?;
        Ok(specs
            .iter()
            .map(|t| TaskInfo {
                id: t.id(),
                scene: self.config.scene.name().into(),
                objects: t.object_ids(),
            })
            .collect())
    }

    fn default_human_domains(&self) -> Vec<DataDomain> {
        if let Some(d) = &self.config.human_domains {
            return d.clone();
        }
        self.config.scene.scene().human_domains()
    }

    fn record(
        &self,
        task: &TaskInfo,
        domain: DataDomain,
        demo_index: u32,
        seed: u64,
    ) -> daml_data::Result<Demo> {
        let err = |reason: String| DataError::Source {
            source_name: self.config.scene.name().into(),
            task: task.id.clone(),
            domain: domain.to_string(),
            index: demo_index,
            reason,
        };
        let spec = self.find_task(&task.id).map_err(|e| err(e.to_string()))?;
        self.record_spec(&spec, domain, demo_index, seed)
            .map_err(|e| err(e.to_string()))
    }
}

/// Smallest hue difference (turns) between the objects of one task, so the target can be told
/// from the distractors by colour, as distinct real objects can be by their looks.
///
/// 0.25 (a quarter turn, 90 degrees), up from 0.1: at 0.1, two objects of a task were often
/// two greens or two blues that the shading at 64x64 nearly merges, and on the synthetic
/// "which object" probe (`daml-learners/examples/which_object.rs`) DAML did not learn to
/// identify targets 0.1 turn from their distractors in 1,000 iterations (53 %, chance 50 %)
/// but did at 0.3 (89-92 % from iteration 250). With three objects a task (placing,
/// pick-and-place) a quarter turn still leaves room: three hues can be a third apart.
pub const MIN_TASK_HUE_DISTANCE: f32 = 0.25;

/// The held (placing) or picked (pick-and-place) item of a task, drawn from `ids`; `None`
/// in the scenes without one.
fn draw_item(scene: SceneKind, ids: &[u32], rng: &mut ChaCha8Rng) -> Option<u32> {
    (scene.scene().targets() == Targets::Containers).then(|| ids[rng.random_range(0..ids.len())])
}

/// `count` distractors for `target` from `ids`, whose base hues differ from the target's and
/// from each other's by at least [`MIN_TASK_HUE_DISTANCE`] (relaxed after many draws, so a
/// small split still gets its distractors).
fn pick_distractors(
    scene: SceneKind,
    target: u32,
    ids: &[u32],
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<u32> {
    let hue = |id: u32| match scene.scene().targets() {
        Targets::Objects => hue_of(object_spec(id).material.colour),
        Targets::Containers => hue_of(container_spec(id).material.colour),
    };
    let mut chosen: Vec<u32> = Vec::new();
    let mut draws = 0usize;
    while chosen.len() < count {
        let id = ids[rng.random_range(0..ids.len())];
        draws += 1;
        if id == target || chosen.contains(&id) {
            continue;
        }
        let apart = std::iter::once(target)
            .chain(chosen.iter().copied())
            .all(|o| hue_distance(hue(o), hue(id)) >= MIN_TASK_HUE_DISTANCE);
        if apart || draws > 50 * ids.len() {
            chosen.push(id);
        }
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use daml_data::{generate, Dataset, DatasetOptions, GenerateConfig, TaskLimits};

    #[test]
    fn role_rotations_show_every_scene_with_each_of_its_objects_as_the_target() {
        for scene in SceneKind::ALL {
            let per_target = SimSource::new(SimSourceConfig {
                scene,
                ..Default::default()
            })
            .unwrap();
            let rotated = SimSource::new(SimSourceConfig {
                scene,
                training_tasks: TrainingTasks::RoleRotations,
                ..Default::default()
            })
            .unwrap();
            let need = scene.objects_per_task();
            let ids = per_target.set.ids(Split::Train);
            let tasks = rotated.task_specs(Split::Train).unwrap();
            assert_eq!(tasks.len(), ids.len() / need * need, "{scene:?}");
            let objects = |t: &TaskSpec| {
                let mut o = t.object_ids();
                o.sort_unstable();
                o
            };
            let mut targets = std::collections::BTreeSet::new();
            for group in tasks.chunks(need) {
                // Each object keeps its looks (sim-push: its texture) whatever its role.
                let texture_of = |t: &TaskSpec, id: u32| {
                    let i = std::iter::once(t.target)
                        .chain(t.distractors.iter().copied())
                        .position(|o| o == id)
                        .unwrap();
                    t.textures.get(i).copied()
                };
                for t in group {
                    assert_eq!(objects(t), objects(&group[0]), "{}", t.id());
                    assert_eq!(t.item, group[0].item, "{}", t.id());
                    assert!(targets.insert(t.target), "{} twice a target", t.target);
                    for id in std::iter::once(t.target).chain(t.distractors.iter().copied()) {
                        assert_eq!(texture_of(t, id), texture_of(&group[0], id), "{}", t.id());
                    }
                }
            }
            // Per-target tasks: a scene's objects name its task (no other training task has
            // the same set), which is what the rotations remove.
            let sets: std::collections::BTreeSet<Vec<u32>> = per_target
                .task_specs(Split::Train)
                .unwrap()
                .iter()
                .map(objects)
                .collect();
            assert!(sets.len() * 10 > ids.len() * 9, "{scene:?}");
            // Validation and held-out tasks do not change.
            for split in [Split::Validation, Split::Test] {
                assert_eq!(
                    rotated.task_specs(split).unwrap(),
                    per_target.task_specs(split).unwrap()
                );
            }
        }
    }

    #[test]
    fn tasks_stay_inside_their_split_and_are_unique() {
        for scene in SceneKind::ALL {
            let src = SimSource::new(SimSourceConfig {
                scene,
                ..Default::default()
            })
            .unwrap();
            let mut ids = std::collections::BTreeSet::new();
            for split in Split::ALL {
                for t in src.task_specs(split).unwrap() {
                    for id in t.object_ids() {
                        assert_eq!(src.set.split_of(id), Some(split), "{}", t.id());
                    }
                    assert!(!t.distractors.contains(&t.target));
                    assert!(ids.insert(t.id()), "duplicate task {}", t.id());
                }
            }
        }
    }

    #[test]
    fn generates_a_small_pushing_dataset_deterministically() {
        let sim = SimConfig {
            resolution: daml_render::Resolution {
                width: 24,
                height: 24,
            },
            ..Default::default()
        };
        let src = SimSource::new(SimSourceConfig {
            sim,
            ..Default::default()
        })
        .unwrap();
        let config = GenerateConfig {
            demos_per_task: 1,
            tasks: TaskLimits {
                train: Some(2),
                validation: Some(1),
                held_out: Some(1),
            },
            progress: false,
            ..Default::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let report = generate(&src, &config, dir.path()).unwrap();
        assert!(report.failures.is_empty(), "{:?}", report.failures);
        // 4 tasks x (robot + 2 human domains) x 1 demo.
        assert_eq!(report.written, 12);
        let ds = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap();
        assert_eq!(ds.tasks().len(), 4);
        let first = ds.demo(0).unwrap();
        assert_eq!(first.header.width, 24);
        assert_eq!(first.header.frames, 60);
        // Same settings, same bytes.
        let dir2 = tempfile::tempdir().unwrap();
        generate(&src, &config, dir2.path()).unwrap();
        let a = std::fs::read(dir.path().join("manifest.json")).unwrap();
        let b = std::fs::read(dir2.path().join("manifest.json")).unwrap();
        let (ma, mb): (serde_json::Value, serde_json::Value) = (
            serde_json::from_slice(&a).unwrap(),
            serde_json::from_slice(&b).unwrap(),
        );
        assert_eq!(ma["demos"], mb["demos"], "demo hashes differ between runs");
    }
}
