//! A whole synthetic set rendered: the classic scenes of one target ([`crate::workspace`])
//! or the scenes with several ([`crate::several`]).

use rayon::prelude::*;

use crate::workspace::{face_texture, render_scene, scene_count, RenderedScene, SynthParams};

/// Renders every scene of a set (scenes in parallel; each scene is deterministic alone).
pub fn render_set(p: &SynthParams, progress: &(dyn Fn() + Sync)) -> Vec<RenderedScene> {
    let face = face_texture(p);
    let faces = (p.targets > 0).then(|| crate::several::target_textures(p));
    (0..scene_count(p))
        .into_par_iter()
        .map(|i| {
            let s = match &faces {
                Some(faces) => crate::several::render_scene(p, faces, i),
                None => render_scene(p, &face, i),
            };
            progress();
            s
        })
        .collect()
}
