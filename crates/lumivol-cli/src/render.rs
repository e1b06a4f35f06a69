//! `lumivol render`: the flags (or a scene file) become a view, the engine's session renders
//! it, the PNG is written.

use crate::args::{RenderArgs, ShadingFlag};
use crate::flags;
use crate::out::outln;
use anyhow::{Context, Result};
use glam::DVec3;
use lumivol_core::illum::glp::LightSource;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Image, Light, RenderParams, Shading};
use lumivol_engine::reference::ReferenceParams;
use lumivol_engine::{PassKind, Session, View};
use lumivol_io::memory::peak_rss_mib;
use std::sync::Arc;
use std::time::Instant;

/// Runs the command.
pub fn run(a: &RenderArgs) -> Result<()> {
    if let Some(scene) = &a.scene {
        if a.beside.is_some() {
            anyhow::bail!("--beside does not go with --scene (the scene names its own shading)");
        }
        return crate::scene::run(scene, a);
    }
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }
    if a.stream.stream {
        return crate::stream::run(a);
    }
    if a.stream.progressive.is_some() {
        anyhow::bail!("--progressive writes the pictures of a streamed store: add --stream");
    }
    if a.repeat == 0 {
        anyhow::bail!("--repeat must be at least 1");
    }
    // Checked before anything is loaded or rendered.
    flags::check_applies(a)?;
    flags::size(&a.size)?;
    let t_load = Instant::now();
    let vol = Arc::new(crate::input::load(&a.input)?);
    let load_ms = t_load.elapsed().as_secs_f64() * 1e3;
    let tf = crate::input::transfer_function(&a.tf, &a.input, &vol)?;
    let view = flags::view(a, &vol, tf)?;
    if a.shading == ShadingFlag::Reference {
        return render_reference(a, &vol, &view, load_ms);
    }
    view.validate()?;

    let t_pre = Instant::now();
    let mut session = Session::with_volume(flags::session(a), vol.clone())?;
    session.prepare_renderer(&view)?;
    let preprocess_ms = t_pre.elapsed().as_secs_f64() * 1e3;

    // The illumination passes the shading needs, once: camera-only frames reuse them.
    let bar = crate::progress::Bar::new();
    let t_lod = Instant::now();
    session.prepare_lod(&view, &bar)?;
    let lod_ms = t_lod.elapsed().as_secs_f64() * 1e3;
    session.prepare(&view, &bar)?;
    let runs = session.runs().to_vec();
    let illum_ms: f64 = runs.iter().map(|r| r.ms).sum();
    let ms_of = |k: PassKind| runs.iter().find(|r| r.kind == k).map(|r| r.ms);

    let mut frames_ms = Vec::with_capacity(a.repeat);
    let mut image = None;
    for i in 0..a.repeat {
        let t = Instant::now();
        let img = if i == 0 { session.render(&view, &bar)? } else { session.render(&view, &NoProgress)? };
        frames_ms.push(t.elapsed().as_secs_f64() * 1e3);
        image = Some(img);
    }
    let mut image = image.context("no frame rendered")?;
    // The frames' samples and renderer, before a `--beside` frame replaces them.
    let samples = session.samples();
    let renderer = session.renderer_name();
    let mut beside_ms = None;
    if let Some(b) = a.beside {
        let t = Instant::now();
        let other = session.render(&beside_view(&view, b, &vol), &NoProgress)?;
        beside_ms = Some(t.elapsed().as_secs_f64() * 1e3);
        image = side_by_side(&image, &other);
    }
    lumivol_io::png::write_image(&a.out, &image)?;
    let mut notes = session.take_notes();
    if let Some(why) = session.backend_reason() {
        notes.insert(0, why);
    }
    if a.timings {
        let mut sorted = frames_ms.clone();
        sorted.sort_by(f64::total_cmp);
        let best = sorted[0];
        let dao = ms_of(PassKind::DaoPrecompute).map(|pre| {
            let cached = runs.iter().any(|r| r.kind == PassKind::DaoPrecompute && r.cached);
            serde_json::json!({ "cached": cached, "precompute_ms": pre, "modulate_ms": ms_of(PassKind::Dao) })
        });
        let line = serde_json::json!({
            "input": vol.name,
            "dims": vol.dims(),
            "type": vol.scalar_type().name(),
            "renderer": renderer,
            "backend_choice": notes.first(),
            "notes": notes,
            "size": [view.params.width, view.params.height],
            "picture_size": [image.width, image.height],
            "step": a.step,
            "mode": view.params.mode.name(),
            "shading": view.params.shading.name(),
            "passes": runs.iter().map(|r| serde_json::json!({
                "pass": r.kind.name(), "ms": r.ms, "cached": r.cached, "device": format!("{:?}", r.device).to_lowercase(),
            })).collect::<Vec<_>>(),
            "load_ms": load_ms,
            "preprocess_ms": preprocess_ms,
            "illum_ms": illum_ms,
            "glp_ms": ms_of(PassKind::GlpLight),
            "beside_ms": beside_ms,
            "dao": dao,
            "render_ms": frames_ms,
            "render_min_ms": best,
            "render_median_ms": sorted[sorted.len() / 2],
            "samples": samples,
            "samples_per_s": samples.map(|n| n as f64 / (best / 1e3)),
            "occupied_bricks": session.occupied_fraction(),
            "lod": session.lod_report().map(|r| serde_json::json!({
                "prepare_ms": lod_ms,
                "select_ms": r.select_ms,
                "pack_ms": r.pack_ms,
                "resident_bytes": r.selection.bytes(),
                "atlas_bytes": r.atlas_bytes,
                "ratio": r.ratio(),
                "mean_delta_e": r.selection.mean_delta_e,
                "blocks_per_level": r.selection.per_level,
                "empty_blocks": r.selection.empty_blocks,
            })),
            "peak_rss_mib": peak_rss_mib(),
        });
        outln!("{line}");
    } else {
        for n in notes.iter().skip(1) {
            eprintln!("note: {n}");
        }
        if let (Some(r), Some(l)) = (session.lod_report(), view.lod) {
            eprintln!("{}", r.line(l.block.voxels()));
        }
        let why = notes.first().map(|w| format!("; {w}")).unwrap_or_default();
        let (w, h) = (image.width, image.height);
        eprintln!("wrote {} ({w}x{h}, {renderer}{why})", a.out.display());
    }
    Ok(())
}

/// `--beside`: the same view with the local shading `shading` (none or Phong), its light
/// `--light`, or beside GLP under a headlight the first GLP light's direction (toward a point
/// light from the volume's centre).
fn beside_view(view: &View, shading: Shading, vol: &lumivol_core::Volume) -> View {
    let p = &view.params;
    let mut light = p.light;
    if p.shading == Shading::Glp && p.light == Light::Headlight {
        if let Some(l) = view.illum.glp.lights.first() {
            let toward = match l.source {
                LightSource::Directional { toward } => DVec3::from_array(toward),
                LightSource::Point { position } => DVec3::from_array(position) - vol.world_center(),
            };
            if toward.length() > 0.0 {
                light = Light::Directional { direction: toward };
            }
        }
    }
    View { params: RenderParams { shading, light, ..*p }, ..view.clone() }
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
    view: &View,
    load_ms: f64,
) -> Result<()> {
    let params = &view.params;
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
    let lut = lumivol_engine::VolumeContext::new(vol.clone()).lut(&view.tf)?;
    let t = Instant::now();
    // Progressive: after every pass the picture so far (k·spp samples) replaces the file.
    let mut written = Ok(());
    let bar = crate::progress::Bar::new();
    // The file already holds the last pass's picture (`on_pass` wrote it).
    lumivol_engine::reference::render_progressive(
        vol,
        &lut,
        &view.camera,
        params,
        &rp,
        a.passes,
        &bar,
        |k, img| {
            written = lumivol_io::png::write_image(&a.out, img);
            if k < a.passes && written.is_ok() && !a.timings {
                eprintln!("pass {k}/{}: {} at {} spp", a.passes, a.out.display(), k * a.spp);
            }
            written.is_ok()
        },
    )?;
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
        outln!("{line}");
    } else {
        eprintln!("wrote {} (reference, {} spp, {render_ms:.0} ms)", a.out.display(), a.spp * a.passes);
    }
    Ok(())
}
