//! The structs shared with WGSL, laid out as the shader reads them.
//!
//! Every struct here is `#[repr(C)]` and [`bytemuck::Pod`], has a compile-time size check, and
//! names the shader struct that mirrors it. Vectors are `[f32; 4]` (a WGSL `vec4<f32>`, 16-byte
//! aligned) and scalars come in groups of four, so the Rust and WGSL layouts agree without
//! hidden padding.

use bytemuck::{Pod, Zeroable};
use lumivol_core::camera::{Camera, Projection};
use lumivol_core::clip::MAX_HALFSPACES;
use lumivol_core::render::{Light, RenderParams};
use lumivol_core::volume::VolumeInfo;

/// One frame's parameters: camera, lighting, step, and the constants of the volume and its
/// grid (the mode and shading model are the pipeline's override constants). Mirrors
/// `struct Frame` in `frame.wgsl`. Rewritten on every render (and per band
/// of rows); nothing else changes when only the camera moves.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct FrameUniforms {
    /// Perspective: the eye in index space (every ray's origin); orthographic: the view centre.
    pub eye_index: [f32; 4],
    /// RayGen's unit forward vector, world.
    pub forward_world: [f32; 4],
    /// RayGen's right vector scaled to the half-width, world.
    pub right_world: [f32; 4],
    /// RayGen's up vector scaled to the half-height, world.
    pub up_world: [f32; 4],
    /// `forward_world` mapped to index space (world→index linear part).
    pub forward_index: [f32; 4],
    /// `right_world` mapped to index space.
    pub right_index: [f32; 4],
    /// `up_world` mapped to index space.
    pub up_index: [f32; 4],
    /// Columns of `(D·diag(s))^{-T}`: maps an index-space gradient to world space.
    pub grad_to_world_x: [f32; 4],
    /// Second column.
    pub grad_to_world_y: [f32; 4],
    /// Third column.
    pub grad_to_world_z: [f32; 4],
    /// Unit vector toward the light, world.
    pub to_light: [f32; 4],
    /// Index-space upper corner of the box, `n − 1` per axis.
    pub box_max: [f32; 4],
    /// Background RGBA.
    pub background: [f32; 4],
    /// ambient, diffuse, specular, shininess.
    pub material: [f32; 4],
    /// Premultiplied colour of the isosurface, `[r, g, b, 1]`.
    pub iso_color: [f32; 4],
    /// Lower corner of the index-space box around the DVR-occupied bricks
    /// (`Occupancy::bounding_box`); w = 1 when there is one, 0 when no brick is occupied.
    pub occupied_lo: [f32; 4],
    /// Upper corner of that box.
    pub occupied_hi: [f32; 4],
    /// Data index → illumination-volume index, per axis: `(m − 1)/(n − 1)`.
    pub illum_scale: [f32; 4],
    /// The illumination volume's dimensions and channel count (0 when there is none).
    pub illum_dims: [u32; 4],
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// First image row of this band.
    pub row0: u32,
    /// Rows in this band.
    pub rows: u32,
    /// Empty-space skipping on (1) or off (0).
    pub skip: u32,
    /// Orthographic projection (1) or perspective (0).
    pub ortho: u32,
    /// Coarse bricks along x.
    pub grid_x: u32,
    /// Coarse bricks along y.
    pub grid_y: u32,
    /// Coarse bricks along z.
    pub grid_z: u32,
    /// Word where the fine occupancy bits start in the occupancy buffer.
    pub fine_word_offset: u32,
    /// Fine bricks along x.
    pub fine_x: u32,
    /// Fine bricks along y.
    pub fine_y: u32,
    /// Fine bricks along z.
    pub fine_z: u32,
    /// 1 when texels are normalised integers to round back after scaling.
    pub raw_round: u32,
    /// World step Δt.
    pub dt: f32,
    /// Step in reference lengths.
    pub step_vox: f32,
    /// Early ray termination threshold.
    pub ert: f32,
    /// Raw iso-value.
    pub raw_iso: f32,
    /// The sign that makes "inside" positive.
    pub iso_sign: f32,
    /// Texel value × `raw_scale` = raw value (255 for R8Unorm, 1 for R32Float, …).
    pub raw_scale: f32,
    /// `TfLut::raw_min`.
    pub lut_raw_min: f32,
    /// `TfLut::scale`.
    pub lut_scale: f32,
    /// The clip's half-spaces in use (`clip_planes`).
    pub clip_count: u32,
    /// Padding to a 16-byte boundary.
    pub _pad: u32,
    /// The clip's half-spaces `[n, d]` in index space, keeping `n·p ≤ d`
    /// (`lumivol_core::clip::IndexClip`, from `RenderParams::clip`); the first `clip_count` are
    /// used by the ray caster (`clip_segment` in ray.wgsl). The multiresolution caster does not
    /// read them (the engine refuses a clip with a level of detail).
    pub clip_planes: [[f32; 4]; MAX_HALFSPACES],
}

const _: () = assert!(std::mem::size_of::<FrameUniforms>() == 400 + 16 * MAX_HALFSPACES);

/// Extends a 3-vector to a WGSL `vec4<f32>` with w = 0.
pub(crate) fn v4(v: glam::DVec3) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, 0.0]
}

/// The uniforms every caster fills alike from the volume's geometry, the camera and the
/// parameters (camera vectors, light, material, box, step, τ's lookup); the brick grid's,
/// occupancy's, illumination's and texture's fields are left zero for the caster to set.
pub(crate) fn view_uniforms(
    vol: &VolumeInfo,
    camera: &Camera,
    p: &RenderParams,
    raw_iso: f32,
    iso_color: [f32; 4],
    lut_raw_min: f32,
    lut_scale: f32,
) -> FrameUniforms {
    let geo = &vol.geometry;
    let w2i = geo.index_to_world_linear().inverse();
    let g2w = w2i.transpose();
    let rays = camera.rays(p.width, p.height);
    let to_light = match p.light {
        Light::Headlight => -rays.forward,
        Light::Directional { direction } => direction.normalize(),
    };
    let m = p.material;
    let b = vol.dims.map(|n| (n - 1) as f32);
    let (clip_planes, clip_count) = p.clip.in_index_space(geo).to_f32();
    FrameUniforms {
        eye_index: v4(w2i * (rays.eye - geo.origin)),
        forward_world: v4(rays.forward),
        right_world: v4(rays.right),
        up_world: v4(rays.up),
        forward_index: v4(w2i * rays.forward),
        right_index: v4(w2i * rays.right),
        up_index: v4(w2i * rays.up),
        grad_to_world_x: v4(g2w.x_axis),
        grad_to_world_y: v4(g2w.y_axis),
        grad_to_world_z: v4(g2w.z_axis),
        to_light: v4(to_light),
        box_max: [b[0], b[1], b[2], 0.0],
        background: p.background,
        material: [m.ambient, m.diffuse, m.specular, m.shininess],
        iso_color,
        width: p.width as u32,
        height: p.height as u32,
        row0: 0,
        rows: p.height as u32,
        skip: p.empty_space_skipping as u32,
        ortho: matches!(camera.projection, Projection::Orthographic { .. }) as u32,
        dt: (p.step * geo.spacing.min_element()) as f32,
        step_vox: p.step as f32,
        ert: p.ert_threshold,
        raw_iso,
        iso_sign: p.mode.projection_sign(vol.rescale.slope),
        lut_raw_min,
        lut_scale,
        clip_count: clip_count as u32,
        clip_planes,
        ..FrameUniforms::zeroed()
    }
}

/// `FrameUniforms::illum_scale` for an illumination volume of `illum` = (dims, channels) over
/// a volume of `dims`: `(m − 1)/(n − 1)` per axis.
pub(crate) fn illum_scale(illum: Option<([usize; 3], usize)>, dims: [usize; 3]) -> [f32; 4] {
    match illum {
        Some((m, _)) => {
            let s = |a: usize| (m[a] - 1) as f32 / (dims[a] - 1) as f32;
            [s(0), s(1), s(2), 0.0]
        }
        None => [0.0; 4],
    }
}

/// `FrameUniforms::illum_dims`: dimensions and channels, `[2, 2, 2, 0]` when there is none.
pub(crate) fn illum_dims(illum: Option<([usize; 3], usize)>) -> [u32; 4] {
    match illum {
        Some((m, c)) => [m[0] as u32, m[1] as u32, m[2] as u32, c as u32],
        None => [2, 2, 2, 0],
    }
}
