//! `lumivol render --scene FILE`: renders a scene the viewer saved (`lumivol_core::scene`):
//! its volume, τ, camera, render parameters and technique. `--out` and `--backend` apply; the
//! scene's own settings replace every other rendering flag.
//!
//! The illumination volumes are computed as the viewer computes them, so that the picture is
//! the viewer's: LAO on the CPU (the viewer's refiner, all K directions), the GLP light volume
//! with `lumivol_cpu::illum::glp::compute` beside that LAO volume (`global_ambient`), the DAO
//! preprocessing through the same cache files (`--dao-cache`'s default folder) and its per-τ
//! modulation `ambient_volume`.

use crate::args::RenderArgs;
use anyhow::{Context, Result};
use lumivol_core::illum::IllumVolume;
use lumivol_core::phantom::Builtin;
use lumivol_core::render::Mode;
use lumivol_core::scene::{Scene, SceneInput};
use lumivol_core::tf::TfLut;
use lumivol_core::Volume;
use std::path::Path;
use std::sync::Arc;

/// Reads and checks a scene file.
pub fn read(path: &Path) -> Result<Scene> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    Scene::from_json_str(&text).with_context(|| format!("{}", path.display()))
}

/// The volume a scene names (a relative path is relative to the scene file's folder).
pub fn load_input(scene: &Scene, scene_path: &Path) -> Result<Volume> {
    let dir = scene_path.parent().unwrap_or(Path::new(""));
    match scene.input.resolve(dir) {
        SceneInput::File { path } => {
            let spinner = crate::progress::spinner(&format!("loading {}", path.display()));
            let vol = lumivol_io::load(&path, &lumivol_io::ReadOptions::default());
            spinner.finish_and_clear();
            Ok(vol?)
        }
        SceneInput::Builtin { name, size } => {
            let b = Builtin::parse(&name).with_context(|| format!("unknown built-in volume {name:?}"))?;
            Ok(b.generate(size)?)
        }
    }
}

/// The illumination volume the scene's technique samples (`None` for none, and in MIP mode).
fn illumination(scene: &Scene, vol: &Arc<Volume>) -> Result<Option<IllumVolume>> {
    let t = scene.technique;
    if scene.render.mode == Mode::Mip {
        return Ok(None);
    }
    let tf = &scene.transfer_function;
    let lao = if t.uses_lao() {
        Some(crate::illum::compute_lao(
            vol,
            tf,
            &scene.lao,
            // The viewer refines LAO on the CPU: the same volume, so the same picture.
            crate::args::BackendArg::Cpu,
            &crate::progress::Bar::new(),
        )?)
    } else {
        None
    };
    if t.uses_glp() {
        // The viewer computes the light volume on the CPU: the same volume, so the same picture.
        let cpu = crate::args::BackendArg::Cpu;
        let light = crate::glp::compute(vol, tf, &scene.glp, cpu, None, &crate::progress::Bar::new())?;
        return Ok(Some(lumivol_cpu::illum::glp::global_ambient(lao.as_ref(), &light)?));
    }
    if t.uses_dao() {
        let (pre, _, _) = crate::dao::precompute_params(vol, &scene.dao, None, false)?;
        let lut = TfLut::for_volume(tf, vol)?;
        return Ok(Some(pre.ambient_volume(&lut)?));
    }
    Ok(lao)
}

/// Renders the scene at `path` to `a.out`.
pub fn run(path: &Path, a: &RenderArgs) -> Result<()> {
    let scene = read(path)?;
    let vol = Arc::new(load_input(&scene, path)?);
    let params = scene.render_params();
    let camera = scene.camera.camera(&vol, params.width as f64 / params.height as f64);
    let (mut backend, why) = crate::backend::Backend::open(a.backend, &vol)?;
    backend.renderer().set_transfer_function(&scene.transfer_function)?;
    if let Some(illum) = illumination(&scene, &vol)? {
        backend.renderer().set_illumination(Some(Arc::new(illum)))?;
    }
    let image = backend.renderer().render(&camera, &params, &crate::progress::Bar::new())?;
    crate::render::write_png(&a.out, &image)?;
    let why = why.map(|w| format!("; {w}")).unwrap_or_default();
    eprintln!(
        "wrote {} ({}x{}, scene {}, {}{why})",
        a.out.display(),
        params.width,
        params.height,
        path.display(),
        backend.renderer().name()
    );
    Ok(())
}
