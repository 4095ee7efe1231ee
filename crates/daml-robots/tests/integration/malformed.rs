//! Bad URDF input gives an error that names the file, never a panic.

use std::path::Path;

use daml_robots::{human_arm, robot_from_file, ArmSpec, HumanArmDims, RobotError, UrdfArm};

fn spec() -> ArmSpec {
    ArmSpec {
        name: String::new(),
        base_link: "a".into(),
        tool_link: "c".into(),
        home: None,
    }
}

#[test]
fn missing_file_names_the_path() {
    let err = robot_from_file(Path::new("/nonexistent/robot.urdf"), "pr2").unwrap_err();
    assert!(matches!(err, RobotError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/robot.urdf"), "{err}");
}

#[test]
fn malformed_xml_names_the_origin() {
    for text in [
        "<robot name=\"x\"><link name=\"a\"></robot>",
        "not xml at all",
        "",
        "<robot><joint name=\"j\" type=\"revolute\"></joint></robot>",
    ] {
        let err = UrdfArm::from_urdf_str(text, "broken.urdf", &spec()).unwrap_err();
        assert!(err.to_string().contains("broken.urdf"), "{err}");
    }
}

#[test]
fn malformed_file_on_disk_is_an_error() {
    let dir = std::env::temp_dir().join(format!("daml-robots-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.urdf");
    std::fs::write(
        &path,
        "<robot name=\"r\"><link name=\"base_link\"/><joint name=\"j\"",
    )
    .unwrap();
    let err = robot_from_file(&path, "pr2").unwrap_err();
    assert!(err.to_string().contains("bad.urdf"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

const TWO_LINKS: &str = r#"<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="JOINT2TYPE"><parent link="b"/><child link="c"/><axis xyz="AXIS"/>
    <limit lower="LOWER" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;

fn variant(kind: &str, axis: &str, lower: &str) -> String {
    TWO_LINKS
        .replace("JOINT2TYPE", kind)
        .replace("AXIS", axis)
        .replace("LOWER", lower)
}

#[test]
fn structural_problems_are_named() {
    assert!(
        UrdfArm::from_urdf_str(&variant("revolute", "0 1 0", "-1"), "ok.urdf", &spec()).is_ok()
    );
    let missing = ArmSpec {
        tool_link: "nope".into(),
        ..spec()
    };
    let err = UrdfArm::from_urdf_str(&variant("revolute", "0 1 0", "-1"), "m.urdf", &missing)
        .unwrap_err();
    assert!(
        matches!(err, RobotError::MissingLink { .. }) && err.to_string().contains("nope"),
        "{err}"
    );
    let reversed = ArmSpec {
        base_link: "c".into(),
        tool_link: "a".into(),
        ..spec()
    };
    let err = UrdfArm::from_urdf_str(&variant("revolute", "0 1 0", "-1"), "m.urdf", &reversed)
        .unwrap_err();
    assert!(matches!(err, RobotError::NoChain { .. }), "{err}");
    let err =
        UrdfArm::from_urdf_str(&variant("floating", "0 1 0", "-1"), "f.urdf", &spec()).unwrap_err();
    assert!(matches!(err, RobotError::UnsupportedJoint { .. }), "{err}");
    let err =
        UrdfArm::from_urdf_str(&variant("revolute", "0 0 0", "-1"), "z.urdf", &spec()).unwrap_err();
    assert!(
        matches!(err, RobotError::BadJoint { .. }) && err.to_string().contains("j2"),
        "{err}"
    );
    let err =
        UrdfArm::from_urdf_str(&variant("revolute", "0 1 0", "2"), "l.urdf", &spec()).unwrap_err();
    assert!(err.to_string().contains("lower limit"), "{err}");
}

#[test]
fn impossible_human_dimensions_are_rejected() {
    let err = human_arm(&HumanArmDims {
        forearm: -0.2,
        ..Default::default()
    })
    .unwrap_err();
    assert!(err.to_string().contains("forearm"), "{err}");
    assert!(human_arm(&HumanArmDims {
        upper_arm: f64::NAN,
        ..Default::default()
    })
    .is_err());
}

#[test]
fn the_default_human_urdf_files_are_the_generators_output() {
    let read = |name: &str| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../robots/human")
            .join(name);
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    };
    let dims = HumanArmDims::default();
    assert_eq!(
        read("human_arm.urdf"),
        daml_robots::human_arm_urdf(&dims).unwrap(),
        "regenerate with: cargo run -p daml-robots --example write_human_urdf -- robots/human/human_arm.urdf"
    );
    assert_eq!(
        read("human_arm_portable.urdf"),
        daml_robots::human_arm_urdf_portable(&dims).unwrap(),
        "regenerate with: cargo run -p daml-robots --example write_human_urdf -- --portable robots/human/human_arm_portable.urdf"
    );
}
