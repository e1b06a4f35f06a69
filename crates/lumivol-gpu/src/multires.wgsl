// The multiresolution ray caster: a port of lumivol-cpu's multires/sample.rs (MultiresSampler:
// block_of, level_of, sample, sample_multires, sample_block, gradient) and multires/march.rs
// (MarchCtx: block_exit, stride, march_dvr, shade, march_iso, march_mip), with the same function
// names and the same `// Step N:` comments, so that the CPU code reads as the specification of
// this one. Positions are voxel indices of the full-resolution volume; block b covers
// [b·B − ½, (b+1)·B − ½] per axis and its level-l sample i sits at b·B − ½ + (i + ½)·2ˡ.
//
// The module is joined from frame.wgsl (uniforms and bindings of group 0 and 1), ray.wgsl,
// illum_sample.wgsl, shading.wgsl, multires_sample.wgsl (the sampler) and this file (bindings of
// group 2 and the rays), behind the prelude raycast.rs generates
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
// Per block [offset, level | EMPTY_FLAG·empty | TRANSPARENT_FLAG·transparent] (Atlas::index).
@group(2) @binding(1) var<storage, read> block_index: array<vec2<u32>>;
// The atlas's samples (Atlas::data), 2^page_shift per page; unused pages hold a dummy value.
@group(2) @binding(2) var<storage, read> atlas0: array<f32>;
@group(2) @binding(3) var<storage, read> atlas1: array<f32>;
@group(2) @binding(4) var<storage, read> atlas2: array<f32>;
@group(2) @binding(5) var<storage, read> atlas3: array<f32>;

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
        // Step 1: the block here; skip it to its exit when it is empty (not stored) or,
        // with empty-space skipping, transparent.
        let b = block_of(p);
        let lv = march_entry(b, frame.skip != 0u);
        if lv.empty {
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
