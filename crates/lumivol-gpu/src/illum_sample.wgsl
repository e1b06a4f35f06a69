// The illumination volume's lookup: a port of lumivol-cpu's IllumSampler (sample.rs), shared by
// the full-resolution ray caster (raycast.wgsl) and the multiresolution one (multires.wgsl).

// IllumSampler::interp: channel `ch` of the illumination volume, trilinear at its index-space
// position p (clamped into it), in the CPU's order (lumivol-core interp::lerp_xyz).
fn illum_channel(base: u32, f: vec3<f32>, ch: u32) -> f32 {
    let n = frame.illum_dims;
    let c = n.w;
    let sy = n.x;
    let sz = n.x * n.y;
    let v000 = illum[(base) * c + ch];
    let v100 = illum[(base + 1u) * c + ch];
    let v010 = illum[(base + sy) * c + ch];
    let v110 = illum[(base + sy + 1u) * c + ch];
    let v001 = illum[(base + sz) * c + ch];
    let v101 = illum[(base + sz + 1u) * c + ch];
    let v011 = illum[(base + sz + sy) * c + ch];
    let v111 = illum[(base + sz + sy + 1u) * c + ch];
    let x00 = v000 + f.x * (v100 - v000);
    let x10 = v010 + f.x * (v110 - v010);
    let x01 = v001 + f.x * (v101 - v001);
    let x11 = v011 + f.x * (v111 - v011);
    let y0 = x00 + f.y * (x10 - x00);
    let y1 = x01 + f.y * (x11 - x01);
    return y0 + f.z * (y1 - y0);
}

// IllumSampler::sample: the channels at index-space position p of the illumination volume; a
// 1-channel volume gives its value in all four lanes, a 3-channel one [r, g, b, 0].
fn illum_sample(p: vec3<f32>) -> vec4<f32> {
    let n = frame.illum_dims;
    let max_cell = n.xyz - vec3<u32>(2u);
    let x = min(max(p, vec3<f32>(0.0)), vec3<f32>(max_cell) + vec3<f32>(1.0));
    let i = min(vec3<u32>(x), max_cell);
    let f = x - vec3<f32>(i);
    let base = i.x + n.x * (i.y + n.y * i.z);
    if n.w == 1u {
        return vec4<f32>(illum_channel(base, f, 0u));
    }
    let rgb = vec3<f32>(illum_channel(base, f, 0u), illum_channel(base, f, 1u), illum_channel(base, f, 2u));
    if n.w == 3u {
        return vec4<f32>(rgb, 0.0);
    }
    return vec4<f32>(rgb, illum_channel(base, f, 3u));
}
