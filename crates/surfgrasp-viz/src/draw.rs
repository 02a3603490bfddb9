//! Overlays for a person to look at: keypoints (the paper's Figure 3). Drawing primitives are
//! `imageproc`'s.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_cross_mut, draw_hollow_circle_mut, draw_line_segment_mut};
use surfgrasp::detection::Detection;
use surfgrasp::geometry::RigidExt;
use surfgrasp::localisation::Localisation;
use surfgrasp::objects::Object;
use surfgrasp::{GrayImage, StereoRig, TargetModel};
use surfgrasp_surf::{Features, Keypoint};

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

/// The scene with the matches of a detection drawn against the target (inliers green), side
/// by side, and the outline; `target` is the target's image when known (a blank stands for
/// a target loaded from a model file).
pub fn detection_overlay(
    target: Option<&GrayImage>,
    model: &TargetModel,
    scene: &GrayImage,
    scene_features: &Features,
    det: &Detection,
) -> RgbImage {
    let tpix = target.map_or_else(|| vec![40u8; model.width * model.height], |img| img.to_u8());
    let inl: std::collections::HashSet<usize> = det.inliers.iter().cloned().collect();
    let pairs: Vec<_> = det
        .matches
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let (t, s) = (
                model.features.keypoints[m.target],
                scene_features.keypoints[m.scene],
            );
            (
                [t.x as f64, t.y as f64],
                [s.x as f64, s.y as f64],
                inl.contains(&i),
            )
        })
        .collect();
    draw_match(
        (model.width, model.height, &tpix),
        (scene.width(), scene.height(), &scene.to_u8()),
        &pairs,
        det.corners().as_ref(),
    )
}

/// The left image with the target's outline (yellow), the centre triangulated (magenta) and,
/// with a pose, the face's axes (x red, y green, z blue) half the face's smaller side long.
pub fn locate_overlay(
    left: &GrayImage,
    rig: &StereoRig,
    model: &TargetModel,
    loc: &Localisation,
) -> RgbImage {
    let mut img = gray_to_rgb(left.width(), left.height(), &left.to_u8());
    draw_localisation(&mut img, rig, model, loc);
    img
}

/// Every located instance drawn on the left image as [`locate_overlay`] draws one, each
/// labelled with its target's name and instance number (`names`, indexed by
/// [`Object::target`]) beside its outline's first corner.
pub fn objects_overlay(
    left: &GrayImage,
    rig: &StereoRig,
    models: &[TargetModel],
    names: &[String],
    objects: &[Object],
) -> RgbImage {
    let mut img = gray_to_rgb(left.width(), left.height(), &left.to_u8());
    for o in objects {
        let loc = &o.localisation;
        draw_localisation(&mut img, rig, &models[o.target], loc);
        if let Some(c) = loc.evidence.left.corners() {
            let label = format!("{} #{}", names[o.target], o.instance);
            let (x, y) = (c[0][0].round() as i32 + 2, c[0][1].round() as i32 - 10);
            crate::plot::draw_text(&mut img, x, y.max(0), &label, 1, [255, 220, 0]);
        }
    }
    img
}

/// One localisation's outline, centre and (with a pose) axes drawn onto `img`.
fn draw_localisation(img: &mut RgbImage, rig: &StereoRig, model: &TargetModel, loc: &Localisation) {
    let ev = &loc.evidence;
    if let Some(c) = ev.left.corners() {
        for i in 0..4 {
            let (a, b) = (c[i], c[(i + 1) % 4]);
            draw_line_segment_mut(
                img,
                (a[0] as f32, a[1] as f32),
                (b[0] as f32, b[1] as f32),
                Rgb([255, 220, 0]),
            );
        }
    }
    if let Some(ip) = ev.image_points {
        draw_cross_mut(
            img,
            Rgb([255, 0, 255]),
            ip[0][0].round() as i32,
            ip[0][1].round() as i32,
        );
    }
    if let (Some(p), Some(size)) = (loc.pose(), model.target_size_m) {
        let len = 0.5 * size[0].min(size[1]);
        let o = rig.left.project(&p.camera.translation.vector);
        for (k, colour) in [(0, [255, 0, 0]), (1, [0, 200, 0]), (2, [40, 90, 255])] {
            let mut e = nalgebra::Vector3::zeros();
            e[k] = len;
            // Skip an axis whose end projects absurdly far (near the camera plane): imageproc
            // does not clip segments.
            let sane = |q: &[f64; 2]| q[0].abs() < 1e5 && q[1].abs() < 1e5;
            if let (Some(a), Some(b)) = (o, rig.left.project(&p.camera.apply(&e))) {
                if sane(&a) && sane(&b) {
                    draw_line_segment_mut(
                        img,
                        (a[0] as f32, a[1] as f32),
                        (b[0] as f32, b[1] as f32),
                        Rgb(colour),
                    );
                }
            }
        }
    }
}
