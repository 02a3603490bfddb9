//! Stereo rectification as OpenCV's `stereoRectify` gives it (Bouguet's method, as in his
//! Camera Calibration Toolbox `rectify_stereo_pair.m`), with `CALIB_ZERO_DISPARITY`:
//!
//! 1. Each camera turns by half of `R`, in opposite senses (`r_r = rodrigues(-om / 2)` with
//!    `om = rodrigues(R)`), so that their axes are parallel with the least total rotation;
//! 2. then both turn by `wR`, the rotation taking the baseline `t = r_r T` onto the x axis;
//!    so `R1 = wR r_r^T`, `R2 = wR r_r` and the rectified right camera sits at
//!    `t' = R2 T = (t'_x, 0, 0)`;
//! 3. the common focal length is the mean of the two `fy` (the axis across the baseline);
//!    the principal point puts the undistorted, rotated image corners' centroid at the image
//!    centre, averaged over the two cameras (zero disparity at infinity);
//! 4. `alpha` in `[0, 1]` rescales between "only valid pixels" (0) and "every source pixel
//!    kept" (1), from the inner and outer rectangles of the rectified image borders; `None`
//!    is OpenCV's default `alpha = -1` (no rescaling).
//!
//! `P1 = [f 0 cx 0; 0 f cy 0; 0 0 1 0]`, `P2` the same with `P2[0][3] = t'_x f`, and
//! `Q = [1 0 0 -cx; 0 1 0 -cy; 0 0 0 f; 0 0 -1/t'_x 0]` maps `(u, v, disparity, 1)` to
//! homogeneous 3D points in the rectified left frame.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Rotation3, Vector3};

use crate::geometry::camera::Camera;
use crate::stereo::rig::StereoRig;

/// OpenCV's `stereoRectify` outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Rectification {
    /// Rotations from each camera's frame to its rectified frame.
    pub r1: Matrix3<f64>,
    pub r2: Matrix3<f64>,
    /// Projections of rectified-left-frame points into each rectified image.
    pub p1: Matrix3x4<f64>,
    pub p2: Matrix3x4<f64>,
    /// Disparity-to-depth matrix.
    pub q: Matrix4<f64>,
}

impl Rectification {
    /// The five matrices as OpenCV's `stereoRectify` names them, each `(name, rows, cols,
    /// row-major values)`.
    pub fn matrices(&self) -> [(&'static str, usize, usize, Vec<f64>); 5] {
        // nalgebra stores column-major; FileStorage rows are row-major.
        fn rows<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
            m: &nalgebra::Matrix<f64, R, C, S>,
        ) -> Vec<f64> {
            (0..m.nrows())
                .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
                .collect()
        }
        [
            ("R1", 3, 3, rows(&self.r1)),
            ("R2", 3, 3, rows(&self.r2)),
            ("P1", 3, 4, rows(&self.p1)),
            ("P2", 3, 4, rows(&self.p2)),
            ("Q", 4, 4, rows(&self.q)),
        ]
    }
}

/// Pixel in the rectified image (new camera `f, c`) of a pixel of camera `cam`, rotated by
/// `r`; `None` where the distortion model does not invert.
fn rectified_pixel(
    cam: &Camera,
    r: &Matrix3<f64>,
    f: f64,
    c: [f64; 2],
    px: [f64; 2],
) -> Option<[f64; 2]> {
    let n = cam.undistort(px)?;
    let p = r * Vector3::new(n[0], n[1], 1.0);
    (p.z > 0.0).then(|| [f * p.x / p.z + c[0], f * p.y / p.z + c[1]])
}

/// Inner (valid-pixels-only) and outer (all pixels) rectangles `[x0, y0, x1, y1]` of the
/// rectified image, from a 9x9 grid of source pixels over the image.
fn rectangles(
    cam: &Camera,
    r: &Matrix3<f64>,
    f: f64,
    c: [f64; 2],
    w: f64,
    h: f64,
) -> Option<([f64; 4], [f64; 4])> {
    const N: usize = 9;
    let mut inner = [f64::MIN, f64::MIN, f64::MAX, f64::MAX];
    let mut outer = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for y in 0..N {
        for x in 0..N {
            let src = [
                x as f64 * (w - 1.0) / (N - 1) as f64,
                y as f64 * (h - 1.0) / (N - 1) as f64,
            ];
            let p = rectified_pixel(cam, r, f, c, src)?;
            outer = [
                outer[0].min(p[0]),
                outer[1].min(p[1]),
                outer[2].max(p[0]),
                outer[3].max(p[1]),
            ];
            if x == 0 {
                inner[0] = inner[0].max(p[0]);
            }
            if x == N - 1 {
                inner[2] = inner[2].min(p[0]);
            }
            if y == 0 {
                inner[1] = inner[1].max(p[1]);
            }
            if y == N - 1 {
                inner[3] = inner[3].min(p[1]);
            }
        }
    }
    Some((inner, outer))
}

/// Why a rig cannot be rectified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RectifyError {
    NoImageSize,
    /// The baseline runs mostly along y (`T`).
    Vertical {
        t: [f64; 3],
    },
    /// An image corner lies where the distortion does not invert.
    CornerDoesNotUndistort,
    /// A point of the image border lies where the distortion does not invert.
    BorderDoesNotUndistort,
    Alpha {
        alpha: f64,
    },
    NotFinite,
}

impl std::fmt::Display for RectifyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RectifyError::NoImageSize => write!(f, "rectification needs the image size"),
            RectifyError::Vertical { t } => write!(
                f,
                "the baseline runs mostly along y (T = {:?}): rectification of vertical rigs is not supported",
                t.as_slice()
            ),
            RectifyError::CornerDoesNotUndistort => write!(
                f,
                "an image corner does not undistort: check the distortion coefficients"
            ),
            RectifyError::BorderDoesNotUndistort => write!(
                f,
                "the image border does not undistort: check the distortion coefficients"
            ),
            RectifyError::Alpha { alpha } => write!(f, "alpha must be in [0, 1], got {alpha}"),
            RectifyError::NotFinite => write!(f, "rectification is not finite for this rig"),
        }
    }
}

/// Rectification of a horizontal rig (the baseline mostly along x); `alpha` as the module
/// documentation says. Errors for a rig whose image corners do not undistort.
pub fn stereo_rectify(rig: &StereoRig, alpha: Option<f64>) -> Result<Rectification, RectifyError> {
    let (w, h) = (rig.left.width as f64, rig.left.height as f64);
    if w <= 0.0 || h <= 0.0 {
        return Err(RectifyError::NoImageSize);
    }
    let half = Rotation3::new(-0.5 * rig.extrinsics.rotation.scaled_axis());
    let t = half * rig.extrinsics.translation.vector;
    // Only horizontal rigs are supported (OpenCV also handles vertical ones).
    if t.y.abs() > t.x.abs() {
        let v = rig.extrinsics.translation.vector;
        return Err(RectifyError::Vertical { t: [v.x, v.y, v.z] });
    }
    let c = t.x;
    let uu = Vector3::new(c.signum(), 0.0, 0.0);
    let ww = t.cross(&uu);
    let nw = ww.norm();
    let wr = if nw > 0.0 {
        Rotation3::new(ww * ((c.abs() / t.norm()).clamp(-1.0, 1.0).acos() / nw))
    } else {
        Rotation3::identity()
    };
    let r1 = (wr * half.inverse()).into_inner();
    let r2 = (wr * half).into_inner();
    let tn = r2 * rig.extrinsics.translation.vector;
    let mut f = 0.5 * (rig.left.fy + rig.right.fy);
    let cams = [(&rig.left, &r1), (&rig.right, &r2)];
    let mut cc = [[0.0; 2]; 2];
    for (k, (cam, r)) in cams.iter().enumerate() {
        let corners = [
            [0.0, 0.0],
            [w - 1.0, 0.0],
            [0.0, h - 1.0],
            [w - 1.0, h - 1.0],
        ];
        let mut avg = [0.0; 2];
        for px in corners {
            let p = rectified_pixel(cam, r, f, [0.0, 0.0], px)
                .ok_or(RectifyError::CornerDoesNotUndistort)?;
            avg[0] += p[0] / 4.0;
            avg[1] += p[1] / 4.0;
        }
        cc[k] = [(w - 1.0) / 2.0 - avg[0], (h - 1.0) / 2.0 - avg[1]];
    }
    let mid = [0.5 * (cc[0][0] + cc[1][0]), 0.5 * (cc[0][1] + cc[1][1])];
    cc = [mid, mid];
    if let Some(alpha) = alpha {
        if !(0.0..=1.0).contains(&alpha) {
            return Err(RectifyError::Alpha { alpha });
        }
        let mut s0 = f64::MIN;
        let mut s1 = f64::MAX;
        for (k, (cam, r)) in cams.iter().enumerate() {
            let (i, o) =
                rectangles(cam, r, f, cc[k], w, h).ok_or(RectifyError::BorderDoesNotUndistort)?;
            let (cx, cy) = (cc[k][0], cc[k][1]);
            s0 = s0
                .max(cx / (cx - i[0]))
                .max(cy / (cy - i[1]))
                .max((w - 1.0 - cx) / (i[2] - cx))
                .max((h - 1.0 - cy) / (i[3] - cy));
            s1 = s1
                .min(cx / (cx - o[0]))
                .min(cy / (cy - o[1]))
                .min((w - 1.0 - cx) / (o[2] - cx))
                .min((h - 1.0 - cy) / (o[3] - cy));
        }
        f *= s0 * (1.0 - alpha) + s1 * alpha;
    }
    let [cx, cy] = cc[0];
    let p1 = Matrix3x4::new(f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0);
    let mut p2 = p1;
    p2[(0, 3)] = tn.x * f;
    let q = Matrix4::new(
        1.0,
        0.0,
        0.0,
        -cx,
        0.0,
        1.0,
        0.0,
        -cy,
        0.0,
        0.0,
        0.0,
        f,
        0.0,
        0.0,
        -1.0 / tn.x,
        0.0,
    );
    let all = r1
        .iter()
        .chain(r2.iter())
        .chain(p2.iter())
        .all(|v| v.is_finite());
    if !all {
        return Err(RectifyError::NotFinite);
    }
    Ok(Rectification { r1, r2, p1, p2, q })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rigid;
    use nalgebra::{Unit, Vector4};

    /// Through the rectification, a point's two pixels lie on one row, and `Q` maps the
    /// left pixel and the disparity back to the point (in the rectified left frame).
    #[test]
    fn rectified_rows_align_and_q_reprojects_the_point() {
        let cam = |fx: f64, cx: f64| Camera {
            distortion: [-0.2, 0.05, 0.001, -0.0005, 0.0],
            ..Camera::pinhole(fx, fx * 1.002, cx, 241.0, 640, 480)
        };
        let r = Rotation3::from_axis_angle(
            &Unit::new_normalize(Vector3::new(0.3, 1.0, 0.2)),
            2f64.to_radians(),
        );
        let t = -(r * Vector3::new(0.08, 0.002, -0.001));
        let rig =
            StereoRig::new(cam(700.0, 318.0), cam(710.0, 325.0), rigid(r, t), "test").unwrap();
        for alpha in [None, Some(0.0), Some(1.0)] {
            let rect = stereo_rectify(&rig, alpha).unwrap();
            let (f, cx, cy) = (rect.p1[(0, 0)], rect.p1[(0, 2)], rect.p1[(1, 2)]);
            for x in [
                Vector3::new(0.05, -0.03, 0.6),
                Vector3::new(-0.12, 0.08, 1.1),
                Vector3::new(0.2, 0.1, 0.9),
            ] {
                let pl = rig.left.project(&x).unwrap();
                let pr = rig.right.project(&rig.to_right(&x)).unwrap();
                let l = rectified_pixel(&rig.left, &rect.r1, f, [cx, cy], pl).unwrap();
                let rr = rectified_pixel(&rig.right, &rect.r2, f, [cx, cy], pr).unwrap();
                assert!((l[1] - rr[1]).abs() < 1e-6, "rows {} vs {}", l[1], rr[1]);
                let h = rect.q * Vector4::new(l[0], l[1], l[0] - rr[0], 1.0);
                let back = rect.r1.transpose() * Vector3::new(h.x / h.w, h.y / h.w, h.z / h.w);
                assert!((back - x).norm() < 1e-6, "{back} vs {x}");
            }
        }
    }
}
