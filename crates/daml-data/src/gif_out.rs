//! Writing a demo as an animated GIF, to look at.

use std::path::Path;

use crate::file::StoredDemo;
use crate::hash::write_atomic;
use crate::{DataError, Result};

/// Encodes the RGB frames of a demo as a looping GIF at the recording rate (10 Hz), each
/// pixel repeated `scale` times in both directions (small simulated images are hard to see).
pub fn demo_gif(demo: &StoredDemo, scale: usize, path: &Path) -> Result<Vec<u8>> {
    let h = &demo.header;
    let scale = scale.max(1);
    let (w, hh) = (h.width * scale, h.height * scale);
    let gif_err = |e: gif::EncodingError| DataError::Gif {
        path: path.into(),
        reason: e.to_string(),
    };
    let (w16, h16) = match (u16::try_from(w), u16::try_from(hh)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => {
            return Err(DataError::Gif {
                path: path.into(),
                reason: format!("{w}x{hh} pixels is too large for a GIF"),
            })
        }
    };
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w16, h16, &[]).map_err(gif_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        for i in 0..h.frames {
            let src = demo.rgb_interleaved(i);
            let mut px = Vec::with_capacity(3 * w * hh);
            for y in 0..hh {
                for x in 0..w {
                    let p = 3 * ((y / scale) * h.width + x / scale);
                    px.extend_from_slice(&src[p..p + 3]);
                }
            }
            let mut frame = gif::Frame::from_rgb_speed(w16, h16, &px, 10);
            frame.delay = (100 / crate::file::RATE_HZ) as u16;
            enc.write_frame(&frame).map_err(gif_err)?;
        }
    }
    Ok(out)
}

/// Writes [`demo_gif`] to `path` atomically.
pub fn write_demo_gif(demo: &StoredDemo, scale: usize, path: &Path) -> Result<()> {
    let bytes = demo_gif(demo, scale, path)?;
    write_atomic(path, &bytes)
}
