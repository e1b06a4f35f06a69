//! The GPU ray caster against the CPU reference on the same scenes: built-in phantoms and a real
//! CT, every mode (DVR, iso, MIP) and shading (none, Blinn-Phong with central-difference
//! gradients on both sides), 128×128, with bounds on the largest difference; and, at the end,
//! every built-in volume and three real CTs in every mode, unshaded and Blinn-Phong from both
//! gradients (central differences and the precomputed normals), 96×96, held to a PSNR.

mod common;

use common::{diff, gpu_renderer, Diff};
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::phantom::{self, Builtin};
use lumivol_core::presets;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::Volume;
use lumivol_cpu::CpuRenderer;
use std::sync::Arc;

const SIZE: usize = 128;

fn tf(color: &[[f64; 4]], opacity: &[[f64; 2]]) -> TransferFunction {
    TransferFunction {
        name: "test".into(),
        space: TfSpace::Value,
        color: color.to_vec(),
        opacity: opacity.to_vec(),
        emission: vec![],
    }
}

fn camera(vol: &Volume, az: f64, el: f64, orthographic: bool) -> Camera {
    let (lo, hi) = vol.world_bounds();
    let o = Orbit { azimuth: az, elevation: el, distance: None, fov_y_deg: 30.0, orthographic };
    Camera::orbit(&o, vol.world_center(), (hi - lo).length() * 0.5, 1.0)
}

/// Renders every mode and shading of one scene on both backends, prints the agreement and
/// returns it per (mode, shading).
fn compare(
    name: &str,
    vol: Volume,
    t: &TransferFunction,
    iso: f64,
    cam: &Camera,
) -> Vec<(Mode, Shading, Diff)> {
    let vol = Arc::new(vol);
    let Some(mut gpu) = gpu_renderer(&vol, name) else { return vec![] };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(t).unwrap();
    gpu.set_transfer_function(t).unwrap();
    let mut out = Vec::new();
    for mode in [Mode::Dvr, Mode::Iso, Mode::Mip, Mode::MinIp, Mode::Average] {
        for shading in [Shading::None, Shading::Phong] {
            let p = RenderParams {
                width: SIZE,
                height: SIZE,
                mode,
                iso,
                shading,
                gradient: Gradient::Central,
                ..RenderParams::default()
            };
            let a = cpu.render(cam, &p, &NoProgress).unwrap();
            let b = gpu.render(cam, &p, &NoProgress).unwrap();
            let d = diff(&a, &b);
            println!(
                "{name:>16} {mode:?}/{shading:?}: PSNR {:.1} dB, max diff {:.2e}, {} px > 1/255, {} depth hit/miss",
                d.psnr, d.max, d.over_8bit, d.depth_presence
            );
            out.push((mode, shading, d));
        }
    }
    out
}

/// The agreement a scene must reach: PSNR ≥ `psnr` in every mode and shading, unshaded frames
/// within `unshaded_max` everywhere, shaded ones within `shaded_max` everywhere and within
/// 1/255 on all but `outliers` pixels.
struct Bounds {
    psnr: f64,
    unshaded_max: f32,
    shaded_max: f32,
    outliers: usize,
}

/// The phantoms: every pixel within float rounding. Measured on lavapipe (max over modes):
/// shepp-logan 6.98e-4 unshaded / 1.85e-3 shaded, ao-scene objects 2.96e-4 / 2.63e-4,
/// marschner-lobb 4.54e-4 / 8.25e-4; no pixel off by more than 1/255; PSNR (RGB) ≥ 98.3 dB,
/// held to 90 dB.
const PHANTOM: Bounds = Bounds { psnr: 90.0, unshaded_max: 2e-3, shaded_max: 4e-3, outliers: 0 };

fn check(name: &str, results: &[(Mode, Shading, Diff)], b: &Bounds) {
    for (mode, shading, d) in results {
        let what = format!("{name} {mode:?}/{shading:?}: {d:?}");
        assert!(d.psnr >= b.psnr, "{what}: PSNR below {} dB", b.psnr);
        match shading {
            Shading::None => assert!(d.max <= b.unshaded_max, "{what}: max diff above {}", b.unshaded_max),
            _ => {
                assert!(d.max <= b.shaded_max, "{what}: max diff above {}", b.shaded_max);
                assert!(d.over_8bit <= b.outliers, "{what}: more than {} pixels off by 1/255", b.outliers);
            }
        }
        assert_eq!(d.depth_presence, 0, "{what}: a ray hits on one backend and misses on the other");
    }
}

#[test]
fn shepp_logan_matches_cpu() {
    let vol = phantom::shepp_logan(64).unwrap();
    let t = tf(
        &[[0.0, 0.0, 0.0, 0.0], [0.2, 0.9, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0]],
        &[[0.0, 0.0], [0.1, 0.0], [0.2, 0.15], [0.35, 0.05], [1.0, 0.6]],
    );
    let cam = camera(&vol, 30.0, 20.0, false);
    let r = compare("shepp-logan", vol, &t, 0.15, &cam);
    check("shepp-logan", &r, &PHANTOM);
}

#[test]
fn ao_scene_matches_cpu() {
    // The objects without the walls (α = 0 up to 70): the walls touch the box faces, where the
    // CPU's own shading is unstable under rounding (see the test below).
    let vol = phantom::ao_scene(64).unwrap();
    let t = tf(
        &[[0.0, 0.0, 0.0, 0.0], [110.0, 0.85, 0.3, 0.25], [160.0, 0.3, 0.5, 0.85], [250.0, 1.0, 0.9, 0.5]],
        &[[0.0, 0.0], [70.0, 0.0], [110.0, 0.6], [255.0, 0.6]],
    );
    let cam = camera(&vol, -40.0, 35.0, true);
    let r = compare("ao-scene (ortho)", vol, &t, 100.0, &cam);
    check("ao-scene", &r, &PHANTOM);
}

/// With its preset τ the ao-scene's walls are opaque and run into the box faces: a ray entering
/// through a wall's face starts on a plateau, where the CPU's gradient is exactly zero or a
/// rounding residue, and `blinn_phong` lights the first "facing the light" and the second by
/// its direction. Which one a pixel gets depends on the last bit of the ray, so the CPU
/// disagrees with itself under a 10⁻⁵ mm nudge of the eye (3·10⁻⁸ relative) more than the GPU
/// disagrees with it. Measured (lavapipe, 128², orthographic): GPU 571 pixels > 1/255, CPU
/// nudged 1050; unshaded the GPU agrees to 1.8·10⁻⁴.
#[test]
fn ao_scene_preset_phong_agrees_as_well_as_the_cpu_with_itself() {
    let vol = Arc::new(phantom::ao_scene(64).unwrap());
    let t = presets::preset("ao-scene", &vol.histogram(256)).unwrap();
    let cam = camera(&vol, -40.0, 35.0, true);
    let Some(mut gpu) = gpu_renderer(&vol, "ao_scene_preset_phong") else { return };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&t).unwrap();
    gpu.set_transfer_function(&t).unwrap();
    let mut nudged = cam;
    nudged.eye.x += 1e-5;
    for mode in [Mode::Dvr, Mode::Iso] {
        let p = RenderParams {
            width: SIZE,
            height: SIZE,
            mode,
            iso: 40.0,
            gradient: Gradient::Central,
            ..Default::default()
        };
        let a = cpu.render(&cam, &p, &NoProgress).unwrap();
        let g = diff(&a, &gpu.render(&cam, &p, &NoProgress).unwrap());
        let c = diff(&a, &cpu.render(&nudged, &p, &NoProgress).unwrap());
        println!("ao-scene preset {mode:?}/Phong: GPU {g:?}; CPU nudged {c:?}");
        assert!(g.over_8bit <= c.over_8bit, "{mode:?}: GPU {g:?} vs CPU nudged {c:?}");
        let p = RenderParams { shading: Shading::None, ..p };
        let a = cpu.render(&cam, &p, &NoProgress).unwrap();
        let g = diff(&a, &gpu.render(&cam, &p, &NoProgress).unwrap());
        println!("ao-scene preset {mode:?}/None: GPU {g:?}");
        // Measured 108.6 dB, max 1.8e-4 (DVR; iso identical), 2026-12-20: held to 90 dB, 1e-3.
        assert!(g.psnr >= 90.0 && g.max <= 1e-3, "{mode:?} unshaded: {g:?}");
    }
}

#[test]
fn marschner_lobb_matches_cpu() {
    let vol = phantom::marschner_lobb(48).unwrap();
    let t = tf(
        &[[0.0, 0.2, 0.3, 0.9], [0.5, 0.9, 0.9, 0.9], [1.0, 1.0, 0.5, 0.2]],
        &[[0.0, 0.0], [0.45, 0.0], [0.6, 0.3], [1.0, 0.8]],
    );
    let cam = camera(&vol, 10.0, 30.0, false);
    let r = compare("marschner-lobb", vol, &t, 0.5, &cam);
    check("marschner-lobb", &r, &PHANTOM);
}

#[test]
fn ct_pitch_matches_cpu() {
    let name = "ct_pitch_matches_cpu";
    let Some(path) = lumivol_io::testdata::shared_file("ct/CT_pitch.nii.gz", name) else { return };
    let vol = lumivol_io::load(&path, &Default::default()).unwrap();
    println!("CT_pitch: {:?} {:?} range {:?}", vol.dims(), vol.scalar_type(), vol.value_range());
    let t = presets::preset("auto", &vol.histogram(256)).unwrap();
    let cam = camera(&vol, 30.0, 15.0, false);
    let r = compare("CT_pitch", vol, &t, 100.0, &cam);
    // Measured on lavapipe (2026-12-20, as before): unshaded max 2.56e-3 (DVR), PSNR ≥ 48.2 dB
    // (iso, Phong); shaded, 2 pixels differ (0.107 in DVR, 0.605 in iso): isosurface hits where
    // a ray enters the box on a plateau, whose gradient is exactly zero on one backend and a
    // rounding residue on the other, and `blinn_phong` shades the two differently (see the
    // ao-scene test above). Held to 45 dB, 5e-3 unshaded, 0.7 shaded (was 1.0, the largest
    // difference there is: it could not fail) on at most 4 pixels.
    check("CT_pitch", &r, &Bounds { psnr: 45.0, unshaded_max: 5e-3, shaded_max: 0.7, outliers: 4 });
}

/// Renders `vol` on both backends at `SAME_SIZE`² with its `auto` τ (the iso-value where τ's
/// opacity starts, as the CLI picks it) from the CLI's default view, in every mode, unshaded
/// and with Blinn-Phong from both gradients, and returns the agreement of each.
fn same_gradients(name: &str, vol: Volume) -> Vec<(Mode, Shading, Gradient, Diff)> {
    let t = presets::preset("auto", &vol.histogram(256)).unwrap();
    let iso = t.opacity.iter().find(|p| p[1] > 0.0).map_or(0.0, |p| p[0]);
    let cam = camera(&vol, 30.0, 20.0, false);
    let vol = Arc::new(vol);
    let Some(mut gpu) = gpu_renderer(&vol, name) else { return vec![] };
    let mut cpu = CpuRenderer::new(vol.clone()).unwrap();
    cpu.set_transfer_function(&t).unwrap();
    gpu.set_transfer_function(&t).unwrap();
    let mut out = Vec::new();
    for mode in [Mode::Dvr, Mode::Iso, Mode::Mip, Mode::MinIp, Mode::Average] {
        for (shading, gradient) in [Shading::None, Shading::Phong]
            .into_iter()
            .flat_map(|s| [(s, Gradient::Central), (s, Gradient::Precomputed)])
        {
            let p = RenderParams {
                width: SAME_SIZE,
                height: SAME_SIZE,
                mode,
                iso,
                shading,
                gradient,
                ..RenderParams::default()
            };
            let d = diff(
                &cpu.render(&cam, &p, &NoProgress).unwrap(),
                &gpu.render(&cam, &p, &NoProgress).unwrap(),
            );
            println!(
                "{name:>16} {mode:?}/{shading:?}/{gradient:?}: PSNR {:.1} dB, max diff {:.2e}, {} px > 1/255",
                d.psnr, d.max, d.over_8bit
            );
            out.push((mode, shading, gradient, d));
        }
    }
    out
}

/// Image edge of the same-gradients tests.
const SAME_SIZE: usize = 96;

/// The PSNR every case of the same-gradients tests reaches. Measured on lavapipe (minimum over
/// the six volumes, 96²): DVR unshaded 94.9 dB (bonsai), Phong central 60.6 dB (ao-scene, 120
/// pixels off by more than 1/255, at most 0.012: central differences on its walls, which the
/// precomputed normals light alike to 117.4 dB), Phong precomputed 102.7 dB (bonsai); iso
/// unshaded identical, Phong central 111.5 dB (CT_pitch), Phong precomputed 118.0 dB (bonsai);
/// MIP 70.8 dB (engine: one pixel off by 0.035, the same for every shading, as MIP takes no
/// gradient). Before the GPU read the normal codes, Phong from precomputed normals differed
/// by 39.6 dB on the default built-in scene (384²); now 84.3 dB. Held to 55 dB: 5.6 dB below
/// the lowest measured (ao-scene, Phong central).
const SAME_PSNR: f64 = 55.0;

fn check_same(name: &str, results: &[(Mode, Shading, Gradient, Diff)]) {
    for (mode, shading, gradient, d) in results {
        assert!(
            d.psnr >= SAME_PSNR,
            "{name} {mode:?}/{shading:?}/{gradient:?}: {d:?}: PSNR below {SAME_PSNR} dB"
        );
    }
}

/// At most this many voxels along an axis (the CTs are resampled down to it).
const SAME_MAX_EDGE: usize = 96;

/// `vol` resampled so that no axis exceeds `SAME_MAX_EDGE` voxels (its aspect kept).
fn small(vol: Volume) -> Volume {
    let d = vol.dims();
    let longest = *d.iter().max().unwrap();
    if longest <= SAME_MAX_EDGE {
        return vol;
    }
    let dims = d.map(|n| (n * SAME_MAX_EDGE).div_ceil(longest).max(2));
    lumivol_core::resample::resampled(&vol, dims).unwrap()
}

#[test]
fn builtin_volumes_shade_the_same_on_both_backends() {
    for name in Builtin::NAMES {
        let vol = Builtin::parse(name).unwrap().generate(64).unwrap();
        let r = same_gradients(name, vol);
        check_same(name, &r);
    }
}

#[test]
fn real_cts_shade_the_same_on_both_backends() {
    for file in ["bonsai", "CT_pitch", "engine"] {
        let test = format!("real_cts_shade_the_same_on_both_backends ({file})");
        // Skipped loudly without the shared data, failing under CI (`shared_file`).
        let Some(path) = lumivol_io::testdata::shared_file(&format!("ct/{file}.nii.gz"), &test) else {
            continue;
        };
        let vol = small(lumivol_io::load(&path, &Default::default()).unwrap());
        let r = same_gradients(file, vol);
        check_same(file, &r);
    }
}
