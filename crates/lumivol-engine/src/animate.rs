//! A camera path rendered frame by frame into an animation (`lumivol animate`, the viewer's
//! recorder): the passes the view needs run once, before the first frame (none depends on the
//! camera, [`lumivol_core::illum::Depends`]); each frame changes only the camera, so it is the
//! picture a single render of its camera gives.

use crate::session::{PassRun, Session};
use crate::view::View;
use crate::Result;
use lumivol_core::animation::CameraPath;
use lumivol_core::camera::Camera;
use lumivol_core::progress::{NoProgress, Progress};
use lumivol_core::scene::ViewCamera;
use lumivol_io::anim::AnimWriter;
use std::time::Instant;

/// What a recording did.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The passes run (or found kept) before the first frame.
    pub passes: Vec<PassRun>,
    /// The time to ready the passes (and the multiresolution volume), ms.
    pub prepare_ms: f64,
    /// Each frame's render time, ms (writing excluded).
    pub frame_ms: Vec<f64>,
    /// Passes computed while the frames were drawn: 0, unless something is wrong.
    pub passes_during_frames: u64,
    /// Wall time of the frames, writing included, s.
    pub frames_s: f64,
}

/// Renders `frames` frames of `path` over `view` (whose camera is replaced by each frame's,
/// made by `camera`) into `out`, then finishes it. `progress` hears of the passes and then of
/// the frames (stage `"frames"`); a cancel stops between frames.
pub fn record(
    session: &mut Session,
    view: &View,
    path: &CameraPath,
    frames: usize,
    camera: &dyn Fn(&ViewCamera) -> Camera,
    mut out: AnimWriter,
    progress: &dyn Progress,
) -> Result<Recording> {
    path.validate(frames)?;
    view.validate()?;
    let t0 = Instant::now();
    session.prepare_renderer(view)?;
    session.prepare_lod(view, progress)?;
    session.prepare(view, progress)?;
    let passes = session.runs().to_vec();
    let before = session.counters().passes();
    let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;

    progress.start("frames", frames as u64);
    let mut frame_ms = Vec::with_capacity(frames);
    let t_frames = Instant::now();
    // One view for every frame; only its camera changes.
    let mut v = view.clone();
    for i in 0..frames {
        if progress.cancelled() {
            progress.finish();
            return Err(lumivol_core::CoreError::Cancelled.into());
        }
        v.camera = camera(&path.camera_at(i, frames));
        let t = Instant::now();
        let img = session.render(&v, &NoProgress)?;
        frame_ms.push(t.elapsed().as_secs_f64() * 1e3);
        out.push(&img)?;
        progress.advance(1);
    }
    out.finish()?;
    progress.finish();
    Ok(Recording {
        passes,
        prepare_ms,
        frame_ms,
        passes_during_frames: session.counters().passes() - before,
        frames_s: t_frames.elapsed().as_secs_f64(),
    })
}
