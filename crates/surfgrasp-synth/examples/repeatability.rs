//! Detector repeatability on the Oxford sequences (img1 against img2 and img3), for this
//! crate's SURF and, optionally, for keypoints another detector wrote as CSV (the peers'
//! `peer_features.py --out DIR/<seq>_img<N>.csv`), scored by the same code.
//!
//!     cargo run --release -p surfgrasp-synth --example repeatability -- [--threshold T] [--csv-dir DIR]

use std::path::{Path, PathBuf};

use surfgrasp_synth::dataset;
use surfgrasp_synth::eval::homography_file::read_homography;
use surfgrasp_synth::eval::repeatability::{repeatability, surf_regions, Region};

fn csv_regions(path: &Path) -> Vec<Region> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('x'))
        .map(|l| {
            let v: Vec<f64> = l.split(',').take(3).map(|t| t.parse().unwrap()).collect();
            Region {
                x: v[0],
                y: v[1],
                scale: v[2],
            }
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .map(|i| args[i + 1].clone())
    };
    let threshold: f32 = flag("--threshold")
        .map(|t| t.parse().unwrap())
        .unwrap_or(surfgrasp_surf::SurfParams::default().threshold);
    let csv_dir = flag("--csv-dir").map(PathBuf::from);
    let root = dataset::data_dir()
        .expect("shared data not found (set SURFGRASP_DATA)")
        .join("oxford");
    let params = surfgrasp_surf::SurfParams {
        threshold,
        ..Default::default()
    };
    println!(
        "sequence pair   surfgrasp(threshold {threshold}): n1 n2 corr rep{}",
        if csv_dir.is_some() {
            "   | csv: n1 n2 corr rep"
        } else {
            ""
        }
    );
    for seq in ["graf", "boat", "bikes", "leuven"] {
        let detect =
            |i: usize| surf_regions(&root.join(seq).join(format!("img{i}.png")), &params).unwrap();
        let (r1, s1) = detect(1);
        for n in [2, 3] {
            let h = read_homography(&root.join(seq).join(format!("H1to{n}p"))).unwrap();
            let (rn, sn) = detect(n);
            let ours = repeatability(&r1, &rn, &h, s1, sn);
            let mut line = format!(
                "{seq:7} 1-{n}        {:5} {:5} {:5} {:.3}",
                ours.n1, ours.n2, ours.correspondences, ours.repeatability
            );
            if let Some(d) = &csv_dir {
                let c1 = csv_regions(&d.join(format!("{seq}_img1.csv")));
                let cn = csv_regions(&d.join(format!("{seq}_img{n}.csv")));
                let theirs = repeatability(&c1, &cn, &h, s1, sn);
                line += &format!(
                    "   | {:5} {:5} {:5} {:.3}",
                    theirs.n1, theirs.n2, theirs.correspondences, theirs.repeatability
                );
            }
            println!("{line}");
        }
    }
}
