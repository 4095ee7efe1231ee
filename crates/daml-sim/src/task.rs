//! Scenes and tasks: which objects a task uses, and where they start.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::objects::{
    container_spec, object_spec, sim_push_texture, sim_push_texture_ids, ContainerSpec, ObjectSet,
    ObjectSpec, Split,
};
use crate::scene::Scene;
use crate::scenes;
use crate::{Result, SimError};

/// The four simulated tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SceneKind {
    /// Push the target past or within 5 cm of the robot's left gripper, not the distractor.
    Pushing,
    /// Drop the held object into the target container among two distractors.
    Placing,
    /// Pick the object and place it into the target container among two distractors (RGB-D).
    PickPlace,
    /// Table 3: push the target onto a fixed goal among one distractor; joint-velocity actions.
    SimPush,
}

impl SceneKind {
    /// All scenes.
    pub const ALL: [SceneKind; 4] = [
        SceneKind::Pushing,
        SceneKind::Placing,
        SceneKind::PickPlace,
        SceneKind::SimPush,
    ];

    /// The scene behind the identifier: the registry of scenes, one line each.
    pub fn scene(self) -> &'static dyn Scene {
        match self {
            SceneKind::Pushing => &scenes::Pushing,
            SceneKind::Placing => &scenes::Placing,
            SceneKind::PickPlace => &scenes::PickPlace,
            SceneKind::SimPush => &scenes::SimPush,
        }
    }

    /// Parses a scene's name (`pushing`, `placing`, `pick-place`, `sim-push`) or alias
    /// (`pick-and-place`).
    pub fn parse(s: &str) -> Result<SceneKind> {
        SceneKind::ALL
            .into_iter()
            .find(|k| k.name() == s || k.scene().aliases().contains(&s))
            .ok_or_else(|| SimError::UnknownName {
                kind: "scene",
                name: s.into(),
                expected: SceneKind::ALL.map(SceneKind::name).join(", "),
            })
    }

    /// The scene's name.
    pub fn name(self) -> &'static str {
        self.scene().name()
    }

    /// Control steps of an episode (3-8 s at 10 Hz as in the paper; sim-push 100 steps).
    pub fn episode_steps(self) -> usize {
        self.scene().episode_steps()
    }

    /// Whether observations include depth (pick-and-place is RGB-D).
    pub fn has_depth(self) -> bool {
        self.scene().has_depth()
    }

    /// Whether the robot's action includes a gripper command.
    pub fn has_gripper_action(self) -> bool {
        self.scene().has_gripper_action()
    }

    /// Dimension of the continuous action: the 6-D gripper twist, or 7 joint velocities.
    pub fn action_dim(self) -> usize {
        self.scene().control().dim()
    }

    /// Dimension of the robot state: the 9-D gripper points; sim-push adds 7 joint angles
    /// and 7 joint velocities in front (23), and pick-and-place the gripper's opening behind
    /// (10).
    ///
    /// The paper's state is "the robot's body configuration, such as joint angles"; the
    /// gripper's finger joint is part of it. Pick-and-place needs it: above the item the
    /// expert descends with the gripper open and lifts with it closed, at the same positions,
    /// so a policy that sees only the gripper points (the fingers are a pixel or two at
    /// 64x64) is taught both and averages them.
    pub fn state_dim(self) -> usize {
        self.scene().state_layout().dim()
    }

    /// Objects a task of the scene shows: the target and its distractors (pushing and
    /// sim-push 2 objects, placing and pick-and-place 3 containers).
    pub fn objects_per_task(self) -> usize {
        self.scene().objects_per_task()
    }

    /// The default object set of the scene (PR2 for the first three).
    pub fn default_object_set(self) -> ObjectSet {
        self.scene().default_object_set()
    }
}

/// What a task of a scene holds.
pub trait SceneTask {
    /// Objects a task shows: the target and its distractors.
    fn objects_per_task(&self) -> usize;

    /// What the target and the distractors are.
    fn targets(&self) -> Targets {
        Targets::Objects
    }

    /// Whether each object of a task wears one of the split's textures (sim-push).
    fn textured(&self) -> bool {
        false
    }

    /// The object set tasks come from by default.
    fn default_object_set(&self) -> ObjectSet;

    /// The object set of kinesthetic (Sawyer) demos when none is given.
    fn kinesthetic_object_set(&self) -> ObjectSet {
        self.default_object_set()
    }
}

/// What a task's target and distractors are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Targets {
    /// Objects: the actor moves the target ([`World::chosen`](crate::World::chosen) is the
    /// first object moved).
    Objects,
    /// Containers: the task also has an item that goes into the target
    /// ([`World::chosen`](crate::World::chosen) is the container it was released over or
    /// landed in).
    Containers,
}

/// The objects of one task: what is manipulated and what distracts.
///
/// * pushing / sim-push: `target` and `distractors` are objects; the target is pushed.
/// * placing / pick-place: `target` and `distractors` are containers; `item` is the object
///   held (placing) or picked (pick-place).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// The scene.
    pub scene: SceneKind,
    /// The object set the ids come from.
    pub object_set: ObjectSet,
    /// Target object (pushing, sim-push) or target container (placing, pick-place).
    pub target: u32,
    /// Distractor objects or containers.
    pub distractors: Vec<u32>,
    /// Held or picked object (placing, pick-place).
    #[serde(default)]
    pub item: Option<u32>,
    /// Sim-push only: texture ids of the target and the distractor.
    #[serde(default)]
    pub textures: Vec<u32>,
}

impl TaskSpec {
    /// A task id for metadata: scene, set and object ids.
    pub fn id(&self) -> String {
        let d: Vec<String> = self.distractors.iter().map(u32::to_string).collect();
        let mut s = format!("{}-t{}-d{}", self.scene.name(), self.target, d.join("_"));
        if let Some(i) = self.item {
            s.push_str(&format!("-i{i}"));
        }
        if !self.textures.is_empty() {
            let t: Vec<String> = self.textures.iter().map(u32::to_string).collect();
            s.push_str(&format!("-x{}", t.join("_")));
        }
        s
    }

    /// Every library id used, target first (for `daml_core::TaskInfo::objects`).
    pub fn object_ids(&self) -> Vec<u32> {
        let mut v = vec![self.target];
        v.extend(&self.distractors);
        v.extend(self.item);
        v
    }

    /// The target and distractor objects (pushing, sim-push) with their materials.
    pub fn objects(&self) -> Vec<ObjectSpec> {
        let mut out: Vec<ObjectSpec> = std::iter::once(self.target)
            .chain(self.distractors.iter().copied())
            .map(object_spec)
            .collect();
        for (o, t) in out.iter_mut().zip(&self.textures) {
            o.material = sim_push_texture(*t);
        }
        out
    }

    /// The target and distractor containers (placing, pick-place).
    pub fn containers(&self) -> Vec<ContainerSpec> {
        std::iter::once(self.target)
            .chain(self.distractors.iter().copied())
            .map(container_spec)
            .collect()
    }
}

/// Draws a task of `scene` from split `split` of `set`, deterministically for `seed`.
pub fn sample_task(scene: SceneKind, set: ObjectSet, split: Split, seed: u64) -> Result<TaskSpec> {
    let ids = set.ids(split);
    let need = scene.objects_per_task();
    if ids.len() < need {
        return Err(SimError::Unsupported(format!(
            "{:?} split {:?} has {} ids; {} needs {need}",
            set,
            split,
            ids.len(),
            scene.name()
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7a5c_0000);
    let mut pick = Vec::new();
    while pick.len() < need {
        let id = ids[rng.random_range(0..ids.len())];
        if !pick.contains(&id) {
            pick.push(id);
        }
    }
    let item = (scene.scene().targets() == Targets::Containers)
        .then(|| ids[rng.random_range(0..ids.len())]);
    let textures = if scene.scene().textured() {
        let t = sim_push_texture_ids(split);
        (0..need).map(|_| t[rng.random_range(0..t.len())]).collect()
    } else {
        Vec::new()
    };
    Ok(TaskSpec {
        scene,
        object_set: set,
        target: pick[0],
        distractors: pick[1..].to_vec(),
        item,
        textures,
    })
}
