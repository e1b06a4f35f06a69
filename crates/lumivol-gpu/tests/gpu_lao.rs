//! Tests of local ambient occlusion on the GPU (Hernell et al. 2007; TECHNIQUES.md §3), run for
//! real on whatever adapter wgpu finds (lavapipe here and in CI): known answers (an empty
//! volume, a homogeneous medium in closed form, the inside of an opaque block), the GPU against
//! the CPU's per-voxel formula (`reference_direction`) and against the CPU pass (`LaoPass`) on a
//! phantom and on a real CT, incremental refinement, slabs, τ changes, cancellation, and bad
//! parameters.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-gpu --test gpu_lao -- --nocapture`). Without an adapter the GPU
//! tests print `SKIPPED` and pass, except under `CI`, where they fail.

mod common;

use glam::{DMat3, DVec3};
use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{phantom, presets, CoreError, Geometry, Volume, VoxelData};
use lumivol_cpu::illum::lao::{self as cpu_lao, reference_direction};
use lumivol_gpu::illum::lao::{self as gpu_lao, GpuLaoPass};
use lumivol_gpu::GpuError;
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

fn lut(vol: &Volume, t: &TransferFunction) -> TfLut {
    TfLut::for_volume(t, vol).unwrap()
}

/// The ao-scene phantom (u8, an emissive sphere) with its preset τ.
fn ao_scene(n: usize) -> (Arc<Volume>, TfLut) {
    let vol = Arc::new(phantom::ao_scene(n).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let l = lut(&vol, &t);
    (vol, l)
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

/// The whole LAO volume on the GPU, or `None` without an adapter.
fn gpu_compute(vol: &Arc<Volume>, l: &TfLut, p: &LaoParams, test: &str) -> Option<IllumVolume> {
    common::skip_without_adapter(gpu_lao::compute(vol.clone(), l, p, &NoProgress), test)
}

/// `I_k` of one direction on the GPU (a pass over that direction alone, weight 1, no bias).
fn gpu_direction(vol: &Arc<Volume>, l: &TfLut, p: &LaoParams, d: [f64; 3], test: &str) -> Option<Vec<f32>> {
    let p = LaoParams { bias: 0.0, ..*p };
    let mut pass =
        common::skip_without_adapter(GpuLaoPass::with_directions(vol.clone(), l, p, vec![(d, 1.0)]), test)?;
    pass.add_directions(1, &NoProgress).unwrap();
    Some(pass.volume().unwrap().data)
}

/// Largest absolute difference, root mean square difference, mean absolute difference.
fn diff(a: &[f32], b: &[f32]) -> (f32, f64, f64) {
    assert_eq!(a.len(), b.len());
    let (mut max, mut sq, mut abs) = (0f32, 0f64, 0f64);
    for (x, y) in a.iter().zip(b) {
        let d = (x - y).abs();
        max = max.max(if d.is_nan() { f32::INFINITY } else { d });
        sq += (d as f64) * (d as f64);
        abs += d as f64;
    }
    (max, (sq / a.len() as f64).sqrt(), abs / a.len() as f64)
}

fn at(v: &IllumVolume, x: usize, y: usize, z: usize) -> f32 {
    v.data[x + v.dims[0] * (y + v.dims[1] * z)]
}

// ---------------------------------------------------------------------------------------------
// Known answers
// ---------------------------------------------------------------------------------------------

/// τ with zero opacity everywhere: every I_k = (1/M)·M = 1 and I = 1 + I_bias, at every
/// resolution, for anisotropic and rotated voxels, on the LAO grid and geometry the CPU pass
/// uses. Tolerance 1e-6 (measured 0).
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
        let Some(v) = gpu_compute(&vol, &l, &p, "empty_volume_is_fully_lit") else { return };
        let cpu = cpu_lao::compute(vol.clone(), &l, &p, &NoProgress).unwrap();
        assert_eq!(
            (v.dims, v.channels, v.geometry),
            (cpu.dims, cpu.channels, cpu.geometry),
            "the CPU's grid"
        );
        for &x in &v.data {
            worst = worst.max((x - (1.0 + bias as f32)).abs());
        }
    }
    println!("empty volume on the GPU: largest |I − (1 + bias)| = {worst:e}");
    assert!(worst <= 1e-6, "{worst}");
}

/// A homogeneous medium of opacity α_ref (positions outside the box clamped into it, so every
/// voxel sees the same M samples): the discrete sum is the geometric series
/// `D = (1/M)·(1 − q^M)/(1 − q)`, `q = (1 − α)^Δ` (tolerance 1e-5: f32 products of 16 factors,
/// as on the CPU), and lies above the continuous integral `C = (1 − e^{−σL})/(σL)` by at most
/// `C·(σΔ/2 + (σΔ)²/12)` (the left Riemann sum's error; see crates/lumivol-cpu/tests/lao.rs).
#[test]
fn homogeneous_medium_matches_the_closed_form() {
    let vol = volume_f32([24, 20, 22], Geometry::default(), |_, _, _| 1.0);
    for alpha in [0.05f64, 0.3] {
        let l = lut(&vol, &tf(&[[0.0, alpha], [2.0, alpha]], &[]));
        for res in [Resolution::Full, Resolution::Half] {
            let p = LaoParams { resolution: res, emission: false, ..LaoParams::default() };
            let Some(v) = gpu_compute(&vol, &l, &p, "homogeneous_medium_matches_the_closed_form") else {
                return;
            };
            let (m, delta, len) = (p.samples as f64, p.spacing(), p.radius - p.offset);
            let q = (1.0 - alpha).powf(delta);
            let discrete = (1.0 - q.powf(m)) / (1.0 - q) / m;
            let sigma = -(1.0 - alpha).ln();
            let continuous = (1.0 - (-sigma * len).exp()) / (sigma * len);
            let x = sigma * delta;
            let worst = v.data.iter().map(|&i| (i as f64 - discrete).abs()).fold(0.0, f64::max);
            let err = discrete - continuous;
            println!(
                "α = {alpha} {res:?}: GPU I = {:.6}, closed form {discrete:.6} (|Δ| ≤ {worst:.1e}), continuous \
                 {continuous:.6}",
                v.data[0]
            );
            assert!(worst <= 1e-5, "{worst}");
            assert!(err >= 0.0 && err <= continuous * (x / 2.0 + x * x / 12.0), "{err}");
        }
    }
}

/// Deep inside an opaque block (α_ref = 1, farther than R_Ω + 2 voxels from its faces) every
/// product after the first term is 0: I = I_bias + 1/M exactly (tolerance 1e-6). On a face
/// about half the directions see out (0.35 < I − bias < 0.65).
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
    let Some(v) = gpu_compute(&vol, &l, &p, "inside_an_opaque_block_is_dark") else { return };
    let want = (p.bias + 1.0 / p.samples as f64) as f32;
    let mut worst = 0f32;
    for z in 14..26 {
        for y in 14..26 {
            for x in 14..26 {
                worst = worst.max((at(&v, x, y, z) - want).abs());
            }
        }
    }
    let face = at(&v, 20, 20, 3) - 0.1;
    println!("opaque block on the GPU: deep inside |I − (bias + 1/M)| ≤ {worst:e}; face {face}");
    assert!(worst <= 1e-6, "{worst}");
    assert!(face > 0.35 && face < 0.65, "{face}");
}

// ---------------------------------------------------------------------------------------------
// Against the CPU
// ---------------------------------------------------------------------------------------------

/// The GPU evaluates the CPU's per-voxel formula (`reference_direction`): on the ao-scene (u8,
/// 2-voxel surface ramps, an emissive sphere; emission on) at 40³, for 6 directions at full and
/// half resolution, the two agree to float precision. They differ only where an f32 sample
/// position (the CPU forms it in f64) lands a rounding error from a τ table boundary and takes
/// the neighbouring entry. Measured on lavapipe: largest |Δ| 2.7e-5–1.1e-3 at full resolution
/// (0–4.1e-4 at half), RMS 1.1e-7–4.3e-6 (0–4.2e-6).
/// Tolerances: largest |Δ| ≤ 2e-3, RMS ≤ 2e-5.
#[test]
fn gpu_matches_the_per_voxel_formula() {
    let (vol, l) = ao_scene(40);
    for res in [Resolution::Full, Resolution::Half] {
        let p = LaoParams { resolution: res, ..LaoParams::default() };
        for (d, _) in directions(6) {
            let Some(g) = gpu_direction(&vol, &l, &p, d, "gpu_matches_the_per_voxel_formula") else { return };
            let want = reference_direction(&vol, &l, &p, d).unwrap();
            let (max, rms, _) = diff(&g, &want);
            println!("{res:?} d = {d:.3?}: GPU − formula max {max:.2e}, RMS {rms:.2e}");
            assert!(max <= 2e-3 && rms <= 2e-5, "{res:?} {d:?}: max {max}, rms {rms}");
        }
    }
}

/// The whole LAO volume (K = 16, emission on, bias 0.1) on the GPU against the CPU pass, whose
/// sweep interpolates each voxel's I_k from lattice lines (its one approximation of the formula;
/// crates/lumivol-cpu/tests/lao.rs bounds it per direction: mean ≤ 0.015 full, 0.035 half).
/// Averaged over 16 directions the errors partly cancel. Measured on lavapipe: full mean 0.0041,
/// RMS 0.0068, largest 0.059; half 0.0083, 0.0131, 0.102.
/// Tolerances: mean |Δ| ≤ 0.01 (full) / 0.02 (half), RMS ≤ 0.02 / 0.04, largest ≤ 0.15 / 0.3.
#[test]
fn gpu_matches_the_cpu_pass() {
    let (vol, l) = ao_scene(40);
    for (res, mean_tol, rms_tol, max_tol) in
        [(Resolution::Full, 0.01, 0.02, 0.15), (Resolution::Half, 0.02, 0.04, 0.3)]
    {
        let p = LaoParams { resolution: res, bias: 0.1, ..LaoParams::default() };
        let Some(g) = gpu_compute(&vol, &l, &p, "gpu_matches_the_cpu_pass") else { return };
        let c = cpu_lao::compute(vol.clone(), &l, &p, &NoProgress).unwrap();
        assert_eq!((g.dims, g.geometry), (c.dims, c.geometry));
        let (max, rms, mean) = diff(&g.data, &c.data);
        println!("{res:?} K = 16: GPU − CPU pass mean {mean:.4}, RMS {rms:.4}, max {max:.3}");
        assert!(mean <= mean_tol && rms <= rms_tol && (max as f64) <= max_tol, "{res:?}: {mean} {rms} {max}");
    }
}

/// A real CT (CT_pitch: 175×248×58 u8, 0.8125×0.8125×2.397 mm, acquired in pitch so its axes
/// are rotated in world space) with the `auto` τ, at half resolution: against the per-voxel
/// formula for 3 directions (tolerances as on the phantom: max ≤ 2e-3, RMS ≤ 2e-5; measured
/// max 1.7e-4, RMS 2.2e-6) and the whole K = 16 volume against the CPU pass, whose sweep aliases
/// more at half resolution (tolerances mean ≤ 0.015, RMS ≤ 0.03; measured mean 0.0085, RMS
/// 0.0162, largest 0.142).
#[test]
fn gpu_matches_the_cpu_on_a_real_ct() {
    let test = "gpu_matches_the_cpu_on_a_real_ct";
    let Some(path) = lumivol_io::testdata::shared_file("ct/CT_pitch.nii.gz", test) else { return };
    let vol = Arc::new(lumivol_io::load(&path, &Default::default()).unwrap());
    let l = lut(&vol, &presets::auto(&vol.histogram(256)));
    let p = LaoParams { resolution: Resolution::Half, ..LaoParams::default() };
    for (d, _) in directions(3) {
        let Some(g) = gpu_direction(&vol, &l, &p, d, test) else { return };
        let want = reference_direction(&vol, &l, &p, d).unwrap();
        let (max, rms, _) = diff(&g, &want);
        println!("CT_pitch d = {d:.3?}: GPU − formula max {max:.2e}, RMS {rms:.2e}");
        assert!(max <= 2e-3 && rms <= 2e-5, "{d:?}: max {max}, rms {rms}");
    }
    let Some(g) = gpu_compute(&vol, &l, &p, test) else { return };
    let c = cpu_lao::compute(vol.clone(), &l, &p, &NoProgress).unwrap();
    let (max, rms, mean) = diff(&g.data, &c.data);
    println!("CT_pitch K = 16: GPU − CPU pass mean {mean:.4}, RMS {rms:.4}, max {max:.3}");
    assert!(mean <= 0.015 && rms <= 0.03, "mean {mean}, rms {rms}, max {max}");
}

/// Empty-space skipping is exact: with it on (samples in fine bricks τ leaves inert add `t`
/// without reading the voxels) and off, the volume is the same bit for bit, on the ao-scene and
/// on a real CT (where most bricks are air), and skipping does skip (inert fraction printed;
/// asserted > 0.1).
#[test]
fn empty_space_skipping_is_exact() {
    let test = "empty_space_skipping_is_exact";
    let mut cases = vec![ao_scene(32)];
    if let Some(path) = lumivol_io::testdata::shared_file("ct/CT_pitch.nii.gz", test) {
        let vol = Arc::new(lumivol_io::load(&path, &Default::default()).unwrap());
        let l = lut(&vol, &presets::auto(&vol.histogram(256)));
        cases.push((vol, l));
    }
    for (vol, l) in cases {
        let p = LaoParams { directions: 4, ..LaoParams::default() };
        let Some(mut on) = common::skip_without_adapter(GpuLaoPass::new(vol.clone(), &l, p), test) else {
            return;
        };
        let mut off = GpuLaoPass::new(vol.clone(), &l, p).unwrap();
        off.set_empty_space_skipping(false).unwrap();
        on.add_directions(4, &NoProgress).unwrap();
        off.add_directions(4, &NoProgress).unwrap();
        println!("{}: inert fraction {:.3}", vol.name, on.inert_fraction());
        assert!(on.inert_fraction() > 0.1, "{}", on.inert_fraction());
        assert_eq!(on.volume().unwrap(), off.volume().unwrap(), "{}", vol.name);
    }
}

// ---------------------------------------------------------------------------------------------
// Incremental refinement, slabs, τ changes, cancellation
// ---------------------------------------------------------------------------------------------

/// Adding directions in batches (3, 3, then 5 asked with 2 per dispatch) gives after each step
/// the estimate of a pass over just those directions, and at the end `compute()` bit for bit:
/// each voxel adds w_k·I_k in the same order whatever the batches. Tolerance: exact (measured 0).
#[test]
fn incremental_refinement_matches_compute() {
    let (vol, l) = ao_scene(24);
    let p = LaoParams { directions: 8, bias: 0.05, ..LaoParams::default() };
    let test = "incremental_refinement_matches_compute";
    let Some(mut pass) = common::skip_without_adapter(GpuLaoPass::new(vol.clone(), &l, p), test) else {
        return;
    };
    pass.set_max_batch(2);
    let dirs = pass.direction_set().to_vec();
    assert_eq!(dirs, directions(8));
    assert!(pass.volume().unwrap().data.iter().all(|&x| x == 1.05), "before any direction: unoccluded");
    let counter = Counter::default();
    let mut prev = 0;
    for (step, want_done) in [(3, 3), (3, 6), (5, 8)] {
        let added = pass.add_directions(step, &counter).unwrap();
        assert_eq!((pass.directions_done(), added), (want_done, want_done - prev));
        prev = want_done;
        let mut prefix = GpuLaoPass::with_directions(vol.clone(), &l, p, dirs[..want_done].to_vec()).unwrap();
        prefix.add_directions(want_done, &NoProgress).unwrap();
        assert_eq!(pass.volume().unwrap(), prefix.volume().unwrap(), "after {want_done} directions");
    }
    assert!(pass.is_complete());
    assert_eq!(pass.add_directions(4, &NoProgress).unwrap(), 0, "nothing left to add");
    assert_eq!(counter.done.load(Ordering::Relaxed), 8, "one progress unit per direction");
    assert_eq!(pass.volume().unwrap(), gpu_lao::compute(vol, &l, &p, &NoProgress).unwrap(), "= compute()");
}

/// The running sum cut into slabs of 3 z-slices (as the device's buffer limits would cut a large
/// grid) gives the same volume as one slab, bit for bit.
#[test]
fn slabs_give_the_same_volume() {
    let (vol, l) = ao_scene(20);
    let p = LaoParams { directions: 4, resolution: Resolution::Full, ..LaoParams::default() };
    let dirs = directions(4);
    let test = "slabs_give_the_same_volume";
    let Some(mut one) =
        common::skip_without_adapter(GpuLaoPass::with_directions(vol.clone(), &l, p, dirs.clone()), test)
    else {
        return;
    };
    let mut cut = GpuLaoPass::with_slab_limit(vol, &l, p, dirs, Some(3)).unwrap();
    assert_eq!(one.slabs(), vec![0..20]);
    assert_eq!(cut.slabs().len(), 7);
    one.add_directions(4, &NoProgress).unwrap();
    cut.add_directions(4, &NoProgress).unwrap();
    assert_eq!(one.volume().unwrap(), cut.volume().unwrap());
}

/// A τ change starts the pass over: after `set_transfer_function` and all directions the volume
/// is that of a fresh pass with the new τ, bit for bit; a table of another size is refused.
#[test]
fn a_transfer_function_change_recomputes() {
    let (vol, l) = ao_scene(20);
    let other = lut(&vol, &tf(&[[0.0, 0.0], [100.0, 0.3], [255.0, 0.9]], &[[200.0, 0.0], [255.0, 2.0]]));
    let p = LaoParams { directions: 4, ..LaoParams::default() };
    let test = "a_transfer_function_change_recomputes";
    let Some(mut pass) = common::skip_without_adapter(GpuLaoPass::new(vol.clone(), &l, p), test) else {
        return;
    };
    pass.add_directions(4, &NoProgress).unwrap();
    let first = pass.volume().unwrap();
    pass.set_transfer_function(&other).unwrap();
    assert_eq!(pass.directions_done(), 0);
    pass.add_directions(4, &NoProgress).unwrap();
    let fresh = gpu_lao::compute(vol, &other, &p, &NoProgress).unwrap();
    assert_eq!(pass.volume().unwrap(), fresh);
    assert_ne!(first, fresh, "the τ matters");
    let mut short = other.clone();
    short.rgba.truncate(10);
    short.emission.truncate(10);
    assert!(pass.set_transfer_function(&short).is_err());
}

/// A cancelled pass stops between batches with `Cancelled` and keeps the estimate of the
/// directions done before.
#[test]
fn cancellation_keeps_the_estimate() {
    let (vol, l) = ao_scene(16);
    let p = LaoParams { directions: 4, ..LaoParams::default() };
    let test = "cancellation_keeps_the_estimate";
    let Some(mut pass) = common::skip_without_adapter(GpuLaoPass::new(vol, &l, p), test) else { return };
    pass.add_directions(1, &NoProgress).unwrap();
    let kept = pass.volume().unwrap();
    let stop = Counter::default();
    stop.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(pass.add_directions(3, &stop), Err(GpuError::Core(CoreError::Cancelled))));
    assert_eq!(pass.directions_done(), 1);
    assert_eq!(pass.volume().unwrap(), kept);
}

/// Voxel types other than u8 take other texture formats (i16 with negative values: R16Snorm or
/// R32Float; f32: R32Float): the ao-scene mapped to i16 `4v − 500` and to f32 `v/255` agrees with
/// the formula as the u8 one does (tolerances as above: max ≤ 2e-3, RMS ≤ 2e-5).
#[test]
fn other_voxel_types_match_the_formula() {
    let src = phantom::ao_scene(24).unwrap();
    let VoxelData::U8(v) = src.data() else { panic!("the ao-scene is u8") };
    for data in [
        VoxelData::I16(v.iter().map(|&x| 4 * x as i16 - 500).collect()),
        VoxelData::F32(v.iter().map(|&x| x as f32 / 255.0).collect()),
    ] {
        let vol = Arc::new(Volume::new(src.dims(), data, src.geometry).unwrap());
        let l = lut(&vol, &presets::auto(&vol.histogram(256)));
        let p = LaoParams { resolution: Resolution::Full, ..LaoParams::default() };
        for (d, _) in directions(2) {
            let Some(g) = gpu_direction(&vol, &l, &p, d, "other_voxel_types_match_the_formula") else {
                return;
            };
            let (max, rms, _) = diff(&g, &reference_direction(&vol, &l, &p, d).unwrap());
            println!("{:?}: GPU − formula max {max:.2e}, RMS {rms:.2e}", vol.scalar_type());
            assert!(max <= 2e-3 && rms <= 2e-5, "{:?}: max {max}, rms {rms}", vol.scalar_type());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------------------------

/// A volume one voxel wider than the device's largest 3D texture is refused with
/// `VolumeTooLarge`, before anything is uploaded.
#[test]
fn a_volume_beyond_the_device_limits_is_refused() {
    let (small, l) = ao_scene(8);
    let p = LaoParams { directions: 1, radius: 4.0, samples: 4, ..LaoParams::default() };
    let test = "a_volume_beyond_the_device_limits_is_refused";
    let Some(pass) = common::skip_without_adapter(GpuLaoPass::new(small, &l, p), test) else { return };
    let max = pass.volume_limits().max_texture_dimension_3d as usize;
    drop(pass);
    let vol = Arc::new(
        Volume::new([max + 1, 2, 2], VoxelData::U8(vec![7; (max + 1) * 4].into()), Geometry::default())
            .unwrap(),
    );
    let l = lut(&vol, &tf(&[[0.0, 0.1]], &[]));
    match GpuLaoPass::new(vol, &l, p) {
        Err(GpuError::VolumeTooLarge { max: m, .. }) => assert_eq!(m as usize, max),
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("a {}-wide volume was accepted", max + 1),
    }
}

/// Bad parameters, a flat volume, bad directions and an empty τ table are errors, found before
/// any device is opened (so these run without an adapter too).
#[test]
fn bad_parameters_are_errors_not_panics() {
    let (vol, l) = ao_scene(16);
    let p = LaoParams::default();
    for bad in [
        LaoParams { directions: 0, ..p },
        LaoParams { samples: 0, ..p },
        LaoParams { radius: 0.5, ..p },
        LaoParams { offset: f64::NAN, ..p },
        LaoParams { bias: -1.0, ..p },
        LaoParams { samples: 1024, radius: 4.0, ..p },
    ] {
        let r = GpuLaoPass::new(vol.clone(), &l, bad);
        assert!(matches!(r, Err(GpuError::Core(CoreError::InvalidParameter(_)))), "{bad:?}");
    }
    let flat = volume_f32([8, 8, 1], Geometry::default(), |_, _, _| 0.0);
    let r = GpuLaoPass::new(flat.clone(), &lut(&flat, &tf(&[[0.0, 0.5]], &[])), p);
    assert!(matches!(r, Err(GpuError::Core(CoreError::InvalidVolume(_)))));
    let r = GpuLaoPass::with_directions(vol.clone(), &l, p, vec![([1.0, 1.0, 0.0], 1.0)]);
    assert!(matches!(r, Err(GpuError::Core(CoreError::InvalidParameter(_)))), "not a unit vector");
    let r = GpuLaoPass::with_directions(vol.clone(), &l, p, vec![([0.0, 0.0, 1.0], f64::NAN)]);
    assert!(r.is_err(), "a NaN weight");
    assert!(GpuLaoPass::with_directions(vol.clone(), &l, p, vec![]).is_err(), "no directions");
    let mut empty = l.clone();
    empty.rgba.clear();
    empty.emission.clear();
    let r = GpuLaoPass::new(vol, &empty, p);
    assert!(matches!(r, Err(GpuError::Core(CoreError::InvalidTransferFunction(_)))));
}
