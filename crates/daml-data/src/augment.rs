//! Colour augmentation: the appendix's "noise uniformly sampled in [-0.3, 0.3] added to hue,
//! saturation and value" of training images.
//!
//! One `(dh, ds, dv)` is drawn per demo and applied to all its frames (a change of lighting
//! is a property of the video, not of single frames). Hue is measured in turns (`[0, 1)`, as
//! in TensorFlow's `adjust_hue`) and wraps around; saturation and value are clamped to
//! `[0, 1]`.

use daml_core::Frames;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Half-widths of the uniform HSV noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ColourAugmentation {
    /// Hue noise half-width in turns (default 0.3).
    pub hue: f32,
    /// Saturation noise half-width (default 0.3).
    pub saturation: f32,
    /// Value noise half-width (default 0.3).
    pub value: f32,
}

impl Default for ColourAugmentation {
    fn default() -> Self {
        ColourAugmentation {
            hue: 0.3,
            saturation: 0.3,
            value: 0.3,
        }
    }
}

impl ColourAugmentation {
    /// Draws one `(dh, ds, dv)` from `rng`.
    pub fn draw(&self, rng: &mut impl Rng) -> [f32; 3] {
        let mut u = |a: f32| {
            if a > 0.0 {
                rng.random_range(-a..=a)
            } else {
                0.0
            }
        };
        [u(self.hue), u(self.saturation), u(self.value)]
    }

    /// Draws noise and applies it to every frame of `frames` (3-channel frames only; other
    /// frames are left alone).
    pub fn apply(&self, frames: &mut Frames, rng: &mut impl Rng) {
        let delta = self.draw(rng);
        shift_hsv(frames, delta);
    }
}

/// Adds `(dh, ds, dv)` in HSV space to every pixel of 3-channel frames.
pub fn shift_hsv(frames: &mut Frames, [dh, ds, dv]: [f32; 3]) {
    if frames.channels != 3 {
        return;
    }
    let plane = frames.height * frames.width;
    for f in frames.data.chunks_exact_mut(3 * plane) {
        let (r, rest) = f.split_at_mut(plane);
        let (g, b) = rest.split_at_mut(plane);
        for p in 0..plane {
            let [h, s, v] = rgb_to_hsv([r[p], g[p], b[p]]);
            let h = wrap_turn(h + dh);
            let [nr, ng, nb] = hsv_to_rgb([h, (s + ds).clamp(0.0, 1.0), (v + dv).clamp(0.0, 1.0)]);
            (r[p], g[p], b[p]) = (nr, ng, nb);
        }
    }
}

/// Wraps a hue into `[0, 1)`.
#[inline]
fn wrap_turn(h: f32) -> f32 {
    let w = h - h.floor();
    if w >= 1.0 {
        0.0
    } else {
        w
    }
}

/// RGB in `[0, 1]` to HSV (hue in turns).
#[inline]
pub fn rgb_to_hsv([r, g, b]: [f32; 3]) -> [f32; 3] {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else {
        let inv = 1.0 / d;
        let sector = if max == r {
            let x = (g - b) * inv;
            if x < 0.0 {
                x + 6.0
            } else {
                x
            }
        } else if max == g {
            (b - r) * inv + 2.0
        } else {
            (r - g) * inv + 4.0
        };
        sector * (1.0 / 6.0)
    };
    let s = if max > 0.0 { d / max } else { 0.0 };
    [h, s, max]
}

/// HSV (hue in turns) to RGB.
#[inline]
pub fn hsv_to_rgb([h, s, v]: [f32; 3]) -> [f32; 3] {
    let c = v * s;
    let h6 = wrap_turn(h) * 6.0;
    let sector = (h6 as u32).min(5);
    let f = h6 - sector as f32;
    let x = c * if sector % 2 == 1 { 1.0 - f } else { f };
    let m = v - c;
    let (r, g, b) = match sector {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [
        (r + m).clamp(0.0, 1.0),
        (g + m).clamp(0.0, 1.0),
        (b + m).clamp(0.0, 1.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn hsv_round_trip() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let c = [
                rng.random::<f32>(),
                rng.random::<f32>(),
                rng.random::<f32>(),
            ];
            let back = hsv_to_rgb(rgb_to_hsv(c));
            for k in 0..3 {
                assert!((back[k] - c[k]).abs() < 1e-5, "{c:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn hue_third_turn_maps_red_to_green_and_value_brightens() {
        let mut f = Frames {
            t: 1,
            channels: 3,
            height: 1,
            width: 2,
            data: vec![1.0, 0.5, 0.0, 0.5, 0.0, 0.5],
        };
        shift_hsv(&mut f, [1.0 / 3.0, 0.0, 0.0]);
        // Pixel 0 was pure red: now green. Pixel 1 was grey 0.5: unchanged by hue.
        let px = |f: &Frames, p: usize| [f.data[p], f.data[2 + p], f.data[4 + p]];
        assert!(
            px(&f, 0)
                .iter()
                .zip([0.0, 1.0, 0.0])
                .all(|(a, b)| (a - b).abs() < 1e-5),
            "{:?}",
            px(&f, 0)
        );
        assert!(px(&f, 1).iter().all(|v| (v - 0.5).abs() < 1e-5));
        shift_hsv(&mut f, [0.0, 0.0, 0.3]);
        assert!(
            px(&f, 1).iter().all(|v| (v - 0.8).abs() < 1e-5),
            "{:?}",
            px(&f, 1)
        );
    }

    #[test]
    fn draws_stay_in_range_and_depend_on_the_rng() {
        let aug = ColourAugmentation::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let draws: Vec<[f32; 3]> = (0..200).map(|_| aug.draw(&mut rng)).collect();
        assert!(draws.iter().flatten().all(|v| v.abs() <= 0.3));
        assert!(
            draws.iter().flatten().any(|v| *v > 0.2) && draws.iter().flatten().any(|v| *v < -0.2)
        );
    }
}
