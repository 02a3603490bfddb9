//! Stage 1 of the pipeline: SURF features of a grey image, with the time of each step.

use std::time::Instant;

use serde::Serialize;
use surf::{Features, Mask, SurfParams};

use crate::image_io::GrayImage;

/// Wall-clock time of each SURF step in milliseconds; decoding is not included, so `total`
/// covers the same work as OpenCV's `detectAndCompute`.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct FeatureTiming {
    pub integral: f64,
    pub detect: f64,
    pub describe: f64,
    pub total: f64,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Integral image, detection and description of `image`, timed.
pub fn extract(
    image: &GrayImage,
    params: &SurfParams,
    mask: Option<Mask<'_>>,
) -> Result<(Features, FeatureTiming), surf::SurfError> {
    let t0 = Instant::now();
    let ii = image.integral()?;
    let integral = ms(t0);
    let t1 = Instant::now();
    let kps = surf::detect(&ii, params, mask)?;
    let detect = ms(t1);
    let t2 = Instant::now();
    let features = surf::describe(&ii, kps, params);
    let describe = ms(t2);
    Ok((
        features,
        FeatureTiming {
            integral,
            detect,
            describe,
            total: ms(t0),
        },
    ))
}
