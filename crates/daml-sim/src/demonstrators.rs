//! The pool of human demonstrators: arm dimensions, skin and sleeve colours, and motion style,
//! deterministic by id. Demonstrators used for evaluation never appear in training.

use daml_robots::HumanArmDims;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::objects::Split;

/// One human demonstrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Demonstrator {
    /// Pool id.
    pub id: u32,
    /// Arm sizes and colours.
    pub arm: HumanArmDims,
    /// Hand speed along a path, m/s.
    pub speed: f64,
    /// Height of the arc over obstacles, metres.
    pub lift: f64,
    /// Sideways bulge of approach paths, metres (signed).
    pub sway: f64,
}

/// Demonstrators seen in meta-training (and validation).
pub const TRAIN_DEMONSTRATORS: std::ops::Range<u32> = 0..8;
/// Held-out demonstrators used only for evaluation demos.
pub const EVAL_DEMONSTRATORS: std::ops::Range<u32> = 8..10;

/// The ids of the demonstrators of a split (train and validation share the training pool).
pub fn demonstrator_pool(split: Split) -> Vec<u32> {
    match split {
        Split::Test => EVAL_DEMONSTRATORS.collect(),
        _ => TRAIN_DEMONSTRATORS.collect(),
    }
}

const SKIN_TONES: [[f32; 3]; 6] = [
    [0.95, 0.8, 0.7],
    [0.87, 0.67, 0.55],
    [0.76, 0.57, 0.42],
    [0.6, 0.42, 0.3],
    [0.45, 0.3, 0.2],
    [0.32, 0.2, 0.13],
];

/// Demonstrator `id`.
pub fn demonstrator(id: u32) -> Demonstrator {
    let mut rng =
        ChaCha8Rng::seed_from_u64(0xde30_0000 ^ u64::from(id).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let scale = rng.random_range(0.9..1.1);
    let arm = HumanArmDims {
        upper_arm: 0.30 * scale,
        forearm: 0.26 * scale,
        hand: 0.18 * rng.random_range(0.92..1.08),
        upper_arm_radius: rng.random_range(0.038..0.055),
        forearm_radius: rng.random_range(0.03..0.042),
        hand_width: rng.random_range(0.075..0.095),
        hand_thickness: rng.random_range(0.025..0.035),
        skin_rgb: SKIN_TONES[(id as usize * 5 + rng.random_range(0..3)) % SKIN_TONES.len()],
        sleeve_rgb: [
            rng.random_range(0.05..0.9),
            rng.random_range(0.05..0.9),
            rng.random_range(0.05..0.9),
        ],
    };
    Demonstrator {
        id,
        arm,
        speed: rng.random_range(0.25..0.38),
        lift: rng.random_range(0.04..0.09),
        sway: rng.random_range(-0.05..0.05),
    }
}
