//! Golden image hashes and basic properties of the renderer.

use daml_render::demo_scene::demo_scene;
use daml_render::{render, render_batch, render_parallel_rows, Camera, Resolution};

#[test]
fn demo_scene_matches_its_golden_hash() {
    let (scene, camera) = demo_scene();
    let img = render(&scene, &camera, Resolution::CPU, true).unwrap();
    assert_eq!(img.rgb.len(), 3 * 64 * 64);
    // Update only after looking at the picture (`paper_repro sim render`).
    assert_eq!(img.digest(), GOLDEN_64, "digest {:#x}", img.digest());
}

const GOLDEN_64: u64 = 0xc945_9674_9733_b0ef;

#[test]
fn parallel_and_batched_rendering_match_the_serial_result() {
    let (scene, camera) = demo_scene();
    let res = Resolution {
        width: 100,
        height: 90,
    };
    let a = render(&scene, &camera, res, true).unwrap();
    let b = render_parallel_rows(&scene, &camera, res, true).unwrap();
    assert_eq!(a, b);
    let batch = render_batch(&[(scene.clone(), camera), (scene, camera)], res, true).unwrap();
    assert_eq!(batch[0], a);
    assert_eq!(batch[1], a);
}

#[test]
fn image_shows_the_scene_and_depth_orders_it() {
    let (scene, camera) = demo_scene();
    let img = render(&scene, &camera, Resolution::CPU, true).unwrap();
    let depth = img.depth.as_ref().unwrap();
    // The centre of the view is the table, nearer than the far plane; values stay in range.
    let centre = 32 * 64 + 32;
    assert!(
        depth[centre] > 0.0 && depth[centre] < 1.0,
        "{}",
        depth[centre]
    );
    assert!(img.rgb.iter().all(|v| (0.0..=1.0).contains(v)));
    // Many distinct colours: textures and shading are present.
    let mut colours: Vec<[u8; 3]> = img.rgb8().chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 200, "{} colours", colours.len());
}

#[test]
fn moving_the_light_changes_the_shading() {
    let (mut scene, camera) = demo_scene();
    let a = render(&scene, &camera, Resolution::CPU, false).unwrap();
    scene.lighting.direction = [1.0, -1.0, 0.3];
    let b = render(&scene, &camera, Resolution::CPU, false).unwrap();
    assert_ne!(a.digest(), b.digest());
}

#[test]
fn bad_cameras_and_shapes_are_errors() {
    let (mut scene, camera) = demo_scene();
    let bad = Camera {
        target: camera.eye,
        ..camera
    };
    assert!(render(&scene, &bad, Resolution::CPU, false).is_err());
    assert!(render(
        &scene,
        &camera,
        Resolution {
            width: 0,
            height: 4
        },
        false
    )
    .is_err());
    let up = Camera {
        up: [0.75 + 0.15, 0.0, -0.75],
        ..camera
    };
    assert!(render(
        &scene,
        &Camera {
            eye: [0.0; 3],
            target: [0.0, 0.0, -1.0],
            up: [0.0, 0.0, 1.0],
            ..up
        },
        Resolution::CPU,
        false
    )
    .is_err());
    scene.objects[0].shape = daml_render::Shape::Ball { radius: -1.0 };
    assert!(render(&scene, &camera, Resolution::CPU, false).is_err());
}

#[test]
fn png_is_written() {
    let (scene, camera) = demo_scene();
    let img = render(&scene, &camera, Resolution::CPU, true).unwrap();
    let path = std::env::temp_dir().join(format!("daml-render-{}.png", std::process::id()));
    img.write_png(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    std::fs::remove_file(&path).unwrap();
    assert!(img
        .write_png(std::path::Path::new("/nonexistent/dir/x.png"))
        .unwrap_err()
        .to_string()
        .contains("/nonexistent/dir/x.png"));
}
