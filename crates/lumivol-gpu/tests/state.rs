//! What the renderer keeps between frames: a camera move, a new step, iso-value, τ, image
//! size or band height must each give the picture a fresh CPU render gives.

mod common;

use common::{diff, gpu_renderer};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::phantom;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::Volume;
use lumivol_cpu::CpuRenderer;
use std::sync::Arc;

fn tf(opacity: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "t".into(),
        space: TfSpace::Normalized,
        color: vec![[0.0, 1.0, 0.2, 0.1], [0.5, 0.9, 0.9, 0.9], [1.0, 0.2, 0.4, 1.0]],
        opacity: opacity.to_vec(),
        emission: vec![],
    }
}

fn camera(vol: &Volume, az: f64) -> Camera {
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth: az, ..Default::default() };
    Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, 1.0)
}

fn same_bits(a: &Image, b: &Image) -> bool {
    a.pixels.iter().zip(&b.pixels).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits))
        && a.depth.iter().zip(&b.depth).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn every_change_gives_the_fresh_picture() {
    let vol = Arc::new(phantom::marschner_lobb(40).unwrap());
    let Some(mut gpu) = gpu_renderer(&vol, "every_change_gives_the_fresh_picture") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    let t1 = tf(&[[0.0, 0.0], [0.5, 0.0], [0.7, 0.4], [1.0, 0.9]]);
    let t2 = tf(&[[0.0, 0.0], [0.2, 0.3], [0.4, 0.0], [1.0, 0.0]]);
    gpu.set_transfer_function(&t1).unwrap();
    cpu.set_transfer_function(&t1).unwrap();
    let base = RenderParams { width: 64, height: 64, gradient: Gradient::Central, ..Default::default() };
    let (c1, c2) = (camera(&vol, 30.0), camera(&vol, 120.0));
    // The same frame after another camera is bit for bit the same.
    let a = gpu.render(&c1, &base, &NoProgress).unwrap();
    gpu.render(&c2, &base, &NoProgress).unwrap();
    assert!(
        same_bits(&a, &gpu.render(&c1, &base, &NoProgress).unwrap()),
        "camera round trip changed the frame"
    );
    // Bands of 7 rows (the last one short) give the same frame as one dispatch.
    gpu.set_band_rows_limit(Some(7));
    assert!(same_bits(&a, &gpu.render(&c1, &base, &NoProgress).unwrap()), "bands changed the frame");
    gpu.set_band_rows_limit(None);
    // Each change against a CPU render of the same state.
    let check = |what: &str, gpu: &mut lumivol_gpu::GpuRenderer, cpu: &mut CpuRenderer, p: &RenderParams| {
        let d = diff(&cpu.render(&c2, p, &NoProgress).unwrap(), &gpu.render(&c2, p, &NoProgress).unwrap());
        println!("{what}: {d:?}");
        // Measured: at most 3.4e-4 (float rounding of the ray), PSNR ≥ 102 dB.
        assert!(d.psnr >= 40.0 && d.max <= 2e-3 && d.depth_presence == 0, "{what}: {d:?}");
    };
    check("camera", &mut gpu, &mut cpu, &base);
    check("step 1.0", &mut gpu, &mut cpu, &RenderParams { step: 1.0, ..base });
    check("step 0.3", &mut gpu, &mut cpu, &RenderParams { step: 0.3, ..base });
    check("size 100x37", &mut gpu, &mut cpu, &RenderParams { width: 100, height: 37, ..base });
    check("iso 0.5", &mut gpu, &mut cpu, &RenderParams { mode: Mode::Iso, iso: 0.5, ..base });
    check("iso 0.3", &mut gpu, &mut cpu, &RenderParams { mode: Mode::Iso, iso: 0.3, ..base });
    check("back to DVR", &mut gpu, &mut cpu, &base);
    gpu.set_transfer_function(&t2).unwrap();
    cpu.set_transfer_function(&t2).unwrap();
    check("new τ", &mut gpu, &mut cpu, &base);
    check(
        "new τ, unshaded, no skipping",
        &mut gpu,
        &mut cpu,
        &RenderParams { shading: Shading::None, empty_space_skipping: false, ..base },
    );
    check("MIP", &mut gpu, &mut cpu, &RenderParams { mode: Mode::Mip, ..base });
}
