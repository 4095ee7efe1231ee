//! The error type of the runner.

use std::path::PathBuf;

/// Everything that can stop an experiment: a bad preset, a dataset that cannot be made, a
/// cell whose meta-training or evaluation fails, an output that cannot be written. Every
/// message names the preset, cell or file, and ends with its cause.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// A preset is inconsistent (unknown scene, repeated row key, unknown preset name, ...).
    #[error("{0}")]
    Config(String),
    /// A preset or one of its resolved tables does not parse into its settings.
    #[error("{context}: {source}")]
    Toml {
        /// The preset and section.
        context: String,
        /// The cause.
        source: Box<toml::de::Error>,
    },
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Meta-training, evaluation or a run's config failed.
    #[error("{context}: {source}")]
    Pipeline {
        /// The cell or run.
        context: String,
        /// The cause.
        source: Box<daml_pipeline::PipelineError>,
    },
    /// A dataset could not be generated, or an output file not written.
    #[error("{context}: {source}")]
    Data {
        /// The dataset or file.
        context: String,
        /// The cause.
        source: Box<daml_data::DataError>,
    },
    /// The simulator refused a scene's data settings.
    #[error("{context}: {source}")]
    Sim {
        /// The scene.
        context: String,
        /// The cause.
        source: Box<daml_sim::SimError>,
    },
    /// A config or result could not be serialised.
    #[error("serialising {what}: {reason}")]
    Serialise {
        /// What.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// A cell's worker thread panicked or did not run its cell.
    #[error("{0}")]
    Cells(String),
}

/// Result alias of the runner.
pub type Result<T, E = RunnerError> = std::result::Result<T, E>;
