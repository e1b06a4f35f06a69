// The LAO estimate on the device (GpuLaoPass::illum_on_gpu), what GpuLaoPass::volume computes
// on the host from the running sum read back:
//
// I(x) = I_bias + (1/k_done)·Σ_{k done} w_k·I_k(x)            (before any direction: 1 + I_bias)
//
// The running sum's slabs have been copied into the output; one invocation per LAO voxel turns
// its sum into the estimate in place, with the host's f32 operations (offset + sum·scale, offset
// and scale formed in f32 on the CPU). resident.rs puts the generated prelude
// (RESIDENT_WORKGROUP_*) first.

// Mirrors `illum::resident::EstimateUniforms` (src/illum/resident.rs).
struct EstimateFrame {
    // LAO voxels along x, y, z; w unused.
    dims: vec4<u32>,
    // I_bias (1 + I_bias before any direction).
    offset: f32,
    // 1/k_done (0 before any direction).
    scale: f32,
    _pad0: f32,
    _pad1: f32,
}

@group(0) @binding(0) var<uniform> est: EstimateFrame;
// Σ w_k·I_k per LAO voxel (x fastest) on entry, the estimate I on exit.
@group(0) @binding(1) var<storage, read_write> values: array<f32>;

@compute @workgroup_size(RESIDENT_WORKGROUP_X, RESIDENT_WORKGROUP_Y, RESIDENT_WORKGROUP_Z)
fn estimate_main(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = est.dims;
    if id.x >= n.x || id.y >= n.y || id.z >= n.z {
        return;
    }
    let i = id.x + n.x * (id.y + n.y * id.z);
    // Step 1: the mean over the directions done, plus the bias.
    values[i] = est.offset + values[i] * est.scale;
}
