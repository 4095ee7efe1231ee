//! Rendering throughput on the demo scene (20 solids), frames spread over rayon threads:
//! `cargo run --release -p daml-render --example render_throughput -- [frames] [width] [height]`.
//! Prints one JSON line. Set `RAYON_NUM_THREADS` to choose the number of cores.

use std::time::Instant;

use daml_render::demo_scene::demo_scene;
use daml_render::{render_batch, Resolution};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let frames = args.first().copied().unwrap_or(4000);
    let res = Resolution {
        width: args.get(1).copied().unwrap_or(64),
        height: args.get(2).copied().unwrap_or(64),
    };
    let (scene, camera) = demo_scene();
    // Slightly different scenes per frame so nothing is cached between them.
    let jobs: Vec<_> = (0..frames)
        .map(|i| {
            let mut s = scene.clone();
            s.objects[11].placement.translation[0] += 0.0001 * (i % 100) as f32;
            (s, camera)
        })
        .collect();
    render_batch(&jobs[..jobs.len().min(200)], res, false)?;
    for depth in [false, true] {
        let t = Instant::now();
        let images = render_batch(&jobs, res, depth)?;
        let secs = t.elapsed().as_secs_f64();
        println!(
            "{{\"frames\": {}, \"width\": {}, \"height\": {}, \"depth\": {depth}, \"threads\": {}, \"seconds\": {secs:.3}, \"frames_per_second\": {:.0}}}",
            images.len(),
            res.width,
            res.height,
            rayon::current_num_threads(),
            images.len() as f64 / secs
        );
    }
    Ok(())
}
