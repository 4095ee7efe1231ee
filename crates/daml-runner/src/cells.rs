//! Running the cells a table still needs: meta-training, evaluation with controls, the copies
//! of curves and GIFs, and the cell's record, one training run (with the evaluations of its
//! cells: one cell, or one per column of its scene) after another or several at a time
//! (`RunOptions::jobs`).
//!
//! With `jobs > 1` each run runs on its own thread with a one-thread rayon pool. On the
//! small presets one thread trains as fast as two (the tensors are small and rayon's
//! hand-offs cost what they gain), so two cells side by side take the time of one; a cell's
//! results are bitwise the same either way (docs/PERFORMANCE.md, "Training loop threads").

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use daml_core::{Registry, WarmStartParts};
use daml_losses::LossConstructor;
use daml_nn::PatchBackend;
use daml_pipeline::train::TrainOptions;
use daml_pipeline::{evaluate, train, Condition, LearnerConstructor, WarmStartConfig};

use crate::{out_cell_path, write_atomic, CellPlan, CellResult, Result, RunnerError};

/// A cell to run.
pub(crate) struct PendingCell<'a> {
    /// Its index in the table.
    pub(crate) slot: usize,
    /// `[i/n] column / row`, printed when it starts.
    pub(crate) header: String,
    /// `column__row`: its cell file.
    pub(crate) name: String,
    pub(crate) plan: &'a CellPlan,
    pub(crate) fingerprint: String,
    /// The paper's number, when it has one.
    pub(crate) paper: Option<f64>,
}

/// A training run to make (or complete), and the cells that evaluate it; the cells share
/// the run's data and train settings (one scene and row).
pub(crate) struct PendingRun<'a> {
    /// `scene__row`: its run folder.
    pub(crate) name: String,
    /// Its scene's dataset.
    pub(crate) data_dir: PathBuf,
    /// Its cells, in table order (at least one).
    pub(crate) cells: Vec<PendingCell<'a>>,
}

/// What every cell of a table shares.
pub(crate) struct CellContext<'a, B: PatchBackend> {
    pub(crate) out: &'a Path,
    pub(crate) progress: bool,
    pub(crate) learners: &'a Registry<LearnerConstructor<B>>,
    pub(crate) losses: &'a Registry<LossConstructor<B>>,
    /// One lock per stage run folder: rows that share a stage train it once, the others
    /// wait for it (with `jobs > 1`) and then reuse it.
    pub(crate) stage_locks: Mutex<BTreeMap<PathBuf, Arc<Mutex<()>>>>,
}

/// Runs `runs` (each meta-trained once, then its cells evaluated), at most `jobs` at a time
/// (those with curriculum stages first, see [`next_run`]), and returns their cells' results
/// in table order. After a failure no further run starts; the
/// runs already running finish (their cells are recorded, so a rerun reuses them), and the
/// first failure in table order is returned.
pub(crate) fn run_cells<B: PatchBackend>(
    runs: &[PendingRun<'_>],
    ctx: &CellContext<'_, B>,
    jobs: usize,
) -> Result<Vec<Vec<CellResult>>> {
    let workers = jobs.clamp(1, runs.len().max(1));
    if workers == 1 {
        return runs
            .iter()
            .map(|run| run_and_evaluate(run, ctx, ctx.progress, false))
            .collect();
    }
    let queue = Mutex::new(run_queue(runs));
    let failed = AtomicBool::new(false);
    let results: Vec<Mutex<Option<Result<Vec<CellResult>>>>> =
        runs.iter().map(|_| Mutex::new(None)).collect();
    let worker = || -> Result<()> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| RunnerError::Cells(format!("building a cell's thread pool: {e}")))?;
        while !failed.load(Ordering::SeqCst) {
            let Some(i) = next_run(&queue, runs, ctx)? else {
                break;
            };
            let run = &runs[i];
            // Several runs print at once: each line names its run or cell; no progress bars.
            let result = pool.install(|| run_and_evaluate(run, ctx, false, true));
            if result.is_err() {
                failed.store(true, Ordering::SeqCst);
            }
            *results[i]
                .lock()
                .map_err(|_| RunnerError::Cells("a cell's result lock was poisoned".into()))? =
                Some(result);
        }
        Ok(())
    };
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers).map(|_| s.spawn(worker)).collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .map_err(|_| RunnerError::Cells("a cell's thread panicked".into()))?
            })
            .collect::<Result<Vec<()>>>()
    })?;
    let results = results
        .into_iter()
        .map(|slot| {
            slot.into_inner()
                .map_err(|_| RunnerError::Cells("a cell's result lock was poisoned".into()))
        })
        .collect::<Result<Vec<_>>>()?;
    collect_results(runs, results)
}

/// The runs' results in table order, or the first failure in table order. A failure stops
/// the runs not yet started, so a run that did not run is an error only when none failed.
fn collect_results(
    runs: &[PendingRun<'_>],
    results: Vec<Option<Result<Vec<CellResult>>>>,
) -> Result<Vec<Vec<CellResult>>> {
    let mut finished = Vec::with_capacity(runs.len());
    let mut not_run = None;
    for (run, result) in runs.iter().zip(results) {
        match result {
            Some(r) => finished.push(r?),
            None => not_run = not_run.or(Some(&run.name)),
        }
    }
    match not_run {
        Some(name) => Err(RunnerError::Cells(format!("run {name} did not run"))),
        None => Ok(finished),
    }
}

/// Takes the next run to start from `queue`: the first whose curriculum stages no other
/// worker is training, so a worker does not wait on a stage another row is training while
/// other runs could start; when every run left waits on one, the first (its worker then
/// waits for the stage and reuses it).
pub(crate) fn next_run<B: PatchBackend>(
    queue: &Mutex<VecDeque<usize>>,
    runs: &[PendingRun<'_>],
    ctx: &CellContext<'_, B>,
) -> Result<Option<usize>> {
    let mut queue = queue
        .lock()
        .map_err(|_| RunnerError::Cells("the run queue lock was poisoned".into()))?;
    let mut pick = 0;
    for (at, &i) in queue.iter().enumerate() {
        if !stage_busy(&runs[i], ctx)? {
            pick = at;
            break;
        }
    }
    Ok(queue.remove(pick))
}

/// The order in which workers take the runs: those with curriculum stages first (they take
/// longest, and the runs without stages fill the workers that would otherwise wait on a
/// stage another row is training), each group in table order.
pub(crate) fn run_queue(runs: &[PendingRun<'_>]) -> VecDeque<usize> {
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by_key(|&i| {
        runs[i]
            .cells
            .first()
            .is_none_or(|c| c.plan.stages.is_empty())
    });
    VecDeque::from(order)
}

/// Whether another worker is training one of the run's curriculum stages now.
fn stage_busy<B: PatchBackend>(run: &PendingRun<'_>, ctx: &CellContext<'_, B>) -> Result<bool> {
    let Some(first) = run.cells.first() else {
        return Ok(false);
    };
    for name in stage_run_names(first.plan, &run.data_dir)? {
        let dir = ctx.out.join("runs").join(&name);
        match stage_lock(ctx, &dir)?.try_lock() {
            Ok(_) => {}
            Err(std::sync::TryLockError::WouldBlock) => return Ok(true),
            Err(std::sync::TryLockError::Poisoned(_)) => return Err(poisoned_stage_lock(&dir)),
        }
    }
    Ok(false)
}

/// Meta-trains one run, then evaluates each of its cells, collects their curve and GIFs at
/// the top of the output folder and records them; every line it prints starts with `  `,
/// followed with `named` by the run's or cell's name.
fn run_and_evaluate<B: PatchBackend>(
    run: &PendingRun<'_>,
    ctx: &CellContext<'_, B>,
    progress: bool,
    named: bool,
) -> Result<Vec<CellResult>> {
    let (name, out) = (&run.name, ctx.out);
    let prefix_of = |name: &str| {
        if named {
            format!("  {name}: ")
        } else {
            "  ".to_string()
        }
    };
    let Some(first) = run.cells.first() else {
        return Ok(Vec::new());
    };
    let (plan, prefix) = (first.plan, prefix_of(name));
    eprintln!("{}", first.header);
    let device = B::Device::default();
    let clock = Instant::now();
    let run_rel = format!("runs/{name}");
    let run_dir = out.join(&run_rel);
    let warm_start = train_stages(run, plan, ctx, progress, &prefix)?;
    let mut row_train = plan.train.clone();
    if warm_start.is_some() {
        row_train.warm_start = warm_start;
    }
    let report = train(
        &row_train,
        &run.data_dir,
        &run_dir,
        TrainOptions {
            resume: true,
            progress,
        },
        ctx.learners,
        ctx.losses,
        &device,
    )
    .map_err(|source| RunnerError::Pipeline {
        context: format!("meta-training {name} in {}", run_dir.display()),
        source: Box::new(source),
    })?;
    eprintln!(
        "{prefix}trained {} iterations ({:.2} it/s){}",
        report.iterations,
        report.iterations_per_second,
        report.best.map_or_else(String::new, |b| format!(
            ", selected iteration {} (validation loss {:.4}{})",
            b.iteration,
            b.val_loss,
            b.rollout_success.map_or_else(String::new, |s| format!(
                ", closed-loop validation success {:.1}%",
                100.0 * s
            ))
        ))
    );
    let train_seconds = clock.elapsed().as_secs_f64();
    let mut results = Vec::with_capacity(run.cells.len());
    for (i, cell) in run.cells.iter().enumerate() {
        if i > 0 {
            eprintln!("{}", cell.header);
        }
        let prefix = prefix_of(&cell.name);
        results.push(evaluate_cell(
            cell,
            ctx,
            progress,
            &prefix,
            (name, &run_dir, &run_rel),
            (&report, train_seconds),
        )?);
    }
    Ok(results)
}

/// The run folder names of a cell's curriculum stages, in order, `<scene>__<key>-<hash>`:
/// a stage's hash is of its dataset folder, its train settings and the stage it starts
/// from (that stage's folder name and what it passes), so a stage two rows share has one
/// folder.
pub(crate) fn stage_run_names(plan: &CellPlan, data_dir: &Path) -> Result<Vec<String>> {
    let data = data_dir.file_name().map(|n| n.to_string_lossy());
    let mut names = Vec::with_capacity(plan.stages.len());
    let mut source: Option<(String, WarmStartParts)> = None;
    for stage in &plan.stages {
        let hash = crate::short_hash(
            &(&data, source.as_ref(), &stage.train),
            4,
            "a stage's settings",
        )?;
        let name = format!("{}__{}-{hash}", plan.scene, stage.key);
        source = Some((name.clone(), stage.passes));
        names.push(name);
    }
    Ok(names)
}

fn poisoned_stage_lock(dir: &Path) -> RunnerError {
    RunnerError::Cells(format!("the lock of {} was poisoned", dir.display()))
}

/// The lock of a stage's run folder (see [`CellContext::stage_locks`]).
pub(crate) fn stage_lock<B: PatchBackend>(
    ctx: &CellContext<'_, B>,
    dir: &Path,
) -> Result<Arc<Mutex<()>>> {
    let mut locks = ctx
        .stage_locks
        .lock()
        .map_err(|_| RunnerError::Cells("the stage locks were poisoned".into()))?;
    Ok(locks.entry(dir.to_path_buf()).or_default().clone())
}

/// Trains the stages of the cell's row one after another (`CellPlan::stages`), each from
/// the one before; returns the warm start of the row's own run (`None` without stages). A
/// stage another row has trained (or is training) is reused.
fn train_stages<B: PatchBackend>(
    run: &PendingRun<'_>,
    plan: &CellPlan,
    ctx: &CellContext<'_, B>,
    progress: bool,
    prefix: &str,
) -> Result<Option<WarmStartConfig>> {
    let mut from: Option<WarmStartConfig> = None;
    let names = stage_run_names(plan, &run.data_dir)?;
    for (stage, name) in plan.stages.iter().zip(&names) {
        let dir = ctx.out.join("runs").join(name);
        let mut config = stage.train.clone();
        if from.is_some() {
            config.warm_start = from.take();
        }
        let lock = stage_lock(ctx, &dir)?;
        let _trained_by_one_row = lock.lock().map_err(|_| poisoned_stage_lock(&dir))?;
        eprintln!(
            "{prefix}stage {} ({} iterations{}) in {}",
            stage.key,
            config.iterations,
            config
                .warm_start
                .as_ref()
                .map_or_else(String::new, |w| format!(", from {}", w.from.display())),
            dir.display()
        );
        let report = train(
            &config,
            &run.data_dir,
            &dir,
            TrainOptions {
                resume: true,
                progress,
            },
            ctx.learners,
            ctx.losses,
            &B::Device::default(),
        )
        .map_err(|source| RunnerError::Pipeline {
            context: format!("meta-training stage {} in {}", stage.key, dir.display()),
            source: Box::new(source),
        })?;
        eprintln!(
            "{prefix}stage {} trained {} iterations{}",
            stage.key,
            report.iterations,
            report.best.map_or_else(String::new, |b| format!(
                ", selected iteration {}",
                b.iteration
            ))
        );
        let best = dir.join("best.json");
        from = Some(WarmStartConfig {
            from: if best.exists() {
                best
            } else {
                dir.join("checkpoint.json")
            },
            take: stage.passes,
        });
    }
    Ok(from)
}

/// Evaluates one cell of a trained run (`run`: its name, folder, and folder relative to the
/// output folder), collects its curve and GIFs and records it.
fn evaluate_cell<B: PatchBackend>(
    cell: &PendingCell<'_>,
    ctx: &CellContext<'_, B>,
    progress: bool,
    prefix: &str,
    (run_name, run_dir, run_rel): (&str, &Path, &str),
    (report, train_seconds): (&daml_pipeline::TrainReport, f64),
) -> Result<CellResult> {
    let (plan, name, out) = (cell.plan, &cell.name, ctx.out);
    let device = B::Device::default();
    let clock = Instant::now();
    let eval_dir = run_dir.join(plan.eval_dir_name());
    let summary = evaluate(
        run_dir,
        &plan.eval,
        Some(&eval_dir),
        progress,
        ctx.learners,
        ctx.losses,
        &device,
    )
    .map_err(|source| RunnerError::Pipeline {
        context: format!("evaluating {name}"),
        source: Box::new(source),
    })?;
    eprintln!(
        "{prefix}success {}/{} ({:.1}%; paper {})",
        summary.counts.success,
        summary.counts.episodes,
        100.0 * summary.success_rate,
        cell.paper
            .map_or_else(|| "n/a".into(), |p| format!("{p:.1}%"))
    );
    for (condition, c) in Condition::ALL[1..]
        .iter()
        .filter_map(|k| Some((k.name(), summary.condition(*k)?)))
    {
        eprintln!(
            "{prefix}{condition}: {}/{} ({:.1}%)",
            c.counts.success,
            c.counts.episodes,
            100.0 * c.success_rate
        );
    }
    copy_outputs(out, name, run_name, run_dir, &eval_dir)?;
    let result = CellResult {
        scene: plan.scene.clone(),
        column: plan.column.clone(),
        row: plan.row.key.clone(),
        label: plan.row.label.clone(),
        status: "measured".into(),
        success_percent: Some(100.0 * summary.success_rate),
        counts: Some(summary.counts),
        controls: summary.controls.clone(),
        paper_percent: cell.paper,
        iterations: Some(report.iterations),
        selected: report.best.map(|b| (b.iteration, b.val_loss)),
        seconds: Some(train_seconds + clock.elapsed().as_secs_f64()),
        run_dir: Some(run_rel.to_string()),
        fingerprint: cell.fingerprint.clone(),
        eval: Some(summary),
    };
    let bytes = serde_json::to_vec_pretty(&result).map_err(|e| RunnerError::Serialise {
        what: "a cell result",
        reason: e.to_string(),
    })?;
    write_atomic(&out_cell_path(out, name), &bytes)?;
    Ok(result)
}

/// Copies a cell's learning curve to `OUT/curves/<run>.png` and the rollout GIFs of its
/// evaluation (in `eval_dir`) to `OUT/rollouts/<cell>__*.gif`.
fn copy_outputs(
    out: &Path,
    name: &str,
    run_name: &str,
    run_dir: &Path,
    eval_dir: &Path,
) -> Result<()> {
    let mut copies = vec![(
        run_dir.join("learning_curve.png"),
        out.join("curves").join(format!("{run_name}.png")),
    )];
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RunnerError::Io { path, source }
    };
    for entry in std::fs::read_dir(eval_dir).map_err(io(eval_dir))? {
        let path = entry.map_err(io(eval_dir))?.path();
        if path.extension().is_some_and(|e| e == "gif") {
            if let Some(file) = path.file_name() {
                let dst = out
                    .join("rollouts")
                    .join(format!("{name}__{}", file.to_string_lossy()));
                copies.push((path.clone(), dst));
            }
        }
    }
    for (src, dst) in copies {
        if let Some(dir) = dst.parent() {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
        }
        std::fs::copy(&src, &dst).map_err(io(&src))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pending(name: &str) -> PendingRun<'static> {
        PendingRun {
            name: name.into(),
            data_dir: PathBuf::from("data"),
            cells: Vec::new(),
        }
    }

    #[test]
    fn a_failed_run_is_reported_before_the_runs_it_kept_from_starting() {
        let runs = [pending("a"), pending("b"), pending("c")];
        let failure = || Some(Err(RunnerError::Cells("b broke".into())));
        // `a` never started because `b` (later in table order) failed first.
        let e = collect_results(&runs, vec![None, failure(), Some(Ok(Vec::new()))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("b broke"), "{e}");
        let e = collect_results(
            &runs,
            vec![Some(Ok(Vec::new())), None, Some(Ok(Vec::new()))],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("run b did not run"), "{e}");
        let ok = collect_results(&runs, (0..3).map(|_| Some(Ok(Vec::new()))).collect());
        assert_eq!(ok.unwrap().len(), 3);
    }
}
