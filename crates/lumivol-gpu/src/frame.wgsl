// The shader's inputs and outputs: the frame uniforms and the bindings, shared by sample.wgsl,
// shading.wgsl and raycast.wgsl (raycast.rs joins them behind a generated prelude of the
// constants Rust and WGSL share), and by multires.wgsl, which binds only the uniforms, the τ
// tables, brick_ranges (holding its blocks' ranges), the illumination volume and the output.

// Mirrors `uniforms::FrameUniforms` (src/uniforms.rs). Camera vectors are RayGen's (scaled
// right/up), in world space and mapped to index space by world→index (`geometry
// .index_to_world_linear().inverse()`), computed in f64 on the CPU.
struct Frame {
    eye_index: vec4<f32>,
    forward_world: vec4<f32>,
    right_world: vec4<f32>,
    up_world: vec4<f32>,
    forward_index: vec4<f32>,
    right_index: vec4<f32>,
    up_index: vec4<f32>,
    grad_to_world_x: vec4<f32>,
    grad_to_world_y: vec4<f32>,
    grad_to_world_z: vec4<f32>,
    to_light: vec4<f32>,
    box_max: vec4<f32>,
    background: vec4<f32>,
    material: vec4<f32>,
    iso_color: vec4<f32>,
    occupied_lo: vec4<f32>,
    occupied_hi: vec4<f32>,
    illum_scale: vec4<f32>,
    illum_dims: vec4<u32>,
    width: u32,
    height: u32,
    row0: u32,
    rows: u32,
    skip: u32,
    ortho: u32,
    grid_x: u32,
    grid_y: u32,
    grid_z: u32,
    fine_word_offset: u32,
    fine_x: u32,
    fine_y: u32,
    fine_z: u32,
    raw_round: u32,
    dt: f32,
    step_vox: f32,
    ert: f32,
    raw_iso: f32,
    iso_sign: f32,
    raw_scale: f32,
    lut_raw_min: f32,
    lut_scale: f32,
    // The clip's half-spaces in use; the half-spaces [n, d] in index space, keeping n·p ≤ d
    // (IndexClip from RenderParams::clip).
    clip_count: u32,
    _pad1: u32,
    clip_planes: array<vec4<f32>, MAX_CLIP_PLANES>,
}

@group(0) @binding(0) var<uniform> frame: Frame;
// The voxels in their own precision where a format has it; `voxel` maps texels back to raw.
@group(0) @binding(1) var volume: texture_3d<f32>;
// [0, LUT_SIZE): τ as set, [r, g, b, α_ref]; [LUT_SIZE, 2·LUT_SIZE): for the step,
// premultiplied, [α_Δ·rgb, α_Δ] (TfLut::rgba and TfLut::for_step).
@group(0) @binding(2) var<storage, read> lut: array<vec4<f32>>;
// Per coarse brick, its raw value range (BrickGrid::ranges), for MIP skipping.
@group(0) @binding(3) var<storage, read> brick_ranges: array<vec2<f32>>;
// Occupancy bits, 32 per word: coarse bricks from word 0, fine bricks from fine_word_offset.
@group(0) @binding(4) var<storage, read> occupancy: array<u32>;
// The illumination volume (IllumVolume: 1, 3 or 4 interleaved channels, x fastest), or one
// dummy value when there is none.
@group(0) @binding(5) var<storage, read> illum: array<f32>;
@group(1) @binding(0) var<storage, read_write> out_color: array<vec4<f32>>;
// Ray parameter of the first contributing sample; −1 where there is none (infinity on the CPU).
@group(1) @binding(1) var<storage, read_write> out_depth: array<f32>;
