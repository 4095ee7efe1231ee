//! Loading a dataset and sampling meta-batches.
//!
//! # Caching
//!
//! [`Dataset::open`] decodes the demo files in parallel (rayon) and keeps them in memory as
//! [`StoredDemo`]s — RGB as bytes, a quarter of the `f32` size — when the estimated size fits
//! [`CacheMode::Auto`]'s budget (default 8 GiB) or when [`CacheMode::Memory`] is asked for.
//! Otherwise ([`CacheMode::Stream`]) each batch decodes the demos it needs, in parallel.
//! Only the sampled frames are converted to `f32`.
//!
//! # Sampling
//!
//! [`MetaBatchSampler::sample`] draws `tasks_per_batch` distinct tasks of a split, then per
//! task one inner demo (a human demo, or for MIL-style learners a second robot demo) and one
//! robot demo, and `frames` time steps of each (in time order, see [`sample_frame_indices`]).
//! Training batches get colour augmentation; robot states are normalised with statistics of
//! the training split ([`StateNormalization`], serialisable so a model can save it). A batch
//! is a deterministic function of the sampler seed, the split and the batch index.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use daml_core::{HumanDemo, MetaBatch, RobotDemo, Sequence, TaskDemos, TaskInfo};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::augment::{shift_hsv, ColourAugmentation};
use crate::file::{decode_demo, StoredDemo};
use crate::hash::sha256_hex;
use crate::manifest::{Manifest, ManifestDemo};
use crate::{DataError, Demo, Domain, Result, Split};

/// Whether decoded demos stay in memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum CacheMode {
    /// Decode everything at open time and keep it.
    Memory,
    /// Decode the demos of each batch when it is sampled.
    Stream,
    /// Memory when the estimate is at most `max_bytes`, else stream.
    Auto {
        /// The memory budget in bytes.
        max_bytes: u64,
    },
}

impl Default for CacheMode {
    fn default() -> Self {
        CacheMode::Auto { max_bytes: 8 << 30 }
    }
}

/// Options of [`Dataset::open`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetOptions {
    /// Cache policy (default: in memory up to 8 GiB).
    pub cache: CacheMode,
    /// Check every file's size and SHA-256 against the manifest when it is read (default true).
    pub verify_hashes: bool,
}

impl Default for DatasetOptions {
    fn default() -> Self {
        DatasetOptions {
            cache: CacheMode::default(),
            verify_hashes: true,
        }
    }
}

/// The demos of one task, as indices into [`Manifest::demos`].
#[derive(Debug, Clone, PartialEq)]
pub struct TaskIndex {
    /// The task.
    pub task: TaskInfo,
    /// Its split.
    pub split: Split,
    /// Robot demos.
    pub robot: Vec<usize>,
    /// Human demos with their domain.
    pub human: Vec<(Domain, usize)>,
}

/// A dataset directory opened for sampling.
#[derive(Debug)]
pub struct Dataset {
    root: PathBuf,
    manifest: Manifest,
    verify: bool,
    cache: Option<Vec<Arc<StoredDemo>>>,
    tasks: Vec<TaskIndex>,
}

fn estimated_bytes(d: &ManifestDemo) -> u64 {
    let pixels = (d.frames * d.height * d.width) as u64;
    3 * pixels + if d.depth { 4 * pixels } else { 0 } + 64 * d.frames as u64
}

impl Dataset {
    /// Opens `dir`: reads the manifest and, in memory mode, decodes (and verifies) every demo
    /// in parallel. The first bad file aborts with its error.
    pub fn open(dir: &Path, options: &DatasetOptions) -> Result<Self> {
        let manifest = Manifest::read(dir)?;
        let mut tasks: Vec<TaskIndex> = manifest
            .tasks
            .iter()
            .map(|t| TaskIndex {
                task: t.task.clone(),
                split: t.split,
                robot: Vec::new(),
                human: Vec::new(),
            })
            .collect();
        let by_id: BTreeMap<&str, usize> = manifest
            .tasks
            .iter()
            .enumerate()
            .map(|(i, t)| (t.task.id.as_str(), i))
            .collect();
        for (i, d) in manifest.demos.iter().enumerate() {
            let t = &mut tasks[by_id[d.task_id.as_str()]];
            match d.domain {
                Domain::Robot => t.robot.push(i),
                other => t.human.push((other, i)),
            }
        }
        let total: u64 = manifest.demos.iter().map(estimated_bytes).sum();
        let in_memory = match options.cache {
            CacheMode::Memory => true,
            CacheMode::Stream => false,
            CacheMode::Auto { max_bytes } => total <= max_bytes,
        };
        let mut ds = Dataset {
            root: dir.to_path_buf(),
            manifest,
            verify: options.verify_hashes,
            cache: None,
            tasks,
        };
        if in_memory {
            let demos: Result<Vec<Arc<StoredDemo>>> = (0..ds.manifest.demos.len())
                .into_par_iter()
                .map(|i| ds.load(i).map(Arc::new))
                .collect();
            ds.cache = Some(demos?);
        }
        Ok(ds)
    }

    /// Reads, verifies and decodes demo `i` of the manifest, checking it is the demo the
    /// manifest describes.
    fn load(&self, i: usize) -> Result<StoredDemo> {
        let entry = &self.manifest.demos[i];
        let path = self.root.join(&entry.file);
        let bytes = std::fs::read(&path).map_err(|e| DataError::io(&path, e))?;
        if self.verify {
            if bytes.len() as u64 != entry.bytes {
                return Err(DataError::SizeMismatch {
                    path,
                    expected: entry.bytes,
                    found: bytes.len() as u64,
                });
            }
            let sha = sha256_hex(&bytes);
            if sha != entry.sha256 {
                return Err(DataError::HashMismatch {
                    path,
                    expected: entry.sha256.clone(),
                    found: sha,
                });
            }
        }
        let demo = decode_demo(&bytes, &path)?;
        let h = &demo.header;
        let agrees = h.meta.task_id == entry.task_id
            && h.meta.domain == entry.domain.as_str()
            && h.demo_index == entry.index
            && h.frames == entry.frames
            && (h.height, h.width, h.depth) == (entry.height, entry.width, entry.depth)
            && h.robot_demo == (entry.domain == Domain::Robot);
        if !agrees {
            return Err(DataError::corrupt(&path, "file metadata disagrees with its manifest entry (task, domain, index, frames or image size)"));
        }
        Ok(demo)
    }

    /// Demo `i` of the manifest: from the cache, or decoded now.
    pub fn demo(&self, i: usize) -> Result<Arc<StoredDemo>> {
        match &self.cache {
            Some(c) => c.get(i).cloned().ok_or_else(|| DataError::Dataset {
                path: self.root.clone(),
                reason: format!("no demo {i}"),
            }),
            None => {
                if i >= self.manifest.demos.len() {
                    return Err(DataError::Dataset {
                        path: self.root.clone(),
                        reason: format!("no demo {i}"),
                    });
                }
                self.load(i).map(Arc::new)
            }
        }
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The dataset directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Whether demos are cached in memory.
    pub fn is_cached(&self) -> bool {
        self.cache.is_some()
    }

    /// Bytes held by the cache (0 when streaming).
    pub fn cached_bytes(&self) -> usize {
        self.cache
            .as_ref()
            .map_or(0, |c| c.iter().map(|d| d.memory_bytes()).sum())
    }

    /// All tasks with their demo indices.
    pub fn tasks(&self) -> &[TaskIndex] {
        &self.tasks
    }

    /// The tasks of one split.
    pub fn tasks_in(&self, split: Split) -> impl Iterator<Item = &TaskIndex> {
        self.tasks.iter().filter(move |t| t.split == split)
    }
}

/// Per-dimension mean and standard deviation of robot states, for `(s - mean) / std`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateNormalization {
    /// Mean per state dimension.
    pub mean: Vec<f32>,
    /// Standard deviation per dimension (dimensions with std below `1e-6` get 1, so they are
    /// only centred).
    pub std: Vec<f32>,
    /// Number of state vectors the statistics were computed from.
    pub samples: u64,
}

impl StateNormalization {
    /// Mean 0, std 1.
    pub fn identity(dim: usize) -> Self {
        StateNormalization {
            mean: vec![0.0; dim],
            std: vec![1.0; dim],
            samples: 0,
        }
    }

    /// Statistics over every time step of every robot demo of `split`.
    pub fn compute(dataset: &Dataset, split: Split) -> Result<Self> {
        let indices: Vec<usize> = dataset
            .tasks_in(split)
            .flat_map(|t| t.robot.iter().copied())
            .collect();
        let partial: Vec<(usize, u64, Vec<f64>, Vec<f64>)> = indices
            .par_iter()
            .map(|&i| {
                let d = dataset.demo(i)?;
                let dim = d.header.state_dim;
                let (mut s, mut s2) = (vec![0.0f64; dim], vec![0.0f64; dim]);
                for row in d.states.chunks_exact(dim.max(1)) {
                    for (k, &v) in row.iter().enumerate() {
                        s[k] += v as f64;
                        s2[k] += (v as f64) * (v as f64);
                    }
                }
                Ok((dim, d.header.frames as u64, s, s2))
            })
            .collect::<Result<_>>()?;
        let Some(dim) = partial.first().map(|p| p.0) else {
            return Err(DataError::Dataset {
                path: dataset.root.clone(),
                reason: format!("no robot demo in split {split} to compute state statistics from"),
            });
        };
        if let Some(p) = partial.iter().find(|p| p.0 != dim) {
            return Err(DataError::Dataset {
                path: dataset.root.clone(),
                reason: format!("robot demos have state dimensions {dim} and {}", p.0),
            });
        }
        let n: u64 = partial.iter().map(|p| p.1).sum();
        let (mut s, mut s2) = (vec![0.0f64; dim], vec![0.0f64; dim]);
        for p in &partial {
            for k in 0..dim {
                s[k] += p.2[k];
                s2[k] += p.3[k];
            }
        }
        let nf = n as f64;
        let mean: Vec<f64> = s.iter().map(|v| v / nf).collect();
        let std = (0..dim)
            .map(|k| {
                let var = (s2[k] / nf - mean[k] * mean[k]).max(0.0);
                let sd = var.sqrt() as f32;
                if sd < 1e-6 {
                    1.0
                } else {
                    sd
                }
            })
            .collect();
        Ok(StateNormalization {
            mean: mean.into_iter().map(|v| v as f32).collect(),
            std,
            samples: n,
        })
    }

    /// Normalises a state sequence in place.
    pub fn apply(&self, states: &mut Sequence) -> Result<()> {
        if states.dim != self.mean.len() {
            return Err(DataError::Config(format!(
                "state normalisation has {} dims, states have {}",
                self.mean.len(),
                states.dim
            )));
        }
        for row in states.data.chunks_exact_mut(states.dim.max(1)) {
            for (k, v) in row.iter_mut().enumerate() {
                *v = (*v - self.mean[k]) / self.std[k];
            }
        }
        Ok(())
    }
}

/// Which demo feeds the inner (adaptation) step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InnerDemo {
    /// A human video (DAML); [`TaskDemos::inner_actions`] is `None`.
    Human,
    /// A second robot demo of the task (MIL-style learners, sim-push); its frames are the
    /// inner video and [`TaskDemos::inner_actions`] holds it with actions.
    Robot,
}

/// How the time steps of the inner (human) video are chosen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrameSampling {
    /// Distinct steps drawn uniformly, in time order ([`sample_frame_indices`]).
    #[default]
    Random,
    /// The first and the last step, and between them one step drawn from each of the
    /// `frames - 2` equal stretches of the demo ([`sample_spread_frame_indices`]): every
    /// video shows where it starts and how it ends, as the evenly spaced frames evaluation
    /// adapts on do.
    Spread,
}

/// Settings of the meta-batch sampler.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplerConfig {
    /// Tasks per meta-batch (default 10, the paper's pushing; 12 placing, 4 pick-and-place).
    pub tasks_per_batch: usize,
    /// Time steps sampled from each demo (default 40, the paper's).
    pub frames: usize,
    /// Inner demo kind (default human).
    pub inner: InnerDemo,
    /// How the human video's steps are chosen (default random). Evaluation adapts on
    /// evenly spaced frames that include the first and the last.
    pub human_frames: FrameSampling,
    /// Human domains the inner demo may come from (default empty: any in the dataset).
    pub human_domains: Vec<Domain>,
    /// Colour augmentation of training batches (default none, as in the paper's Table 1; the
    /// paper adds noise to the lighting (value) of the human demos for Table 2 and to hue,
    /// saturation and value for the Sawyer experiment). One draw per task is applied to both
    /// its demos, so the target's colour in the human video still names the robot's target.
    pub augmentation: Option<ColourAugmentation>,
    /// Normalise robot states with training-split statistics (default true).
    pub normalize_states: bool,
    /// Always include the first time step in the outer (robot) demo's frames (default
    /// false). The expert commits to its target in the first steps; after that the arm's own
    /// position tells where it is going, so random frames rarely show the decision that only
    /// the inner video can inform (the copycat shortcut of behavioural cloning).
    pub include_first_step: bool,
    /// Draw the robot demos' steps with more weight where the expert's action changes
    /// (default 0: uniform). Step `s` is drawn, without replacement, with probability
    /// proportional to `1 + keyframe_weight * c_s / mean(c)`, where `c_s = |a_s - a_(s-1)|`
    /// ([`sample_keyframe_indices`]). The decisions of a demo (where the expert turns, stops
    /// pushing, lets go) are a few steps, which uniform sampling rarely shows; a regression
    /// head that has seen too few of them averages the actions on either side of a decision
    /// and stalls there ("Keyframe-focused visual imitation learning", Wen et al., 2021).
    /// Not in the paper. Left out of the serialised config when 0, so the cache keys of runs
    /// made before the option existed stay valid.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub keyframe_weight: f64,
    /// Seed of the sampler (default 0).
    pub seed: u64,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig {
            tasks_per_batch: 10,
            frames: 40,
            inner: InnerDemo::Human,
            human_frames: FrameSampling::Random,
            human_domains: Vec::new(),
            augmentation: None,
            normalize_states: true,
            include_first_step: false,
            keyframe_weight: 0.0,
            seed: 0,
        }
    }
}

/// `t` time indices of a demo of `len` steps, in time order: `t` distinct steps drawn
/// uniformly when `len >= t`; otherwise every step once plus `t - len` steps drawn with
/// replacement (demos of 3 s at 10 Hz have 30 steps, fewer than the paper's 40).
pub fn sample_frame_indices(len: usize, t: usize, rng: &mut impl Rng) -> Vec<usize> {
    let mut idx: Vec<usize> = if len >= t {
        rand::seq::index::sample(rng, len, t).into_vec()
    } else {
        let mut v: Vec<usize> = (0..len).collect();
        v.extend((0..t - len).map(|_| rng.random_range(0..len)));
        v
    };
    idx.sort_unstable();
    idx
}

/// Like [`sample_frame_indices`], but the first index is always step 0 (the other `t - 1`
/// are drawn from the steps after it).
pub fn sample_frame_indices_from_start(len: usize, t: usize, rng: &mut impl Rng) -> Vec<usize> {
    if len <= 1 || t <= 1 {
        return vec![0; t];
    }
    let mut idx = vec![0];
    idx.extend(
        sample_frame_indices(len - 1, t - 1, rng)
            .into_iter()
            .map(|i| i + 1),
    );
    idx
}

/// `t` time indices of a robot demo with `actions` (`[len, dim]`), in time order, distinct
/// when `len >= t`: step `s` is drawn with probability proportional to
/// `1 + weight * c_s / mean(c)`, where `c_s = |a_s - a_(s-1)|` (Euclidean; `c_0 = 0`), without
/// replacement. With `first`, step 0 is always included and the others are drawn from the
/// steps after it. A demo whose actions never change, a zero `weight` or `len < t` fall
/// back to the uniform draws of [`sample_frame_indices`] and
/// [`sample_frame_indices_from_start`].
pub fn sample_keyframe_indices(
    actions: &[f32],
    dim: usize,
    t: usize,
    weight: f64,
    first: bool,
    rng: &mut impl Rng,
) -> Vec<usize> {
    let len = actions.len().checked_div(dim).unwrap_or(0);
    let uniform = |rng: &mut _| {
        if first {
            sample_frame_indices_from_start(len, t, rng)
        } else {
            sample_frame_indices(len, t, rng)
        }
    };
    if weight <= 0.0 {
        return uniform(rng);
    }
    let change: Vec<f64> = (0..len)
        .map(|s| {
            if s == 0 {
                return 0.0;
            }
            let (a, b) = (
                &actions[(s - 1) * dim..s * dim],
                &actions[s * dim..(s + 1) * dim],
            );
            a.iter()
                .zip(b)
                .map(|(x, y)| f64::from(y - x).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let start = usize::from(first);
    let amount = t.saturating_sub(start);
    let pool = len.saturating_sub(start);
    let mean = change[start.min(len)..].iter().sum::<f64>() / pool.max(1) as f64;
    if pool < amount || amount == 0 || mean.is_nan() || mean <= 0.0 {
        return uniform(rng);
    }
    let drawn = rand::seq::index::sample_weighted(
        rng,
        pool,
        |i| 1.0 + weight * change[start + i] / mean,
        amount,
    );
    let mut idx: Vec<usize> = match drawn {
        Ok(v) => v.into_iter().map(|i| start + i).collect(),
        // The weights are finite and at least 1, so this does not happen; stay uniform.
        Err(_) => return uniform(rng),
    };
    if first {
        idx.push(0);
    }
    idx.sort_unstable();
    idx
}

/// `t` time indices of a demo of `len` steps, in time order: the first and the last step,
/// and one step drawn uniformly from each of the `t - 2` equal stretches between them (so
/// the indices are distinct when `len >= t`). With `len < t` it falls back to
/// [`sample_frame_indices`]; `t == 1` gives the last step.
pub fn sample_spread_frame_indices(len: usize, t: usize, rng: &mut impl Rng) -> Vec<usize> {
    if len < t || len < 2 {
        return sample_frame_indices(len, t, rng);
    }
    if t == 1 {
        return vec![len - 1];
    }
    let inner = len - 2;
    let bins = t - 2;
    let mut idx = Vec::with_capacity(t);
    idx.push(0);
    for b in 0..bins {
        let lo = b * inner / bins;
        let hi = (b + 1) * inner / bins;
        idx.push(1 + rng.random_range(lo..hi.max(lo + 1)));
    }
    idx.push(len - 1);
    idx
}

/// Samples [`MetaBatch`]es from a [`Dataset`].
#[derive(Debug, Clone)]
pub struct MetaBatchSampler {
    dataset: Arc<Dataset>,
    config: SamplerConfig,
    normalization: Option<StateNormalization>,
}

fn split_code(split: Split) -> u64 {
    match split {
        Split::Train => 1,
        Split::Validation => 2,
        Split::HeldOut => 3,
    }
}

impl MetaBatchSampler {
    /// A sampler whose state normalisation (when enabled) is computed on the training split.
    pub fn new(dataset: Arc<Dataset>, config: SamplerConfig) -> Result<Self> {
        let normalization = if config.normalize_states {
            Some(StateNormalization::compute(&dataset, Split::Train)?)
        } else {
            None
        };
        Self::with_normalization(dataset, config, normalization)
    }

    /// A sampler with given statistics (for example the ones saved with a model); `None`
    /// leaves states as they are.
    pub fn with_normalization(
        dataset: Arc<Dataset>,
        config: SamplerConfig,
        normalization: Option<StateNormalization>,
    ) -> Result<Self> {
        if config.tasks_per_batch == 0 || config.frames == 0 {
            return Err(DataError::Config(
                "tasks_per_batch and frames must be at least 1".into(),
            ));
        }
        if !(config.keyframe_weight.is_finite() && config.keyframe_weight >= 0.0) {
            return Err(DataError::Config(format!(
                "sampler keyframe_weight must be finite and at least 0, got {}",
                config.keyframe_weight
            )));
        }
        if config.human_domains.iter().any(|d| !d.is_human()) {
            return Err(DataError::Config(
                "sampler human_domains may only list human domains".into(),
            ));
        }
        if let Some(a) = &config.augmentation {
            if [a.hue, a.saturation, a.value]
                .iter()
                .any(|v| !v.is_finite() || *v < 0.0)
            {
                return Err(DataError::Config(format!(
                    "colour augmentation half-widths must be finite and >= 0: {a:?}"
                )));
            }
        }
        Ok(MetaBatchSampler {
            dataset,
            config,
            normalization,
        })
    }

    /// The state statistics in use (save them with the model).
    pub fn normalization(&self) -> Option<&StateNormalization> {
        self.normalization.as_ref()
    }

    /// The configuration.
    pub fn config(&self) -> &SamplerConfig {
        &self.config
    }

    /// The dataset.
    pub fn dataset(&self) -> &Arc<Dataset> {
        &self.dataset
    }

    fn human_choices(&self, t: &TaskIndex) -> Vec<usize> {
        t.human
            .iter()
            .filter(|(d, _)| {
                self.config.human_domains.is_empty() || self.config.human_domains.contains(d)
            })
            .map(|(_, i)| *i)
            .collect()
    }

    /// Tasks of `split` that have the demos a batch needs.
    pub fn usable_tasks(&self, split: Split) -> Vec<&TaskIndex> {
        self.dataset
            .tasks_in(split)
            .filter(|t| match self.config.inner {
                InnerDemo::Human => !t.robot.is_empty() && !self.human_choices(t).is_empty(),
                InnerDemo::Robot => t.robot.len() >= 2,
            })
            .collect()
    }

    /// Meta-batch number `batch_index` of `split`: a deterministic function of the sampler
    /// seed, the split and the index. Augmentation is applied to training batches only.
    pub fn sample(&self, split: Split, batch_index: u64) -> Result<MetaBatch> {
        let usable = self.usable_tasks(split);
        let n = self.config.tasks_per_batch;
        if usable.len() < n {
            return Err(DataError::Dataset {
                path: self.dataset.root.clone(),
                reason: format!(
                    "split {split} has {} tasks with {} demos, a meta-batch needs {n}",
                    usable.len(),
                    match self.config.inner {
                        InnerDemo::Human => "a robot and a human",
                        InnerDemo::Robot => "two robot",
                    }
                ),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        rng.set_stream(split_code(split).wrapping_mul(1 << 40) ^ batch_index);
        let chosen = rand::seq::index::sample(&mut rng, usable.len(), n).into_vec();
        let seeds: Vec<u64> = (0..n).map(|_| rng.random()).collect();
        let augment = if split == Split::Train {
            self.config.augmentation
        } else {
            None
        };
        let tasks: Vec<TaskDemos> = chosen
            .par_iter()
            .zip(seeds.par_iter())
            .map(|(&ti, &seed)| self.task_demos(usable[ti], seed, augment))
            .collect::<Result<_>>()?;
        let batch = MetaBatch { tasks };
        batch.validate().map_err(|source| DataError::InvalidDemo {
            what: format!("meta-batch {batch_index} of split {split}"),
            cause: source,
        })?;
        Ok(batch)
    }

    fn robot_steps(
        &self,
        demo: &StoredDemo,
        rng: &mut ChaCha8Rng,
        colour: Option<[f32; 3]>,
    ) -> Result<RobotDemo> {
        let idx = sample_keyframe_indices(
            &demo.actions,
            demo.header.action_dim,
            self.config.frames,
            self.config.keyframe_weight,
            self.config.include_first_step,
            rng,
        );
        let Demo::Robot(mut r) = demo.select(&idx) else {
            return Err(DataError::Dataset {
                path: self.dataset.root.clone(),
                reason: "a robot-domain file holds a human demo".into(),
            });
        };
        if let Some(delta) = colour {
            shift_hsv(&mut r.frames, delta);
        }
        if let Some(norm) = &self.normalization {
            norm.apply(&mut r.states)?;
        }
        Ok(r)
    }

    fn task_demos(
        &self,
        task: &TaskIndex,
        seed: u64,
        augment: Option<ColourAugmentation>,
    ) -> Result<TaskDemos> {
        // Demo and step choices use one stream, colour noise another: switching augmentation
        // on or off does not change which demos and steps are picked. Hue and saturation are
        // drawn once per task (the same objects look alike in both demos, so the target's
        // colour in the inner video still names the outer demo's target); value (lighting) is
        // drawn per demo.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut aug_rng = ChaCha8Rng::seed_from_u64(seed);
        aug_rng.set_stream(1);
        let task_colour = augment.map(|a| a.draw(&mut aug_rng));
        let mut colour = || {
            task_colour.zip(augment).map(|([dh, ds, _], a)| {
                let [_, _, dv] = a.draw(&mut aug_rng);
                [dh, ds, dv]
            })
        };
        match self.config.inner {
            InnerDemo::Human => {
                let humans = self.human_choices(task);
                let h = humans[rng.random_range(0..humans.len())];
                let r = task.robot[rng.random_range(0..task.robot.len())];
                let human_stored = self.dataset.demo(h)?;
                let idx = match self.config.human_frames {
                    FrameSampling::Random => {
                        sample_frame_indices(human_stored.len(), self.config.frames, &mut rng)
                    }
                    FrameSampling::Spread => sample_spread_frame_indices(
                        human_stored.len(),
                        self.config.frames,
                        &mut rng,
                    ),
                };
                let mut human = match human_stored.select(&idx) {
                    Demo::Human(d) => d,
                    Demo::Robot(d) => HumanDemo {
                        frames: d.frames,
                        depth: d.depth,
                        meta: d.meta,
                    },
                };
                if let Some(delta) = colour() {
                    shift_hsv(&mut human.frames, delta);
                }
                let robot = self.robot_steps(&*self.dataset.demo(r)?, &mut rng, colour())?;
                Ok(TaskDemos {
                    task: task.task.clone(),
                    human,
                    robot,
                    inner_actions: None,
                })
            }
            InnerDemo::Robot => {
                let pair = rand::seq::index::sample(&mut rng, task.robot.len(), 2).into_vec();
                let inner = self.robot_steps(
                    &*self.dataset.demo(task.robot[pair[0]])?,
                    &mut rng,
                    colour(),
                )?;
                let robot = self.robot_steps(
                    &*self.dataset.demo(task.robot[pair[1]])?,
                    &mut rng,
                    colour(),
                )?;
                let human = HumanDemo {
                    frames: inner.frames.clone(),
                    depth: inner.depth.clone(),
                    meta: inner.meta.clone(),
                };
                Ok(TaskDemos {
                    task: task.task.clone(),
                    human,
                    robot,
                    inner_actions: Some(inner),
                })
            }
        }
    }
}

/// Batches sampled ahead on a background thread, so decoding and augmentation overlap with
/// the training step. Yields `sample(split, start)`, `sample(split, start + 1)`, ... —
/// exactly the batches [`MetaBatchSampler::sample`] gives for those indices.
pub struct Prefetcher {
    rx: Option<std::sync::mpsc::Receiver<Result<MetaBatch>>>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl MetaBatchSampler {
    /// Starts sampling `split` from batch index `start` on a background thread, keeping up
    /// to `depth` (at least 1) batches ready.
    pub fn prefetch(&self, split: Split, start: u64, depth: usize) -> Prefetcher {
        let (tx, rx) = std::sync::mpsc::sync_channel(depth.max(1));
        let sampler = self.clone();
        let handle = std::thread::spawn(move || {
            for index in start.. {
                let batch = sampler.sample(split, index);
                let failed = batch.is_err();
                if tx.send(batch).is_err() || failed {
                    break;
                }
            }
        });
        Prefetcher {
            rx: Some(rx),
            handle: Some(handle),
        }
    }
}

impl Iterator for Prefetcher {
    type Item = Result<MetaBatch>;

    fn next(&mut self) -> Option<Self::Item> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl Drop for Prefetcher {
    fn drop(&mut self) {
        // Closing the channel makes the worker's next send fail, which ends it.
        self.rx.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl std::fmt::Debug for Prefetcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prefetcher").finish_non_exhaustive()
    }
}
