//! `lumivol render STORE --stream`: an OME-Zarr store rendered out of core through the
//! engine's streamed session (`lumivol_engine::stream`): the first picture from the blocks at
//! their base level, then the blocks τ and the view need most, read until the selection is
//! complete (`--progressive` writes the pictures in between).

use crate::args::RenderArgs;
use crate::flags;
use crate::out::outln;
use anyhow::{bail, Context, Result};
use lumivol_core::multires::stream::StreamedVolume;
use lumivol_core::multires::{BlockLayout, BlockSize, LodBudget, LodParams};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::Image;
use lumivol_core::scene::{Scene, SceneInput, StreamScene};
use lumivol_engine::{StreamReport, Streamed, View};
use lumivol_io::memory::peak_rss_mib;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Runs the command (the progressive pictures start with the preview, then the base level's).
pub fn run(a: &RenderArgs) -> Result<()> {
    let Some(path) = &a.input.input else { bail!("--stream renders an OME-Zarr store: name one") };
    if a.repeat != 1 || a.beside.is_some() || !a.clip.is_empty() || a.crop.is_some() {
        bail!("--stream draws one picture: drop --repeat, --beside, --clip and --crop");
    }
    flags::size(&a.size)?;
    let memory = match LodBudget::parse_bytes(&a.stream.memory)? {
        LodBudget::Bytes(b) => b,
        _ => bail!("--memory takes a size, e.g. 2GiB"),
    };
    let t_open = Instant::now();
    let (z, sel) = (open(path)?, selection(a.input.channel, a.input.time, a.input.strict_chunks));
    let coarse = stand_in(&z, &sel, path, &crate::input::limits(&a.input))?;
    let tf = crate::input::transfer_function(&a.tf, &a.input, &coarse)?;
    let view = flags::view(a, &coarse, tf)?;
    draw(a, path, z, sel, view, memory, a.lod.lod_block.is_none(), t_open)
}

/// `render --scene` of a scene that streams its store (`Scene::stream`): its view and
/// level of detail, under its memory budget (`--out`, `--backend`, `--timings` and
/// `--progressive` apply).
pub fn run_scene(scene: &Scene, st: StreamScene, scene_path: &Path, a: &RenderArgs) -> Result<()> {
    let t_open = Instant::now();
    let SceneInput::File { path } = scene.input.resolve(crate::flags::scene_dir(scene_path)) else {
        bail!("a streamed scene's input is an OME-Zarr store")
    };
    let (z, sel) = (open(&path)?, selection(None, None, false));
    let coarse = stand_in(&z, &sel, &path, &lumivol_core::Limits::default())?;
    let view = View::from_scene(scene, &coarse);
    draw(a, &path, z, sel, view, st.memory, scene.lod.is_none(), t_open)
}

fn open(path: &Path) -> Result<lumivol_zarr::OmeZarr> {
    lumivol_zarr::OmeZarr::open(path).with_context(|| path.display().to_string())
}

/// The channel, time and strictness the reads take.
fn selection(channel: Option<usize>, time: Option<usize>, strict: bool) -> lumivol_zarr::Selection {
    lumivol_zarr::Selection { level: 0, channel, time, strict }
}

/// The coarsest level, whole: an automatic τ's histogram, and the camera's box once its
/// spacing is stretched so that its corner voxels sit at level 0's.
fn stand_in(
    z: &lumivol_zarr::OmeZarr,
    sel: &lumivol_zarr::Selection,
    path: &Path,
    limits: &lumivol_core::Limits,
) -> Result<Arc<lumivol_core::Volume>> {
    let coarsest = lumivol_zarr::Selection { level: z.levels.len() - 1, ..*sel };
    let (coarse, report) = z.read_level(&coarsest, limits)?;
    for w in report.warnings {
        eprintln!("warning: {w}");
    }
    let l0 = z.level(0)?;
    let (n0, nc) = (l0.dims, coarse.dims());
    let mut geometry = l0.geometry;
    for k in 0..3 {
        if nc[k] > 1 {
            geometry.spacing[k] *= (n0[k] - 1) as f64 / (nc[k] - 1) as f64;
        }
    }
    let data = coarse.data().clone();
    Ok(Arc::new(lumivol_core::Volume::new(nc, data, geometry)?.with_name(path.display().to_string())))
}

/// Opens the streamed session on the store and draws: the preview, the base level, the
/// complete selection (with the progressive pictures and the timings the flags ask for).
#[allow(clippy::too_many_arguments)]
fn draw(
    a: &RenderArgs,
    path: &Path,
    z: lumivol_zarr::OmeZarr,
    sel: lumivol_zarr::Selection,
    view: View,
    memory: u64,
    auto_block: bool,
    t_open: Instant,
) -> Result<()> {
    let tf = view.tf.clone();
    let mut lod = view.lod.unwrap_or(LodParams::with_budget(LodBudget::Unlimited));
    // Without a block size asked for: 16³ blocks where their base level fits the memory,
    // else 32³ (a quarter as many blocks: their statistics take less).
    if auto_block {
        let fits = |b| StreamedVolume::base_level(&BlockLayout::new(z.levels[0].dims, b), memory).is_ok();
        if !fits(BlockSize::B16) && fits(BlockSize::B32) {
            lod.block = BlockSize::B32;
        }
    }
    let source = Arc::new(lumivol_zarr::ZarrBlocks::open(z, sel)?);
    let bar = crate::progress::Bar::new();
    let mut s = Streamed::open(source, memory, lod.block, tf, lod, &bar)?;
    s.set_lod(lod)?;
    s.set_backend(a.backend);
    s.set_lao(view.illum.lao);
    let open_ms = t_open.elapsed().as_secs_f64() * 1e3;

    // The preview (two levels above the base), then the base level's picture.
    let t = Instant::now();
    let preview = s.render_preview(&view.camera, &view.params, &NoProgress)?;
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    s.render(&view.camera, &view.params, &NoProgress)?;
    let base_ms = t.elapsed().as_secs_f64() * 1e3;
    let first_report = s.report()?;
    let mut written = 0usize;
    if let Some(dir) = &a.stream.progressive {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
        write_frame(dir, &mut written, &preview, &first_report)?;
    }
    let t = Instant::now();
    let image = match &a.stream.progressive {
        Some(dir) => {
            let mut each = |img: &Image, r: &StreamReport| -> lumivol_engine::Result<()> {
                write_frame(dir, &mut written, img, r)
                    .map_err(|e| lumivol_engine::EngineError::Usage(format!("{}: {e}", dir.display())))
            };
            refine_all(&mut s, &view, a.stream.stream_batch, &bar, Some(&mut each))?
        }
        None => refine_all(&mut s, &view, a.stream.stream_batch, &bar, None)?,
    };
    let complete_ms = t.elapsed().as_secs_f64() * 1e3;
    lumivol_io::png::write_image(&a.out, &image)?;
    let r = s.report()?;
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    outln!("{}", r.line());
    if a.timings {
        let c = r.counters;
        let line = serde_json::json!({
            "input": path.display().to_string(),
            "dims": s.volume().info().dims,
            "type": s.volume().info().scalar_type.name(),
            "size": [view.params.width, view.params.height],
            "step": a.step,
            "block": s.volume().layout().block,
            "base_level": r.base,
            "memory_budget": c.budget_bytes,
            "open_ms": open_ms,
            "first_picture_ms": first_ms,
            "base_picture_ms": base_ms,
            "first_picture_missing": first_report.missing,
            "complete_ms": complete_ms,
            "blocks_read": c.blocks_read,
            "blocks_failed": c.failed,
            "evicted": c.evicted,
            "resident_bytes": c.resident_bytes,
            "peak_resident_bytes": c.peak_bytes,
            "atlas_bytes": r.atlas_bytes,
            "missing": r.missing,
            "mean_delta_e": r.drawn_delta_e,
            "device": format!("{:?}", r.device).to_lowercase(),
            "progressive_pictures": written,
            "peak_rss_mib": peak_rss_mib(),
            "notes": r.notes,
        });
        outln!("{line}");
    }
    Ok(())
}

/// Reads until the selection is complete, a bar per batch, a picture after each when asked.
fn refine_all(
    s: &mut Streamed,
    view: &lumivol_engine::View,
    batch: usize,
    bar: &crate::progress::Bar,
    frames: Option<lumivol_engine::stream::OnPicture<'_>>,
) -> Result<Image> {
    Ok(s.render_complete(&view.camera, &view.params, batch, bar, frames)?)
}

/// Writes `dir/frame-NNN.png` and says how far the refinement is.
fn write_frame(dir: &std::path::Path, n: &mut usize, img: &Image, r: &StreamReport) -> Result<()> {
    let p = dir.join(format!("frame-{:03}.png", *n));
    lumivol_io::png::write_image(&p, img)?;
    eprintln!("{}: {} blocks missing", p.display(), r.missing);
    *n += 1;
    Ok(())
}
