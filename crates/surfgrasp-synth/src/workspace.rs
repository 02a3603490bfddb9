//! Synthetic stereo workspaces with exact ground truth: the paper's experiment (`paper`) and
//! randomised scenes (`random`), rendered by [`super::render`] through a calibrated rig, with
//! a sensor model (blur, noise, a brightness difference between the cameras).
//!
//! Every scene is a pure function of `(params, index)`: its own seed is derived from the set's
//! seed and its index, so a set is deterministic at any thread count and any scene can be
//! regenerated alone.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::placement::{box_lowest_y, face_inside_both, facing, tilted_facing};
use super::render::{render_stereo, BoxObject, Surface, Texture, World};
use super::sequence;
use super::texture::texture_f32;

use surfgrasp::geometry::camera::Camera;
use surfgrasp::geometry::rotation::quaternion_xyzw;
use surfgrasp::geometry::{rigid, Rigid, RigidExt};
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::util::Rng;

/// Which scenes to make.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// The paper's nine positions L01-L09 (method.md), box frontal at about 38 cm.
    Paper,
    /// Random distance, rotation, tilt, occlusion and lighting; some scenes without the target.
    Random,
    /// A stereo video of the target moving in front of a fixed scene, out of view for a
    /// stretch ([`crate::sequence`]); `count` frames.
    Sequence,
}

/// Settings of a synthetic set, every default documented.
#[derive(Clone, Debug)]
pub struct SynthParams {
    pub preset: Preset,
    /// Scenes (`random` only; `paper` always has nine). Default 50.
    pub count: usize,
    pub seed: u64,
    /// The front face's texture (default: the project's procedural texture, 320 x 240 px).
    pub texture: Option<Texture>,
    /// Background wall images (default: procedural clutter).
    pub backgrounds: Vec<Texture>,
    /// Front face width, metres (default 0.12; the height follows the texture's aspect).
    pub face_width_m: f64,
    /// Box depth behind the face, metres (default 0.06).
    pub box_depth_m: f64,
    /// Distance range from the left camera to the face centre, metres (default 0.25-1.0).
    pub distance_m: [f64; 2],
    /// Largest out-of-plane tilt, degrees (default 60).
    pub max_tilt_deg: f64,
    /// Largest occluded share of the face (default 0.3); half the random scenes are occluded.
    pub max_occlusion: f64,
    /// Share of random scenes in which a nearer textured band, 5-15 cm in front of the face,
    /// hides 30-50 % of it across its centre (default 0: none; those scenes then have no
    /// other occluder). The faces of bins, where boxes hide the middle of each other.
    pub occluder_centre_fraction: f64,
    /// Share of random scenes without the target (a decoy box instead; default 0.1).
    pub absent_fraction: f64,
    /// Lens distortion of both cameras `(k1, k2, p1, p2, k3)` (default none).
    pub distortion: [f64; 5],
    /// Sensor noise sigma in grey levels (default 1.5) and blur sigma in pixels (default 0.6).
    pub noise: f64,
    pub blur: f64,
    /// Sub-samples per pixel side (default 3).
    pub supersample: usize,
    /// The right camera's rotation away from the left's orientation, degrees, about an axis
    /// mostly along y (default 0: a rectified pair). Its optical centre stays 6 cm along the
    /// left's x axis.
    pub right_rotation_deg: f64,
    /// Chessboard views to render for `calibrate stereo` (default 0: none).
    pub calibration_views: usize,
    /// Different targets in a scene with several objects (default 0: the classic scene of
    /// one target; `random` only): 1 to 4 boxes a scene, each showing one of them
    /// ([`crate::several`]).
    pub targets: usize,
    /// Most boxes of one target in such a scene (default 1).
    pub instances_max: usize,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            preset: Preset::Random,
            count: 50,
            seed: 1,
            texture: None,
            backgrounds: Vec::new(),
            face_width_m: 0.12,
            box_depth_m: 0.06,
            distance_m: [0.25, 1.0],
            max_tilt_deg: 60.0,
            max_occlusion: 0.3,
            occluder_centre_fraction: 0.0,
            absent_fraction: 0.1,
            distortion: [0.0; 5],
            noise: 1.5,
            blur: 0.6,
            supersample: 3,
            right_rotation_deg: 0.0,
            calibration_views: 0,
            targets: 0,
            instances_max: 1,
        }
    }
}

/// The ground truth of one scene (left camera frame unless said otherwise).
#[derive(Clone, Debug, PartialEq)]
pub struct SceneTruth {
    pub name: String,
    pub present: bool,
    /// Centre of the target face.
    pub camera_xyz: Option<Vector3<f64>>,
    pub robot_xyz: Option<Vector3<f64>>,
    /// The target frame (x along the image columns, y along its rows, z into the face) in the
    /// camera frame.
    pub camera_rotation: Option<Rotation3<f64>>,
    pub distance_m: Option<f64>,
    /// Angle between the face's normal and the line of sight, degrees.
    pub tilt_deg: Option<f64>,
    /// In-plane rotation, degrees.
    pub spin_deg: Option<f64>,
    /// Share of the face hidden from the left camera by clutter.
    pub occlusion: f64,
    /// Whether the face's centre is hidden from the left camera.
    pub centre_hidden: bool,
    /// In a scene with several objects, every box (empty otherwise); the fields above then
    /// describe the first target's nearest box.
    pub objects: Vec<ObjectTruth>,
}

/// One box of a scene with several objects (left camera frame).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectTruth {
    /// Which target's face it shows (its index in the set's list).
    pub target: usize,
    /// Centre of the face.
    pub camera_xyz: Vector3<f64>,
    pub robot_xyz: Vector3<f64>,
    /// The face's frame, as [`SceneTruth::camera_rotation`].
    pub camera_rotation: Rotation3<f64>,
    pub tilt_deg: f64,
    pub spin_deg: f64,
}

impl SceneTruth {
    /// The truth of a scene with several objects: `objects`, with the single-target fields
    /// taken from the first target's nearest box (absent when it has none).
    pub fn of_objects(name: String, objects: Vec<ObjectTruth>) -> SceneTruth {
        let first = objects
            .iter()
            .filter(|o| o.target == 0)
            .min_by(|a, b| a.camera_xyz.norm().total_cmp(&b.camera_xyz.norm()));
        SceneTruth {
            name,
            present: first.is_some(),
            camera_xyz: first.map(|o| o.camera_xyz),
            robot_xyz: first.map(|o| o.robot_xyz),
            camera_rotation: first.map(|o| o.camera_rotation),
            distance_m: first.map(|o| o.camera_xyz.norm()),
            tilt_deg: first.map(|o| o.tilt_deg),
            spin_deg: first.map(|o| o.spin_deg),
            occlusion: 0.0,
            centre_hidden: false,
            objects,
        }
    }

    pub fn quaternion_xyzw(&self) -> Option<[f64; 4]> {
        self.camera_rotation.as_ref().map(quaternion_xyzw)
    }
}

/// One rendered scene.
pub struct RenderedScene {
    pub truth: SceneTruth,
    pub left: Vec<u8>,
    pub right: Vec<u8>,
}

/// The rig of every preset: the paper's 640 x 480, f = 800 px, 6 cm rectified pair, with the
/// requested distortion.
pub fn preset_rig(distortion: [f64; 5]) -> StereoRig {
    let cam = Camera {
        distortion,
        ..Camera::pinhole(800.0, 800.0, 319.5, 239.5, 640, 480)
    };
    StereoRig::rectified(cam, 0.06, "preset rig").expect("a valid rig")
}

/// The rig of a set: [`preset_rig`] with the right camera turned by
/// `p.right_rotation_deg` about the axis `(0.2, 1, 0.1)` (normalised), its centre kept at
/// `(0.06, 0, 0)` in the left frame, so `T = -R C_right`.
pub fn set_rig(p: &SynthParams) -> StereoRig {
    let mut rig = preset_rig(p.distortion);
    if p.right_rotation_deg != 0.0 {
        let axis = Unit::new_normalize(Vector3::new(0.2, 1.0, 0.1));
        let r = Rotation3::from_axis_angle(&axis, p.right_rotation_deg.to_radians());
        let centre = rig.right_centre();
        rig.extrinsics.rotation = r;
        rig.extrinsics.translation.vector = -(r * centre);
    }
    rig
}

/// The paper's camera-to-robot transform, for optical camera frames (the paper's own camera
/// frame has y up): `robot = R cam + t`,
/// `R = [[0,0,-1],[1,0,0],[0,-1,0]]`, `t = (0.379, 0.035, -0.325)` m.
pub fn preset_robot() -> Rigid {
    rigid(
        Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        )),
        Vector3::new(0.379, 0.035, -0.325),
    )
}

/// The paper's positions L01-L09 in the robot frame, metres (method.md).
pub const PAPER_POSITIONS: [[f64; 3]; 9] = [
    [0.0, 0.0, -0.325],
    [0.0, -0.025, -0.325],
    [0.0, -0.05, -0.325],
    [0.0, 0.025, -0.325],
    [0.0, 0.05, -0.325],
    [0.025, 0.0, -0.325],
    [0.05, 0.0, -0.325],
    [0.0, 0.0, -0.265],
    [0.0, 0.0, -0.245],
];

/// The face texture of a set: the given one, or the procedural default.
pub fn face_texture(p: &SynthParams) -> Texture {
    p.texture.clone().unwrap_or_else(|| Texture {
        width: 320,
        height: 240,
        pixels: texture_f32(320, 240, p.seed.wrapping_mul(31).wrapping_add(5)),
    })
}

/// Most targets of a set with several.
pub const MAX_TARGETS: usize = 64;

/// Most boxes in one scene of a set with several targets.
pub const MAX_OBJECTS: usize = 4;

/// A synthetic-set setting outside its range; the message names the flag.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InvalidSetting(pub String);

/// Checks the settings; the error names the flag.
pub fn validate(p: &SynthParams) -> std::result::Result<(), InvalidSetting> {
    let bad = |m: String| Err(InvalidSetting(m));
    if !(p.distance_m[0] > 0.05 && p.distance_m[1] >= p.distance_m[0] && p.distance_m[1] < 20.0) {
        return bad(format!(
            "--distance {:?}: need 0.05 < min <= max < 20 m",
            p.distance_m
        ));
    }
    if !(0.0..=85.0).contains(&p.max_tilt_deg) {
        return bad(format!("--max-tilt {}: need 0-85 degrees", p.max_tilt_deg));
    }
    if !(0.0..=0.9).contains(&p.max_occlusion) {
        return bad(format!("--max-occlusion {}: need 0-0.9", p.max_occlusion));
    }
    if !(0.0..=1.0).contains(&p.occluder_centre_fraction) {
        return bad(format!(
            "--occluder-centre-fraction {}: need 0-1",
            p.occluder_centre_fraction
        ));
    }
    if !(0.0..=1.0).contains(&p.absent_fraction) {
        return bad(format!("--absent-fraction {}: need 0-1", p.absent_fraction));
    }
    if !(p.face_width_m > 0.0 && p.box_depth_m > 0.0) {
        return bad("face width and box depth must be positive".into());
    }
    if !(p.noise >= 0.0 && p.blur >= 0.0 && p.supersample >= 1 && p.supersample <= 8) {
        return bad("noise and blur must be >= 0, supersample 1-8".into());
    }
    if p.targets > MAX_TARGETS {
        return bad(format!("--targets {}: at most {MAX_TARGETS}", p.targets));
    }
    if p.targets > 0 && p.preset != Preset::Random {
        return bad("--targets: several targets need the random preset".into());
    }
    if !(1..=MAX_OBJECTS).contains(&p.instances_max) {
        return bad(format!(
            "--instances-max {}: need 1-{}",
            p.instances_max, MAX_OBJECTS
        ));
    }
    if p.right_rotation_deg.is_nan() || p.right_rotation_deg.abs() > 10.0 {
        return bad(format!(
            "--right-rotation {}: need at most 10 degrees (the views must overlap)",
            p.right_rotation_deg
        ));
    }
    Ok(())
}

/// The number of scenes of a set.
pub fn scene_count(p: &SynthParams) -> usize {
    match p.preset {
        Preset::Paper => PAPER_POSITIONS.len(),
        Preset::Random | Preset::Sequence => p.count,
    }
}

/// Rendered grey values as 8-bit pixels (rounded, clamped to 0-255).
pub(crate) fn to_u8(v: Vec<f32>) -> Vec<u8> {
    v.into_iter()
        .map(|x| x.round().clamp(0.0, 255.0) as u8)
        .collect()
}

pub(crate) fn clutter(seed: u64, w: usize, h: usize) -> Texture {
    Texture {
        width: w,
        height: h,
        pixels: texture_f32(w, h, seed),
    }
}

/// A scene with its textures and nothing in it yet. Textures: 0 the face, 1 the box sides,
/// 2 the wall, 3 the table, 4 clutter, 5 a decoy face.
pub(crate) fn empty_world(p: &SynthParams, face: &Texture, rng: &mut Rng) -> World {
    let wall = if p.backgrounds.is_empty() {
        clutter(rng.next_u64(), 512, 512)
    } else {
        p.backgrounds[rng.below(p.backgrounds.len())].clone()
    };
    World {
        textures: vec![
            face.clone(),
            clutter(rng.next_u64(), 128, 128),
            wall,
            clutter(rng.next_u64(), 256, 256),
            clutter(rng.next_u64(), 256, 256),
            clutter(rng.next_u64(), 320, 240),
        ],
        target: None,
        boxes: Vec::new(),
        surfaces: Vec::new(),
        background: 60.0,
    }
}

/// The path of a [`Preset::Sequence`] set.
pub fn sequence_path(p: &SynthParams) -> sequence::Path {
    sequence::Path {
        frames: p.count,
        distance_m: p.distance_m,
        max_tilt_deg: p.max_tilt_deg,
    }
}

/// The random stream of scene `index` of a set.
pub(crate) fn scene_rng(p: &SynthParams, index: usize) -> Rng {
    Rng::new(
        p.seed
            .wrapping_mul(0x9E37_79B9)
            .wrapping_add(index as u64 * 7919 + 1),
    )
}

/// Scene `index`'s name, whether the target is in it, and its face's centre and axes.
fn scene_pose(
    p: &SynthParams,
    rig: &StereoRig,
    rng: &mut Rng,
    index: usize,
    [fw, fh]: [f64; 2],
) -> (String, bool, Vector3<f64>, Rotation3<f64>) {
    match p.preset {
        Preset::Paper => {
            let c = preset_robot()
                .inverse()
                .apply(&Vector3::from(PAPER_POSITIONS[index]));
            (format!("L{:02}", index + 1), true, c, Rotation3::identity())
        }
        Preset::Random => {
            let present = rng.uniform() >= p.absent_fraction;
            let (c, axes) = random_pose(p, rig, rng, fw, fh);
            (format!("S{:04}", index + 1), present, c, axes)
        }
        Preset::Sequence => {
            let path = sequence_path(p);
            let (c, axes) = path.pose(index);
            let present =
                !path.out_of_view(index) && face_inside_both(rig, &c, &axes, [fw, fh], 2.0);
            (format!("F{:04}", index + 1), present, c, axes)
        }
    }
}

/// Renders scene `index` of the set. The frames of a sequence share one scene (the same
/// random stream for everything but the sensor noise), with the box where the path puts it,
/// or no box when it is out of view.
pub fn render_scene(p: &SynthParams, face: &Texture, index: usize) -> RenderedScene {
    let sequence = p.preset == Preset::Sequence;
    let mut rng = scene_rng(p, if sequence { 0 } else { index });
    let rig = set_rig(p);
    let robot = preset_robot();
    let (fw, fh) = (
        p.face_width_m,
        p.face_width_m * face.height as f64 / face.width as f64,
    );
    let mut world = empty_world(p, face, &mut rng);
    let (name, present, centre, axes) = scene_pose(p, &rig, &mut rng, index, [fw, fh]);
    let (gain, light) = lighting(p, &mut rng);
    let size = [fw, fh, p.box_depth_m];
    // A sequence's table and wall stay where the path's centre puts them.
    let (anchor, table) = if sequence {
        let path = sequence_path(p);
        (path.centre(), Some(path.table_height(size)))
    } else {
        (centre, None)
    };
    add_box_and_table(
        &mut world,
        (&centre, &axes, size),
        present,
        (gain, &light),
        table,
    );
    if sequence && !present {
        world.target = None;
    }
    add_wall_and_clutter(&mut world, &anchor, gain, &mut rng);
    let mut occlusion = 0.0;
    let random = p.preset == Preset::Random;
    // The centre band draws from the stream only when asked for, so that sets without it
    // stay what they were.
    if random && p.occluder_centre_fraction > 0.0 && rng.uniform() < p.occluder_centre_fraction {
        let want = rng.range(0.3, 0.5);
        occlusion = add_centre_band(&mut world, (&centre, &axes, [fw, fh]), want, &mut rng, gain);
    } else if random && p.max_occlusion > 0.0 && rng.uniform() < 0.5 {
        let want = rng.range(0.02, p.max_occlusion);
        occlusion = add_occluder(&mut world, &centre, &axes, [fw, fh], want, &mut rng, gain);
    }
    let centre_hidden = present && world.occluded_from_left(&centre);
    let (mut left, mut right) = render_stereo(&world, &rig, p.supersample);
    let (rg, ro) = match p.preset {
        Preset::Paper => (0.97, 2.0),
        Preset::Random | Preset::Sequence => (rng.range(0.88, 1.12), rng.range(-8.0, 8.0)),
    };
    let w = rig.left.width;
    let mut noise = if sequence {
        scene_rng(p, index + 1)
    } else {
        rng
    };
    sensor(&mut left, w, p.blur, p.noise, 1.0, 0.0, &mut noise);
    sensor(&mut right, w, p.blur, p.noise, rg, ro, &mut noise);
    let (tilt, spin) = face_angles(&centre, &axes);
    RenderedScene {
        truth: SceneTruth {
            name,
            present,
            camera_xyz: present.then_some(centre),
            robot_xyz: present.then(|| robot.apply(&centre)),
            camera_rotation: present.then_some(axes),
            distance_m: present.then(|| centre.norm()),
            tilt_deg: present.then_some(tilt),
            spin_deg: present.then_some(spin),
            occlusion: if present { occlusion } else { 0.0 },
            centre_hidden,
            objects: Vec::new(),
        },
        left: to_u8(left),
        right: to_u8(right),
    }
}

/// The scene's lighting: its gain and the direction towards the light (camera frame: up is
/// -y, towards the camera -z). The paper's lab is evenly lit; random scenes vary in gain and
/// direction.
pub(crate) fn lighting(p: &SynthParams, rng: &mut Rng) -> (f64, Vector3<f64>) {
    match p.preset {
        Preset::Paper => (1.0, Vector3::new(0.3, -0.8, -0.5).normalize()),
        Preset::Random | Preset::Sequence => (
            rng.range(0.6, 1.25),
            Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, -0.2),
                rng.range(-1.0, -0.2),
            )
            .normalize(),
        ),
    }
}

/// The box (the target face on its front when `present`, a decoy otherwise) at `centre`
/// with `axes` and `size`, shaded for `(gain, light)`, and the table under it.
fn add_box_and_table(
    world: &mut World,
    (centre, axes, size): (&Vector3<f64>, &Rotation3<f64>, [f64; 3]),
    present: bool,
    (gain, light): (f64, &Vector3<f64>),
    table: Option<f64>,
) {
    // Shade of a surface with outward normal n: ambient plus Lambert.
    let shade = |n: Vector3<f64>| (gain * (0.55 + 0.45 * n.dot(light).max(0.0))) as f32;
    let col = |k: usize| axes.matrix().column(k).into_owned();
    // Outward normals in the order of BoxObject::shade: front (-z), back, -x, +x, -y, +y.
    let shades = [-col(2), col(2), -col(0), col(0), -col(1), col(1)].map(shade);
    world.target = Some(BoxObject {
        centre: *centre,
        axes: *axes,
        size,
        front: if present { 0 } else { 5 },
        sides: 1,
        side_px_per_m: 1500.0,
        shade: shades,
    });
    // The table under the box (camera y is down), and the wall behind everything. The table
    // top stays below the cameras (y > 0.04 m) so that they never look at its underside: the
    // paper's L08-L09 lift the box 6-8 cm above the table level of L01.
    let low = table.unwrap_or_else(|| box_lowest_y(centre, axes, size).max(0.04));
    world
        .surfaces
        .push(table_at(low, centre.z, shade(-Vector3::y())));
}

/// The table: a horizontal plane half a millimetre below `low` (camera y, down), its texture
/// (3) centred at depth `z`, with brightness `shade`.
pub(crate) fn table_at(low: f64, z: f64, shade: f32) -> Surface {
    Surface {
        centre: Vector3::new(0.0, low + 0.0005, z),
        ax: Vector3::x(),
        ay: Vector3::z(),
        half_size: None,
        texture: 3,
        px_per_m: 700.0,
        shade,
    }
}

/// The wall behind everything, at a random distance behind the box at `centre`, and a few
/// textured panels on the wall side of the box (clutter).
pub(crate) fn add_wall_and_clutter(
    world: &mut World,
    centre: &Vector3<f64>,
    gain: f64,
    rng: &mut Rng,
) {
    let wall_z = centre.z + 0.35 + rng.range(0.0, 0.5);
    world.surfaces.push(Surface {
        centre: Vector3::new(0.0, 0.0, wall_z),
        ax: Vector3::x(),
        ay: Vector3::y(),
        half_size: None,
        texture: 2,
        px_per_m: 512.0 / (wall_z * 0.8),
        shade: (gain * 0.9) as f32,
    });
    // Clutter on the wall side of the box: a few textured panels beside it.
    for _ in 0..3 {
        let z = rng.range(centre.z + 0.1, wall_z - 0.01);
        let side = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
        world.surfaces.push(Surface {
            centre: Vector3::new(
                side * rng.range(0.08, 0.3) * z,
                rng.range(-0.15, 0.1) * z,
                z,
            ),
            ax: Vector3::x(),
            ay: Vector3::y(),
            half_size: Some([rng.range(0.03, 0.08), rng.range(0.03, 0.08)]),
            texture: 4,
            px_per_m: 1500.0,
            shade: (gain * rng.range(0.7, 1.1)) as f32,
        });
    }
}

/// The face's tilt (its normal against the line of sight) and spin (its x axis against the
/// camera's, seen along the line of sight), degrees.
pub(crate) fn face_angles(centre: &Vector3<f64>, axes: &Rotation3<f64>) -> (f64, f64) {
    let line_of_sight = centre.normalize();
    let normal_in = axes.matrix().column(2).into_owned();
    let tilt = normal_in
        .dot(&line_of_sight)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    // Spin: the face's x axis against the camera's, seen along the line of sight.
    let base = facing(centre);
    let ex = axes.matrix().column(0).into_owned();
    let bx = base.matrix().column(0).into_owned();
    let by = base.matrix().column(1).into_owned();
    let spin = ex
        .dot(&by)
        .atan2(ex.dot(&bx))
        .to_degrees()
        .rem_euclid(360.0);
    (tilt, spin)
}

/// A random face pose whose front corners lie inside both images (6 px margin).
pub(crate) fn random_pose(
    p: &SynthParams,
    rig: &StereoRig,
    rng: &mut Rng,
    fw: f64,
    fh: f64,
) -> (Vector3<f64>, Rotation3<f64>) {
    let mut last = None;
    for _ in 0..200 {
        let d = rng.range(p.distance_m[0], p.distance_m[1]);
        let (u, v) = (rng.range(110.0, 530.0), rng.range(90.0, 390.0));
        let ray = rig.left.ray([u, v]).unwrap_or(Vector3::z());
        let c = ray.normalize() * d;
        let spin = rng.range(0.0, std::f64::consts::TAU);
        let tilt = rng.range(0.0, p.max_tilt_deg).to_radians();
        let az = rng.range(0.0, std::f64::consts::TAU);
        let r = tilted_facing(&c, tilt, az, spin);
        let inside = face_inside_both(rig, &c, &r, [fw, fh], 6.0);
        last = Some((c, r));
        if inside {
            return (c, r);
        }
    }
    last.expect("at least one draw")
}

/// Share of the face hidden from the left camera, from a 24 x 24 grid of face points.
fn occluded_share(world: &World, c: &Vector3<f64>, axes: &Rotation3<f64>, [w, h]: [f64; 2]) -> f64 {
    let n = 24;
    let mut hidden = 0;
    for j in 0..n {
        for i in 0..n {
            let q = c + axes
                * Vector3::new(
                    ((i as f64 + 0.5) / n as f64 - 0.5) * w,
                    ((j as f64 + 0.5) / n as f64 - 0.5) * h,
                    0.0,
                );
            if world.occluded_from_left(&q) {
                hidden += 1;
            }
        }
    }
    hidden as f64 / (n * n) as f64
}

/// Adds a clutter panel between the camera and the face, slid in from a random side until it
/// hides about `want` of the face (bisection on its offset); returns the share hidden.
fn add_occluder(
    world: &mut World,
    c: &Vector3<f64>,
    axes: &Rotation3<f64>,
    size: [f64; 2],
    want: f64,
    rng: &mut Rng,
    gain: f64,
) -> f64 {
    let depth = rng.range(0.55, 0.8);
    let pc = c * depth;
    let ang = rng.range(0.0, std::f64::consts::TAU);
    let dir = Vector3::new(ang.cos(), ang.sin(), 0.0);
    let half = 0.5 * depth * size[0].max(size[1]);
    // The panel's centre sits at offset s along dir from the line of sight; at s = 2 half it
    // clears the face, at s = half it covers half of it (about).
    let panel = |s: f64| {
        occluder(
            pc + dir * s,
            (Vector3::x(), Vector3::y()),
            [half, half],
            gain,
        )
    };
    // Farther off the line of sight, less hidden.
    bisect_occluder(
        world,
        (c, axes, size),
        want,
        panel,
        (0.0, 2.5 * half),
        false,
    )
}

/// Adds a long textured band `depth` 5-15 cm in front of the face (centre `c`, axes, size),
/// across the line of sight through the face's centre at a random angle, as wide as hides
/// about `want` of the face (bisection on its width); returns the share hidden.
fn add_centre_band(
    world: &mut World,
    (c, axes, size): (&Vector3<f64>, &Rotation3<f64>, [f64; 2]),
    want: f64,
    rng: &mut Rng,
    gain: f64,
) -> f64 {
    let gap = rng.range(0.05, 0.15);
    let pc = c * ((c.norm() - gap) / c.norm());
    let ang = rng.range(0.0, std::f64::consts::PI);
    let (ax, ay) = (
        Vector3::new(ang.cos(), ang.sin(), 0.0),
        Vector3::new(-ang.sin(), ang.cos(), 0.0),
    );
    let long = 2.0 * size[0].hypot(size[1]);
    let band = |half_width: f64| occluder(pc, (ax, ay), [long, half_width], gain);
    // Wider, more hidden.
    bisect_occluder(
        world,
        (c, axes, size),
        want,
        band,
        (0.0, size[0].max(size[1])),
        true,
    )
}

/// An occluding rectangle at `centre` with in-plane axes `(ax, ay)` and half-sizes `half`,
/// in the clutter's texture, a little darker than the scene's lighting `gain`.
fn occluder(
    centre: Vector3<f64>,
    (ax, ay): (Vector3<f64>, Vector3<f64>),
    half: [f64; 2],
    gain: f64,
) -> Surface {
    Surface {
        centre,
        ax,
        ay,
        half_size: Some(half),
        texture: 4,
        px_per_m: 2500.0,
        shade: (gain * 0.85) as f32,
    }
}

/// Adds the occluder `make(x)` with `x` bisected over `range` (14 halvings) so that it hides
/// about `want` of the face; `hides_more_as_x_grows` says which way the share goes. Ends at
/// the `hi` side of the last bracket; returns the share hidden.
fn bisect_occluder(
    world: &mut World,
    (c, axes, size): (&Vector3<f64>, &Rotation3<f64>, [f64; 2]),
    want: f64,
    make: impl Fn(f64) -> Surface,
    range: (f64, f64),
    hides_more_as_x_grows: bool,
) -> f64 {
    let (mut lo, mut hi) = range;
    let base = world.surfaces.len();
    world.surfaces.push(make(hi));
    for _ in 0..14 {
        let mid = 0.5 * (lo + hi);
        world.surfaces[base] = make(mid);
        let too_much = occluded_share(world, c, axes, size) > want;
        if too_much == hides_more_as_x_grows {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    world.surfaces[base] = make(hi);
    occluded_share(world, c, axes, size)
}

/// The sensor: Gaussian blur, gain and offset, Gaussian noise (Box-Muller on the scene's
/// stream).
pub(crate) fn sensor(
    img: &mut [f32],
    w: usize,
    blur: f64,
    noise: f64,
    gain: f64,
    offset: f64,
    rng: &mut Rng,
) {
    let h = img.len() / w;
    if blur > 0.0 {
        let buf = image::ImageBuffer::<image::Luma<f32>, Vec<f32>>::from_raw(
            w as u32,
            h as u32,
            img.to_vec(),
        )
        .expect("sized buffer");
        let out = imageproc::filter::gaussian_blur_f32(&buf, blur as f32);
        img.copy_from_slice(out.as_raw());
    }
    for v in img.iter_mut() {
        let n = if noise > 0.0 {
            let (u1, u2) = (rng.uniform().max(1e-300), rng.uniform());
            noise * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        } else {
            0.0
        };
        *v = (*v as f64 * gain + offset + n) as f32;
    }
}
