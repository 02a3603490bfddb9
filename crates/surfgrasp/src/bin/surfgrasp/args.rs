//! Command-line flags shared by several subcommands, mapped onto the library's parameter
//! structs (which hold the documented defaults).

use clap::Args;
use surf::SurfParams;

/// SURF settings; each maps onto a field of [`SurfParams`] (see its documentation).
#[derive(Args, Clone, Debug)]
pub struct SurfArgs {
    /// Hessian determinant threshold, in OpenCV's hessianThreshold units [default: 100]
    #[arg(long)]
    pub threshold: Option<f32>,
    /// Number of octaves [default: 4]
    #[arg(long)]
    pub octaves: Option<usize>,
    /// Filter sizes per octave (OpenCV's nOctaveLayers + 2) [default: 4]
    #[arg(long)]
    pub layers: Option<usize>,
    /// Sampling step of the first octave in pixels [default: 1]
    #[arg(long)]
    pub initial_step: Option<usize>,
    /// U-SURF: no orientation assignment
    #[arg(long)]
    pub upright: bool,
    /// 128-value descriptors instead of 64
    #[arg(long)]
    pub extended: bool,
    /// Keep at most N keypoints, strongest first
    #[arg(long, value_name = "N")]
    pub max_keypoints: Option<usize>,
}

impl SurfArgs {
    /// The parameters, starting from `base` and overriding what was given.
    pub fn params_from(&self, base: SurfParams) -> SurfParams {
        SurfParams {
            threshold: self.threshold.unwrap_or(base.threshold),
            octaves: self.octaves.unwrap_or(base.octaves),
            layers: self.layers.unwrap_or(base.layers),
            initial_step: self.initial_step.unwrap_or(base.initial_step),
            upright: self.upright || base.upright,
            extended: self.extended || base.extended,
            max_keypoints: self.max_keypoints.or(base.max_keypoints),
            ..base
        }
    }

    pub fn params(&self) -> SurfParams {
        self.params_from(SurfParams::default())
    }
}
