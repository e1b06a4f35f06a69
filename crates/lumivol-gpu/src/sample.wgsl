// Reconstruction: a port of lumivol-cpu's sample.rs (trilinear interpolation and
// central-difference gradients in voxel-index space), with the same function names.

// The raw value of voxel c: a unorm/snorm texel times its scale, rounded back to the integer
// it was (exact); float texels as they are.
fn voxel(c: vec3<u32>) -> f32 {
    let v = textureLoad(volume, vec3<i32>(c), 0).x * frame.raw_scale;
    return select(v, round(v), frame.raw_round != 0u);
}

struct Cell {
    c: vec3<u32>,
    f: vec3<f32>,
}

// The cell holding p (clamped into the volume): its lower corner voxel and the fraction.
fn cell_coords(p: vec3<f32>) -> Cell {
    let max_cell = vec3<u32>(frame.box_max.xyz) - vec3<u32>(1u);
    let x = min(max(p, vec3<f32>(0.0)), frame.box_max.xyz);
    let i = min(vec3<u32>(x), max_cell);
    return Cell(i, x - vec3<f32>(i));
}

// Like cell_coords for positions known to lie in the volume up to rounding (the ray caster's
// samples, clipped to the box): only the integer cell is clamped, so a position a rounding
// error outside extrapolates by that error, never reads outside.
fn cell_coords_inside(p: vec3<f32>) -> Cell {
    let max_cell = vec3<u32>(frame.box_max.xyz) - vec3<u32>(1u);
    // Saturating as Rust's `as`: a slightly negative position gives cell 0.
    let i = min(vec3<u32>(max(p, vec3<f32>(0.0))), max_cell);
    return Cell(i, p - vec3<f32>(i));
}

// Trilinear interpolation inside the cell at its fraction, in the CPU's order of operations
// (lumivol-core interp::lerp_xyz: x, then y, then z; the CPU/GPU agreement tests depend on it).
fn interpolate(cell: Cell) -> f32 {
    let b = cell.c;
    let f = cell.f;
    let v000 = voxel(b);
    let v100 = voxel(b + vec3<u32>(1u, 0u, 0u));
    let v010 = voxel(b + vec3<u32>(0u, 1u, 0u));
    let v110 = voxel(b + vec3<u32>(1u, 1u, 0u));
    let v001 = voxel(b + vec3<u32>(0u, 0u, 1u));
    let v101 = voxel(b + vec3<u32>(1u, 0u, 1u));
    let v011 = voxel(b + vec3<u32>(0u, 1u, 1u));
    let v111 = voxel(b + vec3<u32>(1u, 1u, 1u));
    let x00 = v000 + f.x * (v100 - v000);
    let x10 = v010 + f.x * (v110 - v010);
    let x01 = v001 + f.x * (v101 - v001);
    let x11 = v011 + f.x * (v111 - v011);
    let y0 = x00 + f.y * (x10 - x00);
    let y1 = x01 + f.y * (x11 - x01);
    return y0 + f.z * (y1 - y0);
}

fn trilinear(p: vec3<f32>) -> f32 {
    return interpolate(cell_coords(p));
}

// The index-space gradient by central differences of the trilinear reconstruction one voxel
// either side (one-sided at the faces).
fn gradient(p: vec3<f32>) -> vec3<f32> {
    var g = vec3<f32>(0.0);
    for (var a = 0u; a < 3u; a++) {
        let lo = max(p[a] - 1.0, 0.0);
        let hi = min(p[a] + 1.0, frame.box_max[a]);
        var q0 = p;
        var q1 = p;
        q0[a] = lo;
        q1[a] = hi;
        let h = hi - lo;
        if h > 0.0 {
            g[a] = (trilinear(q1) - trilinear(q0)) / h;
        }
    }
    return g;
}

// The world gradient at p, by central differences (Gradient::Central; Gradient::Precomputed
// reads the shade table of normals.wgsl instead).
fn world_gradient(p: vec3<f32>) -> vec3<f32> {
    let m = mat3x3<f32>(frame.grad_to_world_x.xyz, frame.grad_to_world_y.xyz, frame.grad_to_world_z.xyz);
    return m * gradient(p);
}
