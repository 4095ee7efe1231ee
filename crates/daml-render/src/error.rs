//! The error type of the renderer.

use std::path::PathBuf;

/// Everything that can go wrong while rendering or writing an image.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A camera or resolution that cannot produce an image.
    #[error("invalid camera: {0}")]
    InvalidCamera(String),
    /// A shape with non-positive or non-finite sizes.
    #[error("invalid shape {index}: {reason}")]
    InvalidShape {
        /// Index of the object in the scene.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// The image could not be written.
    #[error("cannot write image {path}: {reason}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
}

/// Result alias of the renderer.
pub type Result<T, E = RenderError> = std::result::Result<T, E>;
