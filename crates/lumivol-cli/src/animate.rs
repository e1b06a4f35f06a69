//! `lumivol animate`: a turntable or a flight through key-framed scenes, recorded by the
//! engine ([`lumivol_engine::animate::record`]) through one session, so the illumination
//! passes run once (they never depend on the camera) and every frame is the picture
//! `lumivol render` gives for its camera.

use crate::args::{AnimateArgs, RenderArgs, ShadingFlag};
use crate::out::outln;
use anyhow::{bail, Context, Result};
use lumivol_core::animation::{CameraPath, OrbitAxis};
use lumivol_core::scene::{Scene, ViewCamera};
use lumivol_core::Volume;
use lumivol_engine::animate::record;
use lumivol_engine::{Session, SessionOptions, View};
use lumivol_io::anim::{AnimFormat, AnimWriter};
use std::path::PathBuf;
use std::sync::Arc;

/// Where the first frame comes from: the flags (cameras as `lumivol render`'s flags make
/// them, `--roll` included) or scene files (as `lumivol render --scene` makes them).
enum Base<'a> {
    Flags(&'a RenderArgs),
    Scene,
}

impl Base<'_> {
    /// The session's backends: the flags' own, or a scene's (as `lumivol render --scene`).
    fn session_options(&self, r: &RenderArgs) -> SessionOptions {
        match self {
            Base::Flags(a) => crate::flags::session(a),
            Base::Scene => crate::scene::session_options(r),
        }
    }

    fn camera(&self, c: &ViewCamera, vol: &Volume, w: usize, h: usize) -> lumivol_core::camera::Camera {
        match self {
            Base::Flags(a) => crate::flags::camera_with_orbit(a, &c.orbit, vol, w, h),
            Base::Scene => c.camera(vol, w as f64 / h as f64),
        }
    }
}

/// Runs the command; `out_given`: whether `--out` was on the command line.
pub fn run(a: &AnimateArgs, out_given: bool) -> Result<()> {
    let r = &a.render;
    if r.repeat != 1 {
        bail!("--repeat does not go with animate (--frames sets how many frames)");
    }
    if r.beside.is_some() {
        bail!("--beside does not go with animate");
    }
    if r.shading == ShadingFlag::Reference {
        bail!(
            "--shading reference does not go with animate: render the Monte Carlo reference frame by frame"
        );
    }
    let out = if out_given { r.out.clone() } else { PathBuf::from("lumivol.gif") };
    AnimFormat::of(&out)?;
    if let Some(n) = r.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }

    let (vol, view, path, base) = if !a.keys.is_empty() {
        let (vol, view, keys) = from_keys(&a.keys)?;
        (vol, view, CameraPath::Keys(keys), Base::Scene)
    } else if let Some(scene) = &r.scene {
        let s = crate::scene::read(scene)?;
        let vol = crate::scene::load_volume(&s, scene)?;
        let view = View::from_scene(&s, &vol);
        (vol, view, CameraPath::Orbit { start: s.camera, degrees: a.orbit, axis: axis(a) }, Base::Scene)
    } else {
        crate::flags::check_applies(r)?;
        crate::flags::size(&r.size)?;
        let vol = Arc::new(crate::input::load(&r.input)?);
        let tf = crate::input::transfer_function(&r.tf, &r.input, &vol)?;
        let view = crate::flags::view(r, &vol, tf)?;
        let start = ViewCamera { orbit: crate::flags::orbit(r), ..ViewCamera::default() };
        (vol, view, CameraPath::Orbit { start, degrees: a.orbit, axis: axis(a) }, Base::Flags(r))
    };
    // Checked before the writer is made, for the path's own message (`record` checks again).
    path.validate(a.frames)?;
    view.validate()?;
    let (w, h) = (view.params.width, view.params.height);
    let mut session = Session::with_volume(base.session_options(r), vol.clone())?;
    let writer = AnimWriter::create(&out, w, h, a.frames, a.fps)?;
    let camera = |c: &ViewCamera| base.camera(c, &vol, w, h);
    let rec = record(&mut session, &view, &path, a.frames, &camera, writer, &crate::progress::Bar::new())?;
    let (frame_ms, runs) = (&rec.frame_ms, &rec.passes);
    let mean = frame_ms.iter().sum::<f64>() / frame_ms.len() as f64;
    if r.timings {
        let line = serde_json::json!({
            "out": out.display().to_string(),
            "frames": a.frames,
            "size": [w, h],
            "renderer": session.renderer_name(),
            "passes": runs.iter().map(|p| serde_json::json!({"pass": p.kind.name(), "ms": p.ms, "cached": p.cached})).collect::<Vec<_>>(),
            "passes_during_frames": rec.passes_during_frames,
            "prepare_ms": rec.prepare_ms,
            "frame_ms": frame_ms,
            "frame_mean_ms": mean,
            "frames_per_s": a.frames as f64 / rec.frames_s,
        });
        outln!("{line}");
    } else {
        let passes: Vec<String> = runs.iter().map(|p| format!("{} {:.0} ms", p.kind.name(), p.ms)).collect();
        let once = if passes.is_empty() { String::new() } else { format!("; once: {}", passes.join(", ")) };
        eprintln!(
            "wrote {} ({} frames, {w}x{h}, {:.1} frames/s, {:.0} ms a frame, {}{once})",
            out.display(),
            a.frames,
            a.frames as f64 / rec.frames_s,
            mean,
            session.renderer_name()
        );
    }
    Ok(())
}

fn axis(a: &AnimateArgs) -> OrbitAxis {
    if a.orbit_axis == "elevation" {
        OrbitAxis::Elevation
    } else {
        OrbitAxis::Azimuth
    }
}

/// The key scenes' cameras, and the volume and view of the first; every key must be the
/// first but for its camera (the passes are computed once, for the first).
fn from_keys(keys: &[PathBuf]) -> Result<(Arc<Volume>, View, Vec<ViewCamera>)> {
    let scenes: Vec<Scene> = keys.iter().map(|k| crate::scene::read(k)).collect::<Result<_>>()?;
    let first = &scenes[0];
    for (s, k) in scenes.iter().zip(keys).skip(1) {
        if (Scene { camera: first.camera, ..s.clone() }) != *first {
            bail!(
                "{}: a key frame may change only the camera, but this one differs from {} in more \
                 (volume, τ, shading, size or parameters)",
                k.display(),
                keys[0].display()
            );
        }
    }
    let vol = crate::scene::load_volume(first, &keys[0])?;
    let view = View::from_scene(first, &vol);
    Ok((vol, view, scenes.iter().map(|s| s.camera).collect()))
}
