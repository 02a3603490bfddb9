//! Middlebury 2014 scenes as a localisation benchmark: crops of the left image serve as
//! targets, and the ground-truth disparity at a crop's centre gives its true depth
//! `Z = baseline f / (d + doffs)`.

use std::path::{Path, PathBuf};

use super::pfm::{read_pfm, FloatImage};
use surfgrasp::error::Result;
use surfgrasp::image_io::{load_gray, GrayImage};
use surfgrasp::stereo::rig::StereoRig;

/// One scene: both images, the rig of its calib.txt, the left ground-truth disparity.
pub struct Scene {
    pub name: String,
    pub left_path: PathBuf,
    pub right_path: PathBuf,
    pub calib_path: PathBuf,
    pub left: GrayImage,
    pub right: GrayImage,
    pub rig: StereoRig,
    pub disparity: FloatImage,
}

/// A square crop of the left image: top-left corner and side, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crop {
    pub x0: usize,
    pub y0: usize,
    pub size: usize,
}

impl Crop {
    /// The crop's centre in the left image, `(x0 + (size-1)/2, y0 + (size-1)/2)`: where the
    /// target's centre lands under an exact detection.
    pub fn centre(&self) -> [f64; 2] {
        let h = (self.size as f64 - 1.0) / 2.0;
        [self.x0 as f64 + h, self.y0 as f64 + h]
    }
}

impl Scene {
    /// Loads `dir/{im0.png, im1.png, calib.txt, disp0GT.pfm}`.
    pub fn load(dir: &Path) -> Result<Scene> {
        let calib_path = dir.join("calib.txt");
        let rig = surfgrasp::calib_io::load_rig(std::slice::from_ref(&calib_path))?;
        let (left_path, right_path) = (dir.join("im0.png"), dir.join("im1.png"));
        Ok(Scene {
            name: dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            left: load_gray(&left_path)?,
            right: load_gray(&right_path)?,
            disparity: read_pfm(&dir.join("disp0GT.pfm"))?,
            left_path,
            right_path,
            calib_path,
            rig,
        })
    }

    /// The crop's pixels as a new image.
    pub fn crop(&self, c: &Crop) -> Result<GrayImage> {
        let (w, px) = (self.left.width(), self.left.to_u8());
        let mut out = Vec::with_capacity(c.size * c.size);
        for y in c.y0..c.y0 + c.size {
            out.extend_from_slice(&px[y * w + c.x0..y * w + c.x0 + c.size]);
        }
        GrayImage::from_u8(c.size, c.size, out)
    }

    /// Ground-truth depth (metres, left frame) at the crop's centre.
    pub fn true_depth(&self, c: &Crop) -> Option<f64> {
        let [x, y] = c.centre();
        let d = self.disparity.bilinear(x, y)?;
        let doffs = self.rig.right.cx - self.rig.left.cx;
        Some(self.rig.baseline_m() * self.rig.left.fx / (d + doffs))
    }

    /// RMS residual (pixels) of a plane `d = a x + b y + c` fitted by least squares to the
    /// known ground-truth disparities within the central half of the crop, and the share of
    /// them that are known: a small residual over a well-covered window means the surface is
    /// locally planar there.
    pub fn planarity(&self, c: &Crop) -> (f64, f64) {
        let q = c.size / 4;
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut atb = nalgebra::Vector3::<f64>::zeros();
        let mut pts = Vec::new();
        let mut total = 0usize;
        for y in c.y0 + q..c.y0 + c.size - q {
            for x in c.x0 + q..c.x0 + c.size - q {
                total += 1;
                let Some(d) = self.disparity.get(x, y).filter(|v| v.is_finite()) else {
                    continue;
                };
                let a = nalgebra::Vector3::new(x as f64, y as f64, 1.0);
                ata += a * a.transpose();
                atb += a * d as f64;
                pts.push((a, d as f64));
            }
        }
        let cover = pts.len() as f64 / total.max(1) as f64;
        let Some(sol) = ata.lu().solve(&atb) else {
            return (f64::INFINITY, cover);
        };
        let rss: f64 = pts.iter().map(|(a, d)| (a.dot(&sol) - d).powi(2)).sum();
        ((rss / pts.len().max(1) as f64).sqrt(), cover)
    }

    /// A grid of crops of side `size` at stride `stride` (0 is taken as 1), inside the image.
    pub fn grid(&self, size: usize, stride: usize) -> Vec<Crop> {
        let stride = stride.max(1);
        let mut v = Vec::new();
        let (w, h) = (self.left.width(), self.left.height());
        let mut y0 = stride / 2;
        while y0 + size <= h {
            let mut x0 = stride / 2;
            while x0 + size <= w {
                v.push(Crop { x0, y0, size });
                x0 += stride;
            }
            y0 += stride;
        }
        v
    }
}
