//! The DAML pipeline: meta-training runs and their evaluation on held-out objects.
//!
//! * [`train`]: meta-trains a learner (any learner of the registry, by the name in
//!   [`TrainConfig::learner`], through `daml_core::MetaLearner`) on a dataset directory into a run directory, with a
//!   progress bar, metrics (`metrics.jsonl`), periodic validation (optionally in closed
//!   loop on the validation objects, [`RolloutValidation`]), atomic checkpoints, exact
//!   resume, model selection (validation loss, identification or closed-loop success), a learning-curve PNG, a NaN/inf stop
//!   that keeps the last good checkpoint, and a safetensors export of the selected policy.
//! * [`evaluate`]: for each held-out object, one human demo by a demonstrator never seen in
//!   training, one adaptation (Algorithm 2), then closed-loop rollouts in the simulator;
//!   success rate with failures split into misidentified task and control failure,
//!   per-episode JSON and side-by-side GIFs of the human demo and the rollouts; with the
//!   same placements, the controls `unadapted` (theta), `shuffled` (demo of the mirrored
//!   task) and `oracle` (robot-domain demo), and per episode the object or container chosen.
//!
//! Run directory layout (every file is written atomically):
//!
//! | file | contents |
//! |---|---|
//! | `config.json` | the resolved [`TrainConfig`] (seed included) and the dataset it used |
//! | `metrics.jsonl` | one JSON object per logged iteration (train) and per validation |
//! | `checkpoint.json` | the latest [`Checkpoint`]: learner state, optimiser, normalisation |
//! | `best.json` | the checkpoint with the lowest validation loss (model selection) |
//! | `learning_curve.png` | training and validation meta-loss |
//! | `policy.safetensors` | the selected learner's named parameters (DAML: theta `conv.0.weight`, ... and psi `loss.*`) |
//! | `eval/` | `summary.json`, `episodes.json`, rollout `*.mcap` and `*.gif` from [`evaluate`] |

mod error;
pub mod eval;
mod io;
pub mod train;

pub use error::{PipelineError, Result};
pub use eval::{
    evaluate, mirrored_task, Condition, ConditionSummary, EpisodeResult, EvalBackground,
    EvalConfig, EvalSummary,
};
pub use train::{
    build_learner, dataset_shapes, export_safetensors, load_learner, read_checkpoint, read_metrics,
    read_run_config, train, BestModel, Checkpoint, Identification, MetricRecord, ModelSelection,
    RolloutScore, RolloutValidation, TrainConfig, TrainReport, WarmStartConfig,
};

/// The learner registry's types, re-exported: [`train`] and [`evaluate`] take a
/// `Registry<LearnerConstructor<B>>` (start from [`builtin_learners`] and register your own).
pub use daml_learners::{builtin_learners, LearnerConstructor, LearnerSpec, BUILTIN_LEARNERS};

/// The CPU backend pipeline runs use by default (DAML wraps it in two autodiff layers).
/// [`train`] and [`evaluate`] are generic over any `daml_nn::PatchBackend`.
pub type CpuBackend = burn_ndarray::NdArray<f32>;

/// burn-wgpu's GPU backend (f32, with fusion), for [`train`] and [`evaluate`] on a GPU
/// (`wgpu` feature). Its im2col is the tensor-op fallback of `daml_nn::PatchBackend`.
#[cfg(feature = "wgpu")]
pub type WgpuBackend = burn_wgpu::Wgpu;
