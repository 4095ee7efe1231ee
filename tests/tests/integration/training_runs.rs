//! Meta-training runs end to end on a tiny random dataset: the files a run writes, resume
//! matching an uninterrupted run, determinism, the non-finite stop and the errors for bad
//! settings and checkpoints (`daml_pipeline::train` on the CPU backend).

use std::path::Path;

use daml_data::{generate, GenerateConfig, RandomSource, RandomSourceConfig};
use daml_nn::ConvLayerConfig;
use daml_pipeline::train::TrainOptions;
use daml_pipeline::{
    read_checkpoint, read_metrics, train, Checkpoint, PipelineError, Result, TrainConfig,
    TrainReport,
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
