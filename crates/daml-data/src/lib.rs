//! Demonstration datasets of the DAML reproduction.
//!
//! The paper meta-trains on a few thousand human and robot demonstrations (10 Hz, 3-8 s,
//! 40 frames sampled per demo). This crate stores them as files a person can open in
//! Foxglove and feeds them to meta-training:
//!
//! * [`file`] — one demo per MCAP file: camera (`foxglove.RawImage`), depth, robot state,
//!   actions, gripper command and a metadata record; reader with clear errors.
//! * [`manifest`] — `manifest.json`: tasks, splits, and a SHA-256 per file.
//! * [`generate`] — the [`DemoSource`] trait and the parallel, resumable, atomic generation
//!   driver; [`RandomSource`] is a synthetic source for tests.
//! * [`sampler`] — [`Dataset`] (parallel decode, in-memory cache) and
//!   [`MetaBatchSampler`] producing [`daml_core::MetaBatch`]es with colour augmentation and
//!   state normalisation.
//! * [`gif_out`] — a demo as an animated GIF.

pub mod augment;
pub mod error;
pub mod file;
pub mod generate;
pub mod gif_out;
pub mod hash;
pub mod manifest;
pub mod random_source;
pub mod sampler;
pub mod types;

pub use augment::ColourAugmentation;
pub use error::{DataError, Result};
pub use file::{
    decode_demo, encode_demo, read_demo_file, write_demo_file, DemoHeader, FileInfo, StoredDemo,
};
pub use generate::{generate, DemoSource, GenerateConfig, GenerateReport, TaskLimits};
pub use gif_out::write_demo_gif;
pub use manifest::{DatasetSummary, Manifest, ManifestDemo, ManifestTask, VerifyReport};
pub use random_source::{RandomSource, RandomSourceConfig};
pub use sampler::{
    sample_frame_indices, sample_frame_indices_from_start, sample_keyframe_indices,
    sample_spread_frame_indices, CacheMode, Dataset, DatasetOptions, FrameSampling, InnerDemo,
    MetaBatchSampler, Prefetcher, SamplerConfig, StateNormalization,
};
pub use types::{Demo, Domain, Split};
