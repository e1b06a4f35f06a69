//! Tests of global light propagation on the GPU (Hernell et al. 2008; TECHNIQUES.md §5), run
//! for real on whatever adapter wgpu finds (lavapipe here and in CI): known answers (an empty
//! volume, a homogeneous medium and a slab against `exp(−σ d)`, a point light), lights adding,
//! the GPU light volume against the CPU's `glp::compute` on a phantom and on a real CT,
//! scattering against the CPU's per-voxel gather, slabs, light and τ changes, cancellation, and
//! bad parameters and too-large grids as errors.
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-gpu --test gpu_glp -- --nocapture`). Without an adapter the GPU
//! tests print `SKIPPED` and pass, except under `CI`, where they fail.

mod common;

use glam::{DMat3, DVec3};
use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering};
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::{phantom, presets, CoreError, Geometry, Volume, VoxelData};
use lumivol_cpu::illum::glp as cpu_glp;
use lumivol_gpu::illum::glp::{self as gpu_glp, GpuGlpPass};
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

fn tf(opacity: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 1.0, 1.0, 1.0]],
        opacity: opacity.to_vec(),
        emission: vec![],
    }
}

/// τ for the Shepp–Logan phantom (as the CPU tests): the skull dense, the brain translucent.
fn sl_tf() -> TransferFunction {
    tf(&[[0.0, 0.0], [0.05, 0.0], [0.2, 0.05], [0.4, 0.15], [1.0, 0.6]])
}

fn lut(vol: &Volume, t: &TransferFunction) -> TfLut {
    TfLut::for_volume(t, vol).unwrap()
}

fn params(lights: Vec<GlpLight>, segment: f64, samples: usize, resolution: Resolution) -> GlpParams {
    GlpParams { lights, segment_length: segment, samples, resolution, light_dims: None, scattering: None }
}

/// The GPU light volume, or `None` without an adapter.
fn gpu(vol: &Arc<Volume>, l: &TfLut, p: &GlpParams, test: &str) -> Option<IllumVolume> {
    common::skip_without_adapter(gpu_glp::compute(vol.clone(), l, p, &NoProgress), test)
}

fn cpu(vol: &Volume, l: &TfLut, p: &GlpParams) -> IllumVolume {
    cpu_glp::compute(vol, l, p, &NoProgress).unwrap()
}

/// Mean and largest absolute difference over all values.
fn diff(a: &[f32], b: &[f32]) -> (f64, f32) {
    assert_eq!(a.len(), b.len());
    let mut max = 0f32;
    let mut sum = 0f64;
    for (x, y) in a.iter().zip(b) {
        let d = (x - y).abs();
        max = max.max(if d.is_nan() { f32::INFINITY } else { d });
        sum += d as f64;
    }
    (sum / a.len() as f64, max)
}

/// The data-index position of light voxel `i` of `v` (x fastest), for data of `n`.
fn data_pos(v: &IllumVolume, n: [usize; 3], i: usize) -> DVec3 {
    let g = v.dims;
    let j = DVec3::new((i % g[0]) as f64, ((i / g[0]) % g[1]) as f64, (i / (g[0] * g[1])) as f64);
    let r = DVec3::new(
        (n[0] - 1) as f64 / (g[0] - 1) as f64,
        (n[1] - 1) as f64 / (g[1] - 1) as f64,
        (n[2] - 1) as f64 / (g[2] - 1) as f64,
    );
    j * r
}

// ---------------------------------------------------------------------------------------------
// Known answers
// ---------------------------------------------------------------------------------------------

/// τ transparent everywhere: every voxel holds `Σ I_0·c` (a directional and a point light,
/// coloured, on a rotated anisotropic grid at half resolution), and with scattering
/// `2·Σ I_0·c + I_bias`. Tolerances 1e-6 and 1e-5 (f32 rounding), as on the CPU.
#[test]
fn empty_volume_leaves_the_light_at_i0() {
    let test = "empty_volume_leaves_the_light_at_i0";
    let geo = Geometry {
        spacing: DVec3::new(0.7, 1.0, 2.5),
        origin: DVec3::new(3.0, -2.0, 1.0),
        direction: DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z),
    };
    let vol = volume_f32([21, 17, 9], geo, |x, y, z| ((x * 7 + y * 3 + z) % 11) as f32);
    let l = lut(&vol, &tf(&[[0.0, 0.0], [10.0, 0.0]]));
    let lights = vec![
        GlpLight::directional([1.0, -2.0, 0.5]).with([1.0, 0.5, 0.25], 2.0),
        GlpLight::point([5.0, 0.0, 7.0]).with([0.0, 1.0, 1.0], 0.5),
    ];
    let expect = [2.0f32, 1.5, 1.0];
    let mut p = params(lights, 4.0, 8, Resolution::Half);
    let Some(v) = gpu(&vol, &l, &p, test) else { return };
    assert_eq!((v.channels, v.dims), (3, Resolution::Half.dims([21, 17, 9]).unwrap()));
    assert_eq!(v.geometry, p.grid_geometry(vol.dims(), &vol.geometry).unwrap());
    let worst = |v: &IllumVolume, e: [f32; 3]| {
        v.data.chunks(3).flat_map(|c| (0..3).map(move |k| (c[k] - e[k]).abs())).fold(0f32, f32::max)
    };
    let w = worst(&v, expect);
    println!("empty volume: largest |L − Σ I_0 c| = {w:e}");
    assert!(w < 1e-6);
    p.scattering = Some(GlpScattering { radius: 6.0, bias: 0.2, directions: 8, samples: 6, offset: 1.0 });
    let s = gpu(&vol, &l, &p, test).unwrap();
    let w = worst(&s, expect.map(|e| 2.0 * e + 0.2));
    println!("empty volume with scattering: largest |L − (2 Σ I_0 c + I_bias)| = {w:e}");
    assert!(w < 1e-5);
}

/// A homogeneous medium of opacity α_ref, light along +z on a full-resolution grid (L = 4,
/// M = 8): the segments end on light voxels, so the light is `exp(−σ d)` exactly, `d` the
/// distance to the box's top. Tolerance 1e-5 relative (f32 products; the CPU's bound).
#[test]
fn homogeneous_medium_gives_exp_minus_sigma_d() {
    let test = "homogeneous_medium_gives_exp_minus_sigma_d";
    let alpha = 0.05f64;
    let sigma = -(1.0 - alpha).ln();
    let n = [12, 10, 28];
    let vol = volume_f32(n, Geometry::default(), |x, y, z| ((x + 2 * y + z) % 5) as f32);
    let l = lut(&vol, &tf(&[[0.0, alpha], [4.0, alpha]]));
    let p = params(vec![GlpLight::directional([0.0, 0.0, 1.0])], 4.0, 8, Resolution::Full);
    let Some(v) = gpu(&vol, &l, &p, test) else { return };
    let mut rel = 0f64;
    for i in 0..v.dims.iter().product() {
        let d = (n[2] - 1) as f64 - data_pos(&v, n, i).z;
        let expect = (-sigma * d).exp();
        rel = rel.max((v.data[3 * i] as f64 - expect).abs() / expect);
    }
    println!("homogeneous medium: largest relative error {rel:.2e}");
    assert!(rel < 1e-5);
}

/// A slab (value 1 in slices z0..=z1, τ a step at 0.5) under a light from +z: `(1 − α)^{z1−z0+1}`
/// behind it, 1 above it (the CPU test's closed form). Tolerance 1e-5.
#[test]
fn slab_casts_its_closed_form_shadow() {
    let test = "slab_casts_its_closed_form_shadow";
    let (z0, z1, alpha) = (10usize, 13usize, 0.3f64);
    let n = [12, 12, 24];
    let vol = volume_f32(n, Geometry::default(), |_, _, z| if (z0..=z1).contains(&z) { 1.0 } else { 0.0 });
    let l = lut(&vol, &tf(&[[0.0, 0.0], [0.499, 0.0], [0.501, alpha], [1.0, alpha]]));
    let p = params(vec![GlpLight::directional([0.0, 0.0, 1.0])], 4.0, 8, Resolution::Full);
    let Some(v) = gpu(&vol, &l, &p, test) else { return };
    let behind = (1.0 - alpha).powi((z1 - z0 + 1) as i32) as f32;
    let (mut worst, mut checked) = (0f32, 0);
    for i in 0..v.dims.iter().product() {
        let z = i / (n[0] * n[1]);
        let expect = if z + 1 < z0 {
            behind
        } else if z > z1 + 1 {
            1.0
        } else {
            continue;
        };
        checked += 1;
        worst = worst.max((v.data[3 * i] - expect).abs());
    }
    println!("slab: behind {behind}, largest error {worst:e} over {checked} voxels");
    assert!(worst < 1e-5 && checked > 1000);
}

/// A point light inside a homogeneous medium: `exp(−σ |x − P|)` within the CPU test's bounds
/// (path error ≤ 2 voxels, mean relative error ≤ 5e-3; measured on lavapipe 0.25 and 3.6e-3),
/// and the GPU within 1e-5 of the CPU (f32 against f64 positions; measured 1.8e-7).
#[test]
fn point_light_in_a_homogeneous_medium() {
    let test = "point_light_in_a_homogeneous_medium";
    let alpha = 0.04f64;
    let sigma = -(1.0 - alpha).ln();
    let n = [25, 21, 23];
    let vol = volume_f32(n, Geometry::default(), |x, y, z| ((x + y + z) % 3) as f32);
    let l = lut(&vol, &tf(&[[0.0, alpha], [2.0, alpha]]));
    let pos = DVec3::new(12.0, 7.0, 15.0);
    let p = params(vec![GlpLight::point(pos.to_array())], 4.0, 8, Resolution::Full);
    let Some(v) = gpu(&vol, &l, &p, test) else { return };
    let (mut path, mut mean) = (0f64, 0f64);
    let count: usize = v.dims.iter().product();
    for i in 0..count {
        let d = (data_pos(&v, n, i) - pos).length();
        let expect = (-sigma * d).exp();
        mean += (v.data[3 * i] as f64 - expect).abs() / expect / count as f64;
        path = path.max(((v.data[3 * i] as f64).ln() + sigma * d).abs() / sigma);
    }
    let (cmean, cmax) = diff(&v.data, &cpu(&vol, &l, &p).data);
    println!(
        "point light: mean relative error {mean:.2e}, path error {path:.3} voxels; GPU − CPU mean {cmean:.1e}, max {cmax:.1e}"
    );
    assert!(path < 2.0 && mean < 5e-3);
    assert!(cmax < 1e-5);
}

/// Two lights give the sum of each one's light, on the Shepp–Logan phantom with shadows.
/// Tolerance 1e-6 (f32 addition).
#[test]
fn two_lights_add() {
    let test = "two_lights_add";
    let vol = Arc::new(phantom::shepp_logan(32).unwrap());
    let l = lut(&vol, &sl_tf());
    let a = GlpLight::directional([1.0, 0.2, 0.4]).with([1.0, 0.8, 0.6], 1.5);
    let b = GlpLight::point([0.0, -200.0, 30.0]).with([0.2, 0.4, 1.0], 0.7);
    let Some(va) = gpu(&vol, &l, &params(vec![a], 8.0, 8, Resolution::Half), test) else { return };
    let vb = gpu(&vol, &l, &params(vec![b], 8.0, 8, Resolution::Half), test).unwrap();
    let vab = gpu(&vol, &l, &params(vec![a, b], 8.0, 8, Resolution::Half), test).unwrap();
    let sum: Vec<f32> = va.data.iter().zip(&vb.data).map(|(x, y)| x + y).collect();
    let (_, max) = diff(&vab.data, &sum);
    let shadowed = va.data.iter().step_by(3).filter(|&&x| x < 0.5 * 1.5).count();
    println!("two lights: largest |L_ab − (L_a + L_b)| = {max:e}; {shadowed} voxels in a's shadow");
    assert!(max < 1e-6);
    assert!(shadowed > 50, "the phantom must cast shadows for the test to mean anything");
}

// ---------------------------------------------------------------------------------------------
// Against the CPU pass
// ---------------------------------------------------------------------------------------------

/// The GPU against the CPU's `glp::compute` (the same steps; f32 positions against f64) on the
/// Shepp–Logan phantom (40³), an oblique directional and a coloured point light, half and full
/// resolution, segment lengths 4 and 16. Tolerances: mean ≤ 1e-6, largest ≤ 1e-3 (measured on
/// lavapipe: mean 2.0e-7 and 2.1e-7, largest 7.1e-5 and 8.2e-5; a sample a rounding error from a
/// τ entry boundary takes the neighbouring entry).
#[test]
fn gpu_matches_cpu_on_a_phantom() {
    let test = "gpu_matches_cpu_on_a_phantom";
    let vol = Arc::new(phantom::shepp_logan(40).unwrap());
    let l = lut(&vol, &sl_tf());
    let lights = vec![
        GlpLight::directional([0.5, -0.3, 0.8]),
        GlpLight::point([-30.0, 60.0, 40.0]).with([1.0, 0.5, 0.2], 0.8),
    ];
    for (res, len) in [(Resolution::Half, 4.0), (Resolution::Full, 16.0)] {
        let p = params(lights.clone(), len, 2 * len as usize, res);
        let Some(g) = gpu(&vol, &l, &p, test) else { return };
        let c = cpu(&vol, &l, &p);
        assert_eq!((g.dims, g.channels), (c.dims, c.channels));
        let (mean, max) = diff(&g.data, &c.data);
        let lit = c.data.iter().map(|&x| x as f64).sum::<f64>() / c.data.len() as f64;
        println!(
            "phantom {res:?}, L = {len}: GPU − CPU mean {mean:.2e}, largest {max:.2e} (mean light {lit:.3})"
        );
        assert!(mean <= 1e-6 && max <= 1e-3, "mean {mean}, max {max}");
    }
}

/// A real head CT (CT_pitch, anisotropic, i16, the `auto` τ), a light grid of 48×48×24 and the
/// default L = 16, M = 16: GPU against CPU, mean ≤ 1e-6 and largest ≤ 1e-3 (as the phantom;
/// measured on lavapipe: mean 1.9e-7, largest 1.7e-4). Skips loudly without the data.
#[test]
fn gpu_matches_cpu_on_a_real_ct() {
    let test = "gpu_matches_cpu_on_a_real_ct";
    let Some(path) = lumivol_io::testdata::shared_file("ct/CT_pitch.nii.gz", test) else { return };
    let vol = Arc::new(lumivol_io::load(&path, &Default::default()).unwrap());
    let l = lut(&vol, &presets::auto(&vol.histogram(256)));
    let p = GlpParams {
        lights: vec![GlpLight::directional([1.0, -1.0, 1.0])],
        light_dims: Some([48, 48, 24]),
        ..GlpParams::default()
    };
    let Some(g) = gpu(&vol, &l, &p, test) else { return };
    let c = cpu(&vol, &l, &p);
    let (mean, max) = diff(&g.data, &c.data);
    let shadowed = c.data.iter().step_by(3).filter(|&&x| x < 0.5).count();
    println!(
        "CT_pitch {:?}: GPU − CPU mean {mean:.2e}, largest {max:.2e}; {shadowed} voxels below 0.5",
        g.dims
    );
    assert!(mean <= 1e-6 && max <= 1e-3, "mean {mean}, max {max}");
    assert!(shadowed > 100, "the CT must cast shadows for the test to mean anything");
}

/// Scattering: the GPU's gather against the CPU's per-voxel gather (`scattering_reference`)
/// over the CPU's direct light, and against the CPU pass with its rows. Tolerances: mean
/// ≤ 1e-6 and largest ≤ 1e-3 against the gather (the direct light's own GPU−CPU difference,
/// gathered; measured on lavapipe: mean 5.4e-8, largest 5.6e-5); against the rows mean ≤ 2e-2
/// (their interpolated transmittance, which the CPU tests bound; measured 3.1e-3).
#[test]
fn scattering_matches_the_cpu_gather() {
    let test = "scattering_matches_the_cpu_gather";
    let vol = Arc::new(phantom::shepp_logan(32).unwrap());
    let l = lut(&vol, &sl_tf());
    let mut p = params(vec![GlpLight::directional([0.5, -0.3, 0.8])], 8.0, 8, Resolution::Half);
    p.scattering = Some(GlpScattering { radius: 6.0, bias: 0.1, directions: 8, samples: 6, offset: 1.0 });
    let Some(g) = gpu(&vol, &l, &p, test) else { return };
    let direct = cpu(&vol, &l, &GlpParams { scattering: None, ..p.clone() });
    let gather = cpu_glp::scattering_reference(&vol, &l, &p, &direct).unwrap();
    let rows = cpu(&vol, &l, &p);
    let (mean, max) = diff(&g.data, &gather.data);
    let (smean, smax) = diff(&g.data, &rows.data);
    let (dmean, _) = diff(&gather.data, &direct.data);
    println!(
        "scattering: GPU − CPU gather mean {mean:.2e}, largest {max:.2e}; GPU − CPU rows mean {smean:.2e}, largest {smax:.2e}; scattered light mean {dmean:.3}"
    );
    assert!(mean <= 1e-6 && max <= 1e-3, "mean {mean}, max {max}");
    assert!(smean <= 2e-2);
    assert!(dmean > 0.1, "scattering must add light for the test to mean anything");
}

// ---------------------------------------------------------------------------------------------
// Slabs, changes, cancellation
// ---------------------------------------------------------------------------------------------

/// Slabs of 3 slices give the same light bit for bit, with scattering too (the scattered light
/// is bound slab by slab); a light change and a τ change on one pass give what a new pass
/// gives, bit for bit.
#[test]
fn slabs_and_changes_give_the_same_light() {
    let test = "slabs_and_changes_give_the_same_light";
    let vol = Arc::new(phantom::shepp_logan(24).unwrap());
    let l = lut(&vol, &sl_tf());
    let p = params(vec![GlpLight::directional([0.2, 0.4, 1.0])], 4.0, 4, Resolution::Full);
    let Some(whole) = common::skip_without_adapter(GpuGlpPass::new(vol.clone(), &l, p.clone()), test) else {
        return;
    };
    let mut sliced = GpuGlpPass::with_slab_limit(vol.clone(), &l, p.clone(), Some(3)).unwrap();
    assert_eq!(sliced.slabs().len(), 8);
    assert_eq!(whole.compute(&NoProgress).unwrap().data, sliced.compute(&NoProgress).unwrap().data);
    let scatter = GlpParams {
        scattering: Some(GlpScattering { radius: 4.0, bias: 0.0, directions: 4, samples: 3, offset: 1.0 }),
        ..p.clone()
    };
    let whole_s = GpuGlpPass::new(vol.clone(), &l, scatter.clone()).unwrap();
    let sliced_s = GpuGlpPass::with_slab_limit(vol.clone(), &l, scatter, Some(3)).unwrap();
    assert!(sliced_s.slabs().len() > 1, "{:?}", sliced_s.slabs());
    assert_eq!(whole_s.compute(&NoProgress).unwrap().data, sliced_s.compute(&NoProgress).unwrap().data);
    let other = vec![GlpLight::point([0.0, 30.0, 10.0]).with([0.5, 1.0, 0.0], 2.0)];
    sliced.set_lights(other.clone()).unwrap();
    let fresh = gpu(&vol, &l, &GlpParams { lights: other.clone(), ..p.clone() }, test).unwrap();
    assert_eq!(sliced.compute(&NoProgress).unwrap().data, fresh.data);
    let l2 = lut(&vol, &tf(&[[0.0, 0.0], [0.1, 0.2], [1.0, 0.9]]));
    sliced.set_transfer_function(&l2).unwrap();
    let fresh = gpu(&vol, &l2, &GlpParams { lights: other, ..p.clone() }, test).unwrap();
    assert_eq!(sliced.compute(&NoProgress).unwrap().data, fresh.data);
    assert!(matches!(sliced.set_lights(vec![]), Err(GpuError::Core(CoreError::InvalidParameter(_)))));
}

/// Progress counts the CPU's units; a cancelled pass returns `Cancelled`.
#[test]
fn progress_and_cancellation() {
    let test = "progress_and_cancellation";
    let vol = Arc::new(phantom::shepp_logan(16).unwrap());
    let l = lut(&vol, &sl_tf());
    let lights = vec![GlpLight::directional([0.0, 0.0, 1.0]), GlpLight::directional([1.0, 0.0, 0.0])];
    let p = params(lights, 4.0, 4, Resolution::Full);
    let Some(pass) = common::skip_without_adapter(GpuGlpPass::new(vol.clone(), &l, p), test) else { return };
    let c = Counter::default();
    pass.compute(&c).unwrap();
    assert_eq!(c.done.load(Ordering::Relaxed), 16 * 4);
    assert_eq!(c.total.load(Ordering::Relaxed), 16 * 4);
    c.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(pass.compute(&c), Err(GpuError::Core(CoreError::Cancelled))));
}

// ---------------------------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------------------------

/// Bad parameters are refused before any GPU work (no adapter needed), a volume with one voxel
/// along an axis and a light grid beyond the device's buffers are errors, never panics.
#[test]
fn bad_parameters_and_too_large_grids_are_errors() {
    let test = "bad_parameters_and_too_large_grids_are_errors";
    let vol = Arc::new(phantom::shepp_logan(16).unwrap());
    let l = lut(&vol, &sl_tf());
    let good = params(vec![GlpLight::directional([0.0, 0.0, 1.0])], 4.0, 4, Resolution::Full);
    for bad in [
        GlpParams { lights: vec![], ..good.clone() },
        GlpParams { lights: vec![GlpLight::directional([0.0; 3])], ..good.clone() },
        GlpParams { segment_length: f64::NAN, ..good.clone() },
        GlpParams { samples: 0, ..good.clone() },
        GlpParams { light_dims: Some([1, 8, 8]), ..good.clone() },
        GlpParams {
            scattering: Some(GlpScattering { radius: 0.5, ..GlpScattering::default() }),
            ..good.clone()
        },
    ] {
        let e = GpuGlpPass::new(vol.clone(), &l, bad.clone());
        assert!(matches!(e, Err(GpuError::Core(CoreError::InvalidParameter(_)))), "{bad:?}");
    }
    let mut empty = l.clone();
    empty.rgba.clear();
    assert!(GpuGlpPass::new(vol.clone(), &empty, good.clone()).is_err());
    let flat = volume_f32([8, 8, 1], Geometry::default(), |_, _, _| 0.0);
    assert!(GpuGlpPass::new(flat.clone(), &lut(&flat, &sl_tf()), good.clone()).is_err());
    // 4096³ light voxels need 768 GiB of RGB light: beyond any device's binding.
    let huge = GlpParams { light_dims: Some([4096; 3]), ..good };
    match GpuGlpPass::new(vol, &l, huge) {
        Err(GpuError::VolumeTooLarge { reason, .. }) => println!("too large: {reason}"),
        Err(GpuError::NoAdapter(m)) => {
            assert!(std::env::var_os("CI").is_none(), "{test}: no GPU adapter under CI ({m})");
            eprintln!("SKIPPED (no GPU adapter) {test}: {m}");
        }
        Err(e) => panic!("{test}: expected VolumeTooLarge, got {e}"),
        Ok(_) => panic!("{test}: a 4096³ light grid was accepted"),
    }
}
