//! The DAML policy network for burn, generic over the backend.
//!
//! [`ConvPolicy`] implements [`daml_core::Policy`] functionally: parameters are a
//! [`daml_core::ParamSet`], so the same forward pass runs on `B`, `Autodiff<B>` and
//! `Autodiff<Autodiff<B>>`. The tensor building blocks in [`ops`] avoid burn-ndarray's
//! slow `conv_transpose2d` by expressing convolution as strided slices and a matmul, whose
//! gradients are again slices and matmuls (second-order safe and fast).

pub mod colour_filters;
mod config;
pub mod frame_stats;
pub mod ops;
pub mod patches;
mod policy;
pub mod weights;

pub use config::{
    ActionHeadConfig, AdaptedParams, AuxPose, ConvLayerConfig, FirstConvInit, PolicyConfig,
    RegressionLoss,
};
pub use frame_stats::{FrameSpec, FrameStatsBackend};
pub use patches::{col2im_reference, detach_all_levels, im2col_reference, PatchBackend, PatchSpec};
pub use policy::{attended_point, most_probable_sample, template_map, template_point, ConvPolicy};

/// Errors of the policy network crate.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// The architecture config is inconsistent.
    #[error("invalid policy config: {0}")]
    Config(String),
    /// A weights file could not be used.
    #[error("weights file {path}: {reason}")]
    Weights {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        reason: String,
    },
}

impl From<NnError> for daml_core::CoreError {
    fn from(e: NnError) -> Self {
        daml_core::CoreError::config("policy", e)
    }
}
