//! The engine on the GPU (lavapipe under CI, where a missing adapter fails instead of
//! skipping): the same invalidation as on the CPU, the passes on the GPU when asked, and the
//! GPU session's picture close to the CPU session's.

use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Mode, Shading};
use lumivol_core::Volume;
use lumivol_engine::{BackendRequest, DaoCache, Device, PassBackends, Session, SessionOptions, View};
use std::sync::Arc;

mod common;
use common::volume;

fn view(vol: &Volume, shading: Shading, azimuth: f64) -> View {
    View { camera: common::camera(vol, azimuth), ..common::view(vol, shading, Mode::Dvr, 4, 32) }
}

/// A session on `backend` with the passes on `passes`, or `None` (SKIPPED) without an adapter
/// outside CI.
fn session(
    vol: &Arc<Volume>,
    backend: BackendRequest,
    passes: BackendRequest,
    test: &str,
) -> Option<Session> {
    let options = SessionOptions {
        backend,
        passes: PassBackends { lao: passes, glp: passes },
        dao_cache: DaoCache::Off,
    };
    match Session::with_volume(options, vol.clone()) {
        Ok(s) => Some(s),
        Err(e) if e.to_string().contains("no GPU adapter") => {
            assert!(std::env::var_os("CI").is_none(), "{test}: no GPU adapter under CI ({e})");
            eprintln!("SKIPPED (no GPU adapter) {test}: {e}");
            None
        }
        Err(e) => panic!("{test}: {e}"),
    }
}

/// On the GPU, with the passes on the GPU: a camera move runs no pass and uploads nothing
/// again; a light change reruns the light volume only.
#[test]
fn gpu_sessions_invalidate_as_cpu_ones_do() {
    let vol = volume();
    let Some(mut s) = session(&vol, BackendRequest::Gpu, BackendRequest::Gpu, "gpu invalidation") else {
        return;
    };
    let mut v = view(&vol, Shading::Glp, 30.0);
    s.render(&v, &NoProgress).unwrap();
    assert_eq!(s.device(), Some(Device::Gpu));
    assert!(s.runs().iter().all(|r| r.device == Device::Gpu && !r.cached), "{:?}", s.runs());
    // The frames' own read-backs aside.
    let counters = |s: &Session| lumivol_engine::Counters { gpu_bytes_read_back: 0, ..s.counters() };
    let a = counters(&s);
    assert_eq!((a.lao, a.glp_light, a.illum_uploads, a.gpu_volume_uploads), (1, 1, 1, 1));
    v.camera = view(&vol, Shading::Glp, 120.0).camera;
    s.render(&v, &NoProgress).unwrap();
    assert_eq!(counters(&s), a);
    v.illum.glp.lights = vec![lumivol_core::illum::glp::GlpLight::directional([1.0, 0.0, 0.0])];
    s.render(&v, &NoProgress).unwrap();
    let b = s.counters();
    assert_eq!((b.lao, b.glp_light, b.illum_uploads), (1, 2, 2));
}

/// The GPU session's pictures against the CPU session's: the same LAO volume (computed on the
/// CPU for both), drawn by the two ray casters from the same gradients. Measured 112.7 dB
/// (none), 112.9 (LAO), 118.3 (LAO × diffuse) on lavapipe; held to 90 dB, far above what the
/// engine handing the GPU a wrong τ or volume would give.
#[test]
fn gpu_and_cpu_sessions_draw_the_same_scene() {
    let vol = volume();
    let Some(mut g) = session(&vol, BackendRequest::Gpu, BackendRequest::Cpu, "gpu vs cpu session") else {
        return;
    };
    let mut c = session(&vol, BackendRequest::Cpu, BackendRequest::Cpu, "cpu session").unwrap();
    for shading in [Shading::None, Shading::Lao, Shading::LaoDiffuse] {
        let v = view(&vol, shading, 30.0);
        let (a, b) = (c.render(&v, &NoProgress).unwrap(), g.render(&v, &NoProgress).unwrap());
        let rgb = |i: &lumivol_core::render::Image| lumivol_core::metrics::Rgb {
            width: i.width,
            height: i.height,
            pixels: i.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        };
        let psnr = lumivol_core::metrics::compare(&rgb(&b), &rgb(&a)).unwrap().psnr;
        println!("{shading:?}: GPU vs CPU session {psnr:.1} dB");
        assert!(psnr >= 90.0, "{shading:?}: {psnr:.1} dB");
    }
}

/// One device under the renderer and every pass: the volume is uploaded once, and a frame
/// after a GPU pass reads back exactly what a Phong frame does (the frame itself): the
/// illumination volumes (LAO, GLP's light, "global + ambient" put together on the device)
/// never leave the GPU.
#[test]
fn gpu_passes_hand_their_volumes_to_the_renderer_on_the_device() {
    let vol = volume();
    let Some(mut s) = session(&vol, BackendRequest::Gpu, BackendRequest::Gpu, "gpu read-backs") else {
        return;
    };
    let bytes = |s: &Session| s.counters().gpu_bytes_read_back;
    let b0 = bytes(&s);
    s.render(&view(&vol, Shading::Phong, 30.0), &NoProgress).unwrap();
    let frame = bytes(&s) - b0;
    assert!(frame > 0);
    for shading in [Shading::Lao, Shading::LaoPhong, Shading::Glp] {
        let b = bytes(&s);
        s.render(&view(&vol, shading, 30.0), &NoProgress).unwrap();
        assert_eq!(bytes(&s) - b, frame, "{shading:?}: the illumination was read back");
        assert!(s.runs().iter().all(|r| r.device == Device::Gpu), "{shading:?}: {:?}", s.runs());
    }
    let c = s.counters();
    assert_eq!((c.gpu_volume_uploads, c.lao, c.glp_light), (1, 1, 1), "{c:?}");
}
