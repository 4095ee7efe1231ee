//! The synthetic "which object?" probe of task identification (see
//! `tests/integration/support/which_object.rs`), as a command for exploring settings.
//!
//! Printed every `every` iterations on 64 held-out tasks: the behavioural-cloning loss
//! after adapting on the task's own video, on the mirrored task's video (the same squares,
//! roles swapped) and unadapted, and the share of tasks where the own video beats the
//! mirrored one (identification; chance 50 %).
//!
//! ```text
//! cargo run -p daml-learners --features diagnostics --example which_object -- [iterations] [key=value ...]
//! ```
//! keys: `loss` (an adaptation loss's registry name: temporal, linear, end-point, ...), `alpha` (inner step size), `steps` (inner steps),
//! `filters`, `size`, `every`, `seed`, `gate` (0|1: `PolicyConfig::feature_gate`),
//! `hues` (random hues at least this many turns apart instead of six colours; held-out
//! colours then are new), `groups` (with `placing=1`: training colours from this many fixed
//! triples, as the placing scene's 43 groups of containers), `arm` (0|1:
//! the robot frames show the arm on a straight path to the target, the copycat cue; with
//! `placing=1` a gripper holding the item), `human_arm` (0|1, with `placing=1`: a forearm
//! carries the item in the human video),
//! `mixture` (0|1: a 20-mode mixture action head; the losses printed are then its NLL),
//! `convs` (`cpu`: the cpu preset's three 3x3 layers with strides 2, 2, 1; `s211`: strides
//! 2, 1, 1; `s122`: strides 1, 2, 2), `placing` (0|1:
//! the placing analog, three static squares and a small item carried onto the target; see
//! `Problem::placing`; identification chance is then 50 % against the swapped task), `null`
//! (0|1: `PolicyConfig::soft_argmax_null`), `pairwise` (0|1: the temporal loss's
//! `pairwise_distances`, squared distances between every two channels' points), `adapt`
//! (`all`|`gate`: `PolicyConfig::adapted_params`), `attention` (0|1: a final-pose head on one
//! attended feature point, only its attention logits adapted; with `placing=1`, e.g.
//! `loss=end-point`), `template` (0|1: the same head on the point of an adapted template on the
//! first conv layer's activations, `PolicyConfig::pose_template`, only the template adapted;
//! e.g. `loss=end-point` or `loss=end-map`),
//! `hold` (0|1: the `end-point` loss's `hold_features`), `mass` (0|1: the `temporal` and
//! `linear` losses' `template_mass`, the template map's mass around each feature point as
//! more inputs; with `template=1`), `bias` (0|1: the `temporal` loss's `bias`),
//! `learn_alpha` (0|1, default 1: meta-learn the inner step size; 0 keeps `alpha`),
//! `pose` (0|1: a final-pose head on all feature points, supervised on the first frame with
//! weight 5, as the placing scene's; see `Problem::final_pose`).

#[path = "../tests/integration/support/mod.rs"]
mod support;

use daml_core::MetaLearner;
use daml_learners::Daml;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::which_object::{config, held_out, measure, training_batch, Problem, B};

fn flag(v: &str) -> bool {
    v == "1" || v == "true"
}

/// (iterations, report every, problem) from the command line.
fn parse() -> Result<(usize, usize, Problem), String> {
    let (mut iterations, mut every, mut o) = (1000, 100, Problem::default());
    let bad = |k: &str, v: &str| format!("bad value '{v}' for '{k}'");
    for arg in std::env::args().skip(1) {
        match arg.split_once('=') {
            None => iterations = arg.parse().map_err(|_| bad("iterations", &arg))?,
            Some((k, v)) => match k {
                "loss" => o.loss = v.into(),
                "alpha" => o.alpha = v.parse().map_err(|_| bad(k, v))?,
                "steps" => o.steps = v.parse().map_err(|_| bad(k, v))?,
                "filters" => o.filters = v.parse().map_err(|_| bad(k, v))?,
                "size" => o.size = v.parse().map_err(|_| bad(k, v))?,
                "every" => every = v.parse().map_err(|_| bad(k, v))?,
                "seed" => o.seed = v.parse().map_err(|_| bad(k, v))?,
                "gate" => o.gate = flag(v),
                "hues" => o.hue_distance = Some(v.parse().map_err(|_| bad(k, v))?),
                "groups" => o.groups = Some(v.parse().map_err(|_| bad(k, v))?),
                "arm" => o.arm = flag(v),
                "human_arm" => o.human_arm = flag(v),
                "mixture" => o.mixture = flag(v),
                "convs" => {
                    o.strides = match v {
                        "cpu" => Some([2, 2, 1]),
                        "s211" => Some([2, 1, 1]),
                        "s122" => Some([1, 2, 2]),
                        _ => return Err(bad(k, v)),
                    }
                }
                "placing" => o.placing = flag(v),
                "null" => o.null = flag(v),
                "pairwise" => o.pairwise = flag(v),
                "attention" => o.pose_attention = flag(v),
                "template" => o.pose_template = flag(v),
                "hold" => o.hold_features = flag(v),
                "mass" => o.template_mass = flag(v),
                "bias" => o.loss_bias = flag(v),
                "learn_alpha" => o.learn_alpha = flag(v),
                "pose" => o.final_pose = flag(v),
                "adapt" => {
                    o.adapted = match v {
                        "all" => daml_nn::AdaptedParams::All,
                        "gate" => daml_nn::AdaptedParams::FeatureGate,
                        _ => return Err(bad(k, v)),
                    }
                }
                _ => return Err(format!("unknown key '{k}'")),
            },
        }
    }
    if every == 0 {
        return Err("every must be at least 1".into());
    }
    Ok((iterations, every, o))
}

fn main() {
    let (iterations, every, o) = match parse() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("which_object: {e}");
            std::process::exit(2);
        }
    };
    let device = Default::default();
    let mut learner = match Daml::<B>::new(config(&o), &device) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("which_object: {e}");
            std::process::exit(2);
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed + 100);
    let test = held_out(&o, 64);
    let started = std::time::Instant::now();
    for it in 0..=iterations {
        if it % every == 0 {
            let m = measure(&learner, &test);
            println!(
                "it {it:5}  own {:.4}  mirrored {:.4}  unadapted {:.4}  identification {:.0} %  alpha {:.3}  ({:.0} s)",
                m.own,
                m.mirrored,
                m.unadapted,
                100.0 * m.identification,
                learner.state().inner_lr,
                started.elapsed().as_secs_f64()
            );
        }
        if it < iterations {
            if let Err(e) = learner.meta_train_step(&training_batch(&mut rng, &o, 8)) {
                eprintln!("which_object: iteration {it}: {e}");
                std::process::exit(1);
            }
        }
    }
}
