//! # lumivol-viewer
//!
//! The interactive viewer: orbit, zoom and pan a volume, edit its transfer function over the
//! histogram, switch the shading technique and the mode (DVR, isosurface, MIP), and watch
//! local ambient occlusion (Hernell, Ljung, Ynnerman 2007) refine frame by frame after every τ
//! change; "global + ambient" light (Hernell et al. 2008), dynamic ambient occlusion (Ropinski
//! et al. 2008) and vicinity shading of isosurfaces (Stewart 2003) are computed in the
//! background too.
//!
//! It drives the same engine as the CLI (`lumivol_engine`): one `VolumeContext` per loaded
//! volume (its brick grid and τ tables, shared by the render thread and every pass), the
//! engine's passes and their keys, its renderer (`Frames`) and its backend policy. What the
//! viewer adds is threads: the passes run in the background, restarted when their keys change,
//! and frames render on a thread of their own.
//!
//! The state and logic are apart from the window, so they are tested without one:
//!
//! | module | what it holds |
//! |---|---|
//! | [`state`] | [`ViewerState`]: the volume's context, τ, camera, render parameters, technique and its parameters, and the engine's keys of what each change invalidates |
//! | [`tf_edit`] | τ's point operations (add, move, delete, recolour), the histogram, ParaView export |
//! | [`refine`] | [`refine::Refiner`]: the engine's LAO pass (CPU or GPU) on a background thread, a few directions per step within a time budget |
//! | [`job`] | [`job::Job`]: one keyed, cancellable computation at a time on a background thread |
//! | [`illum`] | [`illum::Illumination`]: the LAO, GLP, DAO and vicinity volumes (the engine's passes), each restarted exactly when its key changes |
//! | [`browser`] | [`browser::FileBrowser`]: the *Open…* dialog's model (listing, navigation, path field) and window |
//! | [`frame`] | [`frame::RenderWorker`]: the engine's renderer (`Frames`, the policy's GPU or CPU) on its own thread |
//! | [`load`] | opening files, built-in volumes and scenes in the background |
//! | [`app`] | the eframe/egui application ([`app::ViewerApp`]) and [`run`] |
//!
//! Data flow of a frame: the UI edits the [`ViewerState`]; its [`state::Changes`] send τ to the
//! render thread, its keys ([`state::LaoKey`], [`state::GlpKey`], [`state::DaoKey`],
//! [`state::DaoTfKey`], [`state::VicinityKey`]: the engine's `PassKey`s) restart the
//! [`illum::Illumination`] computations when they change; each
//! new illumination volume goes to the render thread (`set_illumination`); the render thread renders the newest
//! request into an `Image`, which the UI uploads as an egui texture (a copy per frame; a
//! zero-copy path that renders into the texture the UI samples is future work).
//!
//! This crate must never be a dependency of the core, io, cpu or gpu crates.
#![warn(missing_docs)]

pub mod app;
pub mod browser;
mod clip_panel;
mod controls;
pub mod frame;
pub mod illum;
pub mod job;
pub mod load;
pub mod record;
pub mod refine;
pub mod state;
pub mod tf_edit;
mod tf_widget;

pub use app::{run, ViewerApp, ViewerOptions};
pub use state::ViewerState;

use std::path::PathBuf;

/// The viewer's errors.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// The data model refused something.
    #[error("{0}")]
    Core(#[from] lumivol_core::CoreError),
    /// A volume file could not be read.
    #[error("{0}")]
    Io(#[from] lumivol_io::IoError),
    /// The engine refused something (a pass, the renderer).
    #[error("{0}")]
    Engine(#[from] lumivol_engine::EngineError),
    /// A file could not be read or written.
    #[error("{path}: {err}", path = .0.display(), err = .1)]
    File(PathBuf, std::io::Error),
    /// A scene file is not a valid scene.
    #[error("{path}: {err}", path = .0.display(), err = .1)]
    Scene(PathBuf, lumivol_core::CoreError),
    /// A PNG could not be written.
    #[error("{path}: {err}", path = .0.display(), err = .1)]
    Png(PathBuf, String),
    /// The window could not be opened.
    #[error("window: {0}")]
    Window(String),
}

/// Writes an image as an 8-bit RGBA PNG.
pub fn write_png(path: &std::path::Path, img: &lumivol_core::render::Image) -> Result<(), ViewerError> {
    let file = std::fs::File::create(path).map_err(|e| ViewerError::File(path.into(), e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), img.width as u32, img.height as u32);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    let png_err = |e: png::EncodingError| ViewerError::Png(path.into(), e.to_string());
    let mut w = enc.write_header().map_err(png_err)?;
    w.write_image_data(&img.to_rgba8()).map_err(png_err)?;
    Ok(())
}
