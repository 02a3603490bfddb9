//! Chessboard views of a synthetic set's rig, for `calibrate stereo`, with the board's true
//! pose: a printed 9x6-corner board (10x7 squares of 2 cm in a one-square white margin) held
//! at random distances (0.3-1.1 m), tilts (up to 40 degrees) and spins (up to 30 degrees),
//! spread over the whole image, in front of a cluttered wall, whole in both images, rendered
//! like the scenes (ray cast through the distorted cameras, supersampled, then the sensor
//! model).

use nalgebra::{Rotation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::placement::{face_inside_both, tilted_facing};
use super::render::{render_stereo, BoxObject, Surface, Texture, World};
use super::workspace::{clutter, sensor, set_rig, to_u8, SynthParams};
use surfgrasp::calibration::chessboard::BoardSize;
use surfgrasp::stereo::rig::StereoRig;
use surfgrasp::util::Rng;

/// Inner corners of the rendered board.
pub const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };
/// Side of one square, metres.
pub const SQUARE_M: f64 = 0.02;
/// Texture pixels per square (edges are texel boundaries, so they are exact).
const PX_PER_SQUARE: usize = 48;

/// The calibration views' entry in the manifest; paths relative to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSet {
    /// Inner corners `[cols, rows]` (the `--board` of `calibrate stereo`).
    pub board: [usize; 2],
    pub square_m: f64,
    pub left: Vec<String>,
    pub right: Vec<String>,
}

/// One rendered pair and the board's pose: `X_left = rotation X_board + translation`, board
/// corner `(c, r)` at `(c, r, 0) * SQUARE_M` in the board frame.
pub struct BoardView {
    pub width: usize,
    pub height: usize,
    pub left: Vec<u8>,
    pub right: Vec<u8>,
    pub rotation: Rotation3<f64>,
    pub translation: Vector3<f64>,
}

/// Squares across the printed sheet (board plus a one-square margin on each side).
fn sheet_squares() -> (usize, usize) {
    (BOARD.cols + 3, BOARD.rows + 3)
}

/// The sheet's texture: white margin, square `(i, j)` of the board dark when `i + j` is even
/// (so the square diagonally outside the first inner corner is dark).
pub fn board_texture() -> Texture {
    let (sx, sy) = sheet_squares();
    let (w, h) = (sx * PX_PER_SQUARE, sy * PX_PER_SQUARE);
    let mut pixels = vec![235.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (i, j) = (x / PX_PER_SQUARE, y / PX_PER_SQUARE);
            let inside = i >= 1 && j >= 1 && i <= BOARD.cols + 1 && j <= BOARD.rows + 1;
            if inside && (i - 1 + j - 1) % 2 == 0 {
                pixels[y * w + x] = 25.0;
            }
        }
    }
    Texture {
        width: w,
        height: h,
        pixels,
    }
}

/// The board frame's origin (first inner corner) in the sheet's face frame (centred).
fn corner_offset() -> Vector3<f64> {
    let (sx, sy) = sheet_squares();
    Vector3::new(
        (2.0 - sx as f64 / 2.0) * SQUARE_M,
        (2.0 - sy as f64 / 2.0) * SQUARE_M,
        0.0,
    )
}

/// A random sheet pose (face centre, face axes) whose corners lie 8 px inside both images.
/// Every third view is a near board in the middle of the image; the others are farther
/// boards pushed as close as they fit to one of eight anchors on the image border (corners
/// and edge middles, in turn), so that the corners cover the whole image, where distortion is
/// strongest and must be measured, as a careful person holding a board would.
fn random_sheet_pose(
    rig: &StereoRig,
    rng: &mut Rng,
    index: usize,
) -> (Vector3<f64>, Rotation3<f64>) {
    let (sx, sy) = sheet_squares();
    let (fw, fh) = (sx as f64 * SQUARE_M, sy as f64 * SQUARE_M);
    let (w, h) = (rig.left.width as f64, rig.left.height as f64);
    const ANCHORS: [[f64; 2]; 8] = [
        [0.0, 0.0],
        [1.0, 1.0],
        [1.0, 0.0],
        [0.0, 1.0],
        [0.5, 0.0],
        [0.0, 0.5],
        [1.0, 0.5],
        [0.5, 1.0],
    ];
    let central = index.is_multiple_of(3);
    // The border views in turn (views 1, 2, 4, 5, 7, ... are border views 0, 1, 2, 3, ...).
    let anchor = ANCHORS[(index - index / 3).saturating_sub(1) % 8];
    let anchor_px = [anchor[0] * w, anchor[1] * h];
    let mut best: Option<(f64, Vector3<f64>, Rotation3<f64>)> = None;
    let mut last = None;
    for _ in 0..400 {
        let (d, u, v) = if central {
            (
                rng.range(0.3, 0.55),
                rng.range(0.3 * w, 0.7 * w),
                rng.range(0.3 * h, 0.7 * h),
            )
        } else {
            (
                rng.range(0.55, 1.1),
                rng.range(0.1 * w, 0.9 * w),
                rng.range(0.1 * h, 0.9 * h),
            )
        };
        let ray = rig.left.ray([u, v]).unwrap_or(Vector3::z());
        let c = ray.normalize() * d;
        let tilt = rng.range(5.0, 40.0).to_radians();
        let az = rng.range(0.0, std::f64::consts::TAU);
        let spin = rng.range(-30.0, 30.0).to_radians();
        let r = tilted_facing(&c, tilt, az, spin);
        let inside = face_inside_both(rig, &c, &r, [fw, fh], 8.0);
        last = Some((c, r));
        if !inside {
            continue;
        }
        if central {
            return (c, r);
        }
        let score = (u - anchor_px[0]).hypot(v - anchor_px[1]);
        if best.as_ref().is_none_or(|b| score < b.0) {
            best = Some((score, c, r));
        }
    }
    best.map(|(_, c, r)| (c, r))
        .or(last)
        .expect("at least one draw")
}

/// Renders calibration view `index` of the set (deterministic per index).
pub fn render_board_view(p: &SynthParams, sheet: &Texture, index: usize) -> BoardView {
    let mut rng = Rng::new(
        p.seed
            .wrapping_mul(0x2545_F491)
            .wrapping_add(index as u64 * 104_729 + 17),
    );
    let rig = set_rig(p);
    let (c, axes) = random_sheet_pose(&rig, &mut rng, index);
    let (sx, sy) = sheet_squares();
    let wall_z = c.z + rng.range(0.4, 1.0);
    let world = World {
        textures: vec![
            sheet.clone(),
            Texture {
                width: 2,
                height: 2,
                pixels: vec![150.0; 4],
            },
            clutter(p.seed.wrapping_add(9000 + index as u64), 512, 512),
        ],
        target: Some(BoxObject {
            centre: c,
            axes,
            size: [sx as f64 * SQUARE_M, sy as f64 * SQUARE_M, 0.004],
            front: 0,
            sides: 1,
            side_px_per_m: 100.0,
            shade: [1.0; 6],
        }),
        boxes: Vec::new(),
        surfaces: vec![Surface {
            centre: Vector3::new(0.0, 0.0, wall_z),
            ax: Vector3::x(),
            ay: Vector3::y(),
            half_size: None,
            texture: 2,
            px_per_m: 512.0 / (wall_z * 0.8),
            shade: 0.8,
        }],
        background: 100.0,
    };
    let ss = p.supersample;
    let (mut left, mut right) = render_stereo(&world, &rig, ss);
    let w = rig.left.width;
    sensor(&mut left, w, p.blur, p.noise, 1.0, 0.0, &mut rng);
    sensor(&mut right, w, p.blur, p.noise, 0.96, 4.0, &mut rng);
    BoardView {
        width: w,
        height: rig.left.height,
        left: to_u8(left),
        right: to_u8(right),
        rotation: axes,
        translation: c + axes * corner_offset(),
    }
}

/// Every calibration view of the set, in parallel (each deterministic alone).
pub fn render_board_views(p: &SynthParams, progress: &(dyn Fn() + Sync)) -> Vec<BoardView> {
    let sheet = board_texture();
    (0..p.calibration_views)
        .into_par_iter()
        .map(|i| {
            let v = render_board_view(p, &sheet, i);
            progress();
            v
        })
        .collect()
}
