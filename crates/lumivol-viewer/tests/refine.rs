//! The background LAO refinement (the engine's pass, CPU or GPU) against the one-shot pass, and
//! the viewer's renderer (the engine's `Frames`) against the renderers it wraps. A test that
//! needs a GPU says SKIPPED without one, except under `CI=true`, where a missing adapter or a
//! GPU error fails it.

use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::clip::Clip;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{RenderParams, Renderer, Shading};
use lumivol_core::tf::TfLut;
use lumivol_core::TransferFunction;
use lumivol_engine::context::TfKey;
use lumivol_engine::{BackendRequest, Device, PassKey, PassKind, VolumeContext};
use lumivol_viewer::frame::open_frames;
use lumivol_viewer::refine::Refiner;
use lumivol_viewer::state::LaoKey;
use std::sync::Arc;
use std::time::Duration;

fn scene() -> (Arc<lumivol_core::Volume>, TransferFunction) {
    let vol = Arc::new(Builtin::AoScene.generate(24).unwrap());
    let hist = vol.histogram(256);
    let tf = lumivol_core::presets::preset("ao-scene", &hist).unwrap();
    (vol, tf)
}

/// A key of the LAO pass over `ctx` with parameters `p`, τ's version standing in as `tf`.
fn key(ctx: &VolumeContext, tf: u64, p: LaoParams) -> LaoKey {
    LaoKey { pass: PassKey::new(PassKind::Lao, ctx, TfKey(tf), 0, 0), params: p }
}

/// Under `CI=true` a GPU test must run: no adapter, or a GPU error, fails it; elsewhere it is
/// skipped, loudly.
fn gpu_unavailable(what: &str, e: &dyn std::fmt::Display) {
    assert!(std::env::var("CI").map_or(true, |v| v != "true"), "CI=true: {what}: {e}");
    eprintln!("SKIPPED {what}: {e}");
}

fn params() -> LaoParams {
    LaoParams {
        directions: 12,
        radius: 6.0,
        samples: 8,
        resolution: Resolution::Full,
        ..LaoParams::default()
    }
}

#[test]
fn refinement_ends_at_the_one_shot_lao_volume() {
    let (vol, tf) = scene();
    let p = params();
    let ctx = VolumeContext::new(vol.clone());
    // A tiny budget: one direction per step, so the steps are many.
    let mut r = Refiner::new(Duration::from_micros(1), BackendRequest::Cpu, || {});
    r.restart(key(&ctx, 1, p), Clip::NONE, ctx.clone(), ctx.lut(&tf).unwrap()).unwrap();
    let mut seen = vec![];
    let last = loop {
        let u = r.wait_complete(Duration::from_millis(200));
        if let Some(u) = u {
            break u;
        }
        assert!(r.failure().is_none(), "{:?}", r.failure());
        seen.push(r.progress());
        assert!(seen.len() < 600, "refinement did not finish in 2 minutes");
    };
    assert_eq!((last.done, last.total), (12, 12));
    assert_eq!(r.progress(), (12, 12));
    assert!(!r.is_refining());
    assert_eq!((last.device, r.device()), (Device::Cpu, Some(Device::Cpu)));
    let lut = TfLut::for_volume(&tf, &vol).unwrap();
    let full = lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &p, &NoProgress).unwrap();
    let got = last.illum.host().unwrap();
    assert_eq!(got.dims, full.dims);
    // The same directions in the same order summed the same way: equal to float rounding.
    let max = got.data.iter().zip(&full.data).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(max <= 1e-6, "refined and one-shot LAO differ by {max}");
}

/// Asked for the GPU, the refiner drives the engine's GPU pass (lavapipe here): refined in
/// steps it ends at the GPU pass run in one go (the same directions summed in the same order:
/// equal to float rounding, 1e-6), and near the CPU's sweep within gpu_lao.rs's
/// `gpu_matches_the_cpu_pass` tolerances at full resolution (mean |Δ| ≤ 0.01, largest ≤ 0.15:
/// the sweep interpolates each voxel's I_k from lattice lines, the shader marches per voxel).
#[test]
fn asked_for_the_gpu_the_refinement_runs_there() {
    let (vol, tf) = scene();
    let p = LaoParams { directions: 4, ..params() };
    let ctx = VolumeContext::new(vol.clone());
    let lut = ctx.lut(&tf).unwrap();
    let mut r = Refiner::new(Duration::from_micros(1), BackendRequest::Gpu, || {});
    r.restart(key(&ctx, 1, p), Clip::NONE, ctx.clone(), lut.clone()).unwrap();
    let Some(last) = r.wait_complete(Duration::from_secs(300)) else {
        let e = r.failure().unwrap_or("the GPU refinement did not complete in 300 s").to_string();
        return gpu_unavailable("the GPU refinement", &e);
    };
    assert_eq!((last.done, last.total, last.device), (4, 4, Device::Gpu));
    let got = last.illum.host().unwrap();
    let diff = |want: &lumivol_core::illum::IllumVolume| {
        let d: Vec<f32> = got.data.iter().zip(&want.data).map(|(a, b)| (a - b).abs()).collect();
        (d.iter().copied().fold(0f32, f32::max), d.iter().sum::<f32>() / d.len() as f32)
    };
    let illum = lumivol_engine::IllumParams { lao: p, ..Default::default() };
    let (mut one_shot, _) =
        lumivol_engine::passes::make(PassKind::Lao, &ctx, &lut, &illum, BackendRequest::Gpu).unwrap();
    let (max, _) = diff(&one_shot.run(&NoProgress).unwrap().host().unwrap());
    eprintln!("GPU refinement vs the GPU pass in one go: largest difference {max:.2e}");
    assert!(max <= 1e-6, "refined and one-shot GPU LAO differ by {max}");
    let cpu = lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &p, &NoProgress).unwrap();
    let (max, mean) = diff(&cpu);
    eprintln!("GPU refinement vs the CPU pass: mean {mean:.4}, largest {max:.3}");
    assert!(mean <= 0.01 && max <= 0.15, "GPU vs CPU LAO: mean {mean}, largest {max}");
}

#[test]
fn the_first_estimate_is_at_once_and_a_restart_drops_the_old_key() {
    let (vol, tf) = scene();
    let p = LaoParams { bias: 0.25, ..params() };
    let ctx = VolumeContext::new(vol.clone());
    let lut = ctx.lut(&tf).unwrap();
    let (k1, k2) = (key(&ctx, 1, p), key(&ctx, 2, p));
    let mut r = Refiner::new(Duration::from_millis(20), BackendRequest::Cpu, || {});
    r.restart(k1, Clip::NONE, ctx.clone(), lut.clone()).unwrap();
    r.restart(k2, Clip::NONE, ctx.clone(), lut.clone()).unwrap();
    // Everything published from now on is for k2; the first estimate is the unoccluded light.
    let mut first = None;
    for _ in 0..200 {
        if let Some(u) = r.poll() {
            first.get_or_insert(u);
        }
        if first.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let first = first.expect("no estimate within 2 s");
    assert_eq!(first.key, k2);
    if first.done == 0 {
        let v = first.illum.host().unwrap();
        assert!(v.data.iter().all(|&v| v == 1.25), "I = 1 + I_bias before any direction");
    }
    let last = r.wait_complete(Duration::from_secs(120)).expect("refinement did not complete");
    assert_eq!((last.key, last.done), (k2, 12));
    // A refinement that finished before anyone waits (or that a poll already drained) is seen
    // as finished at once.
    let again = r.wait_complete(Duration::from_millis(1)).expect("a finished refinement is finished");
    assert_eq!((again.key, again.done), (k2, 12));
    // Bad parameters are refused before the thread sees them.
    let bad = LaoKey { params: LaoParams { directions: 0, ..p }, ..k2 };
    assert!(r.restart(bad, Clip::NONE, ctx, lut).is_err());
}

/// The viewer's renderer (the engine's `Frames`, the CPU falling back for refused
/// illumination) draws what the renderers draw, on the CPU and on any GPU (lavapipe too).
#[test]
fn the_frame_renderer_draws_what_the_renderers_draw() {
    let (vol, tf) = scene();
    let ctx = VolumeContext::new(vol.clone());
    let (lo, hi) = vol.world_bounds();
    let cam = Camera::orbit(&Orbit::default(), vol.world_center(), (hi - lo).length() * 0.5, 1.0);
    let params = RenderParams { width: 48, height: 48, ..RenderParams::default() };
    let mut direct = lumivol_cpu::CpuRenderer::new(vol.clone()).unwrap();
    direct.set_transfer_function(&tf).unwrap();
    let want = direct.render(&cam, &params, &NoProgress).unwrap();
    let mut f = open_frames(&ctx, BackendRequest::Cpu).unwrap();
    assert!(f.render(&cam, &params, &NoProgress).is_err(), "no τ yet: an error, not a panic");
    f.set_transfer_function(&tf);
    let img = f.render(&cam, &params, &NoProgress).unwrap();
    assert!(f.name().starts_with("cpu"), "{}", f.name());
    assert_eq!(img, want);
    assert!(ctx.has_grid(), "the CPU ray caster takes the context's brick grid");
    // LAO shading: the illumination volume reaches the renderer.
    let lut = TfLut::for_volume(&tf, &vol).unwrap();
    let lao =
        Arc::new(lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &params_lao(), &NoProgress).unwrap());
    let lp = RenderParams { shading: Shading::Lao, ..params };
    direct.set_illumination(Some(lao.clone())).unwrap();
    let want = direct.render(&cam, &lp, &NoProgress).unwrap();
    f.set_illumination(Some(lumivol_engine::Illum::Host(lao.clone())));
    assert_eq!(f.render(&cam, &lp, &NoProgress).unwrap(), want);
    // Any GPU (lavapipe too): LAO frames render there too, sampling the same LAO volume.
    let mut gpu = match open_frames(&ctx, BackendRequest::Gpu) {
        Ok(g) => g,
        Err(e) => return gpu_unavailable("the GPU half", &e),
    };
    gpu.set_transfer_function(&tf);
    gpu.set_illumination(Some(lumivol_engine::Illum::Host(lao)));
    let img = match gpu.render(&cam, &lp, &NoProgress) {
        Ok(i) => i,
        Err(e) => return gpu_unavailable("the GPU LAO frame", &e),
    };
    assert_eq!(gpu.device(), Device::Gpu, "LAO frames go to the GPU: {}", gpu.name());
    let worst = img
        .pixels
        .iter()
        .zip(&want.pixels)
        .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
        .fold(0f32, f32::max);
    // lumivol-gpu's illum_shading.rs measures 4.6e-4 on such scenes (float rounding of rays).
    assert!(worst < 2e-3, "GPU LAO frame off the CPU's by {worst}");
    // Unshaded: the GPU's own accuracy (gradients on plateaus) is cpu_vs_gpu.rs's business;
    // here what matters is that the frame went to the GPU and shows the same volume.
    let params = RenderParams { shading: Shading::None, ..params };
    let g = gpu.render(&cam, &params, &NoProgress).unwrap();
    assert_eq!(gpu.device(), Device::Gpu, "{}", gpu.name());
    let cpu = f.render(&cam, &params, &NoProgress).unwrap();
    let rgb = |i: &lumivol_core::render::Image| lumivol_core::metrics::Rgb {
        width: i.width,
        height: i.height,
        pixels: i.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
    };
    let c = lumivol_core::metrics::compare(&rgb(&g), &rgb(&cpu)).unwrap();
    eprintln!("GPU vs CPU, unshaded: PSNR {:.1} dB, largest difference {:.2e}", c.psnr, c.max_abs);
    // The bound of lumivol-gpu's cpu_vs_gpu.rs (it measures ≥ 98 dB on the built-ins).
    assert!(c.psnr >= 40.0, "GPU vs CPU PSNR {:.1} dB", c.psnr);
    // Auto leaves a software adapter out (and says why); with a hardware one it takes the GPU.
    let mut auto = open_frames(&ctx, BackendRequest::Auto).unwrap();
    auto.set_transfer_function(&tf);
    auto.render(&cam, &params, &NoProgress).unwrap();
    match lumivol_engine::backend::adapter() {
        Ok((_, true)) => assert!(auto.device() == Device::Cpu && auto.reason().is_some(), "{}", auto.name()),
        _ => assert!(auto.device() == Device::Gpu || auto.reason().is_some(), "{}", auto.name()),
    }
}

fn params_lao() -> LaoParams {
    LaoParams { directions: 4, ..params() }
}
