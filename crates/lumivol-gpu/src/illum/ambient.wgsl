// "Global + ambient lighting" (Hernell et al. 2008, §6): the light volume beside the LAO volume
// in one 4-channel volume for the ray caster, on the device. A port of lumivol-cpu's
// `illum/glp/ambient.rs` `global_ambient`, with its resampling (`medium.rs` `cell` and
// `trilinear_grid::<1>`) under the same names. One invocation per light voxel. resident.rs puts
// the generated prelude (RESIDENT_WORKGROUP_*, AMBIENT_*) first.
//
// out(x) = [I_a(x), L_r(x), L_g(x), L_b(x)],  I_a = 1 without an LAO volume.

// Mirrors `illum::resident::AmbientUniforms` (src/illum/resident.rs).
struct AmbientFrame {
    // Light-grid index → ambient-grid index: the columns of the linear part and the offset,
    // `a.geometry.world_to_index(light.geometry.index_to_world(p))` composed in f64 on the CPU.
    to_ambient_x: vec4<f32>,
    to_ambient_y: vec4<f32>,
    to_ambient_z: vec4<f32>,
    to_ambient_o: vec4<f32>,
    // Light voxels along x, y, z; AMBIENT_NONE, AMBIENT_SAME or AMBIENT_RESAMPLE.
    dims_x: u32,
    dims_y: u32,
    dims_z: u32,
    mode: u32,
    // Ambient voxels along x, y, z.
    ambient_x: u32,
    ambient_y: u32,
    ambient_z: u32,
    _pad0: u32,
}

@group(0) @binding(0) var<uniform> amb: AmbientFrame;
// The light L_rgb, 3 interleaved channels, x fastest.
@group(0) @binding(1) var<storage, read> light: array<f32>;
// The ambient (LAO) volume, 1 channel (one dummy value with AMBIENT_NONE).
@group(0) @binding(2) var<storage, read> ambient: array<f32>;
// [I_a, L_r, L_g, L_b] per light voxel, x fastest.
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

// `to_ambient`: the ambient-grid index of light voxel j (the same world point).
fn to_ambient(j: vec3<u32>) -> vec3<f32> {
    let p = vec3<f32>(j);
    return amb.to_ambient_o.xyz + amb.to_ambient_x.xyz * p.x + amb.to_ambient_y.xyz * p.y
        + amb.to_ambient_z.xyz * p.z;
}

// medium.rs `trilinear_grid::<1>` over the ambient volume at its index-space position p, with
// `cell`: p clamped into the grid, the cell's lower corner at most n − 2, the fractions within
// it; the corners summed in the CPU's order (z, then y, then x), weights wx·wy·wz
// (lumivol-core interp::weighted_sum).
fn trilinear_grid(p: vec3<f32>) -> f32 {
    let n = vec3<u32>(amb.ambient_x, amb.ambient_y, amb.ambient_z);
    let x = clamp(p, vec3<f32>(0.0), vec3<f32>(n - vec3<u32>(1u)));
    let c = min(vec3<u32>(x), n - vec3<u32>(2u));
    let f = x - vec3<f32>(c);
    let sy = n.x;
    let sz = n.x * n.y;
    var out_v = 0.0;
    for (var dz = 0u; dz < 2u; dz++) {
        let wz = select(1.0 - f.z, f.z, dz == 1u);
        for (var dy = 0u; dy < 2u; dy++) {
            let wy = select(1.0 - f.y, f.y, dy == 1u);
            for (var dx = 0u; dx < 2u; dx++) {
                let wx = select(1.0 - f.x, f.x, dx == 1u);
                let w = wx * wy * wz;
                let k = c.x + dx + sy * (c.y + dy) + sz * (c.z + dz);
                out_v += w * ambient[k];
            }
        }
    }
    return out_v;
}

@compute @workgroup_size(RESIDENT_WORKGROUP_X, RESIDENT_WORKGROUP_Y, RESIDENT_WORKGROUP_Z)
fn global_ambient_main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= amb.dims_x || id.y >= amb.dims_y || id.z >= amb.dims_z {
        return;
    }
    let i = id.x + amb.dims_x * (id.y + amb.dims_y * id.z);
    // Step 1: the ambient light I_a: 1 without an LAO volume, its voxel on the same grid,
    // resampled trilinearly at the same world point on another grid of the same box.
    var a = 1.0;
    if amb.mode == AMBIENT_SAME {
        a = ambient[i];
    } else if amb.mode == AMBIENT_RESAMPLE {
        a = trilinear_grid(to_ambient(id));
    }
    // Step 2: I_a, then the light's three channels.
    out[4u * i] = a;
    out[4u * i + 1u] = light[3u * i];
    out[4u * i + 2u] = light[3u * i + 1u];
    out[4u * i + 3u] = light[3u * i + 2u];
}
