//! The Sawyer experiment of the DAML paper (section "Sawyer Experiments", appendix "Sawyer
//! Robot Experiments") as an experiment: one-shot success rate of Sawyer placing from one
//! human demo, meta-trained on *kinesthetic* robot demos, on 18 held-out objects x 3 trials
//! (the paper: 77.8 %, DAML with the temporal loss only).
//!
//! What is the Sawyer experiment's lives here: its presets (`presets/{smoke,cpu,paper}.toml`,
//! embedded in the crate), its scene, the paper's number and the table's caption
//! ([`SawyerExperiment`]). Everything else is the experiment runner's (`daml_runner`):
//! [`run`] writes `OUT/sawyer.json` and `OUT/sawyer.md`.
//!
//! How the paper's setting maps onto the simulator (`daml_sim`), and the choices made where
//! the paper leaves it open:
//!
//! * **Robot and demos** (`[data] robot = "sawyer"`): the Sawyer arm and its own camera
//!   (`daml_sim::robot_profile("sawyer")`). Its robot demos are kinesthetic
//!   (`daml_sim::RobotDemoKind::Kinesthetic`): the scripted expert moves the arm while a
//!   training demonstrator's hand, drawn in the images, holds its wrist, so the robot demos
//!   show a human as the paper's do. Their action is the commanded end-effector pose, recorded
//!   as the 9-D gripper points the arm reaches at the end of the step; they also record the
//!   gripper command, and the final pose of the episode. The human demos are filmed from the
//!   robot's view (`human-same-view` with the Sawyer's camera), as many as robot demos.
//! * **Objects**: the Sawyer placing library (`daml_sim::ObjectSet::SawyerPlacing`, chosen
//!   by the simulator for kinesthetic demos): 100 training, 20 validation (the paper's "held
//!   out validation set of 20 objects") and 18 held-out objects, a task per target
//!   container, with two distractor containers and a held item as in Table 1's placing.
//! * **Learner**: DAML with the temporal loss (the paper evaluates only its method here);
//!   `paper_repro sawyer --loss linear` runs another loss instead. The outer loss is the
//!   squared error on the pose action (`action_head = regression, mse`), with the auxiliary
//!   `final` pose head the test protocol needs, and a gripper head (fitted from the data).
//! * **Colour augmentation** (`train.sampler.augmentation`): noise uniform in [-0.3, 0.3]
//!   added to hue (in turns, as TensorFlow's `adjust_hue`), saturation and value of the
//!   training images, one draw per task applied to both its demos (`daml_data::augment`);
//!   evaluation images are not modified, as in the paper.
//! * **Test protocol** (`daml_sim::pose_control`, `[eval] pose_control`): the policy's first
//!   prediction of the final pose (from the first frame) is reached with the item held (1 cm,
//!   0.1 rad, at most 20 steps), the predicted pose actions are then followed, each turned
//!   into the twist that moves the tool there in one step within the speed limits, until the
//!   gripper head opens (at most 15 steps), then the gripper opens and the arm holds still
//!   while the item drops. The appendix says "continuous end-effector velocities" for the
//!   follow stage: the pose the policy commands for the next step, less the current one, over
//!   the control step, is that velocity. Episodes are placing's 40 steps.
//! * **Success**: placing's own criterion (the item at rest inside the target container); the
//!   failures are split by the container chosen first (task identification) or not
//!   (control).
//! * **Controls**: as in Tables 1 and 2, every task is also evaluated `unadapted` (no demo),
//!   `shuffled` (the human demo of the mirrored task: target and first distractor container
//!   swapped) and `oracle` (a kinesthetic robot demo of the task, the guiding hand visible),
//!   from the same placements. The paper has none of them.
//! * **Trials**: 18 held-out objects x 3 trials = 54 episodes, the paper's; its 77.8 % is
//!   42 of 54.
//! * **Paper preset**: the appendix's sizes (100 x 100, the placing architecture, 8 tasks a
//!   meta-batch, 60k iterations, inner step 0.005 clipped to 30, the 3 x 32 20x1 + 1x1
//!   temporal loss). It does not give the inner steps, frames per demo or demos per object:
//!   Table 1's paper preset's 5, 40 and 10.
//! * **CPU preset**: Table 1's cpu placing cell with the Sawyer's data, MSE head and
//!   augmentation, 3,000 iterations, closed-loop model selection on the 20 validation
//!   objects; its time estimate is in `presets/cpu.toml`.

use daml_runner::{Experiment, ExperimentConfig, Table};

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

/// The one scene of the Sawyer experiment.
pub const SCENES: [&str; 1] = ["placing"];

/// The paper's Sawyer result: `(row key, scene, success rate in percent)`.
pub const PAPER_SAWYER: [(&str, &str, f64); 1] = [("daml-temporal", "placing", 77.8)];

/// Trials of the paper's evaluation: 18 held-out objects x 3 trials.
pub const PAPER_TRIALS: u32 = 54;

/// The paper's success rate for a row and column, in percent.
pub fn paper_number(row_key: &str, column: &str) -> Option<f64> {
    PAPER_SAWYER
        .iter()
        .find(|(r, c, _)| *r == row_key && *c == column)
        .map(|(_, _, v)| *v)
}

/// The Sawyer experiment for the runner: presets, scene, paper number and caption.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SawyerExperiment;

impl Experiment for SawyerExperiment {
    const ID: &'static str = "sawyer";
    const NAME: &'static str = "Sawyer";
    const PRESETS: &'static [(&'static str, &'static str)] = &PRESETS;
    const SCENES: &'static [&'static str] = &SCENES;

    fn paper_number(row_key: &str, column: &str) -> Option<f64> {
        paper_number(row_key, column)
    }

    fn caption(preset: &str, seed: u64) -> String {
        format!(
            "Sawyer (preset `{preset}`, seed {seed}): one-shot success rate of Sawyer placing on held-out objects from one human demo filmed from the robot's view by a novel demonstrator, meta-trained on kinesthetic robot demos, pose actions under the appendix's protocol; measured (paper, {PAPER_TRIALS} trials)"
        )
    }
}

/// A Sawyer preset.
pub type SawyerConfig = ExperimentConfig<SawyerExperiment>;

/// A finished (or partly finished) Sawyer table.
pub type SawyerTable = Table<SawyerExperiment>;

#[cfg(test)]
mod tests {
    use super::*;
    use daml_data::Domain as DataDomain;
    use daml_nn::{ActionHeadConfig, AuxPose, PolicyConfig, RegressionLoss};

    fn plan(preset: &str) -> CellPlan {
        let plans = SawyerConfig::preset(preset).unwrap().plan(preset).unwrap();
        assert_eq!(plans.len(), 1, "{preset}: one cell");
        plans.into_iter().next().unwrap()
    }

    #[test]
    fn every_preset_resolves_one_sawyer_placing_cell() {
        for (name, _) in PRESETS {
            let p = plan(name);
            assert_eq!(p.scene, "placing", "{name}");
            assert_eq!(p.data.robot, "sawyer", "{name}");
            assert_eq!(p.data.human_domains, [DataDomain::HumanSameView], "{name}");
            assert_eq!(p.eval.domain, DataDomain::HumanSameView, "{name}");
            assert!(p.eval.controls, "{name}");
            assert!(p.implemented);
            assert_eq!(p.train.daml.loss.name, "temporal", "{name}");
            let policy = &p.train.daml.policy;
            assert_eq!(policy.aux_poses, [AuxPose::Final], "{name}");
            assert_eq!(
                policy.action_head,
                ActionHeadConfig::Regression {
                    loss: RegressionLoss::Mse
                },
                "{name}"
            );
            let aug = p.train.sampler.augmentation.expect("HSV augmentation");
            assert_eq!((aug.hue, aug.saturation, aug.value), (0.3, 0.3, 0.3));
        }
    }

    #[test]
    fn the_paper_preset_has_the_appendix_settings() {
        let p = plan("paper");
        assert_eq!((p.data.width, p.data.height), (100, 100));
        assert_eq!(p.train.iterations, 60_000);
        assert_eq!(p.train.sampler.tasks_per_batch, 8);
        assert_eq!(p.train.daml.inner_lr, 0.005);
        assert_eq!(p.train.daml.inner_grad_clip, Some(30.0));
        assert_eq!((p.eval.trials, p.eval.max_tasks), (3, None));
        // The paper's sawyer policy, up to what is fitted from the data.
        let mut paper = PolicyConfig::paper("sawyer").unwrap();
        let mut ours = p.train.daml.policy.clone();
        for c in [&mut paper, &mut ours] {
            (c.image_height, c.image_width, c.state_dim, c.action_dim) = (0, 0, 0, 0);
            (c.depth, c.gripper) = (false, false);
        }
        assert_eq!(ours, paper);
        let layers = &p.train.daml.loss.options["layers"];
        let kernels: Vec<u64> = (0..4)
            .map(|i| layers[i]["kernel"].as_u64().unwrap())
            .collect();
        assert_eq!(kernels, [20, 20, 20, 1]);
        assert!((0..3).all(|i| layers[i]["filters"] == 32));
    }

    #[test]
    fn the_cpu_preset_is_tables_cpu_placing_cell_on_sawyer_data() {
        let p = plan("cpu");
        assert_eq!((p.data.width, p.data.height), (64, 64));
        assert_eq!(p.train.iterations, 3000);
        assert_eq!(p.train.daml.task_threads, 2);
        assert_eq!(p.train.daml.inner_lr, 1.0);
        assert!(p.train.sampler.include_first_step && p.train.daml.aux_first_frame_only);
        assert_eq!((p.eval.trials, p.eval.checkpoint.as_str()), (3, "best"));
    }

    #[test]
    fn the_paper_number_is_there() {
        assert_eq!(paper_number("daml-temporal", "placing"), Some(77.8));
        assert_eq!(paper_number("daml-linear", "placing"), None);
        assert_eq!(paper_number("daml-temporal", "pushing"), None);
        // 77.8 % is 42 of the paper's 54 trials.
        assert!((100.0 * 42.0 / f64::from(PAPER_TRIALS) - 77.8).abs() < 0.05);
        let caption = SawyerExperiment::caption("cpu", 0);
        assert!(
            caption.starts_with("Sawyer (preset `cpu`, seed 0)"),
            "{caption}"
        );
    }
}
