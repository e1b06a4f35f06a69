//! Tests of local ambient occlusion (Hernell et al. 2007; TECHNIQUES.md §3) on the CPU: known
//! answers (an empty volume, a homogeneous medium in closed form, the inside of an opaque
//! block), the sweep against the per-voxel formula, an independent Monte Carlo estimate of the
//! continuous integral, incremental refinement, emission, determinism, and LAO shading in the
//! renderer.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-cpu --test lao -- --nocapture`).

use glam::{DMat3, DVec3};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::lao::{directions, LaoParams, DEPENDS};
use lumivol_core::illum::{Depends, IllumVolume, Resolution};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::render::{Image, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{phantom, presets, CoreError, Geometry, Volume, VoxelData};
use lumivol_cpu::illum::lao::{self, reference_direction, LaoPass};
use lumivol_cpu::illum::IllumCache;
use lumivol_cpu::sample::Sampler;
use lumivol_cpu::CpuRenderer;
use rayon::prelude::*;
use std::sync::atomic::Ordering;
use std::sync::Arc;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn volume_f32(dims: [usize; 3], geometry: Geometry, f: impl Fn(usize, usize, usize) -> f32) -> Arc<Volume> {
    let mut v = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(x, y, z));
            }
        }
    }
    Arc::new(Volume::new(dims, VoxelData::F32(v.into()), geometry).unwrap())
}

fn tf(opacity: &[[f64; 2]], emission: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 1.0, 1.0, 1.0]],
        opacity: opacity.to_vec(),
        emission: emission.to_vec(),
    }
}

/// τ baked the way the renderer bakes it.
fn lut(vol: &Volume, t: &TransferFunction) -> TfLut {
    TfLut::new(t, vol.raw_range(), vol.rescale, vol.value_range()).unwrap()
}

fn ao_scene(n: usize) -> (Arc<Volume>, TransferFunction, TfLut) {
    let vol = Arc::new(phantom::ao_scene(n).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let l = lut(&vol, &t);
    (vol, t, l)
}

fn full(k: usize, radius: f64, samples: usize, offset: f64) -> LaoParams {
    LaoParams {
        directions: k,
        radius,
        samples,
        offset,
        bias: 0.0,
        resolution: Resolution::Full,
        emission: false,
    }
}

fn compute(vol: &Arc<Volume>, l: &TfLut, p: &LaoParams) -> IllumVolume {
    lao::compute(vol.clone(), l, p, &NoProgress).unwrap()
}

/// Index of LAO voxel (x, y, z).
fn at(v: &IllumVolume, x: usize, y: usize, z: usize) -> f32 {
    v.data[x + v.dims[0] * (y + v.dims[1] * z)]
}

/// Mean absolute and the q-quantile of the absolute differences.
fn error_stats(a: &[f32], b: &[f32], q: f64) -> (f64, f32, f32) {
    let mut e: Vec<f32> = a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect();
    let mean = e.iter().map(|&x| x as f64).sum::<f64>() / e.len() as f64;
    e.sort_by(f32::total_cmp);
    (mean, e[((e.len() - 1) as f64 * q) as usize], e[e.len() - 1])
}

/// A deterministic uniform random number generator (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

// ---------------------------------------------------------------------------------------------
// Known answers
// ---------------------------------------------------------------------------------------------

/// τ with zero opacity everywhere: no sample attenuates, so every I_k = (1/M)·M = 1 and
/// I = 1 + I_bias, at every resolution, for anisotropic and rotated voxels too.
/// Tolerance 1e-6 (f32 rounding of the interpolation weights).
#[test]
fn empty_volume_is_fully_lit() {
    let geo = Geometry {
        spacing: DVec3::new(0.7, 1.0, 2.5),
        origin: DVec3::new(3.0, -2.0, 1.0),
        direction: DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z),
    };
    let vol = volume_f32([21, 17, 9], geo, |x, y, z| ((x * 7 + y * 3 + z) % 11) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [10.0, 0.0]], &[]));
    let mut worst = 0f32;
    for (res, k, m, bias) in
        [(Resolution::Full, 7, 5, 0.25), (Resolution::Half, 16, 16, 0.0), (Resolution::Quarter, 3, 40, 1.5)]
    {
        let p = LaoParams {
            directions: k,
            radius: 6.0,
            samples: m,
            offset: 0.5,
            bias,
            resolution: res,
            emission: true,
        };
        let v = compute(&vol, &l, &p);
        assert_eq!(v.dims, res.dims([21, 17, 9]).unwrap());
        assert_eq!(
            v.geometry,
            res.geometry([21, 17, 9], &geo).unwrap(),
            "the LAO volume covers the data box"
        );
        for &x in &v.data {
            worst = worst.max((x - (1.0 + bias as f32)).abs());
        }
        let r = reference_direction(&vol, &l, &p, directions(1)[0].0).unwrap();
        assert!(r.iter().all(|&x| x == 1.0), "the reference formula gives exactly 1");
    }
    println!("empty volume: largest |I − (1 + bias)| = {worst:e}");
    assert!(worst <= 1e-6, "{worst}");
}

/// A homogeneous medium: every voxel value the same, τ's opacity α_ref everywhere, no emission.
/// Positions outside the box are clamped into it, so the medium continues beyond the box and
/// every voxel (not only those far from the border) sees the same M samples:
///
/// - the discrete sum is the geometric series `D = (1/M)·(1 − q^M)/(1 − q)`, `q = (1 − α)^Δ`;
///   tolerance 1e-5 (f32 products of 16 factors);
/// - the continuous integral is `C = (1 − e^{−σL})/(σL)`, `σ = −ln(1 − α)`, `L = R − a`, and
///   `D = C·σΔ/(1 − e^{−σΔ})` exactly (the left Riemann sum of a falling exponential), so
///   `0 ≤ D − C ≤ C·(σΔ/2 + (σΔ)²/12)`: the discretisation error. With Δ = 15/16 it is 2.4 % of
///   C for α = 0.05 and 17 % for α = 0.3 (measured, printed).
#[test]
fn homogeneous_medium_matches_the_closed_form() {
    let vol = volume_f32([24, 20, 22], Geometry::default(), |_, _, _| 1.0);
    for alpha in [0.05f64, 0.3] {
        let l = lut(&vol, &tf(&[[0.0, alpha], [2.0, alpha]], &[]));
        for res in [Resolution::Full, Resolution::Half] {
            let p = LaoParams { resolution: res, emission: false, ..LaoParams::default() };
            let v = compute(&vol, &l, &p);
            let (m, delta, len) = (p.samples as f64, p.spacing(), p.radius - p.offset);
            let q = (1.0 - alpha).powf(delta);
            let discrete = (1.0 - q.powf(m)) / (1.0 - q) / m;
            let sigma = -(1.0 - alpha).ln();
            let continuous = (1.0 - (-sigma * len).exp()) / (sigma * len);
            let x = sigma * delta;
            assert!((discrete - continuous * x / (1.0 - (-x).exp())).abs() < 1e-12, "the derivation");
            let worst = v.data.iter().map(|&i| (i as f64 - discrete).abs()).fold(0.0, f64::max);
            let err = discrete - continuous;
            println!(
                "α = {alpha} {res:?}: I = {:.6}, closed form {discrete:.6} (|Δ| ≤ {worst:.1e}), continuous {continuous:.6}, \
                 discretisation error {:.2} % (bound {:.2} %)",
                v.data[0],
                100.0 * err / continuous,
                100.0 * (x / 2.0 + x * x / 12.0)
            );
            assert!(worst <= 1e-5, "{worst}");
            assert!(err >= 0.0 && err <= continuous * (x / 2.0 + x * x / 12.0), "{err}");
        }
    }
}

/// A point deep inside an opaque block (α_ref = 1, farther than R_Ω + 2 voxels from its faces):
/// every product after the first term is 0, so I_k = 1/M and I = I_bias + 1/M exactly — the
/// "≈ 0" of the formula, whose first sample at the start offset always counts as lit.
/// Tolerance 1e-6. Outside the block, towards the faces, the light rises.
#[test]
fn inside_an_opaque_block_is_dark() {
    let inside = |c: usize| (4..36).contains(&c);
    let vol = volume_f32([40, 40, 40], Geometry::default(), |x, y, z| {
        if inside(x) && inside(y) && inside(z) {
            1.0
        } else {
            0.0
        }
    });
    let l = lut(&vol, &tf(&[[0.0, 0.0], [0.5, 0.0], [0.51, 1.0], [1.0, 1.0]], &[]));
    let p = LaoParams { bias: 0.1, ..full(16, 8.0, 8, 1.0) };
    let v = compute(&vol, &l, &p);
    let want = (p.bias + 1.0 / p.samples as f64) as f32;
    let mut worst = 0f32;
    for z in 14..26 {
        for y in 14..26 {
            for x in 14..26 {
                worst = worst.max((at(&v, x, y, z) - want).abs());
            }
        }
    }
    println!(
        "opaque block: deep inside |I − (bias + 1/M)| ≤ {worst:e}; centre of a face {}",
        at(&v, 20, 20, 4)
    );
    assert!(worst <= 1e-6, "{worst}");
    // On a face, half the directions see out: I − bias is about half.
    let face = at(&v, 20, 20, 3) - 0.1;
    assert!(face > 0.35 && face < 0.65, "{face}");
    // Far outside (a corner, 3 voxels from the block along each axis) nearly all light arrives.
    assert!(at(&v, 0, 0, 0) - 0.1 > 0.7, "{}", at(&v, 0, 0, 0));
}

// ---------------------------------------------------------------------------------------------
// The sweep against the formula
// ---------------------------------------------------------------------------------------------

/// Along an index axis with Δ = 1 voxel (R = 9, a = 1, M = 8) the lattice points are the voxels
/// themselves, so the sweep computes exactly the formula: tolerance 1e-6 on the ao-scene,
/// for each of the six axis directions (each plane axis, both signs).
#[test]
fn sweep_is_exact_when_the_lattice_meets_the_voxels() {
    let (vol, _, l) = ao_scene(24);
    let p = LaoParams { emission: true, ..full(1, 9.0, 8, 1.0) };
    for d in [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ] {
        let mut pass = LaoPass::with_directions(vol.clone(), &l, p, vec![(d, 1.0)]).unwrap();
        pass.add_directions(1, &NoProgress).unwrap();
        let want = reference_direction(&vol, &l, &p, d).unwrap();
        let (_, _, max) = error_stats(&pass.volume().data, &want, 1.0);
        println!("axis {d:?}: max |sweep − formula| = {max:e}");
        assert!(max <= 1e-6, "{d:?}: {max}");
    }
}

/// In general the sweep interpolates each voxel's I_k from the lattice lines around it (module
/// docs, step 5): the one approximation of the formula. On the ao-scene (2-voxel surface
/// ramps, the worst case for interpolation) at 48³, over 6 directions, measured:
/// full resolution mean |error| 0.006–0.013, 99th percentile 0.11–0.21; half resolution mean
/// 0.013–0.032, 99th percentile 0.22–0.40 (the lines are two data voxels apart there). The
/// formula itself is far from smooth at this Δ: moving a point by 3/8 voxel toward a surface
/// changes its I_k by 0.46 (R = 8, M = 8: the first sample crossing the surface ramp). Against
/// the continuous integral see `error_falls_as_k_grows`.
/// Tolerances: mean ≤ 0.015 (full) / 0.035 (half), 99th percentile ≤ 0.25 / 0.45.
#[test]
fn sweep_matches_the_per_voxel_formula() {
    let (vol, _, l) = ao_scene(48);
    for (res, mean_tol, p99_tol) in [(Resolution::Full, 0.015, 0.25), (Resolution::Half, 0.035, 0.45)] {
        let p = LaoParams { resolution: res, ..LaoParams::default() };
        for (d, _) in directions(6) {
            let mut pass = LaoPass::with_directions(vol.clone(), &l, p, vec![(d, 1.0)]).unwrap();
            pass.add_directions(1, &NoProgress).unwrap();
            let want = reference_direction(&vol, &l, &p, d).unwrap();
            let (mean, p99, max) = error_stats(&pass.volume().data, &want, 0.99);
            println!("{res:?} d = {d:.3?}: mean {mean:.4}, p99 {p99:.3}, max {max:.3}");
            assert!(mean <= mean_tol && p99 <= p99_tol, "{res:?} {d:?}: mean {mean}, p99 {p99}");
        }
    }
}

/// Anisotropic, rotated voxels: directions are world vectors and distances are in the smallest
/// spacing, so the sweep and the formula must still agree (same tolerances as above; measured
/// mean 0.0077–0.0088, 99th percentile 0.10–0.11).
#[test]
fn sweep_handles_anisotropic_rotated_voxels() {
    let src = phantom::ao_scene(40).unwrap();
    let data = src.data().clone();
    let geo = Geometry {
        spacing: DVec3::new(1.0, 0.8, 2.0),
        origin: DVec3::ZERO,
        direction: DMat3::from_rotation_z(0.4) * DMat3::from_rotation_x(-0.3),
    };
    let vol = Arc::new(Volume::new([40, 40, 40], data, geo).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let l = lut(&vol, &t);
    let p = LaoParams { resolution: Resolution::Full, radius: 10.0, samples: 12, ..LaoParams::default() };
    for (d, _) in directions(4) {
        let mut pass = LaoPass::with_directions(vol.clone(), &l, p, vec![(d, 1.0)]).unwrap();
        pass.add_directions(1, &NoProgress).unwrap();
        let want = reference_direction(&vol, &l, &p, d).unwrap();
        let (mean, p99, _) = error_stats(&pass.volume().data, &want, 0.99);
        println!("anisotropic d = {d:.3?}: mean {mean:.4}, p99 {p99:.3}");
        assert!(mean <= 0.015 && p99 <= 0.25, "{d:?}: mean {mean}, p99 {p99}");
    }
}

// ---------------------------------------------------------------------------------------------
// Against an independent Monte Carlo estimate of the continuous integral
// ---------------------------------------------------------------------------------------------

/// `(1/(R − a))·∫_a^R exp(−∫_a^s σ) ds` at data position `x`, averaged over `n_dirs` uniformly
/// random directions, each ray integrated in `steps` segments with σ = −ln(1 − α_ref) of the
/// trilinear value at the segment's middle, exactly within each segment.
fn monte_carlo(
    s: &Sampler<u8>,
    l: &TfLut,
    p: &LaoParams,
    x: DVec3,
    n_dirs: usize,
    steps: usize,
    seed: u64,
) -> f64 {
    let len = p.radius - p.offset;
    let h = len / steps as f64;
    // Per table entry: the segment's transmittance e^{−σh} and ∫_0^h e^{−σs} ds.
    let seg: Vec<(f64, f64)> = l
        .rgba
        .iter()
        .map(|e| {
            let a = e[3] as f64;
            if a >= 1.0 {
                (0.0, 0.0)
            } else if a <= 0.0 {
                (1.0, h)
            } else {
                let sigma = -(1.0 - a).ln();
                ((-sigma * h).exp(), (1.0 - (-sigma * h).exp()) / sigma)
            }
        })
        .collect();
    let mut rng = Rng(seed);
    let mut total = 0.0;
    for _ in 0..n_dirs {
        let z = 2.0 * rng.next() - 1.0;
        let phi = std::f64::consts::TAU * rng.next();
        let r = (1.0 - z * z).sqrt();
        let d = DVec3::new(r * phi.cos(), r * phi.sin(), z);
        let (mut t, mut acc) = (1.0, 0.0);
        for j in 0..steps {
            let q = x + d * (p.offset + (j as f64 + 0.5) * h);
            let (tr, integral) = seg[l.index(s.trilinear(q.as_vec3().to_array()))];
            acc += t * integral;
            t *= tr;
        }
        total += acc / len;
    }
    total / n_dirs as f64
}

/// Mean |LAO − MC| for K = 4, 16, 64 at the stride-3 grid points of `vol` where the K = 64 LAO
/// is below 0.97 (4096 random directions, 60 steps per ray), and the number of points.
fn errors_against_monte_carlo(vol: &Arc<Volume>, l: &TfLut, base: &LaoParams) -> (Vec<f64>, usize) {
    let VoxelData::U8(raw) = vol.data() else { panic!("u8 volumes only") };
    let sampler = Sampler::new(raw, vol.dims()).unwrap();
    let reference = compute(vol, l, &LaoParams { directions: 64, ..*base });
    let g = reference.dims;
    let mut points = vec![];
    for z in (1..g[2] - 1).step_by(3) {
        for y in (1..g[1] - 1).step_by(3) {
            for x in (1..g[0] - 1).step_by(3) {
                if at(&reference, x, y, z) < 0.97 {
                    points.push([x, y, z]);
                }
            }
        }
    }
    let truth: Vec<f64> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let x = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            monte_carlo(&sampler, l, base, x, 4096, 60, 1000 + i as u64)
        })
        .collect();
    let errors = [4, 16, 64]
        .iter()
        .map(|&k| {
            let v = compute(vol, l, &LaoParams { directions: k, ..*base });
            points.iter().zip(&truth).map(|(p, t)| (at(&v, p[0], p[1], p[2]) as f64 - t).abs()).sum::<f64>()
                / points.len() as f64
        })
        .collect();
    (errors, points.len())
}

/// The LAO volume of the ao-scene at 32³ against a brute-force Monte Carlo estimate of the
/// continuous integral (4096 random directions per point, 60 steps per ray, σ = −ln(1 − α_ref)
/// of the trilinear value), at the stride-3 grid points whose occlusion is not trivial, with
/// R = 6, a = 0.5 and M = 88 (Δ = 1/16 voxel, so that the formula's discretisation error stays
/// small), full resolution, emission off. Measured mean |LAO − MC| for K = 4, 16, 64 (256):
///
/// - the scene's own τ (opaque objects, α_ref = 0.6, 2-voxel surface ramps), 645 points:
///   0.0364, 0.0115, 0.0097 (0.0099), the MC estimate's own noise 0.0022;
/// - the same with α_ref = 0.1 (semi-transparent), 580 points: 0.0119, 0.0035, 0.0030
///   (0.0031), noise 0.0008.
///
/// Beyond K = 16 the Fibonacci set's angular error is below the floor that the sweep's
/// interpolation across lines sets (step 5 of the sweep): with the opaque τ, the per-voxel
/// formula over the same 64 directions measures 0.0042 against the sweep's 0.0097.
/// Asserted: the error falls with K, by at least 2.5× from 4 to 16, and is below 0.012
/// (opaque) and 0.004 (semi-transparent) at K = 64. Deterministic (seeded), not flaky.
#[test]
fn error_falls_as_k_grows() {
    let base = full(64, 6.0, 88, 0.5);
    let (vol, t, l) = ao_scene(32);
    let semi = lut(
        &vol,
        &TransferFunction { opacity: vec![[0.0, 0.0], [20.0, 0.0], [50.0, 0.1], [255.0, 0.1]], ..t },
    );
    for (what, l, bound) in [("opaque", &l, 0.012), ("semi-transparent", &semi, 0.004)] {
        let (e, n) = errors_against_monte_carlo(&vol, l, &base);
        println!("ao-scene, {what}, {n} points: mean |LAO − MC| for K = 4, 16, 64: {e:.4?}");
        assert!(e[0] > 2.5 * e[1] && e[1] > e[2] && e[2] < bound, "{what}: {e:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Incremental refinement, cancellation, determinism
// ---------------------------------------------------------------------------------------------

/// After each `add_directions` the estimate is `I_bias + (1/k)·Σ_{first k} w_j I_j`: the same as a
/// pass over just those k directions (tolerance 1e-6; measured 0, the same operations in the
/// same order); after all K it is `compute()` bit for bit.
#[test]
fn incremental_refinement_matches_compute() {
    let (vol, _, l) = ao_scene(24);
    let p = LaoParams { directions: 8, bias: 0.05, ..LaoParams::default() };
    let mut pass = LaoPass::new(vol.clone(), &l, p).unwrap();
    let dirs = pass.direction_set().to_vec();
    assert_eq!(dirs, directions(8));
    let before = pass.volume();
    assert!(before.data.iter().all(|&x| x == 1.05), "before any direction: unoccluded");
    let counter = Counter::default();
    let mut prev = 0;
    for (step, want_done) in [(3, 3), (3, 6), (5, 8)] {
        let added = pass.add_directions(step, &counter).unwrap();
        assert_eq!(pass.directions_done(), want_done);
        assert_eq!(added, want_done - prev, "fewer than asked when fewer are left");
        prev = want_done;
        let mut prefix = LaoPass::with_directions(vol.clone(), &l, p, dirs[..want_done].to_vec()).unwrap();
        prefix.add_directions(want_done, &NoProgress).unwrap();
        let (_, _, max) = error_stats(&pass.volume().data, &prefix.volume().data, 1.0);
        println!("after {want_done} directions: max |estimate − pass over them| = {max:e}");
        assert!(max <= 1e-6, "{max}");
    }
    assert!(pass.is_complete());
    assert_eq!(pass.add_directions(4, &NoProgress).unwrap(), 0, "nothing left to add");
    assert_eq!(counter.done.load(Ordering::Relaxed), 8, "one progress unit per direction");
    assert_eq!(pass.volume(), compute(&vol, &l, &p), "complete = compute(), exactly");
}

/// A cancelled pass stops between directions with `CoreError::Cancelled` and keeps the estimate
/// of the directions done before; `compute` reports one stage of K units.
#[test]
fn cancellation_and_progress() {
    let (vol, _, l) = ao_scene(16);
    let p = LaoParams { directions: 4, ..LaoParams::default() };
    let mut pass = LaoPass::new(vol.clone(), &l, p).unwrap();
    pass.add_directions(1, &NoProgress).unwrap();
    let kept = pass.volume();
    let stop = Counter::default();
    stop.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(pass.add_directions(3, &stop), Err(CoreError::Cancelled)));
    assert_eq!(pass.directions_done(), 1);
    assert_eq!(pass.volume(), kept);
    assert!(matches!(lao::compute(vol.clone(), &l, &p, &stop), Err(CoreError::Cancelled)));
    let c = Counter::default();
    lao::compute(vol, &l, &p, &c).unwrap();
    assert_eq!((c.done.load(Ordering::Relaxed), c.total.load(Ordering::Relaxed)), (4, 4));
}

/// The result does not depend on the thread count (1, 2 or 5 threads: bit for bit), nor on the
/// voxel type (u8 data and the same values as f32: bit for bit, the reconstruction is in f32).
#[test]
fn deterministic_across_threads_and_types() {
    let (vol, _, l) = ao_scene(32);
    let p = LaoParams { directions: 6, resolution: Resolution::Full, ..LaoParams::default() };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| compute(&vol, &l, &p))
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(5));
    let VoxelData::U8(raw) = vol.data() else { panic!("u8") };
    let as_f32 =
        Volume::new(vol.dims(), VoxelData::F32(raw.iter().map(|&v| v as f32).collect()), vol.geometry)
            .unwrap();
    let as_f32 = Arc::new(as_f32);
    assert_eq!(
        compute(&as_f32, &lut(&as_f32, &presets::preset("ao-scene", &vol.histogram(256)).unwrap()), &p),
        one
    );
}

// ---------------------------------------------------------------------------------------------
// Emission
// ---------------------------------------------------------------------------------------------

/// A glowing ball (radius 5 voxels, τ: α_ref = 0.3, c_E = 2 inside) lights its surroundings:
/// with emission on, voxels within 4 voxels of its surface get more light (measured mean gain
/// 0.10, largest 0.65; asserted > 0.05 and > 0.2), voxels farther than R_Ω + 2 from it are
/// unchanged (tolerance 1e-6), emission never darkens, and I stays within
/// [I_bias + 1/M, I_bias + 1 + max c_E]. The ao-scene's small emitter (c_E = 4) brightens its
/// neighbourhood too (measured largest gain 0.08 at 32³; asserted > 0.02).
#[test]
fn emission_lights_the_neighbourhood() {
    let centre = DVec3::splat(20.0);
    let dist =
        |x: usize, y: usize, z: usize| (DVec3::new(x as f64, y as f64, z as f64) - centre).length() - 5.0;
    let vol =
        volume_f32([40, 40, 40], Geometry::default(), |x, y, z| (0.5 - dist(x, y, z)).clamp(0.0, 1.0) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [1.0, 0.3]], &[[0.0, 0.0], [1.0, 2.0]]));
    let p = LaoParams {
        directions: 16,
        radius: 8.0,
        samples: 16,
        resolution: Resolution::Full,
        ..LaoParams::default()
    };
    let on = compute(&vol, &l, &LaoParams { emission: true, ..p });
    let off = compute(&vol, &l, &LaoParams { emission: false, ..p });
    let (mut near_gain, mut near_n, mut max_gain, mut far_diff) = (0.0f64, 0, 0f32, 0f32);
    for z in 0..40 {
        for y in 0..40 {
            for x in 0..40 {
                let d = dist(x, y, z);
                let gain = at(&on, x, y, z) - at(&off, x, y, z);
                assert!(gain >= -1e-6, "emission never darkens: {gain} at {x},{y},{z}");
                max_gain = max_gain.max(gain);
                if d > 0.5 && d < 4.0 {
                    near_gain += gain as f64;
                    near_n += 1;
                }
                if d > p.radius + 2.0 {
                    far_diff = far_diff.max(gain.abs());
                }
            }
        }
    }
    let near = near_gain / near_n as f64;
    println!("glowing ball: max gain {max_gain:.3}, mean gain within 4 voxels {near:.3}, far {far_diff:e}");
    assert!(near > 0.05 && max_gain > 0.2, "near {near}, max {max_gain}");
    assert!(far_diff <= 1e-6, "{far_diff}");
    let lo = 1.0 / p.samples as f32 - 1e-6;
    assert!(on.data.iter().all(|&i| i >= lo && i <= 1.0 + 2.0 + 1e-6), "range");
    assert!(off.data.iter().all(|&i| i >= lo && i <= 1.0 + 1e-6), "range");

    let (scene, _, sl) = ao_scene(32);
    let on = compute(&scene, &sl, &LaoParams { emission: true, ..p });
    let off = compute(&scene, &sl, &LaoParams { emission: false, ..p });
    let gain = on.data.iter().zip(&off.data).map(|(a, b)| a - b).fold(0.0, f32::max);
    println!("ao-scene emitter: max gain {gain:.3}");
    assert!(gain > 0.02, "{gain}");
}

// ---------------------------------------------------------------------------------------------
// Parameters and errors
// ---------------------------------------------------------------------------------------------

#[test]
fn bad_parameters_are_errors_not_panics() {
    let (vol, _, l) = ao_scene(16);
    let p = LaoParams::default();
    for bad in [
        LaoParams { directions: 0, ..p },
        LaoParams { samples: 0, ..p },
        LaoParams { radius: 0.5, ..p },
        LaoParams { offset: f64::NAN, ..p },
        LaoParams { bias: -1.0, ..p },
    ] {
        assert!(matches!(LaoPass::new(vol.clone(), &l, bad), Err(CoreError::InvalidParameter(_))), "{bad:?}");
    }
    let flat = volume_f32([8, 8, 1], Geometry::default(), |_, _, _| 0.0);
    assert!(matches!(
        LaoPass::new(flat.clone(), &lut(&flat, &tf(&[[0.0, 0.5]], &[])), p),
        Err(CoreError::InvalidVolume(_))
    ));
    let not_unit = vec![([1.0, 1.0, 0.0], 1.0)];
    assert!(LaoPass::with_directions(vol.clone(), &l, p, not_unit).is_err());
    assert!(LaoPass::with_directions(vol.clone(), &l, p, vec![]).is_err(), "no directions");
    assert!(reference_direction(&vol, &l, &LaoParams { samples: 0, ..p }, [0.0, 0.0, 1.0]).is_err());
}

/// A 2-voxel-thin volume and tiny grids at quarter resolution still work (every grid has at
/// least 2 voxels per axis), and odd direction sets (one direction, straight along an axis).
#[test]
fn small_and_degenerate_grids() {
    let vol = volume_f32([2, 3, 5], Geometry::default(), |x, y, z| (x + y + z) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [6.0, 0.8]], &[[0.0, 0.0], [6.0, 1.0]]));
    for res in [Resolution::Full, Resolution::Half, Resolution::Quarter] {
        for k in [1, 2, 5] {
            let v = compute(&vol, &l, &LaoParams { directions: k, resolution: res, ..LaoParams::default() });
            assert!(v.dims.iter().all(|&d| d >= 2));
            assert!(v.data.iter().all(|x| x.is_finite() && *x >= 1.0 / 16.0 - 1e-6 && *x <= 2.0 + 1e-6));
        }
    }
}

/// Many directions (random, the 26 grid diagonals and axes, exact ties between axes), every
/// resolution, anisotropic voxels, long and short samples (q > 1 lattice steps per sample, and
/// Δ = 1/64): the sweep never leaves its windows (it would panic), and every value is within
/// [I_bias + 1/M, I_bias + 1 + max c_E] and within 0.5 of the per-voxel formula.
#[test]
fn any_direction_stays_in_range() {
    let geo = Geometry { spacing: DVec3::new(1.0, 1.5, 0.6), ..Geometry::default() };
    let vol = volume_f32([19, 14, 23], geo, |x, y, z| ((x * x + 3 * y + z * z) % 17) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [16.0, 0.7]], &[[0.0, 0.0], [16.0, 1.5]]));
    let mut rng = Rng(7);
    let mut dirs: Vec<[f64; 3]> = (0..24)
        .map(|_| {
            let z = 2.0 * rng.next() - 1.0;
            let phi = std::f64::consts::TAU * rng.next();
            let r = (1.0 - z * z).sqrt();
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect();
    for x in -1i32..=1 {
        for y in -1i32..=1 {
            for z in -1i32..=1 {
                let v = DVec3::new(x as f64, y as f64, z as f64);
                if v != DVec3::ZERO {
                    dirs.push(v.normalize().to_array());
                }
            }
        }
    }
    // The largest |LAO − reference| over the directions, per (R, M) case and resolution (full,
    // half, quarter), on values in [0, 2.5]. Measured 2026-12-20 (deterministic: fixed
    // directions, no threads in the sums): R 16 M 16: 0.248, 0.431, 0.421; R 30 M 3: 0.475,
    // 0.477, 0.458 (three samples along 30 voxels); R 2 M 96: 0.175, 0.268, 0.271. Bounds:
    // the measured value + 0.02 (float rounding across platforms), rounded up to 0.01.
    let mut worst = vec![];
    for (radius, samples, offset, bounds) in [
        (16.0, 16, 1.0, [0.27, 0.46, 0.45]),
        (30.0, 3, 0.5, [0.50, 0.50, 0.48]),
        (2.0, 96, 0.5, [0.20, 0.29, 0.30]),
    ] {
        for (res, bound) in [Resolution::Full, Resolution::Half, Resolution::Quarter].into_iter().zip(bounds)
        {
            let mut case_max = 0.0f64;
            let p = LaoParams {
                directions: 1,
                radius,
                samples,
                offset,
                bias: 0.2,
                resolution: res,
                emission: true,
            };
            for d in &dirs {
                let mut pass = LaoPass::with_directions(vol.clone(), &l, p, vec![(*d, 1.0)]).unwrap();
                pass.add_directions(1, &NoProgress).unwrap();
                let v = pass.volume();
                let lo = 0.2 + 1.0 / samples as f32 - 1e-5;
                assert!(v.data.iter().all(|&x| x >= lo && x <= 0.2 + 2.5 + 1e-5), "{d:?} {res:?} R={radius}");
                let want = reference_direction(&vol, &l, &p, *d).unwrap();
                let (_, _, max) =
                    error_stats(&v.data.iter().map(|x| x - 0.2).collect::<Vec<_>>(), &want, 1.0);
                case_max = case_max.max(max as f64);
            }
            println!("R = {radius}, M = {samples}, {res:?}: largest error over the directions {case_max:.4}");
            worst.push((radius, res, case_max, bound));
        }
    }
    for (radius, res, max, bound) in worst {
        assert!(max < bound, "R={radius} {res:?}: largest error {max}, bound {bound}");
    }
}

// ---------------------------------------------------------------------------------------------
// LAO shading in the renderer
// ---------------------------------------------------------------------------------------------

fn camera(vol: &Volume, azimuth: f64) -> Camera {
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth, elevation: 25.0, distance: None, fov_y_deg: 30.0, orthographic: false };
    Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, 1.0)
}

fn mean_abs_diff(a: &Image, b: &Image) -> f64 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).abs() as f64).sum::<f64>())
        .sum::<f64>()
        / (3 * a.pixels.len()) as f64
}

/// `Shading::Lao` on the ao-scene renders, and differs from Phong (measured mean |Δ| 0.13 per
/// channel; asserted > 0.01); LAO × diffuse and LAO + Phong render too. The renderer keeps the
/// LAO volume across camera moves: a frame from another side renders without setting it again,
/// and the cache that holds it recomputes only on a τ change, never on a camera change (counted).
#[test]
fn lao_shading_renders_and_survives_camera_moves() {
    let (vol, t, l) = ao_scene(40);
    let p = LaoParams { directions: 16, ..LaoParams::default() };
    let mut cache = IllumCache::new(DEPENDS);
    let illum = cache.get_or_compute(|| lao::compute(vol.clone(), &l, &p, &NoProgress)).unwrap();
    let mut r = CpuRenderer::new(vol.clone()).unwrap();
    r.set_transfer_function(&t).unwrap();
    r.set_illumination(Some(illum)).unwrap();
    let params = |shading| RenderParams { width: 48, height: 48, shading, ..RenderParams::default() };
    let cam_a = camera(&vol, 30.0);
    let lao_a = r.render(&cam_a, &params(Shading::Lao), &NoProgress).unwrap();
    let phong_a = r.render(&cam_a, &params(Shading::Phong), &NoProgress).unwrap();
    let d = mean_abs_diff(&lao_a, &phong_a);
    println!("LAO vs Phong: mean |Δ| = {d:.4}");
    assert!(d > 0.01, "{d}");
    for s in [Shading::LaoDiffuse, Shading::LaoPhong] {
        let img = r.render(&cam_a, &params(s), &NoProgress).unwrap();
        assert!(mean_abs_diff(&img, &lao_a) > 1e-3, "{s:?} looks like plain LAO");
    }
    // A camera move: the scene reports it, nothing is recomputed, the renderer still has the
    // volume.
    assert!(!cache.changed(Depends { camera: true, ..Default::default() }));
    let again = cache.get_or_compute(|| panic!("a camera move must not recompute LAO")).unwrap();
    assert_eq!(cache.computations(), 1);
    let lao_b = r.render(&camera(&vol, 150.0), &params(Shading::Lao), &NoProgress).unwrap();
    assert!(mean_abs_diff(&lao_a, &lao_b) > 1e-3, "the view changed");
    assert_eq!(Arc::strong_count(&again), 3, "cache, renderer and this test share one volume");
    // A τ change invalidates it: the next frame recomputes.
    assert!(cache.changed(Depends { tf: true, ..Default::default() }));
    cache.get_or_compute(|| lao::compute(vol.clone(), &l, &p, &NoProgress)).unwrap();
    assert_eq!(cache.computations(), 2);
}
