//! The procedural object library: objects and containers deterministic by id, and the fixed
//! train / validation / held-out splits of every scene.
//!
//! Ids are grouped by object set (one range per scene family) so the splits never overlap:
//! an id belongs to exactly one set and one split, and its shape, size, mass, friction, colour
//! and texture depend on the id alone.

use daml_render::{Material, Pattern};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{Result, SimError};

/// A split of an object set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Meta-training objects.
    Train,
    /// Objects held out for model selection.
    Validation,
    /// Held-out evaluation objects (never seen in training).
    Test,
}

impl Split {
    /// All splits.
    pub const ALL: [Split; 3] = [Split::Train, Split::Validation, Split::Test];

    /// Parses `train`, `val`/`validation`, `test`.
    pub fn parse(s: &str) -> Result<Split> {
        match s {
            "train" => Ok(Split::Train),
            "val" | "validation" => Ok(Split::Validation),
            "test" => Ok(Split::Test),
            other => Err(SimError::UnknownName {
                kind: "split",
                name: other.into(),
                expected: "train, val, test".into(),
            }),
        }
    }
}

/// The object families, one per experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObjectSet {
    /// PR2 pushing (Table 1 and Table 2): objects to push.
    Pushing,
    /// PR2 placing: held objects and containers.
    Placing,
    /// PR2 pick-and-place: objects to pick and containers.
    PickPlace,
    /// Sawyer placing (kinesthetic).
    SawyerPlacing,
    /// Simulated pushing (Table 3): object shapes ("meshes").
    SimPush,
}

/// How many ids each split of a set has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitSizes {
    /// Training ids.
    pub train: u32,
    /// Validation ids.
    pub validation: u32,
    /// Held-out test ids.
    pub test: u32,
}

impl ObjectSet {
    /// All sets.
    pub const ALL: [ObjectSet; 5] = [
        ObjectSet::Pushing,
        ObjectSet::Placing,
        ObjectSet::PickPlace,
        ObjectSet::SawyerPlacing,
        ObjectSet::SimPush,
    ];

    /// Split sizes. Test sizes are the paper's held-out counts (pushing 12, placing 15,
    /// pick-and-place 15, Sawyer placing 18, sim-push 11 meshes); validation sizes are the
    /// paper's validation sets (8, 12, 12, 20; sim-push none, so 0); training sizes are chosen
    /// to give roughly ten demos per object for the paper's demo counts (640 pushing, 1293
    /// placing, 1008 pick-and-place) and the 105 training meshes of sim-push.
    pub fn sizes(self) -> SplitSizes {
        match self {
            ObjectSet::Pushing => SplitSizes {
                train: 80,
                validation: 8,
                test: 12,
            },
            ObjectSet::Placing => SplitSizes {
                train: 130,
                validation: 12,
                test: 15,
            },
            ObjectSet::PickPlace => SplitSizes {
                train: 100,
                validation: 12,
                test: 15,
            },
            ObjectSet::SawyerPlacing => SplitSizes {
                train: 100,
                validation: 20,
                test: 18,
            },
            ObjectSet::SimPush => SplitSizes {
                train: 105,
                validation: 0,
                test: 11,
            },
        }
    }

    fn base(self) -> u32 {
        match self {
            ObjectSet::Pushing => 0,
            ObjectSet::Placing => 1000,
            ObjectSet::PickPlace => 2000,
            ObjectSet::SawyerPlacing => 3000,
            ObjectSet::SimPush => 4000,
        }
    }

    /// The set an id belongs to, if any.
    pub fn of(id: u32) -> Option<ObjectSet> {
        ObjectSet::ALL.into_iter().find(|s| {
            let z = s.sizes();
            id >= s.base() && id < s.base() + z.train + z.validation + z.test
        })
    }

    /// The ids of one split, in order.
    pub fn ids(self, split: Split) -> Vec<u32> {
        let z = self.sizes();
        let b = self.base();
        let (start, len) = match split {
            Split::Train => (b, z.train),
            Split::Validation => (b + z.train, z.validation),
            Split::Test => (b + z.train + z.validation, z.test),
        };
        (start..start + len).collect()
    }

    /// The split an id of this set is in.
    pub fn split_of(self, id: u32) -> Option<Split> {
        Split::ALL.into_iter().find(|s| self.ids(*s).contains(&id))
    }
}

/// Shape of a library object (upright).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ObjectShape {
    /// A box with these half extents (x, y, z).
    Box {
        /// Half extents in metres.
        half_extents: [f64; 3],
    },
    /// An upright cylinder.
    Cylinder {
        /// Radius in metres.
        radius: f64,
        /// Half height in metres.
        half_height: f64,
    },
}

impl ObjectShape {
    /// Half of the object's height.
    pub fn half_height(&self) -> f64 {
        match *self {
            ObjectShape::Box { half_extents } => half_extents[2],
            ObjectShape::Cylinder { half_height, .. } => half_height,
        }
    }

    /// Largest horizontal half extent (radius of the footprint's bounding circle).
    pub fn footprint_radius(&self) -> f64 {
        match *self {
            ObjectShape::Box { half_extents: h } => (h[0] * h[0] + h[1] * h[1]).sqrt(),
            ObjectShape::Cylinder { radius, .. } => radius,
        }
    }

    /// Half extent along world y for an unrotated object.
    pub fn half_width_y(&self) -> f64 {
        match *self {
            ObjectShape::Box { half_extents: h } => h[1],
            ObjectShape::Cylinder { radius, .. } => radius,
        }
    }
}

/// A library object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Its id.
    pub id: u32,
    /// Geometry.
    pub shape: ObjectShape,
    /// Mass in kg.
    pub mass: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Appearance.
    pub material: Material,
}

/// A container (open box) that objects are placed into.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContainerSpec {
    /// Its id.
    pub id: u32,
    /// Half of the inner side length (square footprint), metres.
    pub half_inner: f64,
    /// Height of the walls above the table.
    pub wall_height: f64,
    /// Thickness of walls and floor.
    pub wall_thickness: f64,
    /// Appearance.
    pub material: Material,
}

impl ContainerSpec {
    /// Half of the outer side length.
    pub fn half_outer(&self) -> f64 {
        self.half_inner + self.wall_thickness
    }
}

fn rng_for(kind: u64, id: u32) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(
        kind.wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ u64::from(id).wrapping_mul(0xbf58_476d_1ce4_e5b9),
    )
}

fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// Scale ranges (checker, stripes, noise, wood, dots) of [`random_material`]'s patterns.
const FINE_PATTERN_SCALES: [std::ops::Range<f32>; 5] =
    [25.0..60.0, 20.0..50.0, 20.0..60.0, 30.0..80.0, 30.0..70.0];
/// Scale ranges of [`object_material`]'s patterns: coarse enough to stay visible at 64x64.
const COARSE_PATTERN_SCALES: [std::ops::Range<f32>; 5] =
    [8.0..16.0, 8.0..16.0, 8.0..20.0, 10.0..25.0, 10.0..20.0];

/// One of the procedural patterns (or a solid colour), with a scale drawn from `scales`
/// (checker, stripes, noise, wood, dots).
fn random_pattern(rng: &mut ChaCha8Rng, scales: &[std::ops::Range<f32>; 5]) -> Pattern {
    let kind = rng.random_range(0..6);
    let range = |i: usize| scales[i].clone();
    match kind {
        0 => Pattern::Solid,
        1 => Pattern::Checker {
            scale: rng.random_range(range(0)),
        },
        2 => Pattern::Stripes {
            scale: rng.random_range(range(1)),
            axis: rng.random_range(0..3),
        },
        3 => Pattern::Noise {
            scale: rng.random_range(range(2)),
        },
        4 => Pattern::Wood {
            scale: rng.random_range(range(3)),
        },
        _ => Pattern::Dots {
            scale: rng.random_range(range(4)),
        },
    }
}

/// A random material: two related colours and one of the procedural patterns.
pub fn random_material(rng: &mut ChaCha8Rng) -> Material {
    let h: f32 = rng.random();
    let colour = hsv(h, rng.random_range(0.45..1.0), rng.random_range(0.35..0.95));
    let secondary = hsv(
        h + rng.random_range(0.15..0.85),
        rng.random_range(0.2..1.0),
        rng.random_range(0.2..1.0),
    );
    let pattern = random_pattern(rng, &FINE_PATTERN_SCALES);
    Material {
        colour,
        secondary,
        pattern,
        seed: rng.random(),
    }
}

/// The material of a library object or container: one saturated, bright base colour, and a
/// pattern in a darker or lighter shade of the same hue at a scale that stays visible at the
/// CPU presets' 64x64 pixels (a pattern finer than a pixel would only alias). The base hue is
/// what tells two objects of a task apart; the task sampler keeps the hues of a task's
/// objects apart (see [`hue_distance`]).
pub fn object_material(rng: &mut ChaCha8Rng) -> Material {
    let h: f32 = rng.random();
    let colour = hsv(h, rng.random_range(0.6..1.0), rng.random_range(0.6..0.95));
    let secondary = hsv(
        h + rng.random_range(-0.03..0.03),
        rng.random_range(0.5..1.0),
        rng.random_range(0.3..0.55),
    );
    let pattern = random_pattern(rng, &COARSE_PATTERN_SCALES);
    Material {
        colour,
        secondary,
        pattern,
        seed: rng.random(),
    }
}

/// Distance between two hues in turns, in `[0, 0.5]`.
pub fn hue_distance(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(1.0);
    d.min(1.0 - d)
}

/// The base hue (turns) of an RGB colour.
pub fn hue_of([r, g, b]: [f32; 3]) -> f32 {
    let max = r.max(g).max(b);
    let d = max - r.min(g).min(b);
    if d <= 0.0 {
        return 0.0;
    }
    let h = if max == r {
        ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        (b - r) / d + 2.0
    } else {
        (r - g) / d + 4.0
    };
    h / 6.0
}

/// The object with this id. Ids outside every set still give a valid object (from the
/// pushing ranges), so the function never fails.
pub fn object_spec(id: u32) -> ObjectSpec {
    let set = ObjectSet::of(id).unwrap_or(ObjectSet::Pushing);
    let mut rng = rng_for(1, id);
    // Held objects must fit between open gripper fingers; pushed objects may be larger.
    let (lo, hi, hlo, hhi) = match set {
        ObjectSet::Pushing => (0.03, 0.045, 0.025, 0.045),
        ObjectSet::SimPush => (0.025, 0.04, 0.02, 0.04),
        ObjectSet::Placing | ObjectSet::SawyerPlacing => (0.018, 0.026, 0.018, 0.03),
        // Pick-and-place items are picked up from the table, so the arm has to find them in
        // the image: 5.6-7.2 cm across (4-5 px at 64x64), as wide as the smaller pushed
        // objects, still between the open fingers (issue 9, twenty-sixth session).
        ObjectSet::PickPlace => (0.028, 0.036, 0.02, 0.03),
    };
    let shape = if rng.random_bool(0.5) {
        ObjectShape::Box {
            half_extents: [
                rng.random_range(lo..hi),
                rng.random_range(lo..hi),
                rng.random_range(hlo..hhi),
            ],
        }
    } else {
        ObjectShape::Cylinder {
            radius: rng.random_range(lo..hi),
            half_height: rng.random_range(hlo..hhi),
        }
    };
    ObjectSpec {
        id,
        shape,
        mass: rng.random_range(0.08..0.4),
        friction: rng.random_range(0.4..0.9),
        material: if set == ObjectSet::SimPush {
            random_material(&mut rng)
        } else {
            object_material(&mut rng)
        },
    }
}

/// The container with this id (same id ranges and splits as [`object_spec`]).
pub fn container_spec(id: u32) -> ContainerSpec {
    let mut rng = rng_for(2, id);
    ContainerSpec {
        id,
        half_inner: rng.random_range(0.055..0.07),
        wall_height: rng.random_range(0.025..0.045),
        wall_thickness: 0.008,
        material: object_material(&mut rng),
    }
}

/// Number of sim-push textures: the first [`SIM_PUSH_TRAIN_TEXTURES`] are for training, the
/// rest are held out.
pub const SIM_PUSH_TEXTURES: u32 = 100;
/// Training textures of sim-push.
pub const SIM_PUSH_TRAIN_TEXTURES: u32 = 80;

/// Texture `texture` of the sim-push texture library.
pub fn sim_push_texture(texture: u32) -> Material {
    random_material(&mut rng_for(3, texture))
}

/// The texture ids of a sim-push split (validation shares the training textures).
pub fn sim_push_texture_ids(split: Split) -> Vec<u32> {
    match split {
        Split::Test => (SIM_PUSH_TRAIN_TEXTURES..SIM_PUSH_TEXTURES).collect(),
        _ => (0..SIM_PUSH_TRAIN_TEXTURES).collect(),
    }
}
