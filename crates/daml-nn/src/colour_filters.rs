//! A procedural first conv layer: colour-opponent and luminance-edge filters.
//!
//! The paper initialises the first conv layer from VGG-19, trained on ImageNet, whose first
//! filters are mostly colour-opponent blobs and oriented edges. Those weights cannot be
//! downloaded here, so this bank is the stand-in: `3/4` of the filters respond to one hue
//! each (evenly spaced around the colour circle, zero on greys), the rest to luminance
//! edges of evenly spaced orientations. The filters are only the starting point: they are
//! meta-trained and adapted like the rest of the network.

use std::f32::consts::{FRAC_1_SQRT_2, PI};

/// The bank as `[filters, 3, kernel, kernel]` values (row-major), for RGB inputs.
pub fn colour_opponent_bank(filters: usize, kernel: usize) -> Vec<f32> {
    let taps = kernel * kernel;
    let edges = filters / 4;
    let colours = filters - edges;
    let mut w = vec![0.0f32; filters * 3 * taps];
    // Opponent axes: red-green and yellow-blue (both zero on greys).
    let o1 = [FRAC_1_SQRT_2, -FRAC_1_SQRT_2, 0.0];
    let s6 = 6f32.sqrt();
    let o2 = [1.0 / s6, 1.0 / s6, -2.0 / s6];
    let gain = 2.0 / kernel as f32;
    for i in 0..colours {
        let theta = 2.0 * PI * i as f32 / colours as f32;
        for c in 0..3 {
            let v = gain * (theta.cos() * o1[c] + theta.sin() * o2[c]);
            let base = (i * 3 + c) * taps;
            w[base..base + taps].fill(v);
        }
    }
    let centre = (kernel / 2) as f32;
    for j in 0..edges {
        let phi = 2.0 * PI * j as f32 / edges.max(1) as f32;
        let f = colours + j;
        for dy in 0..kernel {
            for dx in 0..kernel {
                let d = (dx as f32 - centre) * phi.cos() + (dy as f32 - centre) * phi.sin();
                for c in 0..3 {
                    w[(f * 3 + c) * taps + dy * kernel + dx] = gain * d / 3.0;
                }
            }
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn response(w: &[f32], f: usize, k: usize, rgb: [f32; 3]) -> f32 {
        let taps = k * k;
        (0..3)
            .map(|c| {
                w[(f * 3 + c) * taps..(f * 3 + c + 1) * taps]
                    .iter()
                    .sum::<f32>()
                    * rgb[c]
            })
            .sum()
    }

    #[test]
    fn colour_filters_ignore_grey_and_prefer_their_hue() {
        let (n, k) = (16, 3);
        let w = colour_opponent_bank(n, k);
        assert_eq!(w.len(), n * 3 * k * k);
        for f in 0..12 {
            assert!(response(&w, f, k, [0.5, 0.5, 0.5]).abs() < 1e-5);
        }
        // Filter 0 points along red-minus-green: red excites it, green inhibits it.
        assert!(response(&w, 0, k, [0.9, 0.1, 0.1]) > 0.5);
        assert!(response(&w, 0, k, [0.1, 0.9, 0.1]) < -0.5);
        // Edge filters ignore a uniform patch.
        for f in 12..16 {
            assert!(response(&w, f, k, [0.3, 0.6, 0.9]).abs() < 1e-5);
        }
    }
}
