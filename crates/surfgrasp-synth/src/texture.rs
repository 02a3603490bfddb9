//! A procedural, non-repeating texture with structure at every scale: smooth value noise,
//! anti-aliased ellipses and rectangles, and rows of text-like glyphs. It is the built-in sample
//! image of `surfgrasp detect` and the default face texture of rendered scenes.

use surfgrasp::util::Rng;

/// Renders a `width x height` texture for `seed`, as floats in `[0, 255]`.
pub fn texture_f32(width: usize, height: usize, seed: u64) -> Vec<f32> {
    let mut rng = Rng::new(seed);
    let mut img = vec![0f32; width * height];
    add_value_noise(&mut img, width, height, &mut rng);
    for v in img.iter_mut() {
        *v += 128.0;
    }
    add_shapes(&mut img, width, height, &mut rng);
    add_text_rows(&mut img, width, height, &mut rng);
    img.iter().map(|v| v.clamp(0.0, 255.0)).collect()
}

/// Smooth value noise: bilinear interpolation (smoothstep-weighted) of random lattices at
/// four scales.
fn add_value_noise(img: &mut [f32], width: usize, height: usize, rng: &mut Rng) {
    for &(cell, amp) in &[(96.0f32, 50.0f32), (40.0, 30.0), (17.0, 18.0), (7.0, 9.0)] {
        let gw = (width as f32 / cell) as usize + 2;
        let gh = (height as f32 / cell) as usize + 2;
        let grid: Vec<f32> = (0..gw * gh).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        for y in 0..height {
            let gy = y as f32 / cell;
            let (y0, fy) = (gy as usize, gy.fract());
            let fy = fy * fy * (3.0 - 2.0 * fy);
            for x in 0..width {
                let gx = x as f32 / cell;
                let (x0, fx) = (gx as usize, gx.fract());
                let fx = fx * fx * (3.0 - 2.0 * fx);
                let g = |i: usize, j: usize| grid[j * gw + i];
                let v = (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x0 + 1, y0))
                    + fy * ((1.0 - fx) * g(x0, y0 + 1) + fx * g(x0 + 1, y0 + 1));
                img[y * width + x] += amp * v;
            }
        }
    }
}

/// Anti-aliased ellipses and rectangles: a count proportional to the area, sizes spread over
/// a decade.
fn add_shapes(img: &mut [f32], width: usize, height: usize, rng: &mut Rng) {
    let area = (width * height) as f64;
    let shapes = (area / 2500.0) as usize + 8;
    for _ in 0..shapes {
        let (cx, cy) = (rng.range(0.0, width as f64), rng.range(0.0, height as f64));
        let r = 4.0 * (10f64).powf(rng.uniform() * 1.1);
        let (a, b) = (r, r * rng.range(0.3, 1.0));
        let ang = rng.range(0.0, std::f64::consts::PI);
        let level = rng.range(10.0, 245.0) as f32;
        let alpha = rng.range(0.5, 1.0) as f32;
        let ellipse = rng.uniform() < 0.6;
        let (c, s) = (ang.cos(), ang.sin());
        let inside = |x: f64, y: f64| {
            let (dx, dy) = (x - cx, y - cy);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            if ellipse {
                (u / a).powi(2) + (v / b).powi(2) <= 1.0
            } else {
                u.abs() <= a && v.abs() <= b
            }
        };
        paint(
            img,
            width,
            height,
            (cx, cy, a.max(b) * 1.5),
            level,
            alpha,
            inside,
        );
    }
}

/// Text-like rows: short strokes in glyph cells along horizontal lines.
fn add_text_rows(img: &mut [f32], width: usize, height: usize, rng: &mut Rng) {
    let area = (width * height) as f64;
    let lines = (area / 40000.0) as usize + 2;
    for _ in 0..lines {
        let glyph_h = rng.range(6.0, 16.0);
        let glyph_w = glyph_h * rng.range(0.5, 0.8);
        let n = rng.below(14) + 4;
        let (x0, y0) = (
            rng.range(-20.0, width as f64),
            rng.range(0.0, height as f64),
        );
        let ink = if rng.uniform() < 0.5 {
            rng.range(0.0, 60.0)
        } else {
            rng.range(200.0, 255.0)
        } as f32;
        let stroke = (glyph_h / 7.0).max(1.2);
        for g in 0..n {
            let gx = x0 + g as f64 * glyph_w * 1.25;
            for _ in 0..(2 + rng.below(3)) {
                // A stroke: vertical, horizontal or diagonal segment inside the glyph cell.
                let (ax, ay) = (gx + rng.range(0.0, glyph_w), y0 + rng.range(0.0, glyph_h));
                let kind = rng.below(3);
                let (bx, by) = match kind {
                    0 => (ax, y0 + rng.range(0.0, glyph_h)),
                    1 => (gx + rng.range(0.0, glyph_w), ay),
                    _ => (gx + rng.range(0.0, glyph_w), y0 + rng.range(0.0, glyph_h)),
                };
                let (mx, my) = ((ax + bx) / 2.0, (ay + by) / 2.0);
                let half = ((bx - ax).hypot(by - ay) / 2.0).max(1.0);
                let inside =
                    |x: f64, y: f64| segment_distance(x, y, ax, ay, bx, by) <= stroke / 2.0;
                paint(
                    img,
                    width,
                    height,
                    (mx, my, half + stroke),
                    ink,
                    1.0,
                    inside,
                );
            }
        }
    }
}

/// The texture quantised to 8 bits.
pub fn texture_u8(width: usize, height: usize, seed: u64) -> Vec<u8> {
    texture_f32(width, height, seed)
        .iter()
        .map(|v| v.round() as u8)
        .collect()
}

fn segment_distance(x: f64, y: f64, ax: f64, ay: f64, bx: f64, by: f64) -> f64 {
    let (dx, dy) = (bx - ax, by - ay);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((x - ax) * dx + (y - ay) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (x - ax - t * dx).hypot(y - ay - t * dy)
}

/// Blends `level` into the pixels covered by `inside`, with 4x4 supersampled coverage, within
/// the square of half-side `bound.2` around `(bound.0, bound.1)`.
fn paint(
    img: &mut [f32],
    w: usize,
    h: usize,
    bound: (f64, f64, f64),
    level: f32,
    alpha: f32,
    inside: impl Fn(f64, f64) -> bool,
) {
    let (cx, cy, r) = bound;
    let x0 = (cx - r).floor().max(0.0) as usize;
    let y0 = (cy - r).floor().max(0.0) as usize;
    let x1 = ((cx + r).ceil() as isize).clamp(0, w as isize) as usize;
    let y1 = ((cy + r).ceil() as isize).clamp(0, h as isize) as usize;
    for y in y0..y1 {
        for x in x0..x1 {
            let mut n = 0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let px = x as f64 - 0.375 + 0.25 * sx as f64;
                    let py = y as f64 - 0.375 + 0.25 * sy as f64;
                    if inside(px, py) {
                        n += 1;
                    }
                }
            }
            if n > 0 {
                let cover = alpha * n as f32 / 16.0;
                let p = &mut img[y * w + x];
                *p = *p * (1.0 - cover) + level * cover;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_textured() {
        let a = texture_u8(160, 120, 5);
        assert_eq!(a, texture_u8(160, 120, 5));
        assert_ne!(a, texture_u8(160, 120, 6));
        let mean = a.iter().map(|&v| v as f64).sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / a.len() as f64;
        assert!(var.sqrt() > 25.0, "contrast {}", var.sqrt());
    }
}
