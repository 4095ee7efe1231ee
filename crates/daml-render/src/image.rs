//! Rendered images: planar `[C, H, W]` RGB in `[0, 1]` plus optional depth, PNG output and a
//! stable digest for golden tests.

use std::path::Path;

use crate::{RenderError, Result};

/// One rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// RGB, planar `[3, H, W]`, values in `[0, 1]`.
    pub rgb: Vec<f32>,
    /// Depth `[H, W]` in `[0, 1]` (camera z mapped from near..far; 1 where nothing was hit).
    pub depth: Option<Vec<f32>>,
}

impl Image {
    /// RGB as interleaved 8-bit values, row-major.
    pub fn rgb8(&self) -> Vec<u8> {
        let n = self.width * self.height;
        let mut out = Vec::with_capacity(3 * n);
        for i in 0..n {
            for c in 0..3 {
                out.push((self.rgb[c * n + i].clamp(0.0, 1.0) * 255.0).round() as u8);
            }
        }
        out
    }

    /// Depth as 8-bit grey values, row-major (empty when there is no depth).
    pub fn depth8(&self) -> Vec<u8> {
        self.depth.as_ref().map_or_else(Vec::new, |d| {
            d.iter()
                .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
                .collect()
        })
    }

    /// FNV-1a digest of the 8-bit RGB (and depth) values: equal images give equal digests.
    pub fn digest(&self) -> u64 {
        let mut h = fnv1a(FNV_OFFSET, &(self.width as u64).to_le_bytes());
        h = fnv1a(h, &(self.height as u64).to_le_bytes());
        h = fnv1a(h, &self.rgb8());
        fnv1a(h, &self.depth8())
    }

    /// Writes the RGB image as PNG; with depth, the depth image is placed to its right.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let err = |reason: String| RenderError::Write {
            path: path.to_path_buf(),
            reason,
        };
        let rgb = self.rgb8();
        let (w, h) = (self.width, self.height);
        let (out_w, data) = match &self.depth {
            None => (w, rgb),
            Some(_) => {
                let depth = self.depth8();
                let mut data = Vec::with_capacity(6 * w * h);
                for y in 0..h {
                    data.extend_from_slice(&rgb[3 * y * w..3 * (y + 1) * w]);
                    for x in 0..w {
                        let v = depth[y * w + x];
                        data.extend_from_slice(&[v, v, v]);
                    }
                }
                (2 * w, data)
            }
        };
        let file = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), out_w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| err(e.to_string()))?;
        writer
            .write_image_data(&data)
            .map_err(|e| err(e.to_string()))?;
        writer.finish().map_err(|e| err(e.to_string()))
    }
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a over `bytes`, continuing from `h`.
pub fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// FNV-1a of `bytes` from the standard offset basis.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    fnv1a(FNV_OFFSET, bytes)
}
