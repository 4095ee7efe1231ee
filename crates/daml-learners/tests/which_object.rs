//! DAML learns to tell *which* object the human video shows (the decision Table 1 turns
//! on) on the synthetic problem of `support/which_object.rs`: the policy's loss after
//! adapting on the task's own video falls far below its loss after adapting on the
//! mirrored task's video (the same two objects, roles swapped).

mod support;

use daml_core::MetaLearner;
use daml_learners::Daml;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::which_object::{config, held_out, measure, training_batch, Problem, B};

#[test]
fn adaptation_on_the_video_identifies_the_target_object() {
    let problem = Problem::default();
    let device = Default::default();
    let mut learner = Daml::<B>::new(config(&problem), &device).unwrap();
    let test = held_out(&problem, 64);
    let before = measure(&learner, &test);
    let mut rng = ChaCha8Rng::seed_from_u64(problem.seed + 100);
    for _ in 0..1000 {
        learner
            .meta_train_step(&training_batch(&mut rng, &problem, 8))
            .unwrap();
    }
    let after = measure(&learner, &test);
    eprintln!("before meta-training: {before:?}\nafter 1,000 iterations: {after:?}");
    // Measured (seeded, dev profile): identification 62 % before, at chance up to iteration
    // 500, then 66, 81, 91, 94 and 97 % at 600-1,000 (`cargo run -p daml-learners --example
    // which_object -- 1000 every=100`). When it is learned is sensitive to the details
    // (an earlier version of the square geometry learned by iteration 500), hence the margin.
    assert!(
        after.identification >= 0.8,
        "identification {:.2} (chance 0.5)",
        after.identification
    );
    assert!(
        after.own < 0.5 * after.mirrored,
        "own video {:.4} against the mirrored task's {:.4}",
        after.own,
        after.mirrored
    );
    assert!(after.own < 0.5 * after.unadapted, "{after:?}");
}
