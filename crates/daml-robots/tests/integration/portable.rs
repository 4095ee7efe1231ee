//! The portable human-arm URDF (`robots/human/human_arm_portable.urdf`, for URDF tools without
//! capsules) describes the same arm as the capsule file the simulation uses
//! (`robots/human/human_arm.urdf`): the same joints, links and materials, and each capsule
//! replaced by a cylinder and two spheres that cover exactly the capsule.

use std::path::Path;

use daml_core::Pose;
use daml_robots::{human_arm_urdf, human_arm_urdf_portable, HumanArmDims};
use urdf_rs::{Geometry, Joint, Robot, Visual};

/// Tolerance for the committed files, whose default dimensions are exact in the printed digits.
const FILE_TOL: f64 = 1e-9;

fn read_text(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots/human")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn parse(text: &str) -> Robot {
    urdf_rs::read_from_string(text).unwrap_or_else(|e| panic!("urdf-rs rejects the URDF: {e}"))
}

fn is_capsule(g: &Geometry) -> bool {
    matches!(g, Geometry::Capsule { .. })
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

fn material_name(v: &Visual) -> Option<&str> {
    v.material.as_ref().map(|m| m.name.as_str())
}

/// Every way in which two joints could differ for the kinematics or a URDF tool.
fn compare_joints(a: &Joint, b: &Joint) -> Result<(), String> {
    let n = &a.name;
    let same = [
        ("name", a.name == b.name),
        ("type", a.joint_type == b.joint_type),
        ("origin xyz", a.origin.xyz == b.origin.xyz),
        ("origin rpy", a.origin.rpy == b.origin.rpy),
        ("axis", a.axis.xyz == b.axis.xyz),
        ("parent", a.parent.link == b.parent.link),
        ("child", a.child.link == b.child.link),
        ("lower limit", a.limit.lower == b.limit.lower),
        ("upper limit", a.limit.upper == b.limit.upper),
        ("effort limit", a.limit.effort == b.limit.effort),
        ("velocity limit", a.limit.velocity == b.limit.velocity),
        (
            "mimic",
            format!("{:?}", a.mimic) == format!("{:?}", b.mimic),
        ),
        (
            "dynamics",
            format!("{:?}", a.dynamics) == format!("{:?}", b.dynamics),
        ),
    ];
    match same.iter().find(|(_, ok)| !ok) {
        Some((what, _)) => Err(format!("joint '{n}': {what} differs: {a:?} vs {b:?}")),
        None => Ok(()),
    }
}

/// Checks that `parts` (three visuals of the portable link) cover the capsule `cap` exactly: a
/// cylinder with the capsule's radius, length, origin and material, and two spheres of that
/// radius centred at +-length/2 along the capsule's axis (its z axis), one at each end.
fn compare_capsule(link: &str, cap: &Visual, parts: &[Visual], tol: f64) -> Result<(), String> {
    let Geometry::Capsule { radius, length } = cap.geometry else {
        return Err(format!("link '{link}': not a capsule"));
    };
    let cylinders: Vec<_> = parts
        .iter()
        .filter(|v| matches!(v.geometry, Geometry::Cylinder { .. }))
        .collect();
    let spheres: Vec<_> = parts
        .iter()
        .filter(|v| matches!(v.geometry, Geometry::Sphere { .. }))
        .collect();
    if parts.len() != 3 || cylinders.len() != 1 || spheres.len() != 2 {
        return Err(format!(
            "link '{link}': capsule must become one cylinder and two spheres, got {parts:?}"
        ));
    }
    let cyl = cylinders[0];
    if let Geometry::Cylinder {
        radius: r,
        length: l,
    } = cyl.geometry
    {
        if (r - radius).abs() > tol || (l - length).abs() > tol {
            return Err(format!(
                "link '{link}': cylinder r={r} l={l}, capsule r={radius} l={length}"
            ));
        }
    }
    if !close(cyl.origin.xyz.0, cap.origin.xyz.0, tol)
        || !close(cyl.origin.rpy.0, cap.origin.rpy.0, tol)
    {
        return Err(format!(
            "link '{link}': cylinder origin {:?}, capsule origin {:?}",
            cyl.origin, cap.origin
        ));
    }
    // The capsule's axis is its frame's z axis; its end centres in the link frame:
    let frame = Pose::from_rpy(cap.origin.rpy.0, cap.origin.xyz.0);
    let ends = [
        frame.transform_point([0.0, 0.0, -length / 2.0]),
        frame.transform_point([0.0, 0.0, length / 2.0]),
    ];
    let mut end_used = [false; 2];
    for s in &spheres {
        if let Geometry::Sphere { radius: r } = s.geometry {
            if (r - radius).abs() > tol {
                return Err(format!("link '{link}': sphere r={r}, capsule r={radius}"));
            }
        }
        let centre = s.origin.xyz.0;
        match (0..2).find(|&i| !end_used[i] && close(centre, ends[i], tol)) {
            Some(i) => end_used[i] = true,
            None => {
                return Err(format!(
                    "link '{link}': sphere centre {centre:?} is not a free capsule end of {ends:?}"
                ))
            }
        }
    }
    for v in parts {
        if material_name(v) != material_name(cap) {
            return Err(format!(
                "link '{link}': material {:?}, capsule's {:?}",
                material_name(v),
                material_name(cap)
            ));
        }
    }
    Ok(())
}

/// Checks that `portable` is `capsules` with each capsule visual replaced by a cylinder and
/// two spheres covering it, and nothing else changed.
fn compare(capsules: &Robot, portable: &Robot, tol: f64) -> Result<(), String> {
    for l in &portable.links {
        if l.visual.iter().any(|v| is_capsule(&v.geometry))
            || l.collision.iter().any(|c| is_capsule(&c.geometry))
        {
            return Err(format!("portable link '{}' has a capsule", l.name));
        }
    }
    if capsules.name != portable.name {
        return Err(format!("robot {} vs {}", capsules.name, portable.name));
    }
    if format!("{:?}", capsules.materials) != format!("{:?}", portable.materials) {
        return Err("materials differ".into());
    }
    let names = |r: &Robot| r.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>();
    if names(capsules) != names(portable) {
        return Err(format!(
            "joints {:?} vs {:?}",
            names(capsules),
            names(portable)
        ));
    }
    for (a, b) in capsules.joints.iter().zip(&portable.joints) {
        compare_joints(a, b)?;
    }
    let links = |r: &Robot| r.links.iter().map(|l| l.name.clone()).collect::<Vec<_>>();
    if links(capsules) != links(portable) {
        return Err(format!(
            "links {:?} vs {:?}",
            links(capsules),
            links(portable)
        ));
    }
    for (a, b) in capsules.links.iter().zip(&portable.links) {
        if format!("{:?}", a.inertial) != format!("{:?}", b.inertial)
            || format!("{:?}", a.collision) != format!("{:?}", b.collision)
        {
            return Err(format!("link '{}': inertial or collision differs", a.name));
        }
        let mut rest = b.visual.as_slice();
        for v in &a.visual {
            if is_capsule(&v.geometry) {
                let (parts, tail) = rest.split_at(rest.len().min(3));
                compare_capsule(&a.name, v, parts, tol)?;
                rest = tail;
            } else {
                let Some((w, tail)) = rest.split_first() else {
                    return Err(format!("link '{}': portable visual missing", a.name));
                };
                if format!("{v:?}") != format!("{w:?}") {
                    return Err(format!("link '{}': visual {v:?} became {w:?}", a.name));
                }
                rest = tail;
            }
        }
        if !rest.is_empty() {
            return Err(format!("link '{}': extra visuals {rest:?}", a.name));
        }
    }
    Ok(())
}

fn capsule_links(r: &Robot) -> Vec<&str> {
    r.links
        .iter()
        .filter(|l| l.visual.iter().any(|v| is_capsule(&v.geometry)))
        .map(|l| l.name.as_str())
        .collect()
}

#[test]
fn the_portable_file_is_the_capsule_file_without_capsules() {
    let capsule_text = read_text("human_arm.urdf");
    let portable_text = read_text("human_arm_portable.urdf");
    assert!(
        !portable_text.contains("<capsule"),
        "portable file has a capsule"
    );
    let capsules = parse(&capsule_text);
    let portable = parse(&portable_text);
    // The check below must have capsules to compare.
    assert_eq!(capsule_links(&capsules), ["upper_arm", "forearm"]);
    assert!(capsule_links(&portable).is_empty());
    compare(&capsules, &portable, FILE_TOL).unwrap();
}

#[test]
fn the_portable_generator_matches_for_other_dimensions() {
    // Dimensions that do not round exactly to the printed digits (lengths to 1e-4 m, positions
    // to 1e-5 m), so the tolerance is that rounding.
    let dims = HumanArmDims {
        upper_arm: 0.33333333,
        forearm: 0.2345678,
        upper_arm_radius: 0.0471717,
        forearm_radius: 0.0299999,
        ..Default::default()
    };
    let capsules = parse(&human_arm_urdf(&dims).unwrap());
    let portable_text = human_arm_urdf_portable(&dims).unwrap();
    assert!(!portable_text.contains("<capsule"));
    compare(&capsules, &parse(&portable_text), 1e-4).unwrap();
    assert!(human_arm_urdf_portable(&HumanArmDims {
        forearm: -0.2,
        ..Default::default()
    })
    .is_err());
}

/// The comparison catches each way the portable file could go wrong.
#[test]
fn the_comparison_rejects_a_wrong_portable_arm() {
    let capsules = parse(&read_text("human_arm.urdf"));
    let portable = parse(&read_text("human_arm_portable.urdf"));
    let link = |r: &mut Robot, name: &str| -> usize {
        r.links.iter().position(|l| l.name == name).unwrap()
    };
    type Mutation = Box<dyn Fn(&mut Robot)>;
    // (what is wrong, what the comparison must say, how to make it wrong)
    let mutations: Vec<(&str, &str, Mutation)> = vec![
        (
            "far forearm sphere moved 1 mm along the axis",
            "sphere centre",
            Box::new(move |r| {
                let i = link(r, "forearm");
                r.links[i].visual[2].origin.xyz.0[0] += 1e-3;
            }),
        ),
        (
            "near upper-arm sphere moved sideways",
            "sphere centre",
            Box::new(move |r| {
                let i = link(r, "upper_arm");
                r.links[i].visual[1].origin.xyz.0[2] += 1e-3;
            }),
        ),
        (
            "both forearm spheres at the far end",
            "sphere centre",
            Box::new(move |r| {
                let i = link(r, "forearm");
                r.links[i].visual[1].origin = r.links[i].visual[2].origin.clone();
            }),
        ),
        (
            "sphere radius changed",
            "sphere r=",
            Box::new(move |r| {
                let i = link(r, "forearm");
                r.links[i].visual[1].geometry = Geometry::Sphere { radius: 0.04 };
            }),
        ),
        (
            "cylinder length changed",
            "cylinder r=",
            Box::new(move |r| {
                let i = link(r, "upper_arm");
                r.links[i].visual[0].geometry = Geometry::Cylinder {
                    radius: 0.045,
                    length: 0.29,
                };
            }),
        ),
        (
            "cylinder along z instead of x",
            "cylinder origin",
            Box::new(move |r| {
                let i = link(r, "upper_arm");
                r.links[i].visual[0].origin.rpy.0 = [0.0; 3];
            }),
        ),
        (
            "a sphere missing",
            "one cylinder and two spheres",
            Box::new(move |r| {
                let i = link(r, "forearm");
                r.links[i].visual.pop();
            }),
        ),
        (
            "a capsule left in",
            "has a capsule",
            Box::new(move |r| {
                let i = link(r, "forearm");
                r.links[i].visual[0].geometry = Geometry::Capsule {
                    radius: 0.035,
                    length: 0.26,
                };
            }),
        ),
        (
            "joint limit changed",
            "lower limit differs",
            Box::new(|r| r.joints[3].limit.lower = -2.4),
        ),
        (
            "joint axis changed",
            "axis differs",
            Box::new(|r| r.joints[1].axis.xyz.0 = [1.0, 0.0, 0.0]),
        ),
        (
            "joint origin changed",
            "origin xyz differs",
            Box::new(|r| r.joints[3].origin.xyz.0[0] += 1e-3),
        ),
        (
            "joint type changed",
            "type differs",
            Box::new(|r| r.joints[0].joint_type = urdf_rs::JointType::Continuous),
        ),
        (
            "palm box changed",
            "link 'hand': visual",
            Box::new(move |r| {
                let i = link(r, "hand");
                r.links[i].visual[0].origin.xyz.0[0] += 1e-3;
            }),
        ),
    ];
    for (what, expected, mutate) in &mutations {
        let mut wrong = portable.clone();
        mutate(&mut wrong);
        match compare(&capsules, &wrong, FILE_TOL) {
            Ok(()) => panic!("the comparison accepts a portable arm with {what}"),
            Err(e) => assert!(
                e.contains(expected),
                "{what}: expected an error about '{expected}', got: {e}"
            ),
        }
    }
}
