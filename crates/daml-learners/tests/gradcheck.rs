//! The exact second-order meta-gradient matches central finite differences (f64), for
//! the policy initialisation theta and the loss parameters psi, with K = 1 and K = 2
//! inner steps and both learned losses.

use burn_ndarray::NdArray;
use burn_tensor::{Tensor, TensorData};
use daml_core::{
    dummy::{dummy_meta_batch, dummy_meta_batch_shaped, DummyBatchShape},
    MetaLearner,
};
use daml_learners::{Daml, DamlConfig, LossSelection};
use daml_nn::{AuxPose, ConvLayerConfig, PolicyConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type B = NdArray<f64>;

fn tiny_config(loss: &str, inner_steps: usize) -> DamlConfig {
    let options = match loss {
        "temporal" => {
            serde_json::json!({"layers": [{"filters": 4, "kernel": 3}, {"filters": 3, "kernel": 1}], "bias": true})
        }
        "temporal-pairwise" => {
            serde_json::json!({"layers": [{"filters": 4, "kernel": 3}, {"filters": 3, "kernel": 1}], "bias": true, "pairwise_distances": true})
        }
        _ => serde_json::json!({"outputs": 3}),
    };
    DamlConfig {
        policy: PolicyConfig {
            image_height: 6,
            image_width: 6,
            conv: vec![
                ConvLayerConfig {
                    filters: 3,
                    kernel: 3,
                    stride: 2,
                },
                ConvLayerConfig {
                    filters: 3,
                    kernel: 3,
                    stride: 1,
                },
            ],
            layer_norm_affine: true,
            state_dim: 2,
            bias_transform_dim: 2,
            hidden: vec![5],
            action_dim: 2,
            aux_poses: vec![AuxPose::Final],
            ..PolicyConfig::default()
        },
        loss: LossSelection {
            name: loss.trim_end_matches("-pairwise").into(),
            options,
        },
        inner_steps,
        // A large step makes the second-order terms matter.
        inner_lr: 0.3,
        inner_grad_clip: Some(30.0),
        seed: 3,
        ..DamlConfig::default()
    }
}

fn nudge(learner: &mut Daml<B>, tensor: usize, index: usize, delta: f64) {
    let p = &mut learner.params_mut()[tensor];
    let dims = p.dims();
    let mut d = vec![0.0f64; dims[1]];
    d[index] = delta;
    let add = Tensor::<B, 2>::from_data(TensorData::new(d, dims), &p.device());
    *p = p.clone() + add;
}

fn check(loss: &str, inner_steps: usize) {
    let device = Default::default();
    let batch = dummy_meta_batch(2, 4, 6, 2, 2, 11);
    let mut learner = Daml::<B>::new(tiny_config(loss, inner_steps), &device).unwrap();
    let grads = learner.meta_gradients(&batch).unwrap();
    let analytic: Vec<Vec<f64>> = grads
        .theta
        .iter()
        .chain(&grads.psi)
        .map(|g| g.clone().into_data().to_vec::<f64>().unwrap())
        .collect();
    let theta_len = learner.theta_len();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let eps = 1e-5;
    let mut checked = [0usize; 2];
    let mut worst: f64 = 0.0;
    for tensor in 0..analytic.len() {
        let n = analytic[tensor].len();
        for _ in 0..3.min(n) {
            let index = rng.random_range(0..n);
            nudge(&mut learner, tensor, index, eps);
            let plus = learner.evaluate(&batch).unwrap().meta_loss;
            nudge(&mut learner, tensor, index, -2.0 * eps);
            let minus = learner.evaluate(&batch).unwrap().meta_loss;
            nudge(&mut learner, tensor, index, eps);
            let fd = (plus - minus) / (2.0 * eps);
            let a = analytic[tensor][index];
            let err = (fd - a).abs() / (1e-6 + fd.abs().max(a.abs()));
            worst = worst.max(err);
            assert!(err < 1e-4, "{loss} K={inner_steps} tensor {tensor} index {index}: analytic {a:e} vs finite difference {fd:e}");
            checked[usize::from(tensor >= theta_len)] += 1;
        }
    }
    assert!(checked[0] > 10 && checked[1] > 3, "checked {checked:?}");
    // The psi gradient must be non-trivial: the loss parameters influence the meta-loss
    // only through the second-order path.
    let psi_norm: f64 = analytic[theta_len..].iter().flatten().map(|g| g * g).sum();
    assert!(psi_norm > 1e-12, "psi gradient vanished ({psi_norm})");
    eprintln!("{loss} K={inner_steps}: worst relative error {worst:e}");
}

#[test]
fn temporal_loss_k1_matches_finite_differences() {
    check("temporal", 1);
}

#[test]
fn temporal_loss_k2_matches_finite_differences() {
    check("temporal", 2);
}

#[test]
fn temporal_loss_on_pairwise_distances_matches_finite_differences() {
    check("temporal-pairwise", 1);
}

#[test]
fn linear_loss_k1_matches_finite_differences() {
    check("linear", 1);
}

#[test]
fn linear_loss_k2_matches_finite_differences() {
    check("linear", 2);
}

/// Flattens theta, psi and alpha's meta-gradients.
fn flat(g: &daml_learners::MetaGradients<B>) -> Vec<f64> {
    g.theta
        .iter()
        .chain(&g.psi)
        .chain(&g.inner_lr)
        .flat_map(|t| t.clone().into_data().to_vec::<f64>().unwrap())
        .collect()
}

/// Flattens psi's and alpha's meta-gradients.
fn flat_psi(g: &daml_learners::MetaGradients<B>) -> Vec<f64> {
    g.psi
        .iter()
        .chain(&g.inner_lr)
        .flat_map(|t| t.clone().into_data().to_vec::<f64>().unwrap())
        .collect()
}

#[test]
fn a_meta_batch_split_over_threads_has_the_whole_batchs_gradient() {
    let device = Default::default();
    // Five tasks: parts of two and three tasks, so the weights are not equal.
    let batch = dummy_meta_batch(5, 4, 6, 2, 2, 13);
    let whole_config = DamlConfig {
        learn_inner_lr: true,
        ..tiny_config("temporal", 1)
    };
    let whole = Daml::<B>::new(whole_config.clone(), &device)
        .unwrap()
        .meta_gradients(&batch)
        .unwrap();
    for threads in [2, 3, 8] {
        let split = Daml::<B>::new(
            DamlConfig {
                task_threads: threads,
                ..whole_config.clone()
            },
            &device,
        )
        .unwrap();
        let a = split.meta_gradients(&batch).unwrap();
        let (ga, gw) = (flat(&a), flat(&whole));
        assert_eq!(ga.len(), gw.len());
        let scale = gw.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0);
        for (i, (x, y)) in ga.iter().zip(&gw).enumerate() {
            assert!(
                (x - y).abs() <= 1e-12 * scale.max(1.0),
                "{threads} threads, gradient {i}: {x} vs {y}"
            );
        }
        for (x, y) in [
            (a.stats.meta_loss, whole.stats.meta_loss),
            (a.stats.bc_loss, whole.stats.bc_loss),
            (a.stats.aux_loss, whole.stats.aux_loss),
            (a.stats.inner_loss, whole.stats.inner_loss),
        ] {
            assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{x} vs {y}");
        }
        // Repeatable bit for bit.
        let b = split.meta_gradients(&batch).unwrap();
        assert_eq!(flat(&a), flat(&b));
    }
    let zero = DamlConfig {
        task_threads: 0,
        ..whole_config
    };
    assert!(Daml::<B>::new(zero, &device).is_err());
}

#[test]
fn a_zero_inner_state_makes_the_mil_step_blind_to_the_inner_demos_states() {
    let device = Default::default();
    let mut batch = dummy_meta_batch(2, 4, 6, 2, 2, 21);
    for t in &mut batch.tasks {
        t.inner_actions = Some(t.robot.clone());
    }
    let mut other = batch.clone();
    for t in &mut other.tasks {
        let demo = t.inner_actions.as_mut().unwrap();
        demo.states.data.iter_mut().for_each(|s| *s += 0.5);
    }
    let gradients = |zero_inner_state: bool, batch: &daml_core::MetaBatch| {
        let config = DamlConfig {
            loss: LossSelection {
                name: "bc".into(),
                options: serde_json::Value::Null,
            },
            zero_inner_state,
            ..tiny_config("linear", 1)
        };
        flat(
            &Daml::<B>::new(config, &device)
                .unwrap()
                .meta_gradients(batch)
                .unwrap(),
        )
    };
    assert_eq!(gradients(true, &batch), gradients(true, &other));
    assert_ne!(gradients(false, &batch), gradients(false, &other));
}

#[test]
fn with_pose_teacher_forcing_the_action_layers_read_the_demos_true_final_pose() {
    let device = Default::default();
    let batch = dummy_meta_batch(2, 4, 6, 2, 2, 23);
    let mut moved = batch.clone();
    for t in &mut moved.tasks {
        t.robot.final_pose.iter_mut().for_each(|v| *v += 0.5);
    }
    // Without the pose loss, only the action layers can make the final pose matter. (The
    // pose head still gets a gradient when forced: the inner step's loss reads the hidden
    // layer, which reads the head's prediction on the human video.)
    let gradients_from = |forcing: f32, from: u64, batch: &daml_core::MetaBatch| {
        let config = DamlConfig {
            pose_teacher_forcing: forcing,
            pose_teacher_forcing_from: from,
            aux_weight: 0.0,
            ..tiny_config("linear", 1)
        };
        let learner = Daml::<B>::new(config, &device).unwrap();
        flat(&learner.meta_gradients(batch).unwrap())
    };
    let gradients = |forcing: f32, batch: &daml_core::MetaBatch| gradients_from(forcing, 0, batch);
    let free = gradients(0.0, &batch);
    assert_eq!(
        free,
        gradients(0.0, &moved),
        "free: the true pose is unused"
    );
    let forced = gradients(1.0, &batch);
    assert_ne!(
        forced,
        gradients(1.0, &moved),
        "forced: the action reads it"
    );
    assert_ne!(forced, free);
    assert_eq!(
        gradients_from(1.0, 1, &batch),
        free,
        "the first step comes before forcing from step 1"
    );
}

#[test]
fn pose_teacher_forcing_is_a_fraction_and_needs_a_pose_head() {
    let device = Default::default();
    for bad in [-0.1, 1.5, f32::NAN] {
        let config = DamlConfig {
            pose_teacher_forcing: bad,
            ..tiny_config("linear", 1)
        };
        let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
        assert!(err.contains("pose_teacher_forcing"), "{err}");
    }
    let mut config = DamlConfig {
        pose_teacher_forcing: 0.5,
        ..tiny_config("linear", 1)
    };
    config.policy.aux_poses.clear();
    let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
    assert!(err.contains("aux_poses"), "{err}");
    let config = DamlConfig {
        pose_teacher_forcing_from: 100,
        ..tiny_config("linear", 1)
    };
    let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
    assert!(err.contains("pose_teacher_forcing_from"), "{err}");
}

#[test]
fn the_unadapted_pose_loss_adds_theta_s_auxiliary_loss_to_the_meta_objective() {
    let device = Default::default();
    let batch = dummy_meta_batch(2, 4, 6, 2, 2, 29);
    let with = |weight: f32| {
        let config = DamlConfig {
            unadapted_aux_weight: weight,
            ..tiny_config("linear", 1)
        };
        Daml::<B>::new(config, &device).unwrap()
    };
    let plain = with(0.0);
    let weighted = with(2.5);
    let unadapted = plain.outer_objective(&plain.theta(), &batch).unwrap();
    assert!(unadapted.aux_loss > 1e-6, "{unadapted:?}");
    let g0 = plain.meta_gradients(&batch).unwrap();
    let g1 = weighted.meta_gradients(&batch).unwrap();
    let added = g1.stats.meta_loss - g0.stats.meta_loss;
    assert!(
        (added - 2.5 * unadapted.aux_loss).abs() < 1e-9,
        "added {added}, theta's auxiliary loss {}",
        unadapted.aux_loss
    );
    assert_eq!(
        g1.stats.aux_loss, g0.stats.aux_loss,
        "aux_loss stays the adapted one"
    );
    assert_ne!(flat(&g1), flat(&g0));
    // Only theta's gradient changes: the term has no inner step, so psi and alpha do not
    // reach it.
    assert_eq!(flat_psi(&g1), flat_psi(&g0));
}

#[test]
fn the_unadapted_pose_loss_weight_is_non_negative_and_needs_a_pose_head() {
    let device = Default::default();
    for bad in [-1.0, f32::NAN] {
        let config = DamlConfig {
            unadapted_aux_weight: bad,
            ..tiny_config("linear", 1)
        };
        let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
        assert!(err.contains("unadapted_aux_weight"), "{err}");
    }
    let mut config = DamlConfig {
        unadapted_aux_weight: 1.0,
        ..tiny_config("linear", 1)
    };
    config.policy.aux_poses.clear();
    let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
    assert!(err.contains("aux_poses"), "{err}");
}

/// Two tasks with final and contact targets apart from each other and from zero, so each
/// pose head's loss is its own.
fn batch_with_both_poses(seed: u64) -> daml_core::MetaBatch {
    let shape = DummyBatchShape {
        tasks: 2,
        frames: 4,
        height: 6,
        width: 6,
        state_dim: 2,
        action_dim: 2,
        gripper: false,
        contact_pose: true,
    };
    let mut batch = dummy_meta_batch_shaped(&shape, seed);
    for (i, task) in batch.tasks.iter_mut().enumerate() {
        task.robot.final_pose = vec![0.3 + 0.1 * i as f32; 9];
        task.robot.contact_pose = Some(vec![-0.4 - 0.2 * i as f32; 9]);
    }
    batch
}

#[test]
fn the_unadapted_pose_loss_supervises_only_the_heads_it_names() {
    let device = Default::default();
    let batch = batch_with_both_poses(31);
    let gradients = |weight: f32, kinds: Vec<AuxPose>| {
        let mut config = DamlConfig {
            unadapted_aux_weight: weight,
            unadapted_aux_poses: kinds,
            ..tiny_config("linear", 1)
        };
        config.policy.aux_poses = vec![AuxPose::Final, AuxPose::Contact];
        let learner = Daml::<B>::new(config, &device).unwrap();
        learner.meta_gradients(&batch).unwrap()
    };
    let plain = gradients(0.0, vec![]).stats.meta_loss;
    let every = gradients(2.0, vec![]);
    let both = gradients(2.0, vec![AuxPose::Contact, AuxPose::Final]);
    assert_eq!(
        flat(&both),
        flat(&every),
        "naming every head is the default"
    );
    let added = |kinds: Vec<AuxPose>| gradients(2.0, kinds).stats.meta_loss - plain;
    let (final_only, contact_only) = (added(vec![AuxPose::Final]), added(vec![AuxPose::Contact]));
    assert!(
        final_only > 1e-6 && contact_only > 1e-6,
        "{final_only} {contact_only}"
    );
    let all = every.stats.meta_loss - plain;
    assert!(
        (final_only + contact_only - all).abs() < 1e-6,
        "the heads' terms add up: {final_only} + {contact_only} against {all}"
    );
    assert_ne!(
        flat(&gradients(2.0, vec![AuxPose::Contact])),
        flat(&every),
        "the final head's term is left out"
    );
}

#[test]
fn the_unadapted_pose_heads_must_be_the_policy_s_and_need_a_weight() {
    let device = Default::default();
    let mut config = DamlConfig {
        unadapted_aux_weight: 1.0,
        unadapted_aux_poses: vec![AuxPose::Contact],
        ..tiny_config("linear", 1)
    };
    config.policy.aux_poses = vec![AuxPose::Final];
    let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
    assert!(
        err.contains("unadapted_aux_poses") && err.contains("Contact"),
        "{err}"
    );
    let config = DamlConfig {
        unadapted_aux_poses: vec![AuxPose::Final],
        ..tiny_config("linear", 1)
    };
    let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
    assert!(err.contains("unadapted_aux_weight"), "{err}");
}

#[test]
fn the_inner_pose_term_uses_only_the_heads_inner_aux_poses_names() {
    let device = Default::default();
    let mut batch = batch_with_both_poses(37);
    for task in &mut batch.tasks {
        task.inner_actions = Some(task.robot.clone());
    }
    // The inner demos' contact poses moved: only a term that reads them can tell.
    let mut moved = batch.clone();
    for task in &mut moved.tasks {
        let inner = task.inner_actions.as_mut().unwrap();
        inner
            .contact_pose
            .as_mut()
            .unwrap()
            .iter_mut()
            .for_each(|v| *v += 0.5);
    }
    let gradients = |kinds: Vec<AuxPose>, batch: &daml_core::MetaBatch| {
        let mut config = DamlConfig {
            loss: LossSelection {
                name: "bc".into(),
                options: serde_json::json!({ "pose_weight": 2.0 }),
            },
            inner_aux_poses: kinds,
            ..tiny_config("linear", 1)
        };
        config.policy.aux_poses = vec![AuxPose::Final, AuxPose::Contact];
        let learner = Daml::<B>::new(config, &device).unwrap();
        flat(&learner.meta_gradients(batch).unwrap())
    };
    let every = gradients(vec![], &batch);
    assert_eq!(
        gradients(vec![AuxPose::Contact, AuxPose::Final], &batch),
        every,
        "naming every head is the default"
    );
    assert_ne!(
        every,
        gradients(vec![], &moved),
        "the default reads the contact pose"
    );
    let final_only = gradients(vec![AuxPose::Final], &batch);
    assert_ne!(final_only, every, "the contact head's term is left out");
    assert_eq!(
        final_only,
        gradients(vec![AuxPose::Final], &moved),
        "without it the inner demo's contact pose is unused"
    );
}

#[test]
fn the_inner_pose_heads_must_be_the_policy_s() {
    let device = Default::default();
    let mut config = DamlConfig {
        inner_aux_poses: vec![AuxPose::Contact],
        ..tiny_config("linear", 1)
    };
    config.policy.aux_poses = vec![AuxPose::Final];
    let err = Daml::<B>::new(config, &device).err().unwrap().to_string();
    assert!(
        err.contains("inner_aux_poses") && err.contains("Contact"),
        "{err}"
    );
}

#[test]
fn pose_teacher_forcing_of_a_contact_pose_the_demos_lack_is_an_error_naming_it() {
    let device = Default::default();
    let batch = dummy_meta_batch(2, 4, 6, 2, 2, 23);
    assert!(batch.tasks[0].robot.contact_pose.is_none());
    let mut config = DamlConfig {
        pose_teacher_forcing: 0.5,
        ..tiny_config("linear", 1)
    };
    config.policy.aux_poses = vec![AuxPose::Final, AuxPose::Contact];
    let learner = Daml::<B>::new(config, &device).unwrap();
    let err = learner.meta_gradients(&batch).err().unwrap().to_string();
    assert!(err.contains("contact pose"), "{err}");
}

fn values(t: &Tensor<B, 2>) -> Vec<f64> {
    t.to_data().to_vec::<f64>().unwrap()
}

#[test]
fn a_parameter_left_out_of_the_inner_step_stays_at_theta_and_the_others_move_as_before() {
    let device = Default::default();
    let batch = dummy_meta_batch(2, 4, 6, 2, 2, 9);
    let all = Daml::<B>::new(tiny_config("temporal", 1), &device).unwrap();
    let mut config = tiny_config("temporal", 1);
    config.policy.frozen_in_inner_step = vec!["conv".into(), "pose.final.weight".into()];
    let frozen = Daml::<B>::new(config, &device).unwrap();
    let theta = all.theta();
    let (phi_all, phi_frozen) = (
        all.adapt_batch(&batch).unwrap(),
        frozen.adapt_batch(&batch).unwrap(),
    );
    let mut left_out = 0;
    for (i, spec) in theta.specs().iter().enumerate() {
        let kept = values(&phi_frozen.tensors()[i]);
        let is_frozen = spec.name.starts_with("conv.") || spec.name == "pose.final.weight";
        if is_frozen {
            left_out += 1;
            assert_eq!(kept, values(&theta.tensors()[i]), "{}", spec.name);
            assert_ne!(
                values(&phi_all.tensors()[i]),
                kept,
                "{} moves when adapted",
                spec.name
            );
        } else {
            let moved = values(&phi_all.tensors()[i]);
            assert_eq!(moved.len(), kept.len(), "{}", spec.name);
            for (a, b) in moved.iter().zip(&kept) {
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + a.abs()),
                    "{}: {a} vs {b}",
                    spec.name
                );
            }
        }
    }
    assert_eq!(
        left_out, 5,
        "conv.0 and conv.1's weights and biases, pose.final.weight"
    );
}
