//! Opening volumes and scenes, on a background thread so that the window never freezes.

use crate::ViewerError;
use lumivol_core::phantom::Builtin;
use lumivol_core::presets;
use lumivol_core::scene::{Scene, SceneInput};
use lumivol_core::{TransferFunction, Volume};
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What to open.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A volume file or DICOM directory (any format `lumivol_io::load` reads).
    File(PathBuf),
    /// A built-in volume (`lumivol_core::phantom`): name and edge length.
    Builtin {
        /// `shepp-logan`, `marschner-lobb` or `ao-scene`.
        name: String,
        /// Edge length in voxels.
        size: usize,
    },
    /// A scene file: its volume, τ, camera and technique.
    Scene(PathBuf),
}

impl Source {
    /// A short description for the status line.
    pub fn describe(&self) -> String {
        match self {
            Source::File(p) => p.display().to_string(),
            Source::Builtin { name, size } => format!("built-in {name} {size}³"),
            Source::Scene(p) => format!("scene {}", p.display()),
        }
    }
}

/// An opened source.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The volume.
    pub volume: Arc<Volume>,
    /// Where it came from, as a scene records it.
    pub input: SceneInput,
    /// τ to start with: the scene's, the built-in's own preset, else `auto` from the histogram.
    pub tf: TransferFunction,
    /// The scene, when a scene was opened.
    pub scene: Option<Scene>,
}

/// The volume a scene input names.
pub fn load_input(input: &SceneInput) -> Result<Volume, ViewerError> {
    match input {
        SceneInput::File { path } => Ok(lumivol_io::load(path, &lumivol_io::ReadOptions::default())?),
        SceneInput::Builtin { name, size } => {
            let b = Builtin::parse(name).ok_or_else(|| {
                ViewerError::Core(lumivol_core::CoreError::InvalidParameter(format!(
                    "unknown built-in volume {name:?} (choose from {})",
                    Builtin::NAMES.join(", ")
                )))
            })?;
            Ok(b.generate(*size)?)
        }
    }
}

/// The transfer function a freshly opened volume starts with: the built-in ao-scene's own
/// preset, else `auto` (from the histogram).
pub fn default_tf(input: &SceneInput, volume: &Volume) -> TransferFunction {
    let hist = volume.histogram(256);
    let name = match input {
        SceneInput::Builtin { name, .. } if name == "ao-scene" => "ao-scene",
        _ => "auto",
    };
    presets::preset(name, &hist).unwrap_or_else(|| presets::auto(&hist))
}

/// Opens `source` now, on the calling thread.
pub fn load_now(source: &Source) -> Result<Loaded, ViewerError> {
    match source {
        Source::File(p) => {
            let input = SceneInput::File { path: p.clone() };
            let volume = load_input(&input)?;
            let tf = default_tf(&input, &volume);
            Ok(Loaded { volume: Arc::new(volume), input, tf, scene: None })
        }
        Source::Builtin { name, size } => {
            let input = SceneInput::Builtin { name: name.clone(), size: *size };
            let volume = load_input(&input)?;
            let tf = default_tf(&input, &volume);
            Ok(Loaded { volume: Arc::new(volume), input, tf, scene: None })
        }
        Source::Scene(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| ViewerError::File(p.clone(), e))?;
            let scene = Scene::from_json_str(&text).map_err(|e| ViewerError::Scene(p.clone(), e))?;
            let dir = p.parent().map(PathBuf::from).unwrap_or_default();
            let input = scene.input.resolve(&dir);
            let volume = load_input(&input)?;
            Ok(Loaded {
                volume: Arc::new(volume),
                input,
                tf: scene.transfer_function.clone(),
                scene: Some(scene),
            })
        }
    }
}

/// A source being opened on a background thread.
pub struct Loader {
    rx: Receiver<Result<Loaded, String>>,
    /// What is being opened.
    pub what: String,
    /// Since when.
    pub started: Instant,
}

impl Loader {
    /// Starts opening `source`; `wake` is called when it is done.
    pub fn start(source: Source, wake: impl Fn() + Send + 'static) -> Loader {
        let (tx, rx) = mpsc::channel();
        let what = source.describe();
        let spawned = std::thread::Builder::new().name("lumivol-load".into()).spawn(move || {
            let _ = tx.send(load_now(&source).map_err(|e| e.to_string()));
            wake();
        });
        let (tx2, rx2) = mpsc::channel();
        let rx = match spawned {
            Ok(_) => rx,
            Err(e) => {
                let _ = tx2.send(Err(format!("cannot start a loading thread: {e}")));
                rx2
            }
        };
        Loader { rx, what, started: Instant::now() }
    }

    /// The result, once there is one.
    pub fn poll(&self) -> Option<Result<Loaded, String>> {
        self.rx.try_recv().ok()
    }

    /// Waits up to `timeout` for the result.
    pub fn wait(&self, timeout: Duration) -> Option<Result<Loaded, String>> {
        self.rx.recv_timeout(timeout).ok()
    }
}
