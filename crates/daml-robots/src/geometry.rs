//! Primitive link geometry posed in a frame, as the renderer and the physics need it.

use daml_core::Pose;
use serde::{Deserialize, Serialize};

/// A primitive solid, centred on its frame's origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Geometry {
    /// A box with the given half extents along x, y, z.
    Box {
        /// Half extents in metres.
        half_extents: [f64; 3],
    },
    /// A cylinder along the frame's z axis.
    Cylinder {
        /// Radius in metres.
        radius: f64,
        /// Half of the length along z.
        half_length: f64,
    },
    /// A capsule along the frame's z axis (`half_length` excludes the caps).
    Capsule {
        /// Radius in metres.
        radius: f64,
        /// Half of the length of the cylindrical part along z.
        half_length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius in metres.
        radius: f64,
    },
}

/// One visual solid of a link, posed in the arm's base frame (or the tool frame, see
/// [`crate::UrdfArm::end_effector_shapes`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkShape {
    /// The link it belongs to.
    pub link: String,
    /// Pose of the solid's centre.
    pub pose: Pose,
    /// The solid.
    pub geometry: Geometry,
    /// Colour from the URDF material (linear RGB in `[0, 1]`), where given.
    pub rgb: Option<[f32; 3]>,
}
