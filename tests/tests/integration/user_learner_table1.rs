//! A user-written learner, defined outside the workspace's learner crate, registered in one
//! line and run through Table 1 (data, meta-training with checkpoints and model selection,
//! export, closed-loop evaluation with its controls) without touching the pipeline.
//!
//! The learner is deliberately simple and backend-free: it predicts the running mean of the
//! robot demos' actions and ignores the video (a "no imitation" floor), so the test checks
//! the plugin mechanism, not learning.

use daml_core::{
    state_from_json, state_to_json, Action, AdaptedPolicy, CoreError, DataShapes, HumanDemo, Init,
    MetaBatch, MetaLearner, MetaStepStats, ParamSpec, ParamValues,
};
use daml_learners::{LearnerError, LearnerSpec};
use daml_pipeline::{builtin_learners, CpuBackend};
use serde::{Deserialize, Serialize};
use table1::{RowConfig, RunOptions, Table1Config};

/// Options of the mean-action learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct MeanActionOptions {
    /// Step of the running mean towards each batch's mean action (default 0.5).
    step: f32,
    /// The data shapes it was fitted to (filled in by the constructor).
    shapes: Option<DataShapes>,
}

impl Default for MeanActionOptions {
    fn default() -> Self {
        MeanActionOptions {
            step: 0.5,
            shapes: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct MeanActionState {
    mean: Vec<f32>,
    steps: u64,
}

struct MeanAction {
    options: MeanActionOptions,
    shapes: DataShapes,
    state: MeanActionState,
}

impl MeanAction {
    /// Mean action of a batch's robot demos and the mean squared error of `self.mean` on them.
    fn batch_stats(&self, batch: &MetaBatch) -> daml_core::Result<(Vec<f32>, f64)> {
        batch.validate()?;
        let dim = self.shapes.action_dim;
        let (mut sum, mut sq, mut n) = (vec![0.0f64; dim], 0.0f64, 0usize);
        for task in &batch.tasks {
            let a = &task.robot.actions;
            if a.dim != dim {
                return Err(CoreError::shape("robot action dim", dim, a.dim));
            }
            for row in a.data.chunks(dim) {
                for (k, v) in row.iter().enumerate() {
                    sum[k] += f64::from(*v);
                    sq += (f64::from(*v) - f64::from(self.state.mean[k])).powi(2);
                }
                n += 1;
            }
        }
        let n = n.max(1) as f64;
        Ok((sum.iter().map(|s| (s / n) as f32).collect(), sq / n))
    }
}

impl MetaLearner for MeanAction {
    fn name(&self) -> &str {
        "mean-action"
    }

    fn meta_train_step(&mut self, batch: &MetaBatch) -> daml_core::Result<MetaStepStats> {
        let (target, mse) = self.batch_stats(batch)?;
        let delta: Vec<f32> = target
            .iter()
            .zip(&self.state.mean)
            .map(|(t, m)| self.options.step * (t - m))
            .collect();
        let norm = delta
            .iter()
            .map(|d| f64::from(*d).powi(2))
            .sum::<f64>()
            .sqrt();
        for (what, value) in [("action error", mse), ("update norm", norm)] {
            if !value.is_finite() {
                return Err(CoreError::NonFinite {
                    what: what.into(),
                    value,
                });
            }
        }
        for (m, d) in self.state.mean.iter_mut().zip(&delta) {
            *m += d;
        }
        self.state.steps += 1;
        Ok(MetaStepStats {
            meta_loss: mse,
            bc_loss: mse,
            grad_norm: Some(norm),
            ..Default::default()
        })
    }

    fn evaluate(&self, batch: &MetaBatch) -> daml_core::Result<MetaStepStats> {
        let (_, mse) = self.batch_stats(batch)?;
        Ok(MetaStepStats {
            meta_loss: mse,
            bc_loss: mse,
            ..Default::default()
        })
    }

    fn adapt(&self, demo: &HumanDemo) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        demo.validate()?;
        self.unadapted()
    }

    fn unadapted(&self) -> daml_core::Result<Box<dyn AdaptedPolicy>> {
        Ok(Box::new(ConstantPolicy {
            command: self.state.mean.clone(),
            gripper: self.shapes.gripper,
            steps: 0,
        }))
    }

    fn shapes(&self) -> DataShapes {
        self.shapes.clone()
    }

    fn options_json(&self) -> daml_core::Result<serde_json::Value> {
        state_to_json(&self.options)
    }

    fn state_json(&self) -> daml_core::Result<serde_json::Value> {
        state_to_json(&self.state)
    }

    fn load_state_json(&mut self, state: &serde_json::Value) -> daml_core::Result<()> {
        let state: MeanActionState = state_from_json(state, "mean-action state")?;
        if state.mean.len() != self.shapes.action_dim {
            return Err(CoreError::shape(
                "mean-action state",
                self.shapes.action_dim,
                state.mean.len(),
            ));
        }
        self.state = state;
        Ok(())
    }

    fn named_params(&self) -> daml_core::Result<ParamValues> {
        Ok(ParamValues {
            specs: vec![ParamSpec::new(
                "mean_action",
                &[self.shapes.action_dim],
                false,
                Init::Zeros,
            )],
            values: vec![self.state.mean.clone()],
        })
    }
}

/// Outputs the same command every step; counts its steps to show `reset` is called.
struct ConstantPolicy {
    command: Vec<f32>,
    gripper: bool,
    steps: usize,
}

impl AdaptedPolicy for ConstantPolicy {
    fn act(&mut self, _: &[f32], _: Option<&[f32]>, _: &[f32]) -> daml_core::Result<Action> {
        self.steps += 1;
        Ok(Action {
            command: self.command.clone(),
            gripper_close: self.gripper.then_some(self.steps > 1_000_000),
            poses: Vec::new(),
        })
    }

    fn reset(&mut self) {
        self.steps = 0;
    }
}

fn build_mean_action(
    spec: &LearnerSpec<'_, CpuBackend>,
) -> Result<Box<dyn MetaLearner>, LearnerError> {
    let mut options: MeanActionOptions = spec.parse("mean-action")?;
    if let Some(s) = spec.shapes {
        options.shapes = Some(s.clone());
    }
    let shapes = options.shapes.clone().ok_or_else(|| {
        LearnerError::Config("mean-action needs the data shapes (fit_policy_to_data)".into())
    })?;
    if !(options.step > 0.0 && options.step <= 1.0) {
        return Err(LearnerError::Config(format!(
            "mean-action: step must be in (0, 1], got {}",
            options.step
        )));
    }
    Ok(Box::new(MeanAction {
        state: MeanActionState {
            mean: vec![0.0; shapes.action_dim],
            steps: 0,
        },
        shapes,
        options,
    }))
}

fn config() -> Table1Config {
    let mut c = Table1Config::preset("smoke")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap();
    c.rows = vec![RowConfig {
        key: "mean-action".into(),
        label: "mean action".into(),
        learner: "mean-action".into(),
        loss: None,
        policy_from_daml: false,
        stages: Vec::new(),
    }];
    c
}

#[test]
fn a_user_learner_runs_through_table1() {
    let mut learners = builtin_learners::<CpuBackend>();
    learners
        .register(
            "mean-action",
            "user learner: the mean robot action",
            build_mean_action,
        )
        .unwrap();
    let losses = daml_losses::builtin_losses::<CpuBackend>();
    let out = tempfile::tempdir().unwrap();
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let config = config();
    let table = table1::run_with(&config, &options, &learners, &losses).unwrap();
    let cell = table.cell("pushing", "mean-action").expect("user cell");
    assert_eq!(cell.status, "measured");
    let n = cell.counts.unwrap();
    assert!(n.episodes > 0);
    assert_eq!(cell.controls.len(), 4, "{:?}", cell.controls.keys());
    let run = out.path().join(cell.run_dir.as_ref().unwrap());
    for f in [
        "checkpoint.json",
        "best.json",
        "policy.safetensors",
        "eval/summary.json",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    // The checkpoint holds the learner's own state and resolved options.
    let ckpt = daml_pipeline::read_checkpoint(&run.join("checkpoint.json")).unwrap();
    let state: MeanActionState = serde_json::from_value(ckpt.learner.clone()).unwrap();
    assert_eq!(state.steps, ckpt.iteration);
    assert!(ckpt.config.learner_options["mean-action"]["shapes"].is_object());
    assert!(table.markdown().contains("mean action"));
    // A second call reuses the finished cell.
    let again = table1::run_with(&config, &options, &learners, &losses).unwrap();
    assert_eq!(again, table);

    // A misspelt option is refused before anything runs, naming the option.
    let mut bad = config.clone();
    let mut opts = toml::Table::new();
    opts.insert("stepp".into(), toml::Value::Float(0.1));
    let mut by_name = toml::Table::new();
    by_name.insert("mean-action".into(), opts.into());
    bad.train.insert("learner_options".into(), by_name.into());
    let bad_out = tempfile::tempdir().unwrap();
    let e = table1::run_with(
        &bad,
        &RunOptions {
            out: bad_out.path().to_path_buf(),
            progress: false,
            jobs: 1,
        },
        &learners,
        &losses,
    )
    .unwrap_err();
    assert!(format!("{e:#}").contains("stepp"), "{e:#}");

    // Without the registration the row is listed as not implemented.
    let plain = tempfile::tempdir().unwrap();
    let t = table1::run(
        &config,
        &RunOptions {
            out: plain.path().to_path_buf(),
            progress: false,
            jobs: 1,
        },
    )
    .unwrap();
    assert_eq!(
        t.cell("pushing", "mean-action").unwrap().status,
        "not-implemented"
    );
}
