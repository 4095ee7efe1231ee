//! A fixed table-top scene of twenty solids, used by the golden-image test and the
//! throughput example so both measure the same thing.

use crate::{Camera, Lighting, Material, Pattern, Placement, RenderScene, SceneObject, Shape};

/// Table, floor, back wall, three containers, two objects and an arm of capsules.
pub fn demo_scene() -> (RenderScene, Camera) {
    let mut objects = Vec::new();
    let mut add = |shape, placement, material| {
        objects.push(SceneObject {
            shape,
            placement,
            material,
        })
    };
    let wood = Material {
        colour: [0.55, 0.38, 0.22],
        secondary: [0.42, 0.27, 0.15],
        pattern: Pattern::Wood { scale: 18.0 },
        seed: 3,
    };
    add(
        Shape::Cuboid {
            half_extents: [0.5, 0.6, 0.02],
        },
        Placement::at([0.6, 0.0, -0.02]),
        wood,
    );
    let floor = Material {
        colour: [0.5, 0.5, 0.52],
        secondary: [0.35, 0.35, 0.37],
        pattern: Pattern::Checker { scale: 3.0 },
        seed: 0,
    };
    add(
        Shape::Cuboid {
            half_extents: [3.0, 3.0, 0.01],
        },
        Placement::at([0.6, 0.0, -0.75]),
        floor,
    );
    let wall = Material {
        colour: [0.7, 0.72, 0.65],
        secondary: [0.6, 0.62, 0.55],
        pattern: Pattern::Noise { scale: 6.0 },
        seed: 9,
    };
    add(
        Shape::Cuboid {
            half_extents: [0.02, 3.0, 1.5],
        },
        Placement::at([1.6, 0.0, 0.0]),
        wall,
    );
    for (i, y) in [-0.25f32, 0.0, 0.25].iter().enumerate() {
        let m = Material {
            colour: [0.2 + 0.3 * i as f32, 0.3, 0.7 - 0.2 * i as f32],
            secondary: [0.9, 0.9, 0.9],
            pattern: Pattern::Stripes {
                scale: 30.0,
                axis: 2,
            },
            seed: i as u32,
        };
        add(
            Shape::Cuboid {
                half_extents: [0.07, 0.07, 0.005],
            },
            Placement::at([0.6, *y, 0.005]),
            m,
        );
        for (dx, dy, hx, hy) in [
            (0.065, 0.0, 0.005, 0.07),
            (-0.065, 0.0, 0.005, 0.07),
            (0.0, 0.065, 0.07, 0.005),
            (0.0, -0.065, 0.07, 0.005),
        ] {
            add(
                Shape::Cuboid {
                    half_extents: [hx, hy, 0.03],
                },
                Placement::at([0.6 + dx, y + dy, 0.03]),
                m,
            );
        }
    }
    let red = Material {
        colour: [0.85, 0.15, 0.1],
        secondary: [0.95, 0.8, 0.2],
        pattern: Pattern::Dots { scale: 40.0 },
        seed: 1,
    };
    add(
        Shape::Cylinder {
            radius: 0.035,
            half_length: 0.04,
        },
        Placement::at([0.4, -0.1, 0.04]),
        red,
    );
    add(
        Shape::Ball { radius: 0.04 },
        Placement::at([0.42, 0.15, 0.04]),
        Material::solid([0.1, 0.7, 0.3]),
    );
    let grey = Material::solid([0.75, 0.75, 0.78]);
    add(
        Shape::Capsule {
            radius: 0.05,
            half_length: 0.2,
        },
        Placement {
            translation: [0.1, -0.3, 0.35],
            rotation: [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]],
        },
        grey,
    );
    add(
        Shape::Capsule {
            radius: 0.04,
            half_length: 0.16,
        },
        Placement {
            translation: [0.35, -0.3, 0.25],
            rotation: [[0.8, 0.0, 0.6], [0.0, 1.0, 0.0], [-0.6, 0.0, 0.8]],
        },
        grey,
    );
    add(
        Shape::Cuboid {
            half_extents: [0.03, 0.05, 0.04],
        },
        Placement::at([0.5, -0.3, 0.12]),
        Material::solid([0.2, 0.2, 0.22]),
    );
    let scene = RenderScene {
        objects,
        background: [0.8, 0.85, 0.9],
        lighting: Lighting::default(),
    };
    let camera = Camera {
        eye: [-0.15, 0.0, 0.75],
        target: [0.6, 0.0, 0.0],
        up: [0.0, 0.0, 1.0],
        fov_y_deg: 55.0,
        near: 0.1,
        far: 3.0,
    };
    (scene, camera)
}
