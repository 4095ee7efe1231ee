//! A synthetic meta-learning problem, generated here without a simulator: each task is a
//! goal position that only the action-free "human" video shows (a dot moving to the
//! goal); the robot demo's frames are blank and its actions point from the robot state to
//! the goal. Only adaptation on the human video can tell the policy where to go.

use crate::support;

use burn_ndarray::NdArray;
use daml_core::MetaLearner;
use daml_learners::{AdamConfig, Daml, DamlConfig, LossSelection};
use daml_nn::{ConvLayerConfig, PolicyConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::goal::{batch, SIZE};

type B = NdArray<f32>;

fn config(freeze_loss: bool) -> DamlConfig {
    DamlConfig {
        policy: PolicyConfig {
            image_height: SIZE,
            image_width: SIZE,
            conv: vec![ConvLayerConfig {
                filters: 4,
                kernel: 3,
                stride: 1,
            }],
            state_dim: 2,
            bias_transform_dim: 8,
            hidden: vec![32, 32],
            action_dim: 2,
            ..PolicyConfig::default()
        },
        loss: LossSelection {
            name: "temporal".into(),
            options: serde_json::json!({"layers": [{"filters": 16, "kernel": 3}, {"filters": 8, "kernel": 1}]}),
        },
        inner_lr: 0.1,
        freeze_loss,
        adam: AdamConfig {
            lr: 3e-3,
            ..AdamConfig::default()
        },
        seed: 1,
        ..DamlConfig::default()
    }
}

/// Trains a learner and returns (adapted error, unadapted error, adapted error with psi
/// reset to its initial value) on held-out tasks.
fn train_and_measure(freeze_loss: bool) -> (f64, f64, f64) {
    let device = Default::default();
    let mut learner = Daml::<B>::new(config(freeze_loss), &device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..600 {
        learner.meta_train_step(&batch(&mut rng, 8)).unwrap();
    }
    let test = batch(&mut ChaCha8Rng::seed_from_u64(99), 64);
    let adapted = learner.evaluate(&test).unwrap().bc_loss;
    let unadapted = learner
        .outer_objective(&learner.theta(), &test)
        .unwrap()
        .bc_loss;
    // The same initialisation theta with the loss parameters at their initial values.
    let mut fresh = Daml::<B>::new(config(freeze_loss), &device).unwrap();
    let n_theta = learner.theta_len();
    let psi_init: Vec<_> = fresh.params_mut()[n_theta..].to_vec();
    for (p, init) in learner.params_mut()[n_theta..].iter_mut().zip(psi_init) {
        *p = init;
    }
    let reset = learner.evaluate(&test).unwrap().bc_loss;
    (adapted, unadapted, reset)
}

#[test]
fn adaptation_from_the_human_video_solves_new_tasks() {
    let (adapted, unadapted, reset) = train_and_measure(false);
    let (frozen, ..) = train_and_measure(true);
    eprintln!(
        "held-out action MSE: adapted {adapted:.4}, unadapted {unadapted:.4}, psi reset to init {reset:.4}, meta-trained with psi frozen {frozen:.4}"
    );
    // Measured (seeded): adapted 0.011, unadapted 0.25, psi reset far worse, frozen-psi
    // meta-training 0.020 (theta learns to decode even a random loss's gradient, so the
    // learned loss buys a factor of about 1.8 here, not more).
    assert!(
        adapted < 0.1 * unadapted,
        "adapted {adapted} vs unadapted {unadapted}"
    );
    assert!(
        adapted < 0.25 * reset,
        "adapted {adapted} vs psi reset to its initial value {reset}"
    );
    assert!(
        adapted < 0.67 * frozen,
        "adapted {adapted} vs meta-trained with frozen psi {frozen}"
    );
}
