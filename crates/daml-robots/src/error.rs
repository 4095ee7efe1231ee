//! The error type of the robots crate.

use std::path::PathBuf;

/// Everything that can go wrong while loading or using a URDF arm.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The URDF file could not be read.
    #[error("cannot read URDF {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The URDF text is not valid URDF XML.
    #[error("malformed URDF {origin}: {reason}")]
    Malformed {
        /// The file or preset the text came from.
        origin: String,
        /// What the parser said.
        reason: String,
    },
    /// A link named in the arm description is not in the URDF.
    #[error("URDF {origin} has no link '{link}'")]
    MissingLink {
        /// The file or preset.
        origin: String,
        /// The missing link.
        link: String,
    },
    /// There is no joint path from the base link to the tool link.
    #[error("URDF {origin}: no joint chain from '{base}' to '{tool}'")]
    NoChain {
        /// The file or preset.
        origin: String,
        /// The base link.
        base: String,
        /// The tool link.
        tool: String,
    },
    /// A joint on the chain has a type the arm model cannot use (floating, planar).
    #[error("URDF {origin}: joint '{joint}' has unsupported type {kind}")]
    UnsupportedJoint {
        /// The file or preset.
        origin: String,
        /// The joint.
        joint: String,
        /// Its type, in words.
        kind: String,
    },
    /// A joint has an impossible limit or axis.
    #[error("URDF {origin}: joint '{joint}': {reason}")]
    BadJoint {
        /// The file or preset.
        origin: String,
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A configuration vector of the wrong length or with values outside the limits.
    #[error("{arm}: {reason}")]
    BadConfiguration {
        /// The arm's name.
        arm: String,
        /// What is wrong.
        reason: String,
    },
    /// Human-arm dimensions that no arm can have.
    #[error("invalid human arm dimensions: {0}")]
    BadDimensions(String),
}

/// Result alias of the robots crate.
pub type Result<T, E = RobotError> = std::result::Result<T, E>;

impl From<RobotError> for daml_core::CoreError {
    fn from(e: RobotError) -> Self {
        daml_core::CoreError::Unsupported(e.to_string())
    }
}
