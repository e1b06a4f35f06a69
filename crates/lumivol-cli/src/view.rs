//! `lumivol view [INPUT] [--scene FILE]`: opens the interactive viewer (`lumivol-viewer`,
//! behind the default-on cargo feature `viewer`).

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// `lumivol view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Volume file or DICOM directory; without it (and without --scene) a built-in volume.
    pub input: Option<PathBuf>,
    /// Open a scene saved by the viewer (its volume, τ, camera and technique).
    #[arg(long, conflicts_with = "input")]
    pub scene: Option<PathBuf>,
    /// Built-in volume when no INPUT is given: shepp-logan, marschner-lobb, ao-scene.
    #[arg(long, default_value = "shepp-logan")]
    pub builtin: String,
    /// Edge length of the built-in volume in voxels.
    #[arg(long, default_value_t = 128)]
    pub builtin_size: usize,
    /// The renderer: auto (a hardware GPU when wgpu finds one, else the CPU), cpu or gpu (any
    /// adapter, a software one too).
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: crate::args::BackendArg,
    /// Diagnostics: orbit 2° on each of N UI passes, then, once settled, report the frame times
    /// and close the window.
    #[arg(long, value_name = "N", hide = true)]
    pub frames: Option<u64>,
    /// Diagnostics, with --frames: write the window's picture (panels and all) as a PNG first.
    #[arg(long, value_name = "PNG", hide = true, requires = "frames")]
    pub screenshot: Option<PathBuf>,
}

/// Runs the viewer until its window is closed.
#[cfg(feature = "viewer")]
pub fn run(a: &ViewArgs) -> Result<()> {
    use lumivol_viewer::frame::BackendChoice;
    use lumivol_viewer::load::Source;
    let source = match (&a.scene, &a.input) {
        (Some(s), _) => Source::Scene(s.clone()),
        (None, Some(p)) => Source::File(p.clone()),
        (None, None) => Source::Builtin { name: a.builtin.clone(), size: a.builtin_size },
    };
    let backend = match a.backend {
        crate::args::BackendArg::Auto => BackendChoice::Auto,
        crate::args::BackendArg::Cpu => BackendChoice::Cpu,
        crate::args::BackendArg::Gpu => BackendChoice::Gpu,
    };
    let options = lumivol_viewer::ViewerOptions {
        source: Some(source),
        backend,
        exit_after_frames: a.frames,
        screenshot: a.screenshot.clone(),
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
