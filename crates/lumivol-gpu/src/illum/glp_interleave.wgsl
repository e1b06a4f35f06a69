// The GLP light volume on the device (GpuGlpPass::compute_on_gpu) without scattering: the
// direct light lies in three planes (R, G, B, one f32 per light voxel each), which
// GpuGlpPass::compute reads back and interleaves on the host as the CPU lays the light out
// (RGB per voxel, x fastest). One invocation per light voxel does the same on the device.
// resident.rs puts the generated prelude (RESIDENT_WORKGROUP_*) first.

// Mirrors `illum::resident::InterleaveUniforms` (src/illum/resident.rs).
struct InterleaveFrame {
    // Light voxels along x, y, z; w unused.
    dims: vec4<u32>,
}

@group(0) @binding(0) var<uniform> il: InterleaveFrame;
@group(0) @binding(1) var<storage, read> plane_r: array<f32>;
@group(0) @binding(2) var<storage, read> plane_g: array<f32>;
@group(0) @binding(3) var<storage, read> plane_b: array<f32>;
// RGB per light voxel, x fastest.
@group(0) @binding(4) var<storage, read_write> rgb: array<f32>;

@compute @workgroup_size(RESIDENT_WORKGROUP_X, RESIDENT_WORKGROUP_Y, RESIDENT_WORKGROUP_Z)
fn interleave_main(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = il.dims;
    if id.x >= n.x || id.y >= n.y || id.z >= n.z {
        return;
    }
    let i = id.x + n.x * (id.y + n.y * id.z);
    rgb[3u * i] = plane_r[i];
    rgb[3u * i + 1u] = plane_g[i];
    rgb[3u * i + 2u] = plane_b[i];
}
