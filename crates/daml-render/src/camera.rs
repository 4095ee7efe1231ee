//! Pinhole cameras: pose from eye, target and up; intrinsics from the vertical field of view.

use serde::{Deserialize, Serialize};

use crate::{RenderError, Result};

/// A pinhole camera looking from `eye` at `target`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Camera centre in world coordinates (metres).
    pub eye: [f32; 3],
    /// Point the optical axis passes through.
    pub target: [f32; 3],
    /// World direction that appears up in the image (default +z).
    #[serde(default = "default_up")]
    pub up: [f32; 3],
    /// Vertical field of view in degrees (default 50).
    #[serde(default = "default_fov")]
    pub fov_y_deg: f32,
    /// Depth mapped to 0 (default 0.1 m).
    #[serde(default = "default_near")]
    pub near: f32,
    /// Depth mapped to 1 and the farthest visible distance (default 4 m).
    #[serde(default = "default_far")]
    pub far: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 0.0, 1.0]
}
fn default_fov() -> f32 {
    50.0
}
fn default_near() -> f32 {
    0.1
}
fn default_far() -> f32 {
    4.0
}

/// Image size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

impl Resolution {
    /// The CPU presets' 64 x 64.
    pub const CPU: Resolution = Resolution {
        width: 64,
        height: 64,
    };
}

pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(crate) fn normalize(a: [f32; 3]) -> [f32; 3] {
    let n = dot(a, a).sqrt();
    if n > 0.0 {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        a
    }
}

/// A camera prepared for one resolution: orthonormal basis and focal length in pixels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CameraFrame {
    pub eye: [f32; 3],
    pub forward: [f32; 3],
    pub right: [f32; 3],
    pub down: [f32; 3],
    pub focal: f32,
    pub cx: f32,
    pub cy: f32,
    pub near: f32,
    pub far: f32,
}

impl Camera {
    /// Checks the camera and prepares it for `res`.
    pub(crate) fn frame(&self, res: Resolution) -> Result<CameraFrame> {
        let bad = |m: &str| Err(RenderError::InvalidCamera(m.into()));
        if res.width == 0 || res.height == 0 || res.width > 4096 || res.height > 4096 {
            return bad(&format!(
                "resolution {}x{} outside 1..=4096",
                res.width, res.height
            ));
        }
        if !(self.fov_y_deg > 1.0 && self.fov_y_deg < 170.0) {
            return bad(&format!("fov_y_deg {} outside (1, 170)", self.fov_y_deg));
        }
        if !(self.near > 0.0 && self.far > self.near) {
            return bad(&format!(
                "near {} / far {} must satisfy 0 < near < far",
                self.near, self.far
            ));
        }
        let all = self.eye.iter().chain(&self.target).chain(&self.up);
        if all.clone().any(|v| !v.is_finite()) {
            return bad("non-finite eye, target or up");
        }
        let f = sub(self.target, self.eye);
        if dot(f, f) < 1e-12 {
            return bad("eye and target coincide");
        }
        let forward = normalize(f);
        let r = cross(forward, self.up);
        if dot(r, r) < 1e-10 {
            return bad("up is parallel to the viewing direction");
        }
        let right = normalize(r);
        let up = cross(right, forward);
        let focal = 0.5 * res.height as f32 / (0.5 * self.fov_y_deg.to_radians()).tan();
        Ok(CameraFrame {
            eye: self.eye,
            forward,
            right,
            down: [-up[0], -up[1], -up[2]],
            focal,
            cx: 0.5 * res.width as f32,
            cy: 0.5 * res.height as f32,
            near: self.near,
            far: self.far,
        })
    }
}

impl CameraFrame {
    /// Image-plane coordinates (at unit depth) of the centre of pixel (`x`, `y`).
    #[inline]
    pub fn plane(&self, x: usize, y: usize) -> (f32, f32) {
        (
            (x as f32 + 0.5 - self.cx) / self.focal,
            (y as f32 + 0.5 - self.cy) / self.focal,
        )
    }

    /// World direction of the ray through plane point (`u`, `v`), scaled by `k` (pass the
    /// inverse norm `1 / sqrt(1 + u^2 + v^2)` for a unit vector).
    #[inline]
    pub fn direction(&self, u: f32, v: f32, k: f32) -> [f32; 3] {
        [
            (self.forward[0] + u * self.right[0] + v * self.down[0]) * k,
            (self.forward[1] + u * self.right[1] + v * self.down[1]) * k,
            (self.forward[2] + u * self.right[2] + v * self.down[2]) * k,
        ]
    }

    /// Camera-space coordinates (right, down, forward) of a world point.
    #[inline]
    pub fn camera_coordinates(&self, p: [f32; 3]) -> [f32; 3] {
        let d = sub(p, self.eye);
        [dot(d, self.right), dot(d, self.down), dot(d, self.forward)]
    }
}
