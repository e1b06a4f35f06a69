//! The viewer's frame time: renderer + texture upload, with the camera moving every frame and,
//! for the LAO techniques, the LAO volume refining on its background thread meanwhile (as in
//! the viewer after a τ change).
//!
//! ```sh
//! cargo run --release -p lumivol-viewer --example viewer_bench -- [INPUT] [--builtin ao-scene]
//!     [--builtin-size 128] [--size 800x600] [--frames 40] [--backend auto|cpu|gpu]
//!     [--technique phong|lao|lao-diffuse|none] [--lao-directions 16]
//! ```
//!
//! Per frame: `FrameRenderer::render` (the viewer's renderer choice: the GPU on any wgpu
//! adapter, lavapipe too, for Phong; the CPU for LAO, which the GPU backend cannot sample yet),
//! then the egui texture upload the viewer does (`Image` → 8-bit `ColorImage` →
//! `egui_wgpu::Renderer::update_texture` on a headless wgpu device, waited for). Prints one
//! JSON line.

use eframe::egui_wgpu::{self, wgpu};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::scene::Technique;
use lumivol_viewer::frame::{BackendChoice, FrameRenderer};
use lumivol_viewer::load::{load_now, Source};
use lumivol_viewer::refine::Refiner;
use lumivol_viewer::ViewerState;
use std::time::{Duration, Instant};

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let input = args.first().filter(|a| !a.starts_with("--")).cloned();
    let source = match input {
        Some(p) => Source::File(p.into()),
        None => Source::Builtin {
            name: arg(&args, "--builtin").unwrap_or("ao-scene".into()),
            size: arg(&args, "--builtin-size").map_or(Ok(128), |s| s.parse())?,
        },
    };
    let (w, h) = arg(&args, "--size")
        .unwrap_or("800x600".into())
        .split_once('x')
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .ok_or("--size WxH")?;
    let (w, h): (usize, usize) = (w.parse()?, h.parse()?);
    let frames: usize = arg(&args, "--frames").map_or(Ok(40), |s| s.parse())?;
    let backend = match arg(&args, "--backend").as_deref() {
        Some("cpu") => BackendChoice::Cpu,
        Some("gpu") => BackendChoice::Gpu,
        _ => BackendChoice::Auto,
    };
    let technique = match arg(&args, "--technique").as_deref() {
        Some("none") => Technique::None,
        Some("lao") => Technique::Lao,
        Some("lao-diffuse") => Technique::LaoDiffuse,
        _ => Technique::Phong,
    };
    let k: usize = arg(&args, "--lao-directions").map_or(Ok(16), |s| s.parse())?;

    // Step 1: the volume and the state, as the viewer has them after opening it.
    let t = Instant::now();
    let l = load_now(&source)?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut state = ViewerState::new();
    state.set_volume(l.volume.clone(), l.input, l.tf)?;
    state.set_size(w, h)?;
    state.set_technique(technique);
    state.set_lao_params(LaoParams { directions: k, ..LaoParams::default() })?;
    let t = Instant::now();
    let mut fr = FrameRenderer::new(l.volume.clone(), backend)?;
    fr.set_transfer_function(state.tf().clone());
    let open_ms = t.elapsed().as_secs_f64() * 1e3;

    // Step 2: the egui side: a headless wgpu device and egui's renderer.
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(wgpu::util::initialize_adapter_from_env_or_default(&instance, None))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default()))?;
    let mut egui_renderer = egui_wgpu::Renderer::new(
        &device,
        wgpu::TextureFormat::Rgba8Unorm,
        egui_wgpu::RendererOptions::default(),
    );
    let tex = egui::TextureId::Managed(1);

    // Step 3: LAO refining in the background (a τ change just happened).
    let mut refiner = Refiner::new(Duration::from_millis(100), || {});
    let t_refine = Instant::now();
    if let Some(key) = state.lao_key() {
        refiner.restart(key, l.volume.clone(), state.tf())?;
        // The first estimate (I = 1 + bias) comes at once: the viewer waits for it too.
        let t = Instant::now();
        let first = loop {
            if let Some(u) = refiner.poll() {
                break u;
            }
            if t.elapsed() > Duration::from_secs(60) {
                return Err("no first LAO estimate within 60 s".into());
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        fr.set_illumination(Some(first.illum));
    }
    let mut lao_complete_ms = None;

    // Step 4: frames, the camera orbiting 2° each.
    let (mut render_ms, mut upload_ms, mut frame_ms) = (vec![], vec![], vec![]);
    let mut name = String::new();
    for _ in 0..frames {
        let t0 = Instant::now();
        if let Some(u) = refiner.poll() {
            if u.done == u.total {
                lao_complete_ms.get_or_insert(t_refine.elapsed().as_secs_f64() * 1e3);
            }
            fr.set_illumination(Some(u.illum));
        }
        state.orbit(2.0, 0.0);
        let cam = state.frame_camera().ok_or("no camera")?;
        let (img, n) = fr.render(&cam, &state.render_params())?;
        name = n;
        let t1 = Instant::now();
        let color = egui::ColorImage::from_rgba_unmultiplied([img.width, img.height], &img.to_rgba8());
        let delta = egui::epaint::ImageDelta::full(color, egui::TextureOptions::LINEAR);
        egui_renderer.update_texture(&device, &queue, tex, &delta);
        queue.submit([]);
        device.poll(wgpu::PollType::wait_indefinitely())?;
        let t2 = Instant::now();
        render_ms.push((t1 - t0).as_secs_f64() * 1e3);
        upload_ms.push((t2 - t1).as_secs_f64() * 1e3);
        frame_ms.push((t2 - t0).as_secs_f64() * 1e3);
    }
    let (done, total) = refiner.progress();
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let fm = med(&mut frame_ms);
    let line = serde_json::json!({
        "input": source.describe(),
        "dims": l.volume.dims(),
        "size": [w, h],
        "technique": technique.label(),
        "renderer": name,
        "egui_adapter": adapter.get_info().name,
        "load_ms": load_ms,
        "open_ms": open_ms,
        "frames": frames,
        "render_median_ms": med(&mut render_ms),
        "upload_median_ms": med(&mut upload_ms),
        "frame_median_ms": fm,
        "fps": 1e3 / fm,
        "lao_directions_done": done,
        "lao_directions": total,
        "lao_complete_ms": lao_complete_ms,
    });
    println!("{line}");
    Ok(())
}
