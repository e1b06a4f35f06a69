//! The GPU multiresolution caster (`GpuMultires`, multires.wgsl) against its specification,
//! lumivol-cpu's `multires::render`, on an analytic field with partial blocks at the far faces:
//! an unlimited budget and an 8:1 reduction, interblock interpolation and the padded fallback,
//! unshaded and Phong, iso and MIP, LAO from a regular illumination volume; partial uploads
//! after a τ change; the atlas split into pages; and an atlas or a volume beyond the limits.

mod common;

use common::{diff, gpu_context};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::IllumVolume;
use lumivol_core::multires::{select, Atlas, BlockSize, Interblock, LodBudget, LodParams, MultiresVolume};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Shading};
use lumivol_core::tf::{TfLut, TfSpace, TransferFunction};
use lumivol_core::Volume;
use lumivol_cpu::multires::{self as cpu, MultiresIllum, MultiresScene};
use lumivol_gpu::{check_volume_fits, plan_atlas, GpuContext, GpuError, GpuMultires, VolumeLimits};
use std::sync::Arc;

/// The agreement every CPU-vs-GPU case must reach (RGB PSNR, peak 1).
const MIN_PSNR: f64 = 45.0;

fn field(dims: [usize; 3], f: impl Fn(f32, f32, f32) -> f32) -> Arc<Volume> {
    Arc::new(lumivol_core::phantom::from_fn(dims, f).unwrap())
}

/// Two soft spheres and a ripple; 44×36×28 leaves partial 8³ blocks at every far face.
fn blobs() -> Arc<Volume> {
    field([44, 36, 28], |x, y, z| {
        let r = ((x - 16.0).powi(2) + (y - 18.0).powi(2) + (z - 14.0).powi(2)).sqrt();
        let s = ((x - 33.0).powi(2) + (y - 11.0).powi(2) + (z - 15.0).powi(2)).sqrt();
        (100.0 * (1.0 - r / 12.0)).max(0.0) + (70.0 * (1.0 - s / 7.0)).max(0.0) + 3.0 * (x * 0.5).sin()
    })
}

fn tf(lo: f64) -> TransferFunction {
    TransferFunction {
        name: "t".into(),
        space: TfSpace::Value,
        color: vec![[10.0, 0.9, 0.3, 0.1], [60.0, 0.2, 0.7, 0.9], [100.0, 1.0, 1.0, 0.8]],
        opacity: vec![[lo, 0.0], [40.0, 0.08], [100.0, 0.5]],
        emission: vec![],
    }
}

fn camera(vol: &Volume) -> Camera {
    let (c, r) = (vol.world_center(), (vol.world_bounds().1 - vol.world_bounds().0).length() * 0.5);
    Camera::orbit(&Orbit { azimuth: 35.0, elevation: 25.0, ..Orbit::default() }, c, r, 1.0)
}

fn params(shading: Shading, mode: Mode, size: [usize; 2]) -> RenderParams {
    RenderParams {
        width: size[0],
        height: size[1],
        shading,
        mode,
        iso: 50.0,
        gradient: Gradient::Central,
        ..RenderParams::default()
    }
}

struct Scene {
    vol: Arc<Volume>,
    mr: MultiresVolume,
    lut: TfLut,
}

fn scene(vol: Arc<Volume>, size: BlockSize) -> Scene {
    let mr = cpu::build(vol.clone(), size, &NoProgress).unwrap();
    let lut = TfLut::for_volume(&tf(10.0), &vol).unwrap();
    Scene { vol, mr, lut }
}

fn cpu_render(s: &Scene, atlas: &Atlas, p: &RenderParams, illum: Option<MultiresIllum>) -> Image {
    let sc = MultiresScene { volume: &s.mr, atlas, lut: &s.lut, illum, adaptive: true, overlay: false };
    cpu::render(&sc, &camera(&s.vol), p, &NoProgress).unwrap().0
}

fn gpu_render(g: &mut GpuMultires, s: &Scene, p: &RenderParams) -> Image {
    g.render(&s.lut, &camera(&s.vol), p, true, &NoProgress).unwrap()
}

/// Every case of one budget and layout, CPU against GPU; returns the worst PSNR.
fn agree(ctx: &GpuContext, s: &Scene, budget: LodBudget, layout: Interblock) -> f64 {
    let sel = select(&s.mr, &s.lut, budget, layout).unwrap();
    let atlas = Atlas::new(&s.mr, &sel, layout).unwrap();
    let mut g = GpuMultires::new(ctx, &s.mr, &atlas).unwrap();
    let mut worst = f64::INFINITY;
    let cases = [
        (Shading::None, Mode::Dvr),
        (Shading::Phong, Mode::Dvr),
        (Shading::Phong, Mode::Iso),
        (Shading::None, Mode::Mip),
    ];
    for (shading, mode) in cases {
        let p = params(shading, mode, [64, 64]);
        let d = diff(&cpu_render(s, &atlas, &p, None), &gpu_render(&mut g, s, &p));
        println!(
            "{budget:?} {layout:?} {shading:?} {mode:?}: PSNR {:.1} dB, max {:.2e}, {} px > 1/255 (levels {:?})",
            d.psnr, d.max, d.over_8bit, sel.per_level
        );
        assert!(d.psnr >= MIN_PSNR, "{budget:?} {layout:?} {shading:?} {mode:?}: {d:?}");
        worst = worst.min(d.psnr);
    }
    worst
}

#[test]
fn cpu_and_gpu_multiresolution_pictures_agree() {
    let Some(ctx) = gpu_context("cpu_and_gpu_multiresolution_pictures_agree") else { return };
    let s = scene(blobs(), BlockSize::B8);
    for budget in [LodBudget::Unlimited, LodBudget::Ratio(8.0)] {
        for layout in [Interblock::Blend, Interblock::Padded, Interblock::Baked] {
            agree(&ctx, &s, budget, layout);
        }
    }
}

#[test]
fn lao_from_a_regular_illumination_volume_agrees_and_needs_one() {
    let Some(ctx) = gpu_context("lao_from_a_regular_illumination_volume_agrees_and_needs_one") else {
        return;
    };
    let s = scene(blobs(), BlockSize::B16);
    let sel = select(&s.mr, &s.lut, LodBudget::Ratio(4.0), Interblock::Blend).unwrap();
    let atlas = Atlas::new(&s.mr, &sel, Interblock::Blend).unwrap();
    let mut g = GpuMultires::new(&ctx, &s.mr, &atlas).unwrap();
    let p = params(Shading::LaoPhong, Mode::Dvr, [64, 64]);
    let e = g.render(&s.lut, &camera(&s.vol), &p, true, &NoProgress).unwrap_err();
    assert!(e.to_string().contains("needs an illumination volume"), "{e}");
    // A smooth occlusion over a coarser grid than the data's.
    let dims = [12, 10, 8];
    let data = (0..dims[0] * dims[1] * dims[2]).map(|i| 0.3 + 0.6 * ((i % 7) as f32 / 7.0)).collect();
    let illum = IllumVolume { dims, channels: 1, data, geometry: s.vol.geometry };
    g.set_illumination(Some(&illum)).unwrap();
    let d = diff(&cpu_render(&s, &atlas, &p, Some(MultiresIllum::Grid(&illum))), &gpu_render(&mut g, &s, &p));
    println!("LaoPhong, 4:1: PSNR {:.1} dB, max {:.2e}", d.psnr, d.max);
    assert!(d.psnr >= MIN_PSNR, "{d:?}");
}

#[test]
fn an_update_uploads_only_the_changed_ranges() {
    let Some(ctx) = gpu_context("an_update_uploads_only_the_changed_ranges") else { return };
    let mut s = scene(blobs(), BlockSize::B8);
    let budget = LodBudget::Ratio(6.0);
    let sel = select(&s.mr, &s.lut, budget, Interblock::Blend).unwrap();
    let mut atlas = Atlas::new(&s.mr, &sel, Interblock::Blend).unwrap();
    let mut g = GpuMultires::new(&ctx, &s.mr, &atlas).unwrap();
    let whole = atlas.data().len() as u64 * 4;
    assert_eq!(g.atlas_bytes_uploaded(), whole);
    // A τ change: the opacity ramp starts higher, so some blocks change level.
    s.lut = TfLut::for_volume(&tf(30.0), &s.vol).unwrap();
    let sel = select(&s.mr, &s.lut, budget, Interblock::Blend).unwrap();
    let up = atlas.update(&s.mr, &sel).unwrap();
    assert!(!up.full && !up.ranges.is_empty(), "the τ change should repack some blocks: {up:?}");
    g.update(&atlas, &up).unwrap();
    let written: u64 = up.ranges.iter().map(|(a, b)| (b - a) as u64).sum::<u64>() * 4;
    let sent = g.atlas_bytes_uploaded() - whole;
    println!(
        "update: {} blocks repacked, {} ranges, {sent} bytes of {} ({:.1} %), index {} bytes",
        up.repacked,
        up.ranges.len(),
        atlas.data().len() * 4,
        100.0 * sent as f64 / (atlas.data().len() * 4) as f64,
        g.index_bytes_uploaded()
    );
    assert_eq!(sent, written);
    assert!(sent * 4 < atlas.data().len() as u64 * 4, "{sent} bytes is not far less than the atlas");
    // The picture after the update is the one of a fresh upload, and the CPU's.
    let p = params(Shading::Phong, Mode::Dvr, [64, 64]);
    let updated = gpu_render(&mut g, &s, &p);
    let fresh = gpu_render(&mut GpuMultires::new(&ctx, &s.mr, &atlas).unwrap(), &s, &p);
    assert_eq!(updated.pixels, fresh.pixels);
    let d = diff(&cpu_render(&s, &atlas, &p, None), &updated);
    assert!(d.psnr >= MIN_PSNR, "{d:?}");
    // A full repack re-uploads everything.
    let full = lumivol_core::multires::AtlasUpdate { full: true, ..Default::default() };
    let before = g.atlas_bytes_uploaded();
    g.update(&atlas, &full).unwrap();
    assert_eq!(g.atlas_bytes_uploaded() - before, atlas.data().len() as u64 * 4);
    assert_eq!(gpu_render(&mut g, &s, &p).pixels, fresh.pixels);
}

#[test]
fn an_atlas_split_into_pages_renders_the_same_and_one_too_large_is_refused() {
    let Some(ctx) = gpu_context("an_atlas_split_into_pages") else { return };
    let s = scene(blobs(), BlockSize::B8);
    let sel = select(&s.mr, &s.lut, LodBudget::Unlimited, Interblock::Padded).unwrap();
    let atlas = Atlas::new(&s.mr, &sel, Interblock::Padded).unwrap();
    let n = atlas.data().len();
    let p = params(Shading::Phong, Mode::Dvr, [64, 64]);
    let one = gpu_render(&mut GpuMultires::new(&ctx, &s.mr, &atlas).unwrap(), &s, &p);
    // Pages of a power of two of samples, the atlas over 3 or 4 of them.
    let page_bytes = (n as u64 * 4 / 3).next_power_of_two() / 2;
    let mut paged = GpuMultires::with_binding_limit(&ctx, &s.mr, &atlas, page_bytes).unwrap();
    println!("{n} samples: {:?}", paged.plan());
    assert!(paged.plan().pages >= 3, "{:?}", paged.plan());
    assert_eq!(gpu_render(&mut paged, &s, &p).pixels, one.pixels);
    // Beyond 4 pages: a clear error, no panic.
    let e = GpuMultires::with_binding_limit(&ctx, &s.mr, &atlas, page_bytes / 4).err().expect("too large");
    assert!(matches!(e, GpuError::AtlasTooLarge { .. }), "{e}");
    assert!(e.to_string().contains("lower the level-of-detail budget"), "{e}");
}

#[test]
fn the_atlas_plan_on_stand_in_limits() {
    let p = plan_atlas(1000, 10, 1024).unwrap();
    assert_eq!((p.page_samples, p.pages, p.capacity), (256, 4, 1000));
    let p = plan_atlas(600, 10, 1024).unwrap();
    assert_eq!((p.pages, p.capacity), (4, 900), "room to grow by half where it fits");
    assert!(matches!(plan_atlas(1025, 10, 1024), Err(GpuError::AtlasTooLarge { .. })));
    let e = plan_atlas(100, 200, 1024).unwrap_err();
    assert!(e.to_string().contains("index of 200 blocks"), "{e}");
}

/// A volume wider than a stand-in 3D texture limit, which the full-resolution caster refuses,
/// fits the same limits' storage bindings as an atlas, and renders on the device as the CPU
/// renders it.
#[test]
fn a_volume_beyond_the_3d_texture_limit_renders_from_its_atlas() {
    let fake = VolumeLimits {
        max_texture_dimension_3d: 256,
        max_storage_buffer_binding_size: 1 << 20,
        max_texture_bytes: None,
    };
    let vol = field([264, 20, 18], |x, y, z| {
        let r = ((y - 10.0).powi(2) + (z - 9.0).powi(2)).sqrt();
        (100.0 * (1.0 - r / 8.0)).max(0.0) * (0.6 + 0.4 * (x / 20.0).sin())
    });
    assert!(matches!(check_volume_fits(vol.dims(), 4, &fake), Err(GpuError::VolumeTooLarge { .. })));
    let s = scene(vol, BlockSize::B8);
    let sel = select(&s.mr, &s.lut, LodBudget::Ratio(4.0), Interblock::Blend).unwrap();
    let atlas = Atlas::new(&s.mr, &sel, Interblock::Blend).unwrap();
    let plan =
        plan_atlas(atlas.data().len(), atlas.index().len(), fake.max_storage_buffer_binding_size).unwrap();
    assert_eq!(plan.pages, 1, "{plan:?}");
    let Some(ctx) = gpu_context("a_volume_beyond_the_3d_texture_limit_renders_from_its_atlas") else {
        return;
    };
    let mut g =
        GpuMultires::with_binding_limit(&ctx, &s.mr, &atlas, fake.max_storage_buffer_binding_size).unwrap();
    let p = params(Shading::None, Mode::Dvr, [96, 32]);
    let d = diff(&cpu_render(&s, &atlas, &p, None), &gpu_render(&mut g, &s, &p));
    println!("264×20×18 at 4:1: PSNR {:.1} dB, max {:.2e}", d.psnr, d.max);
    assert!(d.psnr >= MIN_PSNR, "{d:?}");
}

/// The level overlay is the CPU's only: the GPU caster says so (no adapter needed).
#[test]
fn the_gpu_caster_refuses_the_level_overlay() {
    let lod = LodParams::with_budget(LodBudget::Ratio(4.0));
    assert!(GpuMultires::supports(&lod).is_ok());
    let e = GpuMultires::supports(&LodParams { overlay: true, ..lod }).unwrap_err().to_string();
    assert!(e.contains("overlay") && e.contains("CPU"), "{e}");
}
