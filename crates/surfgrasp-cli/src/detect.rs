//! `surfgrasp detect`: SURF keypoints of one image.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use surfgrasp::report::{DetectImage, DetectReport};
use surfgrasp::{features, image_io, npy, GrayImage};
use surfgrasp_synth as synth;
use surfgrasp_viz::draw;

use surfgrasp_cli::args::SurfArgs;

#[derive(Args)]
pub struct DetectArgs {
    /// Image file (PNG, JPEG, PNM, BMP, TIFF; colour is converted to luma). Omitted: the
    /// built-in 640x480 sample texture.
    pub image: Option<PathBuf>,
    #[command(flatten)]
    pub surf: SurfArgs,
    /// Keep only keypoints where this grey image (same size) is non-zero
    #[arg(long, value_name = "MASK.png")]
    pub mask: Option<PathBuf>,
    /// Print one JSON object to stdout
    #[arg(long)]
    pub json: bool,
    /// Draw the keypoints (circles of radius 3.75 s with an orientation tick) into a PNG
    #[arg(long, value_name = "OUT.png")]
    pub overlay: Option<PathBuf>,
    /// Write the descriptors as a float32 NumPy array of shape (keypoints, 64 or 128)
    #[arg(long, value_name = "FILE.npy")]
    pub descriptors: Option<PathBuf>,
}

/// Seed of the built-in sample image.
pub const SAMPLE_SEED: u64 = 2017;

pub fn run(a: DetectArgs) -> Result<()> {
    let (image, path) = match &a.image {
        Some(p) => (image_io::load_gray(p)?, p.display().to_string()),
        None => {
            let (w, h) = (640, 480);
            (
                GrayImage::from_u8(w, h, synth::texture::texture_u8(w, h, SAMPLE_SEED))?,
                "<built-in sample>".to_string(),
            )
        }
    };
    let params = a.surf.params();
    let mask = match &a.mask {
        Some(p) => {
            let m = image_io::load_gray(p)?;
            if (m.width(), m.height()) != (image.width(), image.height()) {
                anyhow::bail!(
                    "{}: mask is {}x{}, the image {}x{}",
                    p.display(),
                    m.width(),
                    m.height(),
                    image.width(),
                    image.height()
                );
            }
            Some(m.to_u8())
        }
        None => None,
    };
    let mask_ref = mask.as_deref().map(|data| surfgrasp_surf::Mask {
        width: image.width(),
        height: image.height(),
        data,
    });
    let (f, timing) = features::extract(&image, &params, mask_ref).with_context(|| path.clone())?;
    // One image per call: the buffers kept for a next frame would only add to the peak of the
    // output written below (on a 4096x3072 image, 277 MB instead of 248).
    surfgrasp_surf::release_thread_buffers();
    if let Some(out) = &a.descriptors {
        std::fs::write(
            out,
            npy::f32_matrix(f.len(), f.descriptor_len, &f.descriptors),
        )
        .with_context(|| format!("{}: cannot write", out.display()))?;
    }
    if let Some(out) = &a.overlay {
        let mut rgb = draw::gray_to_rgb(image.width(), image.height(), &image.to_u8());
        draw::draw_keypoints(&mut rgb, &f.keypoints);
        rgb.save(out)
            .with_context(|| format!("{}: cannot write the overlay", out.display()))?;
    }
    if a.json {
        let described = DetectImage {
            path: path.clone(),
            width: image.width(),
            height: image.height(),
            bit_depth: image.bit_depth(),
        };
        crate::print_json(&DetectReport::new(described, &params, &f, timing))?;
    } else {
        let pos = f.keypoints.iter().filter(|k| k.laplacian_sign < 0).count();
        println!(
            "{path}: {}x{} px, {} keypoints ({} bright / {} dark blobs), {}-value descriptors",
            image.width(),
            image.height(),
            f.len(),
            pos,
            f.len() - pos,
            f.descriptor_len
        );
        println!(
            "time: {:.2} ms (integral {:.2}, detect {:.2}, describe {:.2}); threads {}",
            timing.total,
            timing.integral,
            timing.detect,
            timing.describe,
            rayon::current_num_threads()
        );
    }
    Ok(())
}
