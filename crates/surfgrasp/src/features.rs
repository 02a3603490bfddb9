//! Stage 1 of the pipeline: SURF features of a grey image, with the time of each step.

use crate::util::elapsed_ms;
use std::time::Instant;

use serde::Serialize;
use surfgrasp_surf::{Features, Keypoint, Mask, Rect, SurfParams};

use crate::image_io::GrayImage;

/// Wall-clock time of each SURF step in milliseconds; decoding is not included, so `total`
/// covers the same work as OpenCV's `detectAndCompute`.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct FeatureTiming {
    pub integral: f64,
    pub detect: f64,
    pub describe: f64,
    pub total: f64,
}

/// Integral image, detection and description of `image`, timed.
pub fn extract(
    image: &GrayImage,
    params: &SurfParams,
    mask: Option<Mask<'_>>,
) -> Result<(Features, FeatureTiming), surfgrasp_surf::SurfError> {
    extract_kept(image, params, mask, None, |_| Kept::Yes)
}

/// Whether [`extract_kept`] describes a keypoint, and at which orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kept {
    /// Not described (left out of the features).
    No,
    /// Described at the orientation SURF assigns it.
    Yes,
    /// Described at this orientation (radians, as [`Keypoint::orientation`]), known from
    /// elsewhere: SURF's assignment is then skipped.
    At(f32),
}

/// [`extract`], describing only the keypoints that lie in `region` (when given; see
/// [`surfgrasp_surf::detect_in`], which searches only there) and that `keep` keeps, each at
/// the orientation it says. Orientation and description are most of SURF's time (about three
/// quarters of it on a 640x480 frame), and each depends on its own keypoint alone, so a
/// keypoint kept with [`Kept::Yes`] has exactly the features [`extract`] gives it.
pub fn extract_kept(
    image: &GrayImage,
    params: &SurfParams,
    mask: Option<Mask<'_>>,
    region: Option<Rect>,
    keep: impl Fn(&Keypoint) -> Kept,
) -> Result<(Features, FeatureTiming), surfgrasp_surf::SurfError> {
    let t0 = Instant::now();
    let ii = image.integral()?;
    let integral = elapsed_ms(t0);
    let t1 = Instant::now();
    let detected = match region {
        None => surfgrasp_surf::detect(&ii, params, mask)?,
        Some(r) => surfgrasp_surf::detect_in(&ii, params, mask, r)?,
    };
    let (mut kps, mut given) = (Vec::new(), Vec::new());
    for k in detected {
        match keep(&k) {
            Kept::No => continue,
            Kept::Yes => given.push(None),
            Kept::At(theta) => given.push(Some(theta)),
        }
        kps.push(k);
    }
    let detect = elapsed_ms(t1);
    let t2 = Instant::now();
    let features = surfgrasp_surf::describe_oriented(&ii, kps, &given, params);
    let describe = elapsed_ms(t2);
    Ok((
        features,
        FeatureTiming {
            integral,
            detect,
            describe,
            total: elapsed_ms(t0),
        },
    ))
}

/// Features of `image` found on its 2x upsampling ([`GrayImage::upsampled_2x`]), with every
/// keypoint mapped back to `image`'s pixel coordinates: `x = (X + 1/2) / 2 - 1/2` (the
/// inverse of the upsampling's `X / 2 - 1/4`), `scale = S / 2`. Orientation, response and
/// Laplacian sign carry over unchanged (the responses are scale-normalised), and so do the
/// descriptors: SURF samples its window in units of the keypoint's scale, so a window of `S`
/// upsampled pixels covers the same patch as `S / 2` original ones.
///
/// The smallest filter then sees structures of scale 0.6 px instead of 1.2, at four times the
/// detector's cost. Used by [`crate::locator`] as a second look at scenes where the target
/// was not found at the native resolution.
pub fn extract_upsampled(
    image: &GrayImage,
    params: &SurfParams,
) -> Result<(Features, FeatureTiming), surfgrasp_surf::SurfError> {
    let t0 = Instant::now();
    let (mut features, mut timing) = extract(&image.upsampled_2x(), params, None)?;
    features.keypoints.iter_mut().for_each(from_upsampled);
    timing.total = elapsed_ms(t0);
    Ok((features, timing))
}

/// Maps a keypoint of an image's 2x upsampling ([`GrayImage::upsampled_2x`]) to the image's
/// pixels: `x = (X + 1/2) / 2 - 1/2`, `scale = S / 2` (see [`extract_upsampled`]).
pub fn from_upsampled(k: &mut Keypoint) {
    k.x = (k.x + 0.5) / 2.0 - 0.5;
    k.y = (k.y + 0.5) / 2.0 - 0.5;
    k.scale /= 2.0;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark Gaussian blob of standard deviation `sigma` at `(cx, cy)` on a bright ground.
    fn blob(w: usize, h: usize, (cx, cy): (f64, f64), sigma: f64) -> GrayImage {
        let px = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64 - cx, (i / w) as f64 - cy);
                (220.0 - 160.0 * (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()).round() as u8
            })
            .collect();
        GrayImage::from_u8(w, h, px).unwrap()
    }

    /// Describing only some keypoints gives them the features the whole extraction gives
    /// them: the same keypoints in the same order, orientations and descriptors.
    #[test]
    fn kept_keypoints_are_described_as_in_the_whole_extraction() {
        let (w, h) = (160, 120);
        let px = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                let v =
                    128.0 + 60.0 * (x / 7.0).sin() * (y / 5.0).cos() + 30.0 * (x * y / 300.0).sin();
                v.round().clamp(0.0, 255.0) as u8
            })
            .collect();
        let img = GrayImage::from_u8(w, h, px).unwrap();
        let params = SurfParams::default();
        let chosen = |k: &Keypoint| k.x < 80.0 && k.laplacian_sign > 0;
        let keep = |k: &Keypoint| if chosen(k) { Kept::Yes } else { Kept::No };
        let (all, _) = extract(&img, &params, None).unwrap();
        let (kept, _) = extract_kept(&img, &params, None, None, keep).unwrap();
        let expected: Vec<usize> = (0..all.len())
            .filter(|&i| chosen(&all.keypoints[i]))
            .collect();
        assert!(
            expected.len() >= 5 && expected.len() < all.len() / 2,
            "{} of {}",
            expected.len(),
            all.len()
        );
        assert_eq!(kept.len(), expected.len());
        for (j, &i) in expected.iter().enumerate() {
            assert_eq!(kept.keypoints[j], all.keypoints[i]);
            assert_eq!(kept.descriptor(j), all.descriptor(i));
        }
    }

    #[test]
    fn upsampled_keypoints_land_on_the_blob_in_original_pixels() {
        // Both passes must put the blob at its centre and, once the 2x pass is mapped back,
        // at the same scale (a scale proportional to the blob's size: SURF's box filters
        // peak below sigma for a Gaussian, so sigma itself is not the reference).
        let (c, sigma) = ((40.3, 37.6), 2.5);
        let img = blob(88, 80, c, sigma);
        let params = SurfParams::default();
        let strongest = |f: &Features| {
            *f.keypoints
                .iter()
                .max_by(|a, b| a.response.total_cmp(&b.response))
                .expect("the blob is found")
        };
        let (native, _) = extract(&img, &params, None).unwrap();
        let (up, _) = extract_upsampled(&img, &params).unwrap();
        let (n, u) = (strongest(&native), strongest(&up));
        for k in [n, u] {
            assert!(
                (k.x as f64 - c.0).abs() < 0.15 && (k.y as f64 - c.1).abs() < 0.15,
                "{k:?}"
            );
            assert_eq!(k.laplacian_sign, 1, "a dark blob");
        }
        assert!((u.scale / n.scale - 1.0).abs() < 0.1, "{n:?} {u:?}");
        assert!(
            n.scale as f64 > 0.5 * sigma && (n.scale as f64) < 1.2 * sigma,
            "{n:?}"
        );
        assert_eq!(up.descriptor_len, native.descriptor_len);
        assert_eq!(up.descriptors.len(), up.len() * up.descriptor_len);
    }
}
