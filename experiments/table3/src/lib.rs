//! Table 3 of the DAML paper as an experiment: one-shot success rate of simulated 7-DoF
//! pushing *without domain shift*, each learner conditioned on one robot demo of a held-out
//! task shown as a video (no actions). It isolates the temporal adaptation loss: MIL with a
//! learned linear loss against MIL with the learned temporal loss (DAML's), beside the LSTM
//! and contextual baselines.
//!
//! What is Table 3's lives here: its presets (`presets/{smoke,cpu,paper}.toml`, embedded in
//! the crate), its scene, the paper's numbers and the table's caption ([`Table3Experiment`]).
//! Everything else is the experiment runner's (`daml_runner`): [`run`] writes
//! `OUT/table3.json` and `OUT/table3.md`.
//!
//! How the paper's setting maps onto the simulator (`daml_sim`), and the choices made where
//! the paper leaves it open:
//!
//! * **The scene** (`sim-push`, `daml_sim::scenes::SimPush`): the paper uses MIL's MuJoCo
//!   pushing environment, a torque-controlled 7-DoF arm. Here a 7-DoF arm commanded by joint
//!   velocities (the simulator has no torque control), pushing the target onto a fixed goal
//!   (`SIM_PUSH_GOAL`) amid one distractor, from randomised positions, shapes, sizes and
//!   textures; 100-step episodes. The robot state is the paper's: 7 joint angles, 7 joint
//!   velocities and the end effector (its 3 gripper points, 9-D): 23-D. The demos are the
//!   simulator's scripted expert (the paper's were from a reinforcement-learned policy).
//! * **Success**: the target's centre within `sqrt(0.017)` m of the goal (planar) for at
//!   least 10 of the 100 steps (`SIM_PUSH_GOAL_SQ`, `SIM_PUSH_GOAL_STEPS`), the paper's rule.
//!   A failure is a *misidentified task* when the distractor moved more than 3 cm and more
//!   than the target; the object chosen first is the first moved 3 cm
//!   (`SIM_PUSH_CHOSEN_DISPLACEMENT`, the same distance; Table 1's pushing uses 1 cm). The
//!   scripted expert chooses the target first in 14 of 16 of its own held-out episodes: in
//!   the other two its arm hits the distractor on the way down behind the target. It also
//!   pushes the target on past the goal once it has crossed the goal region (success is
//!   counted while it is inside), so the demos end with the target beyond the goal.
//! * **Objects**: 105 training meshes and 11 held-out ones with held-out textures (the
//!   paper's counts). The paper evaluates 74 tasks x 6 trials = 444: the paper preset
//!   evaluates each held-out mesh with 7 draws of the held-out textures, the first 74 of
//!   those 77 tasks, x 6 trials (`eval.texture_draws`, `eval.max_tasks`); the cpu preset the
//!   11 held-out tasks x 6 trials (66 per condition).
//! * **Conditioning** (`[eval] domain = "robot"`, `daml_pipeline::eval`): the demo of a
//!   held-out task is a robot demo recorded by the expert, given to the learner through
//!   `MetaLearner::adapt_on_robot_demo`. Learners that adapt on videos (the baselines, MIL
//!   with the linear or temporal loss) see its frames only, the paper's "video
//!   demonstrations"; the robot state of the inner step is zero, as for a video.
//! * **Meta-training**: the inner demo is a second robot demo of the task (`[train.sampler]
//!   inner = "robot"`; the paper's "2 different robot demonstrations for each sampled
//!   task"), seen as a video by the video-only rows.
//! * **Rows**: the paper's four, with the keys of Table 1's (`daml-linear`,
//!   `daml-temporal`: the learner is DAML's, conditioned here on a robot video, which is
//!   what the paper calls MIL with a learned loss), the LSTM row being the `da-lstm` learner
//!   on robot videos. A fifth row, not in the paper, is MIL as published: behavioural cloning
//!   on the demo's *actions* in the inner step (`loss = "bc"`, with a zero robot state,
//!   `zero_inner_state`, which made MIL identify the task in issue 9's pushing runs). It is a
//!   reference for what the video-only rows give up and has no paper number.
//! * **Controls**: every cell is also evaluated `unadapted` (no demo), `shuffled` (the
//!   mirrored task's robot demo: the same two objects with roles and textures swapped) and
//!   `oracle`, which here is a second robot demo of the task (there is no domain shift for it
//!   to take away), from the same placements.
//! * **Model selection**: sim-push has no validation objects, so every preset evaluates the
//!   last checkpoint.
//! * **The temporal loss**: the paper's sim-push loss has two layers of 64 `10x1` filters;
//!   the presets keep the temporal loss's default (32, 32 and a `1x1` layer of 16, as in the
//!   other tables), because a row's loss options would also reach the linear row through the
//!   shared `[train.daml.loss]` table.

use daml_runner::{DataDomain, Experiment, ExperimentConfig, Table};

pub use daml_runner::{
    ensure_dataset, run, run_on, run_with, run_with_losses, CellPlan, CellResult, DataConfig,
    Result, RowConfig, RunOptions, RunnerError, SceneOverrides,
};

/// The presets shipped with the crate.
pub const PRESETS: [(&str, &str); 3] = [
    ("smoke", include_str!("../presets/smoke.toml")),
    ("cpu", include_str!("../presets/cpu.toml")),
    ("paper", include_str!("../presets/paper.toml")),
];

/// The one scene of Table 3.
pub const SCENES: [&str; 1] = ["sim-push"];

/// The paper's Table 3 (simulated pushing, no domain shift), in percent, by row key. The
/// reference row `daml-bc` (MIL with actions) is not in the paper.
pub const PAPER_TABLE3: [(&str, f64); 4] = [
    ("lstm", 34.23),
    ("contextual", 56.98),
    ("daml-linear", 66.44),
    ("daml-temporal", 80.63),
];

/// The paper's evaluation: 74 tasks x 6 trials.
pub const PAPER_TRIALS: u32 = 444;

/// The paper's success rate for a row (the one column is `sim-push`), in percent.
pub fn paper_number(row_key: &str, column: &str) -> Option<f64> {
    if column != SCENES[0] {
        return None;
    }
    PAPER_TABLE3
        .iter()
        .find(|(k, _)| *k == row_key)
        .map(|(_, v)| *v)
}

/// Table 3 for the runner: presets, scene, paper numbers and caption.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Table3Experiment;

impl Experiment for Table3Experiment {
    const ID: &'static str = "table3";
    const NAME: &'static str = "Table 3";
    const PRESETS: &'static [(&'static str, &'static str)] = &PRESETS;
    const SCENES: &'static [&'static str] = &SCENES;

    fn paper_number(row_key: &str, column: &str) -> Option<f64> {
        paper_number(row_key, column)
    }

    fn caption(preset: &str, seed: u64) -> String {
        format!(
            "Table 3 (preset `{preset}`, seed {seed}): one-shot success rate of simulated 7-DoF pushing (sim-push) on held-out meshes and textures, conditioned on one robot demo as a video (no domain shift; the bc row also reads its actions); measured (paper, of {PAPER_TRIALS} trials)"
        )
    }

    fn caption_domain() -> DataDomain {
        DataDomain::Robot
    }
}

/// A Table 3 preset.
pub type Table3Config = ExperimentConfig<Table3Experiment>;

/// A finished (or partly finished) Table 3.
pub type Table3 = Table<Table3Experiment>;

#[cfg(test)]
mod tests {
    use super::*;
    use daml_data::InnerDemo;
    use daml_nn::PolicyConfig;

    #[test]
    fn every_preset_resolves_one_sim_push_cell_per_row_conditioned_on_a_robot_demo() {
        for (name, _) in PRESETS {
            let c = Table3Config::preset(name).unwrap();
            let plans = c.plan(name).unwrap();
            let rows: Vec<&str> = plans.iter().map(|p| p.row.key.as_str()).collect();
            assert_eq!(
                rows,
                [
                    "lstm",
                    "contextual",
                    "daml-linear",
                    "daml-temporal",
                    "daml-bc"
                ],
                "{name}"
            );
            for p in &plans {
                assert_eq!(p.scene, "sim-push", "{name}");
                assert!(p.implemented, "{name} {}", p.row.key);
                assert!(p.data.human_domains.is_empty(), "{name}");
                assert!(p.data.demos_per_task >= 2, "{name}: inner and outer demo");
                assert_eq!(p.train.sampler.inner, InnerDemo::Robot, "{name}");
                assert!(p.train.daml.zero_inner_state, "{name}");
                assert_eq!(p.eval.domain, DataDomain::Robot, "{name}");
                assert_eq!(p.eval.checkpoint, "last", "{name}: no validation objects");
                assert_eq!(p.train.seed, c.seed);
            }
            let losses: Vec<&str> = plans
                .iter()
                .filter(|p| p.row.learner == "daml")
                .map(|p| p.train.daml.loss.name.as_str())
                .collect();
            assert_eq!(losses, ["linear", "temporal", "bc"], "{name}");
        }
    }

    #[test]
    fn the_paper_preset_has_the_papers_sizes_and_network() {
        let plans = Table3Config::preset("paper")
            .unwrap()
            .plan("paper")
            .unwrap();
        let p = &plans[3];
        assert_eq!((p.data.width, p.data.height), (125, 125));
        assert_eq!(p.train.iterations, 30_000);
        assert_eq!(p.train.sampler.tasks_per_batch, 15);
        assert_eq!(p.train.daml.inner_steps, 1);
        assert_eq!(p.train.daml.inner_lr, 0.01);
        assert_eq!(p.train.daml.inner_grad_clip, Some(20.0));
        assert_eq!(p.eval.trials, 6);
        // 74 tasks: 7 draws of the held-out textures per held-out mesh, the first 74.
        assert_eq!(p.eval.max_tasks, Some(74));
        assert_eq!(p.eval.texture_draws, 7);
        // The network is daml-nn's sim-push one, up to the sizes fitted to the data.
        let paper = PolicyConfig::paper("sim-push").unwrap();
        let mut policy = p.train.daml.policy.clone();
        policy.image_height = paper.image_height;
        policy.image_width = paper.image_width;
        policy.state_dim = paper.state_dim;
        policy.action_dim = paper.action_dim;
        policy.gripper = paper.gripper;
        policy.depth = paper.depth;
        assert_eq!(policy, paper);
    }

    #[test]
    fn the_paper_numbers_are_there() {
        assert_eq!(paper_number("lstm", "sim-push"), Some(34.23));
        assert_eq!(paper_number("contextual", "sim-push"), Some(56.98));
        assert_eq!(paper_number("daml-linear", "sim-push"), Some(66.44));
        assert_eq!(paper_number("daml-temporal", "sim-push"), Some(80.63));
        // The reference row is not in the paper.
        assert_eq!(paper_number("daml-bc", "sim-push"), None);
        assert_eq!(paper_number("daml-temporal", "pushing"), None);
        let caption = Table3Experiment::caption("cpu", 0);
        assert!(
            caption.starts_with("Table 3 (preset `cpu`, seed 0)"),
            "{caption}"
        );
    }
}
