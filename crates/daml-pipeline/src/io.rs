//! Small helpers: atomic JSON writes and reads that name the file on error, progress bars.

use std::path::Path;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{de::DeserializeOwned, Serialize};

use crate::{PipelineError, Result};

/// Writes `value` as pretty JSON to `path` atomically (temporary file + rename).
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|e| PipelineError::BadFile {
        path: path.to_path_buf(),
        reason: format!("cannot serialise: {e}"),
    })?;
    daml_data::hash::write_atomic(path, &bytes)?;
    Ok(())
}

/// Reads JSON from `path`; errors name the file.
pub(crate) fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|source| PipelineError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|e| PipelineError::BadFile {
        path: path.to_path_buf(),
        reason: format!("not a valid file of this kind: {e}"),
    })
}

/// A progress bar of `len` steps on stderr (hidden unless `show`) with `template`.
pub(crate) fn progress_bar(len: u64, show: bool, template: &str) -> ProgressBar {
    let bar = if show {
        ProgressBar::new(len)
    } else {
        ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden())
    };
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}
