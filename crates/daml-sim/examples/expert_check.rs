//! Runs the scripted expert (or a human demonstrator) on a few episodes of a scene and writes
//! the first and last frames of episode 0:
//! `cargo run -p daml-sim --example expert_check -- SCENE DOMAIN EPISODES OUT_PREFIX`.

use daml_sim::*;

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene = SceneKind::parse(args.first().map_or("pushing", |s| s.as_str()))?;
    let domain = Domain::parse(args.get(1).map_or("robot", |s| s.as_str()))?;
    let episodes: u64 = args.get(2).map_or(Ok(10), |s| s.parse())?;
    let out = args.get(3).cloned().unwrap_or_else(|| "/tmp/sim".into());
    let config = SimConfig {
        resolution: daml_render::Resolution {
            width: 128,
            height: 128,
        },
        ..Default::default()
    };
    let mut counts = OutcomeCounts::default();
    for seed in 0..episodes {
        let task = sample_task(scene, scene.default_object_set(), Split::Train, seed)?;
        let actor = if domain.is_human() {
            ActorSpec::Human {
                demonstrator: demonstrator((seed % 8) as u32),
                robot: "pr2".into(),
            }
        } else {
            ActorSpec::Robot {
                name: "pr2".into(),
                arm: None,
            }
        };
        let mut world = World::new(&task, domain, actor, &config, seed)?;
        if seed == 0 {
            world
                .render()?
                .write_png(std::path::Path::new(&format!("{out}-start.png")))?;
        }
        let o = run_expert(&mut world)?;
        if seed == 0 {
            world
                .render()?
                .write_png(std::path::Path::new(&format!("{out}-end.png")))?;
        }
        if !o.success() {
            println!("seed {seed}: {:?} {}", o.kind, o.reason);
        }
        counts.add(&o);
    }
    println!("{}", serde_json::to_string(&counts)?);
    Ok(())
}
