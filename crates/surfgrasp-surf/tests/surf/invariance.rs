//! Rotation invariance of orientation and descriptor, and determinism across thread counts.

use std::f64::consts::PI;

use surfgrasp_surf::{detect_and_describe, Features, SurfParams};

use crate::common::{descriptor_bits, texture, to_u8};

/// `out(p') = in(R^-1 (p' - c) + c)`: rotation by `alpha` about the image centre (x right,
/// y down), bilinear.
fn rotate(img: &[f64], w: usize, h: usize, alpha: f64) -> Vec<f64> {
    let (c, s) = (alpha.cos(), alpha.sin());
    let (cx, cy) = ((w - 1) as f64 / 2.0, (h - 1) as f64 / 2.0);
    let mut out = vec![128.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            let (sx, sy) = (c * dx + s * dy + cx, -s * dx + c * dy + cy);
            if sx < 0.0 || sy < 0.0 || sx >= (w - 1) as f64 || sy >= (h - 1) as f64 {
                continue;
            }
            let (x0, y0) = (sx.floor() as usize, sy.floor() as usize);
            let (fx, fy) = (sx - x0 as f64, sy - y0 as f64);
            let p = |xx: usize, yy: usize| img[yy * w + xx];
            out[y * w + x] = (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x0 + 1, y0))
                + fy * ((1.0 - fx) * p(x0, y0 + 1) + fx * p(x0 + 1, y0 + 1));
        }
    }
    out
}

fn dist(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q) * (p - q))
        .sum::<f32>()
        .sqrt()
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Pairs the keypoints of `a` and `b` that correspond under `map` (position within 1.5 px,
/// scale within 15 %), then checks that their descriptors are far closer than those of
/// non-corresponding pairs and that orientations differ by `alpha`.
fn check_correspondence(
    a: &Features,
    b: &Features,
    map: impl Fn(f64, f64) -> (f64, f64),
    alpha: f64,
    what: &str,
) {
    let mut same = Vec::new();
    let mut other = Vec::new();
    let mut ori_err = Vec::new();
    for (i, ka) in a.keypoints.iter().enumerate() {
        let (mx, my) = map(ka.x as f64, ka.y as f64);
        let found = b.keypoints.iter().enumerate().find(|(_, kb)| {
            (kb.x as f64 - mx).hypot(kb.y as f64 - my) < 1.5
                && (kb.scale / ka.scale - 1.0).abs() < 0.15
        });
        if let Some((j, kb)) = found {
            same.push(dist(a.descriptor(i), b.descriptor(j)) as f64);
            ori_err.push(
                angle_diff(kb.orientation as f64, ka.orientation as f64 + alpha).to_degrees(),
            );
            // A non-corresponding partner: a point far away in b.
            let k = (j * 7919 + 13) % b.len();
            if (b.keypoints[k].x as f64 - mx).hypot(b.keypoints[k].y as f64 - my) > 20.0 {
                other.push(dist(a.descriptor(i), b.descriptor(k)) as f64);
            }
        }
    }
    assert!(
        same.len() >= 50,
        "{what}: only {} corresponding points",
        same.len()
    );
    let (ms, mo, mori) = (
        median(same.clone()),
        median(other.clone()),
        median(ori_err.clone()),
    );
    let within_10 = ori_err.iter().filter(|&&e| e < 10.0).count() as f64 / ori_err.len() as f64;
    eprintln!(
        "{what}: {} pairs of {}/{}; descriptor distance median {ms:.3} corresponding vs {mo:.3} other; \
         orientation error median {mori:.2} deg, {:.0} % within 10 deg",
        same.len(),
        a.len(),
        b.len(),
        100.0 * within_10
    );
    assert!(ms < 0.3 * mo, "{what}: corresponding {ms} vs other {mo}");
    // Axis-aligned Haar wavelets on a rotated, resampled image do not rotate exactly, and the
    // texture's round blobs have no strong orientation: a few degrees of median error is what
    // SURF's orientation gives; a wrong convention would give errors near 2 * alpha.
    assert!(mori < 6.0, "{what}: orientation error {mori} deg");
    assert!(within_10 > 0.6, "{what}: {within_10}");
}

#[test]
fn rotation_by_90_degrees() {
    let (w, h) = (320usize, 240usize);
    let img = texture(w, h, 99);
    let a8 = to_u8(&img);
    // B(x', y') = A(y', H-1-x'), a W x H image turned into H x W.
    let mut b8 = vec![0u8; w * h];
    for yp in 0..w {
        for xp in 0..h {
            b8[yp * h + xp] = a8[(h - 1 - xp) * w + yp];
        }
    }
    let p = SurfParams::default();
    let fa = detect_and_describe(w, h, &a8, &p, None).unwrap();
    let fb = detect_and_describe(h, w, &b8, &p, None).unwrap();
    check_correspondence(
        &fa,
        &fb,
        |x, y| ((h - 1) as f64 - y, x),
        PI / 2.0,
        "90 degrees",
    );
}

#[test]
fn rotation_by_arbitrary_angles() {
    let (w, h) = (360usize, 360usize);
    let img = texture(w, h, 7);
    let a8 = to_u8(&img);
    let p = SurfParams::default();
    let fa = detect_and_describe(w, h, &a8, &p, None).unwrap();
    let c = (w - 1) as f64 / 2.0;
    for &deg in &[37.0f64, 151.0, -100.0] {
        let alpha = deg.to_radians();
        let b8 = to_u8(&rotate(&img, w, h, alpha));
        let fb = detect_and_describe(w, h, &b8, &p, None).unwrap();
        // Keep only points of a whose whole neighbourhood survives the rotation.
        let map = |x: f64, y: f64| {
            let (dx, dy) = (x - c, y - c);
            (
                alpha.cos() * dx - alpha.sin() * dy + c,
                alpha.sin() * dx + alpha.cos() * dy + c,
            )
        };
        let inner = Features {
            keypoints: Vec::new(),
            descriptor_len: fa.descriptor_len,
            descriptors: Vec::new(),
        };
        let mut inner = inner;
        for (i, k) in fa.keypoints.iter().enumerate() {
            if (k.x as f64 - c).hypot(k.y as f64 - c) + 15.0 * (k.scale as f64) < c {
                inner.keypoints.push(*k);
                inner.descriptors.extend_from_slice(fa.descriptor(i));
            }
        }
        check_correspondence(&inner, &fb, map, alpha, &format!("{deg} degrees"));
    }
}

#[test]
fn same_output_at_one_and_two_threads() {
    let (w, h) = (400usize, 300usize);
    let a8 = to_u8(&texture(w, h, 3));
    for p in [
        SurfParams::default(),
        SurfParams {
            upright: true,
            extended: true,
            threshold: 50.0,
            ..SurfParams::default()
        },
    ] {
        let run = |n: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| detect_and_describe(w, h, &a8, &p, None).unwrap())
        };
        let (one, two) = (run(1), run(2));
        assert!(!one.is_empty());
        assert_eq!(one, two);
        assert_eq!(descriptor_bits(&one), descriptor_bits(&two));
    }
}

/// `detect` keeps response grids on its thread for the next call: calls on images of other
/// sizes in between (smaller, then larger, so that kept grids are both too long and too
/// short) change nothing, bit for bit, against a thread that never ran it before.
#[test]
fn earlier_calls_on_the_thread_change_nothing() {
    let (w, h) = (320usize, 240usize);
    let img = to_u8(&texture(w, h, 5));
    let p = SurfParams::default();
    let fresh = std::thread::spawn({
        let (img, p) = (img.clone(), p.clone());
        move || detect_and_describe(w, h, &img, &p, None).unwrap()
    })
    .join()
    .unwrap();
    let small = to_u8(&texture(97, 71, 6));
    let large = to_u8(&texture(500, 380, 7));
    detect_and_describe(97, 71, &small, &p, None).unwrap();
    detect_and_describe(500, 380, &large, &p, None).unwrap();
    let again = detect_and_describe(w, h, &img, &p, None).unwrap();
    assert!(!fresh.is_empty());
    assert_eq!(fresh, again);
    assert_eq!(descriptor_bits(&fresh), descriptor_bits(&again));
}

/// `detect` takes each octave's first two layers from the previous octave (every second
/// sample of the layers of the same filter size) instead of filtering again. Its keypoints
/// equal, bit for bit, those of every layer filtered from the integral image, searched octave
/// by octave in windows of three: for 4 and 5 layers per octave (which share different
/// layers), sampling steps 1 and 2, and odd image sides.
#[test]
fn shared_layers_give_the_keypoints_of_layers_filtered_afresh() {
    use surfgrasp_surf::extrema::find_maxima;
    use surfgrasp_surf::hessian::{filter_size, hessian_at, ResponseLayer};
    let (w, h) = (301usize, 257usize);
    let img = to_u8(&texture(w, h, 9));
    let ii = surfgrasp_surf::IntegralImage::new(w, h, &img).unwrap();
    for (layers, initial_step) in [(4usize, 1usize), (5, 1), (4, 2)] {
        let p = SurfParams {
            layers,
            initial_step,
            octaves: 4,
            ..SurfParams::default()
        };
        let mut want: Vec<[u32; 4]> = Vec::new();
        for o in 0..p.octaves {
            if filter_size(o, 2) > w.min(h) {
                break;
            }
            let grids: Vec<ResponseLayer> = (0..layers)
                .map(|l| ResponseLayer::compute(&ii, filter_size(o, l), initial_step << o))
                .collect();
            for t in grids.windows(3) {
                for e in find_maxima(&t[0], &t[1], &t[2], p.threshold, p.max_interpolation_offset) {
                    if hessian_at(&ii, e.sample_size, e.sample_x, e.sample_y).is_some() {
                        let scale = 1.2 * e.size / 9.0;
                        want.push([e.x, e.y, scale, e.response].map(f32::to_bits));
                    }
                }
            }
        }
        let mut got: Vec<[u32; 4]> = surfgrasp_surf::detect(&ii, &p, None)
            .unwrap()
            .iter()
            .map(|k| [k.x, k.y, k.scale, k.response].map(f32::to_bits))
            .collect();
        assert!(got.len() > 50, "{} keypoints", got.len());
        want.sort_unstable();
        got.sort_unstable();
        assert_eq!(got, want, "{layers} layers, step {initial_step}");
    }
}
