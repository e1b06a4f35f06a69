// The GPU ray caster: a port of lumivol-cpu's raycast.rs, with the same function names and the
// same `// Step N:` comments, so that the CPU code reads as the specification of this one. One
// invocation per pixel; everything happens in voxel-index space, positions and the step
// exactly as on the CPU. Its module is joined from frame.wgsl (inputs), ray.wgsl (the ray and the
// pixel, shared with multires.wgsl), sample.wgsl (port of sample.rs), illum_sample.wgsl,
// shading.wgsl (port of shading.rs), normals.wgsl (port of normals.rs) and this file.
//
// The constants WORKGROUP_SIZE, BRICK, FINE, LUT_SIZE, BISECTION_STEPS, MODE_*, SHADING_* and
// GRADIENT_* come from a prelude that raycast.rs generates from the Rust constants: they are
// not written here.

// The mode, the shading model and the gradient are fixed per pipeline (override constants, set
// by raycast.rs), so that each pipeline holds only its own loop: the dead shading code alone
// made lavapipe run unshaded DVR 3× slower.
override MODE: u32 = MODE_DVR;
override SHADING: u32 = SHADING_NONE;
// GRADIENT_PRECOMPUTED: the lighting terms from the precomputed normals' shade table, as the
// CPU's FrameCtx::normals; GRADIENT_CENTRAL: central differences at every shaded sample.
override GRADIENT: u32 = GRADIENT_CENTRAL;

// ----------------------------------------------------------------------------------------------
// Occupancy
// ----------------------------------------------------------------------------------------------

fn occupied_bit(i: u32) -> bool {
    return ((occupancy[i >> 5u] >> (i & 31u)) & 1u) != 0u;
}

fn coarse_occupied(brick: u32) -> bool {
    return occupied_bit(brick);
}

// BrickGrid::fine_of_cell, then its bit.
fn fine_occupied(c: vec3<u32>) -> bool {
    let f = c / FINE;
    let i = f.x + frame.fine_x * (f.y + frame.fine_y * f.z);
    return ((occupancy[frame.fine_word_offset + (i >> 5u)] >> (i & 31u)) & 1u) != 0u;
}

// ----------------------------------------------------------------------------------------------
// The ray (raycast.rs)
// ----------------------------------------------------------------------------------------------

// BrickWalk: the bricks a ray crosses, front to back, by a 3D DDA (Amanatides & Woo 1987);
// brick_walk_next is its Iterator::next.
struct BrickWalk {
    cell: vec3<i32>,
    step: vec3<i32>,
    t_max: vec3<f32>,
    t_delta: vec3<f32>,
    t_enter: f32,
    done: bool,
    // Iterations left: a guard against a loop that never ends, more than any ray needs.
    budget: u32,
}

// One brick the ray crosses, with its entry and exit; valid = false once the walk is over.
struct Segment {
    brick: u32,
    t_in: f32,
    t_out: f32,
    valid: bool,
}

fn brick_walk_new(ray: IndexRay, t0: f32) -> BrickWalk {
    let b = f32(BRICK);
    let dims = vec3<u32>(frame.grid_x, frame.grid_y, frame.grid_z);
    let p = ray.o + ray.d * t0;
    // BrickGrid::brick_of: clamped into the grid.
    let cell = vec3<i32>(min(vec3<u32>(max(p, vec3<f32>(0.0))) / BRICK, dims - vec3<u32>(1u)));
    var s = BrickWalk(cell, vec3<i32>(0), vec3<f32>(3.0e38), vec3<f32>(3.0e38), t0, false, dims.x + dims.y + dims.z + 3u);
    for (var a = 0u; a < 3u; a++) {
        if ray.d[a] > 0.0 {
            s.step[a] = 1;
            s.t_max[a] = (f32(cell[a] + 1) * b - ray.o[a]) * ray.inv_d[a];
            s.t_delta[a] = b * ray.inv_d[a];
        } else if ray.d[a] < 0.0 {
            s.step[a] = -1;
            s.t_max[a] = (f32(cell[a]) * b - ray.o[a]) * ray.inv_d[a];
            s.t_delta[a] = -b * ray.inv_d[a];
        }
    }
    return s;
}

// The next brick with a non-empty stretch of the ray before t1, front to back.
fn brick_walk_next(s: ptr<function, BrickWalk>, t1: f32) -> Segment {
    let dims = vec3<i32>(vec3<u32>(frame.grid_x, frame.grid_y, frame.grid_z));
    loop {
        if (*s).done || (*s).budget == 0u {
            return Segment(0u, 0.0, 0.0, false);
        }
        (*s).budget -= 1u;
        let tm = (*s).t_max;
        var axis = 2u;
        if tm.x < tm.y {
            if tm.x < tm.z {
                axis = 0u;
            }
        } else if tm.y < tm.z {
            axis = 1u;
        }
        let t_exit = min(tm[axis], t1);
        let c = (*s).cell;
        let seg = Segment(u32(c.x + dims.x * (c.y + dims.y * c.z)), (*s).t_enter, t_exit, t_exit > (*s).t_enter);
        if t_exit >= t1 {
            (*s).done = true;
        } else {
            (*s).cell[axis] += (*s).step[axis];
            let n = (*s).cell[axis];
            if n < 0 || n >= dims[axis] {
                (*s).done = true;
            } else {
                (*s).t_enter = t_exit;
                (*s).t_max[axis] += (*s).t_delta[axis];
            }
        }
        if seg.valid {
            return seg;
        }
    }
    return Segment(0u, 0.0, 0.0, false);
}

// Shades a premultiplied sample at index-space position p with the pipeline's model.
fn shade_at(p: vec3<f32>, c: vec4<f32>, ray: IndexRay) -> vec4<f32> {
    return shade_in_cell(p, cell_coords(p), c, ray);
}

// shade_at with p's cell already found, as the DVR march has it: the precomputed normals'
// terms are interpolated in that cell (the CPU's NormalVolume::terms_in_cell), central
// differences are taken at p.
fn shade_in_cell(p: vec3<f32>, cell: Cell, c: vec4<f32>, ray: IndexRay) -> vec4<f32> {
    if SHADING == SHADING_NONE {
        return c;
    }
    var t = vec2<f32>(0.0);
    if SHADING == SHADING_PHONG || SHADING == SHADING_LAO_DIFFUSE || SHADING == SHADING_LAO_PHONG {
        if GRADIENT == GRADIENT_PRECOMPUTED {
            t = terms_in_cell(cell);
        } else {
            t = terms(world_gradient(p), frame.to_light.xyz, ray.to_eye);
        }
    }
    var i = vec4<f32>(1.0);
    if SHADING != SHADING_PHONG {
        i = illum_sample(p * frame.illum_scale.xyz);
    }
    return combine(c, i, t.x, t.y);
}

// Direct volume rendering: front-to-back compositing C += (1−A)·α·c, A += (1−A)·α, with
// empty-space skipping and early ray termination. The ray crosses the volume over [t0, t1];
// only [w0, w1] ⊂ it can hold visible samples.
fn march_dvr(ray: IndexRay, t0: f32, t1: f32, w0: f32, w1: f32) -> RayResult {
    var r = no_hit();
    let dt = frame.dt;
    // Samples sit at t0 + k·Δt whatever is skipped, so skipping never moves them; the n_full
    // full steps are followed by one partial step of length t1 − (t0 + n_full·Δt).
    let n_full = u32((t1 - t0) / dt);
    let step = ray.d * dt;
    if w1 <= w0 {
        return r;
    }
    var walk = brick_walk_new(ray, w0);
    var stop = false;
    loop {
        let s = brick_walk_next(&walk, w1);
        if !s.valid || stop {
            break;
        }
        // Step 1: skip bricks that τ maps to zero opacity.
        if frame.skip != 0u && !coarse_occupied(s.brick) {
            continue;
        }
        let k_start = ceil_pos((s.t_in - t0) / dt);
        let k_end = min(ceil_pos((s.t_out - t0) / dt), n_full + 1u);
        // Positions advance incrementally inside a brick, from an exact start at its entry.
        var p = ray.o + ray.d * (t0 + f32(k_start) * dt);
        for (var k = k_start; k < k_end; k++) {
            let here = p;
            p += step;
            // Step 2: skip samples in fine bricks τ leaves empty, else reconstruct and classify.
            let cell = cell_coords_inside(here);
            if frame.skip != 0u && !fine_occupied(cell.c) {
                continue;
            }
            let v = interpolate(cell);
            let i = lut_index(v);
            var c = lut[LUT_SIZE + i];
            if c.w <= 0.0 {
                continue;
            }
            // Step 3: the last sample stands for a partial step; correct its opacity exactly.
            if k == n_full {
                let seg = t1 - (t0 + f32(k) * dt);
                if seg <= dt * 1e-4 {
                    stop = true;
                    break;
                }
                let e = lut[i];
                let a = correct_opacity(e.w, frame.step_vox * seg / dt);
                c = vec4<f32>(e.xyz * a, a);
            }
            if !r.has_depth {
                r.depth = t0 + f32(k) * dt;
                r.has_depth = true;
            }
            // Step 4: shade from the gradient and the illumination volume.
            if SHADING != SHADING_NONE {
                c = shade_in_cell(here, cell, c, ray);
            }
            // Step 5: composite front to back; stop once nearly opaque.
            r.rgba += c * (1.0 - r.rgba.w);
            if r.rgba.w >= frame.ert {
                stop = true;
                break;
            }
        }
    }
    return r;
}

fn inside(v: f32) -> f32 {
    return (v - frame.raw_iso) * frame.iso_sign;
}

// Isosurface: the first sample at or beyond the iso-value, refined by bisection between it and
// the sample before, shaded with the gradient there.
fn march_iso(ray: IndexRay, t0: f32, t1: f32) -> RayResult {
    let dt = frame.dt;
    let n = ceil_pos((t1 - t0) / dt);
    var have_prev = false;
    var prev = 0.0;
    var hit = false;
    var th = 0.0;
    var walk = brick_walk_new(ray, t0);
    loop {
        let s = brick_walk_next(&walk, t1);
        if !s.valid || hit {
            break;
        }
        // Step 1: skip bricks wholly outside the surface (no value at or beyond the iso-value).
        if frame.skip != 0u && !coarse_occupied(s.brick) {
            continue;
        }
        let k_end = min(ceil_pos((s.t_out - t0) / dt), n + 1u);
        let k_start = ceil_pos((s.t_in - t0) / dt);
        // The sample before this brick's first was outside: sampled there, or in a skipped
        // brick, which lies wholly outside. It brackets the surface for bisection.
        if k_start > 0u {
            prev = t0 + f32(k_start - 1u) * dt;
            have_prev = true;
        }
        for (var k = k_start; k < k_end; k++) {
            let t = min(t0 + f32(k) * dt, t1);
            if inside(trilinear(ray.o + ray.d * t)) >= 0.0 {
                // Step 2: bisection between the last sample outside and this one.
                th = t;
                if have_prev {
                    var tl = prev;
                    for (var j = 0u; j < BISECTION_STEPS; j++) {
                        let tm = 0.5 * (tl + th);
                        if inside(trilinear(ray.o + ray.d * tm)) >= 0.0 {
                            th = tm;
                        } else {
                            tl = tm;
                        }
                    }
                }
                hit = true;
                break;
            }
            prev = t;
            have_prev = true;
        }
    }
    if !hit {
        return no_hit();
    }
    // Step 3: shade at the refined hit.
    return RayResult(shade_at(ray.o + ray.d * th, frame.iso_color, ray), th, true);
}

// Maximum intensity projection, coloured by τ at the maximum (α uncorrected: there is no
// compositing). Bricks whose maximum cannot beat the running maximum are skipped.
fn march_mip(ray: IndexRay, t0: f32, t1: f32) -> RayResult {
    // Maximum of the data value: with a negative rescale slope that is the minimum raw value,
    // so compare sign·raw.
    let sign = frame.iso_sign;
    let dt = frame.dt;
    var found = false; // best = −∞ until the first sample
    var best = 0.0;
    var depth = 0.0;
    let n = ceil_pos((t1 - t0) / dt);
    var walk = brick_walk_new(ray, t0);
    loop {
        let s = brick_walk_next(&walk, t1);
        if !s.valid {
            break;
        }
        let rg = brick_ranges[s.brick];
        let brick_best = select(-rg.x, rg.y, sign > 0.0);
        if frame.skip != 0u && found && brick_best <= best {
            continue;
        }
        let k_end = min(ceil_pos((s.t_out - t0) / dt), n + 1u);
        for (var k = ceil_pos((s.t_in - t0) / dt); k < k_end; k++) {
            let t = min(t0 + f32(k) * dt, t1);
            let v = sign * trilinear(ray.o + ray.d * t);
            if !found || v > best {
                best = v;
                depth = t;
                found = true;
            }
        }
    }
    if !found {
        return no_hit();
    }
    let e = lut[lut_index(sign * best)];
    return RayResult(vec4<f32>(e.xyz * e.w, e.w), depth, true);
}

// Average intensity projection: the mean data value of the samples t0 + k·Δt (k = 0…n, the
// last at t1) through the box, coloured by τ there (α uncorrected, as MIP's). Every sample
// counts, empty space too, so nothing is skipped.
fn march_average(ray: IndexRay, t0: f32, t1: f32) -> RayResult {
    let n = ceil_pos((t1 - t0) / frame.dt);
    // Step 1: the sum of the raw samples (the rescale is linear: the mean commutes with it).
    var sum = 0.0;
    for (var k = 0u; k <= n; k++) {
        let t = min(t0 + f32(k) * frame.dt, t1);
        sum += trilinear(ray.o + ray.d * t);
    }
    // Step 2: τ at the mean.
    let e = lut[lut_index(sum / f32(n + 1u))];
    return RayResult(vec4<f32>(e.xyz * e.w, e.w), t0, true);
}

// cast (a reserved word in WGSL): the ray of one mode through the volume.
fn cast_ray(ray: IndexRay) -> RayResult {
    // Step 0: the ray's segment inside the volume's box, cut to the clip's kept region (the
    // samples start on the cut, so a cut surface is sampled where it lies).
    let b = clip(ray.o, ray, frame.box_max.xyz);
    if b.z == 0.0 {
        return no_hit();
    }
    let c = clip_segment(ray.o, ray.d, b.x, b.y);
    if c.z == 0.0 {
        return no_hit();
    }
    let t0 = c.x;
    let t1 = c.y;
    switch MODE {
        case MODE_ISO: {
            return march_iso(ray, t0, t1);
        }
        case MODE_MIP: {
            // MinIP too: the uniforms' iso_sign is negated for it.
            return march_mip(ray, t0, t1);
        }
        case MODE_AVERAGE: {
            return march_average(ray, t0, t1);
        }
        default: {
            // Walk only the box around the occupied bricks; samples keep their places on the
            // grid t0 + k·Δt of the whole volume.
            if frame.skip != 0u {
                if frame.occupied_lo.w == 0.0 {
                    return no_hit();
                }
                let lo = frame.occupied_lo.xyz;
                let b = clip(ray.o - lo, ray, frame.occupied_hi.xyz - lo);
                if b.z == 0.0 {
                    return no_hit();
                }
                return march_dvr(ray, t0, t1, max(b.x, t0), min(b.y, t1));
            }
            return march_dvr(ray, t0, t1, t0, t1);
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
