// Global light propagation (Hernell, Ljung, Ynnerman, VG 2008; TECHNIQUES.md §5): a port of
// lumivol-cpu's `illum/glp/` — medium.rs (`Light::ray`, `Grids::exit_distance`, `cell`,
// `trilinear_data`, `trilinear_grid`, `Medium::entry`, `Medium::sample`,
// `Medium::transmittance`), direct.rs (`local_integration`, `global_attenuation`,
// `direct_light`, `LocalVolume::at` as `local_at`) and scatter.rs (`scattering`) — with the
// same names and step comments. One invocation per light voxel; three entry points, run in
// order: local_integration_main (T_lp of one light), direct_light_main (adds that light's I_d
// to the RGB light), scattering_main (once, after every light). glp_shader.rs puts the
// generated prelude (GLP_WORKGROUP_*, GLP_FINE, GLP_MIN_TRANSMITTANCE) first.
//
// T_lp(x)  = 1 − α_lp(x) = Π_{n<M} (1 − α(n))                                 (Hernell eq. 3)
// α_g(s_0) = 1 − Π_{i=0}^{k} (1 − α_lp(s_i)),   s_i = x + i·L·ω               (eq. 4)
// I_d(s_0) = I_0 · (1 − α_g(s_1)) · (1 − α_lp(s_0))                            (eq. 5)

// Mirrors `illum::glp::GlpUniforms` (src/illum/glp_shader.rs); one per slab of z-slices,
// rewritten for every light.
struct GlpFrame {
    // n − 1 per data axis.
    data_max: vec4<f32>,
    // r = (n − 1)/(g − 1): data voxels per light voxel per axis.
    grid_scale: vec4<f32>,
    // g − 1 per light-grid axis.
    light_max: vec4<f32>,
    // Directional: the data-index displacement of one reference length toward the light;
    // point: the light's data-index position.
    toward: vec4<f32>,
    // I_0 · colour.
    radiance: vec4<f32>,
    // Columns of the index-to-world linear map over the reference length h.
    i2r_x: vec4<f32>,
    i2r_y: vec4<f32>,
    i2r_z: vec4<f32>,
    // Light voxels along x and y; the slab's first slice and its slices.
    dims_x: u32,
    dims_y: u32,
    z0: u32,
    slices: u32,
    // 0: directional, 1: point. M.
    kind: u32,
    samples: u32,
    // 1 when texels are normalised integers to round back after scaling.
    raw_round: u32,
    // K and M_s of the scattering (K = 0: none).
    scatter_directions: u32,
    scatter_samples: u32,
    // Fine bricks (BrickGrid::fine_dims) along x and y.
    fine_x: u32,
    fine_y: u32,
    // Where the coarse bricks' summed-area table starts in `fine_bits`; coarse bricks per axis.
    sat_offset: u32,
    bricks_x: u32,
    bricks_y: u32,
    bricks_z: u32,
    // The clip's half-spaces in use.
    clip_count: u32,
    // L, Δ = L/M.
    segment: f32,
    step: f32,
    // Texel × raw_scale = raw value; TfLut::raw_min, TfLut::scale; the last table index.
    raw_scale: f32,
    lut_raw_min: f32,
    lut_scale: f32,
    lut_top: f32,
    // I_bias, 1/(K·M_s).
    scatter_bias: f32,
    scatter_norm: f32,
    // The clip's half-spaces [n, d] in data-index space, keeping n·p ≤ d (IndexClip).
    clip_planes: array<vec4<f32>, MAX_CLIP_PLANES>,
}

@group(0) @binding(0) var<uniform> glp: GlpFrame;
// The voxels in their own precision where a format has it (upload.rs); `voxel` maps back to raw.
@group(0) @binding(1) var volume: texture_3d<f32>;
// Per τ entry: [1 − α_Δ, α_ref, 1 − α_{Δ_s}, 0] (Medium::table for Δ and for Δ_s).
@group(0) @binding(2) var<storage, read> tables: array<vec4<f32>>;
// The CPU's Occupancy::fine_bits (u64 words as pairs of u32): a fine brick whose bit is clear
// holds no value τ gives α > 0, and Medium::entry treats its samples as transparent. From
// sat_offset on, the summed-area table of the occupied coarse bricks (Medium::occupied_sum).
@group(0) @binding(3) var<storage, read> fine_bits: array<u32>;
// T_lp = 1 − α_lp of the current light per light voxel, x fastest (the whole grid).
@group(0) @binding(4) var<storage, read_write> t_lp: array<f32>;
// The direct light summed over the lights, one plane per channel over the whole light grid (x
// fastest), so that each plane fits one binding.
@group(0) @binding(5) var<storage, read_write> light_r: array<f32>;
@group(0) @binding(6) var<storage, read_write> light_g: array<f32>;
@group(0) @binding(7) var<storage, read_write> light_b: array<f32>;
// I_d + I_s (RGB per light voxel, interleaved) of this slab's voxels only, written by
// scattering_main.
@group(0) @binding(8) var<storage, read_write> scattered: array<f32>;
// Per scattering direction k and sample m, at k·M_s + m: xyz = s_m·v_k in data index space
// (v_k the data-index displacement of one reference length along d_k), computed in f64 on the
// CPU as scatter.rs forms `x + v·s`.
@group(0) @binding(9) var<storage, read> offsets: array<vec4<f32>>;

const BIG: f32 = 3.0e38;

// The raw value of voxel c: a unorm/snorm texel times its scale, rounded back to the integer
// it was (exact); float texels as they are.
fn voxel(c: vec3<u32>) -> f32 {
    let v = textureLoad(volume, vec3<i32>(c), 0).x * glp.raw_scale;
    return select(v, round(v), glp.raw_round != 0u);
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    return a + t * (b - a);
}

struct Cell {
    c: vec3<u32>,
    f: vec3<f32>,
}

// cell: the cell of p clamped into a grid whose last index is `top` (each ≥ 1) and the
// fractions within it.
fn cell(top: vec3<f32>, p: vec3<f32>) -> Cell {
    let x = clamp(p, vec3<f32>(0.0), top);
    let c = min(vec3<u32>(floor(x)), vec3<u32>(top) - vec3<u32>(1u));
    return Cell(c, x - vec3<f32>(c));
}

// trilinear_data: the raw value at data position p (clamped into the box), in the CPU's order
// (along x, then y, then z: lumivol-core interp::lerp_xyz).
fn trilinear_data(p: vec3<f32>) -> f32 {
    let k = cell(glp.data_max.xyz, p);
    let c = k.c;
    let f = k.f;
    let l0 = lerp(
        lerp(voxel(c), voxel(c + vec3<u32>(1u, 0u, 0u)), f.x),
        lerp(voxel(c + vec3<u32>(0u, 1u, 0u)), voxel(c + vec3<u32>(1u, 1u, 0u)), f.x),
        f.y,
    );
    let l1 = lerp(
        lerp(voxel(c + vec3<u32>(0u, 0u, 1u)), voxel(c + vec3<u32>(1u, 0u, 1u)), f.x),
        lerp(voxel(c + vec3<u32>(0u, 1u, 1u)), voxel(c + vec3<u32>(1u, 1u, 1u)), f.x),
        f.y,
    );
    return lerp(l0, l1, f.z);
}

// TfLut::index: the table entry of a raw value, clamped into the table, then truncated.
fn table_index(raw: f32) -> u32 {
    return u32(min(max((raw - glp.lut_raw_min) * glp.lut_scale + 0.5, 0.0), glp.lut_top));
}

// IndexClip::keeps: true if data position p is on the kept side of every clip half-space.
fn clip_keeps(p: vec3<f32>) -> bool {
    for (var i = 0u; i < glp.clip_count; i++) {
        let h = glp.clip_planes[i];
        if dot(h.xyz, p) > h.w {
            return false;
        }
    }
    return true;
}

// Medium::entry: the τ entry at data position p, or none (0xffffffff) where the clip removes p
// or the sample's fine brick holds no value τ makes attenuating (then 1 − α = 1 without
// reconstructing it).
fn entry(p: vec3<f32>) -> u32 {
    if !clip_keeps(p) {
        return 0xffffffffu;
    }
    let top = glp.data_max.xyz - vec3<f32>(1.0);
    let c = vec3<u32>(clamp(p, vec3<f32>(0.0), top));
    let b = c / GLP_FINE;
    let i = b.x + glp.fine_x * (b.y + glp.fine_y * b.z);
    if ((fine_bits[i >> 5u] >> (i & 31u)) & 1u) == 0u {
        return 0xffffffffu;
    }
    return table_index(trilinear_data(p));
}

// Medium::sample: the transmittance 1 − α of the sample at p standing for `len` reference
// lengths; the table's value when len is the step Δ.
fn sample(p: vec3<f32>, len: f32, full: bool) -> f32 {
    let e = entry(p);
    if e == 0xffffffffu {
        return 1.0;
    }
    let t = tables[e];
    if full {
        return t.x;
    }
    // 1 − correct_opacity(α_ref, len).
    return select(pow(1.0 - t.y, len), 0.0, t.y >= 1.0);
}

// Medium::box_is_clear: true if every trilinear sample in the box spanned by data positions a
// and b lies in a coarse brick that τ maps to α = 0 (then any transmittance inside it is 1).
fn box_is_clear(a: vec3<f32>, b: vec3<f32>) -> bool {
    let top = glp.data_max.xyz - vec3<f32>(1.0);
    let lo = vec3<u32>(clamp(min(a, b), vec3<f32>(0.0), top)) / GLP_BRICK;
    let hi = vec3<u32>(clamp(max(a, b), vec3<f32>(0.0), top)) / GLP_BRICK + vec3<u32>(1u);
    let sx = glp.bricks_x + 1u;
    let sy = sx * (glp.bricks_y + 1u);
    let o = glp.sat_offset;
    let count = i32(fine_bits[o + hi.x + sx * hi.y + sy * hi.z])
        - i32(fine_bits[o + lo.x + sx * hi.y + sy * hi.z])
        - i32(fine_bits[o + hi.x + sx * lo.y + sy * hi.z])
        - i32(fine_bits[o + hi.x + sx * hi.y + sy * lo.z])
        + i32(fine_bits[o + lo.x + sx * lo.y + sy * hi.z])
        + i32(fine_bits[o + lo.x + sx * hi.y + sy * lo.z])
        + i32(fine_bits[o + hi.x + sx * lo.y + sy * lo.z])
        - i32(fine_bits[o + lo.x + sx * lo.y + sy * lo.z]);
    return count == 0;
}

// Medium::transmittance: along x + t·v, t ∈ [0, end], by the midpoint rule with samples Δ
// apart and a shorter last one for what is left (its opacity corrected to its length), so that
// a homogeneous medium gives (1 − α_ref)^end exactly.
fn transmittance(x: vec3<f32>, v: vec3<f32>, end: f32) -> f32 {
    let step = glp.step;
    if end <= 0.0 || box_is_clear(x, x + v * end) {
        return 1.0;
    }
    // The CPU's margin is 1e-12 in f64; 1e-5 here keeps an end a rounding below a whole
    // number of steps from adding a last sample of almost a full step.
    let full = floor((end / step) * (1.0 + 1e-5));
    let rest = end - full * step;
    var t = 1.0;
    for (var i = 0u; i < u32(full); i++) {
        t *= sample(x + v * ((f32(i) + 0.5) * step), step, true);
        if t == 0.0 {
            return 0.0;
        }
    }
    if rest > 1e-5 * step {
        t *= sample(x + v * (full * step + 0.5 * rest), rest, false);
    }
    return t;
}

// Grids::exit_distance: the distance (reference lengths) from x along the index displacement
// v per reference length until the ray leaves the box [0, n − 1]³.
fn exit_distance(x: vec3<f32>, v: vec3<f32>) -> f32 {
    var t = BIG;
    for (var a = 0u; a < 3u; a++) {
        let top = glp.data_max[a];
        if v[a] > 0.0 {
            t = min(t, (top - x[a]) / v[a]);
        } else if v[a] < 0.0 {
            t = min(t, -x[a] / v[a]);
        }
    }
    return max(t, 0.0);
}

struct Ray {
    v: vec3<f32>,
    end: f32,
}

// Light::ray: the ray from data position x toward the light: the index displacement per
// reference length and the distance D(x) where it ends (the box's exit, or the point light).
fn ray(x: vec3<f32>) -> Ray {
    if glp.kind == 0u {
        let v = glp.toward.xyz;
        return Ray(v, exit_distance(x, v));
    }
    let d = glp.toward.xyz - x;
    let dist = length(glp.i2r_x.xyz * d.x + glp.i2r_y.xyz * d.y + glp.i2r_z.xyz * d.z);
    if dist <= 1e-12 {
        return Ray(vec3<f32>(0.0), 0.0);
    }
    let v = d / dist;
    return Ray(v, min(dist, exit_distance(x, v)));
}

// The light voxel of invocation id in data index space: voxel j at j·(n − 1)/(g − 1); and its
// index in the light grid.
fn light_voxel(id: vec3<u32>) -> vec3<f32> {
    return vec3<f32>(vec3<u32>(id.x, id.y, id.z + glp.z0)) * glp.grid_scale.xyz;
}

fn light_index(id: vec3<u32>) -> u32 {
    return id.x + glp.dims_x * (id.y + glp.dims_y * (id.z + glp.z0));
}

fn outside(id: vec3<u32>) -> bool {
    return id.x >= glp.dims_x || id.y >= glp.dims_y || id.z >= glp.slices;
}

// Step 1, local piecewise integration: T_lp(x) = 1 − α_lp(x) = Π_{n<M} (1 − α(n)) over the
// segment [0, min(L, D(x))] toward the light, M samples Δ = L/M apart at the data's full
// resolution (Hernell 2008 eq. 3).
fn local_integration(x: vec3<f32>) -> f32 {
    let r = ray(x);
    return transmittance(x, r.v, min(r.end, glp.segment));
}

@compute @workgroup_size(GLP_WORKGROUP_X, GLP_WORKGROUP_Y, GLP_WORKGROUP_Z)
fn local_integration_main(@builtin(global_invocation_id) id: vec3<u32>) {
    if outside(id) {
        return;
    }
    t_lp[light_index(id)] = local_integration(light_voxel(id));
}

// LocalVolume::at: T_lp at light-grid position p (clamped into the grid), trilinearly.
fn local_at(p: vec3<f32>) -> f32 {
    let k = cell(glp.light_max.xyz, p);
    let c = k.c;
    let f = k.f;
    let sy = glp.dims_x;
    let sz = glp.dims_x * glp.dims_y;
    let b = c.x + sy * c.y + sz * c.z;
    let l0 = lerp(lerp(t_lp[b], t_lp[b + 1u], f.x), lerp(t_lp[b + sy], t_lp[b + sy + 1u], f.x), f.y);
    let l1 = lerp(
        lerp(t_lp[b + sz], t_lp[b + sz + 1u], f.x),
        lerp(t_lp[b + sz + sy], t_lp[b + sz + sy + 1u], f.x),
        f.y,
    );
    return lerp(l0, l1, f.z);
}

// Step 2, global attenuation: 1 − α_g(s_1) = Π_{i≥1} (1 − α_lp(s_i)), the segments
// s_i = x + i·L·ω placed end to end from the end of x's own segment to where the ray ends
// (i·L < D(x)), T_lp interpolated trilinearly in the light grid (Hernell 2008 eq. 4). Stops
// once the product is below MIN_TRANSMITTANCE.
fn global_attenuation(x: vec3<f32>) -> f32 {
    let r = ray(x);
    let len = glp.segment;
    // In light-grid index space: s_i = x/r + i·(L·v/r).
    let p0 = x / glp.grid_scale.xyz;
    let dp = r.v * len / glp.grid_scale.xyz;
    var t = 1.0;
    var i = 1u;
    while f32(i) * len < r.end {
        t *= local_at(p0 + dp * f32(i));
        if t < GLP_MIN_TRANSMITTANCE {
            break;
        }
        i++;
    }
    return t;
}

// Step 3, the improved direct light: I_d(s_0) = I_0·c·(1 − α_g(s_1))·(1 − α_lp(s_0))
// (Hernell 2008 eq. 5), added to the RGB light volume.
fn direct_light(x: vec3<f32>, at: u32) {
    let local = t_lp[at];
    if local == 0.0 {
        return;
    }
    let d = local * global_attenuation(x);
    light_r[at] += glp.radiance.x * d;
    light_g[at] += glp.radiance.y * d;
    light_b[at] += glp.radiance.z * d;
}

@compute @workgroup_size(GLP_WORKGROUP_X, GLP_WORKGROUP_Y, GLP_WORKGROUP_Z)
fn direct_light_main(@builtin(global_invocation_id) id: vec3<u32>) {
    if outside(id) {
        return;
    }
    direct_light(light_voxel(id), light_index(id));
}

// trilinear_grid: the direct light (RGB) at light-grid position p (clamped into the grid), the
// eight corners weighted in the CPU's order (z, then y, then x outermost to innermost;
// lumivol-core interp::weighted_sum).
fn trilinear_grid(p: vec3<f32>) -> vec3<f32> {
    let k = cell(glp.light_max.xyz, p);
    let sy = glp.dims_x;
    let sz = glp.dims_x * glp.dims_y;
    var out = vec3<f32>(0.0);
    for (var dz = 0u; dz < 2u; dz++) {
        let wz = select(1.0 - k.f.z, k.f.z, dz == 1u);
        for (var dy = 0u; dy < 2u; dy++) {
            let wy = select(1.0 - k.f.y, k.f.y, dy == 1u);
            for (var dx = 0u; dx < 2u; dx++) {
                let wx = select(1.0 - k.f.x, k.f.x, dx == 1u);
                let w = wx * wy * wz;
                let i = k.c.x + dx + sy * (k.c.y + dy) + sz * (k.c.z + dz);
                out += w * vec3<f32>(light_r[i], light_g[i], light_b[i]);
            }
        }
    }
    return out;
}

// Step 4, scattering: I_s(x) = I_bias + (1/K)·Σ_k Σ_{m<M_s} (1/M_s)·I_d(x + s_m·d_k)·
// Π_{i<m}(1 − α_{k,i}), α τ's opacity corrected to Δ_s (nothing outside the data's box
// attenuates), I_d interpolated trilinearly in the direct light; the result is I_d + I_s,
// written at the slab's own index `local`.
fn scattering(x: vec3<f32>, at: u32, local: u32) {
    var sum = vec3<f32>(0.0);
    let top = glp.data_max.xyz;
    for (var k = 0u; k < glp.scatter_directions; k++) {
        // Walk the samples outwards, the direct light of each attenuated by those before it.
        var t = 1.0;
        for (var m = 0u; m < glp.scatter_samples; m++) {
            let p = x + offsets[k * glp.scatter_samples + m].xyz;
            let l = trilinear_grid(p / glp.grid_scale.xyz);
            sum += t * l;
            if all(p >= vec3<f32>(0.0)) && all(p <= top) {
                let e = entry(p);
                if e != 0xffffffffu {
                    t *= tables[e].z;
                }
                if t == 0.0 {
                    break;
                }
            }
        }
    }
    let direct = vec3<f32>(light_r[at], light_g[at], light_b[at]);
    let out = direct + vec3<f32>(glp.scatter_bias) + sum * glp.scatter_norm;
    scattered[3u * local] = out.x;
    scattered[3u * local + 1u] = out.y;
    scattered[3u * local + 2u] = out.z;
}

@compute @workgroup_size(GLP_WORKGROUP_X, GLP_WORKGROUP_Y, GLP_WORKGROUP_Z)
fn scattering_main(@builtin(global_invocation_id) id: vec3<u32>) {
    if outside(id) {
        return;
    }
    let local = id.x + glp.dims_x * (id.y + glp.dims_y * id.z);
    scattering(light_voxel(id), light_index(id), local);
}
