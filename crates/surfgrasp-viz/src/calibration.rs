//! Pictures for a person deciding which calibration views to retake: the detected corners on
//! each view, the per-view reprojection error, and how much of the image the corners cover
//! (distortion is only pinned down where there were corners).

use std::path::Path;

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_hollow_circle_mut, draw_line_segment_mut};

use crate::draw::gray_to_rgb;
use crate::plot::{draw_text, Marker, Plot, Series};
use serde::Serialize;
use surfgrasp::calibration::chessboard::BoardSize;
use surfgrasp::calibration::rig::RigCalibration;
use surfgrasp::geometry::Point;
use surfgrasp::image_io::{load_gray, GrayImage};
use surfgrasp::Error;
use surfgrasp::Result;

/// Colour of row `r` of `n`: a hue sweep from red to blue, as OpenCV's
/// `drawChessboardCorners` does, so the order of the corners is visible.
fn row_colour(r: usize, n: usize) -> Rgb<u8> {
    let t = if n > 1 {
        r as f32 / (n - 1) as f32
    } else {
        0.0
    };
    let h = t * 240.0; // degrees: red (0) to blue (240)
    let x = 1.0 - ((h / 60.0) % 2.0 - 1.0).abs();
    let (r1, g1, b1) = match (h / 60.0) as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        _ => (x, 0.0, 1.0),
    };
    Rgb([(r1 * 255.0) as u8, (g1 * 200.0) as u8, (b1 * 255.0) as u8])
}

/// The image with its corners drawn (rows joined in order, the first corner ringed), or, when
/// the board was not found, the reason written across the top.
pub fn draw_corners(
    img: &GrayImage,
    board: BoardSize,
    corners: Option<&[Point]>,
    caption: &str,
) -> RgbImage {
    let mut out = gray_to_rgb(img.width(), img.height(), &img.to_u8());
    match corners {
        Some(c) => {
            for (k, p) in c.iter().enumerate() {
                let r = k / board.cols;
                let colour = row_colour(r, board.rows);
                let (x, y) = (p[0] as f32, p[1] as f32);
                draw_hollow_circle_mut(&mut out, (x.round() as i32, y.round() as i32), 4, colour);
                // Rows are joined end to start, as OpenCV draws them.
                if let Some(q) = c.get(k + 1) {
                    draw_line_segment_mut(&mut out, (x, y), (q[0] as f32, q[1] as f32), colour);
                }
            }
            let p = c[0];
            draw_hollow_circle_mut(
                &mut out,
                (p[0].round() as i32, p[1].round() as i32),
                8,
                Rgb([255, 255, 0]),
            );
            draw_text(&mut out, 6, 6, caption, 1, [255, 255, 0]);
        }
        None => draw_text(&mut out, 6, 6, caption, 1, [255, 60, 60]),
    }
    out
}

/// Every view's board outline and corners over a blank frame of the image's size, one colour
/// per view, numbered from 1 at the board's first corner.
pub fn coverage(width: usize, height: usize, board: BoardSize, views: &[&[Point]]) -> RgbImage {
    let mut out = RgbImage::from_pixel(width as u32, height as u32, Rgb([40, 40, 40]));
    let (c, r) = (board.cols, board.rows);
    for (v, pts) in views.iter().enumerate() {
        let colour = row_colour(v, views.len());
        let outline = [pts[0], pts[c - 1], pts[r * c - 1], pts[(r - 1) * c]];
        for k in 0..4 {
            let (a, b) = (outline[k], outline[(k + 1) % 4]);
            draw_line_segment_mut(
                &mut out,
                (a[0] as f32, a[1] as f32),
                (b[0] as f32, b[1] as f32),
                colour,
            );
        }
        for p in pts.iter() {
            draw_filled_circle_mut(
                &mut out,
                (p[0].round() as i32, p[1].round() as i32),
                1,
                colour,
            );
        }
        let p = pts[0];
        draw_text(
            &mut out,
            p[0] as i32 + 3,
            p[1] as i32 + 3,
            &(v + 1).to_string(),
            1,
            colour.0,
        );
    }
    draw_text(
        &mut out,
        6,
        6,
        "corner coverage: views numbered at their first corner",
        1,
        [255, 255, 255],
    );
    out
}

/// Per-view RMS reprojection error, left and right, against the view number.
pub fn per_view_error(per_view: &[[f64; 2]]) -> RgbImage {
    let left: Vec<(f64, f64)> = per_view
        .iter()
        .enumerate()
        .map(|(i, e)| ((i + 1) as f64, e[0]))
        .collect();
    let right: Vec<(f64, f64)> = per_view
        .iter()
        .enumerate()
        .map(|(i, e)| ((i + 1) as f64, e[1]))
        .collect();
    let top = per_view
        .iter()
        .flat_map(|e| e.iter().copied())
        .fold(0.0f64, f64::max);
    Plot {
        title: "reprojection error per view",
        x_label: "view",
        y_label: "RMS px",
        series: vec![
            Series {
                label: "left",
                points: &left,
                colour: [30, 90, 200],
                marker: Marker::Circle,
            },
            Series {
                label: "right",
                points: &right,
                colour: [220, 60, 40],
                marker: Marker::Cross,
            },
        ],
        x_range: Some([0.5, per_view.len() as f64 + 0.5]),
        y_range: Some([0.0, (top * 1.15).max(0.1)]),
    }
    .render()
}

/// Writes the calibration report into `dir` (created): every view's corners drawn on its
/// images (`corners_NN_left_STEM.png`; rejected views as `rejected_NN_...png` with the
/// reason), the per-view error, the board coverage of each camera, and `summary` as
/// `report.json`.
pub fn write_report(dir: &Path, c: &RigCalibration, summary: &impl Serialize) -> Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::file(dir.display(), format!("cannot create: {e}")))?;
    let save = |name: String, img: RgbImage| -> Result<()> {
        let p = dir.join(name);
        img.save(&p)
            .map_err(|e| Error::file(p.display(), format!("cannot write: {e}")))
    };
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "view".into())
    };
    let (views, cal, board) = (&c.views, &c.calibration, c.board);
    for (k, (v, e)) in views.used.iter().zip(&cal.per_view_rms_px).enumerate() {
        for (side, path, corners, err) in [
            ("left", &v.left, &v.left_corners, e[0]),
            ("right", &v.right, &v.right_corners, e[1]),
        ] {
            let img = load_gray(path)?;
            let caption = format!("view {}: RMS {:.3} px", k + 1, err);
            save(
                format!("corners_{:02}_{side}_{}.png", k + 1, stem(path)),
                draw_corners(&img, board, Some(corners), &caption),
            )?;
        }
    }
    for (k, r) in views.rejected.iter().enumerate() {
        for (side, path) in [("left", &r.left), ("right", &r.right)] {
            let img = load_gray(path)?;
            save(
                format!("rejected_{:02}_{side}_{}.png", k + 1, stem(path)),
                draw_corners(&img, board, None, &r.reason),
            )?;
        }
    }
    save(
        "per_view_error.png".into(),
        per_view_error(&cal.per_view_rms_px),
    )?;
    for side in ["left", "right"] {
        let pts: Vec<&[Point]> = views
            .used
            .iter()
            .map(|v| match side {
                "left" => v.left_corners.as_slice(),
                _ => v.right_corners.as_slice(),
            })
            .collect();
        save(
            format!("coverage_{side}.png"),
            coverage(views.width, views.height, board, &pts),
        )?;
    }
    let p = dir.join("report.json");
    let text = serde_json::to_string_pretty(
        &serde_json::to_value(summary).map_err(|e| Error::file(p.display(), e.to_string()))?,
    )
    .map_err(|e| Error::file(p.display(), e.to_string()))?;
    std::fs::write(&p, text).map_err(|e| Error::file(p.display(), format!("cannot write: {e}")))
}
