//! Recognition: synthetic scenes with known homographies, OpenCV's box pair, the Oxford
//! sequences against their ground truth and against OpenCV's SIFT, and scenes without the
//! target.

use surfgrasp::detection::{detect_target, match_model, verify, DetectParams, PlainFirst};
use surfgrasp::homography::Homography;
use surfgrasp::matching::match_first_features;
use surfgrasp::model::TargetModel;
use surfgrasp::{features, image_io, GrayImage};
use surfgrasp_surf::SurfParams;
use surfgrasp_synth::dataset;
use surfgrasp_synth::eval::homography_file::read_homography;
use surfgrasp_synth::eval::mapping_error::mean_mapping_error;
use surfgrasp_synth::texture::texture_f32;
use surfgrasp_synth::warp::{paste, Plane};

use crate::common::fixture_json;

fn model_of(img: &GrayImage) -> TargetModel {
    TargetModel::build(img, &SurfParams::default(), "target").unwrap()
}

fn scene_features(img: &GrayImage) -> surfgrasp_surf::Features {
    features::extract(img, &SurfParams::default(), None)
        .unwrap()
        .0
}

/// Target and scene sizes of the synthetic views: `(tw, th, sw, sh)`.
const SYNTHETIC: (usize, usize, usize, usize) = (240, 180, 640, 480);

/// The synthetic views' textured target and cluttered background (at [`SYNTHETIC`]'s sizes),
/// and the target's model.
fn synthetic_target() -> (Vec<f32>, Vec<f32>, TargetModel) {
    let (tw, th, sw, sh) = SYNTHETIC;
    let target = texture_f32(tw, th, 11);
    let background = texture_f32(sw, sh, 12);
    let timg =
        GrayImage::from_u8(tw, th, target.iter().map(|v| v.round() as u8).collect()).unwrap();
    let model = model_of(&timg);
    (target, background, model)
}

/// The target's pixels (`w x h`) pasted into the background's under `h`, supersampled 3x.
fn pasted(
    (target, tw, th): (&[f32], usize, usize),
    (background, sw, sh): (&[f32], usize, usize),
    h: &Homography,
) -> GrayImage {
    let pixels = paste(
        Plane {
            width: tw,
            height: th,
            pixels: target,
        },
        Plane {
            width: sw,
            height: sh,
            pixels: background,
        },
        h,
        3,
    );
    GrayImage::from_u8(sw, sh, pixels).unwrap()
}

/// How a planar target is seen: scaled by `s`, turned in-plane by `rot`, then tilted by
/// `tilt` about the axis at angle `axis` (in the image plane), in perspective by a camera of
/// focal length `f` pixels at the distance where the unscaled target appears at scale `s`.
struct View {
    s: f64,
    rot: f64,
    tilt: f64,
    axis: f64,
    f: f64,
}

/// Target -> scene homography of a target of size `tw x th` centred in a `sw x sh` scene,
/// seen as `v` says.
fn view((tw, th): (usize, usize), (sw, sh): (usize, usize), v: View) -> Homography {
    let View {
        s,
        rot,
        tilt,
        axis,
        f,
    } = v;
    use nalgebra::{Matrix3, Rotation3, Vector3};
    let to_centre = Matrix3::new(
        1.0,
        0.0,
        -((tw as f64) - 1.0) / 2.0,
        0.0,
        1.0,
        -((th as f64) - 1.0) / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let spin = Matrix3::new(
        rot.cos(),
        -rot.sin(),
        0.0,
        rot.sin(),
        rot.cos(),
        0.0,
        0.0,
        0.0,
        1.0,
    );
    // Plane z = 0 in target units, rotated by `tilt` about the in-plane axis, placed at depth
    // d = f / s: image = K [r1 r2 t] (x, y, 1).
    let r = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(axis.cos(), axis.sin(), 0.0)),
        tilt,
    );
    let d = f / s;
    let m = r.matrix();
    let k = Matrix3::new(
        f,
        0.0,
        ((sw as f64) - 1.0) / 2.0,
        0.0,
        f,
        ((sh as f64) - 1.0) / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let rt = Matrix3::new(
        m[(0, 0)],
        m[(0, 1)],
        0.0,
        m[(1, 0)],
        m[(1, 1)],
        0.0,
        m[(2, 0)],
        m[(2, 1)],
        d,
    );
    Homography::new(k * rt * spin * to_centre)
}

/// A textured target pasted into a cluttered background under known homographies covering a
/// full turn in 30-degree steps, scales 0.5-2 and out-of-plane tilts up to 50 degrees: the
/// estimated centre is within 1 px of the true image of the target's centre every time. (At 60
/// degrees this 240x180 target keeps only 4-5 consistent matches: SURF is not affine
/// invariant; the target model's simulated tilted views extend its range, docs/method.md.)
#[test]
fn synthetic_views_full_rotation_scale_and_tilt() {
    let (tw, th, sw, sh) = SYNTHETIC;
    let (target, background, model) = synthetic_target();
    let mut cases = Vec::new();
    for k in 0..12 {
        cases.push((1.0, (k as f64 * 30.0 + 7.0).to_radians(), 0.0, 0.0));
    }
    for &s in &[0.5, 0.7, 1.4, 2.0] {
        cases.push((s, 0.4, 0.0, 0.0));
    }
    for &(s, tilt, axis, rot) in &[
        (1.0, 20.0f64, 0.0f64, 0.0f64),
        (1.0, 40.0, 90.0, 1.0),
        (1.0, 50.0, 30.0, 2.5),
        (0.7, 50.0, 120.0, -2.0),
    ] {
        cases.push((s, rot, tilt.to_radians(), axis.to_radians()));
    }
    let centre = [(tw as f64 - 1.0) / 2.0, (th as f64 - 1.0) / 2.0];
    let mut worst: f64 = 0.0;
    for (s, rot, tilt, axis) in cases {
        let seen = View {
            s,
            rot,
            tilt,
            axis,
            f: 700.0,
        };
        let h = view((tw, th), (sw, sh), seen);
        let scene = pasted((&target, tw, th), (&background, sw, sh), &h);
        let det = detect_target(&model, &scene_features(&scene), &DetectParams::default());
        let what = format!(
            "scale {s} rotation {:.0} deg tilt {:.0} deg",
            rot.to_degrees(),
            tilt.to_degrees()
        );
        assert!(det.is_found(), "{what}: {:?}", det.miss());
        let (c, t) = (det.center().unwrap(), h.apply(centre).unwrap());
        let e = (c[0] - t[0]).hypot(c[1] - t[1]);
        eprintln!(
            "{what}: {} inliers / {} matches, centre error {e:.3} px",
            det.inliers.len(),
            det.matches.len()
        );
        worst = worst.max(e);
        assert!(e < 1.0, "{what}: centre error {e} px");
    }
    eprintln!("worst centre error {worst:.3} px");
}

/// The first look on the target image's own features alone ([`DetectParams::plain_first`]):
/// its matches are exactly the whole model's matches of those features, the exhaustive
/// search being the reference; a frontal view is located on them alone, a view tilted by 50
/// degrees on the whole model (beyond the first look's 25), both within 1 px of the true
/// centre; held to a floor it cannot reach, or turned off, the detection is the whole
/// model's, exactly. On synthetic views and OpenCV's box pair.
#[test]
fn the_first_look_on_the_image_features() {
    let (tw, th, sw, sh) = SYNTHETIC;
    let (target, background, model) = synthetic_target();
    let plain = model.plain_features.expect("a model with tilted views");
    assert!(plain < model.features.len());
    let p = DetectParams::default();
    let centre = [(tw as f64 - 1.0) / 2.0, (th as f64 - 1.0) / 2.0];
    let mut took_first_look = Vec::new();
    for (s, rot, tilt, axis) in [(1.0, 0.4, 0.0, 0.0), (0.7, -2.0, 50.0f64, 120.0f64)] {
        let h = view(
            (tw, th),
            (sw, sh),
            View {
                s,
                rot,
                tilt: tilt.to_radians(),
                axis: axis.to_radians(),
                f: 700.0,
            },
        );
        let sf = scene_features(&pasted((&target, tw, th), (&background, sw, sh), &h));
        let whole = match_model(&model, &sf, &p.matching);
        let first = match_first_features(&model.features, &sf, &p.matching, plain);
        let want: Vec<_> = whole.iter().filter(|m| m.target < plain).copied().collect();
        assert!(want.len() >= 20, "tilt {tilt}: {} matches", want.len());
        assert_eq!(first, want, "tilt {tilt}");
        let det = detect_target(&model, &sf, &p);
        let (c, t) = (det.center().expect("found"), h.apply(centre).unwrap());
        let e = (c[0] - t[0]).hypot(c[1] - t[1]);
        assert!(e < 1.0, "tilt {tilt}: centre error {e} px");
        let own_only = det.matches.iter().all(|m| m.target < plain);
        took_first_look.push((det.model_features, own_only));
        let unreachable = PlainFirst {
            min_inliers: usize::MAX,
            ..PlainFirst::default()
        };
        for exhaustive in [Some(unreachable), None] {
            let q = DetectParams {
                plain_first: exhaustive.clone(),
                ..p.clone()
            };
            let reference = verify(&model, &sf, whole.clone(), &q);
            assert_eq!(detect_target(&model, &sf, &q), reference, "{exhaustive:?}");
        }
    }
    assert_eq!(
        took_first_look,
        [(plain, true), (model.features.len(), false)],
        "kept on the first look (its matches of the image's own features, out of those alone): \
         the frontal view, not the one at 50 degrees"
    );
    let Some(dir) = dataset::require("opencv-box") else {
        return;
    };
    let t = image_io::load_gray(dir.join("box.png")).unwrap();
    let s = image_io::load_gray(dir.join("box_in_scene.png")).unwrap();
    let (model, sf) = (model_of(&t), scene_features(&s));
    let plain = model.plain_features.expect("a model with tilted views");
    let whole = match_model(&model, &sf, &p.matching);
    let want: Vec<_> = whole.iter().filter(|m| m.target < plain).copied().collect();
    assert!(!want.is_empty());
    assert_eq!(
        match_first_features(&model.features, &sf, &p.matching, plain),
        want
    );
}

/// OpenCV's own object/scene pair: the box is found, with a convex outline (the detector
/// refuses any other) whose corners agree with OpenCV's SIFT + findHomography result, run here
/// through ../shared/peers/peer_locate.py (`--method opencv-sift`: 75 inliers), within 3 px.
#[test]
fn opencv_box_pair() {
    let Some(dir) = dataset::require("opencv-box") else {
        return;
    };
    let t = image_io::load_gray(dir.join("box.png")).unwrap();
    let s = image_io::load_gray(dir.join("box_in_scene.png")).unwrap();
    let det = detect_target(&model_of(&t), &scene_features(&s), &DetectParams::default());
    assert!(det.is_found(), "{:?}", det.miss());
    // OpenCV maps (0,0), (w,0), (w,h), (0,h) and (w/2, h/2).
    let opencv = [
        [118.84, 160.92],
        [284.71, 175.13],
        [267.98, 298.63],
        [89.45, 272.62],
    ];
    let (w, h) = (t.width() as f64, t.height() as f64);
    let hm = det.homography().unwrap();
    for (p, q) in [[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]].iter().zip(opencv) {
        let m = hm.apply(*p).unwrap();
        let e = (m[0] - q[0]).hypot(m[1] - q[1]);
        eprintln!("corner {p:?}: ours {m:?}, OpenCV SIFT {q:?}, {e:.2} px apart");
        assert!(e < 3.0);
    }
    let c = hm.apply([w / 2.0, h / 2.0]).unwrap();
    assert!((c[0] - 187.04).hypot(c[1] - 223.90) < 2.0, "{c:?}");
    assert!(det.inliers.len() >= 30, "{}", det.inliers.len());
}

/// img1 -> imgN with the whole img1 as the target. `ACCURATE`: the mean interior mapping
/// error is within 1.5 px of the ground truth. `COMPETITIVE`: also no more than a quarter worse
/// than OpenCV's SIFT + RANSAC on the same pair (its matrices are in
/// fixtures/opencv_sift_oxford.json). graf 1->2 and boat 1->4 are accurate (0.36 and 0.50
/// px) but more than a quarter behind SIFT's 0.25 and 0.35 px; boat 1->6 (4.6 px, SIFT 4.4) and
/// graf 1->5 / 1->6 (SIFT finds 6 and 5 inliers) are not supported; all are printed.
const ACCURATE: &[(&str, &[usize])] = &[
    ("graf", &[2, 3, 4]),
    ("boat", &[2, 3, 4, 5]),
    ("bikes", &[2, 3, 4, 5, 6]),
    ("leuven", &[2, 3, 4, 5, 6]),
];
const NOT_COMPETITIVE: &[(&str, usize)] = &[("graf", 2), ("boat", 4)];

#[test]
fn oxford_homographies_against_ground_truth_and_opencv() {
    let Some(root) = dataset::require("oxford") else {
        return;
    };
    let fixture = fixture_json("opencv_sift_oxford.json");
    let mut failures = Vec::new();
    for seq in ["graf", "boat", "bikes", "leuven"] {
        let img1 = image_io::load_gray(root.join(seq).join("img1.png")).unwrap();
        let model = model_of(&img1);
        for n in 2..=6usize {
            let imgn = image_io::load_gray(root.join(seq).join(format!("img{n}.png"))).unwrap();
            let truth = read_homography(&root.join(seq).join(format!("H1to{n}p"))).unwrap();
            let det = detect_target(&model, &scene_features(&imgn), &DetectParams::default());
            let rows: Vec<[f64; 3]> =
                serde_json::from_value(fixture[format!("{seq}_1to{n}")]["H"].clone()).unwrap();
            let cv = Homography::from_rows([rows[0], rows[1], rows[2]]);
            let sizes = ((img1.width(), img1.height()), (imgn.width(), imgn.height()));
            let theirs = mean_mapping_error(&cv, &truth, sizes.0, sizes.1, 10.0, 0.1).unwrap();
            let ours = det
                .homography()
                .map(|h| mean_mapping_error(&h, &truth, sizes.0, sizes.1, 10.0, 0.1).unwrap());
            eprintln!("{seq} 1->{n}: found {} ({} inliers), mean error ours {:?} px, OpenCV SIFT {theirs:.3} px", det.is_found(), det.inliers.len(), ours.map(|e| (e * 1000.0).round() / 1000.0));
            let accurate = ACCURATE.iter().any(|&(s, ns)| s == seq && ns.contains(&n));
            if !accurate {
                continue;
            }
            let competitive = !NOT_COMPETITIVE.contains(&(seq, n));
            match ours {
                Some(e) if e <= 1.5 && (!competitive || e <= 1.25 * theirs) => {}
                other => failures.push(format!(
                    "{seq} 1->{n}: ours {other:?} vs OpenCV {theirs:.3} ({:?})",
                    det.miss()
                )),
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Scenes that do not contain the target: never found.
#[test]
fn absent_targets_are_not_found() {
    let Some(data) = dataset::data_dir().or_else(|| dataset::require("opencv-box")) else {
        return;
    };
    let load = |p: &str| image_io::load_gray(data.join(p)).unwrap();
    let targets = [
        "opencv-box/box.png",
        "oxford/graf/img1.png",
        "oxford/boat/img1.png",
        "middlebury/2014-Q/Playtable/im0.png",
    ];
    let scenes = [
        "oxford/graf/img1.png",
        "oxford/boat/img1.png",
        "oxford/bikes/img1.png",
        "oxford/leuven/img1.png",
        "middlebury/2014-Q/Adirondack/im0.png",
        "middlebury/2014-Q/Motorcycle/im0.png",
        "middlebury/2003-Q/Cones/imL.png",
        "opencv-stereo-chessboard/left01.jpg",
        "opencv-box/box_in_scene.png",
    ];
    let mut pairs = 0;
    for t in targets {
        let model = model_of(&load(t));
        for s in scenes {
            if s == t || (t == "opencv-box/box.png" && s == "opencv-box/box_in_scene.png") {
                continue;
            }
            let det = detect_target(&model, &scene_features(&load(s)), &DetectParams::default());
            eprintln!(
                "{t} in {s}: found {} ({} matches, {} inliers; {:?})",
                det.is_found(),
                det.matches.len(),
                det.inliers.len(),
                det.miss()
            );
            assert!(!det.is_found(), "false positive: {t} in {s}");
            pairs += 1;
        }
    }
    assert!(pairs >= 30);
}
