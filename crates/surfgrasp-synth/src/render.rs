//! A small ray caster for synthetic stereo scenes with exact ground truth: a textured box, a
//! table, a background wall and occluding clutter, seen through a calibrated [`Camera`]
//! (lens distortion included: each sample's ray comes from undistorting its pixel, so the
//! image is exactly what the calibration predicts).
//!
//! True perspective, visible surfaces only (the nearest hit along each ray), textures sampled
//! bilinearly, every pixel the mean of `ss x ss` sub-samples (anti-aliasing). Written here
//! because no crate renders to a calibrated camera model with the ground truth this needs.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;
use surfgrasp::geometry::interpolate;

use surfgrasp::geometry::camera::Camera;
use surfgrasp::stereo::rig::StereoRig;

/// A grey texture, row-major, values in `[0, 255]`.
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<f32>,
}

impl Texture {
    /// Bilinear sample at `(x, y)` (pixel centres at integers), clamped to the edge pixels.
    pub fn clamped(&self, x: f64, y: f64) -> f32 {
        let xc = x.clamp(0.0, (self.width - 1) as f64);
        let yc = y.clamp(0.0, (self.height - 1) as f64);
        self.at(xc, yc)
    }

    /// Bilinear sample with the texture repeated in both directions.
    pub fn wrapped(&self, x: f64, y: f64) -> f32 {
        let (w, h) = ((self.width - 1) as f64, (self.height - 1) as f64);
        // floor rather than rem_euclid: the same value, without libm's slow fmod.
        self.at(x - w * (x / w).floor(), y - h * (y / h).floor())
    }

    fn at(&self, x: f64, y: f64) -> f32 {
        interpolate(&self.pixels, self.width, self.height, x, y)
    }
}

/// The box whose front face is the target. Its frame is the target frame: origin at the centre
/// of the front face, x along the target image's columns, y along its rows, z into the box.
#[derive(Clone, Debug)]
pub struct BoxObject {
    /// Centre of the front face, left camera frame, metres.
    pub centre: Vector3<f64>,
    /// Columns: the box's x, y, z axes in the left camera frame.
    pub axes: Rotation3<f64>,
    /// Front face width and height, and the box's depth, metres.
    pub size: [f64; 3],
    /// Index into [`World::textures`] of the front face (mapped over the whole face).
    pub front: usize,
    /// Texture of the other five faces (repeated, `side_px_per_m` texture pixels per metre).
    pub sides: usize,
    pub side_px_per_m: f64,
    /// Brightness factors of the faces, in the order front (-z), back (+z), -x, +x, -y, +y.
    pub shade: [f32; 6],
}

/// A textured plane, bounded to a rectangle when `half_size` is given.
#[derive(Clone, Debug)]
pub struct Surface {
    pub centre: Vector3<f64>,
    /// In-plane axes (unit, orthogonal), left camera frame.
    pub ax: Vector3<f64>,
    pub ay: Vector3<f64>,
    pub half_size: Option<[f64; 2]>,
    pub texture: usize,
    /// Texture pixels per metre (the texture repeats).
    pub px_per_m: f64,
    pub shade: f32,
}

/// Everything a camera can see.
#[derive(Clone, Debug, Default)]
pub struct World {
    pub textures: Vec<Texture>,
    pub target: Option<BoxObject>,
    /// More boxes: the other objects of a scene with several (their faces are other targets'
    /// or more instances of one).
    pub boxes: Vec<BoxObject>,
    /// Table, wall, clutter, occluders.
    pub surfaces: Vec<Surface>,
    /// Value where a ray hits nothing.
    pub background: f32,
}

impl BoxObject {
    /// Nearest hit of the ray `o + t d` (left frame) with `0 < t < before`: `(t, value)`.
    fn hit(
        &self,
        world: &World,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        before: f64,
    ) -> Option<(f64, f32)> {
        let inv = self.axes.inverse();
        let (ol, dl) = (inv * (o - self.centre), inv * d);
        let [w, h, depth] = self.size;
        let lo = [-w / 2.0, -h / 2.0, 0.0];
        let hi = [w / 2.0, h / 2.0, depth];
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut face = 0usize;
        for k in 0..3 {
            if dl[k].abs() < 1e-15 {
                if ol[k] < lo[k] || ol[k] > hi[k] {
                    return None;
                }
                continue;
            }
            let (a, b) = ((lo[k] - ol[k]) / dl[k], (hi[k] - ol[k]) / dl[k]);
            let (near, far, near_face) = if a < b {
                (a, b, 2 * k)
            } else {
                (b, a, 2 * k + 1)
            };
            if near > t0 {
                t0 = near;
                face = near_face;
            }
            t1 = t1.min(far);
        }
        if t0 > t1 || t0 <= 0.0 || t0 >= before {
            return None;
        }
        let p = ol + dl * t0;
        // Faces by entry: 2k is the low side of axis k, 2k+1 the high side.
        let tex = &world.textures;
        let (value, shade) = match face {
            4 => {
                // z = 0: the front face, the target image stretched over w x h.
                let t = &tex[self.front];
                let u = (p.x + w / 2.0) / w * t.width as f64 - 0.5;
                let v = (p.y + h / 2.0) / h * t.height as f64 - 0.5;
                (t.clamped(u, v), self.shade[0])
            }
            _ => {
                let t = &tex[self.sides];
                let s = self.side_px_per_m;
                let (u, v) = match face / 2 {
                    0 => (p.z, p.y),
                    1 => (p.x, p.z),
                    _ => (p.x, p.y),
                };
                let idx = match face {
                    5 => 1,
                    0 => 2,
                    1 => 3,
                    2 => 4,
                    _ => 5,
                };
                (t.wrapped(u * s + 1e3, v * s + 1e3), self.shade[idx])
            }
        };
        Some((t0, value * shade))
    }
}

impl Surface {
    /// The ray parameter and in-plane coordinates of the hit, without shading (so that only
    /// the nearest hit along a ray pays for a texture lookup).
    fn intersect(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, f64, f64)> {
        let n = self.ax.cross(&self.ay);
        self.intersect_with(&n, (self.centre - o).dot(&n), o, d)
    }

    /// [`Surface::intersect`] with the normal `n` and `(centre - o) . n` precomputed (they are
    /// the same for every ray from one camera).
    fn intersect_with(
        &self,
        n: &Vector3<f64>,
        cn: f64,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
    ) -> Option<(f64, f64, f64)> {
        let den = d.dot(n);
        if den.abs() < 1e-15 {
            return None;
        }
        let t = cn / den;
        if t <= 0.0 {
            return None;
        }
        let q = o + d * t - self.centre;
        let (x, y) = (q.dot(&self.ax), q.dot(&self.ay));
        if let Some([hx, hy]) = self.half_size {
            if x.abs() > hx || y.abs() > hy {
                return None;
            }
        }
        Some((t, x, y))
    }

    fn shade(&self, world: &World, x: f64, y: f64) -> f32 {
        let tex = &world.textures[self.texture];
        tex.wrapped(x * self.px_per_m + 1e4, y * self.px_per_m + 1e4) * self.shade
    }
}

impl World {
    /// The value seen along a ray (left frame).
    pub fn trace(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> f32 {
        let planes: Vec<(Vector3<f64>, f64)> = self.planes_from(o);
        self.trace_prepared(&planes, o, d)
    }

    /// Each surface's normal and `(centre - o) . normal` for rays from `o`.
    fn planes_from(&self, o: &Vector3<f64>) -> Vec<(Vector3<f64>, f64)> {
        self.surfaces
            .iter()
            .map(|s| {
                let n = s.ax.cross(&s.ay);
                (n, (s.centre - o).dot(&n))
            })
            .collect()
    }

    fn trace_prepared(
        &self,
        planes: &[(Vector3<f64>, f64)],
        o: &Vector3<f64>,
        d: &Vector3<f64>,
    ) -> f32 {
        let mut nearest: Option<(f64, usize, f64, f64)> = None;
        for (i, (s, (n, cn))) in self.surfaces.iter().zip(planes).enumerate() {
            if let Some((t, x, y)) = s.intersect_with(n, *cn, o, d) {
                if nearest.is_none_or(|n| t < n.0) {
                    nearest = Some((t, i, x, y));
                }
            }
        }
        let mut before = nearest.map_or(f64::INFINITY, |n| n.0);
        let mut hit = None;
        for b in self.target.iter().chain(&self.boxes) {
            if let Some((t, v)) = b.hit(self, o, d, before) {
                before = t;
                hit = Some(v);
            }
        }
        if let Some(v) = hit {
            return v;
        }
        match nearest {
            Some((_, i, x, y)) => self.surfaces[i].shade(self, x, y),
            None => self.background,
        }
    }

    /// Whether the ray from the left camera's centre to `p` (left frame) is blocked by a
    /// surface before reaching it.
    pub fn occluded_from_left(&self, p: &Vector3<f64>) -> bool {
        let o = Vector3::zeros();
        self.surfaces
            .iter()
            .any(|s| s.intersect(&o, p).is_some_and(|(t, _, _)| t < 1.0 - 1e-9))
    }
}

/// Renders the world through both cameras of `rig` (left, right), `ss x ss` sub-samples a
/// pixel ([`render`]).
pub fn render_stereo(world: &World, rig: &StereoRig, ss: usize) -> (Vec<f32>, Vec<f32>) {
    let left = render(
        world,
        &rig.left,
        (&Rotation3::identity(), &Vector3::zeros()),
        ss,
    );
    let right = render(
        world,
        &rig.right,
        (&rig.extrinsics.rotation, &rig.extrinsics.translation.vector),
        ss,
    );
    (left, right)
}

/// Renders the world through `cam`, whose frame is `X_cam = rotation X_left + translation`;
/// each pixel averages `ss x ss` sub-samples. Values in `[0, 255]` before any sensor model.
pub fn render(
    world: &World,
    cam: &Camera,
    (rotation, translation): (&Rotation3<f64>, &Vector3<f64>),
    ss: usize,
) -> Vec<f32> {
    let (w, h) = (cam.width, cam.height);
    let ss = ss.max(1);
    let inv: Matrix3<f64> = rotation.inverse().into_inner();
    let origin = -(inv * translation);
    let planes = world.planes_from(&origin);
    let mut out = vec![0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let mut acc = 0.0f32;
            let mut n = 0u32;
            for sy in 0..ss {
                for sx in 0..ss {
                    let u = x as f64 - 0.5 + (sx as f64 + 0.5) / ss as f64;
                    let v = y as f64 - 0.5 + (sy as f64 + 0.5) / ss as f64;
                    // Outside the invertible region of the lens model a pixel sees nothing.
                    if let Some(r) = cam.ray([u, v]) {
                        acc += world.trace_prepared(&planes, &origin, &(inv * r));
                    } else {
                        acc += world.background;
                    }
                    n += 1;
                }
            }
            *px = acc / n as f32;
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(v: f32) -> Texture {
        Texture {
            width: 4,
            height: 4,
            pixels: vec![v; 16],
        }
    }

    #[test]
    fn frontal_face_covers_its_projected_area() {
        // A white 10 x 8 cm face at 0.5 m, frontal, on black: the rendered coverage must equal
        // the projected rectangle's area, f^2 w h / Z^2 pixels.
        let cam = Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480);
        let world = World {
            textures: vec![flat(255.0), flat(0.0)],
            target: Some(BoxObject {
                centre: Vector3::new(0.013, -0.007, 0.5),
                axes: Rotation3::identity(),
                size: [0.1, 0.08, 0.05],
                front: 0,
                sides: 1,
                side_px_per_m: 100.0,
                shade: [1.0; 6],
            }),
            boxes: vec![],
            surfaces: vec![],
            background: 0.0,
        };
        let img = render(&world, &cam, (&Rotation3::identity(), &Vector3::zeros()), 4);
        let area: f64 = img.iter().map(|&v| v as f64 / 255.0).sum();
        let want = 800.0 * 800.0 * 0.1 * 0.08 / 0.25;
        assert!((area - want).abs() < 0.002 * want, "{area} vs {want}");
        // Its centroid is the projection of the face centre, within the quantisation of
        // edge coverage by ss x ss sub-samples (1 / (2 ss) px per edge).
        let (mut sx, mut sy) = (0.0, 0.0);
        for (i, &v) in img.iter().enumerate() {
            sx += (i % 640) as f64 * v as f64 / 255.0;
            sy += (i / 640) as f64 * v as f64 / 255.0;
        }
        let c = cam.project(&Vector3::new(0.013, -0.007, 0.5)).unwrap();
        assert!(
            (sx / area - c[0]).abs() < 0.125 && (sy / area - c[1]).abs() < 0.125,
            "{} {} vs {c:?}",
            sx / area,
            sy / area
        );
    }
}
