//! Limits and errors: volumes the device cannot hold give `VolumeTooLarge` (checked with made-up
//! limits, and once for real with a thin volume one texel wider than the device allows), voxel
//! types map to the formats the docs promise, and bad use is an error, never a panic.

mod common;

use common::gpu_renderer;
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::phantom;
use lumivol_core::progress::{Counter, NoProgress};
use lumivol_core::render::{Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::{CoreError, Geometry, ScalarType, Volume, VoxelData};
use lumivol_gpu::{check_volume_fits, GpuError, GpuRenderer, TexturePlan, VolumeLimits};
use std::sync::atomic::Ordering;
use std::sync::Arc;

const FAKE: VolumeLimits = VolumeLimits {
    max_texture_dimension_3d: 256,
    max_storage_buffer_binding_size: 1 << 20,
    max_texture_bytes: None,
};

#[test]
fn a_dimension_beyond_the_3d_texture_limit_is_too_large() {
    assert!(check_volume_fits([256, 256, 256], 1, &FAKE).is_ok());
    let e = check_volume_fits([256, 257, 10], 1, &FAKE).unwrap_err();
    match &e {
        GpuError::VolumeTooLarge { dims, max, reason } => {
            assert_eq!((*dims, *max), ([256, 257, 10], 256));
            assert!(reason.contains("257 along y"), "{reason}");
        }
        e => panic!("wrong error {e}"),
    }
    assert!(e.to_string().contains("256x257x10"), "{e}");
}

#[test]
fn a_texture_beyond_the_byte_limit_is_too_large() {
    let limits = VolumeLimits { max_texture_bytes: Some(1 << 20), ..FAKE };
    assert!(check_volume_fits([128, 128, 64], 1, &limits).is_ok());
    let e = check_volume_fits([128, 128, 64], 2, &limits).unwrap_err();
    assert!(matches!(&e, GpuError::VolumeTooLarge { reason, .. } if reason.contains("2097152 bytes")), "{e}");
}

#[test]
fn brick_tables_beyond_one_binding_are_too_large() {
    // 255³ cells → 32³ bricks × 8 bytes = 256 KiB of value ranges.
    let limits = VolumeLimits { max_storage_buffer_binding_size: 128 << 10, ..FAKE };
    let e = check_volume_fits([256, 256, 256], 1, &limits).unwrap_err();
    assert!(matches!(&e, GpuError::VolumeTooLarge { reason, .. } if reason.contains("32768 bricks")), "{e}");
}

#[test]
fn voxel_types_get_the_documented_formats() {
    use wgpu::TextureFormat as F;
    let all = wgpu::Features::TEXTURE_FORMAT_16BIT_NORM;
    let none = wgpu::Features::empty();
    let cases = [
        (ScalarType::U8, 0.0, all, F::R8Unorm, 255.0),
        (ScalarType::I8, -127.0, all, F::R8Snorm, 127.0),
        (ScalarType::I8, -128.0, all, F::R32Float, 1.0), // snorm would clamp −128 to −127
        (ScalarType::U16, 0.0, all, F::R16Unorm, 65535.0),
        (ScalarType::U16, 0.0, none, F::R32Float, 1.0),
        (ScalarType::I16, -1024.0, all, F::R16Snorm, 32767.0),
        (ScalarType::I16, -32768.0, all, F::R32Float, 1.0),
        (ScalarType::U32, 0.0, all, F::R32Float, 1.0),
        (ScalarType::F64, 0.0, all, F::R32Float, 1.0),
    ];
    for (ty, min, features, format, scale) in cases {
        let p = TexturePlan::choose(ty, min, features);
        assert_eq!(
            (p.format, p.raw_scale, p.raw_round),
            (format, scale, format != F::R32Float),
            "{ty:?} {min}"
        );
    }
}

fn ramp_tf() -> TransferFunction {
    TransferFunction {
        name: "ramp".into(),
        space: TfSpace::Normalized,
        color: vec![[0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 0.5, 0.0]],
        opacity: vec![[0.0, 0.0], [1.0, 0.5]],
        emission: vec![],
    }
}

fn small_camera(vol: &Volume) -> Camera {
    let (lo, hi) = vol.world_bounds();
    Camera::orbit(&Orbit::default(), vol.world_center(), (hi - lo).length() * 0.5, 1.0)
}

#[test]
fn a_real_volume_wider_than_the_device_allows_is_refused() {
    let small = Arc::new(phantom::shepp_logan(8).unwrap());
    let Some(r) = gpu_renderer(&small, "a_real_volume_wider_than_the_device_allows_is_refused") else {
        return;
    };
    let max = r.volume_limits().max_texture_dimension_3d as usize;
    drop(r);
    // max + 1 voxels along x, 2 along y and z: a few KiB, one texel too wide.
    let n = (max + 1) * 4;
    let vol = Volume::new([max + 1, 2, 2], VoxelData::U8(vec![7; n].into()), Geometry::default()).unwrap();
    match GpuRenderer::new(Arc::new(vol)) {
        Err(GpuError::VolumeTooLarge { max: m, .. }) => assert_eq!(m as usize, max),
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("a {}-wide volume was accepted with max_texture_dimension_3d = {max}", max + 1),
    }
}

#[test]
fn bad_use_is_an_error_not_a_panic() {
    let vol = Arc::new(phantom::shepp_logan(16).unwrap());
    let Some(mut r) = gpu_renderer(&vol, "bad_use_is_an_error_not_a_panic") else { return };
    let cam = small_camera(&vol);
    let p = RenderParams { width: 32, height: 32, ..Default::default() };
    // No τ yet.
    let e = r.render(&cam, &p, &NoProgress).unwrap_err();
    assert!(e.to_string().contains("no transfer function"), "{e}");
    r.set_transfer_function(&ramp_tf()).unwrap();
    // Bad parameters are the core's errors.
    let e = r.render(&cam, &RenderParams { width: 0, ..p }, &NoProgress).unwrap_err();
    assert!(matches!(e, CoreError::InvalidParameter(_)), "{e}");
    // Shading models that need an illumination volume are refused by name.
    let e = r.render(&cam, &RenderParams { shading: Shading::Lao, ..p }, &NoProgress).unwrap_err();
    assert!(e.to_string().contains("Lao"), "{e}");
    // Cancellation between bands.
    r.set_band_rows_limit(Some(8));
    let c = Counter::default();
    c.cancel.store(true, Ordering::Relaxed);
    assert!(matches!(r.render(&cam, &p, &c), Err(CoreError::Cancelled)));
    // A one-voxel-thin volume cannot be ray-cast.
    let thin = Volume::new([4, 4, 1], VoxelData::U8(vec![0; 16].into()), Geometry::default()).unwrap();
    assert!(matches!(GpuRenderer::new(Arc::new(thin)), Err(GpuError::Core(CoreError::InvalidVolume(_)))));
    // And the renderer still works afterwards.
    assert!(r.render(&cam, &p, &NoProgress).is_ok());
    println!("{}", r.name());
}

#[test]
fn every_voxel_type_renders_like_the_cpu() {
    // A 20³ field over each type's full range (its minimum included, which snorm cannot hold;
    // i8 and i16 also without it, which snorm holds).
    let n = 20usize;
    let f = |i: usize| {
        let (x, y, z) = ((i % n) as f64, ((i / n) % n) as f64, (i / (n * n)) as f64);
        let r = ((x - 9.5).powi(2) + (y - 9.5).powi(2) + (z - 9.5).powi(2)).sqrt() / 15.0;
        (1.0 - r).clamp(0.0, 1.0) // 1 at the centre, 0 in the corners
    };
    let k = n * n * n;
    let span = |lo: f64, hi: f64| (0..k).map(move |i| lo + (hi - lo) * f(i));
    let datas = [
        VoxelData::U8(span(0.0, 255.0).map(|v| v.round() as u8).collect()),
        VoxelData::I8(span(-128.0, 127.0).map(|v| v.round() as i8).collect()),
        VoxelData::I8(span(-127.0, 127.0).map(|v| v.round() as i8).collect()),
        VoxelData::U16(span(0.0, 65535.0).map(|v| v.round() as u16).collect()),
        VoxelData::I16(span(-32768.0, 32767.0).map(|v| v.round() as i16).collect()),
        VoxelData::I16(span(-32767.0, 32767.0).map(|v| v.round() as i16).collect()),
        VoxelData::U32(span(0.0, 4e9).map(|v| v as u32).collect()),
        VoxelData::I32(span(-2e9, 2e9).map(|v| v as i32).collect()),
        VoxelData::F32(span(-1.0, 1.0).map(|v| v as f32).collect()),
        VoxelData::F64(span(-1e3, 1e3).collect()),
    ];
    for data in datas {
        let ty = data.scalar_type();
        let vol = Arc::new(Volume::new([n; 3], data, Geometry::default()).unwrap());
        let Some(mut gpu) = gpu_renderer(&vol, "every_voxel_type_renders_like_the_cpu") else { return };
        let mut cpu = lumivol_cpu::CpuRenderer::new(vol.clone()).unwrap();
        let iso = vol.value_range().min + 0.6 * (vol.value_range().max - vol.value_range().min);
        gpu.set_transfer_function(&ramp_tf()).unwrap();
        cpu.set_transfer_function(&ramp_tf()).unwrap();
        let cam = small_camera(&vol);
        for mode in [Mode::Dvr, Mode::Iso, Mode::Mip] {
            let p = RenderParams {
                width: 48,
                height: 48,
                mode,
                iso,
                shading: Shading::None,
                ..Default::default()
            };
            let d = common::diff(
                &cpu.render(&cam, &p, &NoProgress).unwrap(),
                &gpu.render(&cam, &p, &NoProgress).unwrap(),
            );
            println!("{ty:?} {mode:?} ({:?}): {d:?}", gpu.texture_plan().format);
            // Measured: at most 2.2e-4 (float rounding of the ray), PSNR ≥ 110 dB.
            assert!(d.max <= 5e-4 && d.depth_presence == 0, "{ty:?} {mode:?}: {d:?}");
        }
    }
}
