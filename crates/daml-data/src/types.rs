//! Domains, splits and the [`Demo`] sum type.

use std::fmt;
use std::str::FromStr;

use daml_core::{DemoMeta, Frames, HumanDemo, RobotDemo};
use serde::{Deserialize, Serialize};

use crate::{DataError, Result};

/// Who performed a demo and where it was filmed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Domain {
    /// The robot (teleoperated or kinesthetic), in its own room and camera.
    Robot,
    /// A human, filmed from the robot's camera in the robot's room.
    HumanSameView,
    /// A human, filmed in another room with another camera and background.
    HumanOtherRoom,
}

impl Domain {
    /// Every domain, robot first.
    pub const ALL: [Domain; 3] = [Domain::Robot, Domain::HumanSameView, Domain::HumanOtherRoom];

    /// The name used in files, manifests and [`DemoMeta::domain`].
    pub fn as_str(self) -> &'static str {
        match self {
            Domain::Robot => "robot",
            Domain::HumanSameView => "human-same-view",
            Domain::HumanOtherRoom => "human-other-room",
        }
    }

    /// True for the human domains.
    pub fn is_human(self) -> bool {
        self != Domain::Robot
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl FromStr for Domain {
    type Err = DataError;

    fn from_str(s: &str) -> Result<Self> {
        Domain::ALL
            .into_iter()
            .find(|d| d.as_str() == s)
            .ok_or_else(|| {
                DataError::Config(format!(
                    "unknown domain '{s}' (robot, human-same-view, human-other-room)"
                ))
            })
    }
}

/// The part of a dataset a task belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Meta-training tasks.
    Train,
    /// Validation tasks (objects held out from training, used for model selection).
    Validation,
    /// Held-out test tasks (novel objects, used only for the reported evaluation).
    HeldOut,
}

impl Split {
    /// Every split.
    pub const ALL: [Split; 3] = [Split::Train, Split::Validation, Split::HeldOut];

    /// The name used in manifests.
    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::HeldOut => "held-out",
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl FromStr for Split {
    type Err = DataError;

    fn from_str(s: &str) -> Result<Self> {
        Split::ALL
            .into_iter()
            .find(|d| d.as_str() == s)
            .ok_or_else(|| {
                DataError::Config(format!("unknown split '{s}' (train, validation, held-out)"))
            })
    }
}

/// One demonstration, human or robot.
#[derive(Debug, Clone, PartialEq)]
pub enum Demo {
    /// A human video (frames only).
    Human(HumanDemo),
    /// A robot demo (frames, states, actions, gripper, poses).
    Robot(RobotDemo),
}

impl Demo {
    /// Provenance.
    pub fn meta(&self) -> &DemoMeta {
        match self {
            Demo::Human(d) => &d.meta,
            Demo::Robot(d) => &d.meta,
        }
    }

    /// RGB frames.
    pub fn frames(&self) -> &Frames {
        match self {
            Demo::Human(d) => &d.frames,
            Demo::Robot(d) => &d.frames,
        }
    }

    /// Depth frames, where the scene has them.
    pub fn depth(&self) -> Option<&Frames> {
        match self {
            Demo::Human(d) => d.depth.as_ref(),
            Demo::Robot(d) => d.depth.as_ref(),
        }
    }

    /// Number of time steps.
    pub fn len(&self) -> usize {
        self.frames().t
    }

    /// True when the demo has no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The domain named in the metadata.
    pub fn domain(&self) -> Result<Domain> {
        self.meta().domain.parse()
    }

    /// Checks shapes and finiteness, that RGB has 3 channels and depth 1 with the RGB size,
    /// and that the variant agrees with the metadata's domain.
    pub fn validate(&self, what: &str) -> Result<()> {
        let invalid = |source| DataError::InvalidDemo {
            what: what.to_string(),
            cause: source,
        };
        match self {
            Demo::Human(d) => d.validate().map_err(invalid)?,
            Demo::Robot(d) => d.validate().map_err(invalid)?,
        }
        let rgb = self.frames();
        let shape_err =
            |w: &str, e: String, f: String| invalid(daml_core::CoreError::shape(w, e, f));
        if rgb.t == 0 {
            return Err(shape_err("frames", "at least one frame".into(), "0".into()));
        }
        if rgb.channels != 3 {
            return Err(shape_err(
                "rgb channels",
                "3".into(),
                rgb.channels.to_string(),
            ));
        }
        if let Some(d) = self.depth() {
            if d.channels != 1 || d.height != rgb.height || d.width != rgb.width || d.t != rgb.t {
                return Err(shape_err(
                    "depth frames",
                    format!("[{}, 1, {}, {}]", rgb.t, rgb.height, rgb.width),
                    format!("[{}, {}, {}, {}]", d.t, d.channels, d.height, d.width),
                ));
            }
        }
        if let Demo::Robot(r) = self {
            if let Some(c) = &r.contact_pose {
                if c.iter().any(|v| !v.is_finite()) {
                    return Err(invalid(daml_core::CoreError::NonFinite {
                        what: "contact pose".into(),
                        value: f64::NAN,
                    }));
                }
            }
            if r.final_pose.iter().any(|v| !v.is_finite()) {
                return Err(invalid(daml_core::CoreError::NonFinite {
                    what: "final pose".into(),
                    value: f64::NAN,
                }));
            }
        }
        let domain = self
            .domain()
            .map_err(|e| invalid(daml_core::CoreError::Unsupported(e.to_string())))?;
        let is_robot = matches!(self, Demo::Robot(_));
        if is_robot != (domain == Domain::Robot) {
            return Err(invalid(daml_core::CoreError::Unsupported(format!(
                "a {} demo with domain '{domain}'",
                if is_robot { "robot" } else { "human" }
            ))));
        }
        Ok(())
    }
}
