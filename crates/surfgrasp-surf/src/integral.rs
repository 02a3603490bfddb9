//! The integral image ("summed-area table", Bay et al. 2008, section 2; Viola and Jones 2001).
//!
//! `I(x, y) = sum_{i < x, j < y} image(i, j)`, stored with one extra zero row and column so that
//! the sum over any axis-aligned rectangle costs four look-ups:
//!
//! ```text
//! sum over [x0, x1) x [y0, y1) = I(x1, y1) - I(x0, y1) - I(x1, y0) + I(x0, y0)
//! ```
//!
//! # Exactness
//! Entries are `u32` and all arithmetic wraps (modulo 2^32). Wrapping is a ring homomorphism, so
//! the four-term box sum is exact modulo 2^32 wherever the box lies, and therefore *exactly* the
//! true sum whenever that sum is below 2^32. No float is involved, so there is no drift far from
//! the origin: an 8192x8192 image is as exact in its last corner as in its first. For 8-bit
//! input a box is exact up to 16.8 Mpx (2^32 / 255); for 16-bit input up to 65 537 px, which covers
//! every box of every SURF filter the detector accepts (it checks this bound, see
//! [`crate::SurfParams::validate_for`]). `u32` rather than `u64` halves the memory traffic of the
//! Hessian stage, the hot loop of the detector.

use crate::SurfError;

/// A pixel intensity type the integral image accepts.
pub trait Intensity: Copy + Send + Sync + 'static {
    /// The largest value of the type (255 for `u8`, 65535 for `u16`).
    const MAX: u32;
    /// The value as an unsigned integer.
    fn value(self) -> u32;
}

impl Intensity for u8 {
    const MAX: u32 = u8::MAX as u32;
    #[inline]
    fn value(self) -> u32 {
        self as u32
    }
}

impl Intensity for u16 {
    const MAX: u32 = u16::MAX as u32;
    #[inline]
    fn value(self) -> u32 {
        self as u32
    }
}

/// A half-open pixel rectangle `[x0, x1) x [y0, y1)`: the pixels with `x0 <= x < x1` and
/// `y0 <= y < y1`. Coordinates may be negative or beyond the image; [`IntegralImage::sum`]
/// returns `None` for a rectangle that is not wholly inside.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: i64,
    pub y0: i64,
    pub x1: i64,
    pub y1: i64,
}

impl Rect {
    /// The rectangle with top-left pixel `(x, y)` and the given width and height.
    pub fn new(x: i64, y: i64, width: i64, height: i64) -> Self {
        Rect {
            x0: x,
            y0: y,
            x1: x + width,
            y1: y + height,
        }
    }

    /// Number of pixels covered (0 for an empty or inverted rectangle).
    pub fn area(&self) -> i64 {
        (self.x1 - self.x0).max(0) * (self.y1 - self.y0).max(0)
    }
}

/// Table length (in entries) up to which a dropped table is kept on its thread for the next
/// [`IntegralImage::new`] whatever that call's size: 4 Mi entries, 16 MB, a 2048x2048 image.
const KEPT_TABLE_ENTRIES: usize = 4 << 20;

std::thread_local! {
    /// The table of the integral image last dropped on this thread. A robot builds one integral
    /// image per frame; tables beyond the allocator's mmap threshold (32 MB in glibc, a
    /// 2900x2900 image) go back to the kernel when freed, and a fresh one faults in a page per
    /// 4 KB written: on 4096x3072 frames that was 12,000 page faults, three times the table's
    /// own arithmetic.
    static SPARE_TABLE: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A table of `len` entries, in this thread's spare allocation when that is no larger than
/// `KEPT_TABLE_ENTRIES` or twice `len` (a larger one is released, so that frames of a smaller
/// size do not keep a large table alive), else fresh. The contents are unspecified: the caller
/// writes every entry.
fn spare_table(len: usize) -> Vec<u32> {
    let mut t = SPARE_TABLE.with(|s| std::mem::take(&mut *s.borrow_mut()));
    if t.capacity() < len || !crate::worth_keeping(t.capacity(), len, KEPT_TABLE_ENTRIES) {
        // Fresh: `vec!` takes zeroed pages from the allocator instead of writing zeros.
        return vec![0; len];
    }
    t.resize(len, 0);
    t
}

/// Frees this thread's spare table (see [`crate::release_thread_buffers`]).
pub(crate) fn release_spare_table() {
    SPARE_TABLE.with(|s| *s.borrow_mut() = Vec::new());
}

/// Capacity of this thread's spare table, for tests.
#[cfg(test)]
pub(crate) fn spare_table_capacity() -> usize {
    SPARE_TABLE.with(|s| s.borrow().capacity())
}

/// Summed-area table of a grey image; see the module documentation.
#[derive(Clone, Debug)]
pub struct IntegralImage {
    width: usize,
    height: usize,
    /// Row stride of `data`: `width + 1`.
    stride: usize,
    /// `(width + 1) * (height + 1)` wrapping sums, row-major, first row and column zero.
    data: Vec<u32>,
    /// Largest pixel value of the source type; responses are scaled by `255 / max_value` so
    /// that thresholds keep their 8-bit meaning for 16-bit input.
    max_value: u32,
}

impl IntegralImage {
    /// Builds the integral image of a `width x height` row-major grey image.
    ///
    /// Errors when the buffer length does not match, when either side is zero, or when the
    /// image is larger than 2^31 pixels in a side.
    pub fn new<P: Intensity>(width: usize, height: usize, pixels: &[P]) -> Result<Self, SurfError> {
        if pixels.len() != width.saturating_mul(height) {
            return Err(SurfError::BufferSize {
                expected: width.saturating_mul(height),
                actual: pixels.len(),
            });
        }
        Self::from_rows(width, height, width, pixels)
    }

    /// Builds the integral image of a `width x height` grey image whose rows start
    /// `row_stride` values apart (`row_stride >= width`), as camera drivers and image messages
    /// deliver them with padded rows (ROS's `sensor_msgs/Image.step`, NumPy views). The values
    /// between rows are not read, so the result is that of the image's contiguous copy.
    ///
    /// Errors when the buffer is shorter than `(height - 1) * row_stride + width`, when
    /// `row_stride < width`, when either side is zero, or when a side exceeds 2^31 pixels.
    pub fn from_rows<P: Intensity>(
        width: usize,
        height: usize,
        row_stride: usize,
        pixels: &[P],
    ) -> Result<Self, SurfError> {
        if width == 0 || height == 0 {
            return Err(SurfError::EmptyImage { width, height });
        }
        if width > i32::MAX as usize || height > i32::MAX as usize {
            return Err(SurfError::TooLarge { width, height });
        }
        let needed = (height - 1)
            .checked_mul(row_stride)
            .and_then(|n| n.checked_add(width));
        if row_stride < width {
            return Err(SurfError::RowStride { row_stride, width });
        }
        if needed.is_none_or(|n| pixels.len() < n) {
            return Err(SurfError::BufferSize {
                expected: needed.unwrap_or(usize::MAX),
                actual: pixels.len(),
            });
        }
        let stride = width + 1;
        let mut data = spare_table(stride * (height + 1));
        // Every entry is written: the zero first row and column here, the sums below.
        data[..stride].fill(0);
        // Row by row: running row sum plus the row above. Sequential on purpose: the table is a
        // prefix sum and costs about 1 ns per pixel, a small share of the detector.
        for y in 0..height {
            let src = &pixels[y * row_stride..y * row_stride + width];
            let (above, below) = data.split_at_mut((y + 1) * stride);
            let prev = &above[y * stride..(y + 1) * stride];
            let cur = &mut below[..stride];
            cur[0] = 0;
            let mut run = 0u32;
            for x in 0..width {
                run = run.wrapping_add(src[x].value());
                cur[x + 1] = prev[x + 1].wrapping_add(run);
            }
        }
        Ok(IntegralImage {
            width,
            height,
            stride,
            data,
            max_value: P::MAX,
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Largest value of the source pixel type (255 or 65535).
    pub fn max_value(&self) -> u32 {
        self.max_value
    }

    /// Factor that maps intensity sums of the source type onto the 8-bit scale (1 for `u8`).
    pub fn intensity_scale(&self) -> f32 {
        255.0 / self.max_value as f32
    }

    /// The raw table, row-major with stride [`Self::stride`], `(width+1) x (height+1)` entries.
    pub fn data(&self) -> &[u32] {
        &self.data
    }

    /// Row stride of [`Self::data`] (`width + 1`).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Whether the rectangle is non-empty and wholly inside the image.
    #[inline]
    pub fn contains(&self, r: Rect) -> bool {
        r.x0 >= 0
            && r.y0 >= 0
            && r.x1 <= self.width as i64
            && r.y1 <= self.height as i64
            && r.x0 < r.x1
            && r.y0 < r.y1
    }

    /// Exact sum of the pixels in `r` (modulo 2^32, see the module documentation), or `None`
    /// when `r` is empty or not wholly inside the image.
    #[inline]
    pub fn sum(&self, r: Rect) -> Option<u32> {
        if !self.contains(r) {
            return None;
        }
        Some(self.sum_unchecked_bounds(r.x0 as usize, r.y0 as usize, r.x1 as usize, r.y1 as usize))
    }

    /// Sum over `[x0, x1) x [y0, y1)` for coordinates the caller has already checked
    /// (`x0 <= x1 <= width`, `y0 <= y1 <= height`). Out-of-range values panic on the slice
    /// index, never read outside the table.
    #[inline]
    pub(crate) fn sum_unchecked_bounds(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> u32 {
        let s = self.stride;
        let d = &self.data;
        d[y1 * s + x1]
            .wrapping_sub(d[y0 * s + x1])
            .wrapping_sub(d[y1 * s + x0])
            .wrapping_add(d[y0 * s + x0])
    }
}

/// Hands the table to this thread's spare (see `spare_table`) for the next image.
impl Drop for IntegralImage {
    fn drop(&mut self) {
        let table = std::mem::take(&mut self.data);
        // `try_with`: during thread teardown the spare may already be gone; then the table is
        // simply freed.
        let _ = SPARE_TABLE.try_with(|s| *s.borrow_mut() = table);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn direct_sum<P: Intensity>(w: usize, px: &[P], r: Rect) -> u64 {
        let mut s = 0u64;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                s += px[y as usize * w + x as usize].value() as u64;
            }
        }
        s
    }

    proptest! {
        #[test]
        fn box_sums_match_direct_sums_u8(
            w in 1usize..40, h in 1usize..40, seed in any::<u64>(),
            rx in 0.0f64..1.0, ry in 0.0f64..1.0, rw in 0.0f64..1.0, rh in 0.0f64..1.0,
        ) {
            let mut state = seed | 1;
            let px: Vec<u8> = (0..w * h).map(|_| { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state as u8 }).collect();
            let ii = IntegralImage::new(w, h, &px).unwrap();
            let x0 = (rx * w as f64) as i64; let y0 = (ry * h as f64) as i64;
            let x1 = x0 + 1 + (rw * (w as i64 - x0 - 1) as f64) as i64;
            let y1 = y0 + 1 + (rh * (h as i64 - y0 - 1) as f64) as i64;
            let r = Rect { x0, y0, x1, y1 };
            prop_assert_eq!(ii.sum(r).unwrap() as u64, direct_sum(w, &px, r));
        }

        #[test]
        fn box_sums_match_direct_sums_u16(
            w in 1usize..30, h in 1usize..30, seed in any::<u64>(),
        ) {
            let mut state = seed | 1;
            let px: Vec<u16> = (0..w * h).map(|_| { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state as u16 }).collect();
            let ii = IntegralImage::new(w, h, &px).unwrap();
            let r = Rect { x0: 0, y0: 0, x1: w as i64, y1: h as i64 };
            prop_assert_eq!(ii.sum(r).unwrap() as u64, direct_sum(w, &px, r));
            let r = Rect { x0: (w / 2) as i64, y0: (h / 3) as i64, x1: w as i64, y1: h as i64 };
            prop_assert_eq!(ii.sum(r).unwrap() as u64, direct_sum(w, &px, r));
        }
    }

    /// 8192x8192 at full 16-bit range: the table wraps many times over, yet boxes of SURF filter
    /// sizes in the far corner are still exact (and an 8-bit 4096x4096 whole-image sum too).
    #[test]
    fn large_images_stay_exact_far_from_the_origin() {
        let (w, h) = (8192usize, 8192usize);
        let px: Vec<u16> = (0..w * h)
            .map(|i| 65535 - ((i as u64 * 2654435761) % 97) as u16)
            .collect();
        let ii = IntegralImage::new(w, h, &px).unwrap();
        for &(x, y, bw, bh) in &[
            (8192 - 195, 8192 - 129, 195, 129),
            (8000, 8100, 65, 92),
            (0, 0, 200, 300),
            (4000, 7000, 1, 1),
        ] {
            let r = Rect::new(x, y, bw, bh);
            assert_eq!(ii.sum(r).unwrap() as u64, direct_sum(w, &px, r), "{r:?}");
        }
        drop(ii);
        let (w, h) = (4096usize, 4096usize);
        let px = vec![255u8; w * h];
        let ii = IntegralImage::new(w, h, &px).unwrap();
        let r = Rect::new(0, 0, 4096, 4096);
        assert_eq!(ii.sum(r).unwrap() as u64, 255 * 4096 * 4096);
    }

    /// Each table reuses the allocation of the one dropped before it on the thread (see
    /// `spare_table`), full of other sums: every entry is still written. A zero image after a
    /// bright one of another size must give a table of zeros, and the bright one again its
    /// own sums, for tables smaller, larger and far larger than the spare.
    #[test]
    fn reused_tables_hold_nothing_of_earlier_images() {
        let table = |w: usize, h: usize, v: u8| IntegralImage::new(w, h, &vec![v; w * h]).unwrap();
        for (w, h) in [(37, 23), (64, 48), (20, 90), (3000, 1500), (11, 7)] {
            drop(table(50, 40, 255));
            let zero = table(w, h, 0);
            assert!(zero.data().iter().all(|&v| v == 0), "{w}x{h}");
            drop(zero);
            let bright = table(w, h, 255);
            let r = Rect::new(0, 0, w as i64, h as i64);
            assert_eq!(bright.sum(r), Some(255 * (w * h) as u32), "{w}x{h}");
            assert!((0..=h).all(|y| bright.data()[y * bright.stride()] == 0));
            assert!(bright.data()[..bright.stride()].iter().all(|&v| v == 0));
        }
        // A far larger spare is released rather than kept for a small image.
        drop(table(3000, 1500, 1));
        drop(table(8, 8, 1));
        let kept = SPARE_TABLE.with(|s| s.borrow().capacity());
        assert!(kept <= KEPT_TABLE_ENTRIES, "{kept}");
    }

    #[test]
    fn outside_rectangles_are_refused() {
        let ii = IntegralImage::new(4, 3, &[1u8; 12]).unwrap();
        assert_eq!(ii.sum(Rect::new(0, 0, 4, 3)), Some(12));
        assert_eq!(ii.sum(Rect::new(-1, 0, 2, 2)), None);
        assert_eq!(ii.sum(Rect::new(3, 0, 2, 1)), None);
        assert_eq!(ii.sum(Rect::new(0, 2, 1, 2)), None);
        assert_eq!(ii.sum(Rect::new(1, 1, 0, 1)), None);
    }

    #[test]
    fn bad_buffers_are_errors() {
        assert!(IntegralImage::new::<u8>(0, 5, &[]).is_err());
        assert!(IntegralImage::new(2, 2, &[0u8; 3]).is_err());
    }
}
