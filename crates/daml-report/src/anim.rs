//! Side-by-side rollout animations as looping GIFs.
//!
//! Colour quantisation is done once per output frame on the *unscaled* composite (the
//! panels at 1 pixel per source pixel, plus the two fixed header/separator colours), with
//! the gif crate's NeuQuant (`Frame::from_rgb_speed`, exact when a frame has at most 256
//! colours). The palette indices are then upscaled by plain repetition, so the cost does
//! not grow with `scale` beyond copying bytes.

use std::path::Path;

use daml_core::Frames;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::atomic::write_atomic;
use crate::font::{self, FAMILY};
use crate::ReportError;

/// Width in output pixels of the dark separator between two panels.
pub const GIF_SEPARATOR_WIDTH: usize = 2;

/// Height in output pixels of the label strip above the panels; present only when at
/// least one panel has a non-blank label.
pub const GIF_HEADER_HEIGHT: usize = 16;

/// Separator and header background colour.
const DARK: [u8; 3] = [32, 32, 32];
/// Label text colour.
const LIGHT: [u8; 3] = [235, 235, 235];
/// NeuQuant speed (1 best .. 30 fastest); 10 is the gif crate's recommended compromise.
const QUANT_SPEED: i32 = 10;
/// Label font size in pixels.
const LABEL_PX: f64 = 12.0;

/// One column of a side-by-side GIF: a labelled rollout.
#[derive(Debug, Clone)]
pub struct GifPanel<'a> {
    /// Caption drawn (left-aligned, clipped to the panel) in the header strip above the
    /// panel, e.g. `"demo"` or `"policy"`. Blank labels draw nothing.
    pub label: String,
    /// The frames: RGB (`channels == 3`), `[T, C, H, W]`, values in `[0, 1]`.
    pub frames: &'a Frames,
}

impl<'a> GifPanel<'a> {
    /// A panel showing `frames` under `label`.
    pub fn new(label: impl Into<String>, frames: &'a Frames) -> Self {
        GifPanel {
            label: label.into(),
            frames,
        }
    }
}

/// Writes the panels side by side as a forever-looping GIF to `path`.
///
/// Output frame `k` shows frame `k` of every panel; a panel with fewer frames holds its
/// last one, so the GIF has as many frames as the longest panel. Every source pixel
/// becomes a `scale` x `scale` block; panels are separated by [`GIF_SEPARATOR_WIDTH`]
/// dark pixels, so the width is `sum(width_i * scale) + 2 * (panels - 1)`. The height is
/// `height * scale`, plus [`GIF_HEADER_HEIGHT`] when any label is non-blank. Each frame
/// is shown for `delay_cs` hundredths of a second. Values outside `[0, 1]` are clamped
/// (NaN shows as black).
///
/// The file is written atomically (temporary file beside it, then rename).
///
/// # Errors
/// [`ReportError::Invalid`] when there are no panels, `scale == 0`, a panel is not RGB, is
/// empty, has data of the wrong length, the panels' heights differ, or the result exceeds
/// the GIF limit of 65535 pixels per side; [`ReportError::Encode`] / [`ReportError::Plot`]
/// when encoding or label drawing fails; [`ReportError::Io`] when the file cannot be
/// written.
pub fn write_side_by_side_gif(
    path: &Path,
    panels: &[GifPanel<'_>],
    scale: usize,
    delay_cs: u16,
) -> Result<(), ReportError> {
    let bytes = render_gif(path, panels, scale, delay_cs)?;
    write_atomic(path, &bytes)
}

/// The GIF bytes of [`write_side_by_side_gif`]; `path` is only used in error messages.
fn render_gif(
    path: &Path,
    panels: &[GifPanel<'_>],
    scale: usize,
    delay_cs: u16,
) -> Result<Vec<u8>, ReportError> {
    let invalid = |msg: String| ReportError::Invalid(format!("{}: {msg}", path.display()));
    let first = panels
        .first()
        .ok_or_else(|| invalid("no panels to show".into()))?;
    if scale == 0 {
        return Err(invalid("scale must be at least 1".into()));
    }
    let h = first.frames.height;
    for (i, p) in panels.iter().enumerate() {
        let f = p.frames;
        let who = format!("panel {i} ({:?})", p.label);
        if f.channels != 3 {
            return Err(invalid(format!(
                "{who} has {} channels; only RGB (3 channels) can be shown",
                f.channels
            )));
        }
        if f.height != h {
            let heights: Vec<usize> = panels.iter().map(|p| p.frames.height).collect();
            return Err(invalid(format!(
                "all panels must have the same height, got heights {heights:?}"
            )));
        }
        if f.t == 0 || f.width == 0 || f.height == 0 {
            return Err(invalid(format!(
                "{who} is empty ({} frames of {}x{})",
                f.t, f.width, f.height
            )));
        }
        let want = f.t * f.frame_len();
        if f.data.len() != want {
            return Err(invalid(format!(
                "{who} has {} values, expected {want} for [{}, 3, {}, {}]",
                f.data.len(),
                f.t,
                f.height,
                f.width
            )));
        }
    }
    let n = panels.len();
    let sep = GIF_SEPARATOR_WIDTH;
    let labelled = panels.iter().any(|p| !p.label.trim().is_empty());
    let header_h = if labelled { GIF_HEADER_HEIGHT } else { 0 };
    let out_w = panels
        .iter()
        .try_fold(sep * (n - 1), |acc, p| {
            p.frames.width.checked_mul(scale)?.checked_add(acc)
        })
        .unwrap_or(usize::MAX);
    let out_h = h.saturating_mul(scale).saturating_add(header_h);
    // The unscaled composite: panels, 1-pixel separators, then reserved-colour rows.
    let small_w = panels.iter().map(|p| p.frames.width).sum::<usize>() + (n - 1);
    let reserved_rows = 2usize.div_ceil(small_w);
    let small_h = h + reserved_rows;
    let dims = (
        u16::try_from(out_w),
        u16::try_from(out_h),
        u16::try_from(small_h),
    );
    let (Ok(out_w16), Ok(out_h16), Ok(small_h16)) = dims else {
        return Err(invalid(format!(
            "{out_w}x{out_h} pixels exceeds the GIF limit of 65535 per side"
        )));
    };
    let small_w16 = small_w as u16; // small_w <= out_w

    // Output column -> composite column; composite x offset of each panel.
    let mut col_map = Vec::with_capacity(out_w);
    let mut offsets = Vec::with_capacity(n);
    let mut sx = 0;
    for (i, p) in panels.iter().enumerate() {
        if i > 0 {
            col_map.extend(std::iter::repeat_n(sx, sep));
            sx += 1;
        }
        offsets.push(sx);
        for x in 0..p.frames.width {
            col_map.extend(std::iter::repeat_n(sx + x, scale));
        }
        sx += p.frames.width;
    }
    debug_assert_eq!(col_map.len(), out_w);

    let header = if labelled {
        header_mask(path, panels, scale, out_w)?
    } else {
        Vec::new()
    };

    let mut small = vec![0u8; small_w * small_h * 3];
    for &off in offsets.iter().skip(1) {
        for y in 0..h {
            let p = (y * small_w + off - 1) * 3;
            small[p..p + 3].copy_from_slice(&DARK);
        }
    }
    let reserved_start = h * small_w;
    for (j, px) in small[reserved_start * 3..].chunks_exact_mut(3).enumerate() {
        px.copy_from_slice(if j % 2 == 0 { &DARK } else { &LIGHT });
    }

    let enc_err = |e: gif::EncodingError| match e {
        gif::EncodingError::Io(source) => ReportError::io(path, source),
        other => ReportError::Encode {
            path: path.into(),
            reason: other.to_string(),
        },
    };
    let t_max = panels.iter().map(|p| p.frames.t).max().unwrap_or(0);
    let mut out = Vec::new();
    let mut enc = gif::Encoder::new(&mut out, out_w16, out_h16, &[]).map_err(enc_err)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(enc_err)?;
    let mut pixels = Vec::with_capacity(out_w * out_h);
    for k in 0..t_max {
        for (p, &off) in panels.iter().zip(&offsets) {
            let f = p.frames;
            let src = f.frame(k.min(f.t - 1));
            let plane = f.height * f.width;
            for y in 0..h {
                for x in 0..f.width {
                    let d = (y * small_w + off + x) * 3;
                    for c in 0..3 {
                        small[d + c] = to_u8(src[c * plane + y * f.width + x]);
                    }
                }
            }
        }
        let mut q = gif::Frame::from_rgb_speed(small_w16, small_h16, &small, QUANT_SPEED);
        let palette = q.palette.take().ok_or_else(|| ReportError::Encode {
            path: path.into(),
            reason: "colour quantisation produced no palette".into(),
        })?;
        let idx = &q.buffer;
        let (dark, light) = (idx[reserved_start], idx[reserved_start + 1]);

        pixels.clear();
        pixels.extend(header.iter().map(|&on| if on { light } else { dark }));
        for y in 0..h {
            let row = &idx[y * small_w..(y + 1) * small_w];
            let start = pixels.len();
            pixels.extend(col_map.iter().map(|&c| row[c]));
            for _ in 1..scale {
                pixels.extend_from_within(start..start + out_w);
            }
        }
        let mut frame =
            gif::Frame::from_palette_pixels(out_w16, out_h16, pixels.as_slice(), palette, None);
        frame.delay = delay_cs;
        enc.write_frame(&frame).map_err(enc_err)?;
    }
    enc.into_inner().map_err(enc_err)?;
    Ok(out)
}

/// A `[0, 1]` value as a byte (clamped; NaN gives 0).
fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// The label strip, `out_w` x [`GIF_HEADER_HEIGHT`], row-major: `true` where label text
/// is. Each label is drawn with plotters into its panel's width (so it is clipped there)
/// and thresholded to two colours, which keeps it exact under any frame's palette.
fn header_mask(
    path: &Path,
    panels: &[GifPanel<'_>],
    scale: usize,
    out_w: usize,
) -> Result<Vec<bool>, ReportError> {
    let plot_err = |reason: String| ReportError::Plot {
        path: path.into(),
        reason,
    };
    font::ensure_registered().map_err(plot_err)?;
    let hh = GIF_HEADER_HEIGHT;
    let mut mask = vec![false; out_w * hh];
    let mut x0 = 0;
    for p in panels {
        let pw = p.frames.width * scale;
        if !p.label.trim().is_empty() {
            let mut rgb = vec![0u8; pw * hh * 3];
            {
                // out_w fits in u16, so these casts cannot truncate.
                let root = BitMapBackend::with_buffer(&mut rgb, (pw as u32, hh as u32))
                    .into_drawing_area();
                let style = (FAMILY, LABEL_PX)
                    .into_font()
                    .color(&WHITE)
                    .pos(Pos::new(HPos::Left, VPos::Center));
                let at = (3, (hh / 2) as i32);
                root.draw(&Text::new(p.label.as_str(), at, style))
                    .map_err(|e| plot_err(e.to_string()))?;
                root.present().map_err(|e| plot_err(e.to_string()))?;
            }
            for y in 0..hh {
                for x in 0..pw {
                    mask[y * out_w + x0 + x] = rgb[(y * pw + x) * 3] >= 128;
                }
            }
        }
        x0 += pw + GIF_SEPARATOR_WIDTH;
    }
    Ok(mask)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    /// `t` frames of `h` x `w` where frame `k` is the solid colour `colour(k)`.
    fn solid(t: usize, h: usize, w: usize, colour: impl Fn(usize) -> [f32; 3]) -> Frames {
        let mut data = Vec::with_capacity(t * 3 * h * w);
        for k in 0..t {
            let c = colour(k);
            for v in c {
                data.extend(std::iter::repeat_n(v, h * w));
            }
        }
        Frames::new(t, 3, h, w, data).unwrap()
    }

    /// Noise frames (many colours, so NeuQuant is used).
    fn noise(t: usize, h: usize, w: usize) -> Frames {
        let mut s: u32 = 12345;
        let data = (0..t * 3 * h * w)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (s >> 8) as f32 / (1u32 << 24) as f32
            })
            .collect();
        Frames::new(t, 3, h, w, data).unwrap()
    }

    struct Decoded {
        width: usize,
        height: usize,
        repeat: gif::Repeat,
        delays: Vec<u16>,
        /// RGBA frames (all full-size here).
        frames: Vec<Vec<u8>>,
    }

    fn decode(path: &Path) -> Decoded {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut dec = opts.read_info(fs::File::open(path).unwrap()).unwrap();
        let (width, height) = (dec.width() as usize, dec.height() as usize);
        let mut frames = Vec::new();
        let mut delays = Vec::new();
        while let Some(f) = dec.read_next_frame().unwrap() {
            assert_eq!((f.width as usize, f.height as usize), (width, height));
            delays.push(f.delay);
            frames.push(f.buffer.to_vec());
        }
        Decoded {
            width,
            height,
            repeat: dec.repeat(),
            delays,
            frames,
        }
    }

    fn px(d: &Decoded, k: usize, x: usize, y: usize) -> [u8; 3] {
        let p = (y * d.width + x) * 4;
        let f = &d.frames[k];
        [f[p], f[p + 1], f[p + 2]]
    }

    #[test]
    fn panels_side_by_side_with_separator_and_held_last_frame() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("roll.gif");
        // Panel a: 3 frames red, green, blue; panel b: 1 frame of grey, narrower.
        let a = solid(3, 4, 5, |k| {
            let mut c = [0.0; 3];
            c[k] = 1.0;
            c
        });
        let b = solid(1, 4, 3, |_| [0.5, 0.5, 0.5]);
        let panels = [GifPanel::new("", &a), GifPanel::new("", &b)];
        write_side_by_side_gif(&path, &panels, 2, 7).unwrap();
        let d = decode(&path);
        assert_eq!(d.width, 5 * 2 + 3 * 2 + GIF_SEPARATOR_WIDTH);
        assert_eq!(d.height, 4 * 2);
        assert_eq!(d.frames.len(), 3);
        assert_eq!(d.delays, vec![7, 7, 7]);
        assert_eq!(d.repeat, gif::Repeat::Infinite);
        for k in 0..3 {
            let mut want = [0u8; 3];
            want[k] = 255;
            assert_eq!(px(&d, k, 0, 0), want, "frame {k}, panel a");
            assert_eq!(px(&d, k, 9, 7), want, "frame {k}, panel a corner");
            assert_eq!(px(&d, k, 10, 3), DARK, "frame {k}, separator");
            assert_eq!(px(&d, k, 11, 3), DARK, "frame {k}, separator");
            assert_eq!(px(&d, k, 12, 0), [128, 128, 128], "frame {k}, panel b held");
            assert_eq!(
                px(&d, k, 17, 7),
                [128, 128, 128],
                "frame {k}, panel b corner"
            );
        }
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "temporary file left behind");
    }

    #[test]
    fn rollout_sized_gif_with_labels_is_fast_and_decodes() {
        // The intended use: 2-3 panels of 64x64 RGB, ~100 frames.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rollouts.gif");
        let demo = noise(100, 64, 64);
        let policy = noise(80, 64, 64);
        let third = solid(100, 64, 64, |k| [k as f32 / 100.0, 0.2, 0.8]);
        let panels = [
            GifPanel::new("demo", &demo),
            GifPanel::new("policy", &policy),
            GifPanel::new("", &third),
        ];
        let start = std::time::Instant::now();
        write_side_by_side_gif(&path, &panels, 2, 10).unwrap();
        let took = start.elapsed();
        let d = decode(&path);
        assert_eq!(d.width, 3 * 64 * 2 + 2 * GIF_SEPARATOR_WIDTH);
        assert_eq!(d.height, 64 * 2 + GIF_HEADER_HEIGHT);
        assert_eq!(d.frames.len(), 100);
        // The header has label text over the first two panels only: light pixels (the
        // palette holds colours close to DARK and LIGHT, not necessarily exact ones).
        let light_in = |x0: usize, x1: usize| {
            (0..GIF_HEADER_HEIGHT)
                .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                .filter(|&(x, y)| px(&d, 0, x, y).iter().all(|&v| v > 160))
                .count()
        };
        assert!(light_in(0, 128) > 10, "no 'demo' label");
        assert!(light_in(130, 258) > 10, "no 'policy' label");
        assert_eq!(light_in(260, 388), 0, "blank label drew something");
        assert!(took.as_secs_f64() < 5.0, "took {took:?}");
    }

    #[test]
    fn mismatched_heights_are_an_error_and_write_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.gif");
        let a = solid(2, 8, 8, |_| [1.0, 0.0, 0.0]);
        let b = solid(2, 6, 8, |_| [0.0, 1.0, 0.0]);
        let err = write_side_by_side_gif(
            &path,
            &[GifPanel::new("a", &a), GifPanel::new("b", &b)],
            1,
            10,
        )
        .unwrap_err();
        assert!(matches!(err, ReportError::Invalid(_)), "{err}");
        assert!(err.to_string().contains("height"), "{err}");
        assert!(err.to_string().contains("bad.gif"), "{err}");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn non_rgb_empty_and_zero_scale_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.gif");
        let depth = Frames::zeros(2, 1, 4, 4);
        let err = write_side_by_side_gif(&path, &[GifPanel::new("d", &depth)], 1, 10).unwrap_err();
        assert!(err.to_string().contains("RGB"), "{err}");
        let rgb = Frames::zeros(2, 3, 4, 4);
        let err = write_side_by_side_gif(&path, &[GifPanel::new("a", &rgb)], 0, 10).unwrap_err();
        assert!(err.to_string().contains("scale"), "{err}");
        let err = write_side_by_side_gif(&path, &[], 1, 10).unwrap_err();
        assert!(err.to_string().contains("no panels"), "{err}");
        let empty = Frames::zeros(0, 3, 4, 4);
        let err = write_side_by_side_gif(&path, &[GifPanel::new("e", &empty)], 1, 10).unwrap_err();
        assert!(err.to_string().contains("empty"), "{err}");
        let mut short = Frames::zeros(2, 3, 4, 4);
        short.data.pop();
        let err = write_side_by_side_gif(&path, &[GifPanel::new("s", &short)], 1, 10).unwrap_err();
        assert!(err.to_string().contains("values"), "{err}");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn too_large_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = Frames::zeros(1, 3, 2, 2);
        let err = write_side_by_side_gif(
            &dir.path().join("big.gif"),
            &[GifPanel::new("", &rgb)],
            40_000,
            10,
        )
        .unwrap_err();
        assert!(err.to_string().contains("65535"), "{err}");
    }

    #[test]
    fn tiny_single_pixel_panel_works() {
        // Composite width 1: the reserved colours need two extra rows.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("one.gif");
        let f = solid(2, 1, 1, |k| [k as f32, 1.0, 0.0]);
        write_side_by_side_gif(&path, &[GifPanel::new("x", &f)], 3, 5).unwrap();
        let d = decode(&path);
        assert_eq!(
            (d.width, d.height, d.frames.len()),
            (3, 3 + GIF_HEADER_HEIGHT, 2)
        );
        assert_eq!(px(&d, 1, 1, GIF_HEADER_HEIGHT + 1), [255, 255, 0]);
    }
}
