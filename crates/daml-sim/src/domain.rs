//! Domains (who demonstrates, from where), rooms (backgrounds and table textures) and
//! lighting.

use daml_render::{Lighting, Material, Pattern};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::objects::random_material;
use crate::{Result, SimError};

/// Where and by whom a demo is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Domain {
    /// The robot in its own room, seen from its own camera.
    Robot,
    /// A human arm in the robot's room, seen from the robot's camera (Table 1).
    HumanSameView,
    /// A human arm in another room: another camera pose, one of the backgrounds, lighting
    /// noise (Table 2).
    HumanOtherRoom {
        /// Background id: 1..=10 for training, 11 and 12 novel.
        background: u32,
    },
}

/// Backgrounds of the other room used for meta-training.
pub const TRAIN_BACKGROUNDS: [u32; 10] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10];
/// Held-out backgrounds: novel bg 1 and novel bg 2.
pub const NOVEL_BACKGROUNDS: [u32; 2] = [11, 12];

/// The training background of a demo recorded from `seed`: `TRAIN_BACKGROUNDS[seed % 10]`.
pub fn train_background(seed: u64) -> u32 {
    TRAIN_BACKGROUNDS[(seed % TRAIN_BACKGROUNDS.len() as u64) as usize]
}

impl Domain {
    /// `robot`, `human` (or `human-same-view`), `human-other-room` (background 1), or
    /// `human-other-room:N`.
    pub fn parse(s: &str) -> Result<Domain> {
        let unknown = || SimError::UnknownName {
            kind: "domain",
            name: s.into(),
            expected: "robot, human, human-same-view, human-other-room[:N] (N in 1..=12)".into(),
        };
        match s {
            "robot" => Ok(Domain::Robot),
            "human" | "human-same-view" => Ok(Domain::HumanSameView),
            "human-other-room" => Ok(Domain::HumanOtherRoom { background: 1 }),
            other => {
                let n = other
                    .strip_prefix("human-other-room:")
                    .ok_or_else(unknown)?;
                let background: u32 = n.parse().map_err(|_| unknown())?;
                if !(1..=12).contains(&background) {
                    return Err(unknown());
                }
                Ok(Domain::HumanOtherRoom { background })
            }
        }
    }

    /// The name written into demo metadata.
    pub fn name(&self) -> &'static str {
        match self {
            Domain::Robot => "robot",
            Domain::HumanSameView => "human-same-view",
            Domain::HumanOtherRoom { .. } => "human-other-room",
        }
    }

    /// Whether a human arm demonstrates.
    pub fn is_human(&self) -> bool {
        !matches!(self, Domain::Robot)
    }

    /// Background id (0 is the robot's own room).
    pub fn background(&self) -> u32 {
        match self {
            Domain::HumanOtherRoom { background } => *background,
            _ => 0,
        }
    }
}

/// The surfaces of a room.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Table top.
    pub table: Material,
    /// Wall behind the table.
    pub wall: Material,
    /// Floor.
    pub floor: Material,
    /// Colour where nothing is hit.
    pub sky: [f32; 3],
}

/// The room with background `id`: 0 is the robot's lab (grey floor, light wall, wooden
/// table); 1..=12 are the other room's table textures and backdrops, all distinct.
pub fn room(id: u32) -> Room {
    if id == 0 {
        return Room {
            // The lab's table: a plain, light grey-beige surface (low-contrast grain), so that
            // objects, not the table's texture, are what the feature points find.
            table: Material {
                colour: [0.66, 0.63, 0.58],
                secondary: [0.62, 0.59, 0.54],
                pattern: Pattern::Noise { scale: 10.0 },
                seed: 11,
            },
            wall: Material {
                colour: [0.78, 0.8, 0.76],
                secondary: [0.7, 0.72, 0.68],
                pattern: Pattern::Noise { scale: 4.0 },
                seed: 5,
            },
            floor: Material {
                colour: [0.45, 0.45, 0.47],
                secondary: [0.38, 0.38, 0.4],
                pattern: Pattern::Checker { scale: 2.0 },
                seed: 0,
            },
            sky: [0.85, 0.87, 0.9],
        };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0000 + u64::from(id));
    let mut table = random_material(&mut rng);
    // Table textures are large-scale (cloths, boards), not object-sized.
    table.pattern = match id % 4 {
        0 => Pattern::Checker {
            scale: rng.random_range(4.0..12.0),
        },
        1 => Pattern::Stripes {
            scale: rng.random_range(3.0..10.0),
            axis: (id as usize) % 2,
        },
        2 => Pattern::Wood {
            scale: rng.random_range(8.0..20.0),
        },
        _ => Pattern::Noise {
            scale: rng.random_range(5.0..15.0),
        },
    };
    let mut wall = random_material(&mut rng);
    wall.pattern = Pattern::Noise {
        scale: rng.random_range(2.0..8.0),
    };
    let floor = random_material(&mut rng);
    let sky = [
        rng.random_range(0.5..0.95),
        rng.random_range(0.5..0.95),
        rng.random_range(0.5..0.95),
    ];
    Room {
        table,
        wall,
        floor,
        sky,
    }
}

/// The light of an episode: fixed for the robot's room; for the other room, intensity,
/// ambient level and colour scaled by `1 + u`, `u` uniform in `[-noise, noise]`, and the
/// direction jittered.
pub fn lighting(domain: &Domain, seed: u64, noise: f32) -> Lighting {
    let base = Lighting::default();
    match domain {
        Domain::HumanOtherRoom { .. } if noise > 0.0 => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x11_9470);
            let mut u = || rng.random_range(-noise..=noise);
            Lighting {
                direction: [
                    base.direction[0] + u(),
                    base.direction[1] + u(),
                    base.direction[2],
                ],
                intensity: base.intensity * (1.0 + u()),
                ambient: base.ambient * (1.0 + u()),
                colour: [1.0 + 0.3 * u(), 1.0 + 0.3 * u(), 1.0 + 0.3 * u()],
            }
        }
        _ => base,
    }
}
