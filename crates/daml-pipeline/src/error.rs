//! The error type of the pipeline.

use std::path::PathBuf;

/// Everything that can stop a training or evaluation run.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A JSON file is malformed or does not match what it should hold.
    #[error("{path}: {reason}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A configuration value is invalid or inconsistent with the data.
    #[error("invalid run config: {0}")]
    Config(String),
    /// The loss became NaN or infinite; the last good checkpoint is kept.
    #[error("training stopped at iteration {iteration}: {what} is {value}; the last good checkpoint ({checkpoint}) is kept")]
    NonFinite {
        /// The iteration whose loss was not finite.
        iteration: u64,
        /// Which loss.
        what: String,
        /// Its value.
        value: f64,
        /// Where the last good checkpoint is (or "none" when nothing was saved yet).
        checkpoint: String,
    },
    /// An existing run directory holds a run of another configuration.
    #[error("{path}: {reason}")]
    Conflict {
        /// The file that differs.
        path: PathBuf,
        /// How.
        reason: String,
    },
    /// The dataset could not be read or sampled.
    #[error(transparent)]
    Data(#[from] daml_data::DataError),
    /// The learner failed.
    #[error(transparent)]
    Learner(#[from] daml_learners::LearnerError),
    /// A core error (shapes, unsupported requests).
    #[error(transparent)]
    Core(#[from] daml_core::CoreError),
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] daml_sim::SimError),
    /// A plot or GIF could not be written.
    #[error(transparent)]
    Report(#[from] daml_report::ReportError),
    /// The policy weights could not be exported.
    #[error(transparent)]
    Nn(#[from] daml_nn::NnError),
}

/// Result alias of the pipeline.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;
