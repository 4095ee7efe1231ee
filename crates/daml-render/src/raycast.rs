//! The ray caster: one primary ray per pixel against parry3d shapes, culled per pixel by each
//! object's projected bounding box, shaded with Lambert + ambient light.

use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Ball, Capsule, Cuboid};
use rayon::prelude::*;

use crate::camera::{dot, normalize, CameraFrame};
use crate::{Camera, Image, Material, RenderError, RenderScene, Resolution, Result, Shape};

enum Solid {
    Cuboid(Cuboid),
    Ball(Ball),
    Capsule(Capsule),
    /// Cylinders are intersected analytically: parry casts rays on them through its generic
    /// support-map iteration, which is ten times slower than the closed form.
    Cylinder(ZCylinder),
}

/// A cylinder along local z.
#[derive(Debug, Clone, Copy)]
struct ZCylinder {
    radius: f32,
    half_length: f32,
}

impl ZCylinder {
    /// Nearest hit in `[0, max]`: distance and local normal.
    #[inline]
    fn cast(&self, o: Vector, d: Vector, max: f32) -> Option<(f32, [f32; 3])> {
        let (r, h) = (self.radius, self.half_length);
        let mut best: Option<(f32, [f32; 3])> = None;
        let a = d.x * d.x + d.y * d.y;
        if a > 1e-12 {
            let b = o.x * d.x + o.y * d.y;
            let c = o.x * o.x + o.y * o.y - r * r;
            let disc = b * b - a * c;
            if disc >= 0.0 {
                let t = (-b - disc.sqrt()) / a;
                let z = o.z + t * d.z;
                if t >= 0.0 && t <= max && z.abs() <= h {
                    let (x, y) = (o.x + t * d.x, o.y + t * d.y);
                    best = Some((t, [x / r, y / r, 0.0]));
                }
            }
        }
        if d.z.abs() > 1e-12 {
            for side in [-1.0f32, 1.0] {
                let t = (side * h - o.z) / d.z;
                if t >= 0.0 && t <= max && best.is_none_or(|(b, _)| t < b) {
                    let (x, y) = (o.x + t * d.x, o.y + t * d.y);
                    if x * x + y * y <= r * r {
                        best = Some((t, [0.0, 0.0, side]));
                    }
                }
            }
        }
        best
    }
}

struct Prepared {
    solid: Solid,
    rotation: [[f32; 3]; 3],
    material: Material,
    /// Pixel rectangle that can see the object: x0, x1, y0, y1 (inclusive-exclusive).
    rect: [i32; 4],
    /// The camera centre and the camera's forward, right and down axes in the solid's local
    /// frame (parry's frame for cylinders), so a pixel's local ray is a few multiply-adds.
    eye_local: [f32; 3],
    axes_local: [[f32; 3]; 3],
}

impl Prepared {
    #[inline]
    fn to_local(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
            r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
            r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
        ]
    }

    #[inline]
    fn to_world(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.rotation;
        [dot(r[0], v), dot(r[1], v), dot(r[2], v)]
    }

    /// The primary ray of a pixel (`u`, `v` image-plane coordinates, `k` the inverse norm of
    /// the unnormalised direction) in the solid's local frame.
    #[inline]
    fn pixel_ray(&self, u: f32, v: f32, k: f32) -> Ray {
        let [f, r, d] = &self.axes_local;
        let dir = Vector::new(
            (f[0] + u * r[0] + v * d[0]) * k,
            (f[1] + u * r[1] + v * d[1]) * k,
            (f[2] + u * r[2] + v * d[2]) * k,
        );
        Ray::new(
            Vector::new(self.eye_local[0], self.eye_local[1], self.eye_local[2]),
            dir,
        )
    }

    /// Distance along the pixel's ray to the solid, if it is hit before `max`.
    #[inline]
    fn distance(&self, u: f32, v: f32, k: f32, max: f32) -> Option<f32> {
        let ray = self.pixel_ray(u, v, k);
        match &self.solid {
            Solid::Cuboid(s) => s.cast_local_ray(&ray, max, true),
            Solid::Ball(s) => s.cast_local_ray(&ray, max, true),
            Solid::Capsule(s) => s.cast_local_ray(&ray, max, true),
            Solid::Cylinder(s) => s.cast(ray.origin, ray.dir, max).map(|(t, _)| t),
        }
    }

    /// Distance along the ray and the local normal and point of the nearest hit.
    #[inline]
    fn cast(&self, u: f32, v: f32, k: f32, max: f32) -> Option<(f32, [f32; 3], [f32; 3])> {
        let ray = self.pixel_ray(u, v, k);
        let (t, n) = match &self.solid {
            Solid::Cuboid(s) => s
                .cast_local_ray_and_get_normal(&ray, max, true)
                .map(|h| (h.time_of_impact, h.normal)),
            Solid::Ball(s) => s
                .cast_local_ray_and_get_normal(&ray, max, true)
                .map(|h| (h.time_of_impact, h.normal)),
            Solid::Capsule(s) => s
                .cast_local_ray_and_get_normal(&ray, max, true)
                .map(|h| (h.time_of_impact, h.normal)),
            Solid::Cylinder(s) => s
                .cast(ray.origin, ray.dir, max)
                .map(|(t, n)| (t, Vector::new(n[0], n[1], n[2]))),
        }?;
        let q = ray.point_at(t);
        Some((t, [n.x, n.y, n.z], [q.x, q.y, q.z]))
    }
}

fn prepare(scene: &RenderScene, cam: &CameraFrame, res: Resolution) -> Result<Vec<Prepared>> {
    let mut out = Vec::with_capacity(scene.objects.len());
    for (index, o) in scene.objects.iter().enumerate() {
        if !o.shape.is_valid() {
            return Err(RenderError::InvalidShape {
                index,
                reason: format!("{:?}", o.shape),
            });
        }
        if o.placement
            .translation
            .iter()
            .chain(o.placement.rotation.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return Err(RenderError::InvalidShape {
                index,
                reason: "non-finite placement".into(),
            });
        }
        let solid = match o.shape {
            Shape::Cuboid { half_extents: h } => {
                Solid::Cuboid(Cuboid::new(Vector::new(h[0], h[1], h[2])))
            }
            Shape::Ball { radius } => Solid::Ball(Ball::new(radius)),
            Shape::Capsule {
                radius,
                half_length,
            } => Solid::Capsule(Capsule::new_z(half_length, radius)),
            Shape::Cylinder {
                radius,
                half_length,
            } => Solid::Cylinder(ZCylinder {
                radius,
                half_length,
            }),
        };
        let rect = screen_rect(cam, res, o.placement.translation, o.shape.bounding_radius());
        if rect[0] >= rect[1] || rect[2] >= rect[3] {
            continue;
        }
        let mut p = Prepared {
            solid,
            rotation: o.placement.rotation,
            material: o.material,
            rect,
            eye_local: [0.0; 3],
            axes_local: [[0.0; 3]; 3],
        };
        let t = o.placement.translation;
        p.eye_local = p.to_local([cam.eye[0] - t[0], cam.eye[1] - t[1], cam.eye[2] - t[2]]);
        p.axes_local = [
            p.to_local(cam.forward),
            p.to_local(cam.right),
            p.to_local(cam.down),
        ];
        out.push(p);
    }
    Ok(out)
}

/// Conservative pixel rectangle of a bounding sphere.
fn screen_rect(cam: &CameraFrame, res: Resolution, centre: [f32; 3], radius: f32) -> [i32; 4] {
    let full = [0, res.width as i32, 0, res.height as i32];
    let c = cam.camera_coordinates(centre);
    if c[2] + radius < cam.near {
        return [0, 0, 0, 0];
    }
    let z = c[2] - radius;
    if z <= cam.near * 0.5 {
        return full;
    }
    // Bound the sphere's projection by the box [c - r, c + r] seen at the nearest depth z.
    let f = cam.focal;
    let xs = [
        (c[0] - radius) / z,
        (c[0] + radius) / z,
        (c[0] - radius) / (c[2] + radius),
        (c[0] + radius) / (c[2] + radius),
    ];
    let ys = [
        (c[1] - radius) / z,
        (c[1] + radius) / z,
        (c[1] - radius) / (c[2] + radius),
        (c[1] + radius) / (c[2] + radius),
    ];
    let (xmin, xmax) = xs
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let (ymin, ymax) = ys
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let x0 = ((cam.cx + xmin * f).floor() as i32 - 1).max(0);
    let x1 = ((cam.cx + xmax * f).ceil() as i32 + 1).min(res.width as i32);
    let y0 = ((cam.cy + ymin * f).floor() as i32 - 1).max(0);
    let y1 = ((cam.cy + ymax * f).ceil() as i32 + 1).min(res.height as i32);
    [x0, x1, y0, y1]
}

struct Shading {
    light_dir: [f32; 3],
    intensity: f32,
    ambient: f32,
    colour: [f32; 3],
    background: [f32; 3],
}

/// Renders rows `y0..y0 + rows` into `rgb` (interleaved per row: RGB per pixel) and `depth`.
fn render_rows(
    objs: &[Prepared],
    cam: &CameraFrame,
    sh: &Shading,
    res: Resolution,
    y0: usize,
    rgb: &mut [f32],
    depth: Option<&mut [f32]>,
) {
    let w = res.width;
    let mut depth = depth;
    let mut candidates: Vec<usize> = Vec::with_capacity(objs.len());
    let rows = rgb.len() / (3 * w);
    for r in 0..rows {
        let y = (y0 + r) as i32;
        candidates.clear();
        candidates.extend(
            objs.iter()
                .enumerate()
                .filter(|(_, o)| y >= o.rect[2] && y < o.rect[3])
                .map(|(i, _)| i),
        );
        for x in 0..w {
            let xi = x as i32;
            let (u, v) = cam.plane(x, y as usize);
            let k = 1.0 / (1.0 + u * u + v * v).sqrt();
            let dir = cam.direction(u, v, k);
            // The ray is unit length and its forward component is k.
            let limit = cam.far / k;
            let mut max = limit;
            let mut nearest: Option<usize> = None;
            for &i in &candidates {
                let o = &objs[i];
                if xi < o.rect[0] || xi >= o.rect[1] {
                    continue;
                }
                if let Some(t) = o.distance(u, v, k, max) {
                    max = t;
                    nearest = Some(i);
                }
            }
            // Only the nearest solid needs its normal and surface point.
            let best =
                nearest.and_then(|i| objs[i].cast(u, v, k, limit).map(|(t, n, p)| (t, i, n, p)));
            let px = (r * w + x) * 3;
            match best {
                Some((t, i, n_local, p_local)) => {
                    let o = &objs[i];
                    let mut n = normalize(o.to_world(n_local));
                    if dot(n, dir) > 0.0 {
                        n = [-n[0], -n[1], -n[2]];
                    }
                    let lambert = dot(n, sh.light_dir).max(0.0);
                    let albedo = o.material.albedo(p_local);
                    let k = sh.ambient + sh.intensity * lambert;
                    for c in 0..3 {
                        rgb[px + c] = (albedo[c] * sh.colour[c] * k).clamp(0.0, 1.0);
                    }
                    if let Some(d) = depth.as_deref_mut() {
                        let z = t * k;
                        d[r * w + x] = ((z - cam.near) / (cam.far - cam.near)).clamp(0.0, 1.0);
                    }
                }
                None => {
                    rgb[px..px + 3].copy_from_slice(&sh.background);
                    if let Some(d) = depth.as_deref_mut() {
                        d[r * w + x] = 1.0;
                    }
                }
            }
        }
    }
}

fn shading(scene: &RenderScene) -> Shading {
    let l = &scene.lighting;
    Shading {
        light_dir: normalize(l.direction),
        intensity: l.intensity,
        ambient: l.ambient,
        colour: l.colour,
        background: scene.background,
    }
}

/// Converts interleaved rows to the planar `[C, H, W]` layout of [`Image`].
fn to_planar(interleaved: &[f32], res: Resolution) -> Vec<f32> {
    let n = res.width * res.height;
    let mut out = vec![0.0; 3 * n];
    for (i, px) in interleaved.chunks_exact(3).enumerate() {
        out[i] = px[0];
        out[n + i] = px[1];
        out[2 * n + i] = px[2];
    }
    out
}

/// Renders one frame on the calling thread (RGB, and depth when `with_depth`).
pub fn render(
    scene: &RenderScene,
    camera: &Camera,
    res: Resolution,
    with_depth: bool,
) -> Result<Image> {
    let cam = camera.frame(res)?;
    let objs = prepare(scene, &cam, res)?;
    let sh = shading(scene);
    let mut rgb = vec![0.0; 3 * res.width * res.height];
    let mut depth = with_depth.then(|| vec![0.0; res.width * res.height]);
    render_rows(&objs, &cam, &sh, res, 0, &mut rgb, depth.as_deref_mut());
    Ok(Image {
        width: res.width,
        height: res.height,
        rgb: to_planar(&rgb, res),
        depth,
    })
}

/// Renders one frame with rayon over rows (for large images).
pub fn render_parallel_rows(
    scene: &RenderScene,
    camera: &Camera,
    res: Resolution,
    with_depth: bool,
) -> Result<Image> {
    let cam = camera.frame(res)?;
    let objs = prepare(scene, &cam, res)?;
    let sh = shading(scene);
    let w = res.width;
    let mut rgb = vec![0.0; 3 * w * res.height];
    let mut depth = vec![0.0; w * res.height];
    const BAND: usize = 8;
    rgb.par_chunks_mut(3 * w * BAND)
        .zip(depth.par_chunks_mut(w * BAND))
        .enumerate()
        .for_each(|(b, (c, d))| {
            render_rows(&objs, &cam, &sh, res, b * BAND, c, Some(d));
        });
    Ok(Image {
        width: w,
        height: res.height,
        rgb: to_planar(&rgb, res),
        depth: with_depth.then_some(depth),
    })
}

/// Renders many frames with rayon over frames (each frame on one thread).
pub fn render_batch(
    jobs: &[(RenderScene, Camera)],
    res: Resolution,
    with_depth: bool,
) -> Result<Vec<Image>> {
    jobs.par_iter()
        .map(|(s, c)| render(s, c, res, with_depth))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inside(p: Vector) -> bool {
        (p.x * p.x + p.y * p.y).sqrt() < 0.05 - 1e-5 && p.z.abs() < 0.08 - 1e-5
    }

    #[test]
    fn analytic_cylinder_finds_the_first_surface_point() {
        let cyl = ZCylinder {
            radius: 0.05,
            half_length: 0.08,
        };
        let mut state = 0x1234_5678u32;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            (state as f32 / u32::MAX as f32) * 2.0 - 1.0
        };
        let (mut hits, mut caps) = (0, 0);
        for _ in 0..2000 {
            let o = Vector::new(rnd() * 0.3, rnd() * 0.3, rnd() * 0.3 + 0.4);
            let target = Vector::new(rnd() * 0.07, rnd() * 0.07, rnd() * 0.1);
            let d = (target - o).normalize();
            let reach = match cyl.cast(o, d, 10.0) {
                Some((t, n)) => {
                    hits += 1;
                    let q = o + d * t;
                    let rq = (q.x * q.x + q.y * q.y).sqrt();
                    let side = (rq - 0.05).abs() < 1e-5 && q.z.abs() <= 0.08 + 1e-5;
                    let cap = (q.z.abs() - 0.08).abs() < 1e-5 && rq <= 0.05 + 1e-5;
                    assert!(side || cap, "{q:?} is not on the cylinder");
                    caps += usize::from(cap);
                    let want = if cap {
                        [0.0, 0.0, q.z.signum()]
                    } else {
                        [q.x / 0.05, q.y / 0.05, 0.0]
                    };
                    assert!(
                        side && cap || (0..3).all(|i| (n[i] - want[i]).abs() < 1e-3),
                        "{n:?} vs {want:?}"
                    );
                    t
                }
                None => 1.0,
            };
            // No point of the ray before the hit (or anywhere, on a miss) is inside.
            for k in 0..200 {
                let p = o + d * (reach * k as f32 / 200.0);
                assert!(!inside(p), "ray enters before its reported hit at {p:?}");
            }
        }
        assert!(hits > 500 && caps > 100, "{hits} hits, {caps} on the caps");
    }
}
