//! Parameters of the detector and the descriptor, with their documented defaults.

use serde::{Deserialize, Serialize};

use crate::hessian::{DxyWeight, FilterSizes};
use crate::SurfError;

/// Every setting of SURF in one place. The CLI's flags map onto these fields and nothing else
/// holds SURF settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SurfParams {
    /// Threshold on the normalised Hessian determinant
    /// `det = Dxx * Dyy - (0.9 * Dxy)^2` (Bay et al. 2008, eq. 4) below which no interest point
    /// is kept. Default **100**, OpenCV's default `hessianThreshold`.
    ///
    /// Scale: each second-derivative response is the raw box-filter sum divided by the area of
    /// one Dxx lobe, `l * (2l - 1)` for lobe length `l = L / 3` (`L` the filter size), in 8-bit
    /// intensity units (16-bit input is scaled by 255/65535 first). Dxx and Dyy are then the
    /// sums of lobe *means* with weights 1, -2, 1 — exactly OpenCV's scale, so for blob-like
    /// points (`Dxy = 0`) the determinant equals OpenCV's and `hessianThreshold` carries over
    /// unchanged. Dxy is divided by the same Dxx lobe area, which keeps Bay's relative weight
    /// 0.9 meaningful; OpenCV divides each Dxy box by its own area `l^2`, which weighs Dxy
    /// about `(2l - 1) / l` ≈ 1.7-2 times more, so at the same threshold OpenCV drops slightly
    /// more elongated, edge-like structures and finds slightly fewer points.
    pub threshold: f32,
    /// Number of octaves (default **4**, as Bay et al. and OpenCV). Octave `o` (0-based) uses
    /// filter sizes `3 * (2^(o+1) * (i + 1) + 1)` for layer `i`: 9, 15, 21, 27; 15, 27, 39, 51;
    /// 27, 51, 75, 99; 51, 99, 147, 195 (Bay et al. 2008, section 3.3, Figure 5).
    pub octaves: usize,
    /// Filter sizes per octave (default **4**, at least 3). OpenCV's `nOctaveLayers` is this
    /// minus 2: the extrema are searched in the `layers - 2` inner layers.
    pub layers: usize,
    /// Sampling step of the first octave in pixels (default **1**, as OpenCV; Bay et al. used
    /// 2). It doubles with each octave.
    pub initial_step: usize,
    /// U-SURF: skip the orientation assignment and describe every point in the image's axes
    /// (orientation 0). Faster, and more distinctive when the camera does not roll.
    pub upright: bool,
    /// The 128-value descriptor (sums split by the sign of the other derivative) instead of the
    /// 64-value one.
    pub extended: bool,
    /// Keep at most this many points, strongest response first (default
    /// [`DEFAULT_MAX_KEYPOINTS`]; `None`: all).
    pub max_keypoints: Option<usize>,
    /// Largest accepted offset, in samples along each of x, y and scale, of the interpolated
    /// maximum from the sample it was found at (default **1.0**, as OpenCV). Fits with a larger
    /// offset, or whose quadratic is not concave (a saddle, not a peak), are rejected as
    /// unstable.
    pub max_interpolation_offset: f32,
    /// How the mixed derivative `Dxy` is weighed in the determinant (default **Bay**). See
    /// [`DxyWeight`].
    pub dxy_weight: DxyWeight,
    /// The octaves' filter sizes (default **Bay**). See [`FilterSizes`].
    pub filter_sizes: FilterSizes,
}

/// The keypoints kept per image by default: 500,000, the strongest first. A 12 Mpx camera
/// frame of a cluttered scene gives some 50,000 at the default threshold; the cap bounds what a
/// hostile image (noise at the 64 Mpx image limit) can cost: 500,000 features with 64-value
/// descriptors take 150 MB.
pub const DEFAULT_MAX_KEYPOINTS: usize = 500_000;

impl Default for SurfParams {
    fn default() -> Self {
        SurfParams {
            threshold: 100.0,
            octaves: 4,
            layers: 4,
            initial_step: 1,
            upright: false,
            extended: false,
            max_keypoints: Some(DEFAULT_MAX_KEYPOINTS),
            max_interpolation_offset: 1.0,
            dxy_weight: DxyWeight::Bay,
            filter_sizes: FilterSizes::Bay,
        }
    }
}

impl SurfParams {
    /// The sampling step of the last octave, `initial_step * 2^(octaves - 1)`: every octave's
    /// step divides it, so an image cropped at a multiple of it samples every octave at the
    /// pixels the whole image does.
    pub fn coarsest_step(&self) -> usize {
        self.initial_step << self.octaves.saturating_sub(1).min(usize::BITS as usize - 1)
    }

    /// Length of one descriptor: 64, or 128 when [`Self::extended`].
    pub fn descriptor_len(&self) -> usize {
        if self.extended {
            128
        } else {
            64
        }
    }

    /// Checks the parameters for an image whose largest pixel value is `max_value`.
    ///
    /// Besides the obvious ranges, the box-filter responses are exact only while their true
    /// value fits in an `i32` (the integral image wraps modulo 2^32, see [`crate::integral`]):
    /// the largest Dxx, `2 l (2l - 1) max_value` for the largest lobe `l`, must stay below 2^31.
    /// With 16-bit input that allows the default 4 octaves of 4 layers (largest filter 195) and
    /// rejects, for example, 5 octaves of 3 layers (filter 291).
    pub fn validate_for(&self, max_value: u32) -> Result<(), SurfError> {
        let bad = |what: &str, why: String| {
            Err(SurfError::Parameter {
                name: what.to_string(),
                reason: why,
            })
        };
        if !self.threshold.is_finite() || self.threshold < 0.0 {
            return bad(
                "threshold",
                format!("must be finite and >= 0, got {}", self.threshold),
            );
        }
        if self.octaves == 0 || self.octaves > 10 {
            return bad("octaves", format!("must be 1..=10, got {}", self.octaves));
        }
        if self.layers < 3 || self.layers > 12 {
            return bad("layers", format!("must be 3..=12, got {}", self.layers));
        }
        if self.initial_step == 0 || self.initial_step > 8 {
            return bad(
                "initial_step",
                format!("must be 1..=8, got {}", self.initial_step),
            );
        }
        if !(self.max_interpolation_offset > 0.0 && self.max_interpolation_offset <= 2.0) {
            return bad(
                "max_interpolation_offset",
                format!("must be in (0, 2], got {}", self.max_interpolation_offset),
            );
        }
        // Box sums wrap modulo 2^32, so a response is exact when its true value fits in i32:
        // the largest is Dxx's (or Dyy's) two outer lobes at full intensity, middle lobe dark,
        // `2 l (2l - 1) max_value` for lobe length `l`; Dxy's `2 l^2 max_value` is smaller.
        let largest = self.filter_sizes.size(self.octaves - 1, self.layers - 1) as u64;
        let l = largest / 3;
        if 2 * l * (2 * l - 1) * max_value as u64 >= 1u64 << 31 {
            return bad(
                "octaves",
                format!(
                    "{} octaves x {} layers need a {largest}-pixel filter, too large for exact \
                     box-filter responses of {}-valued pixels",
                    self.octaves, self.layers, max_value
                ),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exactness_bound_on_filter_size() {
        let p = SurfParams::default();
        assert!(p.validate_for(65535).is_ok());
        assert!(p.validate_for(255).is_ok());
        let big = SurfParams {
            octaves: 5,
            layers: 3,
            ..SurfParams::default()
        };
        assert!(big.validate_for(65535).is_err(), "2*97*193*65535 > 2^31");
        assert!(big.validate_for(255).is_ok());
        let huge = SurfParams {
            octaves: 10,
            layers: 12,
            ..SurfParams::default()
        };
        assert!(huge.validate_for(255).is_err());
    }
}
