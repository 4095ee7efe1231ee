//! A small ray-cast renderer for the DAML simulation.
//!
//! Scenes are lists of primitive solids (boxes, spheres, capsules, cylinders) with a
//! [`Placement`] and a [`Material`]; [`render`] casts one ray per pixel with parry3d, culls by
//! each solid's projected bounding box, and shades with Lambert + ambient light from a
//! configurable direction (cylinders are intersected in closed form, which is ten times faster
//! than parry's generic support-map cast for them). Materials mix two colours with procedural solid textures
//! (checker, stripes, noise, wood, dots) evaluated in the object's own frame. Output is planar
//! `[3, H, W]` RGB in `[0, 1]` (the layout of `daml_core::Frames`) and optional depth.
//! [`render_batch`] spreads frames over rayon threads, [`render_parallel_rows`] one frame's
//! rows. [`Image::digest`] gives a stable hash for golden tests; [`Image::write_png`] a file.

pub mod camera;
pub mod demo_scene;
pub mod error;
pub mod image;
pub mod material;
pub mod raycast;
pub mod scene;

pub use camera::{Camera, Resolution};
pub use error::{RenderError, Result};
pub use image::{fnv1a64, Image};
pub use material::{value_noise, Material, Pattern};
pub use raycast::{render, render_batch, render_parallel_rows};
pub use scene::{Lighting, Placement, RenderScene, SceneObject, Shape};
