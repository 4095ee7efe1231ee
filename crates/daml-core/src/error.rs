//! The error type of the core crate.

use std::path::PathBuf;

/// Everything that can go wrong in the core vocabulary.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A configuration could not be parsed or is inconsistent.
    #[error("invalid config {origin}: {reason}")]
    InvalidConfig {
        /// Where the config came from (a file path or a preset name).
        origin: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Data whose shape does not fit what a component expects.
    #[error("shape mismatch in {what}: expected {expected}, found {found}")]
    Shape {
        /// The thing being checked.
        what: String,
        /// The expected shape, in words.
        expected: String,
        /// The shape that was found.
        found: String,
    },
    /// A name that no registry entry answers to.
    #[error("unknown {kind} '{name}'; registered: {available}")]
    UnknownPlugin {
        /// The plugin kind (loss, learner, embodiment, ...).
        kind: String,
        /// The name that was asked for.
        name: String,
        /// The registered names, comma separated.
        available: String,
    },
    /// A loss or gradient became NaN or infinite.
    #[error("non-finite value in {what}: {value}")]
    NonFinite {
        /// Where it was found.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A request a component cannot serve (for example adapting from a demo without actions
    /// with a loss that needs actions).
    #[error("{0}")]
    Unsupported(String),
}

/// Result alias of the core crate.
pub type Result<T, E = CoreError> = std::result::Result<T, E>;

impl CoreError {
    /// Shorthand for a shape error.
    pub fn shape(what: impl Into<String>, expected: impl ToString, found: impl ToString) -> Self {
        CoreError::Shape {
            what: what.into(),
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }

    /// Shorthand for a config error.
    pub fn config(origin: impl Into<String>, reason: impl ToString) -> Self {
        CoreError::InvalidConfig {
            origin: origin.into(),
            reason: reason.to_string(),
        }
    }
}
