//! The dataset manifest: `manifest.json` at the root of a dataset directory.
//!
//! It lists the tasks with their split, and every demo file (path relative to the root, with
//! `/` separators) with its size and SHA-256. [`Manifest::verify`] re-hashes every file, so a
//! changed, truncated or missing file is reported by name.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

use daml_core::TaskInfo;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::hash::{sha256_file, write_atomic};
use crate::{DataError, Domain, Result, Split};

/// File name of the manifest inside a dataset directory.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Format tag of the manifest.
pub const MANIFEST_FORMAT: &str = "daml-dataset/1";

/// A task of the dataset and its split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestTask {
    /// The task.
    pub task: TaskInfo,
    /// Train, validation or held-out.
    pub split: Split,
}

/// One demo file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestDemo {
    /// Path relative to the dataset root, `/`-separated.
    pub file: String,
    /// Task id (one of [`Manifest::tasks`]).
    pub task_id: String,
    /// Domain of the demo.
    pub domain: Domain,
    /// Index among the task's demos of this domain.
    pub index: u32,
    /// Seed the demo was generated from.
    pub seed: u64,
    /// Number of time steps.
    pub frames: usize,
    /// Image height.
    pub height: usize,
    /// Image width.
    pub width: usize,
    /// True when the demo has depth.
    pub depth: bool,
    /// File size in bytes.
    pub bytes: u64,
    /// SHA-256 of the file, lowercase hex.
    pub sha256: String,
}

/// The manifest of a dataset directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`MANIFEST_FORMAT`].
    pub format: String,
    /// Scene of every task.
    pub scene: String,
    /// Robot of every task.
    pub robot: String,
    /// The generator (source name and version).
    pub generator: String,
    /// Base seed of the generation.
    pub seed: u64,
    /// Tasks with their splits.
    pub tasks: Vec<ManifestTask>,
    /// Demo files, sorted by path.
    pub demos: Vec<ManifestDemo>,
}

/// Result of [`Manifest::verify`].
#[derive(Debug, Default)]
pub struct VerifyReport {
    /// Files whose size and hash match.
    pub ok: usize,
    /// One error per bad file (missing, truncated, changed) or manifest inconsistency.
    pub problems: Vec<DataError>,
}

impl VerifyReport {
    /// True when nothing is wrong.
    pub fn is_ok(&self) -> bool {
        self.problems.is_empty()
    }
}

impl Manifest {
    /// An empty manifest.
    pub fn new(scene: &str, robot: &str, generator: &str, seed: u64) -> Self {
        Manifest {
            format: MANIFEST_FORMAT.into(),
            scene: scene.into(),
            robot: robot.into(),
            generator: generator.into(),
            seed,
            tasks: Vec::new(),
            demos: Vec::new(),
        }
    }

    /// Path of the manifest in `dir`.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join(MANIFEST_FILE)
    }

    /// Reads `dir/manifest.json` and checks its internal consistency.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path).map_err(|e| DataError::io(&path, e))?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| DataError::Manifest {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        m.check(&path)?;
        Ok(m)
    }

    /// Whether `dir` holds a manifest.
    pub fn exists(dir: &Path) -> bool {
        Self::path(dir).is_file()
    }

    /// Writes `dir/manifest.json` atomically (pretty-printed JSON).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = Self::path(dir);
        self.check(&path)?;
        let mut text = serde_json::to_string_pretty(self).map_err(|e| DataError::Manifest {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        text.push('\n');
        write_atomic(&path, text.as_bytes())
    }

    /// Consistency: format, unique task ids and files, every demo's task listed, safe paths.
    pub fn check(&self, path: &Path) -> Result<()> {
        let bad = |reason: String| DataError::Manifest {
            path: path.into(),
            reason,
        };
        if self.format != MANIFEST_FORMAT {
            return Err(bad(format!(
                "format '{}', expected '{MANIFEST_FORMAT}'",
                self.format
            )));
        }
        let mut ids = BTreeSet::new();
        for t in &self.tasks {
            if !ids.insert(t.task.id.as_str()) {
                return Err(bad(format!("task '{}' listed twice", t.task.id)));
            }
        }
        let mut files = BTreeSet::new();
        for d in &self.demos {
            if !files.insert(d.file.as_str()) {
                return Err(bad(format!("file '{}' listed twice", d.file)));
            }
            if !ids.contains(d.task_id.as_str()) {
                return Err(bad(format!(
                    "demo '{}' belongs to unlisted task '{}'",
                    d.file, d.task_id
                )));
            }
            let safe = !d.file.is_empty()
                && !d.file.starts_with('/')
                && d.file
                    .split('/')
                    .all(|c| !c.is_empty() && c != "." && c != ".." && !c.contains('\\'));
            if !safe {
                return Err(bad(format!(
                    "demo path '{}' is not a plain relative path",
                    d.file
                )));
            }
            if d.sha256.len() != 64 || !d.sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(bad(format!(
                    "demo '{}' has an invalid sha256 '{}'",
                    d.file, d.sha256
                )));
            }
        }
        Ok(())
    }

    /// The split of a task.
    pub fn split_of(&self, task_id: &str) -> Option<Split> {
        self.tasks
            .iter()
            .find(|t| t.task.id == task_id)
            .map(|t| t.split)
    }

    /// Re-hashes every file (in parallel) and compares size and SHA-256 with the manifest.
    pub fn verify(&self, dir: &Path) -> VerifyReport {
        let results: Vec<Result<()>> = self
            .demos
            .par_iter()
            .map(|d| {
                let path = dir.join(&d.file);
                let (sha, bytes) = sha256_file(&path)?;
                if bytes != d.bytes {
                    return Err(DataError::SizeMismatch {
                        path,
                        expected: d.bytes,
                        found: bytes,
                    });
                }
                if sha != d.sha256 {
                    return Err(DataError::HashMismatch {
                        path,
                        expected: d.sha256.clone(),
                        found: sha,
                    });
                }
                Ok(())
            })
            .collect();
        let mut report = VerifyReport::default();
        for r in results {
            match r {
                Ok(()) => report.ok += 1,
                Err(e) => report.problems.push(e),
            }
        }
        report
    }

    /// Counts for a human-readable summary.
    pub fn summary(&self) -> DatasetSummary {
        let mut s = DatasetSummary {
            scene: self.scene.clone(),
            robot: self.robot.clone(),
            generator: self.generator.clone(),
            ..Default::default()
        };
        for t in &self.tasks {
            *s.tasks.entry(t.split).or_default() += 1;
        }
        for d in &self.demos {
            let split = self.split_of(&d.task_id).unwrap_or(Split::Train);
            let c = s.demos.entry((split, d.domain)).or_default();
            c.demos += 1;
            c.frames += d.frames;
            c.bytes += d.bytes;
            c.min_frames = if c.demos == 1 {
                d.frames
            } else {
                c.min_frames.min(d.frames)
            };
            c.max_frames = c.max_frames.max(d.frames);
            s.image_sizes.insert((d.width, d.height, d.depth));
        }
        s
    }
}

/// Demo counts of one split and domain.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DomainCounts {
    /// Number of demos.
    pub demos: usize,
    /// Total frames.
    pub frames: usize,
    /// Shortest demo.
    pub min_frames: usize,
    /// Longest demo.
    pub max_frames: usize,
    /// Total file size.
    pub bytes: u64,
}

/// What `paper_repro data inspect` prints.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DatasetSummary {
    /// Scene.
    pub scene: String,
    /// Robot.
    pub robot: String,
    /// Generator.
    pub generator: String,
    /// Tasks per split.
    pub tasks: BTreeMap<Split, usize>,
    /// Demo counts per split and domain.
    pub demos: BTreeMap<(Split, Domain), DomainCounts>,
    /// Distinct `(width, height, depth)` image formats.
    pub image_sizes: BTreeSet<(usize, usize, bool)>,
}

impl fmt::Display for DatasetSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "scene {}, robot {}, generator {}",
            self.scene, self.robot, self.generator
        )?;
        let sizes: Vec<String> = self
            .image_sizes
            .iter()
            .map(|(w, h, d)| format!("{w}x{h} {}", if *d { "RGB-D" } else { "RGB" }))
            .collect();
        writeln!(f, "images: {}", sizes.join(", "))?;
        for split in Split::ALL {
            let tasks = self.tasks.get(&split).copied().unwrap_or(0);
            writeln!(f, "{split}: {tasks} tasks")?;
            for ((s, domain), c) in &self.demos {
                if *s == split {
                    writeln!(
                        f,
                        "  {domain:<17} {:>5} demos {:>7} frames ({}-{} per demo) {:>9.1} MiB",
                        c.demos,
                        c.frames,
                        c.min_frames,
                        c.max_frames,
                        c.bytes as f64 / (1024.0 * 1024.0)
                    )?;
                }
            }
        }
        let total: u64 = self.demos.values().map(|c| c.bytes).sum();
        let frames: usize = self.demos.values().map(|c| c.frames).sum();
        let demos: usize = self.demos.values().map(|c| c.demos).sum();
        write!(
            f,
            "total: {demos} demos, {frames} frames, {:.1} MiB",
            total as f64 / (1024.0 * 1024.0)
        )
    }
}
