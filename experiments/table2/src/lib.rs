//! Table 2 of the DAML paper as an experiment: one-shot success rate of PR2 pushing from one
//! human demo filmed in *another room* (large domain shift), on held-out objects with a
//! novel demonstrator, with the human demo on a background seen in meta-training and on two
//! novel backgrounds; beside it the paper's breakdown of the failures into task
//! identification and control.
//!
//! What is Table 2's lives here: its presets (`presets/{smoke,cpu,paper}.toml`, embedded in
//! the crate), its scene, the paper's numbers (success rates and failure split) and the
//! table's caption ([`Table2Experiment`]). Everything else is the experiment runner's
//! (`daml_runner`): [`run`] writes `OUT/table2.json` and `OUT/table2.md`.
//!
//! **Three columns, one model.** The table's columns are not scenes but three evaluations of
//! one trained model (the runner's `[[columns]]`: a key, a label, the scene and eval
//! overrides). Columns may override only evaluation settings, so the three cells of a row
//! share their dataset and their meta-training run (`OUT/runs/pushing__<row>`, trained once);
//! each is evaluated into `OUT/runs/pushing__<row>/eval-<column>` and recorded in
//! `OUT/cells/<column>__<row>.json`.
//!
//! How the paper's setting maps onto the simulator (`daml_sim`), and the choices made where
//! the paper leaves it open:
//!
//! * **The other room** (`human-other-room`, `[data] human_domains`): the human demos are
//!   rendered from another camera pose in a room with one of 10 training backgrounds (table
//!   texture, wall, floor; background `1 + seed % 10` per demo, the paper's "randomly
//!   selected among 10 backgrounds"). The robot demos are Table 1's (the robot's own room and
//!   camera); the dataset has as many other-room human demos as robot demos, and no
//!   same-view ones.
//! * **Lighting noise**: the simulator already applies it to every other-room demo
//!   (`daml_sim::lighting` with `SimConfig::lighting_noise`, default 0.3: intensity, ambient
//!   level and colour scaled by `1 + u`, `u` uniform in `[-0.3, 0.3]`, direction jittered),
//!   drawn once per demo from its seed when the dataset is rendered, not redrawn at every
//!   meta-batch as the paper's augmentation is. The evaluation's other-room demos get it
//!   too (the paper does not say; its test videos were filmed under the room's own light).
//!   The sampler's colour augmentation (`train.sampler.augmentation`) is off, as in Table 1.
//! * **Backgrounds at evaluation** (`[eval] background`, `daml_pipeline::EvalBackground`):
//!   `seen` films each held-out task's demo on a training background chosen from the demo's
//!   seed (`1 + seed % 10`; the paper used one seen background for every task, here the 12
//!   tasks spread over the 10), `novel-1` and `novel-2` on the held-out backgrounds 11 and
//!   12. The objects and the demonstrator are novel in every column.
//! * **Held-out objects**: the pushing library's 12 held-out objects x 3 trials = 36 episodes
//!   per column. The paper's text says 12 novel objects x 3 trials, but its success rates
//!   and failure counts add up to 33 trials a column (27 + 1 + 5 = 33 for the seen
//!   background); the table prints its numbers as published.
//! * **Model selection** (cpu preset): closed-loop validation on the validation objects
//!   with other-room demos (`train.rollouts.domain`), which are on training backgrounds.
//! * **Rows**: the paper's Table 2 has DAML with the temporal loss only, and so do the
//!   presets; `paper_repro table2 --loss linear` runs a DAML row with another loss instead.
//! * **Controls**: as in Table 1, every column is also evaluated `unadapted` (no demo),
//!   `shuffled` (the mirrored task's other-room demo, on the column's background) and
//!   `oracle` (a robot demo), from the same placements. The paper has none of them.

use daml_runner::{DataDomain, Experiment, ExperimentConfig, Table};

pub use daml_runner::{
    ensure_dataset, run, run_on, run_with, run_with_losses, CellPlan, CellResult, ColumnConfig,
    DataConfig, Result, RowConfig, RunOptions, RunnerError, SceneOverrides,
};

/// The presets shipped with the crate.
pub const PRESETS: [(&str, &str); 3] = [
    ("smoke", include_str!("../presets/smoke.toml")),
    ("cpu", include_str!("../presets/cpu.toml")),
    ("paper", include_str!("../presets/paper.toml")),
];

/// The one scene of Table 2.
pub const SCENES: [&str; 1] = ["pushing"];

/// The columns of Table 2 (the presets' `[[columns]]` keys), in the paper's order.
pub const COLUMNS: [&str; 3] = ["seen-bg", "novel-bg-1", "novel-bg-2"];

/// The paper's Table 2, top: `(row key, [seen bg, novel bg 1, novel bg 2])` in percent.
pub const PAPER_TABLE2: [(&str, [f64; 3]); 1] = [("daml-temporal", [81.8, 66.7, 72.7])];

/// The paper's Table 2, bottom (failure analysis of DAML, temporal loss, out of 33 trials):
/// `[seen bg, novel bg 1, novel bg 2]` of (failures from task identification, failures from
/// control).
pub const PAPER_FAILURES: [(u32, u32); 3] = [(1, 5), (5, 6), (4, 5)];

/// Trials per column in the paper's table (its rates and failure counts add up to 33; its
/// text says 12 objects x 3 trials).
pub const PAPER_TRIALS: u32 = 33;

/// The paper's success rate for a row and column, in percent.
pub fn paper_number(row_key: &str, column: &str) -> Option<f64> {
    let col = COLUMNS.iter().position(|c| *c == column)?;
    PAPER_TABLE2
        .iter()
        .find(|(k, _)| *k == row_key)
        .map(|(_, v)| v[col])
}

/// The paper's failure split for a row and column: (task identification, control).
pub fn paper_failures(row_key: &str, column: &str) -> Option<(u32, u32)> {
    let col = COLUMNS.iter().position(|c| *c == column)?;
    (row_key == "daml-temporal").then(|| PAPER_FAILURES[col])
}

/// Table 2 for the runner: presets, scene, paper numbers and caption.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Table2Experiment;

impl Experiment for Table2Experiment {
    const ID: &'static str = "table2";
    const NAME: &'static str = "Table 2";
    const PRESETS: &'static [(&'static str, &'static str)] = &PRESETS;
    const SCENES: &'static [&'static str] = &SCENES;

    fn paper_number(row_key: &str, column: &str) -> Option<f64> {
        paper_number(row_key, column)
    }

    fn paper_failures(row_key: &str, column: &str) -> Option<(u32, u32)> {
        paper_failures(row_key, column)
    }

    fn caption(preset: &str, seed: u64) -> String {
        format!(
            "Table 2 (preset `{preset}`, seed {seed}): one-shot success rate of pushing on held-out objects, human demo filmed in another room (other camera, backgrounds, lighting) by a novel demonstrator, on a seen and on two novel backgrounds; one model, three evaluations; measured (paper, out of {PAPER_TRIALS} trials)"
        )
    }

    fn caption_domain() -> DataDomain {
        DataDomain::HumanOtherRoom
    }
}

/// A Table 2 preset.
pub type Table2Config = ExperimentConfig<Table2Experiment>;

/// A finished (or partly finished) Table 2.
pub type Table2 = Table<Table2Experiment>;

#[cfg(test)]
mod tests {
    use super::*;
    use daml_pipeline::EvalBackground;
    use daml_sim::TrainingTasks;
    use std::collections::BTreeSet;

    #[test]
    fn every_preset_resolves_three_columns_of_one_run() {
        for (name, _) in PRESETS {
            let c = Table2Config::preset(name).unwrap();
            let plans = c.plan(name).unwrap();
            assert_eq!(plans.len(), COLUMNS.len() * c.rows.len(), "{name}");
            for row in &c.rows {
                let cells: Vec<&CellPlan> = plans.iter().filter(|p| p.row.key == row.key).collect();
                let columns: Vec<&str> = cells.iter().filter_map(|p| p.column.as_deref()).collect();
                assert_eq!(columns, COLUMNS, "{name}");
                // One dataset, one training run, three evaluations.
                let runs: BTreeSet<String> = cells
                    .iter()
                    .map(|p| p.run_fingerprint("ndarray").unwrap())
                    .collect();
                assert_eq!(runs.len(), 1, "{name}: {runs:?}");
                assert!(cells
                    .iter()
                    .all(|p| p.run_name() == "pushing__daml-temporal"));
                let cell_fps: BTreeSet<String> = cells
                    .iter()
                    .map(|p| daml_runner::fingerprint(p, "ndarray").unwrap())
                    .collect();
                assert_eq!(cell_fps.len(), 3, "{name}");
                let names: BTreeSet<String> = cells.iter().map(|p| p.name()).collect();
                assert_eq!(names.len(), 3, "{name}");
                let backgrounds: Vec<EvalBackground> =
                    cells.iter().map(|p| p.eval.background).collect();
                assert_eq!(
                    backgrounds,
                    [
                        EvalBackground::Seen,
                        EvalBackground::Novel1,
                        EvalBackground::Novel2
                    ],
                    "{name}"
                );
                for p in &cells {
                    assert_eq!(p.scene, "pushing");
                    assert_eq!(p.data.human_domains, [DataDomain::HumanOtherRoom], "{name}");
                    assert_eq!(p.eval.domain, DataDomain::HumanOtherRoom, "{name}");
                    assert_eq!(p.train.seed, c.seed);
                    assert_eq!(p.train.daml.loss.name, "temporal");
                    assert!(p.implemented);
                }
            }
        }
    }

    #[test]
    fn the_cpu_run_is_table1s_cpu_pushing_cell_on_other_room_demos() {
        let t2 = Table2Config::preset("cpu").unwrap().plan("cpu").unwrap();
        let t2 = &t2[0];
        assert_eq!(t2.train.iterations, 4000);
        assert_eq!(t2.data.training_tasks, TrainingTasks::RoleRotations);
        assert_eq!(t2.train.rollouts.domain, DataDomain::HumanOtherRoom);
        assert_eq!(t2.train.daml.task_threads, 2);
        assert_eq!((t2.data.width, t2.data.height), (64, 64));
        assert_eq!((t2.eval.trials, t2.eval.checkpoint.as_str()), (3, "best"));
    }

    #[test]
    fn the_paper_numbers_and_failure_split_are_there() {
        assert_eq!(paper_number("daml-temporal", "seen-bg"), Some(81.8));
        assert_eq!(paper_number("daml-temporal", "novel-bg-1"), Some(66.7));
        assert_eq!(paper_number("daml-temporal", "novel-bg-2"), Some(72.7));
        assert_eq!(paper_number("daml-linear", "seen-bg"), None);
        assert_eq!(paper_number("daml-temporal", "pushing"), None);
        assert_eq!(paper_failures("daml-temporal", "seen-bg"), Some((1, 5)));
        assert_eq!(paper_failures("daml-temporal", "novel-bg-1"), Some((5, 6)));
        assert_eq!(paper_failures("daml-temporal", "novel-bg-2"), Some((4, 5)));
        // The paper's successes and failures add up to its 33 trials, and its rates are
        // those counts (27, 22, 24).
        for (i, (id, control)) in PAPER_FAILURES.iter().enumerate() {
            let success = PAPER_TRIALS - id - control;
            let rate = 100.0 * f64::from(success) / f64::from(PAPER_TRIALS);
            assert!((rate - PAPER_TABLE2[0].1[i]).abs() < 0.05, "{i}: {rate}");
        }
        let caption = Table2Experiment::caption("cpu", 0);
        assert!(
            caption.starts_with("Table 2 (preset `cpu`, seed 0)"),
            "{caption}"
        );
    }

    #[test]
    fn a_column_overriding_training_settings_is_refused() {
        let text = include_str!("../presets/smoke.toml").replace(
            "eval = { background = \"novel-2\" }",
            "eval = { background = \"novel-2\" }\ntrain = { iterations = 5 }",
        );
        let e = Table2Config::parse(&text, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml") && e.contains("train"), "{e}");
    }
}
