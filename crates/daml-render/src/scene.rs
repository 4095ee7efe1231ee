//! What the renderer draws: primitive shapes with a placement and a material, and the light.

use serde::{Deserialize, Serialize};

use crate::Material;

/// A primitive solid centred on its placement's origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// A box with half extents along local x, y, z.
    Cuboid {
        /// Half extents in metres.
        half_extents: [f32; 3],
    },
    /// A sphere.
    Ball {
        /// Radius in metres.
        radius: f32,
    },
    /// A capsule along local z; `half_length` is half the cylindrical part.
    Capsule {
        /// Radius in metres.
        radius: f32,
        /// Half length of the cylindrical part.
        half_length: f32,
    },
    /// A cylinder along local z.
    Cylinder {
        /// Radius in metres.
        radius: f32,
        /// Half of the length along z.
        half_length: f32,
    },
}

impl Shape {
    /// Radius of a sphere about the origin that contains the shape.
    pub fn bounding_radius(&self) -> f32 {
        match *self {
            Shape::Cuboid { half_extents: h } => (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt(),
            Shape::Ball { radius } => radius,
            Shape::Capsule {
                radius,
                half_length,
            } => radius + half_length,
            Shape::Cylinder {
                radius,
                half_length,
            } => (radius * radius + half_length * half_length).sqrt(),
        }
    }

    /// Whether every size is positive and finite.
    pub fn is_valid(&self) -> bool {
        let ok = |v: f32| v.is_finite() && v > 0.0;
        match *self {
            Shape::Cuboid { half_extents: h } => h.iter().all(|v| ok(*v)),
            Shape::Ball { radius } => ok(radius),
            Shape::Capsule {
                radius,
                half_length,
            }
            | Shape::Cylinder {
                radius,
                half_length,
            } => ok(radius) && half_length.is_finite() && half_length >= 0.0,
        }
    }
}

/// Local-to-world rigid placement: `p_world = rotation * p_local + translation`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Translation in metres.
    pub translation: [f32; 3],
    /// Rotation matrix, row-major.
    pub rotation: [[f32; 3]; 3],
}

impl Placement {
    /// No rotation.
    pub const fn at(translation: [f32; 3]) -> Placement {
        Placement {
            translation,
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// Rotation of `yaw` radians about world z, then translation.
    pub fn yawed(translation: [f32; 3], yaw: f32) -> Placement {
        let (s, c) = yaw.sin_cos();
        Placement {
            translation,
            rotation: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        }
    }
}

/// One drawable object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// Its geometry.
    pub shape: Shape,
    /// Where it is.
    pub placement: Placement,
    /// How it looks.
    pub material: Material,
}

/// A directional light plus ambient light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lighting {
    /// Direction toward the light, world frame (normalised when rendering).
    pub direction: [f32; 3],
    /// Strength of the directional (Lambert) term.
    pub intensity: f32,
    /// Strength of the ambient term.
    pub ambient: f32,
    /// Colour of the light.
    pub colour: [f32; 3],
}

impl Default for Lighting {
    /// Light from above, slightly from the front-left: intensity 0.75, ambient 0.35, white.
    fn default() -> Self {
        Lighting {
            direction: [-0.3, 0.4, 1.0],
            intensity: 0.75,
            ambient: 0.35,
            colour: [1.0, 1.0, 1.0],
        }
    }
}

/// Everything in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderScene {
    /// The objects.
    pub objects: Vec<SceneObject>,
    /// Colour of rays that hit nothing.
    pub background: [f32; 3],
    /// The light.
    pub lighting: Lighting,
}
