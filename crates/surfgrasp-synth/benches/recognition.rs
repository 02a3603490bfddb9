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

/// The scene's features against catalogues of 1, 4, 16 and 64 whole target models (the image,
/// its reductions and tilted views, about 1500 features each; the first is the pasted one),
/// through the one index over all of them, beside matching the one model from its side.
fn bench_index(c: &mut Criterion) {
    use surfgrasp::matching::index::TargetIndex;
    let (_, sf) = setup();
    let models: Vec<TargetModel> = (0..64u64)
        .map(|k| {
            let t = texture_f32(320, 240, if k == 0 { 11 } else { 100 + k });
            let img = GrayImage::from_u8(320, 240, t.iter().map(|v| v.round() as u8).collect());
            TargetModel::build(&img.unwrap(), &SurfParams::default(), "t").unwrap()
        })
        .collect();
    let p = DetectParams::default();
    let pool: Vec<usize> = (0..sf.len()).collect();
    c.bench_function(
        &format!("match_model_{}x{}", models[0].features.len(), sf.len()),
        |b| b.iter(|| match_features(&models[0].features, &sf, &p.matching)),
    );
    for n in [1usize, 4, 16, 64] {
        let all: Vec<&surfgrasp_surf::Features> = models[..n].iter().map(|m| &m.features).collect();
        let index = TargetIndex::new(&all, true);
        let rows: usize = all.iter().map(|f| f.len()).sum();
        c.bench_function(&format!("index_{n}_targets_{rows}x{}", sf.len()), |b| {
            b.iter(|| index.match_scene(&sf, &pool, &p.matching))
        });
        // How many of the exact search's matches the index keeps (the tree is approximate).
        let exact = TargetIndex::with_tree_above(&all, true, usize::MAX);
        let (want, got) = (
            exact.match_scene(&sf, &pool, &p.matching),
            index.match_scene(&sf, &pool, &p.matching),
        );
        let kept: usize = want
            .iter()
            .zip(&got)
            .map(|(w, g)| w.iter().filter(|m| g.contains(m)).count())
            .sum();
        let total: usize = want.iter().map(Vec::len).sum();
        let extra: usize = got.iter().map(Vec::len).sum::<usize>() - kept;
        eprintln!(
            "index_{n}_targets: keeps {kept} of the exact search's {total} matches ({:.1} %), {extra} others; the pasted target's: {} of {}",
            100.0 * kept as f64 / total.max(1) as f64,
            want[0].iter().filter(|m| got[0].contains(m)).count(),
            want[0].len()
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench, bench_index
}
criterion_main!(benches);
