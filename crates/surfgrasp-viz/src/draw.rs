//! Overlays for a person to look at: keypoints (the paper's Figure 3). Drawing primitives are
//! `imageproc`'s.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_circle_mut, draw_line_segment_mut};
use surfgrasp_surf::Keypoint;

/// Colour of a keypoint by the sign of its Laplacian: bright blobs (-1) red, dark blobs (+1)
/// cyan.
fn sign_colour(sign: i8) -> Rgb<u8> {
    if sign < 0 {
        Rgb([255, 60, 40])
    } else {
        Rgb([40, 220, 255])
    }
}

/// An RGB copy of an 8-bit grey image.
pub fn gray_to_rgb(width: usize, height: usize, gray: &[u8]) -> RgbImage {
    RgbImage::from_fn(width as u32, height as u32, |x, y| {
        let v = gray[y as usize * width + x as usize];
        Rgb([v, v, v])
    })
}

/// Draws each keypoint as a circle of radius `L / 2 = 3.75 s` (the box filter's half size, as
/// OpenCV's `drawKeypoints` does) with a tick from the centre along its orientation.
pub fn draw_keypoints(img: &mut RgbImage, keypoints: &[Keypoint]) {
    for k in keypoints {
        let r = 3.75 * k.scale;
        let c = sign_colour(k.laplacian_sign);
        draw_hollow_circle_mut(
            img,
            (k.x.round() as i32, k.y.round() as i32),
            r.round().max(1.0) as i32,
            c,
        );
        let (s, co) = k.orientation.sin_cos();
        draw_line_segment_mut(img, (k.x, k.y), (k.x + r * co, k.y + r * s), c);
    }
}

/// The paper's Figure 4: target (left) and scene (right) side by side, inlier matches as green
/// lines, other matches as faint red lines, and the mapped outline in the scene in yellow.
pub fn draw_match(
    target: (usize, usize, &[u8]),
    scene: (usize, usize, &[u8]),
    pairs: &[([f64; 2], [f64; 2], bool)],
    outline: Option<&[[f64; 2]; 4]>,
) -> RgbImage {
    let (tw, th, tp) = target;
    let (sw, sh, sp) = scene;
    let (w, h) = (tw + sw, th.max(sh));
    let mut img = RgbImage::from_pixel(w as u32, h as u32, Rgb([0, 0, 0]));
    for y in 0..th {
        for x in 0..tw {
            let v = tp[y * tw + x];
            img.put_pixel(x as u32, y as u32, Rgb([v, v, v]));
        }
    }
    for y in 0..sh {
        for x in 0..sw {
            let v = sp[y * sw + x];
            img.put_pixel((tw + x) as u32, y as u32, Rgb([v, v, v]));
        }
    }
    let off = tw as f32;
    // Outliers first (faint, blended), inliers on top.
    for &(a, b, inlier) in pairs.iter().filter(|p| !p.2) {
        let _ = inlier;
        let (x0, y0, x1, y1) = (a[0] as f32, a[1] as f32, b[0] as f32 + off, b[1] as f32);
        imageproc::drawing::draw_antialiased_line_segment_mut(
            &mut img,
            (x0 as i32, y0 as i32),
            (x1 as i32, y1 as i32),
            Rgb([255, 60, 60]),
            |line, base, _| imageproc::pixelops::interpolate(line, base, 0.35),
        );
    }
    for &(a, b, _) in pairs.iter().filter(|p| p.2) {
        draw_line_segment_mut(
            &mut img,
            (a[0] as f32, a[1] as f32),
            (b[0] as f32 + off, b[1] as f32),
            Rgb([60, 255, 60]),
        );
    }
    if let Some(c) = outline {
        for i in 0..4 {
            let (p, q) = (c[i], c[(i + 1) % 4]);
            for d in [-1.0f32, 0.0, 1.0] {
                draw_line_segment_mut(
                    &mut img,
                    (p[0] as f32 + off + d, p[1] as f32),
                    (q[0] as f32 + off + d, q[1] as f32),
                    Rgb([255, 230, 0]),
                );
            }
        }
    }
    img
}
