//! Reports for DAML meta-training runs: learning-curve charts and rollout animations.
//!
//! Two writers, both pure Rust (no system fontconfig, freetype or image libraries):
//!
//! * [`write_line_chart`] draws one or more [`Series`] (e.g. meta-train and meta-validation
//!   loss against iteration) as a line chart with a legend, optionally with a logarithmic
//!   y axis, and writes it as an RGB PNG. Text uses DejaVu Sans, which is bundled in the
//!   crate (`assets/DejaVuSans.ttf`, licence in `assets/LICENSE-DejaVu.txt`) and registered
//!   with plotters once per process.
//! * [`write_side_by_side_gif`] puts several rollouts ([`GifPanel`]s of
//!   [`daml_core::Frames`], e.g. demonstration vs. policy) next to each other in one looping
//!   GIF, with their labels in a header strip.
//!
//! Both write atomically: the file is produced under a temporary name in the destination
//! directory and renamed into place, so a reader never sees a half-written report and a
//! failed write leaves nothing behind (a previous report of the same name is kept).

mod anim;
mod atomic;
mod chart;
mod font;

use std::path::PathBuf;

pub use anim::{write_side_by_side_gif, GifPanel, GIF_HEADER_HEIGHT, GIF_SEPARATOR_WIDTH};
pub use chart::{write_line_chart, ChartConfig, Series};

/// What can go wrong while writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The report file (or its temporary file) could not be created, written or renamed.
    #[error("{path}: {source}")]
    Io {
        /// The file being written (the final path, or the temporary file next to it).
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// Plotters failed to draw the chart.
    #[error("{path}: cannot draw the chart: {reason}")]
    Plot {
        /// The chart file being written.
        path: PathBuf,
        /// Plotters' message.
        reason: String,
    },
    /// The PNG or GIF encoder failed for a reason other than I/O.
    #[error("{path}: cannot encode the image: {reason}")]
    Encode {
        /// The image file being written.
        path: PathBuf,
        /// The encoder's message.
        reason: String,
    },
    /// The input cannot be turned into a report (no finite points, mismatched panel heights,
    /// non-RGB frames, zero sizes, ...). The message names the output file.
    #[error("{0}")]
    Invalid(String),
}

impl ReportError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ReportError::Io {
            path: path.into(),
            source,
        }
    }
}
