//! Clipping in the session (issue #20): a clip change reruns exactly the passes the shading
//! samples (each depends on the clip), a camera move under a clip runs none, going back to the
//! unclipped view finds its volumes kept; the clipped frame differs; a clip with a level of
//! detail is refused clearly.

use lumivol_core::clip::Clip;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Mode, Shading};
use lumivol_core::Volume;
use lumivol_engine::{BackendRequest, Counters, DaoCache, PassBackends, Session, SessionOptions, View};
use std::sync::Arc;

mod common;
use common::{camera, volume};

fn view(vol: &Volume, shading: Shading, mode: Mode) -> View {
    common::view(vol, shading, mode, 6, 40)
}

fn cpu_session(vol: &Arc<Volume>) -> Session {
    let options = SessionOptions {
        backend: BackendRequest::Cpu,
        passes: PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu },
        dao_cache: DaoCache::Off,
    };
    Session::with_volume(options, vol.clone()).unwrap()
}

fn after(s: &mut Session, v: &View) -> (Counters, Vec<[f32; 4]>) {
    let img = s.render(v, &NoProgress).unwrap();
    (s.counters(), img.pixels)
}

/// A plane through the ao-scene (24³, unit spacing: x ≤ 11).
fn cut() -> Clip {
    Clip::new(&[[1.0, 0.0, 0.0, 11.0]], None).unwrap()
}

#[test]
fn a_clip_change_reruns_the_passes_and_a_camera_move_does_not() {
    let vol = volume();
    for (shading, mode) in [
        (Shading::Lao, Mode::Dvr),
        (Shading::Glp, Mode::Dvr),
        (Shading::Dao, Mode::Dvr),
        (Shading::Vicinity, Mode::Iso),
        (Shading::Phong, Mode::Dvr),
    ] {
        let mut s = cpu_session(&vol);
        let mut v = view(&vol, shading, mode);
        let (first, whole) = after(&mut s, &v);
        let n = v.passes().len() as u64;
        // Clipping: every pass the shading samples runs again, once.
        v.params.clip = cut();
        let (clipped, cut_px) = after(&mut s, &v);
        assert_eq!(clipped.passes(), first.passes() + n, "{shading:?}: {clipped:?}");
        assert!(
            whole.iter().zip(&cut_px).any(|(a, b)| (0..3).any(|c| (a[c] - b[c]).abs() > 0.05)),
            "{shading:?}: the clip does not change the frame"
        );
        // A camera move under the clip: none.
        v.camera = camera(&vol, 120.0);
        let (moved, _) = after(&mut s, &v);
        assert_eq!(moved.passes(), clipped.passes(), "{shading:?}");
        // Back to no clip: the kept volumes (two per pass are kept); a new plane: each once.
        v.params.clip = Clip::NONE;
        let (back, _) = after(&mut s, &v);
        assert_eq!(back.passes(), moved.passes(), "{shading:?}: the unclipped volumes were not kept");
        v.params.clip = Clip::new(&[[1.0, 0.0, 0.0, 14.0]], None).unwrap();
        let (other, _) = after(&mut s, &v);
        assert_eq!(other.passes(), back.passes() + n, "{shading:?}");
        println!(
            "{shading:?}: passes {} → clip {} → camera {} → no clip {} → new plane {}",
            first.passes(),
            clipped.passes(),
            moved.passes(),
            back.passes(),
            other.passes()
        );
    }
}

#[test]
fn the_pass_keys_hold_the_clip_and_a_level_of_detail_refuses_it() {
    let vol = volume();
    let mut s = cpu_session(&vol);
    let mut v = view(&vol, Shading::Lao, Mode::Dvr);
    let plain = s.key(lumivol_engine::PassKind::Lao, &v).unwrap();
    v.params.clip = cut();
    let clipped = s.key(lumivol_engine::PassKind::Lao, &v).unwrap();
    assert_ne!(plain, clipped);
    assert_eq!(clipped.clip, Some(cut().key()));
    v.lod =
        Some(lumivol_core::multires::LodParams::with_budget(lumivol_core::multires::LodBudget::Ratio(4.0)));
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("clipping is not applied to multiresolution frames"), "{e}");
}
