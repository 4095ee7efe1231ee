//! Table 1 of the DAML paper as an experiment: one-shot success rate of PR2 placing, pushing
//! and pick-and-place (RGB-D) from one human demo filmed from the robot's view, on held-out
//! objects and a novel demonstrator.
//!
//! What is Table 1's lives here: its presets (`presets/{smoke,quick,cpu,paper}.toml`,
//! embedded in the crate: the scenes, the rows (learners and adaptation losses), the dataset
//! sizes, the meta-training settings and the evaluation protocol), its scenes in the paper's
//! column order, the paper's numbers and the table's caption ([`Table1Experiment`]). Config
//! resolution, the caches, meta-training and evaluation of every cell, `--jobs` and the
//! markdown table are the experiment runner's (`daml_runner`, whose functions and types are
//! re-exported here): [`run`] writes `OUT/table1.json` and `OUT/table1.md`.

use daml_runner::{Experiment, ExperimentConfig, Table};

pub use daml_runner::{
    ensure_dataset, run, run_on, run_with, run_with_losses, CellPlan, CellResult, DataConfig,
    Result, RowConfig, RunOptions, RunnerError, SceneOverrides,
};

/// The presets shipped with the crate.
pub const PRESETS: [(&str, &str); 4] = [
    ("smoke", include_str!("../presets/smoke.toml")),
    ("quick", include_str!("../presets/quick.toml")),
    ("cpu", include_str!("../presets/cpu.toml")),
    ("paper", include_str!("../presets/paper.toml")),
];

/// The scenes of Table 1, in the paper's column order.
pub const SCENES: [&str; 3] = ["placing", "pushing", "pick-place"];

/// The paper's Table 1, in percent: `(row key, [placing, pushing, pick-and-place])`.
pub const PAPER_TABLE1: [(&str, [f64; 3]); 4] = [
    ("da-lstm", [33.3, 33.3, 5.6]),
    ("contextual", [36.1, 16.7, 16.7]),
    ("daml-linear", [76.7, 27.8, 11.1]),
    ("daml-temporal", [93.8, 88.9, 80.0]),
];

/// The paper's number for a row and scene, in percent.
pub fn paper_number(row_key: &str, scene: &str) -> Option<f64> {
    let col = SCENES.iter().position(|s| *s == scene)?;
    PAPER_TABLE1
        .iter()
        .find(|(k, _)| *k == row_key)
        .map(|(_, v)| v[col])
}

/// Table 1 for the runner: presets, scenes, paper numbers and caption.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Table1Experiment;

impl Experiment for Table1Experiment {
    const ID: &'static str = "table1";
    const NAME: &'static str = "Table 1";
    const PRESETS: &'static [(&'static str, &'static str)] = &PRESETS;
    const SCENES: &'static [&'static str] = &SCENES;

    fn paper_number(row_key: &str, scene: &str) -> Option<f64> {
        paper_number(row_key, scene)
    }

    fn caption(preset: &str, seed: u64) -> String {
        format!(
            "Table 1 (preset `{preset}`, seed {seed}): one-shot success rate on held-out objects, human demo from the robot's view; measured (paper)"
        )
    }
}

/// A Table 1 preset.
pub type Table1Config = ExperimentConfig<Table1Experiment>;

/// A finished (or partly finished) Table 1.
pub type Table1 = Table<Table1Experiment>;

#[cfg(test)]
mod tests {
    use super::*;
    use daml_sim::TrainingTasks;

    #[test]
    fn every_preset_resolves_every_cell() {
        for (name, _) in PRESETS {
            let c = Table1Config::preset(name).unwrap();
            let plans = c.plan(name).unwrap();
            assert_eq!(plans.len(), c.scenes.len() * c.rows.len(), "{name}");
            for p in plans.iter().filter(|p| p.implemented) {
                assert_eq!(p.train.seed, c.seed);
                assert!(p.train.daml.loss.name == "temporal" || p.train.daml.loss.name == "linear");
            }
        }
    }

    #[test]
    fn baseline_rows_share_the_scenes_daml_policy() {
        for preset in ["smoke", "cpu", "paper"] {
            let c = Table1Config::preset(preset).unwrap();
            let plans = c.plan(preset).unwrap();
            for scene in &c.scenes {
                let cell = |key: &str| {
                    plans
                        .iter()
                        .find(|p| &p.scene == scene && p.row.key == key)
                        .unwrap()
                };
                let daml = &cell("daml-temporal").train.daml.policy;
                for key in ["contextual", "da-lstm"] {
                    let plan = cell(key);
                    assert!(plan.implemented, "{preset} {scene} {key}");
                    assert_eq!(plan.train.learner, key);
                    let options = &plan.train.learner_options[key];
                    let policy: daml_nn::PolicyConfig =
                        serde_json::from_value(options["policy"].clone()).unwrap();
                    assert_eq!(&policy, daml, "{preset} {scene} {key}");
                }
            }
        }
        // The scene overrides reach the baselines, and a preset's own policy fields win.
        let text = include_str!("../presets/cpu.toml").replace(
            "[train.learner_options.da-lstm]",
            "[train.learner_options.da-lstm.policy]\nsoft_argmax_scale = 2.0\n\n[train.learner_options.da-lstm]",
        );
        let plans = Table1Config::parse(&text, "t.toml")
            .unwrap()
            .plan("t")
            .unwrap();
        let lstm = |scene: &str| {
            let p = plans
                .iter()
                .find(|p| p.scene == scene && p.row.key == "da-lstm")
                .unwrap();
            p.train.learner_options["da-lstm"].clone()
        };
        assert_eq!(
            lstm("placing")["policy"]["aux_poses"],
            serde_json::json!(["final"])
        );
        assert_eq!(
            lstm("pushing")["policy"]["aux_poses"],
            serde_json::json!(["contact"])
        );
        assert_eq!(lstm("pushing")["policy"]["soft_argmax_scale"], 2.0);
        assert_eq!(lstm("pushing")["lstm_hidden"], 512);
        // DAML rows are untouched (their cells' fingerprints stay valid).
        assert!(plans
            .iter()
            .filter(|p| p.row.learner == "daml")
            .all(|p| p.train.learner_options.is_empty()));
    }

    #[test]
    fn the_quick_cell_is_the_cpu_pushing_temporal_cell_shortened_on_two_cores() {
        let cell = |preset: &str| {
            Table1Config::preset(preset)
                .unwrap()
                .plan(preset)
                .unwrap()
                .into_iter()
                .find(|p| p.scene == "pushing" && p.row.key == "daml-temporal")
                .unwrap()
        };
        // The cpu cell with 3,000 iterations instead of 4,000, the meta-batch in two parts
        // (README: the quick preset fits in 15 minutes on 2 cores) and mutually exclusive
        // training tasks; nothing else differs.
        let quick = cell("quick");
        let mut cpu = cell("cpu");
        assert_ne!(quick, cpu);
        assert_eq!(
            (
                quick.train.iterations,
                quick.train.daml.task_threads,
                quick.data.training_tasks
            ),
            (3000, 2, TrainingTasks::RoleRotations)
        );
        cpu.train.iterations = 3000;
        cpu.train.daml.task_threads = 2;
        cpu.data.training_tasks = TrainingTasks::RoleRotations;
        assert_eq!(quick, cpu);
    }

    #[test]
    fn scene_overrides_and_loss_swap_apply() {
        let c = Table1Config::preset("cpu").unwrap();
        let plans = c.plan("cpu").unwrap();
        let placing = plans
            .iter()
            .find(|p| p.scene == "placing" && p.implemented)
            .unwrap();
        let pushing = plans
            .iter()
            .find(|p| p.scene == "pushing" && p.implemented)
            .unwrap();
        assert_ne!(placing.train.daml.inner_lr, pushing.train.daml.inner_lr);
        let swapped = c.with_loss("bc");
        let plans = swapped.plan("swapped").unwrap();
        assert!(plans
            .iter()
            .filter(|p| p.implemented && p.row.learner == "daml")
            .all(|p| p.train.daml.loss.name == "bc" && p.row.key == "daml-bc"));
    }

    #[test]
    fn bad_presets_name_the_problem() {
        let base = include_str!("../presets/smoke.toml");
        let typo = base.replace("iterations =", "iteratons =");
        let e = format!("{:#}", Table1Config::parse(&typo, "typo.toml").unwrap_err());
        assert!(e.contains("typo.toml") && e.contains("iteratons"), "{e}");
        let bad_scene = base.replace("\"pushing\"", "\"juggling\"");
        let e = format!(
            "{:#}",
            Table1Config::parse(&bad_scene, "s.toml").unwrap_err()
        );
        assert!(e.contains("juggling"), "{e}");
    }
}
