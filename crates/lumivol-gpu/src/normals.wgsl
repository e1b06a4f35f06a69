// The precomputed normals (Gradient::Precomputed): a port of lumivol-cpu's normals.rs and of
// lumivol-core's normals::decode, with the same function names. The normal texture holds the
// core's octahedral codes (NormalVolume, built on the CPU by the same code as the CPU
// renderer's and uploaded); shade_table_new lights every code once per frame, as
// ShadeTable::new does, and the ray loops interpolate the terms of a cell's 8 corner codes.
//
// NORMAL_LEVELS, NORMAL_CODES and SHADE_TABLE_WORKGROUP come from the generated prelude.

// The octahedral code of every voxel (NormalVolume::codes, x fastest); a 1×1×1 dummy while the
// frame does not use them.
@group(2) @binding(0) var normals: texture_3d<u32>;
// ShadeTable: the lighting terms (d, s) of every code for this frame's light, view direction
// and material, written by shade_table_new, read by the ray loops.
@group(2) @binding(1) var<storage, read_write> shade_table: array<vec2<f32>>;

// f32::signum: ±1 by the sign bit (WGSL's sign gives 0 at 0).
fn signum(x: f32) -> f32 {
    return select(1.0, -1.0, (bitcast<u32>(x) >> 31u) != 0u);
}

// normals::decode: the unit vector of an octahedral code; code 0 (no normal) gives the zero
// vector, as ShadeTable::new's unwrap_or(Vec3::ZERO).
fn decode(code: u32) -> vec3<f32> {
    if code == 0u {
        return vec3<f32>(0.0);
    }
    let c = code - 1u;
    var x = f32(c % NORMAL_LEVELS) / f32(NORMAL_LEVELS - 1u) * 2.0 - 1.0;
    var y = f32(c / NORMAL_LEVELS) / f32(NORMAL_LEVELS - 1u) * 2.0 - 1.0;
    let z = 1.0 - abs(x) - abs(y);
    if z < 0.0 {
        let fx = (1.0 - abs(y)) * signum(x);
        y = (1.0 - abs(x)) * signum(y);
        x = fx;
    }
    // glam's normalize: times the reciprocal of the length.
    let v = vec3<f32>(x, y, z);
    return v * (1.0 / sqrt(dot(v, v)));
}

// ShadeTable::new: the lighting terms of code gid.x for the frame's light toward to_light seen
// from the camera's direction (one view direction for the whole frame, as on the CPU).
@compute @workgroup_size(SHADE_TABLE_WORKGROUP, 1, 1)
fn shade_table_new(@builtin(global_invocation_id) gid: vec3<u32>) {
    let code = gid.x;
    if code >= NORMAL_CODES {
        return;
    }
    shade_table[code] = terms(decode(code), frame.to_light.xyz, -frame.forward_world.xyz);
}

// glam's lerp, a·(1 − t) + b·t (the CPU's corner_terms).
fn lerp_terms(a: vec2<f32>, b: vec2<f32>, t: f32) -> vec2<f32> {
    return a * (1.0 - t) + b * t;
}

// The table entry of voxel c's code.
fn corner_entry(c: vec3<u32>) -> vec2<f32> {
    return shade_table[textureLoad(normals, vec3<i32>(c), 0).x];
}

// NormalVolume::terms_in_cell: the table entries of the cell's 8 corner codes, interpolated
// trilinearly (lerp along x, then y, then z, as corner_terms).
fn terms_in_cell(cell: Cell) -> vec2<f32> {
    let b = cell.c;
    let f = cell.f;
    let x00 = lerp_terms(corner_entry(b), corner_entry(b + vec3<u32>(1u, 0u, 0u)), f.x);
    let x10 = lerp_terms(corner_entry(b + vec3<u32>(0u, 1u, 0u)), corner_entry(b + vec3<u32>(1u, 1u, 0u)), f.x);
    let x01 = lerp_terms(corner_entry(b + vec3<u32>(0u, 0u, 1u)), corner_entry(b + vec3<u32>(1u, 0u, 1u)), f.x);
    let x11 = lerp_terms(corner_entry(b + vec3<u32>(0u, 1u, 1u)), corner_entry(b + vec3<u32>(1u, 1u, 1u)), f.x);
    return lerp_terms(lerp_terms(x00, x10, f.y), lerp_terms(x01, x11, f.y), f.z);
}

// NormalVolume::sample_terms: terms_in_cell in the cell holding p (clamped).
fn sample_terms(p: vec3<f32>) -> vec2<f32> {
    return terms_in_cell(cell_coords(p));
}
