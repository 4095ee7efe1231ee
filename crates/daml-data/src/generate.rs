//! The generation driver: records human and robot demos of every task from a [`DemoSource`],
//! in parallel, into a dataset directory.
//!
//! Directory layout: `DIR/manifest.json` and `DIR/demos/<task id>/<domain>-<index>.mcap`.
//!
//! * **Parallel**: one rayon job per demo.
//! * **Resumable**: a file that already exists, decodes completely and was made for the same
//!   task, domain, index, seed and generator is kept (and hashed into the manifest).
//! * **Atomic**: demos are written to a temporary file and renamed; a demo is validated and
//!   its bytes are decoded back before the rename, so a good file is never replaced by a bad
//!   one. An existing *valid* file made from other settings is never replaced (a
//!   [`DataError::Conflict`]); a corrupted one is regenerated.
//! * **Seeds**: each demo's seed is derived from the base seed, the task id, the domain and
//!   the index (SHA-256), so it does not depend on the order jobs run in or on `--tasks`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use daml_core::TaskInfo;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::file::{read_demo_file, write_demo_file, FileInfo, StoredDemo};
use crate::hash::sha256_file;
use crate::manifest::{Manifest, ManifestDemo, ManifestTask};
use crate::{DataError, Demo, Domain, Result, Split};

/// Something that can record demos of tasks: the simulated world, or a random test source.
///
/// Implementations must be deterministic: the same `(task, domain, demo_index, seed)` gives
/// the same demo.
pub trait DemoSource: Sync {
    /// Scene name (written into the manifest and every demo's metadata).
    fn scene(&self) -> &str;

    /// Robot name (`pr2`, `sawyer`).
    fn robot(&self) -> &str;

    /// Generator name and version, for example `daml-sim 0.1.0`; demos made by another
    /// generator are not reused when resuming.
    fn generator(&self) -> String;

    /// All tasks of a split, in a fixed order (the driver takes a prefix when asked for fewer).
    fn tasks(&self, split: Split) -> Result<Vec<TaskInfo>>;

    /// The human domains this scene records by default.
    fn default_human_domains(&self) -> Vec<Domain>;

    /// Records one demo. Its metadata must name the task, domain and seed it was asked for.
    fn record(&self, task: &TaskInfo, domain: Domain, demo_index: u32, seed: u64) -> Result<Demo>;
}

/// How many tasks of each split to generate (`None`: all the source offers).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskLimits {
    /// Training tasks.
    pub train: Option<usize>,
    /// Validation tasks.
    pub validation: Option<usize>,
    /// Held-out tasks.
    pub held_out: Option<usize>,
}

impl TaskLimits {
    /// The limit of one split.
    pub fn get(&self, split: Split) -> Option<usize> {
        match split {
            Split::Train => self.train,
            Split::Validation => self.validation,
            Split::HeldOut => self.held_out,
        }
    }
}

/// Settings of a generation run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GenerateConfig {
    /// Base seed (default 0).
    pub seed: u64,
    /// Robot demos per task, and as many human demos per human domain (default 10: the
    /// paper has about 10 demos per object and an equal number of human and robot demos).
    pub demos_per_task: u32,
    /// Task counts per split (default: everything the source offers).
    pub tasks: TaskLimits,
    /// Human domains to record (default empty: the source's default domains).
    pub human_domains: Vec<Domain>,
    /// Show a progress bar on stderr (default true).
    pub progress: bool,
}

impl Default for GenerateConfig {
    fn default() -> Self {
        GenerateConfig {
            seed: 0,
            demos_per_task: 10,
            tasks: TaskLimits::default(),
            human_domains: Vec::new(),
            progress: true,
        }
    }
}

/// What a generation run did.
#[derive(Debug, Default)]
pub struct GenerateReport {
    /// Demos recorded and written.
    pub written: usize,
    /// Valid demos found on disk and kept.
    pub skipped: usize,
    /// Frames in the written demos.
    pub frames_written: usize,
    /// Bytes of the written demos.
    pub bytes_written: u64,
    /// Wall time of the run.
    pub elapsed: Duration,
    /// One error per demo that could not be produced (the rest of the dataset is written).
    pub failures: Vec<DataError>,
}

impl GenerateReport {
    /// Frames written per second of wall time.
    pub fn frames_per_second(&self) -> f64 {
        self.frames_written as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }
}

/// One demo to produce.
#[derive(Debug, Clone)]
struct Job {
    task: usize,
    domain: Domain,
    index: u32,
    seed: u64,
    file: String,
}

/// The seed of one demo: the first 8 bytes of SHA-256 over the base seed, task, domain and index.
pub fn demo_seed(base: u64, task_id: &str, domain: Domain, index: u32) -> u64 {
    let mut h = Sha256::new();
    h.update(base.to_le_bytes());
    h.update(task_id.as_bytes());
    h.update([0]);
    h.update(domain.as_str().as_bytes());
    h.update(index.to_le_bytes());
    let d = h.finalize();
    u64::from_le_bytes([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
}

/// The path of a demo relative to the dataset root.
pub fn demo_file(task_id: &str, domain: Domain, index: u32) -> String {
    format!("demos/{task_id}/{domain}-{index:04}.mcap")
}

fn check_task_id(id: &str) -> Result<()> {
    let ok = !id.is_empty()
        && id.len() <= 128
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_' || b == b'.')
        && !id.starts_with('.');
    if ok {
        Ok(())
    } else {
        Err(DataError::Config(format!(
            "task id '{id}' is not usable as a directory name (letters, digits, '-', '_', '.')"
        )))
    }
}

enum Outcome {
    Written(ManifestDemo, usize),
    Skipped(ManifestDemo),
}

/// Generates (or completes) a dataset in `out`. Returns an error only when nothing sensible
/// can be done (bad config, conflicting manifest, unwritable directory); per-demo problems are
/// in [`GenerateReport::failures`], and the manifest lists every good demo either way.
pub fn generate(
    source: &dyn DemoSource,
    config: &GenerateConfig,
    out: &Path,
) -> Result<GenerateReport> {
    let start = Instant::now();
    if config.demos_per_task == 0 {
        return Err(DataError::Config(
            "demos_per_task must be at least 1".into(),
        ));
    }
    let human_domains = if config.human_domains.is_empty() {
        source.default_human_domains()
    } else {
        config.human_domains.clone()
    };
    if human_domains.iter().any(|d| !d.is_human()) {
        return Err(DataError::Config(
            "human_domains may only list human domains".into(),
        ));
    }
    let mut domains = vec![Domain::Robot];
    for d in human_domains {
        if !domains.contains(&d) {
            domains.push(d);
        }
    }
    let generator = source.generator();
    if Manifest::exists(out) {
        let old = Manifest::read(out)?;
        if old.scene != source.scene()
            || old.robot != source.robot()
            || old.seed != config.seed
            || old.generator != generator
        {
            return Err(DataError::Conflict {
                path: Manifest::path(out),
                reason: format!(
                    "existing dataset is scene {} robot {} seed {} generator '{}', asked for scene {} robot {} seed {} generator '{}'",
                    old.scene,
                    old.robot,
                    old.seed,
                    old.generator,
                    source.scene(),
                    source.robot(),
                    config.seed,
                    generator
                ),
            });
        }
    }

    let mut tasks = Vec::new();
    for split in Split::ALL {
        let mut list = source.tasks(split)?;
        if let Some(n) = config.tasks.get(split) {
            list.truncate(n);
        }
        for t in list {
            check_task_id(&t.id)?;
            tasks.push(ManifestTask { task: t, split });
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(dup) = tasks.iter().find(|t| !seen.insert(t.task.id.clone())) {
        return Err(DataError::Config(format!(
            "source lists task '{}' twice",
            dup.task.id
        )));
    }
    let mut jobs = Vec::new();
    for (ti, t) in tasks.iter().enumerate() {
        for &domain in &domains {
            for index in 0..config.demos_per_task {
                let seed = demo_seed(config.seed, &t.task.id, domain, index);
                jobs.push(Job {
                    task: ti,
                    domain,
                    index,
                    seed,
                    file: demo_file(&t.task.id, domain, index),
                });
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;

    let bar = if config.progress {
        ProgressBar::new(jobs.len() as u64)
    } else {
        ProgressBar::with_draw_target(Some(jobs.len() as u64), ProgressDrawTarget::hidden())
    };
    if let Ok(style) = ProgressStyle::with_template(
        "{elapsed_precise} [{wide_bar}] {pos}/{len} demos, {per_sec}, ETA {eta} {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let frames_done = AtomicUsize::new(0);
    let outcomes: Vec<Result<Outcome>> = jobs
        .par_iter()
        .map(|job| {
            let r = run_job(source, &tasks[job.task].task, job, &generator, out);
            if let Ok(Outcome::Written(_, f)) = &r {
                let total = frames_done.fetch_add(*f, Ordering::Relaxed) + f;
                bar.set_message(format!(
                    "{:.0} frames/s",
                    total as f64 / start.elapsed().as_secs_f64().max(1e-9)
                ));
            }
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();

    let mut report = GenerateReport::default();
    let mut manifest = Manifest::new(source.scene(), source.robot(), &generator, config.seed);
    manifest.tasks = tasks;
    for o in outcomes {
        match o {
            Ok(Outcome::Written(d, frames)) => {
                report.written += 1;
                report.frames_written += frames;
                report.bytes_written += d.bytes;
                manifest.demos.push(d);
            }
            Ok(Outcome::Skipped(d)) => {
                report.skipped += 1;
                manifest.demos.push(d);
            }
            Err(e) => report.failures.push(e),
        }
    }
    manifest.demos.sort_by(|a, b| a.file.cmp(&b.file));
    manifest.write(out)?;
    report.elapsed = start.elapsed();
    Ok(report)
}

fn entry(job: &Job, task: &TaskInfo, stored: &StoredDemo, info: FileInfo) -> ManifestDemo {
    ManifestDemo {
        file: job.file.clone(),
        task_id: task.id.clone(),
        domain: job.domain,
        index: job.index,
        seed: job.seed,
        frames: stored.header.frames,
        height: stored.header.height,
        width: stored.header.width,
        depth: stored.header.depth,
        bytes: info.bytes,
        sha256: info.sha256,
    }
}

fn run_job(
    source: &dyn DemoSource,
    task: &TaskInfo,
    job: &Job,
    generator: &str,
    out: &Path,
) -> Result<Outcome> {
    let path: PathBuf = out.join(&job.file);
    if path.exists() {
        // Resume: keep a valid file made for this job; regenerate a broken one.
        if let Ok(existing) = read_demo_file(&path) {
            let m = &existing.header.meta;
            let mismatch = [
                (m.task_id != task.id, "task"),
                (m.domain != job.domain.as_str(), "domain"),
                (existing.header.demo_index != job.index, "demo index"),
                (m.seed != job.seed, "seed"),
                (m.generator != generator, "generator"),
                (m.scene != source.scene(), "scene"),
            ]
            .into_iter()
            .find(|(bad, _)| *bad);
            if let Some((_, what)) = mismatch {
                return Err(DataError::Conflict {
                    path,
                    reason: format!("its {what} differs"),
                });
            }
            let (sha256, bytes) = sha256_file(&path)?;
            return Ok(Outcome::Skipped(entry(
                job,
                task,
                &existing,
                FileInfo { bytes, sha256 },
            )));
        }
    }
    let source_err = |reason: String| DataError::Source {
        source_name: source.scene().to_string(),
        task: task.id.clone(),
        domain: job.domain.to_string(),
        index: job.index,
        reason,
    };
    let demo = source.record(task, job.domain, job.index, job.seed)?;
    let meta = demo.meta();
    if meta.task_id != task.id || meta.domain != job.domain.as_str() || meta.seed != job.seed {
        return Err(source_err(format!(
            "returned a demo labelled task '{}' domain '{}' seed {} for task '{}' domain '{}' seed {}",
            meta.task_id, meta.domain, meta.seed, task.id, job.domain, job.seed
        )));
    }
    if meta.generator != generator {
        return Err(source_err(format!(
            "demo generator '{}' differs from the source's '{generator}'",
            meta.generator
        )));
    }
    let stored = StoredDemo::from_demo(&demo, job.index).map_err(|e| source_err(e.to_string()))?;
    let info = write_demo_file(&path, &stored)?;
    let frames = stored.header.frames;
    Ok(Outcome::Written(entry(job, task, &stored, info), frames))
}
