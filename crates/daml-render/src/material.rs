//! Surface appearance: base and secondary colours mixed by a procedural pattern evaluated at
//! the hit point in the object's own frame (solid textures, so they move with the object).

use serde::{Deserialize, Serialize};

/// A procedural pattern.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Pattern {
    /// The base colour only.
    Solid,
    /// A 3-D checkerboard with cells of `1 / scale` metres.
    Checker {
        /// Cells per metre.
        scale: f32,
    },
    /// Stripes across local axis `axis` (0 = x, 1 = y, 2 = z).
    Stripes {
        /// Stripe pairs per metre.
        scale: f32,
        /// Local axis the stripes vary along.
        axis: usize,
    },
    /// Smooth value noise.
    Noise {
        /// Noise features per metre.
        scale: f32,
    },
    /// Concentric rings about the local z axis, perturbed by noise (wood grain).
    Wood {
        /// Rings per metre.
        scale: f32,
    },
    /// Dots on a cubic lattice.
    Dots {
        /// Dots per metre.
        scale: f32,
    },
}

/// A surface: `colour` and `secondary` mixed by `pattern`; `seed` decorrelates noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Base colour, linear RGB in `[0, 1]`.
    pub colour: [f32; 3],
    /// Second colour of the pattern.
    pub secondary: [f32; 3],
    /// How the two are mixed.
    pub pattern: Pattern,
    /// Seed of the noise patterns.
    pub seed: u32,
}

impl Material {
    /// A single-colour material.
    pub const fn solid(colour: [f32; 3]) -> Material {
        Material {
            colour,
            secondary: colour,
            pattern: Pattern::Solid,
            seed: 0,
        }
    }

    /// The albedo at local point `p`.
    #[inline]
    pub fn albedo(&self, p: [f32; 3]) -> [f32; 3] {
        let t = match self.pattern {
            Pattern::Solid => return self.colour,
            Pattern::Checker { scale } => {
                let s = (p[0] * scale).floor() as i64
                    + (p[1] * scale).floor() as i64
                    + (p[2] * scale).floor() as i64;
                (s & 1) as f32
            }
            Pattern::Stripes { scale, axis } => {
                let v = p[axis.min(2)] * scale;
                if v - v.floor() < 0.5 {
                    0.0
                } else {
                    1.0
                }
            }
            Pattern::Noise { scale } => {
                value_noise([p[0] * scale, p[1] * scale, p[2] * scale], self.seed)
            }
            Pattern::Wood { scale } => {
                let r = (p[0] * p[0] + p[1] * p[1]).sqrt() * scale
                    + 2.0 * value_noise([p[0] * 4.0, p[1] * 4.0, p[2] * 4.0], self.seed);
                let f = r - r.floor();
                if f < 0.35 {
                    1.0
                } else {
                    0.0
                }
            }
            Pattern::Dots { scale } => {
                let c = [p[0] * scale, p[1] * scale, p[2] * scale];
                let d: f32 = c.iter().map(|v| (v - v.floor() - 0.5).powi(2)).sum();
                if d < 0.09 {
                    1.0
                } else {
                    0.0
                }
            }
        };
        [
            self.colour[0] + t * (self.secondary[0] - self.colour[0]),
            self.colour[1] + t * (self.secondary[1] - self.colour[1]),
            self.colour[2] + t * (self.secondary[2] - self.colour[2]),
        ]
    }
}

#[inline]
fn hash2(x: i32, y: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0x9e37_79b9);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 13;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Value noise in `[0, 1]`: bilinear lattice noise over a plane that slices 3-D space
/// obliquely (so every face of a solid shows texture), smoothstep-interpolated.
#[inline]
pub fn value_noise(p: [f32; 3], seed: u32) -> f32 {
    let u = p[0] + 0.57 * p[2];
    let v = p[1] - 0.43 * p[2];
    let (fu, fv) = (u.floor(), v.floor());
    let (iu, iv) = (fu as i32, fv as i32);
    let (tu, tv) = (u - fu, v - fv);
    let (su, sv) = (tu * tu * (3.0 - 2.0 * tu), tv * tv * (3.0 - 2.0 * tv));
    let a = hash2(iu, iv, seed);
    let b = hash2(iu + 1, iv, seed);
    let c = hash2(iu, iv + 1, seed);
    let d = hash2(iu + 1, iv + 1, seed);
    let top = a + su * (b - a);
    let bottom = c + su * (d - c);
    top + sv * (bottom - top)
}
