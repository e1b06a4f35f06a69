//! Clipping (issue #20) on the GPU against the CPU: the ray caster with two oblique planes and
//! a crop box in every mode (`clip_segment` in ray.wgsl against `clip_segment_f32`), the LAO
//! shader against the CPU's clipped per-voxel formula, the GLP shader against the CPU's clipped
//! pass. Run on lavapipe; skips loudly without an adapter (fails under CI).

mod common;

use common::{diff, gpu_renderer};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::clip::Clip;
use lumivol_core::illum::glp::{GlpLight, GlpParams};
use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::illum::Resolution;
use lumivol_core::phantom;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::Volume;
use lumivol_cpu::CpuRenderer;
use lumivol_gpu::illum::glp::GpuGlpPass;
use lumivol_gpu::illum::lao::GpuLaoPass;
use std::sync::Arc;

fn tf() -> TransferFunction {
    TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: vec![[0.0, 0.0, 0.0, 0.0], [0.2, 0.9, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0]],
        opacity: vec![[0.0, 0.0], [0.1, 0.0], [0.2, 0.15], [0.35, 0.05], [1.0, 0.6]],
        emission: vec![],
    }
}

/// Two oblique planes through the phantom and a crop box, world millimetres (the phantom's box
/// is about [0, 63]³ at unit spacing).
fn clip() -> Clip {
    Clip::new(&[[1.0, 0.4, -0.3, 34.0], [-0.2, 1.0, 0.5, 50.0]], Some([4.0, 2.0, 6.0, 60.0, 58.0, 57.0]))
        .unwrap()
}

/// The ray caster with a clip, CPU against GPU, 96², every mode, unshaded and Blinn-Phong from
/// central differences. Tolerances as the unclipped phantoms' (cpu_vs_gpu.rs): PSNR ≥ 40 dB,
/// largest difference ≤ 2e-3 unshaded and 4e-3 shaded, no pixel hit on one backend and missed on
/// the other; and the clip visibly changes the frame (some pixel by more than 0.1).
#[test]
fn clipped_frames_match_the_cpu() {
    let vol = Arc::new(phantom::shepp_logan(64).unwrap());
    let Some(mut gpu) = gpu_renderer(&vol, "clipped_frames_match_the_cpu") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    let t = tf();
    cpu.set_transfer_function(&t).unwrap();
    gpu.set_transfer_function(&t).unwrap();
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth: 30.0, elevation: 20.0, distance: None, fov_y_deg: 30.0, orthographic: false };
    let cam = Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, 1.0);
    for mode in [Mode::Dvr, Mode::Iso, Mode::Mip] {
        for shading in [Shading::None, Shading::Phong] {
            let p = RenderParams {
                width: 96,
                height: 96,
                mode,
                iso: 0.15,
                shading,
                gradient: Gradient::Central,
                clip: clip(),
                ..RenderParams::default()
            };
            let a = cpu.render(&cam, &p, &NoProgress).unwrap();
            let b = gpu.render(&cam, &p, &NoProgress).unwrap();
            let d = diff(&a, &b);
            let whole = cpu.render(&cam, &RenderParams { clip: Clip::NONE, ..p }, &NoProgress).unwrap();
            let changed = diff(&whole, &a).max;
            println!(
                "clipped {mode:?}/{shading:?}: PSNR {:.1} dB, max diff {:.2e}, {} px > 1/255, {} depth hit/miss; the clip changes the frame by up to {changed:.3}",
                d.psnr, d.max, d.over_8bit, d.depth_presence
            );
            let bound = if shading == Shading::None { 2e-3 } else { 4e-3 };
            assert!(d.psnr >= 40.0 && d.max <= bound, "{mode:?}/{shading:?}: {d:?}");
            assert_eq!(d.depth_presence, 0, "{mode:?}/{shading:?}: {d:?}");
            assert!(changed > 0.1, "{mode:?}/{shading:?}: the clip changes nothing ({changed})");
        }
    }
}

fn phantom_lut() -> (Arc<Volume>, TfLut) {
    let vol = Arc::new(phantom::shepp_logan(40).unwrap());
    let l = TfLut::for_volume(&tf(), &vol).unwrap();
    (vol, l)
}

fn small_clip() -> Clip {
    Clip::new(&[[1.0, 0.4, -0.3, 22.0]], Some([2.0, 1.0, 3.0, 38.0, 36.0, 37.0])).unwrap()
}

/// The LAO shader with a clip against the CPU's clipped per-voxel formula
/// (`reference_direction_clipped`), full resolution, 4 directions: the unclipped shader's
/// tolerances (gpu_lao.rs): largest ≤ 2e-3, RMS ≤ 2e-5.
#[test]
fn clipped_lao_matches_the_clipped_formula() {
    let test = "clipped_lao_matches_the_clipped_formula";
    let (vol, l) = phantom_lut();
    let p = LaoParams { resolution: Resolution::Full, bias: 0.0, ..LaoParams::default() };
    for (d, _) in directions(4) {
        let Some(pass) = common::skip_without_adapter(
            GpuLaoPass::with_directions(vol.clone(), &l, p, vec![(d, 1.0)]),
            test,
        ) else {
            return;
        };
        let mut pass = pass.clipped(&small_clip()).unwrap();
        pass.add_directions(1, &NoProgress).unwrap();
        let g = pass.volume().unwrap().data;
        let want =
            lumivol_cpu::illum::lao::reference_direction_clipped(&vol, &l, &p, &small_clip(), d).unwrap();
        let unclipped = lumivol_cpu::illum::lao::reference_direction(&vol, &l, &p, d).unwrap();
        let e: Vec<f64> = g.iter().zip(&want).map(|(a, b)| (a - b).abs() as f64).collect();
        let max = e.iter().copied().fold(0.0, f64::max);
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
        let changed = want.iter().zip(&unclipped).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        println!("d = {d:.3?}: GPU − clipped formula max {max:.2e}, RMS {rms:.2e}; the clip changes I_k by up to {changed:.3}");
        assert!(max <= 2e-3 && rms <= 2e-5, "{d:?}: max {max}, rms {rms}");
        assert!(changed > 0.05, "the clip changes nothing");
    }
}

/// The GLP shader with a clip against the CPU's clipped pass: the unclipped tolerances
/// (gpu_glp.rs): mean ≤ 1e-6, largest ≤ 1e-3.
#[test]
fn clipped_glp_matches_the_cpu() {
    let test = "clipped_glp_matches_the_cpu";
    let (vol, l) = phantom_lut();
    let p = GlpParams {
        lights: vec![GlpLight::directional([0.5, -0.3, 0.8])],
        segment_length: 8.0,
        samples: 16,
        resolution: Resolution::Half,
        light_dims: None,
        scattering: None,
    };
    let Some(pass) = common::skip_without_adapter(GpuGlpPass::new(vol.clone(), &l, p.clone()), test) else {
        return;
    };
    let g = pass.clipped(&small_clip()).unwrap().compute(&NoProgress).unwrap();
    let grid = lumivol_core::grid::BrickGrid::new(&vol);
    let c =
        lumivol_cpu::illum::glp::compute_clipped(&vol, &grid, &l, &p, &small_clip(), &NoProgress).unwrap();
    let whole = lumivol_cpu::illum::glp::compute(&vol, &l, &p, &NoProgress).unwrap();
    let e: Vec<f64> = g.data.iter().zip(&c.data).map(|(a, b)| (a - b).abs() as f64).collect();
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let max = e.iter().copied().fold(0.0, f64::max);
    let changed = c.data.iter().zip(&whole.data).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    println!("clipped GLP: GPU − CPU mean {mean:.2e}, largest {max:.2e}; the clip changes the light by up to {changed:.3}");
    assert!(mean <= 1e-6 && max <= 1e-3, "mean {mean}, max {max}");
    assert!(changed > 0.05, "the clip changes nothing");
}
