//! `sensor_msgs/Image` to the library's grey image, checked: every field that comes from the
//! network is validated against the data before a pixel is read, so a wrong `step`, a short
//! buffer or a huge declared size is an error naming the topic, never a panic or an
//! allocation the message did not pay for.
//!
//! Encodings (`sensor_msgs/image_encodings.hpp`): `mono8`, `mono16` (either byte order, as
//! `is_bigendian` says), `rgb8`, `bgr8`, `rgba8`, `bgra8`. Colour becomes grey by the same
//! conversion `surfgrasp locate` applies to a colour file (the `image` crate's luma), so a
//! frame gives the same answer from a topic as from a file.

use image::{DynamicImage, RgbImage};
use surfgrasp::GrayImage;

use crate::msg::Image;

/// Bytes per pixel of each encoding the node reads, and its channel order.
fn layout(encoding: &str) -> Option<(usize, Channels)> {
    Some(match encoding {
        "mono8" | "8UC1" => (1, Channels::Mono),
        "mono16" | "16UC1" => (2, Channels::Mono),
        "rgb8" => (3, Channels::Rgb),
        "bgr8" => (3, Channels::Bgr),
        "rgba8" => (4, Channels::Rgb),
        "bgra8" => (4, Channels::Bgr),
        _ => return None,
    })
}

#[derive(Clone, Copy, PartialEq)]
enum Channels {
    Mono,
    Rgb,
    Bgr,
}

/// The grey image of a message; the error says what disagrees (`what` names the topic).
pub fn to_gray(msg: &Image, what: &str) -> Result<GrayImage, String> {
    let (w, h) = (msg.width as usize, msg.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("{what}: empty image ({w}x{h})"));
    }
    let limit = surfgrasp::limits::max_pixels();
    if (w as u64) * (h as u64) > limit {
        return Err(format!(
            "{what}: {w}x{h} is more than the {limit} pixels an image may have"
        ));
    }
    let Some((bpp, channels)) = layout(&msg.encoding) else {
        return Err(format!(
            "{what}: encoding {:?} is not supported (mono8, mono16, rgb8, bgr8, rgba8, bgra8)",
            msg.encoding
        ));
    };
    let row = w * bpp;
    let step = msg.step as usize;
    if step < row {
        return Err(format!(
            "{what}: step {step} is less than a row of {w} {} pixels ({row} bytes)",
            msg.encoding
        ));
    }
    // Saturating: the fields are the sender's, and only the data's length is known true.
    let need = step.saturating_mul(h - 1).saturating_add(row);
    let most = step.saturating_mul(h);
    if msg.data.len() < need || msg.data.len() > most {
        return Err(format!(
            "{what}: {} bytes of data for {h} rows of step {step} (expected {})",
            msg.data.len(),
            most
        ));
    }
    let rows = (0..h).map(|y| &msg.data[y * step..y * step + row]);
    Ok(match (channels, bpp) {
        (Channels::Mono, 1) => GrayImage::U8 {
            width: w,
            height: h,
            pixels: rows.flatten().copied().collect(),
        },
        (Channels::Mono, _) => {
            let big = msg.is_bigendian != 0;
            let pixels = rows
                .flat_map(|r| r.chunks_exact(2))
                .map(|b| {
                    let b = [b[0], b[1]];
                    if big {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    }
                })
                .collect();
            GrayImage::U16 {
                width: w,
                height: h,
                pixels,
            }
        }
        (order, _) => {
            let mut rgb = Vec::with_capacity(w * h * 3);
            for px in rows.flat_map(|r| r.chunks_exact(bpp)) {
                match order {
                    Channels::Bgr => rgb.extend([px[2], px[1], px[0]]),
                    _ => rgb.extend([px[0], px[1], px[2]]),
                }
            }
            let img = RgbImage::from_raw(w as u32, h as u32, rgb)
                .ok_or_else(|| format!("{what}: cannot hold a {w}x{h} image"))?;
            GrayImage::from_dynamic(DynamicImage::ImageRgb8(img))
        }
    })
}

/// The `rgb8` message of a colour image (the overlay).
pub fn from_rgb(header: crate::msg::Header, img: &RgbImage) -> Image {
    Image {
        header,
        height: img.height(),
        width: img.width(),
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: img.width() * 3,
        data: serde_bytes::ByteBuf::from(img.as_raw().clone()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    fn msg(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::default(),
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data: serde_bytes::ByteBuf::from(data),
        }
    }

    #[test]
    fn mono8_rows_are_read_through_the_step_padding() {
        // 3x2 image, step 4: one byte of padding per row that must not reach the pixels.
        let m = msg("mono8", 3, 2, 4, vec![1, 2, 3, 99, 4, 5, 6, 99]);
        let g = to_gray(&m, "t").unwrap();
        assert_eq!(g, GrayImage::from_u8(3, 2, vec![1, 2, 3, 4, 5, 6]).unwrap());
    }

    #[test]
    fn mono16_follows_is_bigendian() {
        let mut m = msg("mono16", 2, 1, 4, vec![0x01, 0x02, 0x03, 0x04]);
        let le = to_gray(&m, "t").unwrap();
        m.is_bigendian = 1;
        let be = to_gray(&m, "t").unwrap();
        let px = |g: GrayImage| match g {
            GrayImage::U16 { pixels, .. } => pixels,
            _ => panic!("expected 16 bits"),
        };
        assert_eq!(px(le), vec![0x0201, 0x0403]);
        assert_eq!(px(be), vec![0x0102, 0x0304]);
    }

    #[test]
    fn colour_orders_give_the_grey_of_the_image_crate() {
        // The same pixels as rgb8, bgr8, rgba8 and bgra8 give one grey image, equal to the
        // image crate's own conversion of the RGB image.
        let rgb: Vec<u8> = vec![200, 10, 30, 0, 255, 128, 17, 99, 250, 90, 90, 90];
        let reference = GrayImage::from_dynamic(DynamicImage::ImageRgb8(
            RgbImage::from_raw(2, 2, rgb.clone()).unwrap(),
        ));
        let swap = |px: &[u8], alpha: bool| {
            let mut v = vec![px[2], px[1], px[0]];
            if alpha {
                v.push(7);
            }
            v
        };
        let chunks: Vec<&[u8]> = rgb.chunks(3).collect();
        let bgr: Vec<u8> = chunks.iter().flat_map(|p| swap(p, false)).collect();
        let rgba: Vec<u8> = chunks.iter().flat_map(|p| [p[0], p[1], p[2], 7]).collect();
        let bgra: Vec<u8> = chunks.iter().flat_map(|p| swap(p, true)).collect();
        for (enc, data, bpp) in [
            ("rgb8", rgb.clone(), 3),
            ("bgr8", bgr, 3),
            ("rgba8", rgba, 4),
            ("bgra8", bgra, 4),
        ] {
            let g = to_gray(&msg(enc, 2, 2, 2 * bpp, data), "t").unwrap();
            assert_eq!(g, reference, "{enc}");
        }
    }

    #[test]
    fn inconsistent_messages_are_errors_that_say_why() {
        let cases = [
            (msg("mono8", 0, 0, 0, vec![]), "empty image"),
            (msg("yuv422", 2, 2, 4, vec![0; 8]), "not supported"),
            (msg("mono8", 4, 2, 3, vec![0; 8]), "step 3 is less"),
            (msg("mono8", 4, 2, 4, vec![0; 7]), "7 bytes of data"),
            (msg("mono8", 4, 2, 4, vec![0; 9]), "9 bytes of data"),
            (msg("rgb8", 4, 2, 12, vec![0; 12]), "12 bytes of data"),
            (
                msg("mono8", u32::MAX, u32::MAX, u32::MAX, vec![0; 4]),
                "pixels an image may have",
            ),
        ];
        for (m, why) in cases {
            let e = to_gray(&m, "/stereo/left/image_rect").unwrap_err();
            assert!(e.starts_with("/stereo/left/image_rect: "), "{e}");
            assert!(e.contains(why), "{e} should say {why}");
        }
    }
}
