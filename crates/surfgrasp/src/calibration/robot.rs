//! The camera-to-robot transform from point pairs: the target's position from `locate` and the
//! same point measured in the robot frame (touched with the gripper, say). A rigid fit
//! `robot = R cam + t` (Kabsch/Umeyama without scale) inside RANSAC, so that a mistyped pair is
//! flagged as an outlier instead of spoiling the fit, with the per-pair residuals; and a check
//! for frames of opposite handedness, which no rotation can map onto each other.

use std::path::Path;

use nalgebra::Vector3;

use crate::error::{Error, Result};
use crate::geometry::rigid::{kabsch, orthogonal_fit, scatter_eigenvalues, spans_plane};
use crate::geometry::{Rigid, RigidExt};
use crate::util::Rng;

/// The outcome of a fit.
#[derive(Clone, Debug)]
pub struct RobotFit {
    /// The transform (always a proper rotation), fitted to the inliers.
    pub transform: Rigid,
    /// Indices (into the pairs) of inliers and outliers.
    pub inliers: Vec<usize>,
    pub outliers: Vec<usize>,
    /// `|R cam_i + t - robot_i|` for every pair, metres.
    pub residuals_m: Vec<f64>,
    /// RMS and maximum residual over the inliers, metres.
    pub rms_m: f64,
    pub max_m: f64,
    /// The pairs are fitted far better by a reflection than by any rotation: the two frames
    /// have opposite handedness (an axis is flipped in one of them).
    pub reflection_needed: bool,
    /// RMS of the best reflection over all pairs, metres (for the message).
    pub reflection_rms_m: f64,
    /// The camera points lie (nearly) in one plane: a mirror image then also fits by a
    /// rotation, so the frames' handedness could not be checked.
    pub coplanar: bool,
    /// No rigid transform explains the pairs (fewer than half agree within the threshold, or
    /// the inliers' RMS exceeds it): the fit must not be used.
    pub unusable: Option<String>,
}

/// One pair: camera-frame point, robot-frame point.
pub type Pair = (Vector3<f64>, Vector3<f64>);

/// Most pairs a `pairs.csv` may hold (**10,000**). Points touched with a gripper number tens,
/// a robot moving a target through its workspace hundreds; the fit costs about 4,000
/// residuals per pair (its RANSAC trials), so this bounds a file's cost to seconds.
pub const MAX_PAIRS: usize = 10_000;

/// Reads `pairs.csv`: a header row, then `cam_x,cam_y,cam_z,robot_x,robot_y,robot_z` in
/// metres. Returns the pairs and their line numbers; errors name the file, the line (1 = the
/// header) and the column. A UTF-8 byte-order mark (spreadsheets write one) is skipped.
pub fn read_pairs(path: &Path) -> Result<(Vec<Pair>, Vec<usize>)> {
    let text = crate::limits::read_text(path, crate::limits::FileKind::Text)?;
    parse_pairs(&text, path)
}

/// Parses the text of a `pairs.csv` (see [`read_pairs`]); `path` names the file in errors.
pub fn parse_pairs(text: &str, path: &Path) -> Result<(Vec<Pair>, Vec<usize>)> {
    let f = path.display().to_string();
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(Error::file(
            &f,
            "empty file (expected a header row and pairs)",
        ));
    };
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_lowercase()).collect();
    let want = ["cam_x", "cam_y", "cam_z", "robot_x", "robot_y", "robot_z"];
    let idx: Vec<usize> = want
        .iter()
        .map(|w| {
            cols.iter().position(|c| c == w).ok_or_else(|| {
                Error::file(
                    &f,
                    format!("the header has no column {w} (need {})", want.join(",")),
                )
            })
        })
        .collect::<Result<_>>()?;
    let (mut out, mut rows) = (Vec::new(), Vec::new());
    for (n, line) in lines {
        if out.len() == MAX_PAIRS {
            return Err(Error::Line {
                file: f.to_string(),
                line: n + 1,
                problem: format!("more than {MAX_PAIRS} pairs: refused"),
            });
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut v = [0.0; 6];
        for (k, &i) in idx.iter().enumerate() {
            let cell = cells.get(i).ok_or_else(|| Error::Line {
                file: f.to_string(),
                line: n + 1,
                problem: format!("no value for {}", want[k]),
            })?;
            v[k] = cell
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| Error::Line {
                    file: f.to_string(),
                    line: n + 1,
                    problem: format!("{} = {cell:?} is not a finite number", want[k]),
                })?;
        }
        out.push((
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        ));
        rows.push(n + 1);
    }
    Ok((out, rows))
}

/// The indices below `n` that are not in `chosen`, in order (one pass over a mask: the
/// pairs may number thousands).
fn others(chosen: &[usize], n: usize) -> Vec<usize> {
    let mut taken = vec![false; n];
    for &i in chosen {
        taken[i] = true;
    }
    (0..n).filter(|&i| !taken[i]).collect()
}

/// RMS residual of the best orthogonal map (rotation or reflection) `b ~ Q a + t`.
fn orthogonal_fit_rms(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    let Some((q, t, _)) = orthogonal_fit(a, b, false) else {
        return f64::INFINITY;
    };
    let n = a.len() as f64;
    (a.iter()
        .zip(b)
        .map(|(p, r)| (q * p + t - r).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Fits `robot = R cam + t` to the pairs; `threshold_m` is the RANSAC inlier distance.
pub fn fit(pairs: &[(Vector3<f64>, Vector3<f64>)], threshold_m: f64) -> Result<RobotFit> {
    let n = pairs.len();
    let fails = |problem: String| Error::Calibration { problem };
    if n < 3 {
        return Err(fails(format!(
            "{n} pairs: at least 3 non-collinear pairs are needed"
        )));
    }
    let (cam, rob): (Vec<_>, Vec<_>) = pairs.iter().cloned().unzip();
    if !spans_plane(&cam) || !spans_plane(&rob) {
        return Err(fails(
            "the pairs are collinear: the rotation about their line is undetermined".into(),
        ));
    }
    let residual = |t: &Rigid, i: usize| (t.apply(&cam[i]) - rob[i]).norm();
    // Exhaustive over triples when few (deterministic and complete), sampled otherwise.
    let mut triples = Vec::new();
    if n <= 30 {
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    triples.push([i, j, k]);
                }
            }
        }
    } else {
        let mut rng = Rng::new(7);
        for _ in 0..4000 {
            triples.push([rng.below(n), rng.below(n), rng.below(n)]);
        }
    }
    let mut best: Vec<usize> = Vec::new();
    let mut best_rss = f64::INFINITY;
    for [i, j, k] in triples {
        if i == j || j == k || i == k {
            continue;
        }
        let Some(p) = kabsch(&[cam[i], cam[j], cam[k]], &[rob[i], rob[j], rob[k]]) else {
            continue;
        };
        let t = p;
        let inl: Vec<usize> = (0..n).filter(|&q| residual(&t, q) < threshold_m).collect();
        let rss: f64 = inl.iter().map(|&q| residual(&t, q).powi(2)).sum();
        if inl.len() > best.len() || (inl.len() == best.len() && rss < best_rss) {
            best = inl;
            best_rss = rss;
        }
    }
    let reflection_rms_m = orthogonal_fit_rms(&cam, &rob);
    // No rotation explains even three pairs within the threshold, or fewer than half: judge
    // the whole set, and say whether a reflection would have.
    let use_all = best.len() < 3 || best.len() * 2 < n;
    let best_len = best.len();
    let inliers: Vec<usize> = if use_all { (0..n).collect() } else { best };
    let sel_c: Vec<_> = inliers.iter().map(|&i| cam[i]).collect();
    let sel_r: Vec<_> = inliers.iter().map(|&i| rob[i]).collect();
    let transform =
        kabsch(&sel_c, &sel_r).ok_or_else(|| fails("the inlier pairs are degenerate".into()))?;
    let residuals_m: Vec<f64> = (0..n).map(|i| residual(&transform, i)).collect();
    let inl_res: Vec<f64> = inliers.iter().map(|&i| residuals_m[i]).collect();
    let rms_m = (inl_res.iter().map(|r| r * r).sum::<f64>() / inl_res.len() as f64).sqrt();
    let all_rms = (residuals_m.iter().map(|r| r * r).sum::<f64>() / n as f64).sqrt();
    let reflection_needed = all_rms > 3.0 * threshold_m && reflection_rms_m < 0.25 * all_rms;
    let (sc, sr) = (scatter_eigenvalues(&cam), scatter_eigenvalues(&rob));
    let coplanar = sc[0] <= 1e-4 * sc[2];
    let scale = ((sr[2] + sr[1]) / (sc[2] + sc[1]).max(1e-300)).sqrt();
    let unusable = if use_all && !reflection_needed {
        Some(if !(0.2..=5.0).contains(&scale) {
            format!(
                "no rigid transform fits: the robot points spread {scale:.0}x as far as the camera points (different units? both must be metres)"
            )
        } else {
            format!(
                "no rigid transform fits: at most {} of {n} pairs agree within {:.1} mm (RMS over all pairs {:.1} mm)",
                best_len, threshold_m * 1e3, all_rms * 1e3
            )
        })
    } else if rms_m > threshold_m {
        Some(format!(
            "the inliers' RMS {:.1} mm exceeds the threshold {:.1} mm",
            rms_m * 1e3,
            threshold_m * 1e3
        ))
    } else {
        None
    };
    Ok(RobotFit {
        coplanar,
        unusable,
        outliers: others(&inliers, n),
        max_m: inl_res.iter().copied().fold(0.0, f64::max),
        transform,
        inliers,
        residuals_m,
        rms_m,
        reflection_needed,
        reflection_rms_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rigid;
    use crate::geometry::rotation::from_rpy;

    fn truth() -> Rigid {
        rigid(from_rpy(0.4, -0.2, 2.1), Vector3::new(0.379, 0.035, -0.325))
    }

    /// Pairs over a work volume, with noise of about `noise` metres per axis and, optionally,
    /// two gross outliers (rows 3 and 8 mistyped by 5 cm and 12 cm).
    fn pairs(noise: f64, outliers: bool) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let t = truth();
        let mut rng = Rng::new(3);
        (0..15)
            .map(|i| {
                let c = Vector3::new(
                    rng.range(-0.15, 0.15),
                    rng.range(-0.1, 0.1),
                    rng.range(0.3, 0.7),
                );
                let mut r = t.apply(&c)
                    + Vector3::new(
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                        rng.range(-1.0, 1.0),
                    ) * noise
                        * 3f64.sqrt();
                if outliers && i == 3 {
                    r.x += 0.05;
                }
                if outliers && i == 8 {
                    r.z -= 0.12;
                }
                let _ = i;
                (c, r)
            })
            .collect()
    }

    #[test]
    fn known_transform_with_noise_and_two_outliers() {
        let f = fit(&pairs(0.001, true), 0.005).unwrap();
        assert_eq!(f.outliers, vec![3, 8]);
        let t = truth();
        let ang = crate::geometry::rotation::rotation_error_deg(&f.transform.rotation, &t.rotation);
        let dt = (f.transform.translation.vector - t.translation.vector).norm();
        assert!(ang < 0.3 && dt < 0.002, "{ang} deg, {dt} m");
        assert!(!f.reflection_needed);
        assert!(f.rms_m < 0.003);
    }

    #[test]
    fn mirrored_frames_need_a_reflection() {
        // The robot frame with its y axis flipped: no rotation maps one onto the other.
        let p: Vec<_> = pairs(0.0005, false)
            .into_iter()
            .map(|(c, r)| (c, Vector3::new(r.x, -r.y, r.z)))
            .collect();
        let f = fit(&p, 0.005).unwrap();
        assert!(
            f.reflection_needed,
            "rms {} vs reflection {}",
            f.rms_m, f.reflection_rms_m
        );
        assert!(f.transform.rotation.matrix().determinant() > 0.0);
    }

    #[test]
    fn degenerate_pairs_are_rejected() {
        let e = fit(&pairs(0.0, false)[..2], 0.005).unwrap_err();
        assert!(matches!(e, Error::Calibration { .. }), "{e}");
        assert!(e.to_string().contains("at least 3"), "{e}");
        let line: Vec<_> = (0..5)
            .map(|i| {
                (
                    Vector3::new(i as f64 * 0.1, 0.0, 0.5),
                    Vector3::new(0.0, i as f64 * 0.1, 0.0),
                )
            })
            .collect();
        assert!(fit(&line, 0.005)
            .unwrap_err()
            .to_string()
            .contains("collinear"));
    }

    /// A file of more than [`MAX_PAIRS`] pairs is refused at the first pair over, naming the
    /// file and line; one of exactly that many is read, and its outliers are the pairs
    /// outside the fit (the three mistyped ones).
    #[test]
    fn a_pairs_file_is_held_to_its_most_pairs() {
        let t = truth();
        let mut text = String::from("cam_x,cam_y,cam_z,robot_x,robot_y,robot_z\n");
        for i in 0..MAX_PAIRS {
            let c = Vector3::new(
                (i % 7) as f64 * 0.05,
                (i % 11) as f64 * 0.03,
                0.4 + (i % 5) as f64 * 0.02,
            );
            let mut r = t.apply(&c);
            if i % 4000 == 17 {
                r.x += 0.05;
            }
            text += &format!("{},{},{},{},{},{}\n", c.x, c.y, c.z, r.x, r.y, r.z);
        }
        let path = Path::new("pairs.csv");
        let (pairs, rows) = parse_pairs(&text, path).unwrap();
        assert_eq!(
            (pairs.len(), rows[MAX_PAIRS - 1]),
            (MAX_PAIRS, MAX_PAIRS + 1)
        );
        let f = fit(&pairs, 0.005).unwrap();
        assert_eq!(f.outliers, [17, 4017, 8017]);
        assert_eq!(f.inliers.len(), MAX_PAIRS - 3);
        text += "0,0,0.5,0,0,0\n";
        let e = parse_pairs(&text, path).unwrap_err().to_string();
        let line = format!("{}", MAX_PAIRS + 2);
        assert!(
            e.contains("pairs.csv") && e.contains(&line) && e.contains("more than"),
            "{e}"
        );
    }
}
