//! Simulated tilted views of the target: its features as a camera sees it from the side
//! (Morel and Yu's ASIFT sampling, 2009), mapped back into the target's coordinates.

use surfgrasp_surf::{Features, SurfParams};

use crate::error::{Error, Result};
use crate::features;
use crate::geometry::bilinear;
use crate::image_io::GrayImage;

/// Keypoints of a tilted view closer than this to the target's edge (target pixels) are
/// dropped: in the view the target is surrounded by a flat fill, and their filters would see
/// it.
const BORDER_MARGIN_PX: f32 = 8.0;

/// Adds the features of the target seen tilted: the image turned by `phi` and compressed by
/// `t` along the turned x axis (the affine view of a plane tilted by `acos(1/t)`, as in
/// Morel and Yu's ASIFT), with every keypoint mapped back into the target's coordinates.
pub(super) fn add_tilted_view(
    f: &mut Features,
    image: &GrayImage,
    params: &SurfParams,
    t: f32,
    phi: f32,
    name: &str,
) -> Result<()> {
    let (w, h) = (image.width(), image.height());
    let Some(v) = TiltedView::new(w, h, t, phi) else {
        return Ok(());
    };
    let (view, mask) = v.render(&image.to_u8(), w, h);
    let img = GrayImage::from_u8(v.width, v.height, view)?;
    let m = surfgrasp_surf::Mask {
        width: v.width,
        height: v.height,
        data: &mask,
    };
    let (g, _) = features::extract(&img, params, Some(m)).map_err(|e| Error::surf(name, e))?;
    let (inv, lo) = (v.inv, v.lo);
    for (i, kp) in g.keypoints.iter().enumerate() {
        let mut kp = *kp;
        let q = [kp.x + lo[0], kp.y + lo[1]];
        kp.x = inv[0][0] * q[0] + inv[0][1] * q[1];
        kp.y = inv[1][0] * q[0] + inv[1][1] * q[1];
        kp.scale *= t.sqrt();
        // The box filter of a keypoint spans about 3.75 s on each side (stretched up to t
        // along the compressed axis): it must not reach the fill beyond the target's edge.
        let reach = 3.75 * kp.scale * t.sqrt();
        if kp.x < reach
            || kp.y < reach
            || kp.x > w as f32 - 1.0 - reach
            || kp.y > h as f32 - 1.0 - reach
        {
            continue;
        }
        f.keypoints.push(kp);
        f.descriptors.extend_from_slice(g.descriptor(i));
    }
    Ok(())
}

/// A tilted view's geometry: view pixel `q` shows target point `inv (q + lo)`.
struct TiltedView {
    inv: [[f32; 2]; 2],
    lo: [f32; 2],
    width: usize,
    height: usize,
}

impl TiltedView {
    /// The view of a `w x h` target turned by `phi` and compressed by `t`: `q = A p` with
    /// `A = diag(1/t, 1) R(phi)`, shifted so that the target's corners fall inside; `None`
    /// when the view is under 64 pixels on a side.
    fn new(w: usize, h: usize, t: f32, phi: f32) -> Option<Self> {
        let (sn, cs) = phi.sin_cos();
        // q = A p + b with A = diag(1/t, 1) R(phi).
        let a = [[cs / t, -sn / t], [sn, cs]];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let inv = [
            [a[1][1] / det, -a[0][1] / det],
            [-a[1][0] / det, a[0][0] / det],
        ];
        let corners = [
            [0.0f32, 0.0],
            [w as f32 - 1.0, 0.0],
            [0.0, h as f32 - 1.0],
            [w as f32 - 1.0, h as f32 - 1.0],
        ];
        let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
        for c in corners {
            let q = [
                a[0][0] * c[0] + a[0][1] * c[1],
                a[1][0] * c[0] + a[1][1] * c[1],
            ];
            for i in 0..2 {
                lo[i] = lo[i].min(q[i]);
                hi[i] = hi[i].max(q[i]);
            }
        }
        let (vw, vh) = (
            (hi[0] - lo[0]).ceil() as usize + 1,
            (hi[1] - lo[1]).ceil() as usize + 1,
        );
        if vw.min(vh) < 64 {
            return None;
        }
        Some(TiltedView {
            inv,
            lo,
            width: vw,
            height: vh,
        })
    }

    /// The view of the target `src` (`w x h`) and the mask of its pixels whose neighbourhood
    /// lies inside the target.
    fn render(&self, src: &[u8], w: usize, h: usize) -> (Vec<u8>, Vec<u8>) {
        let (inv, lo, vw, vh) = (self.inv, self.lo, self.width, self.height);
        let mean = src.iter().map(|&v| v as f32).sum::<f32>() / src.len() as f32;
        let sample = |x: f32, y: f32| bilinear(src, w, h, x as f64, y as f64);
        let mut view = vec![0u8; vw * vh];
        let mut mask = vec![0u8; vw * vh];
        for j in 0..vh {
            for i in 0..vw {
                // Four samples across the output pixel along the compressed axis: a box filter
                // of the source over the t pixels it covers (anti-aliasing).
                let mut acc = 0.0;
                let mut inside = 0;
                for d in [-0.375f32, -0.125, 0.125, 0.375] {
                    let q = [i as f32 + lo[0] + d, j as f32 + lo[1]];
                    let p = [
                        inv[0][0] * q[0] + inv[0][1] * q[1],
                        inv[1][0] * q[0] + inv[1][1] * q[1],
                    ];
                    match sample(p[0], p[1]) {
                        Some(v) => {
                            acc += v;
                            inside += 1;
                        }
                        None => acc += mean,
                    }
                }
                view[j * vw + i] = (acc / 4.0).round().clamp(0.0, 255.0) as u8;
                // Keypoints need their neighbourhood inside the target: the fill beyond its edge
                // would answer as an edge the real scene does not have there.
                let q = [i as f32 + lo[0], j as f32 + lo[1]];
                let p = [
                    inv[0][0] * q[0] + inv[0][1] * q[1],
                    inv[1][0] * q[0] + inv[1][1] * q[1],
                ];
                let m = BORDER_MARGIN_PX;
                let deep = p[0] >= m
                    && p[1] >= m
                    && p[0] <= w as f32 - 1.0 - m
                    && p[1] <= h as f32 - 1.0 - m;
                mask[j * vw + i] = (inside == 4 && deep) as u8;
            }
        }
        (view, mask)
    }
}
