//! Detector and descriptor behaviour on images with analytic ground truth.

use surfgrasp_surf::{detect_and_describe, Features, Keypoint, SurfParams};

/// A Gaussian blob `bg + amp * exp(-r^2 / (2 sigma^2))` centred at `(cx, cy)`, rendered at
/// 16 bits so that quantisation does not move its centre.
fn blob(w: usize, h: usize, cx: f64, cy: f64, sigma: f64, dark: bool) -> Vec<u16> {
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 - cx, (i / w) as f64 - cy);
            let g = (-(x * x + y * y) / (2.0 * sigma * sigma)).exp();
            let v = if dark {
                50000.0 - 40000.0 * g
            } else {
                10000.0 + 40000.0 * g
            };
            v.round() as u16
        })
        .collect()
}

fn strongest(f: &Features) -> Keypoint {
    f.keypoints[0]
}

/// erf by Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let p = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let y = 1.0 - p * (-x * x).exp();
    if x < 0.0 {
        -y
    } else {
        y
    }
}

/// Mass of a unit 1-D Gaussian of deviation `s` on `[a, b]`.
fn mass(a: f64, b: f64, s: f64) -> f64 {
    0.5 * (erf(b / (s * std::f64::consts::SQRT_2)) - erf(a / (s * std::f64::consts::SQRT_2)))
}

/// The SURF scale at which a Gaussian blob of deviation `sigma` should be detected, derived in
/// the continuum, independently of the integral image, the sampling grid and the
/// interpolation: the normalised response of Bay's Dxx box filter of (real-valued) size L, with
/// lobes of length l = L/3 on [-3l/2, -l/2], [-l/2, l/2], [l/2, 3l/2] and a perpendicular
/// extent of 2l - 1 pixels, to the blob at its centre is a sum of products of erf terms; the
/// determinant at the centre is its square (Dxy vanishes there by symmetry), so the expected L
/// maximises |Dxx(L)| / (l (2l - 1)). The result is s = 1.2 L / 9 ~ 0.675 sigma: Bay's box
/// filters are wider than the sigma = 1.2 Gaussian they are said to approximate, by a constant
/// factor, as the self-similarity of the filters requires.
fn expected_scale(sigma: f64) -> f64 {
    let response = |size: f64| {
        let l = size / 3.0;
        let across = mass(-(l - 0.5), l - 0.5, sigma);
        let along = mass(-1.5 * l, -0.5 * l, sigma) + mass(0.5 * l, 1.5 * l, sigma)
            - 2.0 * mass(-0.5 * l, 0.5 * l, sigma);
        (along * across / (l * (2.0 * l - 1.0))).abs()
    };
    // Golden-section search on a unimodal function of L.
    let (mut a, mut b) = (6.0f64, 40.0 * sigma);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if response(c) > response(d) {
            b = d;
        } else {
            a = c;
        }
    }
    1.2 * (a + b) / 2.0 / 9.0
}

/// A Gaussian blob of known deviation at a known sub-pixel position is found at that position
/// (within 0.3 px) and at the analytically expected SURF scale (within 10 %), bright or dark,
/// in octaves 1-3 (sampling steps 1, 2, 4 px). In the fourth octave (step 8 px) the quadratic
/// fit is good to about a quarter of a sample, 2 px, and is not claimed here.
#[test]
fn gaussian_blob_position_and_scale() {
    let params = SurfParams {
        threshold: 10.0,
        ..SurfParams::default()
    };
    for &(sigma, cx, cy) in &[
        (3.0, 40.3, 41.7),
        (3.6, 50.55, 49.2),
        (4.5, 60.25, 59.9),
        (6.0, 64.8, 63.35),
        (8.0, 80.4, 79.6),
        (11.0, 100.1, 99.75),
        (16.0, 140.6, 141.3),
    ] {
        let want = expected_scale(sigma);
        for &dark in &[false, true] {
            let n = (cx * 2.0) as usize + 1;
            let img = blob(n, n, cx, cy, sigma, dark);
            let f = detect_and_describe(n, n, &img, &params, None).unwrap();
            assert!(!f.is_empty(), "sigma {sigma}: nothing detected");
            let k = strongest(&f);
            let err = ((k.x as f64 - cx).powi(2) + (k.y as f64 - cy).powi(2)).sqrt();
            let scale_err = (k.scale as f64 - want).abs() / want;
            eprintln!(
                "sigma {sigma} dark {dark}: at ({:.3}, {:.3}) want ({cx}, {cy}), err {err:.3} px, \
                 scale {:.3} want {want:.3} ({:.1} %)",
                k.x,
                k.y,
                k.scale,
                100.0 * scale_err
            );
            assert!(err < 0.3, "sigma {sigma}: position error {err} px");
            assert!(
                scale_err < 0.10,
                "sigma {sigma}: scale {} vs {want}",
                k.scale
            );
            assert_eq!(k.laplacian_sign, if dark { 1 } else { -1 });
        }
    }
    assert!((expected_scale(10.0) / 10.0 - 0.675).abs() < 0.01);
}

#[test]
fn constant_and_tiny_images() {
    let img = vec![128u8; 200 * 150];
    let zero = SurfParams {
        threshold: 0.0,
        ..SurfParams::default()
    };
    let f = detect_and_describe(200, 150, &img, &zero, None).unwrap();
    assert!(f.is_empty());
    let tiny = vec![0u8; 8 * 100];
    assert!(detect_and_describe(8, 100, &tiny, &SurfParams::default(), None).is_err());
    assert!(detect_and_describe(1, 1, &[0u8], &SurfParams::default(), None).is_err());
    let small = vec![0u8; 9 * 9];
    assert!(
        detect_and_describe(9, 9, &small, &SurfParams::default(), None)
            .unwrap()
            .is_empty()
    );
}

/// The mask keeps exactly the unmasked detections that fall on non-zero mask pixels, and the
/// cap keeps the strongest of them.
#[test]
fn mask_and_cap() {
    let (w, h) = (200usize, 160usize);
    let mut img = vec![0u16; w * h];
    for (k, &(cx, cy)) in [(40.0, 40.0), (150.0, 50.0), (60.0, 120.0), (140.0, 110.0)]
        .iter()
        .enumerate()
    {
        for (i, p) in img.iter_mut().enumerate() {
            let (x, y) = ((i % w) as f64 - cx, (i / w) as f64 - cy);
            *p += ((10000.0 + 5000.0 * k as f64) * (-(x * x + y * y) / 32.0).exp()) as u16;
        }
    }
    let p = SurfParams {
        threshold: 5.0,
        ..SurfParams::default()
    };
    let all = detect_and_describe(w, h, &img, &p, None).unwrap();
    let mask: Vec<u8> = (0..w * h)
        .map(|i| if i % w >= 100 { 255 } else { 0 })
        .collect();
    let m = surfgrasp_surf::Mask {
        width: w,
        height: h,
        data: &mask,
    };
    let masked = detect_and_describe(w, h, &img, &p, Some(m)).unwrap();
    let expected: Vec<_> = all
        .keypoints
        .iter()
        .filter(|k| k.x.round() >= 100.0)
        .cloned()
        .collect();
    assert!(!expected.is_empty() && expected.len() < all.len());
    assert_eq!(masked.keypoints, expected);
    let capped = detect_and_describe(
        w,
        h,
        &img,
        &SurfParams {
            max_keypoints: Some(2),
            ..p.clone()
        },
        None,
    )
    .unwrap();
    assert_eq!(capped.keypoints, all.keypoints[..2].to_vec());
    let bad = surfgrasp_surf::Mask {
        width: w - 1,
        height: h,
        data: &mask[..(w - 1) * h],
    };
    assert!(detect_and_describe(w, h, &img, &p, Some(bad)).is_err());
}
