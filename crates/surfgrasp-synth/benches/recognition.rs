//! Matching and RANSAC for about 300 target and 1500 scene features (a target model and a VGA
//! scene at the default threshold): a
//! textured target pasted into a cluttered scene under a perspective view.

use criterion::{criterion_group, criterion_main, Criterion};
use surfgrasp::detection::{verify, DetectParams};
use surfgrasp::homography::Homography;
use surfgrasp::matching::match_features;
use surfgrasp::model::TargetModel;
use surfgrasp::{features, GrayImage};
use surfgrasp_surf::SurfParams;
use surfgrasp_synth::texture::texture_f32;
use surfgrasp_synth::warp::{paste, Plane};

fn setup() -> (TargetModel, surfgrasp_surf::Features) {
    let (tw, th, sw, sh) = (320, 240, 800, 600);
    let t = texture_f32(tw, th, 11);
    let b = texture_f32(sw, sh, 12);
    let h = Homography::from_rows([[0.9, -0.2, 250.0], [0.15, 0.85, 180.0], [1e-4, -2e-4, 1.0]]);
    let scene = paste(
        Plane {
            width: tw,
            height: th,
            pixels: &t,
        },
        Plane {
            width: sw,
            height: sh,
            pixels: &b,
        },
        &h,
        2,
    );
    let timg = GrayImage::from_u8(tw, th, t.iter().map(|v| v.round() as u8).collect()).unwrap();
    let model = TargetModel::build(
        &timg,
        &SurfParams {
            max_keypoints: Some(300),
            ..Default::default()
        },
        "t",
    )
    .unwrap();
    let simg = GrayImage::from_u8(sw, sh, scene).unwrap();
    let (sf, _) = features::extract(
        &simg,
        &SurfParams {
            max_keypoints: Some(1500),
            ..Default::default()
        },
        None,
    )
    .unwrap();
    (model, sf)
}

fn bench(c: &mut Criterion) {
    let (model, sf) = setup();
    let p = DetectParams::default();
    let name = format!("match_{}x{}", model.features.len(), sf.len());
    c.bench_function(&name, |b| {
        b.iter(|| match_features(&model.features, &sf, &p.matching))
    });
    let m = match_features(&model.features, &sf, &p.matching);
    c.bench_function(&format!("ransac_refine_{}_matches", m.len()), |b| {
        b.iter(|| verify(&model, &sf, m.clone(), &p))
    });
    c.bench_function(
        &format!("match_and_verify_{}x{}", model.features.len(), sf.len()),
        |b| {
            b.iter(|| {
                verify(
                    &model,
                    &sf,
                    match_features(&model.features, &sf, &p.matching),
                    &p,
                )
            })
        },
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
