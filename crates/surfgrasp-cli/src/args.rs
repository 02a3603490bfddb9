//! Command-line flags shared by several subcommands, mapped onto the library's parameter
//! structs (which hold the documented defaults).

use clap::Args;
use surfgrasp::detection::DetectParams;
use surfgrasp::homography::RansacParams;
use surfgrasp::matching::MatchParams;
use surfgrasp_surf::{DxyWeight, FilterSizes, SurfParams};

/// SURF settings; each maps onto a field of [`SurfParams`] (see its documentation).
#[derive(Args, Clone, Debug)]
pub struct SurfArgs {
    /// Hessian determinant threshold [default: 100]. In Bay's convention (the default) it
    /// keeps more points than OpenCV's hessianThreshold of the same number; with
    /// --convention opencv the determinant is OpenCV's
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
    /// Keep at most N keypoints, strongest first [default: 500000, a bound on what one image
    /// may cost]
    #[arg(long, value_name = "N")]
    pub max_keypoints: Option<usize>,
    /// The detector's determinant and octaves: Bay et al.'s, or OpenCV's (its weight of the
    /// mixed derivative, octaves that double), in which --threshold and --layers mean
    /// OpenCV's hessianThreshold and nOctaveLayers + 2 [default: bay]
    #[arg(long, value_enum)]
    pub convention: Option<ConventionArg>,
}

/// `--convention`: see [`surfgrasp_surf::DxyWeight`] and [`surfgrasp_surf::FilterSizes`].
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ConventionArg {
    Bay,
    Opencv,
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
            dxy_weight: match self.convention {
                None => base.dxy_weight,
                Some(ConventionArg::Bay) => DxyWeight::Bay,
                Some(ConventionArg::Opencv) => DxyWeight::OpenCv,
            },
            filter_sizes: match self.convention {
                None => base.filter_sizes,
                Some(ConventionArg::Bay) => FilterSizes::Bay,
                Some(ConventionArg::Opencv) => FilterSizes::OpenCv,
            },
            ..base
        }
    }

    pub fn params(&self) -> SurfParams {
        self.params_from(SurfParams::default())
    }
}

/// Recognition settings; each maps onto a field of [`DetectParams`] (see its documentation).
#[derive(Args, Clone, Debug)]
pub struct DetectArgs {
    /// Lowe's ratio test threshold [default: 0.8]
    #[arg(long)]
    pub ratio: Option<f32>,
    /// Keep only mutual nearest neighbours
    #[arg(long)]
    pub cross_check: bool,
    /// Compare descriptors of opposite Laplacian sign too
    #[arg(long)]
    pub no_laplacian_gate: bool,
    /// RANSAC inlier threshold in pixels [default: 3]
    #[arg(long)]
    pub ransac_threshold: Option<f64>,
    /// RANSAC confidence [default: 0.999]
    #[arg(long)]
    pub confidence: Option<f64>,
    /// RANSAC iteration cap [default: 5000]
    #[arg(long)]
    pub max_iterations: Option<usize>,
    /// RANSAC seed [default: 0]
    #[arg(long)]
    pub seed: Option<u64>,
    /// Fewest inliers for "found" [default: 12 for one image, 8 per view in stereo]
    #[arg(long)]
    pub min_inliers: Option<usize>,
}

impl DetectArgs {
    /// The parameters, checked: a ratio and a RANSAC threshold no recognition can work with
    /// are errors naming the flag.
    pub fn params(&self) -> anyhow::Result<DetectParams> {
        if let Some(r) = self.ratio.filter(|r| !(r.is_finite() && *r > 0.0)) {
            anyhow::bail!("--ratio must be a positive number, got {r}");
        }
        if let Some(t) = self
            .ransac_threshold
            .filter(|t| !(t.is_finite() && *t > 0.0))
        {
            anyhow::bail!("--ransac-threshold must be a positive number of pixels, got {t}");
        }
        let d = DetectParams::default();
        let (m, r) = (MatchParams::default(), RansacParams::default());
        Ok(DetectParams {
            matching: MatchParams {
                ratio: self.ratio.unwrap_or(m.ratio),
                cross_check: self.cross_check,
                laplacian_gate: !self.no_laplacian_gate,
            },
            ransac: RansacParams {
                threshold_px: self.ransac_threshold.unwrap_or(r.threshold_px),
                confidence: self.confidence.unwrap_or(r.confidence),
                max_iterations: self.max_iterations.unwrap_or(r.max_iterations),
                seed: self.seed.unwrap_or(r.seed),
                ..r
            },
            min_inliers: self.min_inliers.unwrap_or(d.min_inliers),
            ..d
        })
    }
}
