// The multiresolution ray caster: a port of lumivol-cpu's multires/sample.rs (MultiresSampler:
// block_of, level_of, sample, sample_multires, sample_block, gradient) and multires/march.rs
// (MarchCtx: block_exit, stride, march_dvr, shade, march_iso, march_mip), with the same function
// names and the same `// Step N:` comments, so that the CPU code reads as the specification of
// this one. Positions are voxel indices of the full-resolution volume; block b covers
// [b·B − ½, (b+1)·B − ½] per axis and its level-l sample i sits at b·B − ½ + (i + ½)·2ˡ.
//
// The module is joined from frame.wgsl (uniforms and bindings of group 0 and 1), ray.wgsl,
// illum_sample.wgsl, shading.wgsl and this file, behind the prelude raycast.rs generates
// (EMPTY_FLAG, MAX_LEVELS, INTERBLOCK_*, LUT_SIZE, MODE_*, SHADING_*, ... are not written here).
// No 3D texture is read: the volume lives only in the atlas, so its size is bounded by the
// storage buffers, not by max_texture_dimension_3d.

override MODE: u32 = MODE_DVR;
override SHADING: u32 = SHADING_NONE;

// Mirrors `multires::MultiresUniforms` (src/multires.rs): the BlockLayout, the atlas's
// Interblock mode, adaptive sampling, and the pages the atlas is split into.
struct Multires {
    // Voxels along x, y, z; w: voxels per block edge B.
    dims: vec4<u32>,
    // Blocks along x, y, z; w: levels per block.
    grid: vec4<u32>,
    interblock: u32,
    adaptive: u32,
    // Samples per atlas page: 2^page_shift.
    page_shift: u32,
    _pad0: u32,
}

@group(2) @binding(0) var<uniform> mr: Multires;
// Per block [offset, level | EMPTY_FLAG·empty] (Atlas::index).
@group(2) @binding(1) var<storage, read> block_index: array<vec2<u32>>;
// The atlas's samples (Atlas::data), 2^page_shift per page; unused pages hold a dummy value.
@group(2) @binding(2) var<storage, read> atlas0: array<f32>;
@group(2) @binding(3) var<storage, read> atlas1: array<f32>;
@group(2) @binding(4) var<storage, read> atlas2: array<f32>;
@group(2) @binding(5) var<storage, read> atlas3: array<f32>;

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

// ----------------------------------------------------------------------------------------------
// The rays (march.rs)
// ----------------------------------------------------------------------------------------------

// The ray parameter where the ray leaves block b's box [b·B − ½, (b+1)·B − ½].
fn block_exit(ray: IndexRay, b: vec3<u32>) -> f32 {
    let bs = f32(mr.dims.w);
    var far = 3.0e38;
    for (var a = 0u; a < 3u; a++) {
        if ray.d[a] == 0.0 {
            continue;
        }
        let lo = f32(b[a]) * bs - 0.5;
        let t0 = (lo - ray.o[a]) * ray.inv_d[a];
        let t1 = (lo + bs - ray.o[a]) * ray.inv_d[a];
        far = min(far, max(t0, t1));
    }
    return far;
}

// Samples to advance in a block at level l: 2ˡ with adaptive sampling, else 1.
fn stride(l: u32) -> u32 {
    if mr.adaptive != 0u {
        return 1u << min(l, MAX_LEVELS - 1u);
    }
    return 1u;
}

// Shades a premultiplied sample at p with the pipeline's model: the gradient of the
// multiresolution reconstruction, the illumination volume on its regular grid.
fn shade(p: vec3<f32>, c: vec4<f32>, ray: IndexRay) -> vec4<f32> {
    if SHADING == SHADING_NONE {
        return c;
    }
    var t = vec2<f32>(0.0);
    if SHADING == SHADING_PHONG || SHADING == SHADING_LAO_DIFFUSE || SHADING == SHADING_LAO_PHONG {
        let m = mat3x3<f32>(frame.grad_to_world_x.xyz, frame.grad_to_world_y.xyz, frame.grad_to_world_z.xyz);
        t = terms(m * gradient(p), frame.to_light.xyz, ray.to_eye);
    }
    var i = vec4<f32>(1.0);
    if SHADING != SHADING_PHONG {
        i = illum_sample(p * frame.illum_scale.xyz);
    }
    return combine(c, i, t.x, t.y);
}

// Direct volume rendering, front to back, over the sample grid t0 + k·Δt, k advancing by the
// block's stride. The τ tables: lut[0, LUT_SIZE) as set, then one premultiplied table per
// level l corrected for the step 2ˡ·Δt (lut.for_step(step·2ˡ)).
fn march_dvr(ray: IndexRay, t0: f32, t1: f32) -> RayResult {
    var r = no_hit();
    let dt = frame.dt;
    let n_full = u32((t1 - t0) / dt);
    var k = 0u;
    loop {
        if k > n_full {
            break;
        }
        let t = t0 + f32(k) * dt;
        let p = ray.o + ray.d * t;
        // Step 1: the block here; skip it to its exit when τ leaves it empty.
        let b = block_of(p);
        let lv = level_of(b);
        if lv.empty && frame.skip != 0u {
            let next = ceil_pos((block_exit(ray, b) - t0) / dt);
            k = max(next, k + 1u);
            continue;
        }
        // Step 2: reconstruct with interblock interpolation and classify, the opacity
        // corrected for the block's step (2ˡ·Δt with adaptive sampling).
        let m = stride(lv.l);
        let v = sample(p);
        let i = lut_index(v);
        let lvl = select(0u, lv.l, mr.adaptive != 0u);
        var c = lut[LUT_SIZE * (1u + lvl) + i];
        let here = k;
        k += m;
        if c.w <= 0.0 {
            continue;
        }
        // Step 3: a step cut short by the ray's exit is corrected exactly.
        // (With a stride of 1 that is the last sample, k = n_full, as at full resolution.)
        if here + m > n_full {
            let seg = t1 - t;
            if seg <= dt * 1e-4 {
                break;
            }
            let e = lut[i];
            let a = correct_opacity(e.w, frame.step_vox * seg / dt);
            c = vec4<f32>(e.xyz * a, a);
        }
        if !r.has_depth {
            r.depth = t;
            r.has_depth = true;
        }
        // Step 4: shade from the gradient and the illumination volume.
        c = shade(p, c, ray);
        // Step 5: composite front to back; stop once nearly opaque.
        r.rgba += c * (1.0 - r.rgba.w);
        if r.rgba.w >= frame.ert {
            break;
        }
    }
    return r;
}

fn inside_at(ray: IndexRay, t: f32) -> f32 {
    return (sample(ray.o + ray.d * t) - frame.raw_iso) * frame.iso_sign;
}

// Isosurface: the first sample at or beyond the iso-value, refined by bisection, shaded there;
// blocks whose range (brick_ranges holds the blocks' BlockStats::range) holds no value at or
// beyond it are skipped.
fn march_iso(ray: IndexRay, t0: f32, t1: f32) -> RayResult {
    let dt = frame.dt;
    let n = ceil_pos((t1 - t0) / dt);
    var k = 0u;
    var have_prev = false;
    var prev = 0.0;
    loop {
        if k > n {
            break;
        }
        let t = min(t0 + f32(k) * dt, t1);
        let p = ray.o + ray.d * t;
        let b = block_of(p);
        let rg = brick_ranges[linear(b)];
        let reach = select(rg.x <= frame.raw_iso, rg.y >= frame.raw_iso, frame.iso_sign > 0.0);
        if !reach && frame.skip != 0u {
            let next = max(ceil_pos((block_exit(ray, b) - t0) / dt), k + 1u);
            prev = t0 + f32(next - 1u) * dt;
            have_prev = true;
            k = next;
            continue;
        }
        if inside_at(ray, t) >= 0.0 {
            var th = t;
            if have_prev {
                var tl = prev;
                for (var j = 0u; j < BISECTION_STEPS; j++) {
                    let tm = 0.5 * (tl + th);
                    if inside_at(ray, tm) >= 0.0 {
                        th = tm;
                    } else {
                        tl = tm;
                    }
                }
            }
            return RayResult(shade(ray.o + ray.d * th, frame.iso_color, ray), th, true);
        }
        prev = t;
        have_prev = true;
        k += stride(level_of(b).l);
    }
    return no_hit();
}

// Maximum intensity projection, coloured by τ at the maximum.
fn march_mip(ray: IndexRay, t0: f32, t1: f32) -> RayResult {
    let sign = frame.iso_sign;
    let dt = frame.dt;
    var found = false;
    var best = 0.0;
    var depth = 0.0;
    let n = ceil_pos((t1 - t0) / dt);
    var k = 0u;
    loop {
        if k > n {
            break;
        }
        let t = min(t0 + f32(k) * dt, t1);
        let p = ray.o + ray.d * t;
        let v = sign * sample(p);
        if !found || v > best {
            best = v;
            depth = t;
            found = true;
        }
        k += stride(level_of(block_of(p)).l);
    }
    if !found {
        return no_hit();
    }
    let e = lut[lut_index(sign * best)];
    return RayResult(vec4<f32>(e.xyz * e.w, e.w), depth, true);
}

// MarchCtx::cast: one ray of the pipeline's mode.
fn cast_ray(ray: IndexRay) -> RayResult {
    let c = clip(ray.o, ray, frame.box_max.xyz);
    if c.z == 0.0 {
        return no_hit();
    }
    switch MODE {
        case MODE_ISO: {
            return march_iso(ray, c.x, c.y);
        }
        case MODE_MIP: {
            return march_mip(ray, c.x, c.y);
        }
        default: {
            return march_dvr(ray, c.x, c.y);
        }
    }
}

@compute @workgroup_size(WORKGROUP_SIZE, WORKGROUP_SIZE, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= frame.width || gid.y >= frame.rows {
        return;
    }
    // Step 1: the ray through the pixel centre (RayGen::ray), row 0 at the top, in index space.
    let ray = pixel_ray(gid.x, gid.y + frame.row0);
    // Step 2: cast it.
    let res = cast_ray(ray);
    // Step 3: composite over the background.
    write_pixel(gid.x + gid.y * frame.width, res);
}
