//! Learning-curve line charts as PNG files.
//!
//! The chart is drawn by plotters into an in-memory RGB buffer
//! (`BitMapBackend::with_buffer`) and encoded with the `png` crate here, rather than by
//! plotters' file backend: plotters then needs no image-encoder feature, encoding errors
//! come back as values, and the bytes are written atomically by
//! [`crate::atomic::write_atomic`] (temporary file beside the target, then rename).

use std::ops::Range;
use std::path::Path;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::font::{self, FAMILY};
use crate::ReportError;

/// One named curve of a line chart, e.g. the meta-training loss against iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Legend entry (an empty name gets no legend entry).
    pub name: String,
    /// `(x, y)` points, drawn in the given order. Points with a non-finite coordinate (and,
    /// on a logarithmic y axis, with `y <= 0`) are skipped.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series named `name` with the given points.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
        }
    }
}

/// Title, axis labels, scale and size of a line chart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ChartConfig {
    /// Caption above the plot (none when empty).
    pub title: String,
    /// Description of the x axis (none when empty).
    pub x_label: String,
    /// Description of the y axis (none when empty).
    pub y_label: String,
    /// Logarithmic y axis (base 10); non-positive values are then skipped.
    pub log_y: bool,
    /// Image width in pixels, [`ChartConfig::MIN_SIDE`] to [`ChartConfig::MAX_SIDE`].
    pub width: u32,
    /// Image height in pixels, [`ChartConfig::MIN_SIDE`] to [`ChartConfig::MAX_SIDE`].
    pub height: u32,
}

impl ChartConfig {
    /// Smallest accepted width or height: below this the axes and legend do not fit.
    pub const MIN_SIDE: u32 = 100;
    /// Largest accepted width or height.
    pub const MAX_SIDE: u32 = 16_384;
}

impl Default for ChartConfig {
    /// No title, x axis "iteration", y axis "loss", linear scale, 800 x 500 pixels.
    fn default() -> Self {
        ChartConfig {
            title: String::new(),
            x_label: "iteration".into(),
            y_label: "loss".into(),
            log_y: false,
            width: 800,
            height: 500,
        }
    }
}

/// Line colours: the Tableau 10 palette, then plotters' 99-colour palette.
fn colour(i: usize) -> RGBColor {
    const TABLEAU: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    match TABLEAU.get(i) {
        Some(&(r, g, b)) => RGBColor(r, g, b),
        None => {
            let c = Palette99::pick(i - TABLEAU.len()).to_rgba();
            RGBColor(c.0, c.1, c.2)
        }
    }
}

/// Writes `series` as a line chart PNG (RGB, `chart.width` x `chart.height`) to `path`.
///
/// Each series is one line in its own colour (Tableau 10, in order) with a legend entry;
/// a series with a single drawable point is shown as a dot. Points with a non-finite
/// coordinate, and for [`ChartConfig::log_y`] points with `y <= 0`, are skipped. The axes
/// span the drawable points (a little padding on y; a degenerate range is widened).
///
/// The file is written atomically (a hidden temporary file `.<name>.<random>.tmp` in the
/// same directory, renamed into place); on error no new file is left behind.
///
/// # Errors
/// [`ReportError::Invalid`] when no series has a drawable point or the size is out of
/// range, [`ReportError::Plot`] / [`ReportError::Encode`] when drawing or encoding fails,
/// [`ReportError::Io`] when the file cannot be written.
pub fn write_line_chart(
    path: &Path,
    chart: &ChartConfig,
    series: &[Series],
) -> Result<(), ReportError> {
    let png = render_line_chart(path, chart, series)?;
    write_atomic(path, &png)
}

/// The PNG bytes of [`write_line_chart`]; `path` is only used in error messages.
fn render_line_chart(
    path: &Path,
    cfg: &ChartConfig,
    series: &[Series],
) -> Result<Vec<u8>, ReportError> {
    let sides = ChartConfig::MIN_SIDE..=ChartConfig::MAX_SIDE;
    if !sides.contains(&cfg.width) || !sides.contains(&cfg.height) {
        return Err(ReportError::Invalid(format!(
            "{}: chart size {}x{} is outside {}..={} pixels per side",
            path.display(),
            cfg.width,
            cfg.height,
            ChartConfig::MIN_SIDE,
            ChartConfig::MAX_SIDE
        )));
    }
    let kept: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|s| {
            let pts = s
                .points
                .iter()
                .copied()
                .filter(|&(x, y)| x.is_finite() && y.is_finite() && (!cfg.log_y || y > 0.0))
                .collect();
            (s.name.as_str(), pts)
        })
        .collect();
    let all = || kept.iter().flat_map(|(_, p)| p.iter().copied());
    if all().next().is_none() {
        let what = if cfg.log_y {
            "a finite point with y > 0 (log scale)"
        } else {
            "a finite point"
        };
        return Err(ReportError::Invalid(format!(
            "{}: no series has {what} ({} series given)",
            path.display(),
            series.len()
        )));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in all() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let x_range = widen(x0, x1, 0.0);

    let plot_err = |reason: String| ReportError::Plot {
        path: path.into(),
        reason,
    };
    font::ensure_registered().map_err(plot_err)?;
    let (w, h) = (cfg.width, cfg.height);
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        if cfg.log_y {
            // Whole decades, at least one: plotters labels a log axis at powers of ten, so
            // a range inside one decade would have no tick labels at all.
            let lo = 10f64.powf(y0.log10().floor()).max(f64::MIN_POSITIVE);
            let mut hi = 10f64.powf(y1.log10().ceil()).min(f64::MAX);
            if hi <= lo {
                hi = (lo * 10.0).min(f64::MAX);
            }
            let range = lo..hi;
            draw(&root, cfg, &kept, x_range, range.log_scale())
        } else {
            draw(&root, cfg, &kept, x_range, widen(y0, y1, 0.05))
        }
        .map_err(plot_err)?;
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    encode_png(path, w, h, &rgb)
}

/// `lo..hi` padded by `pad` of its span on both sides; an empty span is widened to
/// `±5%` of the value (or `±1` around zero).
fn widen(lo: f64, hi: f64, pad: f64) -> Range<f64> {
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        (lo - pad * span)..(hi + pad * span)
    } else {
        let d = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        (lo - d)..(hi + d)
    }
}

/// Draws axes, lines and legend onto `root`.
fn draw<DB, Y>(
    root: &DrawingArea<DB, Shift>,
    cfg: &ChartConfig,
    kept: &[(&str, Vec<(f64, f64)>)],
    x: Range<f64>,
    y: Y,
) -> Result<(), String>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let mut builder = ChartBuilder::on(root);
    builder
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72);
    if !cfg.title.is_empty() {
        builder.caption(&cfg.title, (FAMILY, 20));
    }
    let mut chart = builder.build_cartesian_2d(x, y).map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(cfg.x_label.as_str())
        .y_desc(cfg.y_label.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .draw()
        .map_err(err)?;
    let mut labelled = false;
    for (i, (name, pts)) in kept.iter().enumerate() {
        if pts.is_empty() {
            continue;
        }
        let c = colour(i);
        let style = c.stroke_width(2);
        if pts.len() == 1 {
            chart
                .draw_series(std::iter::once(Circle::new(pts[0], 3, c.filled())))
                .map_err(err)?;
        }
        let drawn = chart
            .draw_series(LineSeries::new(pts.iter().copied(), style))
            .map_err(err)?;
        if !name.is_empty() {
            labelled = true;
            drawn
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 13))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Encodes a `w` x `h` RGB8 buffer as PNG bytes.
fn encode_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>, ReportError> {
    let enc_err = |e: png::EncodingError| ReportError::Encode {
        path: path.into(),
        reason: e.to_string(),
    };
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(enc_err)?;
    writer.write_image_data(rgb).map_err(enc_err)?;
    writer.finish().map_err(enc_err)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    /// Decodes a PNG file: (width, height, RGB bytes).
    fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let decoder = png::Decoder::new(fs::File::open(path).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    fn count_colour(rgb: &[u8], c: RGBColor) -> usize {
        rgb.chunks_exact(3)
            .filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2)
            .count()
    }

    fn dir_entries(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect()
    }

    fn curve(name: &str, f: impl Fn(f64) -> f64) -> Series {
        Series::new(name, (0..50).map(|i| (i as f64, f(i as f64))).collect())
    }

    #[test]
    fn png_has_configured_size_and_one_colour_per_series() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.png");
        let cfg = ChartConfig {
            title: "meta-training".into(),
            width: 640,
            height: 360,
            ..ChartConfig::default()
        };
        let series = [
            curve("train", |x| 2.0 / (1.0 + x)),
            curve("val", |x| 2.5 / (1.0 + x) + 0.1),
        ];
        write_line_chart(&path, &cfg, &series).unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (640, 360));
        assert!(count_colour(&rgb, colour(0)) > 50, "first series not drawn");
        assert!(
            count_colour(&rgb, colour(1)) > 50,
            "second series not drawn"
        );
        assert_ne!(colour(0), colour(1));
        assert_eq!(dir_entries(dir.path()), vec!["curve.png".to_string()]);
    }

    #[test]
    fn default_config_is_800_by_500_linear() {
        let cfg = ChartConfig::default();
        assert_eq!((cfg.width, cfg.height, cfg.log_y), (800, 500, false));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.png");
        write_line_chart(&path, &cfg, &[curve("a", |x| x)]).unwrap();
        assert_eq!(decode(&path).0, 800);
        assert_eq!(decode(&path).1, 500);
    }

    #[test]
    fn nan_and_infinite_points_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nan.png");
        let mut s = curve("loss", |x| 1.0 / (1.0 + x));
        s.points[3].1 = f64::NAN;
        s.points[7].1 = f64::INFINITY;
        s.points[9].0 = f64::NEG_INFINITY;
        let all_nan = Series::new("diverged", vec![(0.0, f64::NAN), (1.0, f64::NAN)]);
        write_line_chart(&path, &ChartConfig::default(), &[s, all_nan]).unwrap();
        let (_, _, rgb) = decode(&path);
        assert!(count_colour(&rgb, colour(0)) > 50);
    }

    #[test]
    fn all_nan_is_an_error_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.png");
        let series = [
            Series::new("a", vec![(0.0, f64::NAN), (f64::NAN, 1.0)]),
            Series::new("b", vec![]),
        ];
        let err = write_line_chart(&path, &ChartConfig::default(), &series).unwrap_err();
        assert!(matches!(err, ReportError::Invalid(_)), "{err}");
        assert!(err.to_string().contains("bad.png"), "{err}");
        assert!(
            dir_entries(dir.path()).is_empty(),
            "{:?}",
            dir_entries(dir.path())
        );
        let err = write_line_chart(&path, &ChartConfig::default(), &[]).unwrap_err();
        assert!(matches!(err, ReportError::Invalid(_)), "{err}");
    }

    #[test]
    fn failed_write_keeps_the_previous_chart() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keep.png");
        write_line_chart(&path, &ChartConfig::default(), &[curve("a", |x| x)]).unwrap();
        let before = fs::read(&path).unwrap();
        let nan = Series::new("a", vec![(0.0, f64::NAN)]);
        write_line_chart(&path, &ChartConfig::default(), &[nan]).unwrap_err();
        assert_eq!(fs::read(&path).unwrap(), before);
        assert_eq!(dir_entries(dir.path()), vec!["keep.png".to_string()]);
    }

    #[test]
    fn log_scale_skips_non_positive_points() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.png");
        let cfg = ChartConfig {
            log_y: true,
            ..ChartConfig::default()
        };
        let mut s = curve("loss", |x| 10f64.powf(1.0 - x / 10.0));
        s.points[0].1 = 0.0;
        s.points[1].1 = -3.0;
        write_line_chart(&path, &cfg, &[s]).unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (800, 500));
        assert!(count_colour(&rgb, colour(0)) > 50);

        let bad = Series::new("neg", vec![(0.0, 0.0), (1.0, -1.0)]);
        let err = write_line_chart(&dir.path().join("neg.png"), &cfg, &[bad]).unwrap_err();
        assert!(err.to_string().contains("log scale"), "{err}");
        assert_eq!(dir_entries(dir.path()), vec!["log.png".to_string()]);
    }

    #[test]
    fn degenerate_ranges_render() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            vec![(3.0, 0.5)],
            vec![(0.0, 0.0), (1.0, 0.0)],
            vec![(2.0, 1.0), (2.0, 4.0)],
        ];
        for (i, pts) in cases.into_iter().enumerate() {
            for log_y in [false, true] {
                let path = dir.path().join(format!("c{i}{log_y}.png"));
                let cfg = ChartConfig {
                    log_y,
                    width: 200,
                    height: 150,
                    ..ChartConfig::default()
                };
                let r = write_line_chart(&path, &cfg, &[Series::new("", pts.clone())]);
                // (0,0),(1,0) has no positive point on a log axis.
                if log_y && i == 1 {
                    assert!(r.is_err());
                } else {
                    r.unwrap();
                    assert_eq!(decode(&path).0, 200);
                }
            }
        }
    }

    #[test]
    fn many_series_get_distinct_colours() {
        let colours: Vec<_> = (0..30).map(colour).collect();
        for (i, a) in colours.iter().enumerate() {
            for b in &colours[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn size_out_of_range_is_invalid() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = ChartConfig {
            width: 10,
            ..ChartConfig::default()
        };
        let err =
            write_line_chart(&dir.path().join("s.png"), &cfg, &[curve("a", |x| x)]).unwrap_err();
        assert!(matches!(err, ReportError::Invalid(_)), "{err}");
    }

    #[test]
    fn config_deserialises_with_defaults() {
        let cfg: ChartConfig = serde_json_like();
        assert_eq!(cfg.width, 800);
        assert!(cfg.log_y);
    }

    /// Round-trips a partially specified config through serde's value-free path (no JSON
    /// dependency): `log_y` set, everything else from `Default`.
    fn serde_json_like() -> ChartConfig {
        use serde::de::value::{Error, MapDeserializer};
        let map = MapDeserializer::<_, Error>::new(std::iter::once(("log_y", true)));
        ChartConfig::deserialize(map).unwrap()
    }
}
