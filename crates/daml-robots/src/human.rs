//! A parameterised human arm: shoulder (3 joints), elbow, forearm roll, wrist (2 joints) and a
//! hand whose fingers curl to grasp. [`human_arm_urdf`] writes the URDF for given dimensions
//! and colours; `robots/human/human_arm.urdf` is its output for [`HumanArmDims::default`], and
//! it is what the simulation loads. [`human_arm_urdf_portable`] writes the same arm with each
//! `<capsule>` drawn as a `<cylinder>` and two `<sphere>`s, for URDF tools that have no capsule
//! (`robots/human/human_arm_portable.urdf`).

use serde::{Deserialize, Serialize};

use crate::chain::{ArmSpec, UrdfArm};
use crate::{Result, RobotError};

/// Sizes and colours of one human demonstrator's arm (metres, linear RGB).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanArmDims {
    /// Shoulder to elbow (default 0.30 m).
    pub upper_arm: f64,
    /// Elbow to wrist (default 0.26 m).
    pub forearm: f64,
    /// Wrist to finger tips (default 0.18 m).
    pub hand: f64,
    /// Radius of the upper arm (default 0.045 m).
    pub upper_arm_radius: f64,
    /// Radius of the forearm (default 0.035 m).
    pub forearm_radius: f64,
    /// Width of the palm (default 0.085 m).
    pub hand_width: f64,
    /// Thickness of the palm (default 0.03 m).
    pub hand_thickness: f64,
    /// Skin colour of the hand (default a light tone).
    pub skin_rgb: [f32; 3],
    /// Sleeve colour of the upper arm and forearm (default dark blue).
    pub sleeve_rgb: [f32; 3],
}

impl Default for HumanArmDims {
    fn default() -> Self {
        HumanArmDims {
            upper_arm: 0.30,
            forearm: 0.26,
            hand: 0.18,
            upper_arm_radius: 0.045,
            forearm_radius: 0.035,
            hand_width: 0.085,
            hand_thickness: 0.03,
            skin_rgb: [0.87, 0.67, 0.55],
            sleeve_rgb: [0.15, 0.2, 0.45],
        }
    }
}

impl HumanArmDims {
    /// Checks that every size is positive, finite and plausible for an adult arm.
    pub fn validate(&self) -> Result<()> {
        let sizes = [
            ("upper_arm", self.upper_arm, 0.15, 0.5),
            ("forearm", self.forearm, 0.12, 0.45),
            ("hand", self.hand, 0.08, 0.3),
            ("upper_arm_radius", self.upper_arm_radius, 0.01, 0.1),
            ("forearm_radius", self.forearm_radius, 0.01, 0.1),
            ("hand_width", self.hand_width, 0.03, 0.15),
            ("hand_thickness", self.hand_thickness, 0.01, 0.08),
        ];
        for (name, v, lo, hi) in sizes {
            if !(v >= lo && v <= hi) {
                return Err(RobotError::BadDimensions(format!(
                    "{name} = {v} outside [{lo}, {hi}] m"
                )));
            }
        }
        for c in self.skin_rgb.iter().chain(&self.sleeve_rgb) {
            if !(0.0..=1.0).contains(c) {
                return Err(RobotError::BadDimensions(format!(
                    "colour component {c} outside [0, 1]"
                )));
            }
        }
        Ok(())
    }

    /// Distance from the shoulder to the tool point (palm centre) with the arm straight.
    pub fn reach(&self) -> f64 {
        self.upper_arm + self.forearm + self.palm_length() * 0.5
    }

    fn palm_length(&self) -> f64 {
        self.hand * 0.55
    }
}

/// The base link of the human arm (the shoulder centre).
pub const HUMAN_BASE_LINK: &str = "shoulder";
/// The tool link of the human arm (palm centre).
pub const HUMAN_TOOL_LINK: &str = "palm_center";

/// Home configuration of the human arm: upper arm pointing forward and down, elbow bent.
pub const HUMAN_HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.0, 0.0, 0.4, 0.0];

/// How the upper arm and forearm are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LimbGeometry {
    /// One `<capsule>` per limb (what the simulation loads).
    Capsule,
    /// A `<cylinder>` of the capsule's radius and length plus a `<sphere>` of the same radius
    /// at each end of it, as three `<visual>`s of the limb's link.
    CylinderAndSpheres,
}

/// URDF text of a human arm with these dimensions.
///
/// The upper arm and forearm are `<capsule>`s. This is the arm the simulation builds
/// ([`human_arm`]); for tools that reject capsules use [`human_arm_urdf_portable`].
pub fn human_arm_urdf(d: &HumanArmDims) -> Result<String> {
    write_human_arm_urdf(d, LimbGeometry::Capsule)
}

/// URDF text of the same arm as [`human_arm_urdf`] with no `<capsule>` in it, for URDF tools
/// that do not know capsules (urdfdom before 5.1, RViz, yourdfpy).
///
/// Each capsule becomes a `<cylinder>` with the capsule's radius, length and origin plus two
/// `<sphere>`s of that radius centred on the cylinder's end faces, so the three visuals cover
/// exactly the capsule. Joints, links, materials and every other visual are the same as in
/// [`human_arm_urdf`]. The simulation never loads this variant.
pub fn human_arm_urdf_portable(d: &HumanArmDims) -> Result<String> {
    write_human_arm_urdf(d, LimbGeometry::CylinderAndSpheres)
}

fn write_human_arm_urdf(d: &HumanArmDims, limbs: LimbGeometry) -> Result<String> {
    d.validate()?;
    let rgba = |c: [f32; 3]| format!("{:.4} {:.4} {:.4} 1", c[0], c[1], c[2]);
    let palm = d.palm_length();
    let fingers = d.hand - palm;
    let joint = |name: &str,
                 parent: &str,
                 child: &str,
                 xyz: [f64; 3],
                 axis: &str,
                 lo: f64,
                 hi: f64| {
        format!(
            "  <joint name=\"{name}\" type=\"revolute\">\n    <origin xyz=\"{:.5} {:.5} {:.5}\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{axis}\"/>\n    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n    <limit lower=\"{lo}\" upper=\"{hi}\" effort=\"50\" velocity=\"3.0\"/>\n  </joint>\n",
            xyz[0], xyz[1], xyz[2]
        )
    };
    let link = |name: &str, body: &str| format!("  <link name=\"{name}\">\n{body}  </link>\n");
    let visual = |xyz: [f64; 3], rpy: &str, geom: String, mat: &str| {
        format!(
            "    <visual>\n      <origin xyz=\"{:.5} {:.5} {:.5}\" rpy=\"{rpy}\"/>\n      <geometry>{geom}</geometry>\n      <material name=\"{mat}\"/>\n    </visual>\n",
            xyz[0], xyz[1], xyz[2]
        )
    };
    let along_x = "0 1.5707963268 0";
    // A limb along the link's x axis from the origin to `length`, drawn in the sleeve colour.
    let limb = |length: f64, radius: f64| match limbs {
        LimbGeometry::Capsule => visual(
            [length / 2.0, 0.0, 0.0],
            along_x,
            format!("<capsule radius=\"{radius:.4}\" length=\"{length:.4}\"/>"),
            "sleeve",
        ),
        LimbGeometry::CylinderAndSpheres => {
            let sphere = || format!("<sphere radius=\"{radius:.4}\"/>");
            let mut v = visual(
                [length / 2.0, 0.0, 0.0],
                along_x,
                format!("<cylinder radius=\"{radius:.4}\" length=\"{length:.4}\"/>"),
                "sleeve",
            );
            v.push_str(&visual([0.0; 3], "0 0 0", sphere(), "sleeve"));
            v.push_str(&visual([length, 0.0, 0.0], "0 0 0", sphere(), "sleeve"));
            v
        }
    };
    let mut s = String::new();
    s.push_str(match limbs {
        LimbGeometry::Capsule => "<?xml version=\"1.0\"?>\n<!-- Human arm written by daml_robots::human_arm_urdf; see robots/human/README.md. -->\n<robot name=\"human\">\n",
        LimbGeometry::CylinderAndSpheres => "<?xml version=\"1.0\"?>\n<!-- Portable human arm written by daml_robots::human_arm_urdf_portable (each capsule of human_arm.urdf as a cylinder and two spheres); see robots/human/README.md. -->\n<robot name=\"human\">\n",
    });
    s.push_str(&format!(
        "  <material name=\"skin\"><color rgba=\"{}\"/></material>\n",
        rgba(d.skin_rgb)
    ));
    s.push_str(&format!(
        "  <material name=\"sleeve\"><color rgba=\"{}\"/></material>\n",
        rgba(d.sleeve_rgb)
    ));
    s.push_str(&link(
        HUMAN_BASE_LINK,
        &visual(
            [0.0; 3],
            "0 0 0",
            format!("<sphere radius=\"{:.4}\"/>", d.upper_arm_radius * 1.25),
            "sleeve",
        ),
    ));
    s.push_str(&joint(
        "shoulder_yaw",
        HUMAN_BASE_LINK,
        "shoulder_yaw_link",
        [0.0; 3],
        "0 0 1",
        -1.6,
        1.6,
    ));
    s.push_str(&link("shoulder_yaw_link", ""));
    s.push_str(&joint(
        "shoulder_pitch",
        "shoulder_yaw_link",
        "shoulder_pitch_link",
        [0.0; 3],
        "0 1 0",
        -1.2,
        1.8,
    ));
    s.push_str(&link("shoulder_pitch_link", ""));
    s.push_str(&joint(
        "shoulder_roll",
        "shoulder_pitch_link",
        "upper_arm",
        [0.0; 3],
        "1 0 0",
        -1.6,
        1.6,
    ));
    s.push_str(&link("upper_arm", &limb(d.upper_arm, d.upper_arm_radius)));
    s.push_str(&joint(
        "elbow",
        "upper_arm",
        "elbow_link",
        [d.upper_arm, 0.0, 0.0],
        "0 1 0",
        -2.5,
        0.0,
    ));
    s.push_str(&link("elbow_link", ""));
    s.push_str(&joint(
        "forearm_roll",
        "elbow_link",
        "forearm",
        [0.0; 3],
        "1 0 0",
        -1.5,
        1.5,
    ));
    s.push_str(&link("forearm", &limb(d.forearm, d.forearm_radius)));
    s.push_str(&joint(
        "wrist_pitch",
        "forearm",
        "wrist_link",
        [d.forearm, 0.0, 0.0],
        "0 1 0",
        -1.2,
        1.2,
    ));
    s.push_str(&link("wrist_link", ""));
    s.push_str(&joint(
        "wrist_yaw",
        "wrist_link",
        "hand",
        [0.0; 3],
        "0 0 1",
        -0.6,
        0.6,
    ));
    let palm_box = format!(
        "<box size=\"{:.4} {:.4} {:.4}\"/>",
        palm, d.hand_width, d.hand_thickness
    );
    s.push_str(&link(
        "hand",
        &visual([palm / 2.0, 0.0, 0.0], "0 0 0", palm_box, "skin"),
    ));
    s.push_str(&format!(
        "  <joint name=\"palm_center_joint\" type=\"fixed\">\n    <origin xyz=\"{:.5} 0 0\" rpy=\"0 0 0\"/>\n    <parent link=\"hand\"/>\n    <child link=\"{HUMAN_TOOL_LINK}\"/>\n  </joint>\n",
        palm / 2.0
    ));
    s.push_str(&link(HUMAN_TOOL_LINK, ""));
    // Fingers: one block that curls about the knuckle line; opening 1 = straight.
    s.push_str(&format!(
        "  <joint name=\"finger_curl\" type=\"revolute\">\n    <origin xyz=\"{:.5} 0 0\" rpy=\"0 0 0\"/>\n    <axis xyz=\"0 -1 0\"/>\n    <parent link=\"hand\"/>\n    <child link=\"fingers\"/>\n    <limit lower=\"-1.3\" upper=\"0.0\" effort=\"5\" velocity=\"3.0\"/>\n  </joint>\n",
        palm
    ));
    let finger_box = format!(
        "<box size=\"{:.4} {:.4} {:.4}\"/>",
        fingers,
        d.hand_width * 0.9,
        d.hand_thickness * 0.7
    );
    s.push_str(&link(
        "fingers",
        &visual([fingers / 2.0, 0.0, 0.0], "0 0 0", finger_box, "skin"),
    ));
    s.push_str("</robot>\n");
    Ok(s)
}

/// A human arm as an [`UrdfArm`] (base frame at the shoulder, tool frame at the palm centre,
/// palm normal along the tool's z axis).
pub fn human_arm(d: &HumanArmDims) -> Result<UrdfArm> {
    let urdf = human_arm_urdf(d)?;
    let spec = ArmSpec {
        name: "human".into(),
        base_link: HUMAN_BASE_LINK.into(),
        tool_link: HUMAN_TOOL_LINK.into(),
        home: Some(HUMAN_HOME.to_vec()),
    };
    UrdfArm::from_urdf_str(&urdf, "generated human arm", &spec)
}
