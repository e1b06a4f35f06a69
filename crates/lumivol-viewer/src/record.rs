//! The viewer's turntable recorder: the scene on screen, turned about the up axis, recorded by
//! the engine ([`lumivol_engine::animate::record`], as `lumivol animate --scene` records it) on
//! a background thread with a session of its own over the same voxels, so the window stays
//! live; the status line shows its progress and it can be cancelled.

use crate::job::RunProgress;
use lumivol_core::animation::{CameraPath, OrbitAxis};
use lumivol_core::scene::{Scene, ViewCamera};
use lumivol_core::Volume;
use lumivol_engine::animate::Recording;
use lumivol_engine::{BackendRequest, EngineError};
use lumivol_engine::{DaoCache, PassBackends, Session, SessionOptions, View};
use lumivol_io::anim::AnimWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread::JoinHandle;

/// What to record.
#[derive(Debug, Clone)]
pub struct Turntable {
    /// The movie (.gif, .png, .mp4 or a folder/: see `lumivol_io::anim`).
    pub out: PathBuf,
    /// Frames.
    pub frames: usize,
    /// Degrees turned (360: a loop).
    pub degrees: f64,
    /// Frames per second.
    pub fps: f64,
}

impl Default for Turntable {
    fn default() -> Self {
        Turntable { out: "turntable.gif".into(), frames: 72, degrees: 360.0, fps: 24.0 }
    }
}

/// A recording under way.
pub struct Recorder {
    out: PathBuf,
    progress: Arc<RunProgress>,
    thread: Option<JoinHandle<Result<Recording, EngineError>>>,
}

impl Recorder {
    /// Starts recording `scene` of `volume` as `t` asks; `wake` is called when it ends. The
    /// output is checked (its format, the frame count) before the thread starts.
    pub fn start(
        scene: Scene,
        volume: Arc<Volume>,
        backend: BackendRequest,
        passes: PassBackends,
        dao_cache: DaoCache,
        t: &Turntable,
        wake: impl Fn() + Send + 'static,
    ) -> Result<Recorder, EngineError> {
        let view = View::from_scene(&scene, &volume);
        let path = CameraPath::Orbit { start: scene.camera, degrees: t.degrees, axis: OrbitAxis::Azimuth };
        path.validate(t.frames)?;
        view.validate()?;
        let (w, h) = (view.params.width, view.params.height);
        let writer = AnimWriter::create(&t.out, w, h, t.frames, t.fps)?;
        let progress = Arc::new(RunProgress::default());
        let p = progress.clone();
        let frames = t.frames;
        let thread = std::thread::spawn(move || {
            let r = (|| {
                let mut session =
                    Session::with_volume(SessionOptions { backend, passes, dao_cache }, volume.clone())?;
                let camera = |c: &ViewCamera| c.camera(&volume, w as f64 / h as f64);
                lumivol_engine::animate::record(&mut session, &view, &path, frames, &camera, writer, &*p)
            })();
            wake();
            r
        });
        Ok(Recorder { out: t.out.clone(), progress, thread: Some(thread) })
    }

    /// The movie being written.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// The stage (a pass's name, then `"frames"`) and its fraction done.
    pub fn stage(&self) -> (String, f64) {
        self.progress.stage()
    }

    /// Asks the recording to stop (between frames, or at a pass's next check); the partial
    /// movie is removed.
    pub fn cancel(&self) {
        self.progress.cancel();
    }

    /// The recording's end once it is there: what it did, or why it failed.
    pub fn poll(&mut self) -> Option<Result<Recording, EngineError>> {
        if !self.thread.as_ref()?.is_finished() {
            return None;
        }
        let joined = self.thread.take()?.join();
        Some(joined.unwrap_or_else(|_| Err(EngineError::Usage("the recording thread panicked".into()))))
    }

    /// Waits for the end (for tests and scripts).
    pub fn wait(mut self) -> Result<Recording, EngineError> {
        match self.thread.take() {
            Some(t) => {
                t.join().unwrap_or_else(|_| Err(EngineError::Usage("the recording thread panicked".into())))
            }
            None => Err(EngineError::Usage("the recording already ended".into())),
        }
    }
}
