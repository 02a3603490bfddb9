//! Helpers shared by the SURF tests: a deterministic cluttered test image, and the bits of
//! descriptors for exact comparisons.

use surfgrasp_surf::Features;

/// xorshift64: a small deterministic generator, so that the test images never change.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A cluttered test image: a few hundred Gaussian blobs and rectangles of random size,
/// contrast and position, as floats in [0, 255].
pub fn texture(w: usize, h: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed);
    let mut img = vec![128.0f64; w * h];
    for _ in 0..350 {
        let (cx, cy) = (rng.next() * w as f64, rng.next() * h as f64);
        let s = 1.5 + 7.0 * rng.next().powi(2);
        let a = (rng.next() - 0.5) * 160.0;
        let r = (4.0 * s) as i64;
        for y in (cy as i64 - r).max(0)..(cy as i64 + r).min(h as i64) {
            for x in (cx as i64 - r).max(0)..(cx as i64 + r).min(w as i64) {
                let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                img[y as usize * w + x as usize] += a * (-d2 / (2.0 * s * s)).exp();
            }
        }
    }
    for _ in 0..40 {
        let (x0, y0) = (rng.next() * w as f64, rng.next() * h as f64);
        let (rw, rh) = (5.0 + 30.0 * rng.next(), 5.0 + 30.0 * rng.next());
        let a = (rng.next() - 0.5) * 80.0;
        for y in y0 as usize..((y0 + rh) as usize).min(h) {
            for x in x0 as usize..((x0 + rw) as usize).min(w) {
                img[y * w + x] += a;
            }
        }
    }
    img.iter().map(|v| v.clamp(0.0, 255.0)).collect()
}

/// Rounds a float image to 8 bits.
pub fn to_u8(img: &[f64]) -> Vec<u8> {
    img.iter().map(|v| v.round() as u8).collect()
}

/// Every descriptor value's bits, so that equal outputs are compared bit for bit (`==` on
/// floats would let `0.0` equal `-0.0`).
pub fn descriptor_bits(f: &Features) -> Vec<u32> {
    f.descriptors.iter().map(|v| v.to_bits()).collect()
}
