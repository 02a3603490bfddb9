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

mod tilted;
use crate::image_io::GrayImage;
use crate::limits::{self, FileKind};
use tilted::add_tilted_view;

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
    /// The target's name (`model build --name`); `None`: callers name it after its file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
}

/// How much less precise, as a factor on the localisation sigma, a tilted-view feature's
/// position is taken to be when homographies are refined (weights `1 / sigma^2`): they widen
/// the consensus but hardly pull the fit when the image's own features are there.
pub const TILTED_SIGMA_FACTOR: f64 = 4.0;

impl TargetModel {
    /// The model restricted to the features `indices` (increasing, each below the feature
    /// count), kept in their order so that the plain features still come first. Matching a
    /// scene against it gives, for those features, the matches the whole model gives (the
    /// ratio test compares scene neighbours), at a fraction of the cost; feature `k` of the
    /// subset is feature `indices[k]` of the model.
    pub fn subset(&self, indices: &[usize]) -> TargetModel {
        let features = self.features.select(indices);
        TargetModel {
            width: self.width,
            height: self.height,
            params: self.params.clone(),
            features,
            target_size_m: self.target_size_m,
            plain_features: self
                .plain_features
                .map(|p| indices.iter().filter(|&&i| i < p).count()),
            name: self.name.clone(),
        }
    }

    /// The localisation-sigma factor of target feature `i` ([`TILTED_SIGMA_FACTOR`] for
    /// tilted-view features, else 1).
    pub fn sigma_factor(&self, i: usize) -> f64 {
        match self.plain_features {
            Some(n) if i >= n => TILTED_SIGMA_FACTOR,
            _ => 1.0,
        }
    }
}

/// Longest target name accepted, in characters.
pub const MAX_NAME_CHARS: usize = 128;

/// Whether `name` can name a target: 1 to [`MAX_NAME_CHARS`] characters, none of them a
/// control character or whitespace other than a space, not only spaces (it labels overlays
/// and outputs, and other tools build frame and topic names from it).
pub fn check_name(name: &str) -> std::result::Result<(), String> {
    let chars = name.chars().count();
    if name.trim().is_empty() || chars > MAX_NAME_CHARS {
        return Err(format!(
            "a name has 1 to {MAX_NAME_CHARS} characters, not all spaces"
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| c.is_control() || (c.is_whitespace() && *c != ' '))
    {
        return Err(format!("contains the character {c:?}"));
    }
    Ok(())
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
            name: None,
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
        let mut m: TargetModel =
            serde_json::from_slice(&bytes[nl + 1..]).map_err(|e| bad(e.to_string()))?;
        hold_to_keypoint_cap(&mut m.params);
        let f = &m.features;
        if m.width == 0 || m.height == 0 {
            return Err(bad(format!("image size {}x{}", m.width, m.height)));
        }
        // The target image is held to the image limit as any image is (an overlay or a
        // coverage grid is sized by it).
        limits::check_declared_pixels("the model's image is", m.width as u64, m.height as u64)
            .map_err(|why| Error::file(path.display(), why))?;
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
        if let Some(name) = &m.name {
            if let Err(why) = check_name(name) {
                return Err(bad(format!("name {name:?}: {why}")));
            }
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
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = limits::read_file(path, FileKind::Model)?;
        Self::from_bytes(&bytes, path)
    }

    /// A model from a file that is either a saved model or an image (built with `params`);
    /// the decoded image comes back too when the file was one, so callers that draw it need
    /// not read the file again.
    pub fn load_or_build(
        path: impl AsRef<Path>,
        params: &SurfParams,
    ) -> Result<(Self, Option<GrayImage>)> {
        let path = path.as_ref();
        let bytes = limits::read_file_of_kinds(path, &[FileKind::Model, FileKind::Image], |b| {
            if Self::is_model(b) {
                FileKind::Model
            } else {
                FileKind::Image
            }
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

/// A model's SURF settings are also the scene's, so a model file may not lift the keypoint cap
/// that bounds what one scene image costs: a `max_keypoints` above
/// [`surfgrasp_surf::DEFAULT_MAX_KEYPOINTS`], or `null` (files written before the cap existed
/// hold it; it would have every keypoint of a 64 Mpx noise image described, gigabytes), is
/// read as that cap. The model's own features were extracted when it was built and stay as
/// they are.
fn hold_to_keypoint_cap(params: &mut SurfParams) {
    let most = surfgrasp_surf::DEFAULT_MAX_KEYPOINTS;
    params.max_keypoints = Some(params.max_keypoints.map_or(most, |n| n.min(most)));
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
        let cap = format!(
            "\"max_keypoints\":{}",
            surfgrasp_surf::DEFAULT_MAX_KEYPOINTS
        );
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.contains(&cap), "the default cap is saved");
        // A file with no cap (as written before the cap existed) or a larger one is read with
        // the cap; a smaller one is kept.
        for (written, read) in [("null", 500_000), ("500001", 500_000), ("1234", 1234)] {
            let other = text.replacen(&cap, &format!("\"max_keypoints\":{written}"), 1);
            assert_ne!(other, text);
            let got = TargetModel::from_bytes(other.as_bytes(), p).unwrap();
            assert_eq!(got.params.max_keypoints, Some(read), "{written}");
            assert_eq!(got.features, m.features);
        }
        let sizes = [
            ("\"width\":8000,\"height\":8000", true),
            ("\"width\":8001,\"height\":8000", false),
            ("\"width\":4294967295,\"height\":4294967295", false),
        ];
        for (size, fits) in sizes {
            let sized = text.replacen(&format!("\"width\":{w},\"height\":{h}"), size, 1);
            assert_ne!(sized, text);
            match TargetModel::from_bytes(sized.as_bytes(), p) {
                Ok(_) => assert!(fits, "{size} accepted"),
                Err(e) => {
                    let e = e.to_string();
                    assert!(
                        !fits && e.contains("t.model") && e.contains("--max-image-mpx"),
                        "{e}"
                    );
                }
            }
        }
        let flat = GrayImage::from_u8(w, h, vec![90; w * h]).unwrap();
        assert!(
            TargetModel::build(&flat, &SurfParams::default(), "blank.png")
                .unwrap_err()
                .to_string()
                .contains("no features")
        );
    }
}
