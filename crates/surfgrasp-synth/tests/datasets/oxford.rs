//! Detector repeatability on the Oxford affine benchmark (real photographs with ground-truth
//! homographies), computed the standard way (see `surfgrasp_synth::eval::repeatability`).

use surfgrasp_synth::dataset;
use surfgrasp_synth::eval::homography_file::read_homography;
use surfgrasp_synth::eval::repeatability::{repeatability, surf_regions};

/// Floors per (sequence, image): OpenCV 5.1's SURF (hessianThreshold 400, 4 octaves, 2 octave
/// layers), scored by this same code on these images, reached 0.66 / 0.52 (graf 1-2 / 1-3),
/// 0.71 / 0.69 (boat), 0.87 / 0.86 (bikes), 0.82 / 0.81 (leuven). Each floor is about 0.08
/// below OpenCV's figure: a detector clearly worse than OpenCV's fails.
const FLOORS: [(&str, [f64; 2]); 4] = [
    ("graf", [0.58, 0.44]),
    ("boat", [0.62, 0.60]),
    ("bikes", [0.79, 0.78]),
    ("leuven", [0.74, 0.73]),
];

#[test]
fn repeatability_on_oxford_sequences() {
    let Some(root) = dataset::require("oxford") else {
        return;
    };
    // Threshold 400 keeps a few thousand points per image (the scoring is quadratic).
    let params = surfgrasp_surf::SurfParams {
        threshold: 400.0,
        ..Default::default()
    };
    let mut failures = Vec::new();
    for (seq, floors) in FLOORS {
        let detect =
            |i: usize| surf_regions(&root.join(seq).join(format!("img{i}.png")), &params).unwrap();
        let (r1, s1) = detect(1);
        for (k, n) in [2usize, 3].into_iter().enumerate() {
            let h = read_homography(&root.join(seq).join(format!("H1to{n}p"))).unwrap();
            let (rn, sn) = detect(n);
            let rep = repeatability(&r1, &rn, &h, s1, sn);
            eprintln!(
                "{seq} 1-{n}: {} of min({}, {}) regions repeat: {:.3} (floor {})",
                rep.correspondences, rep.n1, rep.n2, rep.repeatability, floors[k]
            );
            if rep.repeatability < floors[k] {
                failures.push(format!(
                    "{seq} 1-{n}: {:.3} < {}",
                    rep.repeatability, floors[k]
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
