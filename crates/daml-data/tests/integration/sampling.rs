//! The dataset loader and the meta-batch sampler.

use crate::common;

use std::sync::Arc;

use daml_data::augment::rgb_to_hsv;
use daml_data::file::dequantise;
use daml_data::{
    generate, sample_frame_indices, sample_frame_indices_from_start, sample_keyframe_indices,
    sample_spread_frame_indices, CacheMode, ColourAugmentation, DataError, Dataset, DatasetOptions,
    Domain, InnerDemo, Manifest, MetaBatchSampler, SamplerConfig, Split, StateNormalization,
};
use rand::SeedableRng;

fn dataset(depth: bool, demos_per_task: u32) -> (tempfile::TempDir, Arc<Dataset>) {
    let dir = tempfile::tempdir().unwrap();
    generate(
        &common::small_source(depth),
        &common::quiet(demos_per_task),
        dir.path(),
    )
    .unwrap();
    let ds = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap();
    (dir, Arc::new(ds))
}

fn config(tasks: usize) -> SamplerConfig {
    SamplerConfig {
        tasks_per_batch: tasks,
        frames: 40,
        seed: 9,
        ..Default::default()
    }
}

#[test]
fn frame_indices_are_sorted_distinct_when_possible_and_cover_short_demos() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    for _ in 0..50 {
        let idx = sample_frame_indices(60, 40, &mut rng);
        assert_eq!(idx.len(), 40);
        assert!(idx.windows(2).all(|w| w[0] < w[1]) && idx[39] < 60);
        let short = sample_frame_indices(30, 40, &mut rng);
        assert_eq!(short.len(), 40);
        assert!(short.windows(2).all(|w| w[0] <= w[1]));
        assert!(
            (0..30).all(|i| short.contains(&i)),
            "every step of a short demo is used"
        );
    }
}

#[test]
fn keyframe_sampling_favours_the_steps_where_the_action_changes() {
    // 40 steps of a 2-D action that is constant except for a jump at step 20 (a decision).
    let actions: Vec<f32> = (0..40)
        .flat_map(|s| if s < 20 { [1.0, 0.0] } else { [-1.0, 0.5] })
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut at_jump, mut at_other) = (0usize, 0usize);
    for _ in 0..500 {
        let idx = sample_keyframe_indices(&actions, 2, 10, 20.0, true, &mut rng);
        assert_eq!(idx.len(), 10);
        assert_eq!(idx[0], 0, "the first step stays");
        assert!(idx.windows(2).all(|w| w[0] < w[1]), "{idx:?}");
        at_jump += usize::from(idx.contains(&20));
        at_other += usize::from(idx.contains(&10));
    }
    // Uniformly, a step is drawn in 9 of 39 draws (23 %); step 20 weighs 1 + 20 * 39 = 781
    // against 1 for the others, so it is nearly always drawn.
    assert!(
        at_jump > 490,
        "the decision step drawn {at_jump} times of 500"
    );
    assert!(
        at_other < 200,
        "an ordinary step drawn {at_other} times of 500"
    );
    // Weight 0, constant actions and short demos fall back to the uniform draws.
    let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut b = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    assert_eq!(
        sample_keyframe_indices(&actions, 2, 10, 0.0, false, &mut a),
        sample_frame_indices(40, 10, &mut b)
    );
    let flat = vec![0.5f32; 80];
    assert_eq!(
        sample_keyframe_indices(&flat, 2, 10, 5.0, true, &mut a),
        sample_frame_indices_from_start(40, 10, &mut b)
    );
    assert_eq!(
        sample_keyframe_indices(&actions[..8], 2, 10, 5.0, false, &mut a),
        sample_frame_indices(4, 10, &mut b)
    );
}

#[test]
fn spread_sampling_keeps_the_first_and_last_steps_and_covers_every_stretch() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..200 {
        let idx = sample_spread_frame_indices(40, 10, &mut rng);
        assert_eq!(idx.len(), 10);
        assert_eq!((idx[0], idx[9]), (0, 39));
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
        // The 8 interior steps come one from each stretch of the 38 interior steps.
        for (b, &i) in idx[1..9].iter().enumerate() {
            assert!(
                (1 + b * 38 / 8..1 + (b + 1) * 38 / 8).contains(&i),
                "{idx:?}"
            );
        }
        seen.extend(idx);
    }
    assert_eq!(seen.len(), 40, "every step can be drawn");
    assert_eq!(sample_spread_frame_indices(40, 2, &mut rng), vec![0, 39]);
    assert_eq!(sample_spread_frame_indices(40, 1, &mut rng), vec![39]);
    assert_eq!(
        sample_spread_frame_indices(5, 5, &mut rng),
        vec![0, 1, 2, 3, 4]
    );
    let short = sample_spread_frame_indices(3, 5, &mut rng);
    assert!((0..3).all(|i| short.contains(&i)));
}

#[test]
fn first_step_sampling_always_starts_at_step_zero() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..50 {
        let idx = sample_frame_indices_from_start(60, 10, &mut rng);
        assert_eq!(idx.len(), 10);
        assert_eq!(idx[0], 0);
        assert!(idx.windows(2).all(|w| w[0] < w[1]) && idx[9] < 60);
    }
    assert_eq!(
        sample_frame_indices_from_start(1, 3, &mut rng),
        vec![0, 0, 0]
    );
}

fn hues_of_saturated_pixels(frames: &daml_core::Frames) -> Vec<(usize, f32)> {
    let plane = frames.height * frames.width;
    let mut out = Vec::new();
    for (k, f) in frames.data.chunks_exact(3 * plane).enumerate() {
        for p in 0..plane {
            let [h, s, v] = rgb_to_hsv([f[p], f[plane + p], f[2 * plane + p]]);
            if s > 0.4 && v > 0.3 {
                out.push((k * plane + p, h));
            }
        }
    }
    out
}

#[test]
fn one_hue_shift_per_task_colours_both_of_its_demos() {
    let (_dir, ds) = dataset(false, 1);
    let plain = SamplerConfig {
        normalize_states: false,
        ..config(2)
    };
    let hue_only = SamplerConfig {
        augmentation: Some(ColourAugmentation {
            hue: 0.3,
            saturation: 0.0,
            value: 0.0,
        }),
        ..plain.clone()
    };
    assert_eq!(
        plain.augmentation, None,
        "no augmentation by default (Table 1)"
    );
    let a = MetaBatchSampler::new(ds.clone(), plain)
        .unwrap()
        .sample(Split::Train, 2)
        .unwrap();
    let b = MetaBatchSampler::new(ds.clone(), hue_only)
        .unwrap()
        .sample(Split::Train, 2)
        .unwrap();
    for (x, y) in a.tasks.iter().zip(&b.tasks) {
        let mut shifts = Vec::new();
        for (fx, fy) in [
            (&x.human.frames, &y.human.frames),
            (&x.robot.frames, &y.robot.frames),
        ] {
            let before = hues_of_saturated_pixels(fx);
            let after: std::collections::BTreeMap<_, _> =
                hues_of_saturated_pixels(fy).into_iter().collect();
            for (i, h) in before {
                if let Some(h2) = after.get(&i) {
                    shifts.push((h2 - h).rem_euclid(1.0));
                }
            }
        }
        assert!(!shifts.is_empty());
        let d = shifts[0];
        assert!(
            shifts.iter().all(|s| {
                let e = (s - d).abs();
                e.min(1.0 - e) < 0.01
            }),
            "the human and the robot demo of a task get the same hue shift"
        );
    }
}

#[test]
fn batches_have_the_paper_shape_and_are_deterministic() {
    let (_dir, ds) = dataset(false, 2);
    assert!(ds.is_cached());
    let sampler = MetaBatchSampler::new(ds.clone(), config(3)).unwrap();
    let batch = sampler.sample(Split::Train, 0).unwrap();
    batch.validate().unwrap();
    assert_eq!(batch.len(), 3);
    for t in &batch.tasks {
        assert_eq!(t.human.frames.t, 40);
        assert_eq!(t.robot.frames.t, 40);
        assert_eq!(t.robot.states.t, 40);
        assert_eq!(t.robot.states.dim, 9);
        assert_eq!(t.robot.actions.dim, 6);
        assert_eq!(t.robot.gripper.len(), 40);
        assert_eq!(t.human.frames.frame_shape(), [3, 12, 16]);
        assert!(t.human.meta.domain.starts_with("human"));
        assert_eq!(t.robot.meta.domain, "robot");
        assert_eq!(t.human.meta.task_id, t.task.id);
        assert_eq!(t.robot.meta.task_id, t.task.id);
        assert!(t.inner_actions.is_none());
        assert_eq!(ds.manifest().split_of(&t.task.id), Some(Split::Train));
    }
    let ids: std::collections::BTreeSet<_> = batch.tasks.iter().map(|t| &t.task.id).collect();
    assert_eq!(ids.len(), 3, "tasks of a batch are distinct");
    assert_eq!(
        sampler.sample(Split::Train, 0).unwrap(),
        batch,
        "same index, same batch"
    );
    assert_ne!(
        sampler.sample(Split::Train, 1).unwrap(),
        batch,
        "another index, another batch"
    );
    let other = MetaBatchSampler::new(
        ds.clone(),
        SamplerConfig {
            seed: 10,
            ..config(3)
        },
    )
    .unwrap();
    assert_ne!(
        other.sample(Split::Train, 0).unwrap(),
        batch,
        "another seed, another batch"
    );
    // Validation batches come from validation tasks.
    let v = MetaBatchSampler::new(ds.clone(), config(2))
        .unwrap()
        .sample(Split::Validation, 0)
        .unwrap();
    assert!(v
        .tasks
        .iter()
        .all(|t| ds.manifest().split_of(&t.task.id) == Some(Split::Validation)));
}

#[test]
fn frames_are_in_time_order_and_augmentation_is_training_only() {
    let (_dir, ds) = dataset(false, 1);
    let plain = SamplerConfig {
        augmentation: None,
        normalize_states: false,
        ..config(2)
    };
    let aug = SamplerConfig {
        augmentation: Some(ColourAugmentation::default()),
        normalize_states: false,
        ..config(2)
    };
    let s_plain = MetaBatchSampler::new(ds.clone(), plain).unwrap();
    let s_aug = MetaBatchSampler::new(ds.clone(), aug).unwrap();
    let (a, b) = (
        s_plain.sample(Split::Train, 4).unwrap(),
        s_aug.sample(Split::Train, 4).unwrap(),
    );
    for (x, y) in a.tasks.iter().zip(&b.tasks) {
        // Same tasks, same steps (states are not augmented) ...
        assert_eq!(x.task, y.task);
        assert_eq!(x.robot.states, y.robot.states);
        // ... different colours.
        assert_ne!(x.robot.frames.data, y.robot.frames.data);
        assert_ne!(x.human.frames.data, y.human.frames.data);
        assert!(y.robot.frames.data.iter().all(|v| (0.0..=1.0).contains(v)));
        // The synthetic object moves monotonically in state dimension 0: time order holds.
        let s0: Vec<f32> = (0..40).map(|i| x.robot.states.row(i)[0]).collect();
        assert!(s0.windows(2).all(|w| w[0] <= w[1] + 1e-6), "{s0:?}");
        // Un-augmented frames are exactly the stored bytes.
        assert!(x
            .robot
            .frames
            .data
            .iter()
            .all(|v| (v * 255.0 - (v * 255.0).round()).abs() < 1e-3));
    }
    // Validation: no augmentation even when configured.
    let (va, vb) = (
        s_plain.sample(Split::Validation, 0).unwrap(),
        s_aug.sample(Split::Validation, 0).unwrap(),
    );
    assert_eq!(va, vb);
    let _ = dequantise(0);
}

#[test]
fn state_normalisation_uses_the_training_split_and_serialises() {
    let (_dir, ds) = dataset(false, 2);
    let norm = StateNormalization::compute(&ds, Split::Train).unwrap();
    assert_eq!(norm.mean.len(), 9);
    // Recompute by hand over the training robot demos.
    let mut n = 0usize;
    let mut sum = [0.0f64; 9];
    for t in ds.tasks_in(Split::Train) {
        for &i in &t.robot {
            let d = ds.demo(i).unwrap();
            for row in d.states.chunks_exact(9) {
                n += 1;
                for k in 0..9 {
                    sum[k] += row[k] as f64;
                }
            }
        }
    }
    assert_eq!(norm.samples, n as u64);
    for (m, s) in norm.mean.iter().zip(sum) {
        assert!((*m as f64 - s / n as f64).abs() < 1e-5);
    }
    // Dimension 2 (the first point's z) is constant: centred, not scaled.
    assert_eq!(norm.std[2], 1.0);
    assert!(norm.std[0] > 0.01);
    let val = StateNormalization::compute(&ds, Split::Validation).unwrap();
    assert_ne!(val.mean, norm.mean, "statistics depend on the split");
    let json = serde_json::to_string(&norm).unwrap();
    assert_eq!(
        serde_json::from_str::<StateNormalization>(&json).unwrap(),
        norm
    );
    assert!(
        serde_json::from_str::<StateNormalization>(&json.replacen('{', "{\"x\":1,", 1)).is_err()
    );

    let sampler = MetaBatchSampler::new(ds.clone(), config(2)).unwrap();
    assert_eq!(sampler.normalization(), Some(&norm));
    let raw = MetaBatchSampler::new(
        ds.clone(),
        SamplerConfig {
            normalize_states: false,
            ..config(2)
        },
    )
    .unwrap();
    let (a, b) = (
        sampler.sample(Split::Train, 2).unwrap(),
        raw.sample(Split::Train, 2).unwrap(),
    );
    for (x, y) in a.tasks.iter().zip(&b.tasks) {
        for (i, (u, v)) in x
            .robot
            .states
            .data
            .iter()
            .zip(&y.robot.states.data)
            .enumerate()
        {
            let k = i % 9;
            assert!((u - (v - norm.mean[k]) / norm.std[k]).abs() < 1e-5);
        }
    }
}

#[test]
fn robot_inner_demos_for_mil_style_learners() {
    let (_dir, ds) = dataset(false, 2);
    let sampler = MetaBatchSampler::new(
        ds.clone(),
        SamplerConfig {
            inner: InnerDemo::Robot,
            ..config(2)
        },
    )
    .unwrap();
    let batch = sampler.sample(Split::Train, 0).unwrap();
    for t in &batch.tasks {
        let inner = t.inner_actions.as_ref().unwrap();
        assert_eq!(inner.frames, t.human.frames);
        assert_eq!(inner.meta.domain, "robot");
        assert_ne!(
            inner.meta.seed, t.robot.meta.seed,
            "two different robot demos"
        );
    }
    // Only one robot demo per task: no task is usable.
    let (_dir1, ds1) = dataset(false, 1);
    let s = MetaBatchSampler::new(
        ds1,
        SamplerConfig {
            inner: InnerDemo::Robot,
            ..config(1)
        },
    )
    .unwrap();
    let err = s.sample(Split::Train, 0).unwrap_err();
    assert!(err.to_string().contains("two robot"), "{err}");
}

#[test]
fn human_domain_filter_and_too_few_tasks() {
    let (_dir, ds) = dataset(false, 1);
    let s = MetaBatchSampler::new(
        ds.clone(),
        SamplerConfig {
            human_domains: vec![Domain::HumanOtherRoom],
            ..config(4)
        },
    )
    .unwrap();
    let b = s.sample(Split::Train, 3).unwrap();
    assert!(b
        .tasks
        .iter()
        .all(|t| t.human.meta.domain == "human-other-room"));
    let err = MetaBatchSampler::new(ds.clone(), config(5))
        .unwrap()
        .sample(Split::Train, 0)
        .unwrap_err();
    assert!(
        matches!(err, DataError::Dataset { .. }) && err.to_string().contains("has 4 tasks"),
        "{err}"
    );
    assert!(MetaBatchSampler::new(
        ds.clone(),
        SamplerConfig {
            human_domains: vec![Domain::Robot],
            ..config(1)
        }
    )
    .is_err());
    for bad in [-1.0, f64::NAN] {
        let err = MetaBatchSampler::new(
            ds.clone(),
            SamplerConfig {
                keyframe_weight: bad,
                ..config(1)
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("keyframe_weight"), "{err}");
    }
    // At its default the option is left out of the serialised config (cache keys hash it).
    let plain = serde_json::to_string(&SamplerConfig::default()).unwrap();
    assert!(!plain.contains("keyframe_weight"), "{plain}");
    // Keyframe sampling of a real dataset's robot demos gives batches of the usual shape.
    let b = MetaBatchSampler::new(
        ds,
        SamplerConfig {
            keyframe_weight: 4.0,
            include_first_step: true,
            ..config(2)
        },
    )
    .unwrap()
    .sample(Split::Train, 0)
    .unwrap();
    assert!(b.tasks.iter().all(|t| t.robot.frames.t == config(2).frames));
}

#[test]
fn stream_mode_gives_the_same_batches_as_the_memory_cache() {
    let (dir, ds) = dataset(true, 1);
    let streamed = Arc::new(
        Dataset::open(
            dir.path(),
            &DatasetOptions {
                cache: CacheMode::Stream,
                verify_hashes: true,
            },
        )
        .unwrap(),
    );
    assert!(!streamed.is_cached());
    assert_eq!(streamed.cached_bytes(), 0);
    assert!(ds.cached_bytes() > 0);
    let auto_small = Dataset::open(
        dir.path(),
        &DatasetOptions {
            cache: CacheMode::Auto { max_bytes: 1000 },
            verify_hashes: true,
        },
    )
    .unwrap();
    assert!(!auto_small.is_cached(), "over budget: streams");
    let a = MetaBatchSampler::new(ds, config(3))
        .unwrap()
        .sample(Split::Train, 7)
        .unwrap();
    let b = MetaBatchSampler::new(streamed, config(3))
        .unwrap()
        .sample(Split::Train, 7)
        .unwrap();
    assert_eq!(a, b);
    assert!(a.tasks[0].robot.depth.as_ref().is_some_and(|d| d.t == 40));
}

#[test]
fn open_fails_on_a_changed_file_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    generate(&common::small_source(false), &common::quiet(1), dir.path()).unwrap();
    let m = Manifest::read(dir.path()).unwrap();
    let victim = dir.path().join(&m.demos[5].file);
    let mut b = std::fs::read(&victim).unwrap();
    let n = b.len();
    b[n / 2] ^= 0x10;
    std::fs::write(&victim, &b).unwrap();
    let err = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap_err();
    assert!(matches!(err, DataError::HashMismatch { .. }), "{err}");
    assert!(err.to_string().contains(&m.demos[5].file), "{err}");
    // Without hash checks the decoder still refuses the corrupted chunk.
    let err = Dataset::open(
        dir.path(),
        &DatasetOptions {
            verify_hashes: false,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains(&m.demos[5].file), "{err}");
}

#[test]
fn gif_of_a_demo_has_every_frame() {
    let (dir, ds) = dataset(false, 1);
    let demo = ds.demo(0).unwrap();
    let out = dir.path().join("demo.gif");
    daml_data::write_demo_gif(&demo, 2, &out).unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(std::fs::File::open(&out).unwrap()).unwrap();
    assert_eq!((dec.width() as usize, dec.height() as usize), (32, 24));
    let mut frames = 0;
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!(f.delay, 10);
        frames += 1;
    }
    assert_eq!(frames, demo.len());
}

#[test]
fn prefetcher_yields_the_sampled_batches_in_order() {
    let (_dir, ds) = dataset(false, 1);
    let sampler = MetaBatchSampler::new(ds, config(2)).unwrap();
    let ahead: Vec<_> = sampler
        .prefetch(Split::Train, 5, 2)
        .take(3)
        .map(|b| b.unwrap())
        .collect();
    for (k, b) in ahead.iter().enumerate() {
        assert_eq!(*b, sampler.sample(Split::Train, 5 + k as u64).unwrap());
    }
    // Dropping a prefetcher with batches still queued ends its thread.
    let p = sampler.prefetch(Split::Validation, 0, 4);
    drop(p);
    // A failing split ends the stream after its error.
    let bad = MetaBatchSampler::new(sampler.dataset().clone(), config(3)).unwrap();
    let mut it = bad.prefetch(Split::Validation, 0, 1);
    assert!(it.next().unwrap().is_err());
    assert!(it.next().is_none());
}
