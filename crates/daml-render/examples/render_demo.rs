//! Writes the demo scene to a PNG (RGB with depth beside it) to look at:
//! `cargo run -p daml-render --example render_demo -- out.png [width] [height]`.

use daml_render::demo_scene::demo_scene;
use daml_render::{render, Resolution};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .ok_or("usage: render_demo OUT.png [width] [height]")?;
    let width = args.next().map(|a| a.parse()).transpose()?.unwrap_or(64);
    let height = args.next().map(|a| a.parse()).transpose()?.unwrap_or(64);
    let (scene, camera) = demo_scene();
    let img = render(&scene, &camera, Resolution { width, height }, true)?;
    img.write_png(std::path::Path::new(&out))?;
    println!("wrote {out} (digest {:#x})", img.digest());
    Ok(())
}
