//! `lumivol render --scene FILE`: renders a scene the viewer saved (`lumivol_core::scene`):
//! its volume, τ, camera, render parameters and technique, through the engine's session as the
//! viewer renders it (the same passes on the same backends by the same policy, so the same
//! picture). `--out` and `--backend` apply; the scene's own settings replace every other
//! rendering flag.

use crate::args::RenderArgs;
use anyhow::{Context, Result};
use lumivol_core::scene::Scene;
use lumivol_engine::{PassBackends, Session, SessionOptions, View};
use std::path::Path;
use std::sync::Arc;

/// Reads and checks a scene file.
pub fn read(path: &Path) -> Result<Scene> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    Scene::from_json_str(&text).with_context(|| format!("{}", path.display()))
}

/// The volume of `scene`, read from the file at `path` (its relative paths are relative to
/// that file's folder), with a spinner on a terminal.
pub fn load_volume(scene: &Scene, path: &Path) -> Result<Arc<lumivol_core::Volume>> {
    let spinner = crate::progress::spinner("loading the scene's volume");
    let vol = lumivol_engine::input::load(&scene.input, crate::flags::scene_dir(path), &Default::default());
    spinner.finish_and_clear();
    Ok(Arc::new(vol?))
}

/// A scene's session: `--backend` for the frames, the engine's policy for the passes (as the
/// viewer that saved it), `--dao-cache`.
pub fn session_options(a: &RenderArgs) -> SessionOptions {
    SessionOptions {
        backend: a.backend,
        passes: PassBackends::default(),
        dao_cache: crate::flags::dao_cache(&a.dao),
    }
}

/// Renders the scene at `path` to `a.out`.
pub fn run(path: &Path, a: &RenderArgs) -> Result<()> {
    let scene = read(path)?;
    if let Some(st) = scene.stream {
        return crate::stream::run_scene(&scene, st, path, a);
    }
    let vol = load_volume(&scene, path)?;
    let view = View::from_scene(&scene, &vol);
    let mut session = Session::with_volume(session_options(a), vol)?;
    let image = session.render(&view, &crate::progress::Bar::new())?;
    lumivol_io::png::write_image(&a.out, &image)?;
    let why = session.backend_reason().map(|w| format!("; {w}")).unwrap_or_default();
    eprintln!(
        "wrote {} ({}x{}, scene {}, {}{why})",
        a.out.display(),
        view.params.width,
        view.params.height,
        path.display(),
        session.renderer_name()
    );
    Ok(())
}
