// Local ambient occlusion (Hernell, Ljung, Ynnerman, VG 2007; TECHNIQUES.md §3): a port of
// lumivol-cpu's `illum/lao/reference.rs` `reference_direction` (the per-voxel specification of one
// direction's I_k) and its `Tables::index` (`table_index`), with the same names and step
// comments; its `trilinear` is cell_coords then interpolate here (as in sample.wgsl), so that a
// sample in a brick τ leaves inert skips its voxels. One invocation per voxel of the LAO grid;
// each adds w_k·I_k of the batch's directions to its running sum. lao_shader.rs puts the
// generated prelude (LAO_WORKGROUP_*, LAO_FINE) first.
//
// I_k(x) = Σ_{m=0}^{M−1} (1/M)·(1 + c_{E,m})·Π_{i<m}(1 − α_i)           (Hernell eq. 1–2)
// with sample i at data position x + (a + (i + ½)Δ)·v_k (v_k: the data-index displacement of one
// reference length along d_k), α_i = 1 − (1 − α_ref)^Δ from τ's table.

// Mirrors `illum::lao::LaoUniforms` (src/illum/lao_shader.rs); one per slab of z-slices.
struct LaoFrame {
    // n − 1 per data axis: the index box positions are clamped into.
    data_max: vec4<f32>,
    // Data voxels per LAO voxel per axis, (n − 1)/(g − 1).
    grid_scale: vec4<f32>,
    // LAO voxels along x and y.
    dims_x: u32,
    dims_y: u32,
    // First LAO slice of this slab, and its slices.
    z0: u32,
    slices: u32,
    // Directions in this batch (steps holds samples entries for each), M.
    directions: u32,
    samples: u32,
    // 1 when texels are normalised integers to round back after scaling.
    raw_round: u32,
    // The clip's half-spaces in use.
    clip_count: u32,
    // Texel × raw_scale = raw value; TfLut::raw_min, TfLut::scale; the last table index.
    raw_scale: f32,
    lut_raw_min: f32,
    lut_scale: f32,
    lut_top: f32,
    // 1/M.
    inv_m: f32,
    _pad1: f32,
    _pad2: f32,
    _pad3: f32,
    // Fine bricks (BrickGrid::fine_dims) along x, y, z.
    fine_x: u32,
    fine_y: u32,
    fine_z: u32,
    _pad4: u32,
    // The clip's half-spaces [n, d] in data-index space, keeping n·p ≤ d (IndexClip).
    clip_planes: array<vec4<f32>, MAX_CLIP_PLANES>,
}

@group(0) @binding(0) var<uniform> lao: LaoFrame;
// The voxels in their own precision where a format has it (upload.rs); `voxel` maps back to raw.
@group(0) @binding(1) var volume: texture_3d<f32>;
// Per τ entry (Tables::trans, Tables::glow): B = 1 − α_Δ and G = 1 + c_E (1 without emission).
@group(0) @binding(2) var<storage, read> tables: array<vec2<f32>>;
// Per direction k of the batch and sample i, at k·M + i: xyz = (a + (i + ½)Δ)·v_k in data index
// space (computed in f64 on the CPU, as reference_direction's `steps`), w = the weight w_k.
@group(0) @binding(3) var<storage, read> steps: array<vec4<f32>>;
// Σ_{k done} w_k·I_k for the slab's voxels, x fastest.
@group(0) @binding(4) var<storage, read_write> sum: array<f32>;
// One bit per fine brick (LAO_FINE³ cells), 32 per word: set where τ maps every value the
// brick's cells can interpolate to B = G = 1 (no attenuation, no emission).
@group(0) @binding(5) var<storage, read> inert_bits: array<u32>;

// The raw value of voxel c: a unorm/snorm texel times its scale, rounded back to the integer
// it was (exact); float texels as they are.
fn voxel(c: vec3<u32>) -> f32 {
    let v = textureLoad(volume, vec3<i32>(c), 0).x * lao.raw_scale;
    return select(v, round(v), lao.raw_round != 0u);
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    return a + t * (b - a);
}

struct Cell {
    c: vec3<u32>,
    f: vec3<f32>,
}

// The cell holding data position p (clamped into the box [0, n − 1]³): its lower corner voxel
// and the fraction.
fn cell_coords(p: vec3<f32>) -> Cell {
    let top = lao.data_max.xyz;
    let x = clamp(p, vec3<f32>(0.0), top);
    let c = min(vec3<u32>(floor(x)), vec3<u32>(top) - vec3<u32>(1u));
    return Cell(c, x - vec3<f32>(c));
}

// Trilinear interpolation inside the cell at its fraction, in the CPU's order of operations
// (lumivol-core interp::lerp_yzx: y, z, then x, as lao/reference.rs).
fn interpolate(cell: Cell) -> f32 {
    let c = cell.c;
    let f = cell.f;
    let v000 = voxel(c);
    let v010 = voxel(c + vec3<u32>(0u, 1u, 0u));
    let v001 = voxel(c + vec3<u32>(0u, 0u, 1u));
    let v011 = voxel(c + vec3<u32>(0u, 1u, 1u));
    let v100 = voxel(c + vec3<u32>(1u, 0u, 0u));
    let v110 = voxel(c + vec3<u32>(1u, 1u, 0u));
    let v101 = voxel(c + vec3<u32>(1u, 0u, 1u));
    let v111 = voxel(c + vec3<u32>(1u, 1u, 1u));
    // Across y and z first, then along x: the order the sweep's rows use.
    let l0 = lerp(lerp(v000, v010, f.y), lerp(v001, v011, f.y), f.z);
    let l1 = lerp(lerp(v100, v110, f.y), lerp(v101, v111, f.y), f.z);
    return lerp(l0, l1, f.x);
}

// True if the fine brick holding cell c is inert under τ (see inert_bits).
fn inert(c: vec3<u32>) -> bool {
    let b = c / LAO_FINE;
    let i = b.x + lao.fine_x * (b.y + lao.fine_y * b.z);
    return ((inert_bits[i >> 5u] >> (i & 31u)) & 1u) != 0u;
}

// Tables::index: the table entry of a raw value, the position clamped into the table, then
// truncated.
fn table_index(raw: f32) -> u32 {
    return u32(min(max((raw - lao.lut_raw_min) * lao.lut_scale + 0.5, 0.0), lao.lut_top));
}

// IndexClip::keeps: true if data position p is on the kept side of every clip half-space.
fn clip_keeps(p: vec3<f32>) -> bool {
    for (var i = 0u; i < lao.clip_count; i++) {
        let h = lao.clip_planes[i];
        if dot(h.xyz, p) > h.w {
            return false;
        }
    }
    return true;
}

// I_k at data position x for direction k of the batch (unweighted, no bias).
fn reference_direction(x: vec3<f32>, k: u32) -> f32 {
    // Step 1: walk the samples outwards, attenuating the light of each by those before.
    var s = 0.0;
    var t = 1.0;
    let first = k * lao.samples;
    for (var i = 0u; i < lao.samples; i++) {
        let p = x + steps[first + i].xyz;
        // The clip: a removed sample neither attenuates nor glows (B = G = 1).
        if !clip_keeps(p) {
            s += t;
            continue;
        }
        let cell = cell_coords(p);
        // Empty space: in an inert brick the table would give B = G = 1, so the term is t and
        // t stays; the voxels are not read.
        if inert(cell.c) {
            s += t;
            continue;
        }
        let e = table_index(interpolate(cell));
        let bg = tables[e];
        s += t * bg.y;
        t *= bg.x;
        // Every later term is t·G = 0 and t stays 0: stopping changes nothing.
        if t == 0.0 {
            break;
        }
    }
    // Step 2: the mean over the samples.
    return s * lao.inv_m;
}

@compute @workgroup_size(LAO_WORKGROUP_X, LAO_WORKGROUP_Y, LAO_WORKGROUP_Z)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= lao.dims_x || id.y >= lao.dims_y || id.z >= lao.slices {
        return;
    }
    // The LAO voxel's position in data index space: voxel j at j·(n − 1)/(g − 1).
    let x = vec3<f32>(vec3<u32>(id.x, id.y, id.z + lao.z0)) * lao.grid_scale.xyz;
    let at = id.x + lao.dims_x * (id.y + lao.dims_y * id.z);
    // Add the batch's directions in order, as the CPU adds one direction after another.
    var acc = sum[at];
    for (var k = 0u; k < lao.directions; k++) {
        acc += steps[k * lao.samples].w * reference_direction(x, k);
    }
    sum[at] = acc;
}
