//! Scenes with several objects: `targets` different faces, up to `instances_max` boxes of
//! each, 1 to 4 boxes a scene, each placed as the random preset places its one box (distance,
//! tilt, spin), none covering another in either view.

use nalgebra::{Rotation3, Vector3};
use surfgrasp::geometry::RigidExt;
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::util::Rng;

use crate::placement::box_lowest_y;
use crate::render::{render_stereo, BoxObject, Texture};
use crate::texture::texture_f32;
use crate::workspace::{
    add_wall_and_clutter, empty_world, face_angles, face_texture, lighting, preset_robot,
    random_pose, scene_rng, sensor, set_rig, table_at, to_u8, ObjectTruth, RenderedScene,
    SceneTruth, SynthParams, MAX_OBJECTS,
};

/// Pixels between any two boxes' silhouettes, in both views.
const GAP_PX: f64 = 6.0;

/// The face textures of a set with several targets: target 0's is the set's face texture,
/// each other one procedural with a seed of its own.
pub fn target_textures(p: &SynthParams) -> Vec<Texture> {
    let first = face_texture(p);
    let mut all = vec![first.clone()];
    for k in 1..p.targets {
        let seed = p.seed.wrapping_mul(31).wrapping_add(5 + 7919 * k as u64);
        all.push(Texture {
            width: first.width,
            height: first.height,
            pixels: texture_f32(first.width, first.height, seed),
        });
    }
    all
}

/// The name of target `k` of a set with several ("t0", "t1", ...).
pub fn target_name(k: usize) -> String {
    format!("t{k}")
}

/// The bounding box `[x0, y0, x1, y1]` of a box's eight corners in both views (left, right);
/// `None` when a corner does not project.
fn silhouettes(rig: &StereoRig, b: &BoxObject) -> Option<Silhouettes> {
    let mut out = [[
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ]; 2];
    let [w, h, d] = b.size;
    for sx in [-0.5, 0.5] {
        for sy in [-0.5, 0.5] {
            for z in [0.0, d] {
                let q = b.centre + b.axes * Vector3::new(sx * w, sy * h, z);
                let px = [rig.left.project(&q)?, rig.right.project(&rig.to_right(&q))?];
                for (o, p) in out.iter_mut().zip(px) {
                    *o = [
                        o[0].min(p[0]),
                        o[1].min(p[1]),
                        o[2].max(p[0]),
                        o[3].max(p[1]),
                    ];
                }
            }
        }
    }
    Some(out)
}

/// Whether two silhouettes (of [`silhouettes`]) come within [`GAP_PX`] in either view.
fn too_close(a: &Silhouettes, b: &Silhouettes) -> bool {
    a.iter().zip(b).any(|(p, q)| {
        p[0] < q[2] + GAP_PX && q[0] < p[2] + GAP_PX && p[1] < q[3] + GAP_PX && q[1] < p[3] + GAP_PX
    })
}

/// A box placed in a scene: its target, face centre and axes.
pub type Placed = (usize, Vector3<f64>, Rotation3<f64>);

/// A box's silhouettes in both views (see [`silhouettes`]).
type Silhouettes = [[f64; 4]; 2];

/// The boxes of one scene: how many, which target each shows, and where (up to 100 draws
/// per box for a place clear of the others; a box that finds none is left out).
fn place_boxes(p: &SynthParams, rig: &StereoRig, rng: &mut Rng, [fw, fh]: [f64; 2]) -> Vec<Placed> {
    let count = 1 + rng.below(MAX_OBJECTS);
    let mut per_target = vec![0usize; p.targets];
    let mut placed: Vec<(Placed, Silhouettes)> = Vec::new();
    for _ in 0..count {
        let open: Vec<usize> = (0..p.targets)
            .filter(|&t| per_target[t] < p.instances_max)
            .collect();
        if open.is_empty() {
            break;
        }
        let t = open[rng.below(open.len())];
        for _ in 0..100 {
            let (c, axes) = random_pose(p, rig, rng, fw, fh);
            let b = box_at(c, axes, [fw, fh, p.box_depth_m], 0, [1.0; 6]);
            let Some(s) = silhouettes(rig, &b) else {
                continue;
            };
            if placed.iter().all(|o| !too_close(&o.1, &s)) {
                per_target[t] += 1;
                placed.push(((t, c, axes), s));
                break;
            }
        }
    }
    placed.into_iter().map(|(p, _)| p).collect()
}

fn box_at(
    centre: Vector3<f64>,
    axes: Rotation3<f64>,
    size: [f64; 3],
    front: usize,
    shade: [f32; 6],
) -> BoxObject {
    BoxObject {
        centre,
        axes,
        size,
        front,
        sides: 1,
        side_px_per_m: 1500.0,
        shade,
    }
}

/// Renders scene `index` of a set with several targets (`faces`, one per target).
pub fn render_scene(p: &SynthParams, faces: &[Texture], index: usize) -> RenderedScene {
    let mut rng = scene_rng(p, index);
    let rig = set_rig(p);
    let robot = preset_robot();
    let face = &faces[0];
    let size = [
        p.face_width_m,
        p.face_width_m * face.height as f64 / face.width as f64,
    ];
    let mut world = empty_world(p, face, &mut rng);
    // Target k > 0's face is texture 5 + k (after the set's fixed textures).
    let first_extra = world.textures.len();
    world.textures.extend(faces[1..].iter().cloned());
    let present = rng.uniform() >= p.absent_fraction;
    let boxes = if present {
        place_boxes(p, &rig, &mut rng, size)
    } else {
        Vec::new()
    };
    let (gain, light) = lighting(p, &mut rng);
    let shade = |n: Vector3<f64>| (gain * (0.55 + 0.45 * n.dot(&light).max(0.0))) as f32;
    let box_size = [size[0], size[1], p.box_depth_m];
    let mut lowest: f64 = 0.04;
    let mut far = Vector3::new(0.0, 0.0, p.distance_m[0]);
    for &(t, c, axes) in &boxes {
        let col = |k: usize| axes.matrix().column(k).into_owned();
        let shades = [-col(2), col(2), -col(0), col(0), -col(1), col(1)].map(shade);
        let front = if t == 0 { 0 } else { first_extra + t - 1 };
        world.boxes.push(box_at(c, axes, box_size, front, shades));
        lowest = lowest.max(box_lowest_y(&c, &axes, box_size));
        if c.z > far.z {
            far = c;
        }
    }
    world
        .surfaces
        .push(table_at(lowest, far.z, shade(-Vector3::y())));
    add_wall_and_clutter(&mut world, &far, gain, &mut rng);
    let (mut left, mut right) = render_stereo(&world, &rig, p.supersample);
    let (rg, ro) = (rng.range(0.88, 1.12), rng.range(-8.0, 8.0));
    let w = rig.left.width;
    sensor(&mut left, w, p.blur, p.noise, 1.0, 0.0, &mut rng);
    sensor(&mut right, w, p.blur, p.noise, rg, ro, &mut rng);
    let objects: Vec<ObjectTruth> = boxes
        .iter()
        .map(|&(t, c, axes)| {
            let (tilt, spin) = face_angles(&c, &axes);
            ObjectTruth {
                target: t,
                camera_xyz: c,
                robot_xyz: robot.apply(&c),
                camera_rotation: axes,
                tilt_deg: tilt,
                spin_deg: spin,
            }
        })
        .collect();
    RenderedScene {
        truth: SceneTruth::of_objects(format!("S{:04}", index + 1), objects),
        left: to_u8(left),
        right: to_u8(right),
    }
}
