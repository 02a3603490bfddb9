//! Overlays for a person to look at: keypoints (the paper's Figure 3). Drawing primitives are
//! `imageproc`'s.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_circle_mut, draw_line_segment_mut};
use surf::Keypoint;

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
