//! Demo files: write/read round trip and every kind of bad input.

use crate::common;

use std::path::Path;

use daml_data::file::{depth_image, rgb_image, topics, DemoWriter};
use daml_data::{
    decode_demo, encode_demo, read_demo_file, write_demo_file, DataError, Demo, StoredDemo,
};

fn encode(demo: &Demo, index: u32) -> (StoredDemo, Vec<u8>) {
    let stored = StoredDemo::from_demo(demo, index).unwrap();
    let bytes = encode_demo(&stored, Path::new("mem.mcap")).unwrap();
    (stored, bytes)
}

#[test]
fn round_trip_is_exact_up_to_rgb_quantisation() {
    for depth in [false, true] {
        let (robot, human) = common::two_demos(depth);
        for (i, demo) in [robot, human].into_iter().enumerate() {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("d.mcap");
            let info =
                write_demo_file(&path, &StoredDemo::from_demo(&demo, i as u32).unwrap()).unwrap();
            assert_eq!(info.bytes, std::fs::metadata(&path).unwrap().len());
            let back = read_demo_file(&path).unwrap();
            assert_eq!(back.header.demo_index, i as u32);
            let back = back.to_demo();
            assert_eq!(back.meta(), demo.meta());
            let (a, b) = (demo.frames(), back.frames());
            assert_eq!(
                (a.t, a.channels, a.height, a.width),
                (b.t, b.channels, b.height, b.width)
            );
            let worst = a
                .data
                .iter()
                .zip(&b.data)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(worst <= 0.5 / 255.0 + 1e-6, "rgb error {worst}");
            assert_eq!(
                demo.depth(),
                back.depth(),
                "depth is stored as f32 without loss"
            );
            match (&demo, &back) {
                (Demo::Robot(x), Demo::Robot(y)) => {
                    assert_eq!(x.states, y.states);
                    assert_eq!(x.actions, y.actions);
                    assert_eq!(x.gripper, y.gripper);
                    assert_eq!(x.final_pose, y.final_pose);
                    assert_eq!(x.contact_pose, y.contact_pose);
                    assert!(!y.gripper.is_empty());
                }
                (Demo::Human(_), Demo::Human(_)) => {}
                _ => panic!("demo type changed in the round trip"),
            }
        }
    }
}

#[test]
fn encoding_is_deterministic_and_quantisation_is_stable() {
    let (robot, _) = common::two_demos(true);
    let (stored, a) = encode(&robot, 3);
    let (_, b) = encode(&robot, 3);
    assert_eq!(
        a, b,
        "same demo, same bytes (so content hashes are reproducible)"
    );
    // Re-encoding the decoded demo reproduces the same bytes: quantisation is idempotent.
    let again = StoredDemo::from_demo(&stored.to_demo(), 3).unwrap();
    assert_eq!(again.rgb, stored.rgb);
    assert_eq!(encode_demo(&again, Path::new("x")).unwrap(), a);
}

#[test]
fn invalid_demo_is_refused_before_writing() {
    let (mut robot, _) = common::two_demos(false);
    if let Demo::Robot(r) = &mut robot {
        r.actions.data[0] = f32::INFINITY;
    }
    let err = StoredDemo::from_demo(&robot, 0).unwrap_err();
    assert!(matches!(err, DataError::InvalidDemo { .. }), "{err}");
    let (mut human, _) = common::two_demos(false);
    if let Demo::Robot(r) = &mut human {
        r.meta.domain = "human-same-view".into();
    }
    assert!(
        StoredDemo::from_demo(&human, 0).is_err(),
        "a robot demo labelled human is refused"
    );
}

#[test]
fn truncated_file_is_an_error_naming_the_file() {
    let (robot, _) = common::two_demos(false);
    let (_, bytes) = encode(&robot, 0);
    let path = Path::new("/data/task/robot-0000.mcap");
    for cut in [
        0,
        4,
        8,
        30,
        bytes.len() / 3,
        bytes.len() / 2,
        bytes.len() - 40,
        bytes.len() - 1,
    ] {
        let err = decode_demo(&bytes[..cut], path).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("/data/task/robot-0000.mcap"),
            "cut {cut}: {msg}"
        );
        assert!(
            matches!(
                err,
                DataError::Mcap { .. }
                    | DataError::Corrupt { .. }
                    | DataError::MissingChannel { .. }
            ),
            "cut {cut}: {msg}"
        );
    }
    // Reading from disk names the file too.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("short.mcap");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    assert!(read_demo_file(&p)
        .unwrap_err()
        .to_string()
        .contains("short.mcap"));
}

#[test]
fn corrupted_bytes_are_errors_not_panics() {
    let (robot, _) = common::two_demos(true);
    let (_, bytes) = encode(&robot, 0);
    let path = Path::new("bad.mcap");
    // A flipped byte in the middle of the data section (inside a compressed, CRC-checked chunk).
    let mut b = bytes.clone();
    let mid = b.len() / 2;
    b[mid] ^= 0x5a;
    let err = decode_demo(&b, path).unwrap_err();
    assert!(err.to_string().contains("bad.mcap"), "{err}");
    // Flips anywhere: never a panic; wherever the data are read, an error.
    let mut errors = 0;
    for pos in (0..bytes.len()).step_by(97) {
        let mut b = bytes.clone();
        b[pos] ^= 0xff;
        match decode_demo(&b, path) {
            Err(e) => {
                errors += 1;
                assert!(e.to_string().contains("bad.mcap"));
            }
            // Bytes only the summary section or an index uses may change without the
            // streaming reader noticing; the content must then be the original one.
            Ok(d) => assert_eq!(
                encode_demo(&d, path).unwrap(),
                bytes,
                "flip at {pos} changed the content silently"
            ),
        }
    }
    assert!(errors > 0);
    // Not an MCAP file at all.
    assert!(matches!(
        decode_demo(b"hello, this is not an mcap file at all", path),
        Err(DataError::Mcap { .. })
    ));
}

/// Writes a file by hand: a valid header for `stored`, then the parts `f` chooses.
fn handmade(stored: &StoredDemo, f: impl FnOnce(&mut DemoWriter)) -> Vec<u8> {
    let mut w = DemoWriter::new(Path::new("hand.mcap")).unwrap();
    w.metadata(stored.header.to_map()).unwrap();
    f(&mut w);
    w.finish().unwrap()
}

fn write_steps(w: &mut DemoWriter, s: &StoredDemo, skip: &str) {
    let h = &s.header;
    for i in 0..h.frames {
        if skip != topics::RGB {
            w.image(
                topics::RGB,
                i,
                &rgb_image(i, h.width, h.height, s.rgb_interleaved(i)),
            )
            .unwrap();
        }
        if skip != topics::STATE {
            w.vector(
                topics::STATE,
                i,
                &s.states[i * h.state_dim..(i + 1) * h.state_dim],
            )
            .unwrap();
        }
        if skip != topics::ACTION {
            w.vector(
                topics::ACTION,
                i,
                &s.actions[i * h.action_dim..(i + 1) * h.action_dim],
            )
            .unwrap();
        }
        if skip != topics::GRIPPER {
            w.gripper(i, s.gripper[i]).unwrap();
        }
    }
}

#[test]
fn handmade_complete_file_decodes() {
    let (robot, _) = common::two_demos(false);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    let bytes = handmade(&stored, |w| write_steps(w, &stored, ""));
    assert_eq!(decode_demo(&bytes, Path::new("hand.mcap")).unwrap(), stored);
}

#[test]
fn missing_channel_is_named() {
    let (robot, _) = common::two_demos(false);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    for topic in [topics::RGB, topics::STATE, topics::ACTION, topics::GRIPPER] {
        let bytes = handmade(&stored, |w| write_steps(w, &stored, topic));
        match decode_demo(&bytes, Path::new("hand.mcap")) {
            Err(DataError::MissingChannel { path, topic: t }) => {
                assert_eq!(t, topic);
                assert_eq!(path, Path::new("hand.mcap"));
            }
            other => panic!("{topic}: expected a missing channel, got {other:?}"),
        }
    }
    // Depth declared but absent.
    let (robot, _) = common::two_demos(true);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    let bytes = handmade(&stored, |w| write_steps(w, &stored, ""));
    let err = decode_demo(&bytes, Path::new("hand.mcap")).unwrap_err();
    assert!(
        matches!(&err, DataError::MissingChannel { topic, .. } if topic == topics::DEPTH),
        "{err}"
    );
}

#[test]
fn missing_or_extra_messages_are_errors() {
    let (robot, _) = common::two_demos(false);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    let n = stored.header.frames;
    // One state message short.
    let bytes = handmade(&stored, |w| {
        write_steps(w, &stored, topics::STATE);
        for i in 0..n - 1 {
            w.vector(topics::STATE, i, &stored.states[i * 9..(i + 1) * 9])
                .unwrap();
        }
    });
    let err = decode_demo(&bytes, Path::new("hand.mcap")).unwrap_err();
    assert!(
        err.to_string().contains(&format!("{} messages", n - 1)),
        "{err}"
    );
    // A step beyond the declared frames.
    let bytes = handmade(&stored, |w| {
        write_steps(w, &stored, "");
        w.gripper(n, 1.0).unwrap();
    });
    assert!(decode_demo(&bytes, Path::new("hand.mcap"))
        .unwrap_err()
        .to_string()
        .contains("beyond the declared frames"));
    // A state of the wrong dimension.
    let bytes = handmade(&stored, |w| {
        write_steps(w, &stored, topics::STATE);
        for i in 0..n {
            w.vector(topics::STATE, i, &[0.0; 4]).unwrap();
        }
    });
    assert!(decode_demo(&bytes, Path::new("hand.mcap"))
        .unwrap_err()
        .to_string()
        .contains("has 4 values, expected 9"));
}

#[test]
fn image_of_wrong_size_is_named() {
    let (robot, _) = common::two_demos(true);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    let h = stored.header.clone();
    type WriteImages<'a> = Box<dyn Fn(&mut DemoWriter, usize) + 'a>;
    let cases: Vec<(&str, WriteImages)> = vec![
        // RGB one pixel narrower than the metadata says, at frame 2.
        (
            topics::RGB,
            Box::new(|w: &mut DemoWriter, i: usize| {
                let img = if i == 2 {
                    rgb_image(
                        i,
                        h.width - 1,
                        h.height,
                        vec![0; 3 * (h.width - 1) * h.height],
                    )
                } else {
                    rgb_image(i, h.width, h.height, stored.rgb_interleaved(i))
                };
                w.image(topics::RGB, i, &img).unwrap();
                let plane = h.width * h.height;
                w.image(
                    topics::DEPTH,
                    i,
                    &depth_image(
                        i,
                        h.width,
                        h.height,
                        &stored.depth.as_ref().unwrap()[i * plane..(i + 1) * plane],
                    ),
                )
                .unwrap();
            }),
        ),
        // Depth with too few data bytes for its declared size, at frame 2.
        (
            topics::DEPTH,
            Box::new(|w: &mut DemoWriter, i: usize| {
                w.image(
                    topics::RGB,
                    i,
                    &rgb_image(i, h.width, h.height, stored.rgb_interleaved(i)),
                )
                .unwrap();
                let plane = h.width * h.height;
                let mut img = depth_image(
                    i,
                    h.width,
                    h.height,
                    &stored.depth.as_ref().unwrap()[i * plane..(i + 1) * plane],
                );
                if i == 2 {
                    img.data = img.data.slice(..img.data.len() - 8);
                }
                w.image(topics::DEPTH, i, &img).unwrap();
            }),
        ),
    ];
    for (topic, write_images) in cases {
        let bytes = handmade(&stored, |w| {
            for i in 0..h.frames {
                write_images(w, i);
                w.vector(topics::STATE, i, &stored.states[i * 9..(i + 1) * 9])
                    .unwrap();
                w.vector(topics::ACTION, i, &stored.actions[i * 6..(i + 1) * 6])
                    .unwrap();
                w.gripper(i, stored.gripper[i]).unwrap();
            }
        });
        match decode_demo(&bytes, Path::new("img.mcap")) {
            Err(e @ DataError::ImageSize { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("img.mcap") && msg.contains(topic) && msg.contains("message 2"),
                    "{msg}"
                );
            }
            other => panic!("{topic}: expected an image size error, got {other:?}"),
        }
    }
}

#[test]
fn missing_or_bad_metadata_is_an_error() {
    let (robot, _) = common::two_demos(false);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    let mut w = DemoWriter::new(Path::new("m.mcap")).unwrap();
    write_steps(&mut w, &stored, "");
    let bytes = w.finish().unwrap();
    assert!(decode_demo(&bytes, Path::new("m.mcap"))
        .unwrap_err()
        .to_string()
        .contains("no 'daml.demo' metadata record"));

    let mut map = stored.header.to_map();
    map.insert("frames".into(), "many".into());
    let mut w = DemoWriter::new(Path::new("m.mcap")).unwrap();
    w.metadata(map.clone()).unwrap();
    let err = decode_demo(&w.finish().unwrap(), Path::new("m.mcap")).unwrap_err();
    assert!(
        err.to_string().contains("checksum"),
        "a changed entry breaks the checksum: {err}"
    );
    daml_data::file::seal_metadata(&mut map);
    let mut w = DemoWriter::new(Path::new("m.mcap")).unwrap();
    w.metadata(map).unwrap();
    let err = decode_demo(&w.finish().unwrap(), Path::new("m.mcap")).unwrap_err();
    assert!(err.to_string().contains("'frames' = 'many'"), "{err}");

    let mut map = stored.header.to_map();
    map.remove("seed");
    daml_data::file::seal_metadata(&mut map);
    let mut w = DemoWriter::new(Path::new("m.mcap")).unwrap();
    w.metadata(map).unwrap();
    assert!(decode_demo(&w.finish().unwrap(), Path::new("m.mcap"))
        .unwrap_err()
        .to_string()
        .contains("lacks 'seed'"));
}

#[test]
fn metadata_record_has_every_field_the_issue_lists() {
    let (robot, _) = common::two_demos(false);
    let stored = StoredDemo::from_demo(&robot, 0).unwrap();
    let map = stored.header.to_map();
    for key in [
        "scene",
        "task_id",
        "objects",
        "domain",
        "background",
        "demonstrator",
        "robot",
        "kind",
        "contact_pose",
        "final_pose",
        "seed",
        "generator",
    ] {
        assert!(
            map.get(key).is_some_and(|v| !v.is_empty()),
            "{key}: {map:?}"
        );
    }
    assert_eq!(map["kind"], "teleoperated");
    assert_eq!(map["robot"], "pr2");
}
