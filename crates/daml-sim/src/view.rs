//! What the camera sees: [`SceneView`], a scene's render-related choices, and the render
//! scene of a [`World`].

use daml_render::{render, Camera, Image, Material, Placement, RenderScene, SceneObject, Shape};
use daml_robots::Geometry;

use crate::domain::Domain;
use crate::layout::container_parts;
use crate::math::{from_rapier, render_rotation, render_translation};
use crate::objects::ObjectShape;
use crate::world::World;
use crate::Result;

/// A scene's render-related choices.
pub trait SceneView {
    /// Whether observations include depth (RGB-D).
    fn has_depth(&self) -> bool {
        false
    }

    /// The scene's own camera, used instead of the robot's (a human-other-room domain has
    /// its own camera in every scene).
    fn camera(&self) -> Option<Camera> {
        None
    }

    /// Fixed solids drawn beside the table, room, containers and objects (a resting arm, a
    /// goal marker).
    fn props(&self) -> Vec<SceneObject> {
        Vec::new()
    }
}

impl World {
    /// Renders the current frame (depth where the scene is RGB-D).
    pub fn render(&self) -> Result<Image> {
        Ok(render(
            &self.render_scene()?,
            &self.camera,
            self.config.resolution,
            self.scene.has_depth(),
        )?)
    }

    /// Everything visible, as a render scene.
    pub fn render_scene(&self) -> Result<RenderScene> {
        let mut objs = Vec::with_capacity(32);
        let r = &self.room;
        objs.push(SceneObject {
            shape: Shape::Cuboid {
                half_extents: [0.45, 0.65, 0.02],
            },
            placement: Placement::at([0.55, 0.0, -0.02]),
            material: r.table,
        });
        objs.push(SceneObject {
            shape: Shape::Cuboid {
                half_extents: [3.0, 3.0, 0.01],
            },
            placement: Placement::at([0.5, 0.0, -0.76]),
            material: r.floor,
        });
        objs.push(SceneObject {
            shape: Shape::Cuboid {
                half_extents: [0.02, 3.0, 1.6],
            },
            placement: Placement::at([1.7, 0.0, 0.2]),
            material: r.wall,
        });
        if let Domain::HumanOtherRoom { .. } = self.domain {
            objs.push(SceneObject {
                shape: Shape::Cuboid {
                    half_extents: [3.0, 0.02, 1.6],
                },
                placement: Placement::at([0.5, 1.2, 0.2]),
                material: r.wall,
            });
        }
        objs.extend(self.scene.props());
        for c in &self.containers {
            for (centre, half) in container_parts(c) {
                objs.push(SceneObject {
                    shape: Shape::Cuboid {
                        half_extents: [half[0] as f32, half[1] as f32, half[2] as f32],
                    },
                    placement: Placement::at([
                        centre[0] as f32,
                        centre[1] as f32,
                        centre[2] as f32,
                    ]),
                    material: c.spec.material,
                });
            }
        }
        for o in &self.objects {
            let pose = from_rapier(self.phys.bodies[o.body].position());
            let shape = match o.spec.shape {
                ObjectShape::Box { half_extents: h } => Shape::Cuboid {
                    half_extents: [h[0] as f32, h[1] as f32, h[2] as f32],
                },
                ObjectShape::Cylinder {
                    radius,
                    half_height,
                } => Shape::Cylinder {
                    radius: radius as f32,
                    half_length: half_height as f32,
                },
            };
            objs.push(SceneObject {
                shape,
                placement: Placement {
                    translation: render_translation(&pose),
                    rotation: render_rotation(&pose),
                },
                material: o.spec.material,
            });
        }
        for s in self.actor.world_shapes()? {
            let shape = match s.geometry {
                Geometry::Box { half_extents: h } => Shape::Cuboid {
                    half_extents: [h[0] as f32, h[1] as f32, h[2] as f32],
                },
                Geometry::Sphere { radius } => Shape::Ball {
                    radius: radius as f32,
                },
                Geometry::Capsule {
                    radius,
                    half_length,
                } => Shape::Capsule {
                    radius: radius as f32,
                    half_length: half_length as f32,
                },
                Geometry::Cylinder {
                    radius,
                    half_length,
                } => Shape::Cylinder {
                    radius: radius as f32,
                    half_length: half_length as f32,
                },
            };
            let material = Material::solid(s.rgb.unwrap_or([0.6, 0.6, 0.62]));
            objs.push(SceneObject {
                shape,
                placement: Placement {
                    translation: render_translation(&s.pose),
                    rotation: render_rotation(&s.pose),
                },
                material,
            });
        }
        Ok(RenderScene {
            objects: objs,
            background: r.sky,
            lighting: self.lighting,
        })
    }
}
