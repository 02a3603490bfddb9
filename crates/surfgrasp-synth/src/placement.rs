//! Where the synthetic scenes put things: a face turned towards the camera, tilted and spun;
//! whether it lies inside both views; a box's lowest point.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use surfgrasp::stereo::rig::StereoRig;

/// A rotation taking the camera's z axis onto `dir` with the least turn, keeping x roughly
/// along the camera's x.
pub fn facing(dir: &Vector3<f64>) -> Rotation3<f64> {
    let ez = dir.normalize();
    let ex = (Vector3::y().cross(&ez)).normalize();
    let ey = ez.cross(&ex);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[ex, ey, ez]))
}

/// A face frame at `c` turned to face the camera ([`facing`]), spun by `spin` about its
/// normal, then tilted by `tilt` about the in-face axis at angle `az` (radians).
pub fn tilted_facing(c: &Vector3<f64>, tilt: f64, az: f64, spin: f64) -> Rotation3<f64> {
    let base = facing(c);
    let axis_in_face = base * Vector3::new(az.cos(), az.sin(), 0.0);
    Rotation3::from_axis_angle(&Unit::new_normalize(axis_in_face), tilt)
        * base
        * Rotation3::from_axis_angle(&Vector3::z_axis(), spin)
}

/// Whether the four corners of a `w x h` face centred at `c` with axes `r` project at least
/// `margin` px inside both images of the rig.
pub fn face_inside_both(
    rig: &StereoRig,
    c: &Vector3<f64>,
    r: &Rotation3<f64>,
    [w, h]: [f64; 2],
    margin: f64,
) -> bool {
    let (iw, ih) = (rig.left.width as f64, rig.left.height as f64);
    let ok = |px: Option<[f64; 2]>| {
        px.is_some_and(|px| {
            px[0] > margin
                && px[0] < iw - 1.0 - margin
                && px[1] > margin
                && px[1] < ih - 1.0 - margin
        })
    };
    [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
        .iter()
        .all(|&[sx, sy]| {
            let q = c + r * Vector3::new(sx * w, sy * h, 0.0);
            ok(rig.left.project(&q)) && ok(rig.right.project(&rig.to_right(&q)))
        })
}

/// The lowest point (largest camera y) of the box.
pub fn box_lowest_y(c: &Vector3<f64>, axes: &Rotation3<f64>, [w, h, d]: [f64; 3]) -> f64 {
    let mut low = f64::NEG_INFINITY;
    for sx in [-0.5, 0.5] {
        for sy in [-0.5, 0.5] {
            for z in [0.0, d] {
                let p = c + axes * Vector3::new(sx * w, sy * h, z);
                low = low.max(p.y);
            }
        }
    }
    low
}
