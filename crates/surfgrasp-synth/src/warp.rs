//! Pasting a target image into a background through an exact homography, anti-aliased by
//! supersampling: test scenes whose ground truth is the homography itself.

use surfgrasp::geometry::interpolate;
use surfgrasp::homography::Homography;

/// Bilinear sample of a `w x h` float image at `(x, y)` (pixel centres at integers); `None`
/// outside the image's pixel-edge extent `[-0.5, w-0.5] x [-0.5, h-0.5]`. Coordinates beyond
/// the outermost pixel centres clamp to the edge pixels.
pub fn sample_to_edges(img: &[f32], w: usize, h: usize, x: f64, y: f64) -> Option<f32> {
    if x < -0.5 || y < -0.5 || x > w as f64 - 0.5 || y > h as f64 - 0.5 {
        return None;
    }
    Some(interpolate(
        img,
        w,
        h,
        x.clamp(0.0, (w - 1) as f64),
        y.clamp(0.0, (h - 1) as f64),
    ))
}

/// A borrowed float image, row-major, values in `[0, 255]`.
#[derive(Clone, Copy, Debug)]
pub struct Plane<'a> {
    pub width: usize,
    pub height: usize,
    pub pixels: &'a [f32],
}

/// Renders `target` into a copy of `background` where `h` maps target coordinates to scene
/// coordinates. Each scene pixel averages `ss x ss` sub-samples; each sub-sample is the target
/// (bilinear) where the inverse mapping lands inside it, else the background. Returns 8-bit
/// pixels of the background's size.
pub fn paste(target: Plane<'_>, background: Plane<'_>, h: &Homography, ss: usize) -> Vec<u8> {
    let (tw, th, target) = (target.width, target.height, target.pixels);
    let (bw, bh, background) = (background.width, background.height, background.pixels);
    let inv = h.inverse().expect("an invertible homography");
    let ss = ss.max(1);
    let mut out = vec![0u8; bw * bh];
    for y in 0..bh {
        for x in 0..bw {
            let mut acc = 0.0f32;
            for sy in 0..ss {
                for sx in 0..ss {
                    let px = x as f64 - 0.5 + (sx as f64 + 0.5) / ss as f64;
                    let py = y as f64 - 0.5 + (sy as f64 + 0.5) / ss as f64;
                    let v = if inv.w([px, py]) > 0.0 {
                        inv.apply([px, py])
                            .and_then(|q| sample_to_edges(target, tw, th, q[0], q[1]))
                    } else {
                        None
                    };
                    acc += v.unwrap_or_else(|| {
                        sample_to_edges(background, bw, bh, px, py)
                            .unwrap_or(background[y * bw + x])
                    });
                }
            }
            out[y * bw + x] = (acc / (ss * ss) as f32).round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}
