//! DAML learns to tell *which* object the human video shows (the decision Table 1 turns
//! on) on the synthetic problem of `support/which_object.rs`: the policy's loss after
//! adapting on the task's own video falls far below its loss after adapting on the
//! mirrored task's video (the same two objects, roles swapped).

use crate::support;

use daml_core::MetaLearner;
use daml_learners::Daml;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::which_object::{config, held_out, measure, training_batch, Measure, Problem, B};

#[test]
fn adaptation_on_the_video_identifies_the_target_object() {
    let problem = Problem::default();
    let device = Default::default();
    let mut learner = Daml::<B>::new(config(&problem), &device).unwrap();
    let test = held_out(&problem, 64);
    let before = measure(&learner, &test);
    let mut rng = ChaCha8Rng::seed_from_u64(problem.seed + 100);
    // When identification is learned depends on the trajectory, and the trajectory on
    // rounding: the same code with three layer norms that agree to 1e-15 in f64 (burn's
    // reductions, the fused ops with f32 sums, the fused ops with f64 sums) reached 97 %,
    // 78 % and 61 % at iteration 1,000, and the last one 84 % at 1,500 and 98 % at 1,750
    // (`cargo run -p daml-learners --features diagnostics --example which_object -- 2000 every=250`). So the test
    // meta-trains in rounds of 250 iterations, up to 2,000, and stops at the first round
    // that identifies.
    let identifies = |m: &Measure| {
        m.identification >= 0.8 && m.own < 0.5 * m.mirrored && m.own < 0.5 * m.unadapted
    };
    let mut after = before;
    let mut iterations = 0;
    while iterations < 2000 && !identifies(&after) {
        for _ in 0..250 {
            learner
                .meta_train_step(&training_batch(&mut rng, &problem, 8))
                .unwrap();
        }
        iterations += 250;
        after = measure(&learner, &test);
    }
    eprintln!("before meta-training: {before:?}\nafter {iterations} iterations: {after:?}");
    assert!(
        iterations > 0,
        "the untrained policy already identifies: {before:?}"
    );
    assert!(
        after.identification >= 0.8,
        "identification {:.2} (chance 0.5) after {iterations} iterations",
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
