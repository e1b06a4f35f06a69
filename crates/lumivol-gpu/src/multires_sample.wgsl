// Sampling the packed multiresolution volume: a port of lumivol-cpu's multires/sample.rs
// (MultiresSampler) under the same names and step comments; part of multires.wgsl's module,
// reading its group-2 bindings (mr, block_index, atlas0 … atlas3).

// Atlas sample i, from its page.
fn atlas_at(i: u32) -> f32 {
    let j = i & ((1u << mr.page_shift) - 1u);
    switch i >> mr.page_shift {
        case 0u: {
            return atlas0[j];
        }
        case 1u: {
            return atlas1[j];
        }
        case 2u: {
            return atlas2[j];
        }
        default: {
            return atlas3[j];
        }
    }
}

// BlockLayout::linear: x fastest.
fn linear(b: vec3<u32>) -> u32 {
    return b.x + mr.grid.x * (b.y + mr.grid.y * b.z);
}

// The block holding p (clamped into the grid), as grid coordinates.
fn block_of(p: vec3<f32>) -> vec3<u32> {
    let b = f32(mr.dims.w);
    return min(vec3<u32>(max((p + vec3<f32>(0.5)) / b, vec3<f32>(0.0))), mr.grid.xyz - vec3<u32>(1u));
}

struct Level {
    l: u32,
    empty: bool,
}

// Block b's level and whether τ left it empty.
fn level_of(b: vec3<u32>) -> Level {
    let e = block_index[linear(b)].y;
    return Level(e & 0xffu, (e & EMPTY_FLAG) != 0u);
}

// Block b's level and whether rays skip it: always when it is empty (not stored), and when τ
// leaves it transparent if skip_transparent (empty-space skipping).
fn march_entry(b: vec3<u32>, skip_transparent: bool) -> Level {
    let e = block_index[linear(b)].y;
    let skip = (e & EMPTY_FLAG) != 0u || (skip_transparent && (e & TRANSPARENT_FLAG) != 0u);
    return Level(e & 0xffu, skip);
}

// The reconstructed value at p under the atlas's Interblock mode.
fn sample(p: vec3<f32>) -> f32 {
    if mr.interblock == INTERBLOCK_PADDED {
        return sample_block(block_of(p), p);
    }
    return sample_multires(p);
}

fn block_exists(b: vec3<i32>) -> bool {
    return all(b >= vec3<i32>(0)) && all(b < vec3<i32>(mr.grid.xyz));
}

// Half a sample spacing of block b's level.
fn half_spacing(b: vec3<i32>) -> f32 {
    return 0.5 * f32(1u << level_of(vec3<u32>(b)).l);
}

// Interblock interpolation at p (Ljung, Lundström, Ynnerman 2006).
fn sample_multires(p: vec3<f32>) -> f32 {
    let bs = f32(mr.dims.w);
    // Step 1: inside the home block's own samples (at least half a sample spacing from
    // every face toward a neighbour) no neighbour has weight: one trilinear lookup.
    let home = block_of(p);
    let lh = level_of(home).l;
    let h = f32(1u << lh);
    let s = f32(mr.dims.w >> lh);
    var inner = true;
    for (var a = 0u; a < 3u; a++) {
        let u = (p[a] - (f32(home[a]) * bs - 0.5)) / h - 0.5;
        inner = inner && u >= 0.0 && u <= s - 1.0;
    }
    if inner {
        return sample_block(home, p);
    }
    // Step 2: the (up to) 8 blocks whose centres surround p: lo and lo + 1 per axis.
    let lo = vec3<i32>(floor((p + vec3<f32>(0.5)) / bs - vec3<f32>(0.5)));
    var sum = 0.0;
    var wsum = 0.0;
    for (var k = 0u; k < 8u; k++) {
        let bits = vec3<u32>(k & 1u, (k >> 1u) & 1u, k >> 2u);
        let b = lo + vec3<i32>(bits);
        if !block_exists(b) {
            continue;
        }
        // Step 3: the weight, a product over axes of a ramp across the face between b and
        // its partner along that axis: from the lower block's last sample (x_f − δ_L) to the
        // upper block's first (x_f + δ_U), δ half a sample spacing of each.
        var w = 1.0;
        for (var a = 0u; a < 3u; a++) {
            var partner = b;
            partner[a] = lo[a] + 1 - i32(bits[a]);
            if !block_exists(partner) {
                continue;
            }
            var lower = b;
            var upper = partner;
            if bits[a] == 1u {
                lower = partner;
                upper = b;
            }
            let dl = half_spacing(lower);
            let du = half_spacing(upper);
            let face = f32(lo[a] + 1) * bs - 0.5;
            let t = clamp((p[a] - (face - dl)) / (dl + du), 0.0, 1.0);
            w *= select(1.0 - t, t, bits[a] == 1u);
        }
        if w > 0.0 {
            // Step 4: each block sampled at p clamped to its own samples.
            sum += w * sample_block(vec3<u32>(b), p);
            wsum += w;
        }
    }
    if wsum > 0.0 {
        return sum / wsum;
    }
    return sample_block(home, p);
}

// Block b alone at p: trilinear in its own samples, clamped to them (Interblock::Blend), or in
// its padded slot of (s + 2)³ samples with a one-sample border (Interblock::Padded), in the
// CPU's order of operations (lumivol-core interp::lerp_xyz).
fn sample_block(b: vec3<u32>, p: vec3<f32>) -> f32 {
    let e = block_index[linear(b)];
    let l = e.y & 0xffu;
    let s = mr.dims.w >> l;
    let h = f32(1u << l);
    let bs = f32(mr.dims.w);
    var edge = s;
    var shift = -0.5;
    if mr.interblock == INTERBLOCK_PADDED {
        edge = s + 2u;
        shift = 0.5;
    }
    if edge == 1u {
        return atlas_at(e.x);
    }
    // Position in the slot's sample grid, clamped to it.
    let top = f32(edge - 1u);
    let u = clamp((p - (vec3<f32>(b) * bs - vec3<f32>(0.5))) / h + vec3<f32>(shift), vec3<f32>(0.0), vec3<f32>(top));
    let c = min(vec3<u32>(u), vec3<u32>(edge - 2u));
    let f = u - vec3<f32>(c);
    let sy = edge;
    let sz = edge * edge;
    let base = e.x + c.x + sy * c.y + sz * c.z;
    let v000 = atlas_at(base);
    let v100 = atlas_at(base + 1u);
    let v010 = atlas_at(base + sy);
    let v110 = atlas_at(base + sy + 1u);
    let v001 = atlas_at(base + sz);
    let v101 = atlas_at(base + sz + 1u);
    let v011 = atlas_at(base + sz + sy);
    let v111 = atlas_at(base + sz + sy + 1u);
    let x00 = v000 + f.x * (v100 - v000);
    let x10 = v010 + f.x * (v110 - v010);
    let x01 = v001 + f.x * (v101 - v001);
    let x11 = v011 + f.x * (v111 - v011);
    let y0 = x00 + f.y * (x10 - x00);
    let y1 = x01 + f.y * (x11 - x01);
    return y0 + f.z * (y1 - y0);
}

// The index-space gradient at p by central differences of sample one sample spacing of the
// home block either side (one voxel at full resolution), one-sided at the volume's faces.
fn gradient(p: vec3<f32>) -> vec3<f32> {
    let d = f32(1u << level_of(block_of(p)).l);
    var g = vec3<f32>(0.0);
    for (var a = 0u; a < 3u; a++) {
        let lo = max(p[a] - d, 0.0);
        let hi = min(p[a] + d, frame.box_max[a]);
        var q0 = p;
        var q1 = p;
        q0[a] = lo;
        q1[a] = hi;
        if hi > lo {
            g[a] = (sample(q1) - sample(q0)) / (hi - lo);
        }
    }
    return g;
}
