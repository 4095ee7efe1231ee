//! Every cell of every preset of every experiment starts: its settings resolve, its dataset
//! has what its policy needs (a contact pose for pushing and pick-and-place, a final pose,
//! the gripper, depth), its learner is built from the registry with the cell's options, and
//! one meta-training step runs and gives a finite loss, for the cell's own run and for each
//! stage of its row's curriculum (`[[rows.stages]]`). Tiny datasets and batches keep it
//! fast; the networks, image sizes and heads are the presets' own. (A preset whose cell
//! failed only at start-up, as the paper preset's pushing cell once did, fails here.)

use std::collections::BTreeSet;
use std::sync::Arc;

use daml_data::{Dataset, DatasetOptions, InnerDemo, MetaBatchSampler, Split};
use daml_pipeline::{build_learner, builtin_learners, dataset_shapes, CpuBackend, TrainConfig};
use daml_runner::{ensure_dataset, CellPlan, Experiment, ExperimentConfig};

/// One meta-training step of `plan`'s learner with the train settings `train` (the cell's
/// or a stage's) on a one-task dataset under `out`.
fn takes_a_step(
    plan: &CellPlan,
    train: &TrainConfig,
    out: &std::path::Path,
) -> Result<f64, String> {
    let mut data = plan.data.clone();
    // A robot inner demo is a second robot demo of the task.
    data.demos_per_task = match train.sampler.inner {
        InnerDemo::Robot => 2,
        InnerDemo::Human => 1,
    };
    data.train_tasks = Some(1);
    data.validation_tasks = Some(0);
    data.held_out_tasks = Some(0);
    let dir = ensure_dataset(out, &plan.scene, &data, false).map_err(|e| e.to_string())?;
    let dataset =
        Arc::new(Dataset::open(&dir, &DatasetOptions::default()).map_err(|e| e.to_string())?);
    let shapes = dataset_shapes(&dataset).map_err(|e| e.to_string())?;
    let mut train = train.clone();
    train.sampler.tasks_per_batch = 1;
    train.sampler.frames = 2;
    train.daml.inner_steps = 1;
    train.daml.task_threads = 1;
    let mut learner = build_learner(
        &train,
        Some(&shapes),
        &builtin_learners::<CpuBackend>(),
        &daml_losses::builtin_losses::<CpuBackend>(),
        &Default::default(),
    )
    .map_err(|e| e.to_string())?;
    let sampler =
        MetaBatchSampler::new(dataset, train.sampler.clone()).map_err(|e| e.to_string())?;
    let batch = sampler.sample(Split::Train, 0).map_err(|e| e.to_string())?;
    let stats = learner.meta_train_step(&batch).map_err(|e| e.to_string())?;
    Ok(stats.meta_loss)
}

/// Every preset of experiment `E`: every implemented cell's training run takes a step (the
/// columns of one run are one run, so each run is stepped once).
fn every_cell_of<E: Experiment>() {
    let out = tempfile::tempdir().unwrap();
    for (preset, _) in E::PRESETS {
        let config = ExperimentConfig::<E>::preset(preset).unwrap();
        let plans = config
            .plan(preset)
            .unwrap_or_else(|e| panic!("{} {preset}: {e}", E::ID));
        assert!(!plans.is_empty(), "{} {preset}: no cells", E::ID);
        let mut stepped = BTreeSet::new();
        for plan in plans.iter().filter(|p| p.implemented) {
            if !stepped.insert(plan.run_name()) {
                continue;
            }
            let stages = plan
                .stages
                .iter()
                .map(|s| (format!(", stage {}", s.key), &s.train));
            for (stage, train) in std::iter::once((String::new(), &plan.train)).chain(stages) {
                let loss = takes_a_step(plan, train, out.path())
                    .unwrap_or_else(|e| panic!("{} {preset} {}{stage}: {e}", E::ID, plan.name()));
                assert!(
                    loss.is_finite(),
                    "{} {preset} {}{stage}: loss {loss}",
                    E::ID,
                    plan.name()
                );
            }
        }
        eprintln!(
            "{} {preset}: {} training runs took a step",
            E::ID,
            stepped.len()
        );
    }
}

#[test]
fn every_table1_cell_of_every_preset_takes_a_step() {
    every_cell_of::<table1::Table1Experiment>();
}

#[test]
fn every_table2_cell_of_every_preset_takes_a_step() {
    every_cell_of::<table2::Table2Experiment>();
}

#[test]
fn every_sawyer_cell_of_every_preset_takes_a_step() {
    every_cell_of::<sawyer::SawyerExperiment>();
}

#[test]
fn every_table3_cell_of_every_preset_takes_a_step() {
    every_cell_of::<table3::Table3Experiment>();
}

/// The presets of `paper_repro all --preset P` (smoke, cpu, paper) are shipped by every
/// table, so `all` with any of them plans every table (each preset's plan is checked above).
#[test]
fn every_table_ships_the_presets_that_all_runs() {
    fn presets<E: Experiment>() -> (&'static str, Vec<&'static str>) {
        (E::ID, E::PRESETS.iter().map(|(name, _)| *name).collect())
    }
    for (id, names) in [
        presets::<table1::Table1Experiment>(),
        presets::<table2::Table2Experiment>(),
        presets::<sawyer::SawyerExperiment>(),
        presets::<table3::Table3Experiment>(),
    ] {
        for preset in ["smoke", "cpu", "paper"] {
            assert!(
                names.contains(&preset),
                "{id} lacks preset {preset}: {names:?}"
            );
        }
    }
}
