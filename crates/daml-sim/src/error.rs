//! The error type of the simulation crate.

/// Everything that can go wrong while building or running a scene.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The robot or human arm could not be built (bad URDF, bad dimensions).
    #[error(transparent)]
    Robot(#[from] daml_robots::RobotError),
    /// A frame could not be rendered.
    #[error(transparent)]
    Render(#[from] daml_render::RenderError),
    /// Kinematics or shapes from the core vocabulary failed.
    #[error(transparent)]
    Core(#[from] daml_core::CoreError),
    /// An unknown scene, domain, robot or demonstrator name.
    #[error("unknown {kind} '{name}'; expected one of: {expected}")]
    UnknownName {
        /// What was named (scene, domain, ...).
        kind: &'static str,
        /// The name given.
        name: String,
        /// The accepted names.
        expected: String,
    },
    /// A configuration value out of range.
    #[error("invalid simulation config: {0}")]
    InvalidConfig(String),
    /// An action of the wrong size or with non-finite values.
    #[error("invalid action for {scene}: {reason}")]
    InvalidAction {
        /// The scene.
        scene: String,
        /// What is wrong.
        reason: String,
    },
    /// A request that does not fit the scene (e.g. a human demonstrator in sim-push).
    #[error("{0}")]
    Unsupported(String),
}

/// Result alias of the simulation crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;

impl From<SimError> for daml_core::CoreError {
    fn from(e: SimError) -> Self {
        match e {
            SimError::Core(c) => c,
            other => daml_core::CoreError::Unsupported(other.to_string()),
        }
    }
}
