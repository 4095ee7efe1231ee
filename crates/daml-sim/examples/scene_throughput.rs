//! Rendering and simulation throughput on the real scenes:
//! `cargo run --release -p daml-sim --example scene_throughput -- [frames]`.
//! For each scene, collects the render scenes of expert episodes, then renders them with
//! rayon over frames (`RAYON_NUM_THREADS` picks the cores) and times demo recording.
//! Prints one JSON line per scene.

use std::time::Instant;

use daml_sim::*;

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let frames: usize = std::env::args().nth(1).map_or(Ok(4000), |a| a.parse())?;
    let config = SimConfig::default();
    for scene in SceneKind::ALL {
        let mut jobs = Vec::new();
        let mut seed = 0;
        let physics_start = Instant::now();
        let mut steps = 0;
        while jobs.len() < frames {
            let task = sample_task(scene, scene.default_object_set(), Split::Train, seed)?;
            let mut world = World::new(
                &task,
                Domain::Robot,
                ActorSpec::Robot {
                    name: "pr2".into(),
                    arm: None,
                },
                &config,
                seed,
            )?;
            let mut expert = Expert::for_world(&world);
            for _ in 0..world.episode_steps() {
                jobs.push((world.render_scene()?, *world.camera()));
                let c = expert.command(&mut world)?;
                world.step_twist(&c.twist, c.gripper_close)?;
                steps += 1;
            }
            seed += 1;
        }
        let sim_secs = physics_start.elapsed().as_secs_f64();
        jobs.truncate(frames);
        let solids =
            jobs.iter().map(|(s, _)| s.objects.len()).sum::<usize>() as f64 / jobs.len() as f64;
        let t = Instant::now();
        let images = daml_render::render_batch(&jobs, config.resolution, scene.has_depth())?;
        let secs = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let task = sample_task(scene, scene.default_object_set(), Split::Train, 99)?;
        let (demo, _) = record_robot_demo(&task, "pr2", RobotDemoKind::Teleoperated, &config, 99)?;
        let demo_secs = t.elapsed().as_secs_f64();
        println!(
            "{{\"scene\": \"{}\", \"frames\": {}, \"mean_solids\": {solids:.1}, \"threads\": {}, \"render_frames_per_second\": {:.0}, \"sim_and_scene_building_steps_per_second\": {:.0}, \"one_demo_seconds\": {demo_secs:.3}, \"demo_steps\": {}}}",
            scene.name(),
            images.len(),
            rayon::current_num_threads(),
            images.len() as f64 / secs,
            steps as f64 / sim_secs,
            demo.len()
        );
    }
    Ok(())
}
