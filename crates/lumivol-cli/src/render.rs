//! `lumivol render`: resolve the flags, load, prepare, render, write the PNG.

use crate::args::{ModeArg, RenderArgs, ShadingArg};
use crate::backend::Backend;
use crate::input::{self, triplet};
use anyhow::{bail, Context, Result};
use glam::DVec3;
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Image, Light, Mode, RenderParams, Shading};
use lumivol_core::tf::TfLut;
use lumivol_cpu::reference::ReferenceParams;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Parses `WxH`.
fn size(s: &str) -> Result<(usize, usize)> {
    let (w, h) =
        s.split_once(['x', 'X']).with_context(|| format!("--size {s:?}: expected WxH, e.g. 512x512"))?;
    Ok((w.trim().parse().context("--size width")?, h.trim().parse().context("--size height")?))
}

/// Writes an 8-bit RGBA PNG.
pub fn write_png(path: &Path, img: &Image) -> Result<()> {
    write_png_bytes(path, img.width, img.height, png::ColorType::Rgba, &img.to_rgba8())
}

/// Writes 8-bit samples of `color` type as a PNG.
pub fn write_png_bytes(path: &Path, w: usize, h: usize, color: png::ColorType, bytes: &[u8]) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("{}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w as u32, h as u32);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().with_context(|| format!("{}", path.display()))?;
    wr.write_image_data(bytes).with_context(|| format!("{}", path.display()))?;
    Ok(())
}

pub use lumivol_io::memory::peak_rss_mib;

/// Runs the command.
pub fn run(a: &RenderArgs) -> Result<()> {
    if let Some(scene) = &a.scene {
        if a.beside.is_some() {
            bail!("--beside does not go with --scene (the scene names its own shading)");
        }
        return crate::scene::run(scene, a);
    }
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }
    let (width, height) = size(&a.size)?;
    let light = match a.light.as_str() {
        "headlight" => Light::Headlight,
        s => Light::Directional { direction: DVec3::from_array(triplet::<f64>(s, "--light")?) },
    };
    let bg = triplet::<f32>(&a.background, "--background")?;
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    // Checked before anything is loaded or rendered.
    let beside = a.beside.map(beside_shading).transpose()?;
    if beside.is_some() && a.shading == ShadingArg::Reference {
        bail!("--beside does not go with --shading reference");
    }
    let t_load = Instant::now();
    let vol = input::load(&a.input)?;
    let load_ms = t_load.elapsed().as_secs_f64() * 1e3;

    let tf = input::transfer_function(&a.tf, &a.input, &vol)?;
    let resolved = tf.resolved(vol.value_range());
    let iso = a.iso.unwrap_or_else(|| resolved.opacity.iter().find(|p| p[1] > 0.0).map_or(0.0, |p| p[0]));
    let params = RenderParams {
        width,
        height,
        mode: match a.mode {
            ModeArg::Dvr => Mode::Dvr,
            ModeArg::Iso => Mode::Iso,
            ModeArg::Mip => Mode::Mip,
        },
        step: a.step,
        iso,
        shading: match a.shading {
            ShadingArg::None => Shading::None,
            ShadingArg::Phong => Shading::Phong,
            ShadingArg::Lao => Shading::Lao,
            ShadingArg::LaoDiffuse => Shading::LaoDiffuse,
            ShadingArg::LaoPhong => Shading::LaoPhong,
            ShadingArg::Vicinity => Shading::Vicinity,
            ShadingArg::VicinityDiffuse => Shading::VicinityDiffuse,
            ShadingArg::Glp => Shading::Glp,
            ShadingArg::Dao => Shading::Dao,
            ShadingArg::Reference => Shading::None,
        },
        light,
        background: [bg[0], bg[1], bg[2], 1.0],
        empty_space_skipping: !a.no_skip,
        ..RenderParams::default()
    };
    params.validate()?;
    let orbit = Orbit {
        azimuth: a.azimuth,
        elevation: a.elevation,
        distance: a.distance,
        fov_y_deg: a.fov,
        orthographic: a.ortho,
    };
    if !(a.fov > 0.0 && a.fov < 180.0) {
        bail!("--fov {} must be between 0 and 180 degrees", a.fov);
    }
    if !a.roll.is_finite() {
        bail!("--roll {} must be a finite angle in degrees", a.roll);
    }
    let (lo, hi) = vol.world_bounds();
    let mut camera =
        Camera::orbit(&orbit, vol.world_center(), (hi - lo).length() * 0.5, width as f64 / height as f64);
    if a.roll != 0.0 {
        // The up vector turned about the forward axis f (into the screen), right-handed: the
        // camera turns clockwise as the viewer sees it, so the picture turns counter-clockwise.
        let (_, up, f) = camera.basis();
        camera.up = glam::DQuat::from_axis_angle(f, a.roll.to_radians()) * up;
    }

    let vol = Arc::new(vol);
    if a.shading == ShadingArg::Reference {
        return render_reference(a, &vol, &tf, &camera, &params, load_ms);
    }
    let t_pre = Instant::now();
    let (mut backend, mut why) = crate::backend::Backend::open(a.backend, &vol)?;
    let renderer = backend.renderer();
    renderer.set_transfer_function(&tf)?;
    if let crate::backend::Backend::Cpu(cpu) = &mut backend {
        cpu.prepare(&params);
    }
    let preprocess_ms = t_pre.elapsed().as_secs_f64() * 1e3;

    // The illumination pass the shading model needs, once: camera-only frames reuse it.
    let bar = crate::progress::Bar::new();
    let lao = matches!(params.shading, Shading::Lao | Shading::LaoDiffuse | Shading::LaoPhong);
    let lao_params = crate::illum::lao_params(&a.lao);
    let mut illum_ms = 0.0;
    if lao && params.mode != Mode::Mip {
        let t = Instant::now();
        let illum = crate::illum::compute_lao(
            &vol,
            &tf,
            &lao_params,
            a.lao.lao_backend,
            &crate::progress::Bar::new(),
        )?;
        backend.set_illumination(a.backend, &vol, &tf, Arc::new(illum), &mut why)?;
        illum_ms = t.elapsed().as_secs_f64() * 1e3;
    }

    let mut dao_stats = None;
    if params.shading == Shading::Dao && params.mode != Mode::Mip {
        let t = Instant::now();
        let (pre, cached, cache) = crate::dao::precompute(&vol, &a.dao)?;
        let pre_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let v = pre.ambient_volume(&TfLut::for_volume(&tf, &vol)?)?;
        let modulate_ms = t.elapsed().as_secs_f64() * 1e3;
        backend.set_illumination(a.backend, &vol, &tf, Arc::new(v), &mut why)?;
        illum_ms = pre_ms + modulate_ms;
        dao_stats = Some(serde_json::json!({
            "cached": cached,
            "cache": cache.map(|p| p.display().to_string()),
            "precompute_ms": pre_ms,
            "modulate_ms": modulate_ms,
        }));
    }
    let mut glp_ms = None;
    if params.shading == Shading::Glp && params.mode != Mode::Mip {
        let grid = match &backend {
            Backend::Cpu(r) => Some(r.grid()),
            Backend::Gpu(_) => None,
        };
        let (v, light_ms, lao_ms) = crate::glp::global_ambient(&vol, &tf, &a.glp, &a.lao, grid)?;
        backend.set_illumination(a.backend, &vol, &tf, Arc::new(v), &mut why)?;
        glp_ms = Some(light_ms);
        illum_ms = light_ms + lao_ms;
    }

    if matches!(params.shading, Shading::Vicinity | Shading::VicinityDiffuse) {
        if params.mode != Mode::Iso {
            bail!("vicinity shading is for isosurfaces: use --mode iso");
        }
        let vp = crate::illum::vicinity_params(&a.vicinity);
        vp.validate().context("vicinity")?;
        let t = Instant::now();
        let v = lumivol_cpu::illum::vicinity::compute(&vol, &vp, &crate::progress::Bar::new())?;
        backend.set_illumination(a.backend, &vol, &tf, Arc::new(v), &mut why)?;
        illum_ms = t.elapsed().as_secs_f64() * 1e3;
    }

    let mut frames_ms = Vec::with_capacity(a.repeat);
    let mut image = None;
    for i in 0..a.repeat {
        let t = Instant::now();
        let r = backend.renderer();
        let img =
            if i == 0 { r.render(&camera, &params, &bar)? } else { r.render(&camera, &params, &NoProgress)? };
        frames_ms.push(t.elapsed().as_secs_f64() * 1e3);
        image = Some(img);
    }
    let mut image = image.context("no frame rendered")?;
    // The frames' samples, before a `--beside` frame replaces the renderer's count.
    let samples = backend.samples();
    let mut beside_ms = None;
    if let Some(b) = beside {
        let t = Instant::now();
        let other = render_beside(a, b, &vol, &camera, &params, backend.renderer())?;
        beside_ms = Some(t.elapsed().as_secs_f64() * 1e3);
        image = side_by_side(&image, &other);
    }
    write_png(&a.out, &image)?;
    if a.timings {
        let mut sorted = frames_ms.clone();
        sorted.sort_by(f64::total_cmp);
        let best = sorted[0];
        let line = serde_json::json!({
            "input": vol.name,
            "dims": vol.dims(),
            "type": vol.scalar_type().name(),
            "renderer": backend.renderer().name(),
            "backend_choice": why,
            "size": [width, height],
            "picture_size": [image.width, image.height],
            "step": a.step,
            "mode": format!("{:?}", params.mode).to_lowercase(),
            "shading": format!("{:?}", params.shading).to_lowercase(),
            "load_ms": load_ms,
            "preprocess_ms": preprocess_ms,
            "illum_ms": illum_ms,
            "glp_ms": glp_ms,
            "beside_ms": beside_ms,
            "dao": dao_stats,
            "render_ms": frames_ms,
            "render_min_ms": best,
            "render_median_ms": sorted[sorted.len() / 2],
            "samples": samples,
            "samples_per_s": samples.map(|n| n as f64 / (best / 1e3)),
            "occupied_bricks": backend.occupied_fraction(),
            "peak_rss_mib": peak_rss_mib(),
        });
        println!("{line}");
    } else {
        let why = why.map(|w| format!("; {w}")).unwrap_or_default();
        let (w, h) = (image.width, image.height);
        eprintln!("wrote {} ({w}x{h}, {}{why})", a.out.display(), backend.renderer().name());
    }
    Ok(())
}

/// `--beside`: the same view with the local shading `shading` (none or Phong), its light `--light`,
/// or beside GLP under a headlight the first GLP light's direction (toward a point light from
/// the volume's centre).
fn render_beside(
    a: &RenderArgs,
    shading: Shading,
    vol: &Arc<lumivol_core::Volume>,
    camera: &Camera,
    params: &RenderParams,
    renderer: &mut dyn lumivol_core::render::Renderer,
) -> Result<Image> {
    let mut light = params.light;
    if params.shading == Shading::Glp && params.light == Light::Headlight {
        let p = crate::glp::params(&a.glp, vol)?;
        if let Some(l) = p.lights.first() {
            let toward = match l.source {
                lumivol_core::illum::glp::LightSource::Directional { toward } => DVec3::from_array(toward),
                lumivol_core::illum::glp::LightSource::Point { position } => {
                    DVec3::from_array(position) - vol.world_center()
                }
            };
            if toward.length() > 0.0 {
                light = Light::Directional { direction: toward };
            }
        }
    }
    let p = RenderParams { shading, light, ..*params };
    Ok(renderer.render(camera, &p, &NoProgress)?)
}

/// The shading `--beside` names: only local ones, which need no illumination pass.
fn beside_shading(b: ShadingArg) -> Result<Shading> {
    Ok(match b {
        ShadingArg::None => Shading::None,
        ShadingArg::Phong => Shading::Phong,
        other => bail!("--beside {other:?}: only the local shadings none and phong can be put beside"),
    })
}

/// `left` and `right` in one picture, side by side (the taller one's height; the rest
/// transparent).
fn side_by_side(left: &Image, right: &Image) -> Image {
    let (w, h) = (left.width + right.width, left.height.max(right.height));
    let mut pixels = vec![[0f32; 4]; w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    for (img, x0) in [(left, 0), (right, left.width)] {
        for y in 0..img.height {
            let src = y * img.width..(y + 1) * img.width;
            let dst = y * w + x0..y * w + x0 + img.width;
            pixels[dst.clone()].copy_from_slice(&img.pixels[src.clone()]);
            depth[dst].copy_from_slice(&img.depth[src]);
        }
    }
    Image { width: w, height: h, pixels, depth }
}

/// `--shading reference`: the Monte Carlo ground truth on the CPU. Ambient light within
/// `--lao-radius` from `--lao-offset` with `--lao-bias` and τ's emission (unless
/// `--no-emission`); a `--light X,Y,Z` adds its exact shadows (a headlight adds nothing).
fn render_reference(
    a: &RenderArgs,
    vol: &Arc<lumivol_core::Volume>,
    tf: &lumivol_core::TransferFunction,
    camera: &Camera,
    params: &RenderParams,
    load_ms: f64,
) -> Result<()> {
    let lights = match params.light {
        Light::Directional { direction } => [Some((direction.normalize(), 1.0)), None],
        Light::Headlight => [None, None],
    };
    let rp = ReferenceParams {
        spp: a.spp,
        seed: a.seed,
        radius: a.lao.lao_radius,
        offset: a.lao.lao_offset,
        bias: a.lao.lao_bias,
        emission: !a.lao.no_emission,
        lights,
        ambient_weight: a.ref_ambient_weight,
        ..ReferenceParams::default()
    };
    let lut = TfLut::for_volume(tf, vol)?;
    let t = Instant::now();
    // Progressive: after every pass the picture so far (k·spp samples) replaces the file.
    let mut written = Ok(());
    let bar = crate::progress::Bar::new();
    // The file already holds the last pass's picture (`on_pass` wrote it).
    lumivol_cpu::reference::render_progressive(vol, &lut, camera, params, &rp, a.passes, &bar, |k, img| {
        written = write_png(&a.out, img);
        if k < a.passes && written.is_ok() && !a.timings {
            eprintln!("pass {k}/{}: {} at {} spp", a.passes, a.out.display(), k * a.spp);
        }
        written.is_ok()
    })?;
    written?;
    let render_ms = t.elapsed().as_secs_f64() * 1e3;
    if a.timings {
        let line = serde_json::json!({
            "input": vol.name,
            "dims": vol.dims(),
            "renderer": "reference (cpu, Monte Carlo)",
            "size": [params.width, params.height],
            "step": params.step,
            "spp": a.spp * a.passes,
            "passes": a.passes,
            "load_ms": load_ms,
            "render_ms": [render_ms],
            "peak_rss_mib": peak_rss_mib(),
        });
        println!("{line}");
    } else {
        eprintln!("wrote {} (reference, {} spp, {render_ms:.0} ms)", a.out.display(), a.spp * a.passes);
    }
    Ok(())
}
