//! `lumivol render --scene FILE`: renders a scene the viewer saved (`lumivol_core::scene`):
//! its volume, τ, camera, render parameters and technique. `--out` and `--backend` apply; the
//! scene's own settings replace every other rendering flag.

use crate::args::RenderArgs;
use anyhow::{Context, Result};
use lumivol_core::phantom::Builtin;
use lumivol_core::render::Mode;
use lumivol_core::scene::{Scene, SceneInput};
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

/// Renders the scene at `path` to `a.out`.
pub fn run(path: &Path, a: &RenderArgs) -> Result<()> {
    let scene = read(path)?;
    let vol = Arc::new(load_input(&scene, path)?);
    let params = scene.render_params();
    let camera = scene.camera.camera(&vol, params.width as f64 / params.height as f64);
    let (mut backend, why) = crate::backend::Backend::open(a.backend, &vol)?;
    backend.renderer().set_transfer_function(&scene.transfer_function)?;
    if scene.technique.uses_lao() && params.mode != Mode::Mip {
        let illum = crate::illum::compute_lao(
            &vol,
            &scene.transfer_function,
            &scene.lao,
            &crate::progress::Bar::new(),
        )?;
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
