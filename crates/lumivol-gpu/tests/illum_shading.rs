//! The illumination-volume shadings (LAO, vicinity, DAO, global + ambient) on both backends:
//! a constant volume gives the closed form, and a varying one gives the same picture on the CPU
//! and the GPU. The volumes here are synthetic (any pass's output has one of these layouts),
//! so the test checks the sampling and the shading equations, not a pass.

mod common;

use common::{diff, gpu_renderer};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::phantom;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::Volume;
use lumivol_cpu::CpuRenderer;
use std::sync::Arc;

const SIZE: usize = 96;

fn scene() -> (Arc<Volume>, TransferFunction, Camera) {
    let vol = phantom::ao_scene(48).unwrap();
    let t = TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: vec![
            [0.0, 0.0, 0.0, 0.0],
            [110.0, 0.85, 0.3, 0.25],
            [160.0, 0.3, 0.5, 0.85],
            [250.0, 1.0, 0.9, 0.5],
        ],
        opacity: vec![[0.0, 0.0], [70.0, 0.0], [110.0, 0.6], [255.0, 0.6]],
        emission: vec![],
    };
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth: -40.0, elevation: 35.0, distance: None, fov_y_deg: 30.0, orthographic: true };
    let cam = Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, 1.0);
    (Arc::new(vol), t, cam)
}

/// A half-resolution illumination volume of `channels` whose channel c at illumination voxel
/// (x, y, z) is `f(c, x, y, z)`.
fn illum(vol: &Volume, channels: usize, f: impl Fn(usize, f32, f32, f32) -> f32) -> Arc<IllumVolume> {
    let dims = Resolution::Half.dims(vol.dims()).unwrap();
    let geometry = Resolution::Half.geometry(vol.dims(), &vol.geometry).unwrap();
    let mut data = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                data.extend((0..channels).map(|c| f(c, x as f32, y as f32, z as f32)));
            }
        }
    }
    Arc::new(IllumVolume { dims, channels, data, geometry })
}

fn params(mode: Mode, shading: Shading) -> RenderParams {
    RenderParams {
        width: SIZE,
        height: SIZE,
        mode,
        iso: 100.0,
        shading,
        gradient: Gradient::Central,
        background: [0.0; 4],
        ..RenderParams::default()
    }
}

fn render(r: &mut dyn Renderer, cam: &Camera, p: &RenderParams) -> Image {
    r.render(cam, p, &NoProgress).unwrap()
}

#[test]
fn constant_illumination_gives_the_closed_form_on_both_backends() {
    let (vol, t, cam) = scene();
    let Some(mut gpu) = gpu_renderer(&vol, "constant_illumination") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    for r in [&mut cpu as &mut dyn Renderer, &mut gpu] {
        r.set_transfer_function(&t).unwrap();
        // Iso: one shaded sample per pixel, so the shading's factor shows unmixed.
        let plain = render(r, &cam, &params(Mode::Iso, Shading::None));
        let hits = plain.depth.iter().filter(|d| d.is_finite()).count();
        println!("{}: {hits} isosurface hits", r.name());
        assert!(hits > SIZE * SIZE / 20, "{}: the scene is in view ({hits} hits)", r.name());
        let cases: [(Shading, usize, [f32; 4], [f32; 3]); 3] = [
            // Lao: c·I, I = 0.5.
            (Shading::Lao, 1, [0.5, 0.0, 0.0, 0.0], [0.5; 3]),
            // Dao: c ⊙ I_rgb.
            (Shading::Dao, 3, [1.0, 0.5, 0.25, 0.0], [1.0, 0.5, 0.25]),
            // Glp: c ⊙ (k_a·I_a + k_d·L), k_a = 0.2, k_d = 0.7.
            (Shading::Glp, 4, [0.5, 1.0, 0.0, 0.5], [0.2 * 0.5 + 0.7, 0.2 * 0.5, 0.2 * 0.5 + 0.35]),
        ];
        for (shading, ch, v, factor) in cases {
            r.set_illumination(Some(illum(&vol, ch, |c, _, _, _| v[c]))).unwrap();
            let img = render(r, &cam, &params(Mode::Iso, shading));
            let mut worst = 0f32;
            for (p, q) in plain.pixels.iter().zip(&img.pixels) {
                for c in 0..3 {
                    worst = worst.max((p[c] * factor[c] - q[c]).abs());
                }
                assert_eq!(p[3], q[3], "{shading:?}: shading never changes α");
            }
            println!("{}: {shading:?} with constant illumination: max error {worst:.2e}", r.name());
            assert!(worst < 1e-5, "{}: {shading:?} off the closed form by {worst}", r.name());
        }
    }
}

#[test]
fn varying_illumination_agrees_between_cpu_and_gpu() {
    let (vol, t, cam) = scene();
    let Some(mut gpu) = gpu_renderer(&vol, "varying_illumination") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&t).unwrap();
    gpu.set_transfer_function(&t).unwrap();
    // Smooth, different per channel and along every axis, so a swapped axis, channel or
    // stride shows.
    let f = |c: usize, x: f32, y: f32, z: f32| {
        0.5 + 0.45 * ((0.31 + 0.1 * c as f32) * x + 0.17 * y * (c as f32 - 1.5) - 0.23 * z).sin()
    };
    for (shading, ch) in [
        (Shading::Lao, 1),
        (Shading::LaoDiffuse, 1),
        (Shading::LaoPhong, 1),
        (Shading::Vicinity, 1),
        (Shading::Dao, 3),
        (Shading::Glp, 4),
    ] {
        let v = illum(&vol, ch, f);
        cpu.set_illumination(Some(v.clone())).unwrap();
        gpu.set_illumination(Some(v.clone())).unwrap();
        for mode in [Mode::Dvr, Mode::Iso] {
            let p = params(mode, shading);
            let (a, b) = (render(&mut cpu, &cam, &p), render(&mut gpu, &cam, &p));
            let d = diff(&a, &b);
            // The same picture without the varying part differs clearly: the test sees the
            // illumination volume, not only the shading model.
            cpu.set_illumination(Some(illum(&vol, ch, |_, _, _, _| 0.5))).unwrap();
            let flat = render(&mut cpu, &cam, &p);
            cpu.set_illumination(Some(v.clone())).unwrap();
            let contrast = diff(&a, &flat);
            println!(
                "{mode:?} {shading:?}: CPU vs GPU {d:?}; vs flat illumination PSNR {:.1} dB",
                contrast.psnr
            );
            // Measured on lavapipe: ≥ 109 dB, max 4.6e-4.
            assert!(d.psnr >= 90.0 && d.max < 2e-3, "{mode:?} {shading:?}: {d:?}");
            assert!(
                contrast.psnr < 45.0 && contrast.psnr + 30.0 < d.psnr,
                "{mode:?} {shading:?}: the illumination volume's variation is not clearly above the backends' difference"
            );
        }
    }
}

#[test]
fn wrong_layouts_are_errors_on_both_backends() {
    let (vol, t, cam) = scene();
    let Some(mut gpu) = gpu_renderer(&vol, "wrong_layouts") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    for r in [&mut cpu as &mut dyn Renderer, &mut gpu] {
        r.set_transfer_function(&t).unwrap();
        // No volume at all.
        r.set_illumination(None).unwrap();
        assert!(r.render(&cam, &params(Mode::Dvr, Shading::Lao), &NoProgress).is_err());
        // Two channels: no layout.
        let bad = IllumVolume { channels: 2, ..(*illum(&vol, 1, |_, _, _, _| 1.0)).clone() };
        assert!(r.set_illumination(Some(Arc::new(bad))).is_err(), "{}", r.name());
        // A value count that does not match the dimensions.
        let mut short = (*illum(&vol, 1, |_, _, _, _| 1.0)).clone();
        short.data.pop();
        assert!(r.set_illumination(Some(Arc::new(short))).is_err(), "{}", r.name());
        // A 1-channel volume cannot feed global + ambient (it needs the light's 3 channels).
        r.set_illumination(Some(illum(&vol, 1, |_, _, _, _| 1.0))).unwrap();
        let e = r.render(&cam, &params(Mode::Dvr, Shading::Glp), &NoProgress).unwrap_err();
        assert!(e.to_string().contains("channels"), "{}: {e}", r.name());
        // But DAO takes it as grey.
        r.render(&cam, &params(Mode::Dvr, Shading::Dao), &NoProgress).unwrap();
    }
}

/// The passes' real volumes, not synthetic ones: LAO (DVR, LAO × diffuse) and vicinity
/// shading (isosurface) computed by the CPU passes and rendered by both backends.
#[test]
fn lao_and_vicinity_volumes_render_alike_on_both_backends() {
    use lumivol_core::illum::lao::LaoParams;
    use lumivol_core::illum::vicinity::VicinityParams;
    use lumivol_core::tf::TfLut;
    let (vol, t, cam) = scene();
    let Some(mut gpu) = gpu_renderer(&vol, "lao_and_vicinity") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&t).unwrap();
    gpu.set_transfer_function(&t).unwrap();
    let lut = TfLut::for_volume(&t, &vol).unwrap();
    let lp = LaoParams { directions: 8, radius: 8.0, ..LaoParams::default() };
    let lao = Arc::new(lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &lp, &NoProgress).unwrap());
    let vp = VicinityParams { directions: 26, radius: 8.0 };
    let vic = Arc::new(lumivol_cpu::illum::vicinity::compute(&vol, &vp, &NoProgress).unwrap());
    for (what, v, mode, shading) in [
        ("LAO", &lao, Mode::Dvr, Shading::Lao),
        ("LAO", &lao, Mode::Dvr, Shading::LaoDiffuse),
        ("vicinity", &vic, Mode::Iso, Shading::Vicinity),
        ("vicinity", &vic, Mode::Iso, Shading::VicinityDiffuse),
    ] {
        cpu.set_illumination(Some(v.clone())).unwrap();
        gpu.set_illumination(Some(v.clone())).unwrap();
        let p = params(mode, shading);
        let d = diff(&render(&mut cpu, &cam, &p), &render(&mut gpu, &cam, &p));
        println!("{what} {mode:?} {shading:?}: CPU vs GPU {d:?}");
        // Measured on lavapipe: ≥ 110 dB, max 4.6e-4 (float rounding of the ray directions).
        assert!(d.psnr >= 90.0 && d.max < 2e-3, "{what} {shading:?}: {d:?}");
    }
}

/// A real DAO volume (the CPU preprocessing and per-τ modulation) rendered by both backends.
#[test]
fn dao_volume_renders_alike_on_both_backends() {
    use lumivol_core::illum::dao::DaoParams;
    use lumivol_core::tf::TfLut;
    let (vol, t, cam) = scene();
    let Some(mut gpu) = gpu_renderer(&vol, "dao_volume") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&t).unwrap();
    gpu.set_transfer_function(&t).unwrap();
    let p = DaoParams { radius: 4.0, code_words: 64, ..DaoParams::default() };
    let pre = lumivol_cpu::illum::dao::precompute(&vol, &p, &NoProgress).unwrap();
    let dao = Arc::new(pre.ambient_volume(&TfLut::for_volume(&t, &vol).unwrap()).unwrap());
    assert_eq!(dao.channels, 3);
    cpu.set_illumination(Some(dao.clone())).unwrap();
    gpu.set_illumination(Some(dao)).unwrap();
    for mode in [Mode::Dvr, Mode::Iso] {
        let p = params(mode, Shading::Dao);
        let d = diff(&render(&mut cpu, &cam, &p), &render(&mut gpu, &cam, &p));
        println!("DAO {mode:?}: CPU vs GPU {d:?}");
        // As the other illumination volumes: ≥ 90 dB, max 2e-3 (float rounding of the rays).
        assert!(d.psnr >= 90.0 && d.max < 2e-3, "DAO {mode:?}: {d:?}");
    }
}
