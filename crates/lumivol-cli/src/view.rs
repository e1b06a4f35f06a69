//! `lumivol view [INPUT] [--scene FILE]`: opens the interactive viewer (`lumivol-viewer`,
//! behind the default-on cargo feature `viewer`).

use crate::args::ViewArgs;
use anyhow::Result;

/// Runs the viewer until its window is closed.
#[cfg(feature = "viewer")]
pub fn run(a: &ViewArgs) -> Result<()> {
    use lumivol_viewer::load::Source;
    let source = match (&a.scene, &a.input) {
        (Some(s), _) => Source::Scene(s.clone()),
        (None, Some(p)) => Source::File(p.clone()),
        (None, None) => Source::Builtin { name: a.builtin.clone(), size: a.builtin_size },
    };
    let options = lumivol_viewer::ViewerOptions {
        source: Some(source),
        backend: a.backend,
        passes: lumivol_engine::PassBackends { lao: a.lao_backend, glp: a.glp_backend },
        exit_after_frames: a.frames,
        screenshot: a.screenshot.clone(),
        lod: crate::flags::lod(&a.lod)?,
        ..Default::default()
    };
    Ok(lumivol_viewer::run(options)?)
}

/// Without the `viewer` feature there is no viewer to run.
#[cfg(not(feature = "viewer"))]
pub fn run(_a: &ViewArgs) -> Result<()> {
    anyhow::bail!(
        "this lumivol was built without the viewer: rebuild with the `viewer` feature (on by default)"
    )
}
