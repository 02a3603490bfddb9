//! Image polygons: the target's outline as four corners, its area and shape checks, and which
//! keypoints lie inside it.

use std::fmt;

use surfgrasp_surf::Features;

use super::Point;

/// Why an outline is unusable (see [`outline_problem`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OutlineProblem {
    /// Not strictly convex with the target's orientation, or folded over itself.
    NotConvex,
    /// A corner sharper than the smallest accepted angle.
    SharpCorner { angle_deg: f64, min_deg: f64 },
}

impl fmt::Display for OutlineProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutlineProblem::NotConvex => {
                write!(f, "the mapped outline is not convex or folds over")
            }
            OutlineProblem::SharpCorner { angle_deg, min_deg } => write!(
                f,
                "the mapped outline has a {angle_deg:.1} degree corner (minimum {min_deg})"
            ),
        }
    }
}

/// The outer corners of a `w x h` image, clockwise from the top-left (pixel edges, not
/// centres).
pub fn target_corners(w: usize, h: usize) -> [Point; 4] {
    let (w, h) = (w as f64, h as f64);
    [
        [-0.5, -0.5],
        [w - 0.5, -0.5],
        [w - 0.5, h - 0.5],
        [-0.5, h - 0.5],
    ]
}

/// Signed area of a polygon (positive when clockwise on screen, y down).
pub fn signed_area(p: &[Point]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1])
        .sum::<f64>()
        / 2.0
}

/// Why an outline is unusable, if it is: not strictly convex with the target's orientation
/// (which also rules out a folded, self-intersecting quadrilateral), or with a too sharp angle.
pub fn outline_problem(c: &[Point; 4], min_angle_deg: f64) -> Option<OutlineProblem> {
    for i in 0..4 {
        let (a, b, d) = (c[(i + 3) % 4], c[i], c[(i + 1) % 4]);
        let (e1, e2) = ([a[0] - b[0], a[1] - b[1]], [d[0] - b[0], d[1] - b[1]]);
        // Corners run clockwise on screen (y down): the turn at each must be a right turn,
        // i.e. cross(b - a, d - b) > 0.
        let turn = (b[0] - a[0]) * (d[1] - b[1]) - (b[1] - a[1]) * (d[0] - b[0]);
        if turn <= 0.0 {
            return Some(OutlineProblem::NotConvex);
        }
        let cosang = (e1[0] * e2[0] + e1[1] * e2[1]) / (e1[0].hypot(e1[1]) * e2[0].hypot(e2[1]));
        let ang = cosang.clamp(-1.0, 1.0).acos().to_degrees();
        if ang < min_angle_deg {
            return Some(OutlineProblem::SharpCorner {
                angle_deg: ang,
                min_deg: min_angle_deg,
            });
        }
    }
    None
}

/// Indices of the keypoints of `f` inside the convex outline `corners`.
pub fn keypoints_inside(f: &Features, corners: &[Point; 4]) -> Vec<usize> {
    f.keypoints
        .iter()
        .enumerate()
        .filter(|(_, k)| inside_convex(corners, [k.x as f64, k.y as f64]))
        .map(|(i, _)| i)
        .collect()
}

/// `q`'s corners moved away from their mean by `factor` and then `px` pixels more (a convex
/// outline grown to take in the keypoints on its edge).
pub fn grown(q: &[Point; 4], factor: f64, px: f64) -> [Point; 4] {
    let c = [
        q.iter().map(|p| p[0]).sum::<f64>() / 4.0,
        q.iter().map(|p| p[1]).sum::<f64>() / 4.0,
    ];
    q.map(|p| {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        let n = dx.hypot(dy);
        let k = if n > 0.0 { factor + px / n } else { factor };
        [c[0] + k * dx, c[1] + k * dy]
    })
}

/// The area two convex polygons share, as a fraction of the smaller one's (0 when either has
/// no area): Sutherland and Hodgman's clipping of one by each edge of the other ("Reentrant
/// polygon clipping", CACM 1974), exact for convex clip polygons.
pub fn overlap_share(a: &[Point], b: &[Point]) -> f64 {
    let (aa, ab) = (signed_area(a).abs(), signed_area(b).abs());
    if aa <= 0.0 || ab <= 0.0 || !(aa.is_finite() && ab.is_finite()) {
        return 0.0;
    }
    // Clipping keeps the side of each edge that the clip polygon's interior is on.
    let sense = signed_area(b).signum();
    let mut poly: Vec<Point> = a.to_vec();
    for i in 0..b.len() {
        let (e0, e1) = (b[i], b[(i + 1) % b.len()]);
        let side = |p: Point| {
            sense * ((e1[0] - e0[0]) * (p[1] - e0[1]) - (e1[1] - e0[1]) * (p[0] - e0[0]))
        };
        let mut out = Vec::with_capacity(poly.len() + 1);
        for k in 0..poly.len() {
            let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        poly = out;
        if poly.len() < 3 {
            return 0.0;
        }
    }
    signed_area(&poly).abs() / aa.min(ab)
}

/// Whether `p` lies inside the convex quadrilateral `q` (corners in order, either sense).
pub fn inside_convex(q: &[Point; 4], p: Point) -> bool {
    let side = |a: Point, b: Point| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    let s = [0, 1, 2, 3].map(|i| side(q[i], q[(i + 1) % 4]));
    s.iter().all(|&v| v > 0.0) || s.iter().all(|&v| v < 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit squares shifted by half a side share half; one inside a larger one shares
    /// all of the smaller; apart, nothing; either corner order.
    #[test]
    fn overlap_of_squares() {
        let sq = |x: f64, y: f64, s: f64| [[x, y], [x + s, y], [x + s, y + s], [x, y + s]];
        assert!((overlap_share(&sq(0.0, 0.0, 1.0), &sq(0.5, 0.0, 1.0)) - 0.5).abs() < 1e-12);
        assert!((overlap_share(&sq(0.2, 0.2, 0.5), &sq(0.0, 0.0, 2.0)) - 1.0).abs() < 1e-12);
        assert_eq!(overlap_share(&sq(0.0, 0.0, 1.0), &sq(3.0, 0.0, 1.0)), 0.0);
        let mut rev = sq(0.5, 0.5, 1.0);
        rev.reverse();
        assert!((overlap_share(&sq(0.0, 0.0, 1.0), &rev) - 0.25).abs() < 1e-12);
        let g = grown(&sq(0.0, 0.0, 2.0), 1.0, 2f64.sqrt());
        assert!((g[0][0] + 1.0).abs() < 1e-12 && (g[2][1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn outline_checks() {
        let sq = target_corners(100, 80);
        assert!(outline_problem(&sq, 12.0).is_none());
        let folded = [sq[0], sq[2], sq[1], sq[3]];
        assert_eq!(
            outline_problem(&folded, 12.0),
            Some(OutlineProblem::NotConvex)
        );
        let mirrored = [sq[1], sq[0], sq[3], sq[2]];
        assert_eq!(
            outline_problem(&mirrored, 12.0),
            Some(OutlineProblem::NotConvex)
        );
        let sliver = [[0.0, 0.0], [100.0, 0.0], [100.0, 5.0], [95.0, 3.0]];
        assert!(matches!(
            outline_problem(&sliver, 12.0),
            Some(OutlineProblem::SharpCorner { .. })
        ));
        assert!(signed_area(&sq) > 0.0);
    }
}
