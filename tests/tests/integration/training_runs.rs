//! Meta-training runs end to end on a tiny random dataset: the files a run writes, resume
//! matching an uninterrupted run, determinism, the non-finite stop and the errors for bad
//! settings and checkpoints (`daml_pipeline::train` on the CPU backend).

use std::path::Path;

use daml_core::WarmStartParts;
use daml_data::{generate, GenerateConfig, RandomSource, RandomSourceConfig};
use daml_nn::ConvLayerConfig;
use daml_pipeline::train::TrainOptions;
use daml_pipeline::{
    read_checkpoint, read_metrics, train, Checkpoint, PipelineError, Result, TrainConfig,
    TrainReport, WarmStartConfig,
};

type B = daml_pipeline::CpuBackend;

fn dataset(dir: &Path) {
    let source = RandomSource::new(RandomSourceConfig {
        tasks: [4, 2, 0],
        height: 16,
        width: 16,
        min_frames: 8,
        max_frames: 10,
        ..Default::default()
    })
    .unwrap();
    let config = GenerateConfig {
        demos_per_task: 2,
        progress: false,
        ..Default::default()
    };
    let r = generate(&source, &config, dir).unwrap();
    assert!(r.failures.is_empty());
}

fn tiny(iterations: u64) -> TrainConfig {
    let mut c = TrainConfig {
        iterations,
        val_every: 2,
        val_batches: 1,
        checkpoint_every: 1,
        seed: 3,
        ..Default::default()
    };
    c.sampler.tasks_per_batch = 2;
    c.sampler.frames = 4;
    c.daml.policy.conv = vec![ConvLayerConfig {
        filters: 4,
        kernel: 3,
        stride: 2,
    }];
    c.daml.policy.hidden = vec![8];
    c.daml.policy.bias_transform_dim = 2;
    c
}

fn daml_state(c: &Checkpoint) -> daml_learners::DamlState {
    serde_json::from_value(c.learner.clone()).unwrap()
}

fn opts(resume: bool) -> TrainOptions {
    TrainOptions {
        resume,
        progress: false,
    }
}

fn run(c: &TrainConfig, data: &Path, out: &Path, resume: bool) -> Result<TrainReport> {
    train::<B>(
        c,
        data,
        out,
        opts(resume),
        &daml_learners::builtin_learners(),
        &daml_losses::builtin_losses(),
        &Default::default(),
    )
}

#[test]
fn resumed_run_matches_an_uninterrupted_one_and_writes_every_file() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    let straight = tmp.path().join("straight");
    let r = run(&tiny(4), &data, &straight, false).unwrap();
    assert_eq!(r.iterations_run, 4);
    for f in [
        "config.json",
        "metrics.jsonl",
        "checkpoint.json",
        "best.json",
        "learning_curve.png",
        "identification_curve.png",
        "policy.safetensors",
    ] {
        assert!(straight.join(f).exists(), "{f} missing");
    }
    // Every validation record measures task identification (2 validation tasks).
    let records = read_metrics(&straight.join("metrics.jsonl")).unwrap();
    let validations: Vec<_> = records.iter().filter(|r| r.split == "validation").collect();
    assert_eq!(validations.len(), 3, "iterations 0, 2 and 4");
    for v in validations {
        let id = v.identification.expect("identification measured");
        assert!((0.0..=1.0).contains(&id.accuracy));
        assert!(id.matched_loss.is_finite() && id.shuffled_loss.is_finite());
        assert!((id.matched_loss - v.meta_loss).abs() <= 1e-4 * v.meta_loss.abs().max(1e-3));
    }
    let split = tmp.path().join("split");
    run(&tiny(2), &data, &split, false).unwrap();
    // Without --resume an existing run is never overwritten.
    let e = run(&tiny(4), &data, &split, false).unwrap_err();
    assert!(matches!(e, PipelineError::Conflict { .. }), "{e}");
    let r = run(&tiny(4), &data, &split, true).unwrap();
    assert_eq!(r.iterations_run, 2);
    let a = read_checkpoint(&straight.join("checkpoint.json")).unwrap();
    let b = read_checkpoint(&split.join("checkpoint.json")).unwrap();
    assert_eq!(a.iteration, 4);
    assert_eq!(a.learner, b.learner, "resumed parameters differ");
    assert_eq!(a.best, b.best);
    let m = |d: &Path| {
        read_metrics(&d.join("metrics.jsonl"))
            .unwrap()
            .into_iter()
            .map(|r| (r.iteration, r.split, r.meta_loss))
            .collect::<Vec<_>>()
    };
    assert_eq!(m(&straight), m(&split));
    // 4 train records and validations at 0, 2, 4.
    assert_eq!(m(&straight).len(), 7);
    // A changed config is refused on resume.
    let mut other = tiny(6);
    other.daml.inner_lr = 0.5;
    let e = run(&other, &data, &split, true).unwrap_err();
    assert!(matches!(e, PipelineError::Conflict { .. }), "{e}");
}

#[test]
fn a_checkpoint_whose_state_does_not_fit_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    let out = tmp.path().join("run");
    run(&tiny(2), &data, &out, false).unwrap();
    let path = out.join("checkpoint.json");
    let mut ckpt: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    ckpt["learner"]
        .as_object_mut()
        .unwrap()
        .remove("theta")
        .unwrap();
    std::fs::write(&path, serde_json::to_vec(&ckpt).unwrap()).unwrap();
    let e = run(&tiny(4), &data, &out, true).unwrap_err().to_string();
    assert!(
        e.contains("checkpoint DAML state") && e.contains("theta"),
        "{e}"
    );
}

#[test]
fn two_identical_runs_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    run(&tiny(2), &data, &tmp.path().join("a"), false).unwrap();
    run(&tiny(2), &data, &tmp.path().join("b"), false).unwrap();
    let a = read_checkpoint(&tmp.path().join("a/checkpoint.json")).unwrap();
    let b = read_checkpoint(&tmp.path().join("b/checkpoint.json")).unwrap();
    let d: f32 = daml_state(&a)
        .theta
        .values
        .iter()
        .flatten()
        .zip(daml_state(&b).theta.values.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    assert_eq!(d, 0.0, "max diff {d}");
}

#[test]
fn a_diverging_run_stops_and_keeps_the_last_good_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    let out = tmp.path().join("run");
    let mut c = tiny(50);
    c.daml.adam.lr = 1e30;
    let e = run(&c, &data, &out, false).unwrap_err();
    let PipelineError::NonFinite { iteration, .. } = e else {
        panic!("expected a non-finite stop, got {e}");
    };
    assert!(iteration > 1 && iteration <= 50);
    let ckpt = read_checkpoint(&out.join("checkpoint.json")).unwrap();
    assert_eq!(ckpt.iteration, iteration - 1);
    assert!(daml_state(&ckpt)
        .theta
        .values
        .iter()
        .flatten()
        .all(|v| v.is_finite()));
}

#[test]
fn bad_settings_are_refused_before_training() {
    let tmp = tempfile::tempdir().unwrap();
    let mut c = tiny(1);
    c.learner = "no-such-learner".into();
    let e = run(&c, tmp.path(), &tmp.path().join("r"), false).unwrap_err();
    assert!(e.to_string().contains("no-such-learner"), "{e}");
    let e = run(
        &tiny(1),
        &tmp.path().join("missing"),
        &tmp.path().join("r"),
        false,
    )
    .unwrap_err();
    assert!(e.to_string().contains("missing"), "{e}");
}

/// The largest elementwise difference of two parameter sets.
fn max_diff(a: &daml_core::ParamValues, b: &daml_core::ParamValues) -> f32 {
    assert_eq!(a.specs, b.specs);
    a.values
        .iter()
        .flatten()
        .zip(b.values.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn a_warm_start_takes_the_policy_and_starts_the_rest_fresh() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    // The source: another seed (so another initialisation) and the temporal loss.
    let mut source_config = tiny(2);
    source_config.seed = 5;
    let source_dir = tmp.path().join("source");
    run(&source_config, &data, &source_dir, false).unwrap();
    let source_path = source_dir.join("checkpoint.json");
    let source = daml_state(&read_checkpoint(&source_path).unwrap());

    // One iteration with the linear loss (other loss parameters), warm and cold.
    let mut cold = tiny(1);
    cold.daml.loss.name = "linear".into();
    let warm = TrainConfig {
        warm_start: Some(WarmStartConfig {
            from: source_path.clone(),
            take: WarmStartParts::Policy,
        }),
        ..cold.clone()
    };
    run(&warm, &data, &tmp.path().join("warm"), false).unwrap();
    run(&cold, &data, &tmp.path().join("cold"), false).unwrap();
    let w = daml_state(&read_checkpoint(&tmp.path().join("warm/checkpoint.json")).unwrap());
    let c = daml_state(&read_checkpoint(&tmp.path().join("cold/checkpoint.json")).unwrap());
    // One Adam step moves an element by about the learning rate.
    let step = 2.0 * cold.daml.adam.lr as f32;
    assert!(max_diff(&w.theta, &source.theta) <= step, "theta not taken");
    assert!(max_diff(&c.theta, &source.theta) > 10.0 * step);
    assert!(max_diff(&w.psi, &c.psi) <= 2.0 * step, "psi not fresh");
    assert_eq!((w.step, c.step), (1, 1), "the optimiser starts fresh");
    // The run records what it started from.
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("warm/config.json")).unwrap())
            .unwrap();
    let sha = daml_data::hash::sha256_file(&source_path).unwrap().0;
    assert_eq!(info["warm_start_sha256"], serde_json::json!(sha));
    assert_eq!(
        info["config"]["warm_start"]["from"],
        serde_json::json!(source_path.to_str().unwrap())
    );

    // Taking the loss too: the source's psi, with the same loss options only.
    let with_loss = |loss: &str| {
        let mut c = warm.clone();
        c.daml.loss.name = loss.into();
        c.warm_start.as_mut().unwrap().take = WarmStartParts::PolicyAndLoss;
        c
    };
    run(
        &with_loss("temporal"),
        &data,
        &tmp.path().join("both"),
        false,
    )
    .unwrap();
    let b = daml_state(&read_checkpoint(&tmp.path().join("both/checkpoint.json")).unwrap());
    assert!(max_diff(&b.theta, &source.theta) <= step);
    assert!(max_diff(&b.psi, &source.psi) <= step, "psi not taken");
    let e = run(&with_loss("linear"), &data, &tmp.path().join("l"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("adaptation-loss options"), "{e}");

    // A source with another policy, or a missing one, is refused by name before training.
    let mut other = warm.clone();
    other.daml.policy.hidden = vec![16];
    let e = run(&other, &data, &tmp.path().join("other"), false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("checkpoint.json") && e.contains("policy options"),
        "{e}"
    );
    assert!(!tmp.path().join("other/config.json").exists());
    let missing = TrainConfig {
        warm_start: Some(WarmStartConfig {
            from: tmp.path().join("nowhere.json"),
            take: WarmStartParts::Policy,
        }),
        ..cold.clone()
    };
    let e = run(&missing, &data, &tmp.path().join("m"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nowhere.json"), "{e}");

    // A resumed run may name the same source by another path (its output folder moved or
    // hard-linked elsewhere, a relative path made absolute).
    let moved = tmp.path().join("moved");
    std::fs::create_dir_all(&moved).unwrap();
    std::fs::copy(&source_path, moved.join("checkpoint.json")).unwrap();
    let elsewhere = TrainConfig {
        warm_start: Some(WarmStartConfig {
            from: moved.join("checkpoint.json"),
            take: WarmStartParts::Policy,
        }),
        ..warm.clone()
    };
    run(&elsewhere, &data, &tmp.path().join("warm"), true).unwrap();
    let taking_more = TrainConfig {
        warm_start: Some(WarmStartConfig {
            from: moved.join("checkpoint.json"),
            take: WarmStartParts::PolicyAndLoss,
        }),
        ..warm.clone()
    };
    let e = run(&taking_more, &data, &tmp.path().join("warm"), true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("another config"), "{e}");

    // A run is not resumed on top of a source that changed since it started.
    let longer_source = TrainConfig {
        iterations: 3,
        ..source_config
    };
    run(&longer_source, &data, &source_dir, true).unwrap();
    let longer = TrainConfig {
        iterations: 2,
        ..warm
    };
    let e = run(&longer, &data, &tmp.path().join("warm"), true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("warm-start checkpoint changed"), "{e}");
}
