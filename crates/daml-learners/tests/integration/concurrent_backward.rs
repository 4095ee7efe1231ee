//! Gradients stay whole while other threads call `backward()`: burn-autodiff 0.21's
//! `float_cat` lets a sweep at the end of another thread's `backward()` free the step of
//! an input it is joining (tracel-ai/burn#5573), and `daml_core::concat` closes that
//! window by keeping the inputs referenced.
//!
//! Sweeper threads call `backward()` on tiny graphs of their own as fast as they can, as
//! the other part of a split meta-batch (`task_threads`) or another cell (`table1 --jobs`)
//! does. The leaf test has an ignored twin that shows the race with a plain `Tensor::cat`:
//! `cargo test -p daml-learners --test integration concurrent_backward -- --ignored`
//! (measured: 150-530 of 600 rounds lost a part of their gradient). With the clone in
//! `daml_core::concat::cat` removed by hand, 30 of the 60 meta-gradients below differed
//! from the one computed alone.

use burn_autodiff::Autodiff;
use burn_ndarray::NdArray;
use burn_tensor::{Distribution, Tensor};
use daml_core::concat;
use daml_core::dummy::{dummy_meta_batch_shaped, DummyBatchShape};
use daml_learners::{Daml, DamlConfig, LossSelection, MetaGradients};
use daml_nn::{AdaptedParams, AuxPose, ConvLayerConfig, FirstConvInit, PolicyConfig};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError};

type B = NdArray<f32>;
type AB = Autodiff<B>;

/// The tests take turns: an ignored twin's unprotected joins would run beside the others.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Runs `work` while `sweepers` threads call `backward()` on graphs of their own.
fn beside_sweepers<T: Send>(sweepers: usize, work: impl FnOnce() -> T + Send) -> T {
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        for _ in 0..sweepers {
            scope.spawn(|| {
                let device = Default::default();
                while !stop.load(Ordering::Relaxed) {
                    let x = Tensor::<AB, 2>::ones([2, 2], &device).require_grad();
                    let _ = x.sum().backward();
                }
            });
        }
        let result = scope.spawn(work).join();
        stop.store(true, Ordering::Relaxed);
        result.unwrap()
    })
}

/// Whether a leaf's gradient through a join comes back whole (3 everywhere). The leaf
/// first goes through a throwaway `backward()`, which takes it out of burn's graph
/// locator, so the join's first input starts a graph of its own that no tensor names
/// while the join runs.
fn leaf_gradient_is_whole(keep_inputs: bool) -> bool {
    const SIZE: usize = 128;
    let device = Default::default();
    let leaf = Tensor::<AB, 2>::random([SIZE, SIZE], Distribution::Normal(0.0, 0.5), &device)
        .require_grad();
    let _ = leaf.clone().sum().backward();
    let parts = vec![leaf.clone().mul_scalar(2.0), leaf.clone()];
    #[allow(clippy::disallowed_methods)]
    let joined = if keep_inputs {
        concat::cat(parts, 0)
    } else {
        Tensor::cat(parts, 0)
    };
    let grads = joined.sum().backward();
    match leaf.grad(&grads) {
        Some(g) => g.sum().into_scalar() == (3 * SIZE * SIZE) as f32,
        None => false,
    }
}

/// Of `rounds` rounds on each of two threads beside two sweepers, how many lost a part.
fn leaf_gradients_lost(keep_inputs: bool, rounds: usize) -> usize {
    beside_sweepers(2, move || {
        std::thread::scope(|scope| {
            let victims: Vec<_> = (0..2)
                .map(|_| {
                    scope.spawn(move || {
                        (0..rounds)
                            .filter(|_| !leaf_gradient_is_whole(keep_inputs))
                            .count()
                    })
                })
                .collect();
            victims.into_iter().map(|v| v.join().unwrap()).sum()
        })
    })
}

#[test]
fn a_join_that_keeps_its_inputs_loses_no_gradient_beside_backward_passes() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner);
    assert_eq!(leaf_gradients_lost(true, 300), 0);
}

#[test]
#[ignore = "shows the race the fix closes; timing-dependent"]
fn a_plain_join_loses_gradients_beside_backward_passes() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner);
    let lost = leaf_gradients_lost(false, 300);
    eprintln!("{lost} of 600 rounds with a plain Tensor::cat lost a part of the gradient");
    assert!(lost > 0);
}

/// A DAML learner shaped like the placing recipe's (`end-map` loss on a pose template,
/// colour-opponent first layer, feature gate, gripper and final-pose heads), on 32 x 32
/// images.
fn placing_shaped_daml() -> Daml<B> {
    let config = DamlConfig {
        policy: PolicyConfig {
            image_height: 32,
            image_width: 32,
            conv: vec![
                ConvLayerConfig {
                    filters: 16,
                    kernel: 5,
                    stride: 2,
                },
                ConvLayerConfig {
                    filters: 16,
                    kernel: 3,
                    stride: 1,
                },
            ],
            state_dim: 9,
            bias_transform_dim: 20,
            hidden: vec![50, 50],
            action_dim: 6,
            gripper: true,
            aux_poses: vec![AuxPose::Final],
            soft_argmax_scale: Some(4.0),
            first_conv_init: FirstConvInit::ColourOpponent,
            feature_gate: true,
            adapted_params: AdaptedParams::PoseTemplate,
            pose_template: true,
            ..PolicyConfig::default()
        },
        loss: LossSelection {
            name: "end-map".into(),
            options: serde_json::Value::Null,
        },
        inner_lr: 30.0,
        learn_inner_lr: true,
        seed: 5,
        ..DamlConfig::default()
    };
    Daml::new(config, &Default::default()).unwrap()
}

/// Every value of a meta-gradient and its losses, as bits.
fn bits(g: &MetaGradients<B>) -> Vec<u64> {
    let s = &g.stats;
    g.theta
        .iter()
        .chain(&g.psi)
        .chain(&g.inner_lr)
        .flat_map(|t| t.clone().into_data().to_vec::<f32>().unwrap())
        .map(|v| u64::from(v.to_bits()))
        .chain([s.meta_loss, s.bc_loss, s.aux_loss, s.inner_loss].map(f64::to_bits))
        .collect()
}

/// Of `rounds` meta-gradients computed beside two sweepers, how many differ from the one
/// computed alone.
fn meta_gradients_that_differ(rounds: usize) -> usize {
    let learner = placing_shaped_daml();
    let shape = DummyBatchShape {
        tasks: 4,
        frames: 10,
        height: 32,
        width: 32,
        state_dim: 9,
        action_dim: 6,
        gripper: true,
        contact_pose: false,
    };
    let batch = dummy_meta_batch_shaped(&shape, 3);
    let alone = bits(&learner.meta_gradients(&batch).unwrap());
    beside_sweepers(2, || {
        (0..rounds)
            .filter(|_| bits(&learner.meta_gradients(&batch).unwrap()) != alone)
            .count()
    })
}

#[test]
fn a_meta_gradient_keeps_its_bits_beside_other_threads_backward_passes() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner);
    assert_eq!(meta_gradients_that_differ(60), 0);
}
