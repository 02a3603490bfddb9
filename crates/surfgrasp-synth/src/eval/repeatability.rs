//! Detector repeatability under a known homography, computed the standard way (Mikolajczyk et
//! al., "A Comparison of Affine Region Detectors", IJCV 2005; the defaults of VLFeat's
//! vlbenchmarks).
//!
//! * The region of a keypoint of scale `s` is the disc of radius `r = 3.75 s` (half the box
//!   filter, OpenCV's `KeyPoint::size / 2`). A region of img1 is mapped into imgN by the local
//!   affine approximation `A` (the Jacobian) of the homography `H` at its centre: the disc
//!   `x^T x <= r^2` becomes the ellipse `x^T (A^-T A^-1 / r^2) x <= 1` around `H(centre)`.
//! * Only regions that lie wholly inside both images count (img1's regions mapped forward,
//!   imgN's mapped back by `H^-1`); `n1`, `n2` are those numbers.
//! * Each pair is compared after *normalising* the region size: both shapes are scaled by the
//!   same factor, so that img1's region has radius 30 px, while the centres stay where they
//!   are; the overlap error is `1 - |A ∩ B| / |A ∪ B|`, computed by sampling on a 0.5 px grid.
//! * Pairs with overlap error below 0.4 are correspondences; they are taken one-to-one,
//!   smallest error first. Repeatability is `correspondences / min(n1, n2)`.
//!
//! The same code scores any detector's keypoints, so figures for this crate's SURF and for
//! OpenCV's (read from the peers' CSV) are directly comparable.

use std::path::Path;

use serde::Serialize;

use surfgrasp::error::{Error, Result};
use surfgrasp::homography::Homography;
use surfgrasp::{features, image_io};

/// A detected region: centre and SURF scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub x: f64,
    pub y: f64,
    pub scale: f64,
}

/// This crate's SURF regions of an image file, and the image's size.
pub fn surf_regions(
    path: &Path,
    params: &surfgrasp_surf::SurfParams,
) -> Result<(Vec<Region>, (usize, usize))> {
    let img = image_io::load_gray(path)?;
    let (f, _) =
        features::extract(&img, params, None).map_err(|e| Error::surf(path.display(), e))?;
    let r = f
        .keypoints
        .iter()
        .map(|k| Region {
            x: k.x as f64,
            y: k.y as f64,
            scale: k.scale as f64,
        })
        .collect();
    Ok((r, (img.width(), img.height())))
}

/// Radius of a region per unit of SURF scale.
pub const RADIUS_PER_SCALE: f64 = 3.75;
/// Normalised radius of the reference region.
pub const NORMALISED_RADIUS: f64 = 30.0;
/// Largest overlap error of a correspondence.
pub const MAX_OVERLAP_ERROR: f64 = 0.4;

/// The outcome of one image pair.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Repeatability {
    /// Regions of img1 (resp. imgN) inside the common part of both images.
    pub n1: usize,
    pub n2: usize,
    pub correspondences: usize,
    /// `correspondences / min(n1, n2)` (0 when either is 0).
    pub repeatability: f64,
}

/// An ellipse `(p - c)^T M (p - c) <= 1`.
#[derive(Clone, Copy, Debug)]
struct Ellipse {
    cx: f64,
    cy: f64,
    m: [[f64; 2]; 2],
}

impl Ellipse {
    fn circle(cx: f64, cy: f64, r: f64) -> Self {
        Ellipse {
            cx,
            cy,
            m: [[1.0 / (r * r), 0.0], [0.0, 1.0 / (r * r)]],
        }
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.cx, y - self.cy);
        self.m[0][0] * dx * dx + 2.0 * self.m[0][1] * dx * dy + self.m[1][1] * dy * dy <= 1.0
    }

    /// Half extents of the bounding box: `sqrt(diag(M^-1))`.
    fn half_extent(&self) -> (f64, f64) {
        let det = self.m[0][0] * self.m[1][1] - self.m[0][1] * self.m[1][0];
        ((self.m[1][1] / det).sqrt(), (self.m[0][0] / det).sqrt())
    }

    /// Area `pi / sqrt(det M)`.
    fn area(&self) -> f64 {
        std::f64::consts::PI / (self.m[0][0] * self.m[1][1] - self.m[0][1] * self.m[1][0]).sqrt()
    }

    /// The same shape scaled by `f` about its centre.
    fn scaled(&self, f: f64) -> Self {
        let k = 1.0 / (f * f);
        Ellipse {
            cx: self.cx,
            cy: self.cy,
            m: [
                [self.m[0][0] * k, self.m[0][1] * k],
                [self.m[1][0] * k, self.m[1][1] * k],
            ],
        }
    }

    /// The image of the disc of radius `r` at `(x, y)` under the homography's local affinity.
    fn mapped_disc(h: &Homography, x: f64, y: f64, r: f64) -> Option<Self> {
        let [cx, cy] = h.apply([x, y])?;
        let a = h.jacobian([x, y]);
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        if det.abs() < 1e-12 {
            return None;
        }
        // A^-1, then M = A^-T A^-1 / r^2.
        let ai = [
            [a[1][1] / det, -a[0][1] / det],
            [-a[1][0] / det, a[0][0] / det],
        ];
        let mut m = [[0.0; 2]; 2];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (ai[0][i] * ai[0][j] + ai[1][i] * ai[1][j]) / (r * r);
            }
        }
        Some(Ellipse { cx, cy, m })
    }

    fn inside_image(&self, w: f64, h: f64) -> bool {
        let (ex, ey) = self.half_extent();
        self.cx - ex >= 0.0
            && self.cy - ey >= 0.0
            && self.cx + ex <= w - 1.0
            && self.cy + ey <= h - 1.0
    }
}

/// Overlap error `1 - |a ∩ b| / |a ∪ b|` by sampling on a grid of step `step`.
fn overlap_error(a: &Ellipse, b: &Ellipse, step: f64) -> f64 {
    let (ax, ay) = a.half_extent();
    let (bx, by) = b.half_extent();
    let x0 = (a.cx - ax).max(b.cx - bx);
    let x1 = (a.cx + ax).min(b.cx + bx);
    let y0 = (a.cy - ay).max(b.cy - by);
    let y1 = (a.cy + ay).min(b.cy + by);
    if x0 >= x1 || y0 >= y1 {
        return 1.0;
    }
    let mut inter = 0usize;
    let mut y = y0 + step / 2.0;
    while y < y1 {
        let mut x = x0 + step / 2.0;
        while x < x1 {
            if a.contains(x, y) && b.contains(x, y) {
                inter += 1;
            }
            x += step;
        }
        y += step;
    }
    let inter = inter as f64 * step * step;
    let union = a.area() + b.area() - inter;
    if union <= 0.0 {
        1.0
    } else {
        1.0 - inter / union
    }
}

/// Repeatability of `r1` (in img1, `w1 x h1`) against `r2` (in imgN, `w2 x h2`) under `h`
/// (img1 -> imgN).
pub fn repeatability(
    r1: &[Region],
    r2: &[Region],
    h: &Homography,
    size1: (usize, usize),
    size2: (usize, usize),
) -> Repeatability {
    let hinv = h.inverse().expect("ground-truth homography is invertible");
    let (w1, h1) = (size1.0 as f64, size1.1 as f64);
    let (w2, h2) = (size2.0 as f64, size2.1 as f64);
    // img1 regions, mapped into imgN, kept when inside both images.
    let a: Vec<(Ellipse, f64)> = r1
        .iter()
        .filter_map(|r| {
            let rad = RADIUS_PER_SCALE * r.scale;
            let own = Ellipse::circle(r.x, r.y, rad);
            let mapped = Ellipse::mapped_disc(h, r.x, r.y, rad)?;
            (own.inside_image(w1, h1) && mapped.inside_image(w2, h2)).then_some((mapped, rad))
        })
        .collect();
    let b: Vec<Ellipse> = r2
        .iter()
        .filter_map(|r| {
            let rad = RADIUS_PER_SCALE * r.scale;
            let own = Ellipse::circle(r.x, r.y, rad);
            let back = Ellipse::mapped_disc(&hinv, r.x, r.y, rad)?;
            (own.inside_image(w2, h2) && back.inside_image(w1, h1)).then_some(own)
        })
        .collect();
    let (n1, n2) = (a.len(), b.len());
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, (ea, rad)) in a.iter().enumerate() {
        let f = NORMALISED_RADIUS / rad;
        let na = ea.scaled(f);
        let (nax, nay) = na.half_extent();
        for (j, eb) in b.iter().enumerate() {
            let ratio = ea.area() / eb.area();
            if !(1.0 - MAX_OVERLAP_ERROR..=1.0 / (1.0 - MAX_OVERLAP_ERROR)).contains(&ratio) {
                continue; // the IoU cannot exceed the area ratio
            }
            let nb = eb.scaled(f);
            let (nbx, nby) = nb.half_extent();
            if (na.cx - nb.cx).abs() > nax + nbx || (na.cy - nb.cy).abs() > nay + nby {
                continue;
            }
            let e = overlap_error(&na, &nb, 0.5);
            if e < MAX_OVERLAP_ERROR {
                pairs.push((e, i, j));
            }
        }
    }
    pairs.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)).then(p.2.cmp(&q.2)));
    let (mut used_a, mut used_b) = (vec![false; n1], vec![false; n2]);
    let mut correspondences = 0;
    for (_, i, j) in pairs {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            correspondences += 1;
        }
    }
    let m = n1.min(n2);
    Repeatability {
        n1,
        n2,
        correspondences,
        repeatability: if m == 0 {
            0.0
        } else {
            correspondences as f64 / m as f64
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_of_known_shapes() {
        let a = Ellipse::circle(0.0, 0.0, 30.0);
        assert!(overlap_error(&a, &a, 0.5) < 0.01);
        // Concentric circles of radius 30 and 30/sqrt(2): IoU = 0.5.
        let b = Ellipse::circle(0.0, 0.0, 30.0 / 2f64.sqrt());
        assert!((overlap_error(&a, &b, 0.5) - 0.5).abs() < 0.01);
        let far = Ellipse::circle(100.0, 0.0, 30.0);
        assert_eq!(overlap_error(&a, &far, 0.5), 1.0);
    }

    /// Regions mapped exactly by the homography repeat 100 %; shuffled scales do not.
    #[test]
    fn exact_correspondences_repeat() {
        let h = Homography::from_rows([[0.9, 0.1, 20.0], [-0.1, 0.95, 10.0], [1e-5, 2e-5, 1.0]]);
        let r1: Vec<Region> = (0..100)
            .map(|i| Region {
                x: 100.0 + (i % 10) as f64 * 30.0,
                y: 100.0 + (i / 10) as f64 * 30.0,
                scale: 1.6 + (i % 7) as f64,
            })
            .collect();
        let r2: Vec<Region> = r1
            .iter()
            .map(|r| {
                let [x, y] = h.apply([r.x, r.y]).unwrap();
                let s = h.jacobian_det([r.x, r.y]).sqrt();
                Region {
                    x,
                    y,
                    scale: r.scale * s,
                }
            })
            .collect();
        let rep = repeatability(&r1, &r2, &h, (600, 600), (600, 600));
        assert!(rep.repeatability > 0.95, "{rep:?}");
        let wrong: Vec<Region> = r2
            .iter()
            .map(|r| Region {
                scale: r.scale * 3.0,
                ..*r
            })
            .collect();
        let rep = repeatability(&r1, &wrong, &h, (600, 600), (600, 600));
        assert!(rep.repeatability < 0.2, "{rep:?}");
    }
}
