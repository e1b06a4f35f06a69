//! One GPU context under the renderer and every illumination pass: the volume uploaded once,
//! illumination volumes that stay on the device ([`GpuIllum`]) and are sampled where they were
//! written, and the same values and pictures as the host route (read back, uploaded again).
//!
//! Every test states its tolerance next to the assertion and prints what it measured
//! (`cargo test -p lumivol-gpu --test context -- --nocapture`). Without an adapter the tests
//! print `SKIPPED` and pass, except under `CI`, where they fail.

mod common;

use common::diff;
use glam::{DMat3, DVec3};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering};
use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfLut, TransferFunction};
use lumivol_core::{phantom, presets, Geometry, Volume};
use lumivol_cpu::illum::glp::global_ambient;
use lumivol_gpu::illum::global_ambient_on_gpu;
use lumivol_gpu::illum::glp::GpuGlpPass;
use lumivol_gpu::illum::lao::GpuLaoPass;
use lumivol_gpu::{GpuContext, GpuError, GpuIllum, GpuRenderer, GpuVolume};
use std::sync::Arc;

const SIZE: usize = 48;

/// A context, or `None` (after printing "SKIPPED (no GPU adapter)") without an adapter; under
/// `CI` a missing adapter fails the test.
fn context(test: &str) -> Option<GpuContext> {
    match GpuContext::open() {
        Ok(c) => Some(c),
        Err(GpuError::NoAdapter(m)) => {
            assert!(std::env::var_os("CI").is_none(), "{test}: no GPU adapter under CI ({m})");
            eprintln!("SKIPPED (no GPU adapter) {test}: {m}");
            None
        }
        Err(e) => panic!("{test}: GpuContext::open failed: {e}"),
    }
}

/// The ao-scene phantom (u8, 32³) with its preset τ, baked.
fn scene() -> (Arc<Volume>, TransferFunction, TfLut, Camera) {
    let vol = Arc::new(phantom::ao_scene(32).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let lut = TfLut::for_volume(&t, &vol).unwrap();
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth: -40.0, elevation: 35.0, distance: None, fov_y_deg: 30.0, orthographic: true };
    let cam = Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, 1.0);
    (vol, t, lut, cam)
}

fn upload(ctx: &GpuContext, vol: &Arc<Volume>) -> Arc<GpuVolume> {
    GpuVolume::upload(ctx, vol.clone(), Arc::new(BrickGrid::new(vol))).unwrap()
}

fn lao_params(resolution: Resolution, bias: f64, emission: bool) -> LaoParams {
    LaoParams { directions: 8, radius: 8.0, samples: 8, offset: 1.0, bias, resolution, emission }
}

fn glp_params(resolution: Resolution, scattering: Option<GlpScattering>) -> GlpParams {
    GlpParams {
        lights: vec![GlpLight::directional([0.3, -0.4, 0.85])],
        segment_length: 8.0,
        samples: 8,
        resolution,
        light_dims: None,
        scattering,
    }
}

fn params(shading: Shading) -> RenderParams {
    RenderParams {
        width: SIZE,
        height: SIZE,
        mode: Mode::Dvr,
        shading,
        gradient: Gradient::Central,
        background: [0.0; 4],
        ..RenderParams::default()
    }
}

/// Bytes a frame of `SIZE`² reads back today: colour (16) and depth (4) per pixel, and the two
/// resolved timestamps (16) at the end of the band's staging buffer (`raycast::Output`), one
/// band (lavapipe's buffers hold the whole image).
const FRAME_BYTES: u64 = (SIZE * SIZE * 20 + 16) as u64;

/// Renders a frame and returns it with the bytes its rendering read back.
fn frame(ctx: &GpuContext, r: &mut GpuRenderer, cam: &Camera, p: &RenderParams) -> (Image, u64) {
    let before = ctx.bytes_read_back();
    let img = r.render_gpu(cam, p, &NoProgress).unwrap();
    (img, ctx.bytes_read_back() - before)
}

/// Largest absolute difference of two value lists of one length (NaN counts as infinite).
fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0f32, |m, d| m.max(if d.is_nan() { f32::INFINITY } else { d }))
}

fn same_layout(a: &IllumVolume, b: &IllumVolume) {
    assert_eq!((a.dims, a.channels, a.geometry), (b.dims, b.channels, b.geometry));
}

/// The renderer and an LAO and a GLP pass built on one context and one `GpuVolume` open no
/// device of their own and upload the volume once; the wrappers that take a bare volume open a
/// context of their own and upload it there (once each).
#[test]
fn one_context_uploads_the_volume_once() {
    let test = "one_context_uploads_the_volume_once";
    let Some(ctx) = context(test) else { return };
    let (vol, t, lut, _) = scene();
    let gv = upload(&ctx, &vol);
    assert_eq!(ctx.volume_uploads(), 1);
    let mut r = GpuRenderer::with_volume(&ctx, gv.clone()).unwrap();
    r.set_transfer_function(&t).unwrap();
    let p = lao_params(Resolution::Half, 0.0, true);
    let lao = GpuLaoPass::with_volume(&ctx, gv.clone(), &lut, p, directions(p.directions)).unwrap();
    let glp = GpuGlpPass::with_volume(&ctx, gv.clone(), &lut, glp_params(Resolution::Half, None)).unwrap();
    println!("{test}: {} volume upload(s) on {}", ctx.volume_uploads(), ctx.adapter_info());
    assert_eq!(ctx.volume_uploads(), 1, "the renderer and the passes share the GpuVolume's texture");
    for c in [r.context(), lao.context(), glp.context()] {
        assert!(c.same(&ctx), "built on the context given");
    }
    assert!(Arc::ptr_eq(r.gpu_volume(), &gv));
    // The bare-volume constructors open a device of their own.
    let own = GpuRenderer::new(vol.clone()).unwrap();
    assert!(!own.context().same(&ctx));
    assert_eq!(own.context().volume_uploads(), 1);
    assert_eq!(ctx.volume_uploads(), 1);
    // A volume uploaded through another context is refused, not silently used.
    let other = upload(&own.context(), &vol);
    assert!(GpuRenderer::with_volume(&ctx, other.clone()).is_err());
    assert!(GpuLaoPass::with_volume(&ctx, other, &lut, p, directions(8)).is_err());
}

/// `GpuIllum::read_back` of `illum_on_gpu` is `GpuLaoPass::volume()` bit for bit, before any
/// direction (`1 + I_bias`), part way and complete, with a bias and emission (the f32
/// `I_bias + Σ·(1/k)` could round otherwise if the device fused it; measured bitwise on
/// lavapipe), at two resolutions and with the running sum cut into slabs.
#[test]
fn lao_on_gpu_reads_back_as_volume() {
    let test = "lao_on_gpu_reads_back_as_volume";
    let Some(ctx) = context(test) else { return };
    let (vol, _, lut, _) = scene();
    let gv = upload(&ctx, &vol);
    for (res, bias, emission) in [(Resolution::Half, 0.25, true), (Resolution::Full, 0.0, false)] {
        let p = lao_params(res, bias, emission);
        let mut lao = GpuLaoPass::with_volume(&ctx, gv.clone(), &lut, p, directions(p.directions)).unwrap();
        for step in [0, 3, 5] {
            lao.add_directions(step, &NoProgress).unwrap();
            let host = lao.volume().unwrap();
            let before = ctx.bytes_read_back();
            let on_gpu = lao.illum_on_gpu().unwrap();
            assert_eq!(ctx.bytes_read_back(), before, "illum_on_gpu reads nothing back");
            assert_eq!((on_gpu.dims(), on_gpu.channels(), *on_gpu.geometry()), (host.dims, 1, host.geometry));
            assert_eq!(on_gpu.byte_size(), host.byte_size());
            let back = on_gpu.read_back().unwrap();
            same_layout(&back, &host);
            let d = max_diff(&back.data, &host.data);
            let bitwise = back.data.iter().zip(&host.data).all(|(a, b)| a.to_bits() == b.to_bits());
            println!(
                "{test}: {res:?} bias {bias} after {} directions: max |Δ| {d:.1e}, bitwise {bitwise}",
                lao.directions_done()
            );
            // Tolerance 1e-7 (the brief's; measured 0, bitwise).
            assert!(d <= 1e-7, "{res:?} after {}: {d}", lao.directions_done());
        }
    }
    // Slabs: the running sum in slabs of 3 slices gives the same estimate on the device.
    let p = lao_params(Resolution::Half, 0.1, true);
    let (v2, _, _, _) = scene();
    let mut sl = GpuLaoPass::with_slab_limit(v2, &lut, p, directions(p.directions), Some(3)).unwrap();
    assert!(sl.slabs().len() > 1);
    sl.add_directions(8, &NoProgress).unwrap();
    let (host, back) = (sl.volume().unwrap(), sl.illum_on_gpu().unwrap().read_back().unwrap());
    let d = max_diff(&back.data, &host.data);
    println!("{test}: {} slabs: max |Δ| {d:.1e}", sl.slabs().len());
    assert!(d <= 1e-7, "slabs: {d}");
}

/// A frame rendered with `set_illumination_on_gpu(lao.illum_on_gpu())` reads back exactly the
/// frame's own bytes (the illumination adds none) and is the picture of the host route
/// `set_illumination(Some(Arc::new(lao.volume())))`: tolerance 1e-6 per channel (measured 0:
/// the same values sampled by the same shader). The three LAO shadings.
#[test]
fn lao_on_gpu_renders_as_the_host_route() {
    let test = "lao_on_gpu_renders_as_the_host_route";
    let Some(ctx) = context(test) else { return };
    let (vol, t, lut, cam) = scene();
    let gv = upload(&ctx, &vol);
    let mut r = GpuRenderer::with_volume(&ctx, gv.clone()).unwrap();
    r.set_transfer_function(&t).unwrap();
    let p = lao_params(Resolution::Half, 0.0, true);
    let mut lao = GpuLaoPass::with_volume(&ctx, gv, &lut, p, directions(p.directions)).unwrap();
    lao.add_directions(8, &NoProgress).unwrap();
    // What a frame reads back today, without illumination.
    let (_, plain) = frame(&ctx, &mut r, &cam, &params(Shading::Phong));
    assert_eq!(plain, FRAME_BYTES);
    for shading in [Shading::Lao, Shading::LaoDiffuse, Shading::LaoPhong] {
        let before = ctx.bytes_read_back();
        r.set_illumination_on_gpu(Some(lao.illum_on_gpu().unwrap())).unwrap();
        let (on_gpu, bytes) = frame(&ctx, &mut r, &cam, &params(shading));
        let total = ctx.bytes_read_back() - before;
        r.set_illumination(Some(Arc::new(lao.volume().unwrap()))).unwrap();
        let (host, _) = frame(&ctx, &mut r, &cam, &params(shading));
        let dd = diff(&host, &on_gpu);
        let lit = on_gpu.pixels.iter().filter(|p| p[3] > 0.0).count();
        println!(
            "{test}: {shading:?}: frame read back {bytes} bytes ({total} with the illumination), {lit} pixels \
             hit, max |Δ| vs the host route {:.1e}",
            dd.max
        );
        assert!(lit > SIZE * SIZE / 10, "the scene is in view ({lit} pixels)");
        assert_eq!(bytes, FRAME_BYTES, "{shading:?}: the frame's own readback");
        assert_eq!(total, FRAME_BYTES, "{shading:?}: the illumination adds nothing");
        assert!(dd.max <= 1e-6, "{shading:?}: {}", dd.max);
    }
    // Back and forth: the host route after the resident one and vice versa keep working, and
    // freeing the illumination makes an LAO frame an error again.
    r.set_illumination_on_gpu(None).unwrap();
    assert!(r.render_gpu(&cam, &params(Shading::Lao), &NoProgress).is_err());
}

/// GLP + LAO through `global_ambient_on_gpu` against the CPU's `global_ambient` of the volumes
/// read back: the light volume on the device is `compute()`'s bit for bit (with and without
/// scattering: a copy or an interleave), "global + ambient" on the same grid is bitwise
/// (channel 0 copied), without an LAO volume `I_a = 1` exactly, and with the LAO volume on
/// another grid (quarter against half resolution) within 1e-6 (f32 positions against the
/// CPU's f64; measured below). The GLP frame rendered from the device volume reads back only
/// the frame and is the picture of the host route within 1e-6 per channel.
#[test]
fn global_ambient_on_gpu_matches_the_cpu() {
    let test = "global_ambient_on_gpu_matches_the_cpu";
    let Some(ctx) = context(test) else { return };
    let (vol, t, lut, cam) = scene();
    let gv = upload(&ctx, &vol);
    let mut r = GpuRenderer::with_volume(&ctx, gv.clone()).unwrap();
    r.set_transfer_function(&t).unwrap();
    let scatter = GlpScattering { radius: 6.0, bias: 0.05, directions: 4, samples: 4, offset: 1.0 };
    for scattering in [None, Some(scatter)] {
        let glp = GpuGlpPass::with_volume(&ctx, gv.clone(), &lut, glp_params(Resolution::Half, scattering))
            .unwrap();
        let light_host = glp.compute(&NoProgress).unwrap();
        let before = ctx.bytes_read_back();
        let light = glp.compute_on_gpu(&NoProgress).unwrap();
        assert_eq!(ctx.bytes_read_back(), before, "compute_on_gpu reads nothing back");
        let back = light.read_back().unwrap();
        same_layout(&back, &light_host);
        let d = max_diff(&back.data, &light_host.data);
        println!("{test}: light volume (scattering {}): max |Δ| vs compute() {d:.1e}", scattering.is_some());
        assert_eq!(d, 0.0, "the light volume on the device is compute()'s");
    }
    let glp = GpuGlpPass::with_volume(&ctx, gv.clone(), &lut, glp_params(Resolution::Half, None)).unwrap();
    let light = glp.compute_on_gpu(&NoProgress).unwrap();
    let light_host = light.read_back().unwrap();
    let mut worst_resampled = 0f32;
    for res in [None, Some(Resolution::Half), Some(Resolution::Quarter)] {
        let lao_illum: Option<(Arc<GpuIllum>, IllumVolume)> = res.map(|res| {
            let p = lao_params(res, 0.0, true);
            let mut lao =
                GpuLaoPass::with_volume(&ctx, gv.clone(), &lut, p, directions(p.directions)).unwrap();
            lao.add_directions(8, &NoProgress).unwrap();
            (lao.illum_on_gpu().unwrap(), lao.volume().unwrap())
        });
        let before = ctx.bytes_read_back();
        let ga = global_ambient_on_gpu(&ctx, lao_illum.as_ref().map(|(g, _)| g.as_ref()), &light).unwrap();
        assert_eq!(ctx.bytes_read_back(), before, "global_ambient_on_gpu reads nothing back");
        let cpu = global_ambient(lao_illum.as_ref().map(|(_, h)| h), &light_host).unwrap();
        let back = ga.read_back().unwrap();
        same_layout(&back, &cpu);
        let d = max_diff(&back.data, &cpu.data);
        println!(
            "{test}: global + ambient, ambient {res:?} {:?} (light {:?}): max |Δ| vs the CPU {d:.2e}",
            lao_illum.as_ref().map(|(g, _)| g.dims()),
            light.dims()
        );
        if res == Some(Resolution::Quarter) {
            worst_resampled = d;
            // Tolerance 1e-6: f32 positions in the ambient grid against the CPU's f64.
            assert!(d <= 1e-6, "resampled: {d}");
        } else {
            assert_eq!(d, 0.0, "{res:?}: copies are exact");
        }
        // The frame: only its own bytes, and the host route's picture.
        let before = ctx.bytes_read_back();
        r.set_illumination_on_gpu(Some(ga)).unwrap();
        let (on_gpu, bytes) = frame(&ctx, &mut r, &cam, &params(Shading::Glp));
        assert_eq!(bytes, FRAME_BYTES);
        assert_eq!(ctx.bytes_read_back() - before, FRAME_BYTES, "the illumination adds nothing");
        r.set_illumination(Some(Arc::new(cpu))).unwrap();
        let (host, _) = frame(&ctx, &mut r, &cam, &params(Shading::Glp));
        let dd = diff(&host, &on_gpu);
        println!("{test}: GLP frame, ambient {res:?}: max |Δ| vs the host route {:.2e}", dd.max);
        assert!(dd.max <= 1e-6, "{res:?}: {}", dd.max);
    }
    println!("{test}: resampled ambient: {worst_resampled:.2e}");
    // The CPU's refusals: wrong channel counts.
    let lao_as_light = {
        let p = lao_params(Resolution::Half, 0.0, true);
        GpuLaoPass::with_volume(&ctx, gv, &lut, p, directions(8)).unwrap().illum_on_gpu().unwrap()
    };
    assert!(global_ambient_on_gpu(&ctx, None, &lao_as_light).is_err(), "light must have 3 channels");
    assert!(global_ambient_on_gpu(&ctx, Some(&light), &light).is_err(), "ambient must have 1 channel");
}

/// `global_ambient_on_gpu` resamples an ambient volume on another grid as the CPU does, on a
/// rotated, anisotropic, offset geometry (the map between the grids is not diagonal), smooth
/// varying values: within 1e-6 of the CPU (f32 positions against f64; measured below). A box
/// that is not the light's is refused, as on the CPU. `GpuIllum::upload` round-trips exactly.
#[test]
fn global_ambient_on_gpu_resamples_a_rotated_grid_as_the_cpu() {
    let test = "global_ambient_on_gpu_resamples_a_rotated_grid_as_the_cpu";
    let Some(ctx) = context(test) else { return };
    let geo = Geometry {
        spacing: DVec3::new(0.7, 1.0, 2.5),
        origin: DVec3::new(3.0, -2.0, 1.0),
        direction: DMat3::from_cols(DVec3::new(0.6, 0.8, 0.0), DVec3::new(-0.8, 0.6, 0.0), DVec3::Z),
    };
    let n = [29, 23, 17];
    let make = |res: Resolution, channels: usize, f: &dyn Fn(usize, f64, f64, f64) -> f32| {
        let dims = res.dims(n).unwrap();
        let geometry = res.geometry(n, &geo).unwrap();
        let mut data = Vec::new();
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let p = geometry.index_to_world(DVec3::new(x as f64, y as f64, z as f64));
                    data.extend((0..channels).map(|c| f(c, p.x, p.y, p.z)));
                }
            }
        }
        IllumVolume { dims, channels, data, geometry }
    };
    let light = make(Resolution::Half, 3, &|c, x, y, z| {
        (0.5 + 0.4 * (0.1 * x + 0.07 * (c as f64) * y - 0.05 * z).sin()) as f32
    });
    let light_gpu = GpuIllum::upload(&ctx, &light).unwrap();
    assert_eq!(light_gpu.read_back().unwrap(), light, "upload and read_back round-trip");
    let mut worst = 0f32;
    for res in [Resolution::Full, Resolution::Quarter] {
        let ambient =
            make(res, 1, &|_, x, y, z| (0.6 + 0.35 * (0.13 * x - 0.11 * y + 0.09 * z).cos()) as f32);
        let a_gpu = GpuIllum::upload(&ctx, &ambient).unwrap();
        let cpu = global_ambient(Some(&ambient), &light).unwrap();
        let back = global_ambient_on_gpu(&ctx, Some(&a_gpu), &light_gpu).unwrap().read_back().unwrap();
        same_layout(&back, &cpu);
        let d = max_diff(&back.data, &cpu.data);
        println!(
            "{test}: ambient {res:?} {:?} on light {:?}: max |Δ| vs the CPU {d:.2e}",
            ambient.dims, light.dims
        );
        worst = worst.max(d);
    }
    // Tolerance 1e-6: f32 positions in the ambient grid against the CPU's f64.
    assert!(worst <= 1e-6, "{worst}");
    // Another box: refused on both.
    let mut shifted = make(Resolution::Quarter, 1, &|_, _, _, _| 1.0);
    shifted.geometry.origin += DVec3::new(1.0, 0.0, 0.0);
    assert!(global_ambient(Some(&shifted), &light).is_err());
    let s_gpu = GpuIllum::upload(&ctx, &shifted).unwrap();
    assert!(global_ambient_on_gpu(&ctx, Some(&s_gpu), &light_gpu).is_err());
}
