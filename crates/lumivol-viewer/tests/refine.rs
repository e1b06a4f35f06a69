//! The background LAO refinement against the one-shot pass, and the frame renderer against the
//! renderers it wraps.

use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{RenderParams, Renderer, Shading};
use lumivol_core::tf::TfLut;
use lumivol_core::TransferFunction;
use lumivol_viewer::frame::{BackendChoice, FrameRenderer};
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
    let key = LaoKey { volume: 1, tf: 1, params: p };
    // A tiny budget: one direction per step, so the steps are many.
    let mut r = Refiner::new(Duration::from_micros(1), || {});
    r.restart(key, vol.clone(), &tf).unwrap();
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
    let lut = TfLut::for_volume(&tf, &vol).unwrap();
    let full = lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &p, &NoProgress).unwrap();
    assert_eq!(last.illum.dims, full.dims);
    // The same directions in the same order summed the same way: equal to float rounding.
    let max = last.illum.data.iter().zip(&full.data).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    assert!(max <= 1e-6, "refined and one-shot LAO differ by {max}");
}

#[test]
fn the_first_estimate_is_at_once_and_a_restart_drops_the_old_key() {
    let (vol, tf) = scene();
    let p = LaoParams { bias: 0.25, ..params() };
    let k1 = LaoKey { volume: 1, tf: 1, params: p };
    let k2 = LaoKey { volume: 1, tf: 2, params: p };
    let mut r = Refiner::new(Duration::from_millis(20), || {});
    r.restart(k1, vol.clone(), &tf).unwrap();
    r.restart(k2, vol.clone(), &tf).unwrap();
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
        assert!(first.illum.data.iter().all(|&v| v == 1.25), "I = 1 + I_bias before any direction");
    }
    let last = r.wait_complete(Duration::from_secs(120)).expect("refinement did not complete");
    assert_eq!((last.key, last.done), (k2, 12));
    // A refinement that finished before anyone waits (or that a poll already drained) is seen
    // as finished at once.
    let again = r.wait_complete(Duration::from_millis(1)).expect("a finished refinement is finished");
    assert_eq!((again.key, again.done), (k2, 12));
    // Bad parameters are refused before the thread sees them.
    let bad = LaoKey { params: LaoParams { directions: 0, ..p }, ..k2 };
    assert!(r.restart(bad, vol, &tf).is_err());
}

#[test]
fn the_frame_renderer_draws_what_the_renderers_draw() {
    let (vol, tf) = scene();
    let (lo, hi) = vol.world_bounds();
    let cam = Camera::orbit(&Orbit::default(), vol.world_center(), (hi - lo).length() * 0.5, 1.0);
    let params = RenderParams { width: 48, height: 48, ..RenderParams::default() };
    let mut direct = lumivol_cpu::CpuRenderer::new(vol.clone()).unwrap();
    direct.set_transfer_function(&tf).unwrap();
    let want = direct.render(&cam, &params, &NoProgress).unwrap();
    let mut f = FrameRenderer::new(vol.clone(), BackendChoice::Cpu).unwrap();
    assert!(f.render(&cam, &params).is_err(), "no τ yet: an error, not a panic");
    f.set_transfer_function(tf.clone());
    let (img, name) = f.render(&cam, &params).unwrap();
    assert!(name.starts_with("cpu"), "{name}");
    assert_eq!(img, want);
    // LAO shading: the illumination volume reaches the renderer.
    let lut = TfLut::for_volume(&tf, &vol).unwrap();
    let lao =
        Arc::new(lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &params_lao(), &NoProgress).unwrap());
    let lp = RenderParams { shading: Shading::Lao, ..params };
    direct.set_illumination(Some(lao.clone())).unwrap();
    let want = direct.render(&cam, &lp, &NoProgress).unwrap();
    f.set_illumination(Some(lao.clone()));
    assert_eq!(f.render(&cam, &lp).unwrap().0, want);
    // Any GPU (lavapipe too): LAO frames render there too, sampling the same LAO volume.
    let mut gpu = match FrameRenderer::new(vol.clone(), BackendChoice::Gpu) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("SKIPPED the GPU half: no wgpu adapter ({e})");
            return;
        }
    };
    gpu.set_transfer_function(tf.clone());
    gpu.set_illumination(Some(lao));
    let (img, name) = gpu.render(&cam, &lp).unwrap();
    assert!(name.starts_with("gpu"), "LAO frames go to the GPU: {name}");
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
    let (g, name) = gpu.render(&cam, &params).unwrap();
    assert!(name.starts_with("gpu"), "{name}");
    let cpu = f.render(&cam, &params).unwrap().0;
    let rgb = |i: &lumivol_core::render::Image| lumivol_core::metrics::Rgb {
        width: i.width,
        height: i.height,
        pixels: i.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
    };
    let c = lumivol_core::metrics::compare(&rgb(&g), &rgb(&cpu)).unwrap();
    eprintln!("GPU vs CPU, unshaded: PSNR {:.1} dB, largest difference {:.2e}", c.psnr, c.max_abs);
    // The bound of lumivol-gpu's cpu_vs_gpu.rs (it measures ≥ 98 dB on the built-ins).
    assert!(c.psnr >= 40.0, "GPU vs CPU PSNR {:.1} dB", c.psnr);
    // Auto leaves a software adapter out; with a hardware one it takes the GPU.
    let mut auto = FrameRenderer::new(vol.clone(), BackendChoice::Auto).unwrap();
    auto.set_transfer_function(tf.clone());
    let (_, name) = auto.render(&cam, &params).unwrap();
    match lumivol_gpu::probe() {
        Ok((_, true)) => assert!(name.starts_with("cpu") && auto.gpu_error().is_some(), "{name}"),
        _ => assert!(name.starts_with("gpu") || auto.gpu_error().is_some(), "{name}"),
    }
}

fn params_lao() -> LaoParams {
    LaoParams { directions: 4, ..params() }
}
