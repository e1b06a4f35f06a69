//! Multiresolution views through the session: the blocked volume is built once per block
//! size, a camera move reselects nothing, a τ or budget change reselects once and repacks only
//! the blocks whose level changed, an unlimited budget renders the full-resolution picture, and
//! on the GPU an update uploads only what it repacked.

use lumivol_core::metrics::{compare, Rgb};
use lumivol_core::multires::{BlockSize, LodBudget, LodParams};
use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Shading};
use lumivol_core::Volume;
use lumivol_engine::{BackendRequest, DaoCache, Device, PassBackends, Session, SessionOptions, View};
use std::sync::Arc;

mod common;

fn volume() -> Arc<Volume> {
    Arc::new(Builtin::parse("ao-scene").unwrap().generate(48).unwrap())
}

fn session(vol: &Arc<Volume>, backend: BackendRequest) -> Result<Session, lumivol_engine::EngineError> {
    let options = SessionOptions {
        backend,
        passes: PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu },
        dao_cache: DaoCache::Off,
    };
    Session::with_volume(options, vol.clone())
}

/// A Phong view with central-difference gradients (a multiresolution frame's) at `lod`.
fn view(vol: &Volume, lod: Option<LodParams>) -> View {
    let v = common::view(vol, Shading::Phong, Mode::Dvr, 4, 64);
    View { params: RenderParams { gradient: Gradient::Central, ..v.params }, lod, ..v }
}

fn lod(budget: LodBudget) -> Option<LodParams> {
    Some(LodParams { block: BlockSize::B8, ..LodParams::with_budget(budget) })
}

fn rgb(img: &Image) -> Rgb {
    Rgb {
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
    }
}

#[test]
fn camera_tf_and_budget_changes_reselect_only_what_they_must() {
    let vol = volume();
    let mut s = session(&vol, BackendRequest::Cpu).unwrap();
    let mut v = view(&vol, lod(LodBudget::Ratio(4.0)));
    s.render(&v, &NoProgress).unwrap();
    let c = s.counters();
    assert_eq!((c.multires_builds, c.lod_selections), (1, 1));
    let blocks = 6u64 * 6 * 6;
    assert_eq!(c.lod_blocks_repacked, blocks, "the first pack writes every block");
    // A camera move: nothing.
    v.camera = common::camera(&vol, 100.0);
    s.render(&v, &NoProgress).unwrap();
    assert_eq!(s.counters(), c);
    // A budget change: one selection, only the blocks whose level changed written.
    let before = s.lod_report().unwrap().selection;
    v.lod = lod(LodBudget::Ratio(8.0));
    s.render(&v, &NoProgress).unwrap();
    let report = s.lod_report().unwrap();
    let changed = before.levels.iter().zip(&report.selection.levels).filter(|(a, b)| a != b).count() as u64;
    let d = s.counters();
    assert_eq!((d.multires_builds, d.lod_selections), (1, 2));
    assert!(changed > 0 && changed < blocks, "{changed}");
    assert_eq!(d.lod_blocks_repacked - c.lod_blocks_repacked, changed);
    assert_eq!(report.update.repacked as u64, changed);
    assert!(report.ratio() >= 8.0 && report.selection.bytes() <= report.full_samples * 4 / 8);
    // A τ change: one more selection; no pass ran for any of it (Phong).
    v.tf = common::tf(0.3);
    s.render(&v, &NoProgress).unwrap();
    let e = s.counters();
    assert_eq!((e.multires_builds, e.lod_selections, e.passes()), (1, 3, 0));
    // Another block size builds its blocked volume once.
    v.lod = Some(LodParams { block: BlockSize::B16, ..v.lod.unwrap() });
    s.render(&v, &NoProgress).unwrap();
    s.render(&View { camera: common::camera(&vol, 10.0), ..v.clone() }, &NoProgress).unwrap();
    assert_eq!(s.counters().multires_builds, 2);
}

#[test]
fn an_unlimited_budget_renders_what_full_resolution_renders() {
    let vol = volume();
    let mut s = session(&vol, BackendRequest::Cpu).unwrap();
    let full = s.render(&view(&vol, None), &NoProgress).unwrap();
    let lod = s.render(&view(&vol, lod(LodBudget::Unlimited)), &NoProgress).unwrap();
    let c = compare(&rgb(&lod), &rgb(&full)).unwrap();
    // Equal up to rounding of the sample positions (isolated pixels where a thin wall is met at
    // a grazing angle): measured 114.7 dB (2026-12-20), held to 95 dB.
    assert!(c.psnr > 95.0, "{c:?}");
    // And a reduction stays close.
    let at8 = s.render(&view(&vol, self::lod(LodBudget::Ratio(8.0))), &NoProgress).unwrap();
    let c8 = compare(&rgb(&at8), &rgb(&full)).unwrap();
    eprintln!("unlimited budget {:.1} dB, 8:1 {:.1} dB against full resolution", c.psnr, c8.psnr);
    // Measured 30.6 dB at 8:1, held to 27 dB.
    assert!(c8.psnr > 27.0 && c8.psnr < c.psnr, "{c8:?}");
    // LAO shading samples the full-resolution pass's volume.
    let mut v = view(&vol, self::lod(LodBudget::Ratio(8.0)));
    v.params.shading = Shading::LaoDiffuse;
    s.render(&v, &NoProgress).unwrap();
    assert_eq!(s.counters().lao, 1);
}

#[test]
fn bad_budgets_are_refused_before_any_work() {
    let vol = volume();
    let mut s = session(&vol, BackendRequest::Cpu).unwrap();
    let v = view(&vol, lod(LodBudget::Ratio(0.5)));
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("ratio"), "{e}");
    assert_eq!(s.counters().multires_builds, 0);
    let v = view(&vol, lod(LodBudget::Bytes(100)));
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("coarsest level"), "{e}");
}

/// On the GPU (lavapipe under CI): the multiresolution frame on the device, close to the CPU's,
/// and a budget change uploads only the ranges it repacked.
#[test]
fn gpu_multiresolution_frames_upload_only_what_changed() {
    let vol = volume();
    let mut g = match session(&vol, BackendRequest::Gpu) {
        Ok(s) => s,
        Err(e) if e.to_string().contains("no GPU adapter") => {
            assert!(std::env::var_os("CI").is_none(), "no GPU adapter under CI ({e})");
            eprintln!("SKIPPED (no GPU adapter) gpu multiresolution: {e}");
            return;
        }
        Err(e) => panic!("{e}"),
    };
    let mut c = session(&vol, BackendRequest::Cpu).unwrap();
    let mut v = view(&vol, lod(LodBudget::Ratio(4.0)));
    let a = g.render(&v, &NoProgress).unwrap();
    assert_eq!(g.device(), Some(Device::Gpu), "{:?}", g.backend_reason());
    let b = c.render(&v, &NoProgress).unwrap();
    let q = compare(&rgb(&a), &rgb(&b)).unwrap();
    eprintln!("multiresolution 4:1, GPU against CPU: {:.1} dB", q.psnr);
    // Measured on lavapipe 66.5 dB (4:1) and 72.6 dB (6:1, after the update), 2026-12-20: held
    // to 60 dB.
    assert!(q.psnr >= 60.0, "GPU against CPU: {q:?}");
    let first = g.counters().lod_atlas_bytes_uploaded;
    assert!(first > 0);
    v.lod = lod(LodBudget::Ratio(6.0));
    let a = g.render(&v, &NoProgress).unwrap();
    let up = g.lod_report().unwrap().update;
    let written: u64 = up.ranges.iter().map(|(s, e)| (e - s) as u64 * 4).sum();
    assert!(!up.full && up.repacked > 0);
    assert_eq!(g.counters().lod_atlas_bytes_uploaded - first, written);
    assert!(written < first / 2, "{written} of {first}");
    let b = c.render(&v, &NoProgress).unwrap();
    let q = compare(&rgb(&a), &rgb(&b)).unwrap();
    eprintln!("multiresolution 6:1 after the update, GPU against CPU: {:.1} dB", q.psnr);
    assert!(q.psnr >= 60.0, "after the update: {q:?}");
    // The level overlay is drawn on the CPU only: an explicit GPU session refuses it clearly
    // instead of drawing the frame without it.
    v.lod = v.lod.map(|l| LodParams { overlay: true, ..l });
    let e = g.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("overlay"), "{e}");
    // So is LAO on the blocks.
    v.lod = v.lod.map(|l| LodParams {
        overlay: false,
        illumination: lumivol_core::multires::LodIllum::Blocks,
        ..l
    });
    v.params.shading = Shading::LaoDiffuse;
    let e = g.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("--lod-illum full"), "{e}");
}

/// `LodIllum::Blocks`: a multiresolution LAO frame samples LAO run on its blocks instead of a
/// full-resolution pass; a camera move reruns nothing, a budget change that changes levels
/// runs it again, and the picture stays close to the one lit by the full-resolution pass.
#[test]
fn lao_on_the_blocks_lights_a_multiresolution_frame() {
    use lumivol_core::multires::LodIllum;
    let vol = volume();
    let mut s = session(&vol, BackendRequest::Cpu).unwrap();
    let mut v = view(&vol, lod(LodBudget::Ratio(4.0)));
    v.params.shading = Shading::LaoDiffuse;
    let lit_full = s.render(&v, &NoProgress).unwrap();
    assert_eq!((s.counters().lao, s.counters().lod_block_passes), (1, 0));
    v.lod = v.lod.map(|l| LodParams { illumination: LodIllum::Blocks, ..l });
    let lit_blocks = s.render(&v, &NoProgress).unwrap();
    let c = s.counters();
    assert_eq!((c.lao, c.lod_block_passes), (2, 1), "one pass on the blocks, no full one");
    // The same selection either way (where the pass runs does not reselect).
    assert_eq!(c.lod_selections, 1);
    let q = compare(&rgb(&lit_blocks), &rgb(&lit_full)).unwrap();
    // Two estimates of the same occlusion (the blocks' at their levels): close, not equal
    // (measured 47.0 dB at 4:1 on this scene, 2026-12-20; held to 42 dB, and below 200 dB: not
    // the same picture).
    eprintln!("LAO on the blocks against the full-resolution pass, 4:1: {:.1} dB", q.psnr);
    assert!(q.psnr > 42.0 && q.psnr < 200.0, "{q:?}");
    // A camera move: nothing runs.
    s.render(&View { camera: common::camera(&vol, 100.0), ..v.clone() }, &NoProgress).unwrap();
    assert_eq!(s.counters(), c);
    // A budget change: the levels change, the pass on the blocks runs again.
    v.lod = v.lod.map(|l| LodParams { budget: LodBudget::Ratio(8.0), ..l });
    s.render(&v, &NoProgress).unwrap();
    assert_eq!(s.counters().lod_block_passes, 2);
    // A shading that does not sample one channel on blocks is refused with the way out.
    v.params.shading = Shading::Glp;
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("--lod-illum full"), "{e}");
}
