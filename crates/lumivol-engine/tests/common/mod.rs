//! What the engine's tests share: a small built-in volume, a τ, an orbit camera and a view.

#![allow(dead_code)]

use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::phantom::Builtin;
use lumivol_core::render::{Mode, RenderParams, Shading};
use lumivol_core::{TransferFunction, Volume};
use lumivol_engine::{IllumParams, View};
use std::sync::Arc;

/// The ambient-occlusion scene at 24³.
pub fn volume() -> Arc<Volume> {
    Arc::new(Builtin::parse("ao-scene").unwrap().generate(24).unwrap())
}

/// A warm ramp whose opacity rises to `top` above a fifth of the range.
pub fn tf(top: f64) -> TransferFunction {
    TransferFunction::from_json_str(&format!(
        r#"{{"name": "t", "space": "normalized", "color": [[0, 1, 0.8, 0.6], [1, 1, 1, 1]],
            "opacity": [[0, 0], [0.2, 0], [1, {top}]], "emission": []}}"#
    ))
    .unwrap()
}

/// VTK's orbit at `azimuth` around the volume, fitting it.
pub fn camera(vol: &Volume, azimuth: f64) -> Camera {
    let (lo, hi) = vol.world_bounds();
    Camera::orbit(&Orbit { azimuth, ..Orbit::default() }, vol.world_center(), (hi - lo).length() * 0.5, 1.0)
}

/// A `size`² view of `vol` with `shading` in `mode`, small passes (LAO of `directions`
/// directions at half resolution, GLP segments of 8 voxels, a small DAO, 8 vicinity
/// directions).
pub fn view(vol: &Volume, shading: Shading, mode: Mode, directions: usize, size: usize) -> View {
    let lao = LaoParams {
        directions,
        radius: 6.0,
        samples: 6,
        resolution: Resolution::Half,
        ..LaoParams::default()
    };
    let mut illum = IllumParams { lao, ..IllumParams::default() };
    illum.glp.samples = 8;
    illum.glp.segment_length = 8.0;
    illum.dao.radius = 3.0;
    illum.dao.code_words = 16;
    illum.dao.train_samples = 4096;
    illum.vicinity.directions = 8;
    View {
        tf: tf(0.6),
        camera: camera(vol, 30.0),
        params: RenderParams {
            width: size,
            height: size,
            shading,
            mode,
            iso: 0.3,
            ..RenderParams::default()
        },
        illum,
        lod: None,
    }
}
