//! Criterion benchmarks of SURF's inner kernels on a synthetic 640x480 texture (for the
//! whole-pipeline figures beside OpenCV use `surfgrasp bench`).

use criterion::{criterion_group, criterion_main, Criterion};
use surfgrasp_surf::hessian::ResponseLayer;
use surfgrasp_surf::{describe, detect, IntegralImage, SurfParams};

fn texture(w: usize, h: usize) -> Vec<u8> {
    let mut s = 0x2545F4914F6CDD1Du64;
    let mut img = vec![128f32; w * h];
    for _ in 0..600 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let (cx, cy) = ((s % w as u64) as f32, ((s >> 20) % h as u64) as f32);
        let r = 2.0 + ((s >> 40) % 12) as f32;
        let a = ((s >> 50) % 160) as f32 - 80.0;
        for y in (cy - 3.0 * r).max(0.0) as usize..((cy + 3.0 * r) as usize).min(h) {
            for x in (cx - 3.0 * r).max(0.0) as usize..((cx + 3.0 * r) as usize).min(w) {
                let d2 = (x as f32 - cx).powi(2) + (y as f32 - cy).powi(2);
                img[y * w + x] += a * (-d2 / (2.0 * r * r)).exp();
            }
        }
    }
    img.iter().map(|v| v.clamp(0.0, 255.0) as u8).collect()
}

fn kernels(c: &mut Criterion) {
    let (w, h) = (640, 480);
    let px = texture(w, h);
    let ii = IntegralImage::new(w, h, &px).unwrap();
    let p = SurfParams {
        threshold: 400.0,
        ..SurfParams::default()
    };
    c.bench_function("integral_image_640x480", |b| {
        b.iter(|| IntegralImage::new(w, h, &px).unwrap())
    });
    c.bench_function("response_layer_size9_step1_640x480", |b| {
        b.iter(|| ResponseLayer::compute(&ii, 9, 1))
    });
    c.bench_function("response_layer_size27_step2_640x480", |b| {
        b.iter(|| ResponseLayer::compute(&ii, 27, 2))
    });
    c.bench_function("detect_640x480", |b| {
        b.iter(|| detect(&ii, &p, None).unwrap())
    });
    let kps = detect(&ii, &p, None).unwrap();
    c.bench_function(&format!("describe_{}_oriented", kps.len()), |b| {
        b.iter(|| describe(&ii, kps.clone(), &p))
    });
    c.bench_function(&format!("orientation_{}", kps.len()), |b| {
        b.iter(|| {
            kps.iter()
                .map(|k| surfgrasp_surf::orientation::orientation(&ii, k.x, k.y, k.scale))
                .sum::<f32>()
        })
    });
    let samples: Vec<(f32, f32, f32)> = (0..113)
        .map(|i| {
            let a = ((i * 9) % 113) as f32 / 113.0 * std::f32::consts::TAU - std::f32::consts::PI;
            (a, a.cos(), a.sin() * 0.5)
        })
        .collect();
    c.bench_function("dominant_direction_113", |b| {
        b.iter(|| {
            surfgrasp_surf::orientation::dominant_direction(std::hint::black_box(
                &mut samples.clone(),
            ))
        })
    });
    let up = SurfParams {
        upright: true,
        ..p.clone()
    };
    c.bench_function(&format!("describe_{}_upright", kps.len()), |b| {
        b.iter(|| describe(&ii, kps.clone(), &up))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = kernels
}
criterion_main!(benches);
