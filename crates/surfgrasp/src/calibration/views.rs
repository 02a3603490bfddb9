//! Stereo calibration views from image files: decode each pair, check the sizes, find the
//! board in both images, and keep the pairs where it is whole in both (the others are
//! reported with the reason).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::chessboard::{find_chessboard, BoardSize};
use crate::error::{Error, Result};
use crate::homography::Point;
use crate::image_io::{load_gray, GrayImage};

/// A pair whose board was found whole in both images.
#[derive(Clone, Debug)]
pub struct UsedView {
    pub left: PathBuf,
    pub right: PathBuf,
    pub left_corners: Vec<Point>,
    pub right_corners: Vec<Point>,
}

/// A pair left out, and why.
#[derive(Clone, Debug)]
pub struct RejectedView {
    pub left: PathBuf,
    pub right: PathBuf,
    pub reason: String,
}

/// The views of a calibration set.
#[derive(Clone, Debug)]
pub struct StereoViews {
    pub width: usize,
    pub height: usize,
    pub used: Vec<UsedView>,
    pub rejected: Vec<RejectedView>,
}

/// Decodes and searches every pair `(left[i], right[i])`. Errors (naming the file) for an
/// unreadable image, for images of different sizes, and for unequal list lengths; a board not
/// found whole only rejects its pair.
pub fn find_stereo_views(
    left: &[PathBuf],
    right: &[PathBuf],
    board: BoardSize,
) -> Result<StereoViews> {
    if left.len() != right.len() {
        return Err(Error::Invalid(format!(
            "{} left image(s) but {} right image(s): give one right image per left image, in the same order",
            left.len(),
            right.len()
        )));
    }
    if left.is_empty() {
        return Err(Error::Invalid("no calibration images given".into()));
    }
    type Found = (std::result::Result<Vec<Point>, String>, (usize, usize));
    let search = |p: &Path| -> Result<Found> {
        let img: GrayImage = load_gray(p)?;
        let size = (img.width(), img.height());
        Ok((find_chessboard(&img, board), size))
    };
    let all: Vec<PathBuf> = left.iter().chain(right).cloned().collect();
    let found: Vec<Found> = all
        .par_iter()
        .map(|p| search(p))
        .collect::<Result<Vec<_>>>()?;
    let (width, height) = found[0].1;
    for (p, f) in all.iter().zip(&found) {
        if f.1 != (width, height) {
            return Err(Error::Image {
                path: p.clone(),
                reason: format!(
                    "the image is {}x{} but {} is {width}x{height}: all calibration images must come from cameras of one size",
                    f.1 .0,
                    f.1 .1,
                    all[0].display()
                ),
            });
        }
    }
    let n = left.len();
    let mut used = Vec::new();
    let mut rejected = Vec::new();
    for i in 0..n {
        let (l, r) = (&found[i].0, &found[n + i].0);
        match (l, r) {
            (Ok(lc), Ok(rc)) => used.push(UsedView {
                left: left[i].clone(),
                right: right[i].clone(),
                left_corners: lc.clone(),
                right_corners: rc.clone(),
            }),
            _ => {
                let mut why = Vec::new();
                if let Err(e) = l {
                    why.push(format!("left: {e}"));
                }
                if let Err(e) = r {
                    why.push(format!("right: {e}"));
                }
                rejected.push(RejectedView {
                    left: left[i].clone(),
                    right: right[i].clone(),
                    reason: why.join("; "),
                });
            }
        }
    }
    Ok(StereoViews {
        width,
        height,
        used,
        rejected,
    })
}
