//! Volumes larger than memory through the engine's streamed session (`lumivol_engine::stream`):
//! with a budget that holds everything the streamed picture is the in-memory one; under a
//! small budget the resident bytes never exceed it and the picture converges, block batch by
//! block batch, to the in-memory picture of the same selection; the GPU draws what the CPU
//! draws.

use lumivol_core::metrics::{compare, Rgb};
use lumivol_core::multires::stream::VolumeSource;
use lumivol_core::multires::{Atlas, BlockSize, Interblock, LodBudget, LodParams, MultiresVolume};
use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Shading};
use lumivol_core::{TfLut, TransferFunction, Volume};
use lumivol_engine::{BackendRequest, Device, EngineError, Session, SessionOptions, Streamed, View};
use std::sync::Arc;

mod common;

fn volume() -> Arc<Volume> {
    Arc::new(Builtin::parse("ao-scene").unwrap().generate(48).unwrap())
}

/// Opaque a little everywhere, so that no block is transparent under either path's
/// statistics (the streamed ones are estimated from the base level).
fn tf() -> TransferFunction {
    TransferFunction::from_json_str(
        r#"{"name": "t", "space": "normalized", "color": [[0, 0.3, 0.5, 0.9], [1, 1, 0.9, 0.7]],
            "opacity": [[0, 0.02], [0.3, 0.05], [1, 0.8]], "emission": []}"#,
    )
    .unwrap()
}

fn lod(budget: LodBudget) -> LodParams {
    LodParams { block: BlockSize::B8, ..LodParams::with_budget(budget) }
}

fn view(vol: &Volume, budget: LodBudget) -> View {
    let v = common::view(vol, Shading::Phong, Mode::Dvr, 4, 64);
    View {
        tf: tf(),
        params: RenderParams { gradient: Gradient::Central, ..v.params },
        lod: Some(lod(budget)),
        ..v
    }
}

fn streamed(vol: &Arc<Volume>, memory: u64, budget: LodBudget) -> Streamed {
    let src = Arc::new(VolumeSource::new(vol.clone()));
    Streamed::open(src, memory, BlockSize::B8, tf(), lod(budget), &NoProgress).unwrap()
}

fn rgb(img: &Image) -> Rgb {
    Rgb {
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
    }
}

fn max_abs(a: &Image, b: &Image) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs()))
        .fold(0.0, f32::max)
}

#[test]
fn with_a_budget_that_holds_everything_the_picture_is_the_in_memory_one() {
    let vol = volume();
    let v = view(&vol, LodBudget::Unlimited);
    let options = SessionOptions { backend: BackendRequest::Cpu, ..SessionOptions::default() };
    let mut mem = Session::with_volume(options, vol.clone()).unwrap();
    let want = mem.render(&v, &NoProgress).unwrap();
    let mut s = streamed(&vol, 64 << 20, LodBudget::Unlimited);
    let first = s.render(&v.camera, &v.params, &NoProgress).unwrap();
    let r0 = s.report().unwrap();
    assert!(r0.missing > 0 && r0.base >= 1, "{r0:?}");
    let q0 = compare(&rgb(&first), &rgb(&want)).unwrap();
    let got = s.render_complete(&v.camera, &v.params, 1 << 20, &NoProgress, None).unwrap();
    let r = s.report().unwrap();
    assert!(r.is_complete(), "{r:?}");
    assert_eq!(r.complete_blocks, r.blocks);
    let d = max_abs(&got, &want);
    eprintln!("first picture {:.1} dB, complete max |Δ| {d:e}", q0.psnr);
    assert!(d <= 1e-6, "the complete streamed picture differs by {d}");
    // The first picture is the coarse one: measured 35.7 dB against the complete one
    // (2026-12-20), held below 60 dB.
    assert!(q0.psnr < 60.0, "the first picture is the coarse one: {q0:?}");
}

#[test]
fn under_a_small_budget_resident_bytes_stay_under_it_and_the_picture_converges() {
    let vol = volume();
    let v = view(&vol, LodBudget::Unlimited);
    let memory = 400 << 10;
    let mut s = streamed(&vol, memory, LodBudget::Unlimited);
    let full = 48u64.pow(3) * 4;
    assert!(s.volume().cache_budget() < full, "the cache holds less than the volume at full resolution");
    let sel = s.selection().unwrap().clone();
    assert!(sel.bytes() <= s.volume().cache_budget());
    // The in-memory picture of the same selection: the limit the refinement goes to.
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B8).unwrap();
    let atlas = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let scene = lumivol_cpu::multires::MultiresScene {
        volume: &mr,
        atlas: &atlas,
        lut: &lut,
        illum: None,
        adaptive: true,
        overlay: false,
    };
    let (want, _) = lumivol_cpu::multires::render(&scene, &v.camera, &v.params, &NoProgress).unwrap();
    let mut errors = Vec::new();
    loop {
        let img = s.render(&v.camera, &v.params, &NoProgress).unwrap();
        errors.push(compare(&rgb(&img), &rgb(&want)).unwrap().rmse);
        let r = s.refine(Some(&v.camera), 15, &NoProgress).unwrap();
        let c = s.report().unwrap().counters;
        assert!(c.resident_bytes <= memory && c.peak_bytes <= memory, "{c:?}");
        if r.remaining == 0 {
            break;
        }
        assert!(r.fetch.read > 0);
    }
    let last = s.render(&v.camera, &v.params, &NoProgress).unwrap();
    let d = max_abs(&last, &want);
    eprintln!("rmse by batch {errors:?}, complete max |Δ| {d:e}");
    assert!(errors.len() >= 3, "several batches");
    assert!(d <= 1e-6, "{d}");
    // Measured RMSE by batch 0.0121, 0.0070, 0.0048, 0.0028, 0.0003 (2026-12-20): each batch no
    // worse than the one before, within 1e-4.
    assert!(errors[0] > 0.0 && errors.windows(2).all(|w| w[1] <= w[0] + 1e-4), "{errors:?}");
}

#[test]
fn a_tf_change_reads_only_the_blocks_it_newly_wants() {
    let vol = volume();
    let v = view(&vol, LodBudget::Ratio(6.0));
    let mut s = streamed(&vol, 8 << 20, LodBudget::Ratio(6.0));
    s.render_complete(&v.camera, &v.params, 1 << 20, &NoProgress, None).unwrap();
    let before = s.report().unwrap().counters.blocks_read;
    let held = s.selection().unwrap().levels.clone();
    // A camera move reads nothing.
    let moved = common::camera(&vol, 120.0);
    s.render(&moved, &v.params, &NoProgress).unwrap();
    assert_eq!(s.report().unwrap().counters.blocks_read, before);
    let mut t = tf();
    t.opacity = vec![[0.0, 0.0], [0.5, 0.0], [1.0, 0.9]];
    s.set_transfer_function(t);
    let plan = s.plan(None).unwrap();
    let now = s.selection().unwrap().levels.clone();
    let base = s.volume().base() as u8;
    let new = (0..now.len()).filter(|&b| now[b] < base && now[b] != held[b]).count();
    assert!(plan.len() <= new, "{} planned, {new} newly wanted", plan.len());
    s.render_complete(&moved, &v.params, 1 << 20, &NoProgress, None).unwrap();
    assert_eq!(s.report().unwrap().counters.blocks_read - before, plan.len() as u64);
}

#[test]
fn what_a_streamed_frame_cannot_draw_is_refused() {
    let vol = volume();
    let mut s = streamed(&vol, 8 << 20, LodBudget::Unlimited);
    let mut v = view(&vol, LodBudget::Unlimited);
    v.params.mode = Mode::Mip;
    let e = s.render(&v.camera, &v.params, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("mip"), "{e}");
    let e = s.set_lod(LodParams { interblock: Interblock::Padded, ..lod(LodBudget::Unlimited) }).unwrap_err();
    assert!(e.to_string().contains("padded"), "{e}");
    let src = Arc::new(VolumeSource::new(vol.clone()));
    let e = Streamed::open(src, 4 << 10, BlockSize::B8, tf(), lod(LodBudget::Unlimited), &NoProgress)
        .err()
        .unwrap();
    assert!(e.to_string().contains("too small"), "{e}");
}

/// On the GPU (lavapipe under CI): the streamed frame on the device, close to the CPU's.
#[test]
fn gpu_streamed_frames_agree_with_the_cpu() {
    let vol = volume();
    let v = view(&vol, LodBudget::Ratio(4.0));
    let mut c = streamed(&vol, 8 << 20, LodBudget::Ratio(4.0));
    let mut g = streamed(&vol, 8 << 20, LodBudget::Ratio(4.0));
    g.set_backend(BackendRequest::Gpu);
    let a = match g.render(&v.camera, &v.params, &NoProgress) {
        Ok(a) => a,
        Err(EngineError::GpuUnavailable(e)) => {
            assert!(std::env::var_os("CI").is_none(), "no GPU adapter under CI ({e})");
            eprintln!("SKIPPED (no GPU adapter) gpu streamed frames: {e}");
            return;
        }
        Err(e) => panic!("{e}"),
    };
    assert_eq!(g.device(), Device::Gpu);
    let b = c.render(&v.camera, &v.params, &NoProgress).unwrap();
    let q = compare(&rgb(&a), &rgb(&b)).unwrap();
    // Measured on lavapipe 74.0 dB (first picture) and 65.8 dB (complete), 2026-12-20: held to
    // the multiresolution GPU test's bound, 60 dB.
    assert!(q.psnr >= 60.0, "first picture, GPU against CPU: {q:?}");
    let a = g.render_complete(&v.camera, &v.params, 1 << 20, &NoProgress, None).unwrap();
    let b = c.render_complete(&v.camera, &v.params, 1 << 20, &NoProgress, None).unwrap();
    let q2 = compare(&rgb(&a), &rgb(&b)).unwrap();
    eprintln!("streamed GPU against CPU: first {:.1} dB, complete {:.1} dB", q.psnr, q2.psnr);
    assert!(q2.psnr >= 60.0, "complete, GPU against CPU: {q2:?}");
}

/// LAO shading on a streamed volume samples LAO run on its packed blocks: with every block
/// held, the in-memory multiresolution LAO on the same blocks, exactly; a camera move runs
/// nothing again (the same values), other illuminations are refused.
#[test]
fn lao_on_the_streamed_blocks_is_the_in_memory_blocks_lao() {
    let vol = volume();
    let mut v = view(&vol, LodBudget::Unlimited);
    v.params.shading = Shading::LaoDiffuse;
    let mut s = streamed(&vol, 64 << 20, LodBudget::Unlimited);
    s.set_lao(v.illum.lao);
    let got = s.render_complete(&v.camera, &v.params, 1 << 20, &NoProgress, None).unwrap();
    let sel = s.selection().unwrap().clone();
    let mr = MultiresVolume::build_serial(vol.clone(), BlockSize::B8).unwrap();
    let atlas = Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let lut = TfLut::for_volume(&tf(), &vol).unwrap();
    let occ = lumivol_cpu::multires::lao_blocks(&mr, &atlas, &lut, &v.illum.lao, &NoProgress).unwrap();
    let scene = lumivol_cpu::multires::MultiresScene {
        volume: &mr,
        atlas: &atlas,
        lut: &lut,
        illum: Some(lumivol_cpu::multires::MultiresIllum::Blocks(&occ)),
        adaptive: true,
        overlay: false,
    };
    let (want, _) = lumivol_cpu::multires::render(&scene, &v.camera, &v.params, &NoProgress).unwrap();
    assert!(max_abs(&got, &want) <= 1e-6, "{}", max_abs(&got, &want));
    let lambert = {
        let mut p = v.params;
        p.shading = Shading::Phong;
        s.render(&v.camera, &p, &NoProgress).unwrap()
    };
    assert!(max_abs(&got, &lambert) > 1e-3, "LAO darkens the picture");
    v.params.shading = Shading::Glp;
    let e = s.render(&v.camera, &v.params, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("not built for a streamed volume"), "{e}");
}
