//! Stage 3a: one calibrated camera — the pinhole model with OpenCV's Brown–Conrady
//! ("plumb_bob") lens distortion, and its inverse.
//!
//! Conventions (OpenCV's): the optical frame has x right, y down, z forward; the centre of
//! pixel column i, row j is at (i, j). A point `(X, Y, Z)` with `Z > 0` has normalised ideal
//! coordinates `x = X/Z, y = Y/Z`; with `r^2 = x^2 + y^2` the distorted coordinates are
//!
//! ```text
//! radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
//! x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! (k4-k6 are OpenCV's rational model, `CALIB_RATIONAL_MODEL`, which its stereo calibration
//! sample uses; they are zero for the plain 5-coefficient model.)
//!
//! and the pixel is `u = fx x_d + s y_d + cx, v = fy y_d + cy` (s, the skew, is 0 for every
//! modern camera; it is kept because OpenCV's camera matrix has the slot).

use nalgebra::{Matrix3, Vector3};

use crate::geometry::Point;

/// Why a camera's values cannot describe a camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraProblem {
    NotFinite {
        name: &'static str,
        value: f64,
    },
    FocalNotPositive {
        name: &'static str,
        value: f64,
    },
    /// One of width and height is 0 and the other not.
    EmptySize {
        width: usize,
        height: usize,
    },
}

impl std::fmt::Display for CameraProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CameraProblem::NotFinite { name, value } => {
                write!(f, "{name} is not finite ({value})")
            }
            CameraProblem::FocalNotPositive { name, value } => {
                write!(f, "focal length {name} must be positive, got {value}")
            }
            CameraProblem::EmptySize { width, height } => {
                write!(f, "image size {width}x{height} is empty")
            }
        }
    }
}

/// `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`.
pub fn intrinsic_matrix(fx: f64, fy: f64, cx: f64, cy: f64, skew: f64) -> Matrix3<f64> {
    Matrix3::new(fx, skew, cx, 0.0, fy, cy, 0.0, 0.0, 1.0)
}

/// Distortion coefficients in OpenCV's order `(k1, k2, p1, p2, k3)`.
pub type Distortion = [f64; 5];

/// A calibrated camera: intrinsics, distortion and the image size they belong to.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Focal lengths in pixels.
    pub fx: f64,
    pub fy: f64,
    /// Principal point in pixels.
    pub cx: f64,
    pub cy: f64,
    /// Skew (OpenCV's camera matrix entry (0, 1)); normally 0.
    pub skew: f64,
    /// `(k1, k2, p1, p2, k3)`.
    pub distortion: Distortion,
    /// `(k4, k5, k6)` of the rational model; zeros for the 5-coefficient model.
    pub rational: [f64; 3],
    /// Image size in pixels the calibration was made for; `0 x 0` when the file does not
    /// say (OpenCV's stereo sample omits it), in which case the images' size is adopted.
    pub width: usize,
    pub height: usize,
}

impl Camera {
    /// The intrinsic matrix `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]` (distortion
    /// aside: `K` maps normalised, undistorted coordinates to pixels).
    pub fn intrinsic_matrix(&self) -> Matrix3<f64> {
        intrinsic_matrix(self.fx, self.fy, self.cx, self.cy, self.skew)
    }

    /// A distortion-free camera.
    pub fn pinhole(fx: f64, fy: f64, cx: f64, cy: f64, width: usize, height: usize) -> Self {
        Camera {
            fx,
            fy,
            cx,
            cy,
            skew: 0.0,
            distortion: [0.0; 5],
            rational: [0.0; 3],
            width,
            height,
        }
    }

    /// A camera from OpenCV's row-major camera matrix `[fx, s, cx, 0, fy, cy, 0, 0, 1]` and
    /// distortion vector `(k1, k2, p1, p2[, k3[, k4, k5, k6]])` (missing trailing terms are
    /// zero; the caller checks the shapes).
    pub fn from_opencv(k: &[f64], d: &[f64], width: usize, height: usize) -> Self {
        let at = |i: usize| d.get(i).copied().unwrap_or(0.0);
        Camera {
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
            skew: k[1],
            distortion: [at(0), at(1), at(2), at(3), at(4)],
            rational: [at(5), at(6), at(7)],
            width,
            height,
        }
    }

    /// Checks every value: finite, positive focal lengths and image size.
    pub fn validate(&self) -> Result<(), CameraProblem> {
        let named = [
            ("fx", self.fx),
            ("fy", self.fy),
            ("cx", self.cx),
            ("cy", self.cy),
            ("skew", self.skew),
            ("k1", self.distortion[0]),
            ("k2", self.distortion[1]),
            ("p1", self.distortion[2]),
            ("p2", self.distortion[3]),
            ("k3", self.distortion[4]),
            ("k4", self.rational[0]),
            ("k5", self.rational[1]),
            ("k6", self.rational[2]),
        ];
        for (k, v) in named {
            if !v.is_finite() {
                return Err(CameraProblem::NotFinite { name: k, value: v });
            }
        }
        for (k, v) in [("fx", self.fx), ("fy", self.fy)] {
            if v <= 0.0 {
                return Err(CameraProblem::FocalNotPositive { name: k, value: v });
            }
        }
        if (self.width == 0) != (self.height == 0) {
            return Err(CameraProblem::EmptySize {
                width: self.width,
                height: self.height,
            });
        }
        Ok(())
    }

    /// Whether all distortion coefficients are zero.
    pub fn is_distortion_free(&self) -> bool {
        self.distortion
            .iter()
            .chain(&self.rational)
            .all(|&k| k == 0.0)
    }

    /// The radial factor at `r2 = r^2` and its derivative with respect to `r2`.
    #[inline]
    fn radial(&self, r2: f64) -> (f64, f64) {
        let [k1, k2, _, _, k3] = self.distortion;
        let [k4, k5, k6] = self.rational;
        let num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        let dnum = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let dden = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2);
        (num / den, (dnum * den - num * dden) / (den * den))
    }

    /// Applies the lens distortion to normalised ideal coordinates.
    #[inline]
    pub fn distort(&self, p: [f64; 2]) -> [f64; 2] {
        let [_, _, p1, p2, _] = self.distortion;
        let (x, y) = (p[0], p[1]);
        let r2 = x * x + y * y;
        let (radial, _) = self.radial(r2);
        [
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        ]
    }

    /// Jacobian of [`Camera::distort`] at `p`, row-major.
    #[inline]
    fn distort_jacobian(&self, p: [f64; 2]) -> [[f64; 2]; 2] {
        let [_, _, p1, p2, _] = self.distortion;
        let (x, y) = (p[0], p[1]);
        let r2 = x * x + y * y;
        // radial and d(radial)/d(r^2); d(r^2)/dx = 2x.
        let (radial, dr) = self.radial(r2);
        let (drx, dry) = (2.0 * x * dr, 2.0 * y * dr);
        [
            [
                radial + x * drx + 2.0 * p1 * y + 6.0 * p2 * x,
                x * dry + 2.0 * p1 * x + 2.0 * p2 * y,
            ],
            [
                y * drx + 2.0 * p1 * x + 2.0 * p2 * y,
                radial + y * dry + 6.0 * p1 * y + 2.0 * p2 * x,
            ],
        ]
    }

    /// Pixel of normalised ideal coordinates (distortion applied).
    #[inline]
    pub fn pixel_of_normalised(&self, p: [f64; 2]) -> Point {
        let d = self.distort(p);
        [
            self.fx * d[0] + self.skew * d[1] + self.cx,
            self.fy * d[1] + self.cy,
        ]
    }

    /// Projects a point in this camera's frame (metres) to a pixel; `None` when it is not in
    /// front of the camera.
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point> {
        (p.z > 0.0).then(|| self.pixel_of_normalised([p.x / p.z, p.y / p.z]))
    }

    /// [`Camera::project`] and its Jacobian `d pixel / d p` (2 x 3, row-major): with
    /// `n = (x/z, y/z)`, the chain `K D N` of the intrinsic matrix's upper 2 x 2 block
    /// `K = [[fx, skew], [0, fy]]`, the distortion's Jacobian `D` at `n`
    /// ([`Camera::distort`]) and `N = d n / d p = [[1/z, 0, -x/z^2], [0, 1/z, -y/z^2]]`.
    #[inline]
    pub fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Point, [[f64; 3]; 2])> {
        if p.z <= 0.0 || p.z.is_nan() {
            return None;
        }
        let iz = 1.0 / p.z;
        let n = [p.x / p.z, p.y / p.z];
        let d = self.distort_jacobian(n);
        // K D, then times N.
        let kd = [
            [
                self.fx * d[0][0] + self.skew * d[1][0],
                self.fx * d[0][1] + self.skew * d[1][1],
            ],
            [self.fy * d[1][0], self.fy * d[1][1]],
        ];
        let row = |r: [f64; 2]| [r[0] * iz, r[1] * iz, -(r[0] * n[0] + r[1] * n[1]) * iz];
        Some((self.pixel_of_normalised(n), [row(kd[0]), row(kd[1])]))
    }

    /// Normalised ideal coordinates of a pixel: the inverse of
    /// [`Camera::pixel_of_normalised`], by Newton's method on the distortion model (OpenCV's
    /// `undistortPoints` uses a fixed-point iteration that stops at a few 1e-4 px under strong
    /// distortion; Newton reaches machine precision in a handful of steps). `None` when the
    /// iteration does not converge, i.e. the pixel lies outside the region where the
    /// distortion model is invertible.
    pub fn undistort(&self, px: Point) -> Option<[f64; 2]> {
        let yd = (px[1] - self.cy) / self.fy;
        let xd = (px[0] - self.cx - self.skew * yd) / self.fx;
        if self.is_distortion_free() {
            return Some([xd, yd]);
        }
        let mut p = [xd, yd];
        for _ in 0..50 {
            let d = self.distort(p);
            let (ex, ey) = (d[0] - xd, d[1] - yd);
            let j = self.distort_jacobian(p);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !det.is_finite() || det.abs() < 1e-12 {
                return None;
            }
            let dx = (j[1][1] * ex - j[0][1] * ey) / det;
            let dy = (j[0][0] * ey - j[1][0] * ex) / det;
            p = [p[0] - dx, p[1] - dy];
            if dx.abs().max(dy.abs()) < 1e-15 * (1.0 + p[0].abs().max(p[1].abs())) {
                break;
            }
        }
        // Accept only a true inverse: the residual in pixels must be negligible, and the
        // model must be locally invertible there (positive Jacobian: not past the radius
        // where strong barrel distortion folds back).
        let d = self.distort(p);
        let res = ((d[0] - xd) * self.fx).hypot((d[1] - yd) * self.fy);
        let j = self.distort_jacobian(p);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        (res < 1e-6 && det > 0.0 && p[0].is_finite() && p[1].is_finite()).then_some(p)
    }

    /// Direction of the ray through a pixel in this camera's frame (z = 1).
    #[inline]
    pub fn ray(&self, px: Point) -> Option<Vector3<f64>> {
        self.undistort(px).map(|p| Vector3::new(p[0], p[1], 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distorted() -> Camera {
        Camera {
            distortion: [-0.27, 0.12, 0.0018, -0.0003, -0.02],
            rational: [0.05, -0.01, 0.02],
            ..Camera::pinhole(536.0, 533.0, 342.3, 235.6, 640, 480)
        }
    }

    #[test]
    fn undistort_inverts_distort_over_the_image() {
        let cam = distorted();
        let mut worst: f64 = 0.0;
        for j in (0..480).step_by(16) {
            for i in (0..640).step_by(16) {
                let px = [i as f64, j as f64];
                let n = cam.undistort(px).expect("inside the invertible region");
                let back = cam.pixel_of_normalised(n);
                worst = worst.max((back[0] - px[0]).hypot(back[1] - px[1]));
            }
        }
        assert!(worst < 1e-9, "worst round trip {worst} px");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let cam = distorted();
        let p = [0.31, -0.22];
        let j = cam.distort_jacobian(p);
        let h = 1e-7;
        for c in 0..2 {
            let (mut a, mut b) = (p, p);
            a[c] += h;
            b[c] -= h;
            let (da, db) = (cam.distort(a), cam.distort(b));
            for r in 0..2 {
                let num = (da[r] - db[r]) / (2.0 * h);
                assert!(
                    (num - j[r][c]).abs() < 1e-6,
                    "J[{r}][{c}] {} vs {num}",
                    j[r][c]
                );
            }
        }
    }

    /// The projection's Jacobian against central differences of [`Camera::project`], with
    /// distortion, skew and points off the axis; and the same pixel as `project`.
    #[test]
    fn projection_jacobian_matches_finite_differences() {
        let cam = Camera {
            skew: 0.7,
            ..distorted()
        };
        for p in [
            Vector3::new(0.12, -0.08, 0.6),
            Vector3::new(-0.3, 0.2, 1.1),
            Vector3::new(0.0, 0.0, 2.0),
        ] {
            let (px, j) = cam.project_with_jacobian(&p).unwrap();
            assert_eq!(px, cam.project(&p).unwrap());
            for c in 0..3 {
                let h = 1e-7;
                let (mut a, mut b) = (p, p);
                a[c] += h;
                b[c] -= h;
                let (pa, pb) = (cam.project(&a).unwrap(), cam.project(&b).unwrap());
                for r in 0..2 {
                    let num = (pa[r] - pb[r]) / (2.0 * h);
                    assert!(
                        (num - j[r][c]).abs() < 1e-5 * (1.0 + num.abs()),
                        "{p:?}: J[{r}][{c}] {} vs {num}",
                        j[r][c]
                    );
                }
            }
        }
        assert!(cam
            .project_with_jacobian(&Vector3::new(0.0, 0.0, -1.0))
            .is_none());
    }

    #[test]
    fn projection_of_the_optical_axis_is_the_principal_point() {
        let cam = distorted();
        let p = cam.project(&Vector3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!(p, [cam.cx, cam.cy]);
        assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn validation_names_the_bad_value() {
        let mut cam = distorted();
        cam.fx = -5.0;
        let e = cam.validate().unwrap_err();
        assert_eq!(
            e,
            CameraProblem::FocalNotPositive {
                name: "fx",
                value: -5.0
            }
        );
        assert_eq!(e.to_string(), "focal length fx must be positive, got -5");
        let mut cam = distorted();
        cam.distortion[1] = f64::NAN;
        let e = cam.validate().unwrap_err();
        assert!(
            matches!(e, CameraProblem::NotFinite { name: "k2", .. }),
            "{e}"
        );
    }
}
