//! Decoding image files into grey images, with errors that name the file.
//!
//! Decoding is the `image` crate's; this module only picks the grey representation: 8-bit
//! and 16-bit images keep their depth, colour is converted to luma with the Rec. 601 weights
//! `Y = 0.299 R + 0.587 G + 0.114 B` (what OpenCV's `cvtColor(..., COLOR_RGB2GRAY)` and
//! Pillow's `convert("L")` use, so features compare with those tools' on the same file), alpha
//! is ignored, and float images are mapped to 16 bits.
//!
//! An image's size is checked from its header before any pixel is allocated: a small file
//! can declare a huge image (a "decompression bomb"), and decoding it would take the
//! machine's memory. The limit is [`DEFAULT_MAX_PIXELS`] unless raised ([`set_max_pixels`]); the
//! file itself is read only up to [`limits::max_image_file_bytes`](crate::limits::max_image_file_bytes).

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageReader};

use crate::error::{Error, Result};

/// A grey image of 8 or 16 bits per pixel, row-major.
#[derive(Clone, Debug, PartialEq)]
pub enum GrayImage {
    U8 {
        width: usize,
        height: usize,
        pixels: Vec<u8>,
    },
    U16 {
        width: usize,
        height: usize,
        pixels: Vec<u16>,
    },
}

impl GrayImage {
    /// The `w x h` window whose top-left pixel is `(x0, y0)`, clamped to the image (at least
    /// one pixel).
    pub fn crop(&self, x0: usize, y0: usize, w: usize, h: usize) -> GrayImage {
        fn rows<T: Copy>(
            px: &[T],
            width: usize,
            (x0, y0, w, h): (usize, usize, usize, usize),
        ) -> Vec<T> {
            (y0..y0 + h)
                .flat_map(|y| px[y * width + x0..y * width + x0 + w].iter().copied())
                .collect()
        }
        let (iw, ih) = (self.width(), self.height());
        let (x0, y0) = (x0.min(iw - 1), y0.min(ih - 1));
        let win = (x0, y0, w.clamp(1, iw - x0), h.clamp(1, ih - y0));
        match self {
            GrayImage::U8 { width, pixels, .. } => GrayImage::U8 {
                width: win.2,
                height: win.3,
                pixels: rows(pixels, *width, win),
            },
            GrayImage::U16 { width, pixels, .. } => GrayImage::U16 {
                width: win.2,
                height: win.3,
                pixels: rows(pixels, *width, win),
            },
        }
    }

    /// An 8-bit image; errors when the buffer does not hold `width * height` pixels.
    pub fn from_u8(width: usize, height: usize, pixels: Vec<u8>) -> Result<Self> {
        if pixels.len() != width * height {
            return Err(Error::PixelCount {
                context: None,
                width,
                height,
                actual: pixels.len(),
            });
        }
        Ok(GrayImage::U8 {
            width,
            height,
            pixels,
        })
    }

    pub fn width(&self) -> usize {
        match self {
            GrayImage::U8 { width, .. } | GrayImage::U16 { width, .. } => *width,
        }
    }

    pub fn height(&self) -> usize {
        match self {
            GrayImage::U8 { height, .. } | GrayImage::U16 { height, .. } => *height,
        }
    }

    /// Bits per pixel: 8 or 16.
    pub fn bit_depth(&self) -> u8 {
        match self {
            GrayImage::U8 { .. } => 8,
            GrayImage::U16 { .. } => 16,
        }
    }

    /// The integral image (the first stage of SURF).
    pub fn integral(&self) -> Result<surfgrasp_surf::IntegralImage, surfgrasp_surf::SurfError> {
        match self {
            GrayImage::U8 {
                width,
                height,
                pixels,
            } => surfgrasp_surf::IntegralImage::new(*width, *height, pixels),
            GrayImage::U16 {
                width,
                height,
                pixels,
            } => surfgrasp_surf::IntegralImage::new(*width, *height, pixels),
        }
    }

    /// The image at twice the resolution in each axis, as 16 bits per pixel: output pixel
    /// `(X, Y)` is the bilinear interpolation of the input at `(X / 2 - 1/4, Y / 2 - 1/4)`
    /// (pixel centres at integers in both images, so the two images cover the same area),
    /// with edge pixels repeated. Each axis then weighs two neighbours by 1/4 and 3/4, so every
    /// output is `sum(w v) / 16` for integer weights 1, 3, 3, 9, computed exactly and rounded
    /// once. 8-bit values are first scaled by 257 (255 -> 65535): 16 bits keep the quarter
    /// levels that 8 would round away, and SURF's threshold scales 16-bit input back by
    /// 255/65535, so responses keep their 8-bit units.
    ///
    /// This is Lowe's doubling of the input (SIFT, IJCV 2004, section 3.3): features at half
    /// the finest scale of the original image, which small, far targets need.
    pub fn upsampled_2x(&self) -> GrayImage {
        fn up<T: Copy>(w: usize, h: usize, px: &[T], scale: u32, f: impl Fn(T) -> u32) -> Vec<u16> {
            // Input index and weight (in quarters) of the two neighbours of output column X.
            let taps = |n: usize, x: usize| -> [(usize, u32); 2] {
                let k = x / 2;
                if x.is_multiple_of(2) {
                    [(k.saturating_sub(1), 1), (k, 3)]
                } else {
                    [(k, 3), ((k + 1).min(n - 1), 1)]
                }
            };
            let cols: Vec<_> = (0..2 * w).map(|x| taps(w, x)).collect();
            let mut out = Vec::with_capacity(4 * w * h);
            for y in 0..2 * h {
                let rows = taps(h, y);
                for c in &cols {
                    let mut sum = 0u32;
                    for &(r, wr) in &rows {
                        for &(i, wc) in c {
                            sum += wr * wc * f(px[r * w + i]);
                        }
                    }
                    // sum * scale <= 16 * 65535: no overflow, and the quotient fits 16 bits.
                    out.push(((sum * scale + 8) / 16) as u16);
                }
            }
            out
        }
        let (w, h) = (self.width(), self.height());
        let pixels = match self {
            GrayImage::U8 { pixels, .. } => up(w, h, pixels, 257, u32::from),
            GrayImage::U16 { pixels, .. } => up(w, h, pixels, 1, u32::from),
        };
        GrayImage::U16 {
            width: 2 * w,
            height: 2 * h,
            pixels,
        }
    }

    /// The image mirrored left to right, in its own bit depth (a target that SURF cannot
    /// find: its descriptors are not mirror-invariant).
    pub fn mirrored(&self) -> GrayImage {
        fn flip<T: Copy>(w: usize, px: &[T]) -> Vec<T> {
            px.chunks(w)
                .flat_map(|row| row.iter().rev().copied())
                .collect()
        }
        match self {
            GrayImage::U8 {
                width,
                height,
                pixels,
            } => GrayImage::U8 {
                width: *width,
                height: *height,
                pixels: flip(*width, pixels),
            },
            GrayImage::U16 {
                width,
                height,
                pixels,
            } => GrayImage::U16 {
                width: *width,
                height: *height,
                pixels: flip(*width, pixels),
            },
        }
    }

    /// An 8-bit copy (16-bit values are scaled by 255/65535 and rounded), for drawing.
    pub fn to_u8(&self) -> Vec<u8> {
        match self {
            GrayImage::U8 { pixels, .. } => pixels.clone(),
            GrayImage::U16 { pixels, .. } => pixels
                .iter()
                .map(|&v| ((v as u32 * 255 + 32767) / 65535) as u8)
                .collect(),
        }
    }

    /// Converts a decoded image (see the module documentation for the rules).
    pub fn from_dynamic(img: DynamicImage) -> Self {
        let (w, h) = (img.width() as usize, img.height() as usize);
        let luma8 = |r: u8, g: u8, b: u8| {
            ((299 * r as u32 + 587 * g as u32 + 114 * b as u32 + 500) / 1000) as u8
        };
        let luma16 = |r: u16, g: u16, b: u16| {
            ((299 * r as u64 + 587 * g as u64 + 114 * b as u64 + 500) / 1000) as u16
        };
        match img {
            DynamicImage::ImageLuma8(b) => GrayImage::U8 {
                width: w,
                height: h,
                pixels: b.into_raw(),
            },
            DynamicImage::ImageLumaA8(b) => GrayImage::U8 {
                width: w,
                height: h,
                pixels: b.pixels().map(|p| p.0[0]).collect(),
            },
            DynamicImage::ImageLuma16(b) => GrayImage::U16 {
                width: w,
                height: h,
                pixels: b.into_raw(),
            },
            DynamicImage::ImageLumaA16(b) => GrayImage::U16 {
                width: w,
                height: h,
                pixels: b.pixels().map(|p| p.0[0]).collect(),
            },
            DynamicImage::ImageRgb8(b) => GrayImage::U8 {
                width: w,
                height: h,
                pixels: b.pixels().map(|p| luma8(p.0[0], p.0[1], p.0[2])).collect(),
            },
            DynamicImage::ImageRgba8(b) => GrayImage::U8 {
                width: w,
                height: h,
                pixels: b.pixels().map(|p| luma8(p.0[0], p.0[1], p.0[2])).collect(),
            },
            DynamicImage::ImageRgb16(b) => GrayImage::U16 {
                width: w,
                height: h,
                pixels: b.pixels().map(|p| luma16(p.0[0], p.0[1], p.0[2])).collect(),
            },
            DynamicImage::ImageRgba16(b) => GrayImage::U16 {
                width: w,
                height: h,
                pixels: b.pixels().map(|p| luma16(p.0[0], p.0[1], p.0[2])).collect(),
            },
            other => {
                let b = other.to_rgb16();
                GrayImage::U16 {
                    width: w,
                    height: h,
                    pixels: b.pixels().map(|p| luma16(p.0[0], p.0[1], p.0[2])).collect(),
                }
            }
        }
    }
}

pub use crate::limits::{max_pixels, set_max_pixels, DEFAULT_MAX_PIXELS};

/// Reads and decodes an image file. The format is taken from the content, not the name, so a
/// text file called `.png` is reported as "not a recognised image format". Empty files,
/// truncated data and zero-sized images are errors naming the file.
pub fn load_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    let path = path.as_ref();
    let bytes = crate::limits::read_file(path, crate::limits::FileKind::Image)?;
    decode_gray(&bytes, path)
}

/// Decodes an image held in memory; `path` is used in error messages only.
pub fn decode_gray(bytes: &[u8], path: &Path) -> Result<GrayImage> {
    let fail = |reason: String| Error::Decode {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.is_empty() {
        return Err(fail("the file is empty".into()));
    }
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| fail(format!("cannot read: {e}")))?;
    let Some(format) = reader.format() else {
        return Err(fail(
            "not a recognised image format (PNG, JPEG, PNM, BMP or TIFF)".into(),
        ));
    };
    if format == image::ImageFormat::Jpeg && !jpeg_has_end_marker(bytes) {
        // JPEG decoders fill a truncated scan with grey and succeed; a robot must not act on
        // half an image.
        return Err(fail(
            "cannot decode the image: truncated JPEG (no end-of-image marker)".into(),
        ));
    }
    let (w, h) = ImageReader::with_format(Cursor::new(bytes), format)
        .into_dimensions()
        .map_err(|e| fail(format!("cannot read the image's header: {e}")))?;
    crate::limits::check_declared_pixels("the image declares", w.into(), h.into()).map_err(fail)?;
    let max = max_pixels();
    // The decoder's own allocations bounded too: the pixels at 16 bytes each (four 32-bit
    // float channels, the widest the decoders produce) and 64 MB of slack.
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(max.saturating_mul(16).saturating_add(64 << 20));
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| fail(format!("cannot decode the image: {e}")))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(fail(format!(
            "the image is empty ({}x{})",
            img.width(),
            img.height()
        )));
    }
    Ok(GrayImage::from_dynamic(img))
}

/// Whether a JPEG stream ends with its end-of-image marker `FF D9` (allowing up to 64 bytes of
/// trailing padding). Entropy-coded data never contains `FF D9` (every `FF` there is followed by
/// `00` or a restart marker), so a truncated scan cannot fake it.
fn jpeg_has_end_marker(bytes: &[u8]) -> bool {
    let tail = &bytes[bytes.len().saturating_sub(66)..];
    tail.windows(2).any(|w| w == [0xFF, 0xD9])
}

/// Saves an 8-bit grey image as PNG.
pub fn save_gray_png(path: &Path, width: usize, height: usize, pixels: &[u8]) -> Result<()> {
    let buf = image::GrayImage::from_raw(width as u32, height as u32, pixels.to_vec()).ok_or_else(
        || Error::PixelCount {
            context: Some(path.display().to_string()),
            width,
            height,
            actual: pixels.len(),
        },
    )?;
    buf.save(path).map_err(|e| Error::Decode {
        path: path.to_path_buf(),
        reason: format!("cannot write: {e}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG that declares `w` x `h` 8-bit grey pixels and holds none: a signature, an IHDR
    /// chunk with its CRC-32 (ISO 3309, as the PNG specification defines it), an empty IDAT
    /// and IEND.
    pub(crate) fn png_header_only(w: u32, h: u32) -> Vec<u8> {
        fn crc32(data: &[u8]) -> u32 {
            let mut c = 0xFFFF_FFFFu32;
            for &b in data {
                c ^= u32::from(b);
                for _ in 0..8 {
                    c = if c & 1 != 0 {
                        0xEDB8_8320 ^ (c >> 1)
                    } else {
                        c >> 1
                    };
                }
            }
            !c
        }
        let chunk = |kind: &[u8], data: &[u8]| {
            let mut v = (data.len() as u32).to_be_bytes().to_vec();
            let body: Vec<u8> = kind.iter().chain(data).copied().collect();
            v.extend(&body);
            v.extend(crc32(&body).to_be_bytes());
            v
        };
        let mut ihdr = w.to_be_bytes().to_vec();
        ihdr.extend(h.to_be_bytes());
        ihdr.extend([8, 0, 0, 0, 0]); // 8-bit grey, deflate, no filter method, no interlace
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        png.extend(chunk(b"IHDR", &ihdr));
        // An empty zlib stream: the decoder reads the header up to the first IDAT.
        png.extend(chunk(
            b"IDAT",
            &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
        ));
        png.extend(chunk(b"IEND", &[]));
        png
    }

    #[test]
    fn an_image_that_declares_too_many_pixels_is_refused_from_its_header() {
        let p = Path::new("bomb.png");
        let bomb = png_header_only(20_000, 20_000);
        let t = std::time::Instant::now();
        let m = decode_gray(&bomb, p).unwrap_err().to_string();
        assert!(t.elapsed().as_secs_f64() < 1.0);
        assert!(
            m.starts_with("bomb.png:")
                && m.contains("20000x20000")
                && m.contains("--max-image-mpx"),
            "{m}"
        );
        // Under the limit the same kind of file gets as far as its missing pixels.
        let m = decode_gray(&png_header_only(100, 100), p)
            .unwrap_err()
            .to_string();
        assert!(m.contains("cannot decode"), "{m}");
    }

    fn png_bytes(img: DynamicImage) -> Vec<u8> {
        let mut out = Vec::new();
        img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    }

    #[test]
    fn upsampling_interpolates_planes_exactly_at_the_shifted_centres() {
        // A plane is reproduced exactly by bilinear interpolation, so inside the image every
        // output must be the plane at (X/2 - 1/4, Y/2 - 1/4), in 16-bit units, to rounding.
        let (w, h) = (9, 7);
        let plane = |x: f64, y: f64| 20.0 + 11.0 * x + 17.0 * y;
        let px: Vec<u8> = (0..w * h)
            .map(|i| plane((i % w) as f64, (i / w) as f64) as u8)
            .collect();
        let up = GrayImage::from_u8(w, h, px).unwrap().upsampled_2x();
        let GrayImage::U16 {
            width,
            height,
            pixels,
        } = &up
        else {
            panic!("16-bit output expected");
        };
        assert_eq!((*width, *height), (2 * w, 2 * h));
        for y in 1..2 * h - 1 {
            for x in 1..2 * w - 1 {
                let want = 257.0 * plane(x as f64 / 2.0 - 0.25, y as f64 / 2.0 - 0.25);
                let got = pixels[y * width + x] as f64;
                assert!((got - want).abs() <= 0.5, "({x}, {y}): {got} vs {want}");
            }
        }
        // The outer ring repeats the edge: the corner is the input's corner pixel.
        assert_eq!(pixels[0], 257 * 20);
    }

    #[test]
    fn mirroring_reverses_each_row_in_both_depths() {
        let g = GrayImage::from_u8(3, 2, vec![1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(
            g.mirrored(),
            GrayImage::from_u8(3, 2, vec![3, 2, 1, 6, 5, 4]).unwrap()
        );
        let g16 = GrayImage::U16 {
            width: 2,
            height: 2,
            pixels: vec![1, 65535, 7, 8],
        };
        let GrayImage::U16 { pixels, .. } = g16.mirrored() else {
            panic!("16-bit output expected");
        };
        assert_eq!(pixels, vec![65535, 1, 8, 7]);
    }

    #[test]
    fn upsampling_keeps_extremes_of_both_depths() {
        for img in [
            GrayImage::from_u8(3, 2, vec![255; 6]).unwrap(),
            GrayImage::U16 {
                width: 3,
                height: 2,
                pixels: vec![65535; 6],
            },
        ] {
            let GrayImage::U16 { pixels, .. } = img.upsampled_2x() else {
                panic!("16-bit output expected");
            };
            assert!(pixels.len() == 24 && pixels.iter().all(|&v| v == 65535));
        }
        let GrayImage::U16 { pixels, .. } =
            GrayImage::from_u8(1, 1, vec![7]).unwrap().upsampled_2x()
        else {
            panic!("16-bit output expected");
        };
        assert_eq!(pixels, vec![7 * 257; 4]);
    }

    #[test]
    fn depth_and_luma() {
        let p = Path::new("x.png");
        let rgb = image::RgbImage::from_fn(3, 2, |x, _| {
            image::Rgb([
                if x == 0 { 255 } else { 0 },
                if x == 1 { 255 } else { 0 },
                if x == 2 { 255 } else { 0 },
            ])
        });
        let g = decode_gray(&png_bytes(DynamicImage::ImageRgb8(rgb)), p).unwrap();
        match g {
            GrayImage::U8 {
                width: 3,
                height: 2,
                ref pixels,
            } => assert_eq!(&pixels[..3], &[76, 150, 29]),
            other => panic!("{other:?}"),
        }
        let g16 = image::ImageBuffer::<image::Luma<u16>, _>::from_fn(4, 4, |x, y| {
            image::Luma([(x * 1000 + y) as u16])
        });
        let g = decode_gray(&png_bytes(DynamicImage::ImageLuma16(g16)), p).unwrap();
        assert_eq!(g.bit_depth(), 16);
        if let GrayImage::U16 { pixels, .. } = &g {
            assert_eq!(pixels[5], 1001);
        }
    }

    #[test]
    fn bad_files_name_the_problem() {
        let p = Path::new("scene.png");
        let msg = |b: &[u8]| decode_gray(b, p).unwrap_err().to_string();
        assert!(msg(b"").contains("empty"));
        assert!(msg(b"hello, I am text").contains("not a recognised image format"));
        let good = png_bytes(DynamicImage::ImageLuma8(image::GrayImage::new(50, 40)));
        let m = msg(&good[..good.len() / 2]);
        assert!(m.starts_with("scene.png:") && m.contains("decode"), "{m}");
    }
}
