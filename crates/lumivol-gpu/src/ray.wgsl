// What both ray casters share: the ray, the τ lookup, the box clip, the ray through a pixel and
// the pixel written over the background (a port of lumivol-cpu's raycast/mod.rs pieces of the
// same names). Joined into raycast.wgsl's module and multires.wgsl's, after frame.wgsl.

// The ray in index space: p(t) = o + t·d for world parameter t.
struct IndexRay {
    o: vec3<f32>,
    d: vec3<f32>,
    inv_d: vec3<f32>,
    // Unit vector toward the eye, world (for shading).
    to_eye: vec3<f32>,
}

struct RayResult {
    rgba: vec4<f32>,
    depth: f32,
    has_depth: bool,
}

fn no_hit() -> RayResult {
    return RayResult(vec4<f32>(0.0), 0.0, false);
}

// True unless x is ±∞ or NaN (WGSL has no isinf; the exponent bits tell).
fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// ⌈x⌉ for x ≥ 0 (0 for x < 0), as the CPU's ceil_pos.
fn ceil_pos(x: f32) -> u32 {
    let i = u32(max(x, 0.0));
    return i + select(0u, 1u, f32(i) < x);
}

// TfLut::index: the entry of a raw value, clamped.
fn lut_index(raw: f32) -> u32 {
    let x = (raw - frame.lut_raw_min) * frame.lut_scale + 0.5;
    return u32(clamp(x, 0.0, f32(LUT_SIZE - 1u)));
}

// correct_opacity: α_Δ = 1 − (1 − α)^Δ.
fn correct_opacity(alpha: f32, step: f32) -> f32 {
    if alpha >= 1.0 {
        return 1.0;
    }
    return 1.0 - pow(1.0 - alpha, step);
}

// IndexRay::clip: entry and exit parameters of the box [0, max] for the ray from o; z of the
// result is 1 on a hit, 0 on a miss. An axis the ray runs parallel to constrains nothing while
// the origin lies within the slab, and rules the ray out otherwise.
fn clip(o: vec3<f32>, ray: IndexRay, max_corner: vec3<f32>) -> vec3<f32> {
    var near = 0.0;
    var far = 3.0e38;
    var first = true;
    for (var a = 0u; a < 3u; a++) {
        if ray.d[a] == 0.0 {
            if o[a] < 0.0 || o[a] > max_corner[a] {
                return vec3<f32>(0.0);
            }
            continue;
        }
        let t0 = (0.0 - o[a]) * ray.inv_d[a];
        let t1 = (max_corner[a] - o[a]) * ray.inv_d[a];
        near = max(near, min(t0, t1));
        // far starts at +∞ on the CPU: the first constraining axis sets it.
        let hi = max(t0, t1);
        far = select(min(far, hi), hi, first);
        first = false;
    }
    let hit = !first && far > near && is_finite(far);
    return vec3<f32>(near, far, select(0.0, 1.0, hit));
}

// lumivol_core::clip::clip_segment_f32: the part of [t0, t1] where o + t·d is on the kept side
// of every clip half-space n·p ≤ d' (each bounds t from above where n·d > 0, from below where
// n·d < 0, and keeps all or nothing where n·d = 0); z is 1 where some part is kept, 0 where none
// is.
fn clip_segment(o: vec3<f32>, d: vec3<f32>, t0: f32, t1: f32) -> vec3<f32> {
    var lo = t0;
    var hi = t1;
    for (var i = 0u; i < frame.clip_count; i++) {
        let h = frame.clip_planes[i];
        let nd = dot(h.xyz, d);
        let room = h.w - dot(h.xyz, o);
        if nd == 0.0 {
            if room < 0.0 {
                return vec3<f32>(0.0);
            }
        } else if nd > 0.0 {
            hi = min(hi, room / nd);
        } else {
            lo = max(lo, room / nd);
        }
    }
    return vec3<f32>(lo, hi, select(0.0, 1.0, hi > lo));
}

// RayGen::ray: the ray through the centre of pixel (px, py), row 0 at the top, in index space.
fn pixel_ray(px: u32, py: u32) -> IndexRay {
    let sx = ((f32(px) + 0.5) / f32(frame.width)) * 2.0 - 1.0;
    let sy = 1.0 - ((f32(py) + 0.5) / f32(frame.height)) * 2.0;
    var ray: IndexRay;
    if frame.ortho != 0u {
        ray.o = frame.eye_index.xyz + sx * frame.right_index.xyz + sy * frame.up_index.xyz;
        ray.d = frame.forward_index.xyz;
        ray.to_eye = -frame.forward_world.xyz;
    } else {
        let w = frame.forward_world.xyz + sx * frame.right_world.xyz + sy * frame.up_world.xyz;
        let len = length(w);
        ray.o = frame.eye_index.xyz;
        ray.d = (frame.forward_index.xyz + sx * frame.right_index.xyz + sy * frame.up_index.xyz) / len;
        ray.to_eye = -(w / len);
    }
    ray.inv_d = vec3<f32>(1.0) / ray.d;
    return ray;
}

// The ray's result composited over the background into output pixel i of the band.
fn write_pixel(i: u32, res: RayResult) {
    let c = res.rgba;
    let bg = frame.background;
    let a = 1.0 - c.w;
    out_color[i] = vec4<f32>(c.xyz + a * bg.xyz * bg.w, c.w + a * bg.w);
    out_depth[i] = select(-1.0, res.depth, res.has_depth);
}
