//! The viewer's frame time: renderer + texture upload, with the camera moving every frame and,
//! for the illuminated techniques, their volumes computing on the viewer's background threads
//! meanwhile (`Illumination`, as in the viewer after a τ change). Afterwards, for GLP, the time
//! from a light move to its complete volume and, for DAO, from a τ edit to its volume.
//!
//! ```sh
//! cargo run --release -p lumivol-viewer --example viewer_bench -- [INPUT] [--builtin ao-scene]
//!     [--builtin-size 128] [--size 800x600] [--frames 40] [--backend auto|cpu|gpu]
//!     [--pass-backend auto|cpu|gpu]
//!     [--technique phong|lao|lao-diffuse|lao-phong|global-ambient|dao|none] [--lao-directions 16]
//! ```
//!
//! Per frame: the viewer's renderer (the engine's `Frames`, where the backend policy puts
//! `--backend`: `auto` takes a hardware GPU, else the CPU), then the egui texture upload the
//! viewer does (`Image` → 8-bit `ColorImage` → `egui_wgpu::Renderer::update_texture` on a
//! headless wgpu device, waited for). The LAO and GLP passes run where the policy puts
//! `--pass-backend`. Prints one JSON line.

use eframe::egui_wgpu::{self, wgpu};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::progress::NoProgress;
use lumivol_core::scene::Technique;
use lumivol_engine::{BackendRequest, PassBackends};
use lumivol_viewer::frame::open_frames;
use lumivol_viewer::illum::{DaoCache, Illumination};
use lumivol_viewer::load::{load_now, Source};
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
    let backend: BackendRequest = arg(&args, "--backend").unwrap_or("auto".into()).parse()?;
    let pass: BackendRequest = arg(&args, "--pass-backend").unwrap_or("auto".into()).parse()?;
    let technique = match arg(&args, "--technique").as_deref() {
        Some("none") => Technique::None,
        Some("lao") => Technique::Lao,
        Some("lao-diffuse") => Technique::LaoDiffuse,
        Some("lao-phong") => Technique::LaoPhong,
        Some("global-ambient") | Some("glp") => Technique::GlobalAmbient,
        Some("dao") => Technique::Dao,
        _ => Technique::Phong,
    };
    let k: usize = arg(&args, "--lao-directions").map_or(Ok(16), |s| s.parse())?;

    // Step 1: the volume and the state, as the viewer has them after opening it.
    let t = Instant::now();
    let l = load_now(&source)?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut state = ViewerState::new();
    state.set_volume(l.volume.clone(), l.input, l.tf)?;
    let ctx = state.context().ok_or("no volume")?.clone();
    state.set_size(w, h)?;
    state.set_technique(technique);
    state.set_lao_params(LaoParams { directions: k, ..LaoParams::default() })?;
    state.set_light(ViewerState::light_from_angles(30.0, 30.0)?)?;
    let t = Instant::now();
    let mut fr = open_frames(&ctx, backend)?;
    fr.set_transfer_function(state.tf());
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

    // Step 3: the illumination in the background (a τ change just happened).
    let passes = PassBackends { lao: pass, glp: pass };
    let mut il = Illumination::new(Duration::from_millis(100), DaoCache::Default, passes, || {});
    let t_refine = Instant::now();
    il.sync(&state)?;
    // The viewer's first frame waits for a usable volume (the LAO estimate comes at once; GLP
    // and DAO take their first computation).
    let t = Instant::now();
    while !il.usable(&state) {
        if let Some(v) = il.poll(&state) {
            fr.set_illumination(Some(v));
        }
        il.sync(&state)?;
        if let Some(e) = il.failure(&state) {
            return Err(e.into());
        }
        if t.elapsed() > Duration::from_secs(600) {
            return Err("no usable illumination within 600 s".into());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let first_usable_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut lao_complete_ms = il.complete(&state).then(|| t_refine.elapsed().as_secs_f64() * 1e3);

    // Step 4: frames, the camera orbiting 2° each.
    let (mut render_ms, mut upload_ms, mut frame_ms) = (vec![], vec![], vec![]);
    let mut name = String::new();
    for _ in 0..frames {
        let t0 = Instant::now();
        il.sync(&state)?;
        if let Some(v) = il.poll(&state) {
            fr.set_illumination(Some(v));
        }
        if il.complete(&state) {
            lao_complete_ms.get_or_insert(t_refine.elapsed().as_secs_f64() * 1e3);
        }
        state.orbit(2.0, 0.0);
        let cam = state.frame_camera().ok_or("no camera")?;
        let img = fr.render(&cam, &state.render_params(), &NoProgress)?;
        name = fr.name();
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
    let (done, total) = il.refiner().progress();
    // Step 5: what a light move (GLP) or a τ edit (DAO) costs until its volume is complete.
    let mut change_ms = None;
    if state.technique().uses_glp() || state.technique().uses_dao() {
        il.wait_complete(&state, Duration::from_secs(600)).ok_or("illumination did not complete")?;
        if state.technique().uses_glp() {
            state.set_light(ViewerState::light_from_angles(-60.0, 20.0)?)?;
        } else {
            state.edit_tf(|tf| {
                for p in &mut tf.opacity {
                    p[1] = (p[1] * 0.5).min(1.0);
                }
            })?;
        }
        let t = Instant::now();
        il.wait_complete(&state, Duration::from_secs(600)).ok_or("the change did not complete")?;
        change_ms = Some(t.elapsed().as_secs_f64() * 1e3);
    }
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
        "lao_device": format!("{:?}", il.refiner().device()),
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
        "illum_first_usable_ms": first_usable_ms,
        "illum_complete_ms": lao_complete_ms,
        "light_move_or_tf_edit_ms": change_ms,
    });
    println!("{line}");
    Ok(())
}
