//! The target model: the target image's features, built once and reused for every scene, and
//! its file format.
//!
//! File format, version 1: the line `surfgrasp-model 1`, then one JSON object
//! `{"width", "height", "params", "keypoints", "descriptor_len", "descriptors", "target_size_m"}`
//! (descriptors row-major). JSON keeps the file inspectable and exact (floats round-trip);
//! a 300-feature model is about 0.3 MB and loads in a few milliseconds.

use std::path::Path;

use serde::{Deserialize, Serialize};
use surfgrasp_surf::{Features, SurfParams};

use crate::error::{Error, Result};
use crate::features;
use crate::geometry::bilinear;
use crate::image_io::GrayImage;

/// First line of a model file.
pub const MAGIC: &str = "surfgrasp-model";
/// Current format version.
pub const VERSION: u32 = 1;

/// Simulated tilted views added to every model, as `(t, n)`: the target compressed by `t`
/// along `n` directions `k pi / n` (Morel and Yu's ASIFT sampling, 2009). `t = 1.6` is a tilt
/// of 51 degrees, the steep end of what a grasping camera sees; SURF itself tolerates about
/// `t = 1.3` either way, so the original and these views cover tilts up to about 60
/// degrees. On the 300-scene synthetic set they raise detection at distances up to 0.6 m from
/// 86 % to 97 %, for four times the model's features.
pub const TILTED_VIEWS: [(f32, usize); 1] = [(1.6, 4)];

/// What is known of the target: its image size, the SURF parameters its features were made
/// with (scenes must use the same), its features, and optionally its physical size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetModel {
    pub width: usize,
    pub height: usize,
    pub params: SurfParams,
    #[serde(flatten)]
    pub features: Features,
    /// Width and height of the target face in metres, when known.
    #[serde(default)]
    pub target_size_m: Option<[f64; 2]>,
    /// How many of the features (the first ones) come from the image and its reductions; the
    /// rest come from the simulated tilted views, whose positions mapped back are less precise
    /// (errors stretch by `t` along the compressed axis). `None` (models without tilted views):
    /// all.
    #[serde(default)]
    pub plain_features: Option<usize>,
}

/// How much less precise, as a factor on the localisation sigma, a tilted-view feature's
/// position is taken to be when homographies are refined (weights `1 / sigma^2`): they widen
/// the consensus but hardly pull the fit when the image's own features are there.
pub const TILTED_SIGMA_FACTOR: f64 = 4.0;

impl TargetModel {
    /// The localisation-sigma factor of target feature `i` ([`TILTED_SIGMA_FACTOR`] for
    /// tilted-view features, else 1).
    pub fn sigma_factor(&self, i: usize) -> f64 {
        match self.plain_features {
            Some(n) if i >= n => TILTED_SIGMA_FACTOR,
            _ => 1.0,
        }
    }
}

impl TargetModel {
    /// Builds the model of a target image: SURF features of the image, of its 2x and 4x
    /// reductions (2x2 area averages, while the reduction is at least 64 px on its short side)
    /// and of its simulated tilted views ([`TILTED_VIEWS`]), all mapped back into the full
    /// image's coordinates. The reductions add the features a camera
    /// sees when the target is two or four times smaller than in its image (a far or steeply
    /// tilted target): blobs that the box filters of the full image only reach near their
    /// largest, border-clipped sizes. A target without a single feature is an error: nothing
    /// could ever be recognised.
    pub fn build(image: &GrayImage, params: &SurfParams, name: &str) -> Result<Self> {
        let (mut f, _) =
            features::extract(image, params, None).map_err(|e| Error::surf(name, e))?;
        if f.is_empty() {
            return Err(Error::FeaturelessTarget {
                name: name.to_string(),
            });
        }
        let mut level = image.to_u8();
        let (mut w, mut h) = (image.width(), image.height());
        // Level k pixel (i, j) covers full-image pixels [2^k i, 2^k (i+1)) on each axis, so its
        // centre is at 2^k i + (2^k - 1) / 2.
        for k in 1..=2u32 {
            if w.min(h) / 2 < 64 {
                break;
            }
            let (nw, nh) = (w / 2, h / 2);
            let mut next = vec![0u8; nw * nh];
            for y in 0..nh {
                for x in 0..nw {
                    let s: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .iter()
                        .map(|(dx, dy)| level[(2 * y + dy) * w + 2 * x + dx] as u32)
                        .sum();
                    next[y * nw + x] = ((s + 2) / 4) as u8;
                }
            }
            (level, w, h) = (next, nw, nh);
            let img = GrayImage::from_u8(w, h, level.clone())?;
            let (g, _) = features::extract(&img, params, None).map_err(|e| Error::surf(name, e))?;
            let m = (1u32 << k) as f32;
            let off = (m - 1.0) / 2.0;
            for (i, kp) in g.keypoints.iter().enumerate() {
                let mut kp = *kp;
                kp.x = kp.x * m + off;
                kp.y = kp.y * m + off;
                kp.scale *= m;
                f.keypoints.push(kp);
                f.descriptors.extend_from_slice(g.descriptor(i));
            }
        }
        let plain = f.keypoints.len();
        for &(t, n) in &TILTED_VIEWS {
            for k in 0..n {
                let phi = k as f32 * std::f32::consts::PI / n as f32;
                add_tilted_view(&mut f, image, params, t, phi, name)?;
            }
        }
        Ok(TargetModel {
            width: image.width(),
            height: image.height(),
            params: params.clone(),
            features: f,
            target_size_m: None,
            plain_features: Some(plain),
        })
    }

    /// The model as file contents.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = format!("{MAGIC} {VERSION}\n").into_bytes();
        out.extend(serde_json::to_vec(self).expect("a model always serialises"));
        out.push(b'\n');
        out
    }

    /// Whether `bytes` start like a model file (used to tell models from images).
    pub fn is_model(bytes: &[u8]) -> bool {
        bytes.starts_with(MAGIC.as_bytes())
    }

    /// Parses and validates model file contents; `path` names the file in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self> {
        let bad = |why: String| Error::file(path.display(), format!("corrupt model file: {why}"));
        let nl = bytes
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| bad("no header line".into()))?;
        let header =
            std::str::from_utf8(&bytes[..nl]).map_err(|_| bad("header is not text".into()))?;
        let version = header
            .strip_prefix(MAGIC)
            .map(str::trim)
            .ok_or_else(|| bad(format!("header {header:?} is not `{MAGIC} {VERSION}`")))?;
        if version != VERSION.to_string() {
            return Err(bad(format!(
                "format version {version}, this tool reads {VERSION}"
            )));
        }
        let m: TargetModel =
            serde_json::from_slice(&bytes[nl + 1..]).map_err(|e| bad(e.to_string()))?;
        let f = &m.features;
        if m.width == 0 || m.height == 0 {
            return Err(bad(format!("image size {}x{}", m.width, m.height)));
        }
        if f.descriptor_len != m.params.descriptor_len()
            || f.descriptors.len() != f.keypoints.len() * f.descriptor_len
        {
            return Err(bad(format!(
                "{} keypoints but {} descriptor values of length {}",
                f.keypoints.len(),
                f.descriptors.len(),
                f.descriptor_len
            )));
        }
        if f.keypoints.is_empty() {
            return Err(bad("the target has no features".into()));
        }
        if f.descriptors.iter().any(|v| !v.is_finite())
            || f.keypoints.iter().any(|k| {
                !(k.x.is_finite() && k.y.is_finite() && k.scale.is_finite() && k.scale > 0.0)
            })
        {
            return Err(bad("non-finite values".into()));
        }
        if m.plain_features.is_some_and(|n| n > f.keypoints.len()) {
            return Err(bad(format!(
                "plain_features {:?} exceeds the {} keypoints",
                m.plain_features,
                f.keypoints.len()
            )));
        }
        if let Some([w, h]) = m.target_size_m {
            if !(w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0) {
                return Err(bad(format!("target_size_m [{w}, {h}] must be positive")));
            }
        }
        m.params.validate_for(255).map_err(|e| bad(e.to_string()))?;
        Ok(m)
    }

    /// Saves the model.
    pub fn save(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_bytes()).map_err(|err| Error::Io {
            path: path.to_path_buf(),
            err,
        })
    }

    /// Loads a model file.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|err| Error::Io {
            path: path.to_path_buf(),
            err,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// A model from a file that is either a saved model or an image (built with `params`);
    /// the decoded image comes back too when the file was one, so callers that draw it need
    /// not read the file again.
    pub fn load_or_build(path: &Path, params: &SurfParams) -> Result<(Self, Option<GrayImage>)> {
        let bytes = std::fs::read(path).map_err(|err| Error::Io {
            path: path.to_path_buf(),
            err,
        })?;
        if Self::is_model(&bytes) {
            Ok((Self::from_bytes(&bytes, path)?, None))
        } else {
            let img = crate::image_io::decode_gray(&bytes, path)?;
            let model = Self::build(&img, params, &path.display().to_string())?;
            Ok((model, Some(img)))
        }
    }
}

/// Keypoints of a tilted view closer than this to the target's edge (target pixels) are
/// dropped: in the view the target is surrounded by a flat fill, and their filters would see
/// it.
const BORDER_MARGIN_PX: f32 = 8.0;

/// Adds the features of the target seen tilted: the image turned by `phi` and compressed by
/// `t` along the turned x axis (the affine view of a plane tilted by `acos(1/t)`, as in
/// Morel and Yu's ASIFT), with every keypoint mapped back into the target's coordinates.
fn add_tilted_view(
    f: &mut Features,
    image: &GrayImage,
    params: &SurfParams,
    t: f32,
    phi: f32,
    name: &str,
) -> Result<()> {
    let (w, h) = (image.width(), image.height());
    let src = image.to_u8();
    let (sn, cs) = phi.sin_cos();
    // q = A p + b with A = diag(1/t, 1) R(phi).
    let a = [[cs / t, -sn / t], [sn, cs]];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let inv = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    let corners = [
        [0.0f32, 0.0],
        [w as f32 - 1.0, 0.0],
        [0.0, h as f32 - 1.0],
        [w as f32 - 1.0, h as f32 - 1.0],
    ];
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    for c in corners {
        let q = [
            a[0][0] * c[0] + a[0][1] * c[1],
            a[1][0] * c[0] + a[1][1] * c[1],
        ];
        for i in 0..2 {
            lo[i] = lo[i].min(q[i]);
            hi[i] = hi[i].max(q[i]);
        }
    }
    let (vw, vh) = (
        (hi[0] - lo[0]).ceil() as usize + 1,
        (hi[1] - lo[1]).ceil() as usize + 1,
    );
    if vw.min(vh) < 64 {
        return Ok(());
    }
    let mean = src.iter().map(|&v| v as f32).sum::<f32>() / src.len() as f32;
    let sample = |x: f32, y: f32| bilinear(&src, w, h, x as f64, y as f64);
    let mut view = vec![0u8; vw * vh];
    let mut mask = vec![0u8; vw * vh];
    for j in 0..vh {
        for i in 0..vw {
            // Four samples across the output pixel along the compressed axis: a box filter
            // of the source over the t pixels it covers (anti-aliasing).
            let mut acc = 0.0;
            let mut inside = 0;
            for d in [-0.375f32, -0.125, 0.125, 0.375] {
                let q = [i as f32 + lo[0] + d, j as f32 + lo[1]];
                let p = [
                    inv[0][0] * q[0] + inv[0][1] * q[1],
                    inv[1][0] * q[0] + inv[1][1] * q[1],
                ];
                match sample(p[0], p[1]) {
                    Some(v) => {
                        acc += v;
                        inside += 1;
                    }
                    None => acc += mean,
                }
            }
            view[j * vw + i] = (acc / 4.0).round().clamp(0.0, 255.0) as u8;
            // Keypoints need their neighbourhood inside the target: the fill beyond its edge
            // would answer as an edge the real scene does not have there.
            let q = [i as f32 + lo[0], j as f32 + lo[1]];
            let p = [
                inv[0][0] * q[0] + inv[0][1] * q[1],
                inv[1][0] * q[0] + inv[1][1] * q[1],
            ];
            let m = BORDER_MARGIN_PX;
            let deep =
                p[0] >= m && p[1] >= m && p[0] <= w as f32 - 1.0 - m && p[1] <= h as f32 - 1.0 - m;
            mask[j * vw + i] = (inside == 4 && deep) as u8;
        }
    }
    let img = GrayImage::from_u8(vw, vh, view)?;
    let m = surfgrasp_surf::Mask {
        width: vw,
        height: vh,
        data: &mask,
    };
    let (g, _) = features::extract(&img, params, Some(m)).map_err(|e| Error::surf(name, e))?;
    for (i, kp) in g.keypoints.iter().enumerate() {
        let mut kp = *kp;
        let q = [kp.x + lo[0], kp.y + lo[1]];
        kp.x = inv[0][0] * q[0] + inv[0][1] * q[1];
        kp.y = inv[1][0] * q[0] + inv[1][1] * q[1];
        kp.scale *= t.sqrt();
        // The box filter of a keypoint spans about 3.75 s on each side (stretched up to t
        // along the compressed axis): it must not reach the fill beyond the target's edge.
        let reach = 3.75 * kp.scale * t.sqrt();
        if kp.x < reach
            || kp.y < reach
            || kp.x > w as f32 - 1.0 - reach
            || kp.y > h as f32 - 1.0 - reach
        {
            continue;
        }
        f.keypoints.push(kp);
        f.descriptors.extend_from_slice(g.descriptor(i));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dark Gaussian blobs at known places: the keypoints of a tilted view, mapped back, land
    /// on the blobs.
    #[test]
    fn tilted_view_keypoints_map_back_onto_their_blobs() {
        let (w, h) = (240usize, 180usize);
        let blobs: Vec<(f32, f32)> = (0..4)
            .flat_map(|j| (0..5).map(move |i| (30.0 + 45.0 * i as f32, 30.0 + 40.0 * j as f32)))
            .collect();
        let px: Vec<u8> = (0..w * h)
            .map(|k| {
                let (x, y) = ((k % w) as f32, (k / w) as f32);
                let d: f32 = blobs
                    .iter()
                    .map(|&(bx, by)| (-((x - bx).powi(2) + (y - by).powi(2)) / (2.0 * 16.0)).exp())
                    .sum();
                (220.0 - 180.0 * d.min(1.0)) as u8
            })
            .collect();
        let img = GrayImage::from_u8(w, h, px).unwrap();
        let params = SurfParams::default();
        for phi in [0.0f32, 0.7, 2.0] {
            let mut f = Features {
                keypoints: Vec::new(),
                descriptor_len: 64,
                descriptors: Vec::new(),
            };
            add_tilted_view(&mut f, &img, &params, 1.6, phi, "blobs").unwrap();
            assert!(f.keypoints.len() >= 10, "{} keypoints", f.keypoints.len());
            // Dark keypoints at the blobs' scale are the blobs, mapped back to within a few
            // hundredths of a pixel (coarser ones answer groups of blobs, bright ones the gaps
            // between them).
            let small: Vec<_> = f
                .keypoints
                .iter()
                .filter(|k| k.scale < 4.0 && k.laplacian_sign > 0)
                .collect();
            assert!(
                small.len() >= blobs.len(),
                "phi {phi}: {} small keypoints",
                small.len()
            );
            for k in &small {
                let d = blobs
                    .iter()
                    .map(|&(bx, by)| (k.x - bx).hypot(k.y - by))
                    .fold(f32::MAX, f32::min);
                assert!(
                    d < 0.5,
                    "phi {phi}: keypoint ({}, {}) is {d} px from any blob",
                    k.x,
                    k.y
                );
            }
            for &(bx, by) in &blobs {
                assert!(
                    f.keypoints.iter().any(|k| (k.x - bx).hypot(k.y - by) < 1.5),
                    "phi {phi}: blob ({bx}, {by}) not found"
                );
            }
        }
    }

    #[test]
    fn round_trip_and_corruption() {
        let (w, h) = (200, 150);
        let img = GrayImage::from_u8(w, h, surfgrasp_synth::texture::texture_u8(w, h, 1)).unwrap();
        let m = TargetModel::build(&img, &SurfParams::default(), "t.png").unwrap();
        let bytes = m.to_bytes();
        let p = Path::new("t.model");
        assert_eq!(TargetModel::from_bytes(&bytes, p).unwrap(), m);
        let err = |b: &[u8]| TargetModel::from_bytes(b, p).unwrap_err().to_string();
        assert!(err(&bytes[..bytes.len() / 2]).contains("corrupt model"));
        assert!(err(b"surfgrasp-model 7\n{}").contains("version 7"));
        assert!(err(b"garbage").contains("corrupt model"));
        let text = String::from_utf8(bytes.clone()).unwrap().replacen(
            "\"descriptor_len\":64",
            "\"descriptor_len\":63",
            1,
        );
        assert!(err(text.as_bytes()).contains("descriptor"));
        let flat = GrayImage::from_u8(w, h, vec![90; w * h]).unwrap();
        assert!(
            TargetModel::build(&flat, &SurfParams::default(), "blank.png")
                .unwrap_err()
                .to_string()
                .contains("no features")
        );
    }
}
