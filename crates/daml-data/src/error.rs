//! The error type of the data crate. Every variant that concerns a file names it.

use std::path::PathBuf;

use daml_core::CoreError;

/// Everything that can go wrong while writing, reading, verifying or sampling demos.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file could not be read, written or renamed.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (shown in the message, so not chained as a source).
        cause: std::io::Error,
    },
    /// The MCAP container itself is broken (truncated, bad magic, bad CRC, bad record).
    #[error("{path}: not a readable MCAP file (truncated or corrupted?): {cause}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The MCAP library's error (shown in the message, so not chained as a source).
        cause: mcap::McapError,
    },
    /// The MCAP container is readable but its content is not a valid demo.
    #[error("{path}: corrupt demo: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A channel the demo's metadata requires has no message at all.
    #[error("{path}: missing channel {topic}")]
    MissingChannel {
        /// The file.
        path: PathBuf,
        /// The topic that is missing.
        topic: String,
    },
    /// An image message whose size or encoding does not match the demo's metadata.
    #[error("{path}: {topic} message {index}: expected {expected}, found {found}")]
    ImageSize {
        /// The file.
        path: PathBuf,
        /// The image topic.
        topic: String,
        /// The frame index.
        index: usize,
        /// The expected size/encoding.
        expected: String,
        /// The size/encoding found.
        found: String,
    },
    /// A file whose content hash differs from the manifest's.
    #[error("{path}: content hash mismatch: manifest has sha256 {expected}, file has {found}")]
    HashMismatch {
        /// The file.
        path: PathBuf,
        /// The manifest's hash.
        expected: String,
        /// The file's hash.
        found: String,
    },
    /// A file whose size differs from the manifest's (truncated or appended to).
    #[error("{path}: size mismatch (truncated or changed): manifest has {expected} bytes, file has {found}")]
    SizeMismatch {
        /// The file.
        path: PathBuf,
        /// The manifest's size.
        expected: u64,
        /// The file's size.
        found: u64,
    },
    /// A dataset manifest that cannot be parsed or is inconsistent.
    #[error("{path}: invalid manifest: {reason}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A demo that fails the core type checks (shapes, finiteness).
    #[error("invalid demo {what}: {cause}")]
    InvalidDemo {
        /// Which demo.
        what: String,
        /// The core check that failed (shown in the message, so not chained as a source).
        cause: CoreError,
    },
    /// A demo source could not record a demo.
    #[error("demo source '{source_name}' failed on task {task}, {domain} demo #{index}: {reason}")]
    Source {
        /// The source's scene name.
        source_name: String,
        /// The task id.
        task: String,
        /// The domain.
        domain: String,
        /// The demo index.
        index: u32,
        /// What went wrong.
        reason: String,
    },
    /// A generated file that already exists, is valid, but was made from other settings.
    #[error("{path}: exists and is valid but was generated with other settings ({reason}); refusing to overwrite it, use another output directory or delete it")]
    Conflict {
        /// The file.
        path: PathBuf,
        /// Which setting differs.
        reason: String,
    },
    /// A sampler or generator configuration that cannot work.
    #[error("invalid data config: {0}")]
    Config(String),
    /// A dataset that cannot serve a request (for example a split with too few tasks).
    #[error("dataset {path}: {reason}")]
    Dataset {
        /// The dataset directory.
        path: PathBuf,
        /// What is missing.
        reason: String,
    },
    /// A GIF could not be encoded.
    #[error("{path}: GIF encoding failed: {reason}")]
    Gif {
        /// The output file.
        path: PathBuf,
        /// The encoder's message.
        reason: String,
    },
}

/// Result alias of the data crate.
pub type Result<T, E = DataError> = std::result::Result<T, E>;

impl DataError {
    /// Shorthand for an I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            cause: source,
        }
    }

    /// Shorthand for a corrupt-content error on `path`.
    pub fn corrupt(path: impl Into<PathBuf>, reason: impl ToString) -> Self {
        DataError::Corrupt {
            path: path.into(),
            reason: reason.to_string(),
        }
    }
}
