//! Images with padded rows: the detector reads only each row's pixels, so an image and its
//! copy with a different row stride give the same features, bit for bit, whatever the padding
//! holds.

use proptest::prelude::*;
use surfgrasp_surf::{describe, detect, IntegralImage, SurfError, SurfParams};

use crate::common::{descriptor_bits, texture, to_u8};

/// The rows of a contiguous `w x h` image placed `stride` values apart, the gaps filled with
/// `fill` (a value unlike the image's, so reading one would change the sums).
fn padded<P: Copy>(px: &[P], w: usize, stride: usize, fill: P) -> Vec<P> {
    let mut out = Vec::with_capacity(px.len() / w * stride);
    for row in px.chunks_exact(w) {
        out.extend_from_slice(row);
        out.extend(std::iter::repeat_n(fill, stride - w));
    }
    // The last row needs no padding: a buffer may end right after its last pixel.
    out.truncate(out.len() - (stride - w));
    out
}

fn features_bits(ii: &IntegralImage, params: &SurfParams) -> (Vec<[u32; 4]>, Vec<u32>) {
    let kps = detect(ii, params, None).unwrap();
    let f = describe(ii, kps, params);
    let kp = f
        .keypoints
        .iter()
        .map(|k| {
            [
                k.x.to_bits(),
                k.y.to_bits(),
                k.scale.to_bits(),
                k.orientation.to_bits(),
            ]
        })
        .collect();
    (kp, descriptor_bits(&f))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn a_padded_copy_gives_the_same_features(
        w in 40usize..120,
        h in 40usize..100,
        pad in 1usize..40,
        seed in 0u64..1000,
        deep in any::<bool>(),
    ) {
        let img = to_u8(&texture(w, h, seed));
        let params = SurfParams { threshold: 50.0, octaves: 2, ..SurfParams::default() };
        let (contiguous, strided) = if deep {
            let px: Vec<u16> = img.iter().map(|&v| u16::from(v) * 257).collect();
            (
                IntegralImage::new(w, h, &px).unwrap(),
                IntegralImage::from_rows(w, h, w + pad, &padded(&px, w, w + pad, u16::MAX)).unwrap(),
            )
        } else {
            (
                IntegralImage::new(w, h, &img).unwrap(),
                IntegralImage::from_rows(w, h, w + pad, &padded(&img, w, w + pad, 255)).unwrap(),
            )
        };
        let expected = features_bits(&contiguous, &params);
        // A small texture may hold no blob strong enough (w = 107, h = 40, seed 742 holds
        // none): such a case says nothing about strides, so another is drawn (a detector
        // that found nothing anywhere would exhaust proptest's rejects and fail the test).
        prop_assume!(!expected.0.is_empty(), "the texture gives keypoints");
        prop_assert_eq!(features_bits(&strided, &params), expected);
    }
}

#[test]
fn a_stride_or_buffer_that_cannot_hold_the_image_is_refused() {
    let px = vec![0u8; 10 * 9];
    assert_eq!(
        IntegralImage::from_rows(10, 10, 9, &px).unwrap_err(),
        SurfError::RowStride {
            row_stride: 9,
            width: 10
        }
    );
    // 9 rows of stride 10 and a last row of 10 need 100 values.
    assert!(matches!(
        IntegralImage::from_rows(10, 10, 10, &px).unwrap_err(),
        SurfError::BufferSize {
            expected: 100,
            actual: 90
        }
    ));
    assert!(matches!(
        IntegralImage::from_rows(10, usize::MAX / 2, usize::MAX / 4, &px).unwrap_err(),
        SurfError::TooLarge { .. } | SurfError::BufferSize { .. }
    ));
}
