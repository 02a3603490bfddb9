//! Stereo calibration views from image files: decode each pair, check the sizes, find the
//! board in both images, and keep the pairs where it is whole in both (the others are
//! reported with the reason).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::chessboard::{find_chessboard, BoardNotFound, BoardSize};
use crate::error::{Error, Result};
use crate::geometry::Point;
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
        return Err(Error::inconsistent(format!(
            "{} left image(s) but {} right image(s): give one right image per left image, in the same order",
            left.len(),
            right.len()
        )));
    }
    if left.is_empty() {
        return Err(Error::inconsistent("no calibration images given"));
    }
    type Found = (
        std::result::Result<Vec<Point>, BoardNotFound>,
        (usize, usize),
    );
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
            return Err(Error::Decode {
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
                right_corners: align_right(board, lc, rc.clone()),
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

/// The right view's labels turned to agree with the left's. A board whose two ends look alike
/// (`cols + rows` even) is labelled in each image by where it lies in that image, which can
/// differ by a half turn between the cameras; a square board also by a quarter turn. Of the
/// labellings the board allows, the one whose row and column directions are nearest the
/// left's is kept (the two cameras see the board from nearly the same side). Boards with
/// distinguishable ends are labelled physically already and returned unchanged.
pub fn align_right(board: BoardSize, left: &[Point], right: Vec<Point>) -> Vec<Point> {
    if (board.cols + board.rows) % 2 == 1 {
        return right;
    }
    let (c, r) = (board.cols, board.rows);
    let dirs = |p: &[Point]| {
        let (a, b, d) = (p[0], p[c - 1], p[(r - 1) * c]);
        ([b[0] - a[0], b[1] - a[1]], [d[0] - a[0], d[1] - a[1]])
    };
    let angle = |u: [f64; 2], v: [f64; 2]| {
        let cross = u[0] * v[1] - u[1] * v[0];
        let dot = u[0] * v[0] + u[1] * v[1];
        cross.atan2(dot).abs()
    };
    let (lu, lv) = dirs(left);
    let score = |p: &[Point]| {
        let (u, v) = dirs(p);
        angle(lu, u) + angle(lv, v)
    };
    let mut candidates = vec![
        right.clone(),
        right.iter().rev().copied().collect::<Vec<_>>(),
    ];
    if c == r {
        // A quarter turn of the labels: new (row i, column j) = old (row n-1-j, column i).
        let turn = |p: &[Point]| -> Vec<Point> {
            (0..c * c)
                .map(|k| {
                    let (i, j) = (k / c, k % c);
                    p[(c - 1 - j) * c + i]
                })
                .collect()
        };
        let q = turn(&right);
        candidates.push(q.iter().rev().copied().collect());
        candidates.push(q);
    }
    candidates
        .into_iter()
        .min_by(|a, b| score(a).total_cmp(&score(b)))
        .expect("at least one labelling")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(board: BoardSize, origin: Point, u: Point, v: Point) -> Vec<Point> {
        (0..board.rows)
            .flat_map(|r| {
                (0..board.cols).map(move |c| {
                    [
                        origin[0] + c as f64 * u[0] + r as f64 * v[0],
                        origin[1] + c as f64 * u[1] + r as f64 * v[1],
                    ]
                })
            })
            .collect()
    }

    /// A right view labelled a half or a quarter turn away from the left is turned back; an
    /// asymmetric board is left alone.
    #[test]
    fn right_labels_follow_the_left() {
        let sym = BoardSize { cols: 8, rows: 6 };
        let left = grid(sym, [100.0, 80.0], [20.0, 1.0], [-1.0, 20.0]);
        // The same board 30 px to the left, labelled from the other end.
        let right: Vec<Point> = left.iter().rev().map(|p| [p[0] - 30.0, p[1]]).collect();
        let fixed = align_right(sym, &left, right);
        assert!((fixed[0][0] - (left[0][0] - 30.0)).abs() < 1e-9);
        let square = BoardSize { cols: 5, rows: 5 };
        let left = grid(square, [100.0, 80.0], [20.0, 2.0], [-2.0, 20.0]);
        // Labelled a quarter turn away: first row running down the left view's first column.
        let n = 5;
        let right: Vec<Point> = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                left[j * n + (n - 1 - i)]
            })
            .collect();
        let fixed = align_right(square, &left, right);
        assert_eq!(fixed, left);
        let asym = BoardSize { cols: 9, rows: 6 };
        let l = grid(asym, [0.0, 0.0], [10.0, 0.0], [0.0, 10.0]);
        let r: Vec<Point> = l.iter().rev().copied().collect();
        assert_eq!(align_right(asym, &l, r.clone()), r);
    }
}
