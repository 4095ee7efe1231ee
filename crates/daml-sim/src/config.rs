//! Simulation settings shared by every scene.

use daml_render::Resolution;
use serde::{Deserialize, Serialize};

use crate::{Result, SimError};

/// Settings of a simulated episode. Every field has a documented default, so a config file
/// only names what it changes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Rendered image size (default 64 x 64, the CPU presets; the paper used 100x90 for
    /// placing and pushing, 110x90 for pick-and-place, 100x100 for Sawyer, 125x125 for sim-push).
    pub resolution: Resolution,
    /// Control (and observation) rate in Hz (default 10, as in the paper).
    pub control_hz: f64,
    /// Physics steps per control step (default 10, i.e. 100 Hz physics).
    pub substeps: usize,
    /// Episode length in control steps; `None` (default) uses the scene's own length
    /// (pushing 60, placing 40, pick-place 90, sim-push 100).
    pub episode_steps: Option<usize>,
    /// Largest gripper speed a twist action may command, m/s (default 0.3).
    pub max_linear_speed: f64,
    /// Largest gripper angular speed, rad/s (default 1.0).
    pub max_angular_speed: f64,
    /// Damping of the resolved-rate least squares (default 0.02).
    pub damping: f64,
    /// Half-width of the uniform lighting noise of the other-room domain (default 0.3, the
    /// paper's colour augmentation range).
    pub lighting_noise: f32,
    /// Standard deviation (m/s, per axis) of Gaussian noise added to the linear velocity the
    /// scripted expert *executes* while recording a teleoperated robot demo; the demo keeps
    /// the expert's clean command at each state it visits (noise injection after DART,
    /// Laskey et al. 2017). The expert is closed loop, so the demos then show how to come
    /// back from the small errors a cloned policy makes. Not in the paper. Default 0 (no
    /// noise; left out of the serialised settings, so earlier dataset keys stay valid).
    /// Joint-velocity scenes (sim-push) and human demos ignore it.
    #[serde(skip_serializing_if = "daml_core::is_default")]
    pub expert_noise: f64,
    /// The task phases (see [`crate::SceneExpert::phase`]) in which [`Self::expert_noise`]
    /// applies: `Some(n)`, only while the expert is in one of its first `n` phases, so the
    /// later ones (in pick-and-place the descent to the item and the close, whose 6 mm
    /// tolerance noise delays) stay clean. Default `None`: every phase. Left out of the
    /// serialised settings when `None`, so earlier dataset keys stay valid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expert_noise_phases: Option<usize>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            resolution: Resolution::CPU,
            control_hz: 10.0,
            substeps: 10,
            episode_steps: None,
            max_linear_speed: 0.3,
            max_angular_speed: 1.0,
            damping: 0.02,
            lighting_noise: 0.3,
            expert_noise: 0.0,
            expert_noise_phases: None,
        }
    }
}

impl SimConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(SimError::InvalidConfig(m));
        if !(self.control_hz > 0.5 && self.control_hz <= 100.0) {
            return bad(format!("control_hz {} outside (0.5, 100]", self.control_hz));
        }
        if self.substeps == 0 || self.substeps > 100 {
            return bad(format!("substeps {} outside 1..=100", self.substeps));
        }
        if self.resolution.width < 8
            || self.resolution.height < 8
            || self.resolution.width > 1024
            || self.resolution.height > 1024
        {
            return bad(format!(
                "resolution {}x{} outside 8..=1024",
                self.resolution.width, self.resolution.height
            ));
        }
        if self.episode_steps == Some(0) {
            return bad("episode_steps must be positive".into());
        }
        if !(self.max_linear_speed > 0.0 && self.max_angular_speed > 0.0 && self.damping >= 0.0) {
            return bad("speeds must be positive and damping non-negative".into());
        }
        if !(0.0..=1.0).contains(&self.lighting_noise) {
            return bad(format!(
                "lighting_noise {} outside [0, 1]",
                self.lighting_noise
            ));
        }
        if self.expert_noise_phases == Some(0) {
            return bad(
                "expert_noise_phases 0 leaves no phase noisy (set expert_noise = 0)".into(),
            );
        }
        if !(self.expert_noise >= 0.0 && self.expert_noise <= self.max_linear_speed) {
            return bad(format!(
                "expert_noise {} outside [0, max_linear_speed = {}]",
                self.expert_noise, self.max_linear_speed
            ));
        }
        Ok(())
    }

    /// Seconds per control step.
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control_hz
    }
}
